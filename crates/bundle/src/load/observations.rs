//! Lifted observations (docs/bundle.md §6.2): the ragged per-frame point and pixel sets of every
//! object and person, as the lift stage writes them.

use super::BundleError;
use super::arrays::BundleFiles;
use crate::axes::Axes;
use crate::manifest::{LiftedHumanSpec, LiftedObjectSpec};
use crate::npy::Npz;
use geom::Similarity;
use glam::{DVec2, DVec3};
use std::path::PathBuf;

/// What the video shows of one object in one frame, in the internal world frame (point-map
/// alignment applied).
///
/// Object-level and part-level sets are kept apart: every lifted row is in the object set
/// (unless flagged outside it) and rows labelled with a part are in that part's set too.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjectObservation {
    /// Observed 3D points of the object.
    pub points: Vec<DVec3>,
    /// Observed 3D points of each part (PAG part order).
    pub part_points: Vec<Vec<DVec3>>,
    /// Object mask pixels `[column, row]`.
    pub pixels: Vec<DVec2>,
    /// Mask pixels of each part.
    pub part_pixels: Vec<Vec<DVec2>>,
}

impl ObjectObservation {
    /// Splits labelled rows (`-1` = object only) into the object set and per-part sets.
    pub fn from_labelled(
        parts: usize,
        points: &[DVec3],
        points_part: &[i32],
        pixels: &[DVec2],
        pixels_part: &[i32],
    ) -> ObjectObservation {
        let mut f = ObjectObservation {
            points: points.to_vec(),
            part_points: vec![Vec::new(); parts],
            pixels: pixels.to_vec(),
            part_pixels: vec![Vec::new(); parts],
        };
        for (y, &l) in points.iter().zip(points_part) {
            if l >= 0 && (l as usize) < parts {
                f.part_points[l as usize].push(*y);
            }
        }
        for (q, &l) in pixels.iter().zip(pixels_part) {
            if l >= 0 && (l as usize) < parts {
                f.part_pixels[l as usize].push(*q);
            }
        }
        f
    }
}

/// The ragged point and pixel sets every lifted file holds (docs/bundle.md §6.2), read from
/// `in_memory` or the disk, with their offsets and values checked.
struct LiftedSets {
    path: PathBuf,
    npz: Npz,
    points: Vec<f64>,
    points_offsets: Vec<i64>,
    pixels: Vec<f64>,
    pixels_offsets: Vec<i64>,
}

fn read_lifted_sets(files: BundleFiles, rel: &str, t: usize) -> Result<LiftedSets, BundleError> {
    let path = files.dir.join(rel);
    let npz = files.npz(rel)?;
    let err = |array: &str, m: String| BundleError::new(&path, Some(array.to_string()), m);
    let (_, points) = npz.f64("points", &[None, Some(3)])?;
    let (_, points_offsets) = npz.i64("points_offsets", &[Some(t + 1)])?;
    let (_, pixels) = npz.f64("pixels", &[None, Some(2)])?;
    let (_, pixels_offsets) = npz.i64("pixels_offsets", &[Some(t + 1)])?;
    for (name, off, total) in [
        ("points_offsets", &points_offsets, points.len() / 3),
        ("pixels_offsets", &pixels_offsets, pixels.len() / 2),
    ] {
        if off[0] != 0 || off[t] as usize != total || off.windows(2).any(|w| w[1] < w[0]) {
            return Err(err(
                name,
                format!("must start at 0, never decrease and end at the row count {total}"),
            ));
        }
    }
    for (name, v, width) in [("points", &points, 3), ("pixels", &pixels, 2)] {
        if let Some(i) = v.iter().position(|v| !v.is_finite()) {
            return Err(err(
                name,
                format!("row {} holds a non-finite value", i / width),
            ));
        }
    }
    Ok(LiftedSets {
        path,
        npz,
        points,
        points_offsets,
        pixels,
        pixels_offsets,
    })
}

