//! Motion written by another system for a bundle's scene: per-frame object poses (and, if it
//! moved them, the people's vertices), so that `hoipage eval` scores CHOIS, HOI-Diff or the
//! authors' pipeline on the same bundle as hoipage's own results (docs/metrics.md, "Evaluating
//! other methods").
//!
//! Two forms, both in the bundle's declared axes and metres, objects and people by their PAG
//! names:
//!
//! - `.npz`: `objects/NAME` (T, 4, 4) world-from-object poses for every object, and optionally
//!   `people/NAME` (T, V, 3) vertices replacing a person's;
//! - `.json`: `{"objects": {"NAME": [T × 4 × 4]}, "people": {"NAME": [T × V × 3]}}` (`people`
//!   optional).

use super::arrays::rotation_tolerance;
use super::poses::rigid_pose;
use super::{BundleError, LoadedBundle};
use crate::npy::Npz;
use geom::{Pose, Poses};
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::Path;

/// Rotations in JSON are read as written: this much off orthonormal is still a rotation (six
/// printed decimals give about 1e-6).
const JSON_ROTATION_TOLERANCE: f64 = 1e-5;

/// Object poses and optional people's vertices from another system, in the internal frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalMotion {
    /// Poses per object (bundle order) and frame.
    pub poses: Poses,
    /// Per person (bundle order): replacement vertices, frame-major (T × V), or `None` to keep
    /// the bundle's.
    pub people: Vec<Option<Vec<DVec3>>>,
}

/// One named array before it is checked: its shape and values.
struct Entry {
    shape: Vec<usize>,
    values: Vec<f64>,
    tolerance: f64,
}

impl LoadedBundle {
    /// Reads another system's motion for this bundle from `path` (`.npz` or `.json`), checking
    /// names, shapes, frame counts and that every pose is rigid.
    pub fn read_external_motion(&self, path: &Path) -> Result<ExternalMotion, BundleError> {
        let err = |key: Option<String>, m: String| BundleError::new(path, key, m);
        let (objects, people) = match path.extension().and_then(|e| e.to_str()) {
            Some("npz") => read_npz(path)?,
            Some("json") => read_json(path)?,
            _ => {
                return Err(err(
                    None,
                    "expected a .npz or .json pose file (docs/metrics.md, \"Evaluating other methods\")"
                        .into(),
                ));
            }
        };
        let t = self.manifest.frame_count;
        let known = |kind: &str, given: &BTreeMap<String, Entry>, names: Vec<&str>| match given
            .keys()
            .find(|n| !names.contains(&n.as_str()))
        {
            Some(n) => Err(err(
                Some(format!("{kind}/{n}")),
                format!(
                    "names no {} of the bundle; its {kind} are: {}",
                    if kind == "objects" {
                        "object"
                    } else {
                        "person"
                    },
                    names.join(", ")
                ),
            )),
            None => Ok(()),
        };
        known(
            "objects",
            &objects,
            self.objects.iter().map(|o| o.name.as_str()).collect(),
        )?;
        known(
            "people",
            &people,
            self.humans.iter().map(|h| h.name.as_str()).collect(),
        )?;
        let mut poses = Vec::with_capacity(self.objects.len());
        for o in &self.objects {
            let key = Some(format!("objects/{}", o.name));
            let Some(e) = objects.get(&o.name) else {
                return Err(err(
                    key,
                    "is missing: every object of the bundle needs its poses".into(),
                ));
            };
            if e.shape != [t, 4, 4] {
                return Err(err(
                    key,
                    format!("has shape {:?}; expected ({t}, 4, 4)", e.shape),
                ));
            }
            if e.values.iter().any(|x| !x.is_finite()) {
                return Err(err(key, "holds a value that is not a finite number".into()));
            }
            let track = (0..t)
                .map(|f| {
                    let at = format!("objects/{}, frame {f}", o.name);
                    rigid_pose(path, at, &e.values[f * 16..][..16], e.tolerance, &self.axes)
                })
                .collect::<Result<Vec<Pose>, _>>()?;
            poses.push(track);
        }
        let mut replaced = Vec::with_capacity(self.humans.len());
        for h in &self.humans {
            let Some(e) = people.get(&h.name) else {
                replaced.push(None);
                continue;
            };
            let key = Some(format!("people/{}", h.name));
            if e.shape != [t, h.vertex_count, 3] {
                return Err(err(
                    key,
                    format!(
                        "has shape {:?}; expected ({t}, {}, 3): the bundle's vertex count, so that its body-part labels apply",
                        e.shape, h.vertex_count
                    ),
                ));
            }
            if e.values.iter().any(|x| !x.is_finite()) {
                return Err(err(key, "holds a value that is not a finite number".into()));
            }
            replaced.push(Some(
                e.values
                    .chunks_exact(3)
                    .map(|c| self.axes.point_in(DVec3::new(c[0], c[1], c[2])))
                    .collect(),
            ));
        }
        Ok(ExternalMotion {
            poses,
            people: replaced,
        })
    }
}

