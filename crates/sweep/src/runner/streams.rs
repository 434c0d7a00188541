//! A job's growing tables on disk (issue 29 F5): the rows a simulation takes are appended to
//! `<stem>.rows` before each checkpoint, which records how many rows it covers; a resume cuts
//! the streams back to that count, and the finished job writes its tables once, from them.
//! The stream format is the contract's ([`durian_contract::rows`]).

use super::job::write_json;
use super::JobWriter;
use crate::error::SweepError;
use crate::io;
use crate::layout::{self, JobDir};
use durian_core::Simulation;
use std::path::PathBuf;

/// The append-only stream of a growing table (`series.rows`, `steps.rows`).
pub(super) fn stream_path(dir: &JobDir, stem: &str) -> PathBuf {
    dir.file(&format!("{stem}{}", layout::ROWS_SUFFIX))
}

/// The table file of a stem: `series.parquet` for the series, `<stem>.parquet` otherwise.
pub(super) fn table_path(dir: &JobDir, stem: &str) -> PathBuf {
    if stem == "series" {
        dir.file(layout::SERIES_FILE)
    } else {
        dir.file(&format!("{stem}.parquet"))
    }
}

/// The row count `streamed` records for `stem` (0 for a stream it does not list).
pub(super) fn streamed_rows(streamed: &[(String, u64)], stem: &str) -> u64 {
    streamed.iter().find(|(s, _)| s == stem).map_or(0, |e| e.1)
}

/// Sets the row count of `stem` in `streamed`.
pub(super) fn set_streamed(streamed: &mut Vec<(String, u64)>, stem: &str, rows: u64) {
    match streamed.iter_mut().find(|(s, _)| s == stem) {
        Some(e) => e.1 = rows,
        None => streamed.push((stem.to_string(), rows)),
    }
}

/// Appends the rows `sim` took since the last call to the job's streams (fsynced) and records
/// their new lengths in `streamed`. Called before a checkpoint is written, so the checkpoint
/// covers exactly the rows on disk and holds none itself.
pub(super) fn stream_rows(
    dir: &JobDir,
    sim: &mut Simulation,
    streamed: &mut Vec<(String, u64)>,
) -> Result<(), SweepError> {
    for (stem, columns, rows) in sim.drain_rows() {
        let path = stream_path(dir, stem);
        let total = durian_contract::rows::append(&path, columns.len(), &rows)
            .map_err(|e| SweepError::io(&path, e))?;
        set_streamed(streamed, stem, total);
    }
    Ok(())
}

/// Cuts the job's streams to the lengths a checkpoint records (a stream it does not list to
/// nothing); `Ok(false)` if one holds fewer rows than recorded: the checkpoint cannot be used.
pub(super) fn cut_streams(
    dir: &JobDir,
    sim: &Simulation,
    streamed: &[(String, u64)],
) -> Result<bool, SweepError> {
    for (stem, columns, _) in sim.pending_rows() {
        let want = streamed_rows(streamed, stem);
        let path = stream_path(dir, stem);
        if !durian_contract::rows::truncate(&path, columns.len(), want)
            .map_err(|e| SweepError::io(&path, e))?
        {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Removes every stream of the job (a fresh start, or after it is done).
pub(super) fn remove_streams(dir: &JobDir) -> Result<(), SweepError> {
    let entries = match std::fs::read_dir(&dir.path) {
        Ok(e) => e,
        Err(e) => return Err(SweepError::io(&dir.path, e)),
    };
    for entry in entries.flatten() {
        if entry
            .file_name()
            .to_string_lossy()
            .ends_with(layout::ROWS_SUFFIX)
        {
            std::fs::remove_file(entry.path()).map_err(|e| SweepError::io(entry.path(), e))?;
        }
    }
    Ok(())
}

/// Writes the job's tables: the streamed ones (`series.parquet`, `steps.parquet`) from their
/// streams, which [`stream_rows`] has just brought up to date, the tables of switched-on
/// measurements (`corr.parquet`, `dv_hist.parquet`), and pending snapshots.
pub(super) fn write_tables(
    writer: &dyn JobWriter,
    dir: &JobDir,
    sim: &mut Simulation,
    streamed: &[(String, u64)],
) -> Result<(), SweepError> {
    for (stem, columns, _) in sim.pending_rows() {
        let n = streamed_rows(streamed, stem);
        let stream = stream_path(dir, stem);
        let rows = durian_contract::rows::read(&stream, columns.len(), Some(n))
            .map_err(|e| SweepError::io(&stream, e))?;
        let path = table_path(dir, stem);
        io::write_atomic_with(&path, |tmp| {
            writer.write_series(tmp, sim.scene(), columns, &rows)
        })
        .map_err(|e| SweepError::io(path, e))?;
    }
    for (stem, columns, rows) in sim.extra_tables() {
        let path = table_path(dir, stem);
        io::write_atomic_with(&path, |tmp| {
            writer.write_series(tmp, sim.scene(), columns, &rows)
        })
        .map_err(|e| SweepError::io(path, e))?;
    }
    write_snapshots(dir, sim)
}

/// Writes the snapshots taken since the last call as `snapshots/snap_NNNNN.json`. Called after
/// a checkpoint is safe, which still holds the pending snapshots: a crash in between rewrites
/// them.
pub(super) fn write_snapshots(dir: &JobDir, sim: &mut Simulation) -> Result<(), SweepError> {
    let snaps = sim.drain_snapshots();
    if !snaps.is_empty() {
        let sdir = dir.file(layout::SNAPSHOTS_DIR);
        std::fs::create_dir_all(&sdir).map_err(|e| SweepError::io(&sdir, e))?;
        for (k, conf) in snaps {
            write_json(&sdir.join(format!("snap_{k:05}.json")), &conf)?;
        }
    }
    Ok(())
}