/// An object's lifted observations (`observations.objects.<name>`), carried through the
/// alignment into the internal frame.
pub(crate) fn load_lifted(
    files: BundleFiles,
    spec: &LiftedObjectSpec,
    pag_parts: &[String],
    t: usize,
    axes: &Axes,
    alignment: &[Similarity],
) -> Result<Vec<ObjectObservation>, BundleError> {
    let LiftedSets {
        path,
        npz: z,
        points: pts,
        points_offsets: po,
        pixels: pix,
        pixels_offsets: xo,
    } = read_lifted_sets(files, &spec.path, t)?;
    let err = |array: &str, m: String| BundleError::new(&path, Some(array.to_string()), m);
    let (n, mpx) = (pts.len() / 3, pix.len() / 2);
    let map: Vec<i32> = spec
        .parts
        .iter()
        .map(|p| {
            pag_parts
                .iter()
                .position(|q| q == p)
                .map_or(-2, |i| i as i32)
        })
        .collect();
    if let Some(bad) = spec.parts.iter().zip(&map).find(|(_, m)| **m == -2) {
        return Err(BundleError::new(
            &path,
            Some("parts".into()),
            format!(
                "part {:?} is not a part of this object in the PAG ({})",
                bad.0,
                pag_parts.join(", ")
            ),
        ));
    }
    let labels = |name: &str, rows: usize| -> Result<Vec<i32>, BundleError> {
        if !z.arrays.contains_key(name) {
            return Ok(vec![-1; rows]);
        }
        let (_, l) = z.i64(name, &[Some(rows)])?;
        l.iter()
            .map(|&v| {
                if v == -1 {
                    Ok(-1)
                } else if v >= 0 && (v as usize) < map.len() {
                    Ok(map[v as usize])
                } else {
                    Err(err(
                        name,
                        format!(
                            "label {v} is neither -1 nor an index into parts ({} names)",
                            map.len()
                        ),
                    ))
                }
            })
            .collect()
    };
    let flags = |name: &str, rows: usize| -> Result<Vec<bool>, BundleError> {
        if !z.arrays.contains_key(name) {
            return Ok(vec![true; rows]);
        }
        Ok(z.i64(name, &[Some(rows)])?
            .1
            .iter()
            .map(|&v| v != 0)
            .collect())
    };
    let (pp, xp) = (labels("points_part", n)?, labels("pixels_part", mpx)?);
    let (pin, xin) = (
        flags("points_in_object", n)?,
        flags("pixels_in_object", mpx)?,
    );
    Ok((0..t)
        .map(|f| {
            let mut frame = ObjectObservation {
                part_points: vec![Vec::new(); pag_parts.len()],
                part_pixels: vec![Vec::new(); pag_parts.len()],
                ..Default::default()
            };
            for r in po[f] as usize..po[f + 1] as usize {
                let y = axes.point_in(alignment[f].apply(DVec3::new(
                    pts[r * 3],
                    pts[r * 3 + 1],
                    pts[r * 3 + 2],
                )));
                if pin[r] {
                    frame.points.push(y);
                }
                if pp[r] >= 0 {
                    frame.part_points[pp[r] as usize].push(y);
                }
            }
            for r in xo[f] as usize..xo[f + 1] as usize {
                let q = DVec2::new(pix[r * 2], pix[r * 2 + 1]);
                if xin[r] {
                    frame.pixels.push(q);
                }
                if xp[r] >= 0 {
                    frame.part_pixels[xp[r] as usize].push(q);
                }
            }
            frame
        })
        .collect())
}

/// What the video shows of one person in one frame (lifted form, docs/bundle.md §6.2).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HumanObservation {
    /// Observed 3D points in the **point-map frame** (not aligned), internal axes.
    pub points: Vec<DVec3>,
    /// Mask pixels `[column, row]`.
    pub pixels: Vec<DVec2>,
}

/// Reads a person's lifted observations (`observations.humans.<name>`), frame by frame.
pub fn read_lifted_human(
    files: BundleFiles,
    spec: &LiftedHumanSpec,
    t: usize,
    axes: &Axes,
) -> Result<Vec<HumanObservation>, BundleError> {
    let LiftedSets {
        points: pts,
        points_offsets: po,
        pixels: pix,
        pixels_offsets: xo,
        ..
    } = read_lifted_sets(files, &spec.path, t)?;
    Ok((0..t)
        .map(|f| HumanObservation {
            points: (po[f] as usize..po[f + 1] as usize)
                .map(|r| axes.point_in(DVec3::new(pts[r * 3], pts[r * 3 + 1], pts[r * 3 + 2])))
                .collect(),
            pixels: (xo[f] as usize..xo[f + 1] as usize)
                .map(|r| DVec2::new(pix[r * 2], pix[r * 2 + 1]))
                .collect(),
        })
        .collect())
}