type Entries = (BTreeMap<String, Entry>, BTreeMap<String, Entry>);

fn read_npz(path: &Path) -> Result<Entries, BundleError> {
    let npz = Npz::read(path)?;
    let (mut objects, mut people) = (BTreeMap::new(), BTreeMap::new());
    for (name, a) in &npz.arrays {
        let (map, rest) = if let Some(rest) = name.strip_prefix("objects/") {
            (&mut objects, rest)
        } else if let Some(rest) = name.strip_prefix("people/") {
            (&mut people, rest)
        } else {
            return Err(BundleError::new(
                path,
                Some(name.to_string()),
                "is neither objects/NAME nor people/NAME",
            ));
        };
        if !a.dtype.is_float() {
            return Err(BundleError::new(
                path,
                Some(name.to_string()),
                format!("is {}; expected floating point", a.dtype.name()),
            ));
        }
        map.insert(
            rest.to_string(),
            Entry {
                shape: a.shape.clone(),
                values: a.to_f64(),
                tolerance: rotation_tolerance(a),
            },
        );
    }
    Ok((objects, people))
}

fn read_json(path: &Path) -> Result<Entries, BundleError> {
    let bytes = geom::file::read(path)
        .map_err(|e| BundleError::new(path, None, format!("cannot read: {e}")))?;
    let doc: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| BundleError::new(path, None, format!("is not JSON: {e}")))?;
    let section = |key: &str, required: bool| -> Result<BTreeMap<String, Entry>, BundleError> {
        let mut out = BTreeMap::new();
        let Some(v) = doc.get(key) else {
            if required {
                return Err(BundleError::new(
                    path,
                    Some(key.to_string()),
                    "is missing; expected {\"NAME\": [T × 4 × 4 poses]}",
                ));
            }
            return Ok(out);
        };
        let Some(map) = v.as_object() else {
            return Err(BundleError::new(
                path,
                Some(key.to_string()),
                "is not an object of NAME: array entries",
            ));
        };
        for (name, value) in map {
            let k = Some(format!("{key}/{name}"));
            let (shape, values) =
                nested(value).map_err(|m| BundleError::new(path, k.clone(), m))?;
            out.insert(
                name.clone(),
                Entry {
                    shape,
                    values,
                    tolerance: JSON_ROTATION_TOLERANCE,
                },
            );
        }
        Ok(out)
    };
    Ok((section("objects", true)?, section("people", false)?))
}

/// A nested JSON array of numbers as (shape, values in C order); ragged arrays are errors.
fn nested(v: &serde_json::Value) -> Result<(Vec<usize>, Vec<f64>), String> {
    use serde_json::Value;
    // The shape along the first entries; every other entry must then match it.
    let mut shape = Vec::new();
    let mut first = v;
    while let Value::Array(items) = first {
        shape.push(items.len());
        match items.first() {
            Some(f) => first = f,
            None => break,
        }
    }
    fn walk(v: &Value, depth: usize, shape: &[usize], out: &mut Vec<f64>) -> Result<(), String> {
        match v {
            Value::Array(items) => {
                if depth >= shape.len() || items.len() != shape[depth] {
                    return Err(format!(
                        "is ragged: an array of {} at depth {depth}; expected shape {shape:?}",
                        items.len()
                    ));
                }
                items
                    .iter()
                    .try_for_each(|i| walk(i, depth + 1, shape, out))
            }
            Value::Number(n) if depth == shape.len() => {
                out.push(n.as_f64().ok_or("holds a number that is not finite")?);
                Ok(())
            }
            Value::Number(_) => Err(format!(
                "is ragged: a number at depth {depth}; expected shape {shape:?}"
            )),
            _ => Err(format!("holds {v}; expected numbers and arrays only")),
        }
    }
    let mut out = Vec::new();
    walk(v, 0, &shape, &mut out)?;
    Ok((shape, out))
}

#[cfg(test)]
mod tests {
    use super::nested;

    #[test]
    fn nested_arrays_give_their_shape_and_ragged_ones_are_refused() {
        let v: serde_json::Value = serde_json::from_str("[[1, 2, 3], [4, 5, 6]]").unwrap();
        assert_eq!(
            nested(&v).unwrap(),
            (vec![2, 3], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
        let ragged: serde_json::Value = serde_json::from_str("[[1, 2], [3]]").unwrap();
        assert!(nested(&ragged).unwrap_err().contains("ragged"));
        let deeper: serde_json::Value = serde_json::from_str("[[1, 2], [3, [4]]]").unwrap();
        assert!(nested(&deeper).is_err());
        let text: serde_json::Value = serde_json::from_str("[[1, \"a\"]]").unwrap();
        assert!(nested(&text).unwrap_err().contains("numbers"));
        let empty: serde_json::Value = serde_json::from_str("[]").unwrap();
        assert_eq!(nested(&empty).unwrap(), (vec![0], vec![]));
    }
}
