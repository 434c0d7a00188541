//! The one way a scene enters durian from a person: a scene file plus `--set KEY=VALUE`
//! overrides ([`Scene::load`]); `durian run`, `durian scene`, `durian accuracy` and the fuzz
//! tests all go through it. Errors are typed ([`LoadError`]): whether the file or an override is
//! to blame is decided from the keys the error is about, never from its words.

use super::{size_partners, table_to_json, Scene, SceneError};
use crate::input::{read_input_file, toml_error};
use std::path::{Path, PathBuf};

/// Why a scene file with its overrides does not make a scene.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file cannot be read, is not TOML, sets no key, or is a sweep file.
    #[error("{}: {message}", path.display())]
    File {
        /// The scene file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An override is malformed.
    #[error("--set {message}")]
    Set {
        /// What is wrong, starting with the override.
        message: String,
    },
    /// The scene the file and overrides make is invalid.
    #[error("{}: {error}", if *from_set { "--set".to_string() } else { path.display().to_string() })]
    Scene {
        /// The scene file.
        path: PathBuf,
        /// Whether a key the error is about was given with `--set` (then it is blamed, not
        /// the file).
        from_set: bool,
        /// The scene error.
        error: SceneError,
    },
}

impl LoadError {
    /// A scene error of the file at `path` with overrides `sets`, blamed on `--set` when one of
    /// the keys it is about was overridden. Also for the errors of [`Scene::resolve`].
    pub fn scene(path: &Path, sets: &[String], error: SceneError) -> LoadError {
        let set_keys: Vec<&str> = sets
            .iter()
            .filter_map(|s| s.split_once('=').map(|(k, _)| k.trim()))
            .collect();
        let from_set = error.keys().iter().any(|k| set_keys.contains(k));
        LoadError::Scene {
            path: path.to_path_buf(),
            from_set,
            error,
        }
    }
}

impl Scene {
    /// Reads the scene file at `path` (a flat table, or one under `[scene]`), applies the
    /// `--set KEY=VALUE` overrides in order (values in TOML syntax; a bare word is a string) and
    /// validates the result. An override of one size key (`n`, `box_size`, `init`) replaces
    /// the others.
    pub fn load(path: &Path, sets: &[String]) -> Result<Scene, LoadError> {
        let file_error = |message: String| LoadError::File {
            path: path.to_path_buf(),
            message,
        };
        let text = read_input_file(path, "scene file").map_err(file_error)?;
        let table = parse_table(&text).map_err(file_error)?;
        let mut table = table;
        for s in sets {
            let (key, value) = s.split_once('=').ok_or_else(|| LoadError::Set {
                message: format!("{s}: expected KEY=VALUE"),
            })?;
            let parsed: toml::Table = format!("v = {value}")
                .parse()
                .or_else(|_| format!("v = \"{value}\"").parse())
                .map_err(|e: toml::de::Error| LoadError::Set {
                    message: format!("{key}: {}", e.message()),
                })?;
            for other in size_partners(key.trim()) {
                table.remove(*other);
            }
            table.insert(key.trim().to_string(), parsed["v"].clone());
        }
        let scene = |e| LoadError::scene(path, sets, e);
        Scene::from_json_value(table_to_json(&table).map_err(scene)?).map_err(scene)
    }

    /// Parses a scene from TOML text (a flat table, or one under `[scene]`), then validates it:
    /// [`Scene::load`] without a file or overrides, for tests and fuzzing of the same path.
    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        let table = parse_table(text).map_err(SceneError::Parse)?;
        Scene::from_json_value(table_to_json(&table)?)
    }
}

/// The scene table of a scene file's text: TOML, not empty, not a sweep file, unwrapped from
/// `[scene]`. The message says what to fix (without the path, which the caller adds).
fn parse_table(text: &str) -> Result<toml::Table, String> {
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("invalid TOML at {}", toml_error(text, &e)))?;
    if table.is_empty() {
        return Err(
            "the scene file sets no key (only comments); write at least one, \
                    e.g. phi = 0.85 (`durian scene --explain` lists them)"
                .into(),
        );
    }
    if ["base", "axes", "grid"]
        .iter()
        .any(|k| table.contains_key(*k))
    {
        return Err(
            "this is a sweep file ([base], [axes] or [[grid]]), not a scene: run it with \
             `durian sweep run`"
                .into(),
        );
    }
    match table.get("scene") {
        Some(toml::Value::Table(inner)) if table.len() == 1 => {
            if inner.is_empty() {
                // `[scene]` alone (or `scene = {}`) would run a job of defaults.
                return Err(
                    "the [scene] table sets no key; write at least one, e.g. phi = 0.85 \
                            (`durian scene --explain` lists them)"
                        .into(),
                );
            }
            Ok(inner.clone())
        }
        _ => Ok(table),
    }
}
