//! "Did you mean": the nearest name to a mistyped one (a top-level key, a sweep file of the same
//! folder), and the message for a scene file given where a sweep file belongs.

use durian_core::scene::SCENE_KEYS;
use std::path::{Path, PathBuf};

/// The message for a scene file given as a sweep file: scene keys at the top level (or a
/// `[scene]` table) and none of `[base]`, `[axes]`, `[[grid]]`. `None` for anything else.
pub(super) fn scene_file_hint(table: &toml::Table) -> Option<String> {
    if ["base", "axes", "grid"]
        .iter()
        .any(|k| table.contains_key(*k))
    {
        return None;
    }
    let scene_keys =
        table.contains_key("scene") || table.keys().any(|k| SCENE_KEYS.contains(&k.as_str()));
    scene_keys.then(|| {
        "this is a scene file (scene keys at the top level, no [base], [axes] or [[grid]]), not \
         a sweep: run it with `durian run`, or put its keys under [base] and the swept ones \
         under [axes]"
            .to_string()
    })
}

/// The candidate nearest to `word` by edit distance, when it is plausibly a typo of it (as
/// `durian_core::scene::suggest_key` judges scene keys: at most 2 edits, or a third of the
/// candidate's length).
pub(super) fn nearest<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::levenshtein(word, c), c))
        .min()
        .filter(|(d, c)| *d > 0 && *d <= 2.max(c.chars().count() / 3))
        .map(|(_, c)| c)
}

/// For a sweep file that does not exist, the sweep file (`*.toml`) of the same folder whose
/// name is nearest to it: `sweeps/quick.toml` for `sweeps/quik.toml`.
pub(super) fn suggest_sweep_file(path: &Path) -> Option<PathBuf> {
    let stem = path.file_stem()?.to_str()?;
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let stems: Vec<String> = std::fs::read_dir(folder)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .filter_map(|p| Some(p.file_stem()?.to_str()?.to_string()))
        .collect();
    let best = nearest(stem, stems.iter().map(String::as_str))?;
    Some(path.with_file_name(format!("{best}.toml")))
}

#[cfg(test)]
mod tests {
    use crate::SweepSpec;

    #[test]
    fn a_missing_sweep_file_names_the_nearest_of_its_folder() {
        let d = tempfile::tempdir().unwrap();
        let sweeps = d.path().join("sweeps");
        std::fs::create_dir(&sweeps).unwrap();
        for f in ["quick.toml", "fig2_4.toml", "notes.txt"] {
            std::fs::write(sweeps.join(f), "[base]\nphi = 0.8\n").unwrap();
        }
        let err = |name: &str| {
            SweepSpec::from_path(&sweeps.join(name))
                .unwrap_err()
                .to_string()
        };
        let e = err("quik.toml");
        assert!(e.contains("cannot read sweep file"), "{e}");
        let want = format!("(did you mean `{}`?)", sweeps.join("quick.toml").display());
        assert!(e.ends_with(&want), "{e}");
        assert!(err("fig2_5.toml").contains("fig2_4.toml`?)"));
        // Nothing near: no guess; a text file is no sweep file.
        assert!(!err("collapse.toml").contains("did you mean"));
        assert!(!err("note.toml").contains("did you mean"));
    }
}
