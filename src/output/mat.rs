//! Tables as MATLAB MAT-files (v7, through matrw): one variable per CSV column, so a MATLAB
//! user reads `results.mat` with the names the CSV has.
//!
//! - A column whose every cell is a number (or empty) is a double column vector; an empty cell
//!   is NaN, `true`/`false` are 1/0.
//! - Any other column is an N x 1 cell array of char.
//! - A dotted column name (`controls.rudder`, a sweep axis) is a field of a struct variable
//!   (`controls.rudder` in MATLAB, too).
//! - A column named as a MATLAB keyword (the sweep results' `case`) takes an underscore
//!   (`case_`).
//!
//! The table comes as CSV text, the same bytes the CSV file gets, so the two formats cannot
//! drift apart.

use std::path::Path;

use indexmap::IndexMap;
use matrw::{CellArray, MatFile, MatVariable, MatlabType, NumericArray, Structure};

use crate::error::{Error, Result};

/// Which file format a table goes out in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// Comma-separated values with a header row.
    #[default]
    Csv,
    /// MATLAB MAT-file, version 7.
    Mat,
}

impl Format {
    /// The format of `path`: `explicit` if given, else `.mat` by the extension, else CSV.
    pub fn of(path: &Path, explicit: Option<Format>) -> Format {
        explicit.unwrap_or_else(|| {
            if path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mat"))
            {
                Format::Mat
            } else {
                Format::Csv
            }
        })
    }

    /// The format named `name` (`csv` or `mat`, as the CLI's `--format` takes them).
    pub fn parse(name: &str) -> Result<Format> {
        <Format as clap::ValueEnum>::from_str(name, true)
            .map_err(|_| Error::Invalid(format!("format: `{name}`: expected `csv` or `mat`")))
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Mat => "mat",
        }
    }
}

/// One column's values, as MATLAB will hold them.
enum Column {
    Numbers(Vec<f64>),
    Text(Vec<String>),
}

fn number(cell: &str) -> Option<f64> {
    match cell {
        "" => Some(f64::NAN),
        "true" => Some(1.0),
        "false" => Some(0.0),
        _ => cell.parse().ok(),
    }
}

fn column_variable(c: Column) -> Result<MatVariable> {
    let v = match c {
        Column::Numbers(x) => {
            let n = x.len();
            MatVariable::NumericArray(
                NumericArray::new(vec![n, 1], MatlabType::from(x), None)
                    .map_err(|e| Error::Invalid(format!("MAT column: {e:?}")))?,
            )
        }
        Column::Text(s) => {
            let n = s.len();
            let cells = s.iter().map(|t| MatVariable::from(t.as_str())).collect();
            MatVariable::CellArray(
                CellArray::new(vec![n, 1], cells)
                    .map_err(|e| Error::Invalid(format!("MAT column: {e:?}")))?,
            )
        }
    };
    Ok(v)
}

/// MATLAB's keywords (`iskeyword`): no variable or field may take one of these names.
const KEYWORDS: [&str; 20] = [
    "break",
    "case",
    "catch",
    "classdef",
    "continue",
    "else",
    "elseif",
    "end",
    "for",
    "function",
    "global",
    "if",
    "otherwise",
    "parfor",
    "persistent",
    "return",
    "spmd",
    "switch",
    "try",
    "while",
];

/// A valid MATLAB name: a letter, then letters, digits or underscores, at most 63 characters,
/// and not a keyword.
fn valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && name.len() <= 63
        && !KEYWORDS.contains(&name)
}

/// The MATLAB name of a column (or field) named `name`: itself, or, for a keyword (the sweep
/// results' `case`), the keyword and an underscore (`case_`).
fn matlab_name(name: &str) -> String {
    if KEYWORDS.contains(&name) {
        format!("{name}_")
    } else {
        name.to_owned()
    }
}

/// The MAT-file of a CSV table (`csv_text`: a header row, then records); `what` names the
/// table in messages.
pub fn table_from_csv(csv_text: &[u8], what: &str) -> Result<MatFile> {
    let mut reader = csv::Reader::from_reader(csv_text);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| Error::Invalid(format!("{what}: {e}")))?
        .iter()
        .map(str::to_owned)
        .collect();
    let mut cells: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for rec in reader.records() {
        let rec = rec.map_err(|e| Error::Invalid(format!("{what}: {e}")))?;
        for (col, v) in cells.iter_mut().zip(rec.iter()) {
            col.push(v.to_owned());
        }
    }
    // Variables in column order; a dotted name becomes a struct's field.
    let mut vars: IndexMap<String, MatVariable> = IndexMap::new();
    let mut structs: IndexMap<String, IndexMap<String, MatVariable>> = IndexMap::new();
    for (name, col) in header.iter().zip(cells) {
        let nums: Option<Vec<f64>> = col.iter().map(|c| number(c)).collect();
        let var = column_variable(match nums {
            Some(x) => Column::Numbers(x),
            None => Column::Text(col),
        })?;
        let (base, field) = match name.split_once('.') {
            Some((b, f)) => (matlab_name(b), Some(matlab_name(f))),
            None => (matlab_name(name), None),
        };
        match field {
            Some(field) if valid_name(&base) && valid_name(&field) => {
                structs.entry(base).or_default().insert(field, var);
            }
            None if valid_name(&base) => {
                vars.insert(base, var);
            }
            _ => {
                return Err(Error::Invalid(format!(
                    "{what}: column `{name}` is not a MATLAB name (a letter, then letters, digits \
                     or underscores; one dot for a struct field)"
                )));
            }
        }
    }
    let mut mat = MatFile::new();
    for (name, var) in vars {
        if structs.contains_key(&name) {
            return Err(Error::Invalid(format!(
                "{what}: `{name}` is both a column and the struct of dotted columns"
            )));
        }
        mat.insert(&name, var);
    }
    for (name, fields) in structs {
        mat.insert(&name, MatVariable::Structure(Structure::new(fields)));
    }
    Ok(mat)
}

