//! Per-vertex part label files (docs/bundle.md §3, `"from": "vertex_labels"`): a (V,) int
//! `.npy` indexing a list of part names, or PHOSA's JSON layout `{"part": [vertex, …]}`.

use super::BundleError;
use npy::parse_npy;
use std::path::Path;

/// Labels read from a file, one per vertex of the mesh file.
#[derive(Debug, Clone, PartialEq)]
pub struct VertexLabels {
    /// Index into `parts` for every vertex, `-1` unlabeled.
    pub labels: Vec<i32>,
    /// The label names: the `.npy` form's given `parts`, or the JSON form's keys in file order.
    pub parts: Vec<String>,
    /// Vertices the JSON form lists under two or more parts (they keep the first).
    pub repeated: usize,
}

/// Reads `bytes` (from `path`, for messages) as labels of `vertex_count` vertices. `parts` names
/// the `.npy` form's labels and must be empty for the JSON form, whose keys name them.
pub fn parse_vertex_labels(
    path: &Path,
    bytes: &[u8],
    vertex_count: usize,
    parts: &[String],
) -> Result<VertexLabels, BundleError> {
    let err = |key: Option<String>, m: String| BundleError::new(path, key, m);
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        if !parts.is_empty() {
            return Err(err(
                None,
                "a JSON vertex-label file names its parts by its keys; leave out \"parts\"".into(),
            ));
        }
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| err(None, format!("invalid JSON: {e}")))?;
        let Some(map) = value.as_object() else {
            return Err(err(
                None,
                "expected an object {\"part\": [vertex indices], …}".into(),
            ));
        };
        let mut labels = vec![-1; vertex_count];
        let mut names = Vec::new();
        let mut repeated = 0;
        let mut max_index = 0usize;
        let mut has_zero = false;
        for (name, list) in map {
            let key = Some(format!("{name:?}"));
            let Some(list) = list.as_array() else {
                return Err(err(key, "expected an array of vertex indices".into()));
            };
            let label = names.len() as i32;
            names.push(name.clone());
            for (k, v) in list.iter().enumerate() {
                let Some(i) = v.as_u64() else {
                    return Err(err(
                        key,
                        format!("entry {k} is {v}; expected a vertex index (an integer ≥ 0)"),
                    ));
                };
                let i = i as usize;
                max_index = max_index.max(i);
                has_zero |= i == 0;
                if i >= vertex_count {
                    let hint = if i == vertex_count && !has_zero {
                        " (indices start at 0; these look 1-based)"
                    } else {
                        ""
                    };
                    return Err(err(
                        key,
                        format!(
                            "entry {k} is vertex {i}, but the mesh file has {vertex_count} vertices{hint}"
                        ),
                    ));
                }
                if labels[i] >= 0 {
                    if labels[i] != label {
                        repeated += 1;
                    }
                } else {
                    labels[i] = label;
                }
            }
        }
        if names.is_empty() {
            return Err(err(None, "names no part".into()));
        }
        return Ok(VertexLabels {
            labels,
            parts: names,
            repeated,
        });
    }
    let a = parse_npy(bytes).map_err(|m| err(None, m))?;
    super::arrays::shaped(path, &a, &[Some(vertex_count)]).map_err(|e| {
        err(
            None,
            format!("{}; one label per vertex of the mesh file", e.message),
        )
    })?;
    let values = a
        .to_i64()
        .ok_or_else(|| err(None, format!("has dtype {}; expected int", a.dtype.name())))?;
    if parts.is_empty() {
        return Err(err(
            None,
            "an .npy of vertex labels needs \"parts\", the names of its labels".into(),
        ));
    }
    let labels = values
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            if l >= -1 && l < parts.len() as i64 {
                Ok(l as i32)
            } else {
                Err(err(
                    None,
                    format!(
                        "vertex {i} has label {l}; expected -1 (unlabeled) or 0..{} (an index into \"parts\")",
                        parts.len() - 1
                    ),
                ))
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(VertexLabels {
        labels,
        parts: parts.to_vec(),
        repeated: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn json(text: &str, n: usize) -> Result<VertexLabels, String> {
        parse_vertex_labels(Path::new("l.json"), text.as_bytes(), n, &[]).map_err(|e| e.to_string())
    }

    #[test]
    fn the_json_form_takes_its_parts_from_its_keys_in_order() {
        let l = json(r#"{"seat": [0, 2], "leg": [1, 2, 3]}"#, 5).unwrap();
        assert_eq!(l.parts, ["seat", "leg"]);
        assert_eq!(l.labels, [0, 1, 0, 1, -1]);
        assert_eq!(l.repeated, 1);
    }

    #[test]
    fn bad_json_labels_name_the_part_and_the_entry() {
        let e = json(r#"{"seat": [0, 5]}"#, 5).unwrap_err();
        assert!(
            e.contains("\"seat\"") && e.contains("entry 1") && e.contains("5 vertices"),
            "{e}"
        );
        let e = json(r#"{"seat": [5, 1]}"#, 5).unwrap_err();
        assert!(e.contains("1-based"), "{e}");
        let e = json(r#"{"seat": [-1]}"#, 5).unwrap_err();
        assert!(e.contains("integer"), "{e}");
        let e = json(r#"{"seat": 3}"#, 5).unwrap_err();
        assert!(e.contains("array"), "{e}");
        assert!(
            json("[1, 2]", 5)
                .unwrap_err()
                .contains("expected an object")
        );
        assert!(json("{}", 5).unwrap_err().contains("no part"));
    }

    #[test]
    fn the_npy_form_checks_its_length_and_labels() {
        let parts = vec!["a".to_string(), "b".to_string()];
        let p = Path::new("l.npy");
        let ok = npy::encode_npy(&[3], &[0i64, -1, 1]);
        let l = parse_vertex_labels(p, &ok, 3, &parts).unwrap();
        assert_eq!(l.labels, [0, -1, 1]);
        let e = parse_vertex_labels(p, &ok, 4, &parts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("one label per vertex"), "{e}");
        let bad = npy::encode_npy(&[3], &[0i64, 2, 1]);
        let e = parse_vertex_labels(p, &bad, 3, &parts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("vertex 1 has label 2"), "{e}");
        let e = parse_vertex_labels(p, &ok, 3, &[]).unwrap_err().to_string();
        assert!(e.contains("needs \"parts\""), "{e}");
    }
}
