//! The bundle's PAG: read with one policy (errors refuse the bundle, warnings pass; nothing is
//! repaired silently), and matched one-to-one with the manifest's object and person entries.

use super::BundleError;
use crate::manifest::Manifest;
use std::path::Path;

/// Reads and validates the PAG at `pag_path`; any error-level diagnostic refuses it, with all
/// of them in the message.
pub fn read_pag(pag_path: &Path) -> Result<pag::Pag, BundleError> {
    let pag_text = geom::file::read_to_string(pag_path)
        .map_err(|e| BundleError::new(pag_path, None, format!("cannot read: {e}")))?;
    pag::from_json_str(&pag_text).map_err(|d| {
        BundleError::new(
            pag_path,
            None,
            format!(
                "invalid PAG: {}",
                d.iter()
                    .filter(|d| d.severity == pag::Severity::Error)
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        )
    })
}

/// Checks that the manifest lists every PAG object and person exactly once, and nothing else.
pub(crate) fn match_entries(mp: &Path, m: &Manifest, pag: &pag::Pag) -> Result<(), BundleError> {
    let names = |v: Vec<&str>| v.join(", ");
    let pag_objects: Vec<&str> = pag.objects.iter().map(|o| o.name.as_str()).collect();
    let entry_objects: Vec<&str> = m.objects.iter().map(|o| o.name.as_str()).collect();
    for (i, n) in entry_objects.iter().enumerate() {
        if !pag_objects.contains(n) || entry_objects[..i].contains(n) {
            return Err(BundleError::new(
                mp,
                Some(format!("objects[{i}].name")),
                format!(
                    "{n:?} is not a PAG object or is listed twice; the PAG has: {}",
                    names(pag_objects.clone())
                ),
            ));
        }
    }
    if let Some(missing) = pag_objects.iter().find(|n| !entry_objects.contains(n)) {
        return Err(BundleError::new(
            mp,
            Some("objects".into()),
            format!("the PAG object {missing:?} has no entry"),
        ));
    }
    let pag_people: Vec<&str> = pag.people.iter().map(|p| p.name.as_str()).collect();
    let entry_people: Vec<&str> = m.humans.iter().map(|h| h.name.as_str()).collect();
    for (i, n) in entry_people.iter().enumerate() {
        if !pag_people.contains(n) || entry_people[..i].contains(n) {
            return Err(BundleError::new(
                mp,
                Some(format!("humans[{i}].name")),
                format!(
                    "{n:?} is not a PAG person or is listed twice; the PAG has: {}",
                    names(pag_people.clone())
                ),
            ));
        }
    }
    if let Some(missing) = pag_people.iter().find(|n| !entry_people.contains(n)) {
        return Err(BundleError::new(
            mp,
            Some("humans".into()),
            format!("the PAG person {missing:?} has no entry"),
        ));
    }
    Ok(())
}