/// Writes `mat` to `path` atomically, and reads it back before it takes the final name (the
/// writer does not report every I/O error), so a partial file never appears.
pub fn write(path: &Path, mat: MatFile) -> Result<()> {
    let expected = mat.iter().count();
    crate::output::write_atomic_with_path(path, |tmp| -> std::result::Result<(), String> {
        let tmp_str = tmp
            .to_str()
            .ok_or_else(|| "the path is not valid UTF-8".to_owned())?;
        matrw::save_matfile_v7(tmp_str, mat, true).map_err(|e| format!("{e:?}"))?;
        let back = matrw::load_matfile(tmp_str)
            .map_err(|e| format!("the file written does not read back: {e:?}"))?;
        if back.iter().count() != expected {
            return Err("the file written does not read back whole".into());
        }
        Ok(())
    })
}

/// Writes the CSV table `csv_text` to `path` as a MAT-file.
pub fn write_table(path: &Path, csv_text: &[u8]) -> Result<()> {
    let mat = table_from_csv(csv_text, &path.display().to_string())?;
    write(path, mat)
}

/// Converts the CSV file `csv_path` into the MAT-file `mat_path`.
pub fn convert_csv_file(csv_path: &Path, mat_path: &Path) -> Result<()> {
    let text = std::fs::read(csv_path).map_err(|e| Error::io(csv_path, e))?;
    let mat = table_from_csv(&text, &csv_path.display().to_string())?;
    write(mat_path, mat)
}

/// Writes `rows` to `path` as CSV or as a MAT-file (the same columns), atomically.
pub fn write_rows<T: serde::Serialize>(path: &Path, rows: &[T], format: Format) -> Result<()> {
    let text = csv_text(rows)?;
    match format {
        Format::Csv => crate::output::write_atomic(path, |w| w.write_all(&text)),
        Format::Mat => write_table(path, &text),
    }
}

/// Serializes `rows` as CSV text (header from the first row's fields).
pub fn csv_text<T: serde::Serialize>(rows: &[T]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)
            .map_err(|e| Error::Invalid(format!("CSV: {e}")))?;
    }
    w.into_inner()
        .map_err(|e| Error::Invalid(format!("CSV: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_become_variables_and_dotted_ones_struct_fields() {
        let csv = b"t_s,mode,controls.rudder,controls.aileron,flag,gap,case\n\
                    0,flat,-30,20,true,,1\n0.5,erratic,-15,10,false,1.5,2\n";
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.mat");
        write_table(&p, csv).unwrap();
        let m = matrw::load_matfile(p.to_str().unwrap()).unwrap();
        assert_eq!(m["t_s"].to_vec_f64(), Some(vec![0.0, 0.5]));
        assert_eq!(m["t_s"].dim(), vec![2, 1]);
        assert_eq!(m["flag"].to_vec_f64(), Some(vec![1.0, 0.0]));
        let gap = m["gap"].to_vec_f64().unwrap();
        assert!(gap[0].is_nan() && gap[1] == 1.5);
        assert_eq!(
            m["controls"]["rudder"].to_vec_f64(),
            Some(vec![-30.0, -15.0])
        );
        assert_eq!(
            m["controls"]["aileron"].to_vec_f64(),
            Some(vec![20.0, 10.0])
        );
        assert_eq!(m["mode"].dim(), vec![2, 1]);
        assert_eq!(m["case_"].to_vec_f64(), Some(vec![1.0, 2.0]));
    }

    #[test]
    fn a_name_matlab_cannot_hold_is_an_error_naming_it() {
        let e = table_from_csv(b"a b,c\n1,2\n", "t.csv").unwrap_err();
        assert!(e.to_string().contains("`a b`"), "{e}");
        let e = table_from_csv(b"cg,cg.x\n1,2\n", "t.csv").unwrap_err();
        assert!(e.to_string().contains("`cg`"), "{e}");
    }

    #[test]
    fn an_unwritable_path_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, "x").unwrap();
        // A file where the directory should be.
        let p = file.join("x.mat");
        let e = write_table(&p, b"a\n1\n").unwrap_err();
        assert!(e.to_string().contains(&file.display().to_string()), "{e}");
    }

    #[test]
    fn format_by_extension_unless_given() {
        assert_eq!(Format::of(Path::new("a/b.MAT"), None), Format::Mat);
        assert_eq!(Format::of(Path::new("a/b.csv"), None), Format::Csv);
        assert_eq!(
            Format::of(Path::new("a/b.csv"), Some(Format::Mat)),
            Format::Mat
        );
    }
}
