//! A running job's growing tables as append-only row streams (`<stem>.rows`): a job appends the
//! rows it took since its last checkpoint, fsyncs, and only then writes the checkpoint, which
//! records how many rows of each stream it covers; a resume truncates each stream to that
//! count. So neither a job's memory nor its checkpoints grow with its length, and the Parquet
//! tables are written once, from the streams, when the job is done.
//!
//! Format: the line `durian-rows 1`, the column count as a little-endian `u32`, then the rows,
//! each that many little-endian `f64`. A torn last row (a kill mid-append) is ignored.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::Path;

const MAGIC: &[u8] = b"durian-rows 1\n";
const HEADER: u64 = MAGIC.len() as u64 + 4;

fn bad(path: &Path, what: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("{}: {what}", path.display()),
    )
}

fn check_header(path: &Path, file: &mut File, ncols: usize) -> io::Result<()> {
    let mut head = vec![0u8; HEADER as usize];
    file.seek(SeekFrom::Start(0))?;
    file.read_exact(&mut head)
        .map_err(|_| bad(path, "not a row stream (short header)"))?;
    if &head[..MAGIC.len()] != MAGIC {
        return Err(bad(path, "not a row stream (bad header)"));
    }
    let n = u32::from_le_bytes(head[MAGIC.len()..].try_into().expect("4 bytes"));
    if n as usize != ncols {
        return Err(bad(path, &format!("rows of {n} columns, expected {ncols}")));
    }
    Ok(())
}

fn row_bytes(ncols: usize) -> u64 {
    8 * ncols as u64
}

/// Whole rows in the stream at `path` (0 if it does not exist).
pub fn count(path: &Path, ncols: usize) -> io::Result<u64> {
    let mut file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let len = file.metadata()?.len();
    if len == 0 {
        return Ok(0);
    }
    check_header(path, &mut file, ncols)?;
    Ok((len.saturating_sub(HEADER)) / row_bytes(ncols))
}

/// Appends `rows` (each of `ncols` values) to the stream at `path`, creating it, and
/// fsyncs; returns the rows it now holds.
pub fn append(path: &Path, ncols: usize, rows: &[Vec<f64>]) -> io::Result<u64> {
    let have = count(path, ncols)?;
    let mut file = OpenOptions::new()
        .create(true)
        .write(true)
        .truncate(false)
        .open(path)?;
    if file.metadata()?.len() < HEADER {
        file.set_len(0)?;
        file.write_all(MAGIC)?;
        file.write_all(&(ncols as u32).to_le_bytes())?;
    }
    // Past the last whole row: a torn row of a killed append is overwritten.
    file.seek(SeekFrom::Start(HEADER + have * row_bytes(ncols)))?;
    let mut buf = Vec::with_capacity(rows.len() * ncols * 8);
    for row in rows {
        if row.len() != ncols {
            return Err(bad(
                path,
                &format!("a row of {} values, expected {ncols}", row.len()),
            ));
        }
        for v in row {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    file.write_all(&buf)?;
    let total = have + rows.len() as u64;
    file.set_len(HEADER + total * row_bytes(ncols))?;
    file.sync_all()?;
    Ok(total)
}

/// Cuts the stream at `path` to its first `rows` rows (removing it for 0); `false` if it
/// holds fewer (the stream does not match the checkpoint that asks for them).
pub fn truncate(path: &Path, ncols: usize, rows: u64) -> io::Result<bool> {
    if rows == 0 {
        return match std::fs::remove_file(path) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
            _ => Ok(true),
        };
    }
    if count(path, ncols)? < rows {
        return Ok(false);
    }
    let file = OpenOptions::new().write(true).open(path)?;
    file.set_len(HEADER + rows * row_bytes(ncols))?;
    file.sync_all()?;
    Ok(true)
}

/// The first `limit` (default: all) whole rows of the stream at `path`.
pub fn read(path: &Path, ncols: usize, limit: Option<u64>) -> io::Result<Vec<Vec<f64>>> {
    let n = count(path, ncols)?.min(limit.unwrap_or(u64::MAX));
    if n == 0 {
        return Ok(Vec::new());
    }
    let mut file = File::open(path)?;
    file.seek(SeekFrom::Start(HEADER))?;
    let mut buf = vec![0u8; (n * row_bytes(ncols)) as usize];
    file.read_exact(&mut buf)?;
    Ok(buf
        .chunks_exact(ncols * 8)
        .map(|row| {
            row.chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn append_truncate_read_round_trip_bit_exact() {
        let dir = std::env::temp_dir().join(format!("durian-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.rows");
        let _ = std::fs::remove_file(&p);
        assert_eq!(count(&p, 3).unwrap(), 0);
        let a = vec![
            vec![1.0, 1.0 / 3.0, -0.0],
            vec![f64::MIN_POSITIVE, 2.0, 3.0],
        ];
        assert_eq!(append(&p, 3, &a).unwrap(), 2);
        assert_eq!(append(&p, 3, &[vec![7.0, 8.0, 9.0]]).unwrap(), 3);
        let back = read(&p, 3, None).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[0][1].to_bits(), (1.0f64 / 3.0).to_bits());
        assert_eq!(back[0][2].to_bits(), (-0.0f64).to_bits());
        // A torn row (a kill mid-append) is not a row, and the next append replaces it.
        let mut f = OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(&[1, 2, 3]).unwrap();
        drop(f);
        assert_eq!(count(&p, 3).unwrap(), 3);
        assert_eq!(append(&p, 3, &[vec![4.0, 5.0, 6.0]]).unwrap(), 4);
        assert_eq!(read(&p, 3, None).unwrap()[3], vec![4.0, 5.0, 6.0]);
        assert!(truncate(&p, 3, 2).unwrap());
        assert_eq!(read(&p, 3, None).unwrap(), a);
        assert!(!truncate(&p, 3, 5).unwrap(), "fewer rows than asked for");
        assert!(count(&p, 4).is_err(), "wrong column count");
        assert!(truncate(&p, 3, 0).unwrap());
        assert!(!p.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
