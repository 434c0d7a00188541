//! Job ids: the first [`ID_HEX_DIGITS`] hex digits of sha256 over a resolved scene's canonical
//! JSON, without the keys outside the id and the keys still at their [`ID_BASELINE`] default.

use crate::digest::sha256_hex;
use durian_core::{ResolvedScene, Scene};
use serde_json::{Map, Value};

/// Hex digits of the sha256 kept in a job id: 48 bits, so a collision among 10⁵ jobs has
/// probability ~10⁻⁵.
pub const ID_HEX_DIGITS: usize = 12;

/// The resolved default scene as it was when ids were introduced (flat JSON). A job's id hashes
/// only the keys whose value differs from this baseline, so a scene key added later with a
/// default leaves every existing id unchanged, while changing a default in the core (which
/// changes physics) changes the ids of the jobs that relied on it. A key missing here is
/// compared with the core's current default; `tests::baseline_covers_every_scene_key` asks for
/// it to be added with the default it was introduced with.
pub const ID_BASELINE: &str = include_str!("../id_baseline.json");

fn baseline() -> &'static Map<String, Value> {
    static BASELINE: std::sync::OnceLock<Map<String, Value>> = std::sync::OnceLock::new();
    BASELINE.get_or_init(|| {
        let mut map: Map<String, Value> =
            serde_json::from_str(ID_BASELINE).expect("id_baseline.json is a JSON object");
        if let Ok(current) = Scene::default().resolve() {
            if let Value::Object(defaults) = current.to_flat_json() {
                for (k, v) in defaults {
                    map.entry(k).or_insert(v);
                }
            }
        }
        map
    })
}

/// A job's id: sha256 of the canonical resolved scene, without the keys outside the id and without
/// the keys equal to [`ID_BASELINE`] (an injective reduction: two scenes that differ in any key
/// still differ in what is hashed).
pub fn job_id(scene: &ResolvedScene) -> String {
    let v: Value = serde_json::from_str(&scene.canonical_json()).expect("canonical JSON parses");
    id_of_scene_json(v)
}

/// The job id of a scene in its flat JSON form (the content of a job's `scene.json`): what
/// [`job_id`] computes, so a reader can check that a `scene.json` still names its folder.
pub fn id_of_scene_json(mut v: Value) -> String {
    if let Some(map) = v.as_object_mut() {
        for k in durian_core::scene::keys_outside_id() {
            map.remove(k);
        }
        let base = baseline();
        map.retain(|k, val| base.get(k) != Some(val));
    }
    // Keys stay sorted (serde_json maps are BTreeMaps here), so the text is canonical.
    let text = serde_json::to_string(&v).expect("JSON serializes");
    let mut id = sha256_hex(text.as_bytes());
    id.truncate(ID_HEX_DIGITS);
    id
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::tests::{plan, SMALL};
    use crate::Plan;

    #[test]
    fn run_settings_and_description_do_not_change_ids() {
        let a = plan(&format!("{SMALL}[axes]\nphi = [0.85, 0.9]\n"));
        let b = plan(&format!(
            "description = \"x\"\n{SMALL}[run]\ncheckpoint_wall = 5\n[axes]\nphi = [0.85, 0.9]\n"
        ));
        let ids = |p: &Plan| p.jobs.iter().map(|j| j.id.clone()).collect::<Vec<_>>();
        assert_eq!(ids(&a), ids(&b));
    }

    #[test]
    fn physics_changes_ids_and_defaults_do_not() {
        let a = plan(&format!("{SMALL}[axes]\nphi = [0.85]\n"));
        let b = plan(&format!("{SMALL}k = 1.0\n[axes]\nphi = [0.85]\n"));
        let c = plan(&format!("{SMALL}k = 2.0\n[axes]\nphi = [0.85]\n"));
        assert_eq!(
            a.jobs[0].id, b.jobs[0].id,
            "writing a default is the same physics"
        );
        assert_ne!(a.jobs[0].id, c.jobs[0].id);
    }

    #[test]
    fn baseline_covers_every_scene_key() {
        let base: Map<String, Value> = serde_json::from_str(ID_BASELINE).unwrap();
        // Keys outside the id need no frozen default: they are never hashed.
        let hashed = durian_core::scene::SCENE_REFERENCE
            .iter()
            .filter(|d| d.id == durian_core::scene::IdRole::Physics)
            .map(|d| d.key);
        for k in hashed {
            assert!(
                base.contains_key(k),
                "scene key `{k}` is not in crates/sweep/src/id_baseline.json: add it with the \
                 default it was introduced with, so existing job ids stay valid"
            );
        }
    }
}
