//! An object entry: mesh, canonical points and their part labels, the signed distance grid, and
//! the object's lifted observations.

use super::arrays::{floats, ints, rows3, shaped};
use super::observations::{ObjectObservation, load_lifted};
use super::{BundleError, LoadContext, LoadedObject};
use crate::axes::parse_up;
use crate::manifest::{ObjectSpec, PartsSpec};
use geom::mesh::TriMesh;
use geom::{DistanceGrid, MeshSdf, Similarity};
use glam::DVec3;

/// Object `i` of the manifest: its mesh in metres, canonical points and part labels, signed
/// distance grid and lifted observations (aligned, internal frame).
pub(crate) fn load_object(
    ctx: &LoadContext,
    i: usize,
    spec: &ObjectSpec,
    pag_parts: &[String],
    alignment: &[Similarity],
) -> Result<LoadedObject, BundleError> {
    let (files, mp, m, options) = (ctx.files, ctx.manifest_path, ctx.manifest, ctx.options);
    let key = |k: &str| Some(format!("objects[{i}].{k}"));
    if !(spec.scale.is_finite() && spec.scale > 0.0) {
        return Err(BundleError::new(
            mp,
            key("scale"),
            format!("is {}; expected a positive number", spec.scale),
        ));
    }
    let up = parse_up(&spec.up).ok_or_else(|| {
        BundleError::new(
            mp,
            key("up"),
            format!("{:?}; expected one of +x -x +y -y +z -z", spec.up),
        )
    })?;
    let forward = match &spec.forward {
        None => crate::axes::default_forward(up),
        Some(f) => {
            let forward = parse_up(f).ok_or_else(|| {
                BundleError::new(
                    mp,
                    key("forward"),
                    format!("{f:?}; expected one of +x -x +y -y +z -z"),
                )
            })?;
            if forward.dot(up) != 0.0 {
                return Err(BundleError::new(
                    mp,
                    key("forward"),
                    format!(
                        "{f:?} is along the object's up axis {:?}; expected an axis perpendicular to it",
                        spec.up
                    ),
                ));
            }
            forward
        }
    };
    let mesh_path = files.dir.join(&spec.mesh);
    let mut mesh = TriMesh::load_with(&mesh_path, m.allow_outside_paths)
        .map_err(|e| BundleError::new(&mesh_path, None, e.to_string()))?;
    let mut label_notes = Vec::new();
    // Vertex labels are matched to the file's vertices before scaling.
    let vertex_face_labels = match &spec.parts {
        Some(PartsSpec::VertexLabels { labels, parts }) => {
            let file_positions = geom::mesh::vertex_labels::file_vertex_positions(&mesh_path)
                .map_err(|e| BundleError::new(&mesh_path, None, e.to_string()))?;
            let (lp, bytes) = files.bytes(labels)?;
            let read = super::vertex_labels::parse_vertex_labels(
                &lp,
                &bytes,
                file_positions.len(),
                parts,
            )?;
            let faces = geom::mesh::vertex_labels::faces_from_vertex_labels(
                &mesh,
                &file_positions,
                &read.labels,
            )
            .map_err(|e| BundleError::new(&mesh_path, None, e))?;
            if read.repeated > 0 {
                label_notes.push(format!(
                    "{}: {} vertices are listed under two parts and keep the first",
                    lp.display(),
                    read.repeated
                ));
            }
            if faces.tied_faces > 0 {
                label_notes.push(format!(
                    "{}: {} faces have no majority part among their vertices and take the part listed first",
                    lp.display(),
                    faces.tied_faces
                ));
            }
            if faces.conflicting_vertices > 0 {
                label_notes.push(format!(
                    "{}: {} mesh vertices sit where file vertices of different parts coincide; each face there takes the part its other corners share",
                    lp.display(),
                    faces.conflicting_vertices
                ));
            }
            Some((faces.faces, read.parts))
        }
        _ => None,
    };
    mesh.scale(spec.scale as f32);
    let part_index = |name: &str| {
        pag_parts
            .iter()
            .position(|p| p == name)
            .map_or(-1, |p| p as i32)
    };

    // Face labels (PAG part indices), when the parts come from the mesh.
    let face_labels: Option<Vec<i32>> = match &spec.parts {
        None | Some(PartsSpec::PointLabels) => None,
        Some(PartsSpec::Names) => {
            let mut labelled = mesh.clone();
            labelled.label_faces_from_groups(pag_parts);
            labelled.face_labels()
        }
        Some(PartsSpec::VertexLabels { .. }) => vertex_face_labels.map(|(faces, parts)| {
            let map: Vec<i32> = parts.iter().map(|n| part_index(n)).collect();
            faces
                .iter()
                .map(|&l| if l < 0 { -1 } else { map[l as usize] })
                .collect()
        }),
        Some(PartsSpec::FaceLabels { labels, parts }) => {
            let (p, a) = files.array(labels)?;
            shaped(&p, &a, &[Some(mesh.triangles().len())])?;
            let v = ints(&p, &a)?;
            let map: Vec<i32> = parts.iter().map(|n| part_index(n)).collect();
            Some(
                v.iter()
                    .map(|&l| {
                        if l < 0 || l as usize >= map.len() {
                            -1
                        } else {
                            map[l as usize]
                        }
                    })
                    .collect(),
            )
        }
    };
    let (points, point_part) = match &spec.points {
        Some(ps) => {
            let (p, a) = files.array(&ps.positions)?;
            shaped(&p, &a, &[None, Some(3)])?;
            let v = floats(&p, &a)?;
            let pts: Vec<DVec3> = rows3(&v).into_iter().map(|x| x * spec.scale).collect();
            if pts.is_empty() {
                return Err(BundleError::new(&p, None, "holds no points"));
            }
            let labels = match &ps.labels {
                None => vec![-1; pts.len()],
                Some(rel) => {
                    let (lp, la) = files.array(rel)?;
                    shaped(&lp, &la, &[Some(pts.len())])?;
                    let map: Vec<i32> = ps.parts.iter().map(|n| part_index(n)).collect();
                    ints(&lp, &la)?
                        .iter()
                        .map(|&l| {
                            if l < 0 || l as usize >= map.len() {
                                -1
                            } else {
                                map[l as usize]
                            }
                        })
                        .collect()
                }
            };
            (pts, labels)
        }
        None => {
            if matches!(spec.parts, Some(PartsSpec::PointLabels)) {
                return Err(BundleError::new(
                    mp,
                    key("parts"),
                    "\"from\": \"point_labels\" needs a \"points\" entry with labels",
                ));
            }
            let samples = geom::sample_surface_even(&mesh, options.points_per_object, options.seed);
            let labels = samples
                .iter()
                .map(|s| face_labels.as_ref().map_or(-1, |f| f[s.triangle as usize]))
                .collect();
            (
                samples.iter().map(|s| s.position.as_dvec3()).collect(),
                labels,
            )
        }
    };
    let (sdf, sdf_source) = match &spec.sdf {
        Some(s) => {
            let (p, a) = files.array(&s.path)?;
            if a.shape.len() != 3 {
                return Err(BundleError::new(
                    &p,
                    None,
                    format!("has shape {:?}, expected (D, D, D)", a.shape),
                ));
            }
            let grid = DistanceGrid::from_values(
                DVec3::from_array(s.min),
                DVec3::from_array(s.max),
                [a.shape[0], a.shape[1], a.shape[2]],
                a.to_f32(),
            )
            .map_err(|e| BundleError::new(&p, None, e.to_string()))?;
            (grid, format!("from {}", s.path))
        }
        None => {
            let sdf = MeshSdf::new(&mesh);
            let (lo, hi) = geom::mesh::point_bounds(&points);
            let (lo, hi) = (
                lo - DVec3::splat(options.sdf_margin),
                hi + DVec3::splat(options.sdf_margin),
            );
            let n = options.sdf_nodes.max(2);
            let (grid, report) = DistanceGrid::signed_from_mesh(&sdf, lo, hi, [n, n, n])
                .map_err(|e| BundleError::new(&mesh_path, None, e.to_string()))?;
            (
                grid,
                format!("built {n}³ in {:.2} s; {}", report.seconds, sdf.report()),
            )
        }
    };
    if spec.points.is_some() || spec.sdf.is_some() {
        check_units(&mesh, spec, i, mp, &points)?;
    }
    // Observations (lifted form).
    let t = m.frame_count;
    let frames = match m.observations.objects.get(&spec.name) {
        // No lifted sets (or raw ones only, which `hoipage optimize` lifts before loading, and
        // which evaluation and viewing do not need): no observations.
        None => {
            vec![
                ObjectObservation {
                    part_points: vec![Vec::new(); pag_parts.len()],
                    part_pixels: vec![Vec::new(); pag_parts.len()],
                    ..Default::default()
                };
                t
            ]
        }
        Some(lifted) => load_lifted(files, lifted, pag_parts, t, &ctx.axes, alignment)?,
    };
    Ok(LoadedObject {
        name: spec.name.clone(),
        mesh,
        up,
        forward,
        label_notes,
        parts: pag_parts.to_vec(),
        points,
        point_part,
        face_part: face_labels,
        sdf,
        sdf_source,
        frames,
    })
}

