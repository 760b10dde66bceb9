//! Errors for bad input: each names the file, the line (or row) and the field it is about,
//! and prints on one line, so a user can go straight to the offending cell.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in an input file a problem was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub file: PathBuf,
    /// 1-based line number in the file, when known.
    pub line: Option<usize>,
    /// Column, key or table field the problem is about, when known.
    pub field: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if let Some(field) = &self.field {
            write!(f, ": field `{field}`")?;
        }
        Ok(())
    }
}

/// Everything that can go wrong in spinx's library code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Malformed or inconsistent input data (CSV, TOML, MAT), located precisely.
    #[error("{location}: {message}")]
    Input { location: Location, message: String },
    /// An I/O failure on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A request that makes no sense (unknown method, control outside a table in strict mode).
    #[error("{0}")]
    Invalid(String),
    /// No aerodynamic database could be found.
    #[error("{0}")]
    DatabaseNotFound(String),
    /// The GPU path failed (no adapter, compile failure, lost device).
    #[error(transparent)]
    Gpu(#[from] GpuError),
}

/// What went wrong on the GPU path (no adapter, compile failure, lost device): the caller
/// falls back to the CPU with this message. Defined here, below the GPU code, so that the
/// error type depends on nothing above it.
#[derive(Debug, Clone, thiserror::Error)]
#[error("GPU: {0}")]
pub struct GpuError(pub String);

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An input error at `file`, optionally at a line and a field.
    pub fn input(
        file: impl AsRef<Path>,
        line: Option<usize>,
        field: Option<&str>,
        message: impl Into<String>,
    ) -> Self {
        Error::Input {
            location: Location {
                file: file.as_ref().to_path_buf(),
                line,
                field: field.map(str::to_owned),
            },
            message: message.into(),
        }
    }

    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }
}

/// Turns a TOML parse error into a one-line [`Error::Input`] naming the line and the key
/// (as `table.key`, from the nearest table header above it).
pub fn toml_error(file: &Path, text: &str, err: &toml::de::Error) -> Error {
    let line = err
        .span()
        .map(|span| text[..span.start.min(text.len())].matches('\n').count() + 1);
    // toml's message is one line; the multi-line Display adds a source excerpt we drop.
    let message = plain_types(&err.message().trim().replace('\n', " "));
    // A missing field: the span is the table that lacks it (the whole file for a top-level
    // one), so the key on that line is not the one to blame.
    if let Some(name) = message
        .strip_prefix("missing field `")
        .and_then(|r| r.split('`').next())
    {
        let table = line.and_then(|l| toml_table_at(text, l));
        let field = match &table {
            Some(t) => format!("{t}.{name}"),
            None => name.to_owned(),
        };
        return Error::input(
            file,
            table.as_ref().and(line),
            Some(&field),
            format!("missing (a required key, or the [{name}] section if it is one)"),
        );
    }
    let field = line.and_then(|l| toml_key_at(text, l));
    Error::input(file, line, field.as_deref(), message)
}

/// serde's names of Rust types ("expected f64") in the words of a scenario's reader.
fn plain_types(message: &str) -> String {
    let mut m = message.to_owned();
    for (rust, words) in [
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
        ("expected u64", "expected a whole number of at least 0"),
        ("expected u32", "expected a whole number of at least 0"),
        ("expected usize", "expected a whole number of at least 0"),
        ("expected i64", "expected a whole number"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, words);
    }
    m
}

/// The table named by a `[table]` header on 1-based line `line`, if it is one.
fn toml_table_at(text: &str, line: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?.trim();
    (l.starts_with('[') && l.ends_with(']'))
        .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_owned())
}

/// The dotted key defined on 1-based line `line`, if that line is a `key = value` line.
fn toml_key_at(text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let this = lines.get(line.checked_sub(1)?)?.trim();
    let (key, _) = this.split_once('=')?;
    let key = key.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') || key.contains(' ') {
        return None;
    }
    let header = lines[..line - 1].iter().rev().find_map(|l| {
        let l = l.trim();
        l.starts_with('[')
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_owned())
    });
    Some(match header {
        Some(h) if !h.is_empty() => format!("{h}.{key}"),
        _ => key.to_owned(),
    })
}

/// The 1-based line where the top-level `[table]` of `text` sets `key`, for a dotted
/// `table.key` (a field refused after parsing, whose span serde no longer has); `None` where
/// the key is set elsewhere (a `[[case]]`, an inline table) or not at all.
pub fn toml_line_of(text: &str, dotted: &str) -> Option<usize> {
    let Some((table, key)) = dotted.rsplit_once('.') else {
        // A whole section: its header's line.
        return text
            .lines()
            .position(|l| {
                let l = l.trim();
                l.starts_with('[') && l.trim_matches(|c| c == '[' || c == ']').trim() == dotted
            })
            .map(|i| i + 1);
    };
    let mut inside = false;
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with('[') {
            inside = l.trim_matches(|c| c == '[' || c == ']').trim() == table;
            continue;
        }
        if inside
            && l.split_once('=')
                .is_some_and(|(k, _)| k.trim().trim_matches('"') == key)
        {
            return Some(i + 1);
        }
    }
    None
}

impl Error {
    /// This error with the line of its field in the TOML `text` filled in, where it names a
    /// field but no line.
    pub fn with_toml_line(self, text: &str) -> Self {
        match self {
            Error::Input {
                mut location,
                message,
            } => {
                if location.line.is_none() {
                    location.line = location
                        .field
                        .as_deref()
                        .and_then(|f| toml_line_of(text, f));
                }
                Error::Input { location, message }
            }
            other => other,
        }
    }
}

/// A number as a message shows it: plain where that is short, else in exponent form
/// (`1e300`, not three hundred digits).
pub fn number(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// An error and its causes on one line, `a: b: c`, each cause said once: an I/O error's
/// message already ends in its OS error, which the chain would otherwise repeat.
pub fn one_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.ends_with(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = c.source();
    }
    out.replace('\n', " ")
}

/// A CSV cell read back as a number (an overlay, a history, a results file): it must be a
/// finite number; a refusal names the file, the line and the column.
pub fn finite_cell(file: &Path, line: usize, column: &str, cell: &str) -> Result<f64> {
    match cell.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(Error::input(
            file,
            Some(line),
            Some(column),
            format!("not a finite number: {cell:?}"),
        )),
    }
}
