//! Reading the small text files a person writes (scene and sweep files): bounded in size, UTF-8,
//! and not empty. A device or a huge file is refused after reading one byte past the limit, so
//! `durian scene /dev/zero` fails at once instead of filling memory.

use std::io::Read;
use std::path::Path;

/// Largest scene or sweep file, bytes (1 MiB; the shipped ones are under 4 KiB).
pub const MAX_INPUT_BYTES: u64 = 1 << 20;

/// Reads a scene or sweep file (`what` says which, for messages) as UTF-8 text of at most
/// [`MAX_INPUT_BYTES`], refusing one with nothing but whitespace. The error says why, without
/// the path (the caller adds it).
pub fn read_input_file(path: &Path, what: &str) -> Result<String, String> {
    // Opening a FIFO with no writer blocks forever: refuse it before opening. (A device such as
    // /dev/zero opens at once and is refused by the size bound below.)
    if let Ok(meta) = std::fs::metadata(path) {
        use std::os::unix::fs::FileTypeExt;
        let ty = meta.file_type();
        if ty.is_fifo() || ty.is_socket() {
            return Err(format!(
                "{what} is a FIFO or socket, not a file; write the text to a file and give that"
            ));
        }
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read {what}: {e}"))?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read {what}: {e}"))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(format!(
            "{what} is larger than the limit of {} KiB for scene and sweep files",
            MAX_INPUT_BYTES / 1024
        ));
    }
    let text = String::from_utf8(bytes).map_err(|_| format!("{what} is not UTF-8 text"))?;
    if text.trim().is_empty() {
        return Err(format!(
            "{what} is empty; write at least one key (`durian scene --explain` lists them)"
        ));
    }
    Ok(text)
}

/// A TOML syntax error as `line L, column C: what` (1-based), from the error's byte span in
/// `text`; the bare message when the error has no span.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let before = &text.as_bytes()[..span.start.min(text.len())];
            let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
            let line_start = before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |i| i + 1);
            let column = String::from_utf8_lossy(&before[line_start..])
                .chars()
                .count()
                + 1;
            format!("line {line}, column {column}: {}", e.message().trim_end())
        }
        None => e.message().trim_end().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_errors_say_where() {
        let text = "phi = 0.8\nshear_rate = = 1\n";
        let e = text.parse::<toml::Table>().unwrap_err();
        let msg = toml_error(text, &e);
        assert!(msg.starts_with("line 2, column 14: "), "{msg}");
    }

    #[test]
    fn devices_big_empty_and_binary_files_are_refused() {
        let e = read_input_file(Path::new("/dev/zero"), "scene file").unwrap_err();
        assert!(e.contains("larger than the limit of 1024 KiB"), "{e}");
        let e = read_input_file(Path::new("/dev/null"), "scene file").unwrap_err();
        assert!(e.contains("scene file is empty"), "{e}");
        let dir = std::env::temp_dir().join(format!("durian-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.toml");
        std::fs::write(&p, " \n\t\n").unwrap();
        assert!(read_input_file(&p, "s").unwrap_err().contains("empty"));
        std::fs::write(&p, b"phi = \xff").unwrap();
        assert!(read_input_file(&p, "s").unwrap_err().contains("UTF-8"));
        std::fs::write(&p, vec![b'#'; MAX_INPUT_BYTES as usize]).unwrap();
        assert!(
            read_input_file(&p, "s").is_ok(),
            "exactly the limit is allowed"
        );
        std::fs::write(&p, vec![b'#'; MAX_INPUT_BYTES as usize + 1]).unwrap();
        assert!(read_input_file(&p, "s").unwrap_err().contains("limit"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
