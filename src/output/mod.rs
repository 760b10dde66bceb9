//! Writing output files atomically: into a temporary file with a unique name beside the target
//! (`.NAME.XXXXXX.tmp`), then renamed over it, so an interrupted run never leaves a partial
//! file under the final name; on any error the temporary file is removed. A temporary file a
//! killed process leaves behind is removed by the next `--resume`
//! (`explore::results::remove_leftovers`).

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{Error, Result};

pub mod mat;

/// Creates directory `dir` and its parents where missing. Where `dir` or a parent is a file,
/// the error says which, instead of the OS's "File exists" or "Not a directory".
pub fn create_dir(dir: &Path) -> Result<()> {
    if let Some(file) = dir
        .ancestors()
        .find(|a| std::fs::metadata(a).is_ok_and(|m| !m.is_dir()))
    {
        let what = if file == dir {
            String::new()
        } else {
            format!(" (a parent of {})", dir.display())
        };
        return Err(Error::Invalid(format!(
            "{}: is a file, not a directory{what}: name a directory for the output, or move the file",
            file.display()
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// The directory `path` goes into (`.` for a bare file name), created if need be.
fn target_dir(path: &Path) -> Result<&Path> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    create_dir(dir)?;
    Ok(dir)
}

/// A temporary file beside `path` whose name ends in `suffix`.
fn temp_beside(path: &Path, suffix: &str) -> Result<tempfile::NamedTempFile> {
    let dir = target_dir(path)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let prefix = format!(".{name}.");
    let mut b = tempfile::Builder::new();
    b.prefix(&prefix).suffix(suffix);
    // A temporary file is private (0600); an output is an ordinary file (0666 less the
    // umask, as any program's would be), readable by whoever shares the results directory.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir).map_err(|e| Error::io(dir, e))
}

/// Writes `path` through `fill`; the file appears complete or not at all.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temp_beside(path, ".tmp")?;
    let result = (|| -> std::io::Result<()> {
        let mut w = BufWriter::new(tmp.as_file());
        fill(&mut w)?;
        w.flush()?;
        drop(w);
        tmp.as_file().sync_all()
    })();
    // On error the temporary file goes with `tmp`.
    result.map_err(|e| Error::io(path, e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Writes `path` through `draw`, which gets a temporary path (ending in `.tmp.EXT`, EXT the
/// target's extension, for libraries that choose the format by it) to write to; the file
/// appears complete or not at all.
pub fn write_atomic_with_path<E: std::fmt::Display>(
    path: &Path,
    draw: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> Result<()> {
    let ext = path
        .extension()
        .map(|e| format!(".tmp.{}", e.to_string_lossy()))
        .unwrap_or_else(|| ".tmp".into());
    let tmp = temp_beside(path, &ext)?;
    draw(tmp.path())
        .map_err(|e| Error::Invalid(format!("{}: writing failed: {e}", path.display())))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// The CSV cells of the JSON object `j` under `columns`, in order: numbers as Rust prints them
/// (they read back exactly), strings as they are, null or absent as empty, and booleans,
/// arrays and objects as their JSON text. One mapping for every CSV made from an output
/// contract's JSON (equilibria.csv, branch.csv, periodic.csv, cycles.csv).
pub fn json_cells(j: &serde_json::Value, columns: &[&str]) -> Vec<String> {
    use serde_json::Value;
    columns
        .iter()
        .map(|k| match &j[*k] {
            Value::Null => String::new(),
            Value::Number(n) => n.as_f64().map_or_else(String::new, |x| x.to_string()),
            Value::String(t) => t.clone(),
            v @ (Value::Bool(_) | Value::Array(_) | Value::Object(_)) => v.to_string(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[cfg(unix)]
    #[test]
    fn outputs_are_ordinary_files_not_private_temporaries() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        super::write_atomic(&p, |w| w.write_all(b"x\n")).unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        // 0666 less the umask (0644 under the usual 022), not the temporary file's 0600.
        assert_eq!(mode, 0o666 & !umask(), "{mode:o}");
    }

    /// The process umask, read from /proc (Linux), else the usual 022.
    fn umask() -> u32 {
        std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("Umask:"))
                    .and_then(|v| u32::from_str_radix(v.trim(), 8).ok())
            })
            .unwrap_or(0o022)
    }
}