/// Given `points` and `sdf` must fit the mesh after `scale`: the points' box about the mesh's
/// (they are mesh positions, in the file's units, scaled with it), the grid's box around it (its
/// `min`/`max` are metres, like its values). A mismatch is nearly always a unit slip (points
/// already in metres, a box in file units), which would silently wreck every term.
fn check_units(
    mesh: &TriMesh,
    spec: &ObjectSpec,
    i: usize,
    mp: &std::path::Path,
    points: &[DVec3],
) -> Result<(), BundleError> {
    let key = |k: &str| Some(format!("objects[{i}].{k}"));
    let (lo, hi) = mesh.bounds();
    let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
    let diagonal = (hi - lo).length();
    if mesh.triangles().is_empty() || !diagonal.is_finite() || diagonal <= 0.0 {
        return Ok(());
    }
    let fmt = |v: DVec3| format!("[{:.3}, {:.3}, {:.3}]", v.x, v.y, v.z);
    if let Some(s) = &spec.sdf {
        let (smin, smax) = (DVec3::from_array(s.min), DVec3::from_array(s.max));
        let slack = 0.02 * diagonal;
        if (lo - smin).min_element() < -slack || (smax - hi).min_element() < -slack {
            return Err(BundleError::new(
                mp,
                key("sdf"),
                format!(
                    "the grid's box {} to {} does not contain the mesh, which spans {} to {} after scale {}; \
                     min and max are metres in the mesh's frame after scale",
                    fmt(smin),
                    fmt(smax),
                    fmt(lo),
                    fmt(hi),
                    spec.scale
                ),
            ));
        }
    }
    if spec.points.is_some() && !points.is_empty() {
        // Points are mesh positions: their box must be about the mesh's. A unit slip moves the
        // ratio of the two boxes by 10× or more; samples of the surface or the volume, or a
        // coarser mesh's, stay near 1.
        let (plo, phi) = geom::mesh::point_bounds(points);
        let ratio = (phi - plo).length() / diagonal;
        let offset = ((plo + phi) - (lo + hi)).length() * 0.5;
        if !(1.0 / 3.0..=3.0).contains(&ratio) || offset > diagonal {
            return Err(BundleError::new(
                mp,
                key("points"),
                format!(
                    "the points span {:.3} m around {}, the mesh {diagonal:.3} m around {} after scale {}; \
                     positions are in the mesh file's coordinates, before scale",
                    (phi - plo).length(),
                    fmt((plo + phi) * 0.5),
                    fmt((lo + hi) * 0.5),
                    spec.scale
                ),
            ));
        }
    }
    Ok(())
}
