//! Why a sweep was refused or stopped: one enum, each variant carrying what a person needs to fix
//! it (the file, the key, the value, the path). Input errors ([`SweepError::is_input`]) mean the
//! sweep file or the command line is wrong and nothing was written.

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file could not be read or is not valid TOML.
    #[error("{path}: {message}")]
    File {
        /// The sweep file.
        path: PathBuf,
        /// What went wrong (I/O or TOML syntax).
        message: String,
    },
    /// A key or value of the sweep file is wrong; `at` names it (`axes.phi`, `base.n`, …).
    #[error("sweep file: `{at}`: {message}")]
    Spec {
        /// Dotted location in the file.
        at: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The grid expands to no job at all.
    #[error("the sweep expands to no job: {0}")]
    EmptyGrid(String),
    /// The grid expands to more jobs than [`crate::MAX_JOBS`].
    #[error("the sweep expands to {count} jobs, more than the limit of {limit}; split it into several sweep files or use coarser axes")]
    TooManyJobs {
        /// Jobs the grid would make (saturating).
        count: u128,
        /// The limit.
        limit: usize,
    },
    /// One grid point is not a valid scene.
    #[error("grid point {point} is not a valid scene: {error}")]
    InvalidPoint {
        /// The point, as `key=value` pairs.
        point: String,
        /// The scene's own error (names the key and the allowed range).
        error: durian_core::SceneError,
    },
    /// A command-line argument is wrong (shard, job selector, interval).
    #[error("{0}")]
    Usage(String),
    /// The results folder belongs to another sweep file with the same stem.
    #[error(
        "{results} belongs to the sweep file {recorded}, not {given} (same name `{sweep}`, \
         different plan); give this one its own results root with --results, or rename one of the files"
    )]
    ForeignResults {
        /// The results folder.
        results: PathBuf,
        /// The sweep file its manifest records.
        recorded: String,
        /// The sweep file given now.
        given: String,
        /// The shared stem.
        sweep: String,
    },
    /// A results folder's own record (its manifest, its `jobs/` folder) cannot be read; the
    /// message says what was being done and why.
    #[error("{0}")]
    Results(String),
    /// Reading or writing under the results folder failed (full disk, permissions, …).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
}

impl SweepError {
    /// Whether the error is in the user's input (sweep file or arguments): exit code 2, and
    /// nothing was written.
    pub fn is_input(&self) -> bool {
        !matches!(self, SweepError::Io { .. } | SweepError::Results(_))
    }

    /// Shorthand for a spec error at a dotted location.
    pub(crate) fn spec(at: impl Into<String>, message: impl Into<String>) -> Self {
        SweepError::Spec {
            at: at.into(),
            message: message.into(),
        }
    }

    /// Shorthand for an I/O error on a path.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SweepError::Io {
            path: path.into(),
            source,
        }
    }
}
