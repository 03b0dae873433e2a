//! Checks of a manifest that need no other file: sizes within bounds before anything is
//! allocated, every name in a map naming a real object or person, path templates that can be
//! filled, and every path staying inside the bundle (docs/bundle.md §2).

use crate::error::BundleError;
use crate::manifest::*;
use std::path::{Path, PathBuf};

/// The most frames a bundle may declare (about 55 minutes at 30 fps): per-frame data is
/// allocated from `frame_count` before the arrays that hold the frames are read.
pub const MAX_FRAMES: usize = 100_000;

/// The largest image side a bundle may declare, in pixels.
pub const MAX_IMAGE_SIDE: u32 = 8_192;

/// The widest zero padding a `{frame:0N}` template may ask for.
pub const MAX_FRAME_DIGITS: usize = 32;

/// Checks a frame path template: `{frame}` or `{frame:0N}` (1 ≤ N ≤ [`MAX_FRAME_DIGITS`];
/// Python's `{frame:0Nd}` too), at least once; every other `{frame…}` form is an error.
pub fn check_frame_template(template: &str) -> Result<(), String> {
    let mut rest = template;
    let mut found = false;
    while let Some(i) = rest.find("{frame") {
        let tail = &rest[i + 6..];
        if let Some(after) = tail.strip_prefix('}') {
            rest = after;
        } else if let Some(spec) = tail.strip_prefix(":0")
            && let Some(end) = spec.find('}')
        {
            match spec[..end].trim_end_matches('d').parse::<usize>() {
                Ok(n) if (1..=MAX_FRAME_DIGITS).contains(&n) => {}
                _ => {
                    return Err(format!(
                        "template {template:?}: {{frame:0{}}} asks for a padding that is not 1 to {MAX_FRAME_DIGITS} digits",
                        &spec[..end]
                    ));
                }
            }
            rest = &spec[end + 1..];
        } else {
            return Err(format!(
                "template {template:?}: expected {{frame}} or {{frame:0N}} (e.g. {{frame:05}})"
            ));
        }
        found = true;
    }
    if found {
        Ok(())
    } else {
        Err(format!(
            "template {template:?} has no {{frame}}; every frame would read the same file"
        ))
    }
}

/// The file of frame `frame` for a path template: `{frame}` becomes the number, `{frame:0N}` (or
/// `{frame:0Nd}`) the number zero-padded to N digits (docs/bundle.md §1). Templates are checked
/// when the manifest is read ([`check_frame_template`]); a padding wider than
/// that check allows is kept as text.
pub fn frame_path(dir: &Path, template: &str, frame: usize) -> PathBuf {
    let mut out = String::with_capacity(template.len() + 4);
    let mut rest = template;
    while let Some(i) = rest.find("{frame") {
        out.push_str(&rest[..i]);
        let tail = &rest[i + 6..];
        if let Some(after) = tail.strip_prefix('}') {
            out.push_str(&frame.to_string());
            rest = after;
        } else if let Some(spec) = tail.strip_prefix(":0")
            && let Some(end) = spec.find('}')
            && let Ok(width) = spec[..end].trim_end_matches('d').parse::<usize>()
            && width <= MAX_FRAME_DIGITS
        {
            out.push_str(&format!("{frame:0width$}"));
            rest = &spec[end + 1..];
        } else {
            out.push_str("{frame");
            rest = tail;
        }
    }
    out.push_str(rest);
    dir.join(out)
}

