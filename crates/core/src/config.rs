//! Configuration files: positions, radii, box and Lees–Edwards offset, as plain JSON.
//!
//! The format a run starts from (`init = { file = "..." }`) and the one it ends with
//! (`final.json`), so a run can start from another's end:
//!
//! ```json
//! { "format": "durian-configuration-1", "lx": 75.1, "ly": 75.1, "strain": 0.0,
//!   "offset": 0.0, "x": [..], "y": [..], "r": [..], "vx": [..], "vy": [..] }
//! ```
//! Lengths in small radii; `offset` is the y-shift of the image at x + lx; `vx`, `vy` (optional on
//! input) are full velocities in b/k time units.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format tag written into every configuration file.
pub const FORMAT: &str = "durian-configuration-1";

/// A configuration as stored on disk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Configuration {
    /// Always [`FORMAT`].
    pub format: String,
    /// Box width along x.
    pub lx: f64,
    /// Box height along y.
    pub ly: f64,
    /// Accumulated strain (informational; the run's own strain starts at 0).
    #[serde(default)]
    pub strain: f64,
    /// Lees–Edwards offset in [0, ly).
    #[serde(default)]
    pub offset: f64,
    /// Centre x of each bubble.
    pub x: Vec<f64>,
    /// Centre y of each bubble.
    pub y: Vec<f64>,
    /// Radius of each bubble.
    pub r: Vec<f64>,
    /// Velocity x (optional on input).
    #[serde(default)]
    pub vx: Vec<f64>,
    /// Velocity y (optional on input).
    #[serde(default)]
    pub vy: Vec<f64>,
}

/// Why a configuration file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read configuration {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the expected shape.
    #[error("configuration {path} is malformed: {message}")]
    Parse {
        /// The path.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A field has a bad value.
    #[error("configuration key `{key}` is invalid: {message}")]
    Invalid {
        /// The field.
        key: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
}

impl Configuration {
    /// Reads and validates a configuration file.
    pub fn load(path: &Path) -> Result<Configuration, ConfigError> {
        use std::io::Read;
        // 10⁷ bubbles take about 1 GB of JSON; anything larger (or /dev/zero) is refused unread.
        const MAX_BYTES: u64 = 2 << 30;
        let io_err = |source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        };
        // Checked before opening: a FIFO would block the open, a device stream for ever, and a
        // huge file should be refused without reading gigabytes first.
        let meta = std::fs::metadata(path).map_err(io_err)?;
        if !meta.is_file() {
            return Err(ConfigError::Parse {
                path: path.display().to_string(),
                message: "not a regular file (a directory, device, FIFO or socket)".into(),
            });
        }
        if meta.len() > MAX_BYTES {
            return Err(ConfigError::Parse {
                path: path.display().to_string(),
                message: format!("{} bytes, larger than {MAX_BYTES}", meta.len()),
            });
        }
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io_err)?
            .take(MAX_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(io_err)?;
        if bytes.len() as u64 > MAX_BYTES {
            return Err(ConfigError::Parse {
                path: path.display().to_string(),
                message: format!("larger than {MAX_BYTES} bytes"),
            });
        }
        let c: Configuration = serde_json::from_slice(&bytes).map_err(|e| ConfigError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks lengths, finiteness and ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, message: String| Err(ConfigError::Invalid { key, message });
        if self.format != FORMAT {
            return bad(
                "format",
                format!("expected \"{FORMAT}\", got \"{}\"", self.format),
            );
        }
        let n = self.x.len();
        if n < 2 {
            return bad("x", format!("at least 2 bubbles needed, got {n}"));
        }
        if self.y.len() != n || self.r.len() != n {
            return bad(
                "y",
                format!(
                    "x, y, r must have equal lengths ({n}, {}, {})",
                    self.y.len(),
                    self.r.len()
                ),
            );
        }
        if !(self.vx.is_empty() && self.vy.is_empty()) && (self.vx.len() != n || self.vy.len() != n)
        {
            return bad("vx", format!("vx and vy must be absent or have length {n}"));
        }
        let r_max = self.r.iter().cloned().fold(0.0, f64::max);
        for (key, v) in [("lx", self.lx), ("ly", self.ly)] {
            if !(v.is_finite() && v > 4.0 * r_max && v <= 1e6) {
                return bad(
                    key,
                    format!("{v}: allowed (4·r_max = {}, 1e6]", 4.0 * r_max),
                );
            }
        }
        if !(self.offset.is_finite() && self.strain.is_finite()) {
            return bad("offset", "offset and strain must be finite".into());
        }
        for (key, vals) in [
            ("x", &self.x),
            ("y", &self.y),
            ("vx", &self.vx),
            ("vy", &self.vy),
        ] {
            if let Some(k) = vals.iter().position(|v| !v.is_finite()) {
                return bad(key, format!("entry {k} is not finite"));
            }
        }
        // Positions far outside the box cannot be brought back without losing their digits.
        for (key, vals, l) in [("x", &self.x, self.lx), ("y", &self.y, self.ly)] {
            if let Some(k) = vals.iter().position(|v| v.abs() > 1e3 * l) {
                return bad(
                    key,
                    format!("entry {k} = {}: allowed within 1000 box lengths", vals[k]),
                );
            }
        }
        if let Some(k) = self
            .r
            .iter()
            .position(|v| !(v.is_finite() && *v > 0.0 && *v <= 100.0))
        {
            return bad("r", format!("entry {k} = {}: allowed (0, 100]", self.r[k]));
        }
        Ok(())
    }

    /// Packing fraction of this configuration.
    pub fn phi(&self) -> f64 {
        self.r
            .iter()
            .map(|r| std::f64::consts::PI * r * r)
            .sum::<f64>()
            / (self.lx * self.ly)
    }

    /// Writes the configuration atomically (temp file, fsync, rename).
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_vec(self).map_err(std::io::Error::other)?;
        write_atomic(path, &text)
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder, fsynced and renamed,
/// so a crash leaves either the old file or the new one, never half of one: the contract's one
/// atomic write (`durian_contract::atomic`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    durian_contract::atomic::write(path, bytes)
}
