//! The one error type of `durian-collect`: every variant names the file, column, row or key at
//! fault so a failed `collect` says what to look at without a debugger.

use std::path::PathBuf;

/// Everything that can go wrong while reading job folders, computing averages or writing tables.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// An operating-system I/O call failed on `path`.
    #[error("{path}: {source}")]
    Io {
        /// File or folder the call was about.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The parquet crate refused to read or write `path`.
    #[error("{path}: parquet: {source}")]
    Parquet {
        /// Table being read or written.
        path: PathBuf,
        /// Underlying error.
        source: parquet::errors::ParquetError,
    },
    /// The arrow crate refused to build a batch for `path` (e.g. columns of unequal length).
    #[error("{path}: arrow: {source}")]
    Arrow {
        /// Table being read or written.
        path: PathBuf,
        /// Underlying error.
        source: arrow_schema::ArrowError,
    },
    /// Planned jobs are missing, unfinished or damaged, and `partial` was not asked for.
    #[error(
        "{} of the {planned} jobs of the plan cannot be averaged:\n  {}\nrun `durian sweep run` on the sweep file to finish or redo them, or pass --partial to collect the others (the tables then list these)",
        jobs.len(),
        jobs.join("\n  ")
    )]
    Incomplete {
        /// Jobs in the plan.
        planned: usize,
        /// Each job not usable, `<folder>: <reason>`.
        jobs: Vec<String>,
    },
    /// A JSON file (scene, status, summary, manifest) could not be parsed.
    #[error("{path}: invalid JSON: {source}")]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// Underlying error.
        source: serde_json::Error,
    },
    /// A value to be written is NaN or infinite; tables never hold non-finite numbers.
    #[error(
        "{}column `{column}` row {row}: value {value} is not finite; tables never store NaN/inf",
        job.as_ref().map(|j| format!("job {j}: ")).unwrap_or_default()
    )]
    NonFinite {
        /// The job the row belongs to, when the table has a `job` column (look in its folder).
        job: Option<String>,
        /// Column name.
        column: String,
        /// Zero-based row index.
        row: usize,
        /// The offending value.
        value: f64,
    },
    /// A row or column does not have the length the column list implies.
    #[error("{what}: expected {expected} values, got {got}")]
    Shape {
        /// Which row or column is malformed.
        what: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// Two columns were given the same name.
    #[error("column `{0}` appears twice; column names must be unique")]
    DuplicateColumn(String),
    /// A requested column is not in the table.
    #[error("{path}: no column `{column}` (has: {available})")]
    MissingColumn {
        /// Table read.
        path: PathBuf,
        /// Requested column.
        column: String,
        /// Comma-separated list of the columns that exist.
        available: String,
    },
    /// A column exists but has a type this crate cannot read as asked.
    #[error("{path}: column `{column}` has type {found}, expected {expected}")]
    ColumnType {
        /// Table read.
        path: PathBuf,
        /// Column name.
        column: String,
        /// Arrow type found.
        found: String,
        /// What the caller asked for.
        expected: &'static str,
    },
    /// A column holds nulls where a value is required.
    #[error("{path}: column `{column}` row {row} is null")]
    Null {
        /// Table read.
        path: PathBuf,
        /// Column name.
        column: String,
        /// Zero-based row index.
        row: usize,
    },
    /// A job's JSON file lacks a key the data contract promises, or has it with the wrong type.
    #[error("{path}: key `{key}` missing or not {expected}")]
    BadKey {
        /// The JSON file.
        path: PathBuf,
        /// The key.
        key: String,
        /// The type that was expected.
        expected: &'static str,
    },
    /// A sweep file whose results folder does not exist yet: nothing was run.
    #[error(
        "{path}: no results yet (no `jobs/` inside): run the sweep first, `durian sweep run {sweep}` \
         (or pass --results if its results live under another root)",
        path = .path.display(), sweep = .sweep.display()
    )]
    NotRunYet {
        /// The results folder looked for.
        path: PathBuf,
        /// The sweep file given.
        sweep: PathBuf,
    },
    /// The input to `collect` is neither a sweep file nor a results folder with a `jobs/` folder.
    #[error("{path}: not a results folder (no `jobs/` inside); pass results/<sweep>/ or sweeps/<sweep>.toml")]
    NotAResultsDir {
        /// Path given.
        path: PathBuf,
    },
    /// An argument (exponent, φ_J, bootstrap count, …) is out of its valid range.
    #[error("invalid {name}: {reason}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// What is wrong and what would be right.
        reason: String,
    },
}

impl CollectError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