/// The checks of this module that need nothing but the manifest: version, sizes, templates
/// and paths (`mp` names it in errors). [`check_names`] follows once the entries are matched
/// with the PAG.
pub fn check_manifest(mp: &Path, m: &Manifest) -> Result<(), BundleError> {
    let e = |key: &str, message: String| BundleError {
        file: mp.to_path_buf(),
        key: Some(key.to_string()),
        message,
    };
    if m.hoipage_bundle != BUNDLE_VERSION {
        return Err(e(
            "hoipage_bundle",
            format!(
                "version {} is not one this build reads (expected {BUNDLE_VERSION})",
                m.hoipage_bundle
            ),
        ));
    }
    if m.frame_count == 0 || m.frame_count > MAX_FRAMES {
        return Err(e(
            "frame_count",
            format!("is {}; expected 1 to {MAX_FRAMES} frames", m.frame_count),
        ));
    }
    if !(m.fps.is_finite() && m.fps > 0.0) {
        return Err(e(
            "fps",
            format!("is {}; expected a positive number", m.fps),
        ));
    }
    if m.image_size.iter().any(|&s| s == 0 || s > MAX_IMAGE_SIDE) {
        return Err(e(
            "image_size",
            format!(
                "is {:?}; expected [width, height], each 1 to {MAX_IMAGE_SIDE} pixels",
                m.image_size
            ),
        ));
    }
    check_templates(m, &e)?;
    for (i, o) in m.objects.iter().enumerate() {
        if let Some(sym) = &o.symmetry {
            check_symmetry(sym).map_err(|msg| e(&format!("objects[{i}].symmetry"), msg))?;
        }
    }
    if !m.allow_outside_paths {
        for (key, path) in paths(m) {
            if let Some(why) = geom::file::escapes_folder(&path) {
                return Err(e(
                    &key,
                    format!(
                        "{path:?} {why}; bundle paths stay inside the bundle folder unless the manifest sets \"allow_outside_paths\": true"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// An object's `symmetry`: a known keyword, or generators with finite non-zero axes and folds
/// from 1 to 360.
fn check_symmetry(s: &crate::manifest::SymmetrySpec) -> Result<(), String> {
    use crate::manifest::{SymmetryGeneratorSpec as G, SymmetrySpec as S};
    match s {
        S::Keyword(k) if k == "none" || k == "detect" => Ok(()),
        S::Keyword(k) => Err(format!(
            "is {k:?}; expected \"none\", \"detect\" or a list of {{\"revolution\": [x, y, z]}} / {{\"axis\": [x, y, z], \"fold\": n}}"
        )),
        S::Generators(list) => {
            for (j, g) in list.iter().enumerate() {
                let (axis, fold) = match g {
                    G::Revolution { revolution } => (revolution, 2),
                    G::Discrete { axis, fold } => (axis, *fold),
                };
                let len = axis.iter().map(|x| x * x).sum::<f64>().sqrt();
                if !(len.is_finite() && len > 1e-9) {
                    return Err(format!(
                        "[{j}]: axis {axis:?}; expected a finite non-zero direction"
                    ));
                }
                if !(1..=360).contains(&fold) {
                    return Err(format!("[{j}]: fold {fold}; expected 1 to 360"));
                }
            }
            Ok(())
        }
    }
}

/// Names used as keys (observations, masks, per-object yaws) must name a manifest object or
/// person: a misspelt key would otherwise drop its observations without a word.
pub fn check_names(mp: &Path, m: &Manifest) -> Result<(), BundleError> {
    let e = |key: &str, message: String| BundleError {
        file: mp.to_path_buf(),
        key: Some(key.to_string()),
        message,
    };
    let objects: Vec<&str> = m.objects.iter().map(|o| o.name.as_str()).collect();
    let people: Vec<&str> = m.humans.iter().map(|h| h.name.as_str()).collect();
    let check = |key: &str, name: &str, known: &[&str], what: &str| {
        if known.contains(&name) {
            Ok(())
        } else {
            Err(e(
                &format!("{key}.{name}"),
                format!(
                    "{name:?} is not {what} of this manifest; expected one of: {}",
                    if known.is_empty() {
                        "(none)".to_string()
                    } else {
                        known.join(", ")
                    }
                ),
            ))
        }
    };
    let o = &m.observations;
    for name in o.objects.keys() {
        check("observations.objects", name, &objects, "an object")?;
    }
    for name in o.humans.keys() {
        check("observations.humans", name, &people, "a person")?;
    }
    if let Some(masks) = &o.masks {
        for name in masks.objects.keys() {
            check("observations.masks.objects", name, &objects, "an object")?;
        }
        for name in masks.parts.keys() {
            check("observations.masks.parts", name, &objects, "an object")?;
        }
        for name in masks.humans.keys() {
            check("observations.masks.humans", name, &people, "a person")?;
        }
    }
    if let Some(YawSpec::PerObject(map)) = m.init.as_ref().and_then(|i| i.yaw_deg.as_ref()) {
        for name in map.keys() {
            check("init.yaw_deg", name, &objects, "an object")?;
        }
    }
    if let Some(init) = &m.init
        && let Some(yaws) = &init.yaw_deg
    {
        let lists: Vec<&Vec<f64>> = match yaws {
            YawSpec::All(l) => vec![l],
            YawSpec::PerObject(map) => map.values().collect(),
        };
        for l in lists {
            if l.is_empty() {
                return Err(e(
                    "init.yaw_deg",
                    "is an empty list; expected at least one initial yaw".into(),
                ));
            }
            if let Some(bad) = l.iter().find(|y| !y.is_finite()) {
                return Err(e(
                    "init.yaw_deg",
                    format!("holds {bad}; expected finite degrees"),
                ));
            }
        }
    }
    Ok(())
}

fn check_templates(
    m: &Manifest,
    e: &dyn Fn(&str, String) -> BundleError,
) -> Result<(), BundleError> {
    let o = &m.observations;
    let mut templates: Vec<(String, &str)> = Vec::new();
    if let Some(v) = &m.video {
        templates.push(("video.frames".into(), &v.frames));
    }
    if let Some(p) = &o.point_maps {
        templates.push(("observations.point_maps.path".into(), &p.path));
    }
    if let Some(d) = &o.depth {
        templates.push(("observations.depth.path".into(), &d.path));
    }
    if let Some(l) = &o.label_masks {
        templates.push(("observations.label_masks.path".into(), &l.path));
    }
    if let Some(masks) = &o.masks {
        for (n, t) in &masks.objects {
            templates.push((format!("observations.masks.objects.{n}"), t));
        }
        for (n, parts) in &masks.parts {
            for (p, t) in parts {
                templates.push((format!("observations.masks.parts.{n}.{p}"), t));
            }
        }
        for (n, t) in &masks.humans {
            templates.push((format!("observations.masks.humans.{n}"), t));
        }
    }
    for (key, t) in templates {
        check_frame_template(t).map_err(|m| e(&key, m))?;
    }
    Ok(())
}

/// Every path the manifest names, with its key.
fn paths(m: &Manifest) -> Vec<(String, String)> {
    let mut out = vec![("pag".to_string(), m.pag.clone())];
    let mut add = |k: String, p: &str| out.push((k, p.to_string()));
    if let Intrinsics::File(f) = &m.camera.intrinsics {
        add("camera.intrinsics".into(), f);
    }
    for (i, o) in m.objects.iter().enumerate() {
        add(format!("objects[{i}].mesh"), &o.mesh);
        if let Some(PartsSpec::FaceLabels { labels, .. }) = &o.parts {
            add(format!("objects[{i}].parts.labels"), labels);
        }
        if let Some(p) = &o.points {
            add(format!("objects[{i}].points.positions"), &p.positions);
            if let Some(l) = &p.labels {
                add(format!("objects[{i}].points.labels"), l);
            }
        }
        if let Some(s) = &o.sdf {
            add(format!("objects[{i}].sdf.path"), &s.path);
        }
    }
    for (i, h) in m.humans.iter().enumerate() {
        for (k, v) in [
            ("vertices", &h.vertices),
            ("faces", &h.faces),
            ("part_labels", &h.part_labels),
            (
                "motion",
                &h.motion.as_ref().and_then(|m| m.file()).map(String::from),
            ),
        ] {
            if let Some(p) = v {
                add(format!("humans[{i}].{k}"), p);
            }
        }
        if let Some(p) = h.body_model.as_ref().and_then(|b| b.path.as_ref()) {
            add(format!("humans[{i}].body_model.path"), p);
        }
    }
    let o = &m.observations;
    for (n, s) in &o.objects {
        add(format!("observations.objects.{n}.path"), &s.path);
    }
    for (n, s) in &o.humans {
        add(format!("observations.humans.{n}.path"), &s.path);
    }
    if let Some(v) = &m.video {
        add("video.frames".into(), &v.frames);
    }
    if let Some(p) = &o.point_maps {
        add("observations.point_maps.path".into(), &p.path);
    }
    if let Some(d) = &o.depth {
        add("observations.depth.path".into(), &d.path);
    }
    if let Some(l) = &o.label_masks {
        add("observations.label_masks.path".into(), &l.path);
    }
    if let Some(masks) = &o.masks {
        for (n, t) in &masks.objects {
            add(format!("observations.masks.objects.{n}"), t);
        }
        for (n, parts) in &masks.parts {
            for (p, t) in parts {
                add(format!("observations.masks.parts.{n}.{p}"), t);
            }
        }
        for (n, t) in &masks.humans {
            add(format!("observations.masks.humans.{n}"), t);
        }
    }
    if let Some(a) = &m.alignment {
        add("alignment".into(), a);
    }
    if let Some(r) = m.init.as_ref().and_then(|i| i.rotations.as_ref()) {
        add("init.rotations".into(), r);
    }
    if let Some(g) = &m.ground_truth {
        add("ground_truth.poses".into(), &g.poses);
        if let Some(a) = &g.alignment {
            add("ground_truth.alignment".into(), a);
        }
    }
    out
}

/// Checks that the 3×3 matrix `r` (row-major) is a proper rotation: orthonormal columns and
/// determinant +1 within `tol`.
pub fn check_rotation(r: &[f64], tol: f64) -> Result<(), String> {
    let m = glam::DMat3::from_cols(
        glam::DVec3::new(r[0], r[3], r[6]),
        glam::DVec3::new(r[1], r[4], r[7]),
        glam::DVec3::new(r[2], r[5], r[8]),
    );
    let gram = m.transpose() * m;
    let off = (gram - glam::DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let det = m.determinant();
    if off.is_nan() || off > tol {
        return Err(format!(
            "is not orthonormal (|RᵀR − I| = {off:.2e}, tolerance {tol:.0e}); expected a rotation"
        ));
    }
    if det.is_nan() || (det - 1.0).abs() > tol * 3.0 {
        return Err(format!(
            "has determinant {det:.6}; expected a rotation (+1), not a reflection or a scaling"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_templates() {
        for ok in [
            "f/{frame}.png",
            "p_{frame:05}.npy",
            "{frame:03}/{frame}.png",
            "p_{frame:05d}.npy",
        ] {
            assert_eq!(check_frame_template(ok), Ok(()), "{ok}");
        }
        for bad in [
            "same.png",
            "{frame:065536}.png",
            "{frame:00}.png",
            "{frame:x}.png",
            "{frame:0}.png",
            "{frame",
            "{frame:05",
            "{frame:0é}",
        ] {
            assert!(check_frame_template(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn rotations() {
        let id = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(check_rotation(&id, 1e-6).is_ok());
        let c = 30f64.to_radians().cos();
        let s = 30f64.to_radians().sin();
        assert!(check_rotation(&[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0], 1e-6).is_ok());
        let zero = [0.0; 9];
        assert!(
            check_rotation(&zero, 1e-6)
                .unwrap_err()
                .contains("orthonormal")
        );
        let mirror = [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(
            check_rotation(&mirror, 1e-6)
                .unwrap_err()
                .contains("determinant")
        );
        let scaled = [2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0];
        assert!(check_rotation(&scaled, 1e-6).is_err());
        let nan = [f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(check_rotation(&nan, 1e-6).is_err());
    }
}
