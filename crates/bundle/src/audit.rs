//! What a loaded bundle will do to a fit that loading alone does not refuse (`hoipage bundle
//! check`, docs/bundle.md §10): missing materials, empty groups, unlabeled faces, PAG parts with
//! no geometry, sizes that suggest a unit slip, objects and people out of the camera's view.

use crate::load::LoadedBundle;
use glam::DVec3;
use serde::Serialize;

/// How much a finding matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// `hoipage optimize` would refuse the bundle or could not use part of it.
    Error,
    /// Usable, but probably not what was meant.
    Warning,
    /// Worth knowing.
    Note,
}

/// One finding, naming the manifest key it is about.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// How much it matters.
    pub severity: Severity,
    /// The manifest key (`objects[0].mesh`), or the PAG node it is about.
    pub at: String,
    /// What was found and what to do.
    pub message: String,
}

/// An object whose longest side (after `scale`) is outside this range, metres, is probably in
/// other units.
pub const PLAUSIBLE_SIZE_M: (f64, f64) = (0.02, 5.0);

/// Audits a bundle that loaded.
pub fn audit(b: &LoadedBundle) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut add = |severity, at: String, message: String| {
        out.push(Finding {
            severity,
            at,
            message,
        })
    };
    let edge_parts: Vec<(usize, usize)> = b
        .pag
        .edges
        .iter()
        .flat_map(|e| {
            let mut v = vec![(e.object_part.object, e.object_part.part)];
            if let pag::ContactTarget::ObjectPart(o) = e.other {
                v.push((o.object, o.part));
            }
            v
        })
        .collect();
    for (i, o) in b.objects.iter().enumerate() {
        let spec = &b.manifest.objects[i];
        let key = |k: &str| format!("objects[{i}].{k}");
        let mesh_path = b.dir.join(&spec.mesh);
        if mesh_path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
        {
            obj_findings(&mesh_path, &key("mesh"), &mut add);
        }
        let (lo, hi) = o.mesh.bounds();
        let size = (hi - lo).max_element() as f64;
        if size < PLAUSIBLE_SIZE_M.0 || size > PLAUSIBLE_SIZE_M.1 {
            add(
                Severity::Warning,
                key("scale"),
                format!(
                    "\"{}\" is {size:.3} m across after scale {}; a unit slip? (an object in centimetres needs \"scale\": 0.01)",
                    o.name, spec.scale
                ),
            );
        }
        // Parts: every PAG part should have labelled geometry; an edge's part must.
        let faces = o.face_part.as_deref();
        for (p, part) in o.parts.iter().enumerate() {
            let points = o.point_part.iter().filter(|&&l| l == p as i32).count();
            let tris = faces.map_or(0, |f| f.iter().filter(|&&l| l == p as i32).count());
            if points == 0 && tris == 0 {
                let in_edge = edge_parts.contains(&(i, p));
                add(
                    if in_edge {
                        Severity::Error
                    } else {
                        Severity::Warning
                    },
                    format!("\"{}, {part}\"", o.name),
                    format!(
                        "no face or point of \"{}\" is labelled \"{part}\"{}; label names must equal the PAG's part names",
                        o.name,
                        if in_edge {
                            ", and a contact edge needs it (optimize refuses the bundle)"
                        } else {
                            ""
                        }
                    ),
                );
            }
        }
        if let Some(f) = faces {
            let unlabeled = f.iter().filter(|&&l| l < 0).count();
            if !o.parts.is_empty() && unlabeled > 0 {
                let share = unlabeled as f64 / f.len().max(1) as f64;
                add(
                    if share > 0.5 {
                        Severity::Warning
                    } else {
                        Severity::Note
                    },
                    key("parts"),
                    format!(
                        "{unlabeled} of {} faces ({:.0} %) of \"{}\" are in no PAG part (they still count for the whole object)",
                        f.len(),
                        100.0 * share,
                        o.name
                    ),
                );
            }
        }
        for note in &o.label_notes {
            add(Severity::Note, key("parts"), note.clone());
        }
        let observed = o.frames.iter().filter(|f| !f.points.is_empty()).count();
        let raw =
            b.manifest.observations.point_maps.is_some() || b.manifest.observations.depth.is_some();
        if observed == 0 && !raw {
            add(
                Severity::Warning,
                format!("observations.objects.{}", o.name),
                format!(
                    "\"{}\" has no observed points in any frame: only its contacts will place it",
                    o.name
                ),
            );
        }
    }
    for (i, h) in b.humans.iter().enumerate() {
        let t = h.vertices.len() / h.vertex_count.max(1);
        let in_front = (0..t)
            .filter(|&k| {
                let frame = &h.vertices[k * h.vertex_count..(k + 1) * h.vertex_count];
                let c = frame.iter().copied().sum::<DVec3>() / frame.len().max(1) as f64;
                c.z > 0.1
            })
            .count();
        if in_front < t {
            add(
                Severity::Warning,
                format!("humans[{i}]"),
                format!(
                    "\"{}\" is behind or at the camera in {} of {t} frames (world z ≤ 0.1 m in OpenCV axes); the world is the camera's frame",
                    h.name,
                    t - in_front
                ),
            );
        }
    }
    out
}

/// Findings in an OBJ's text that its loader passes over: material libraries that are not
/// there, `o`/`g` groups without faces.
fn obj_findings(path: &std::path::Path, at: &str, add: &mut impl FnMut(Severity, String, String)) {
    let Ok(bytes) = geom::file::read(path) else {
        return;
    };
    let text = String::from_utf8_lossy(&bytes);
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    // Group names, each with whether faces follow it before the next group line (tobj, like
    // most loaders, starts a new group at every `o` or `g`; a name without faces labels nothing).
    let mut groups: Vec<(String, bool)> = Vec::new();
    let mut missing = Vec::new();
    for line in text.lines() {
        let mut f = line.split_whitespace();
        match f.next() {
            Some("mtllib") => {
                let name = f.collect::<Vec<_>>().join(" ");
                if !name.is_empty() && !dir.join(&name).is_file() {
                    missing.push(name);
                }
            }
            Some("o") | Some("g") => groups.push((f.collect::<Vec<_>>().join(" "), false)),
            Some("f") => {
                if let Some(g) = groups.last_mut() {
                    g.1 = true;
                }
            }
            _ => {}
        }
    }
    if !missing.is_empty() {
        add(
            Severity::Note,
            at.to_string(),
            format!(
                "{}: material library {} is missing; hoipage reads no materials, but other tools will draw it untextured",
                path.display(),
                missing.join(", ")
            ),
        );
    }
    let mut faces_by_name: std::collections::BTreeMap<&str, bool> = Default::default();
    for (name, has) in &groups {
        *faces_by_name.entry(name.as_str()).or_default() |= has;
    }
    let empty: Vec<&str> = faces_by_name
        .iter()
        .filter(|(_, has)| !**has)
        .map(|(name, _)| *name)
        .collect();
    if !empty.is_empty() {
        let shown: Vec<String> = empty.iter().take(8).map(|n| format!("{n:?}")).collect();
        add(
            Severity::Warning,
            at.to_string(),
            format!(
                "{}: {} group(s) without faces ({}{}); their names cannot label parts",
                path.display(),
                empty.len(),
                shown.join(", "),
                if empty.len() > 8 { ", …" } else { "" }
            ),
        );
    }
}
