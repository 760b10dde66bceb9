//! Importer for NASA's original `T2_polynomial_aerodatabase.mat` (a compressed MAT v5 file of
//! structs): writes the long-format CSV layout spinx reads, plus a manifest.
//!
//! Each struct holds `data` (column-major, dims = axes..., outputs) and one breakpoint vector
//! per axis. MATLAB stores the first index fastest; the CSV has the first axis slowest.

use std::path::Path;

use matrw::MatVariable;

use crate::error::{Error, Result};
use crate::model::coeffs;
use crate::model::database::{BUILTIN_MANIFEST, MANIFEST_FILE};
use crate::model::table::{Axis, GridTable};

/// One exported table: CSV name, MAT variable, breakpoint fields (None: an index axis 0, 1, ..),
/// CSV axis column names, output names.
struct Export {
    csv: &'static str,
    var: &'static str,
    axis_fields: &'static [Option<&'static str>],
    axis_names: &'static [&'static str],
    outputs: &'static [&'static str],
}

const SIX: &[&str] = &coeffs::BODY;
const LON: &[&str] = &coeffs::LONGITUDINAL;
const LAT: &[&str] = &coeffs::LATERAL;

const EXPORTS: &[Export] = &[
    Export {
        csv: "static",
        var: "C6_bas",
        axis_fields: &[Some("alpha"), Some("beta")],
        axis_names: &["alpha_deg", "beta_deg"],
        outputs: SIX,
    },
    Export {
        csv: "elevator",
        var: "dC3_ele",
        axis_fields: &[Some("alpha"), Some("beta"), Some("stab"), Some("elev")],
        axis_names: &["alpha_deg", "beta_deg", "stab_deg", "elev_deg"],
        outputs: LON,
    },
    Export {
        csv: "aileron_right",
        var: "dC6_ail",
        axis_fields: &[Some("alpha"), Some("beta"), Some("ail")],
        axis_names: &["alpha_deg", "beta_deg", "ail_deg"],
        outputs: SIX,
    },
    Export {
        csv: "rudder",
        var: "dC6_rud",
        axis_fields: &[Some("alpha"), Some("beta"), Some("rud")],
        axis_names: &["alpha_deg", "beta_deg", "rud_deg"],
        outputs: SIX,
    },
    Export {
        csv: "spoiler_right",
        var: "dC6_spo",
        axis_fields: &[Some("alpha"), Some("beta"), Some("spo")],
        axis_names: &["alpha_deg", "beta_deg", "spo_deg"],
        outputs: SIX,
    },
    Export {
        csv: "gear",
        var: "dC3_lgr",
        axis_fields: &[Some("alpha"), None],
        axis_names: &["alpha_deg", "gear"],
        outputs: LON,
    },
    Export {
        csv: "roll_osc",
        var: "dC3_p",
        axis_fields: &[Some("alpha"), Some("phat")],
        axis_names: &["alpha_deg", "phat"],
        outputs: LAT,
    },
    Export {
        csv: "pitch_osc",
        var: "dC3_q",
        axis_fields: &[Some("alpha"), Some("qhat")],
        axis_names: &["alpha_deg", "qhat"],
        outputs: LON,
    },
    Export {
        csv: "yaw_osc",
        var: "dC3_r",
        axis_fields: &[Some("alpha"), Some("rhat")],
        axis_names: &["alpha_deg", "rhat"],
        outputs: LAT,
    },
    Export {
        csv: "rotary",
        var: "dC6_w",
        axis_fields: &[Some("alpha"), Some("what"), Some("beta")],
        axis_names: &["alpha_deg", "omegahat", "beta_deg"],
        outputs: SIX,
    },
];

fn field<'a>(mat: &Path, var: &str, v: &'a MatVariable, name: &str) -> Result<&'a MatVariable> {
    match v {
        MatVariable::Structure(s) => s.get(name).ok_or_else(|| {
            Error::input(
                mat,
                None,
                Some(&format!("{var}.{name}")),
                "missing struct field",
            )
        }),
        _ => Err(Error::input(mat, None, Some(var), "expected a struct")),
    }
}

fn numbers(mat: &Path, what: &str, v: &MatVariable) -> Result<Vec<f64>> {
    v.to_vec::<f64>()
        .ok_or_else(|| Error::input(mat, None, Some(what), "expected a real double array"))
}

/// Reads the MAT file into the tables spinx exports (all of them, not just the model's).
pub fn read_mat(mat: &Path) -> Result<Vec<GridTable>> {
    let path_str = mat
        .to_str()
        .ok_or_else(|| Error::Invalid(format!("{}: path is not UTF-8", mat.display())))?;
    if !mat.is_file() {
        return Err(Error::io(
            mat,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        ));
    }
    // The parser is third-party code reading untrusted bytes (it unwraps on a truncated
    // stream): contain a panic as an error, without the panic message on stderr.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let loaded = std::panic::catch_unwind(|| matrw::load_matfile(path_str));
    std::panic::set_hook(hook);
    let loaded = loaded.map_err(|_| {
        Error::input(
            mat,
            None,
            None,
            "not a readable MAT file (the MAT parser failed)",
        )
    })?;
    let file = loaded
        .map_err(|e| Error::input(mat, None, None, format!("not a readable MAT file: {e}")))?;
    let mut tables = Vec::new();
    for ex in EXPORTS {
        let var = file
            .iter()
            .find(|(k, _)| k.as_str() == ex.var)
            .map(|(_, v)| v)
            .ok_or_else(|| Error::input(mat, None, Some(ex.var), "missing variable"))?;
        let data_var = field(mat, ex.var, var, "data")?;
        let dims = data_var.dim();
        let data = numbers(mat, &format!("{}.data", ex.var), data_var)?;
        let n_axes = ex.axis_fields.len();
        if dims.len() != n_axes + 1 || dims[n_axes] != ex.outputs.len() {
            return Err(Error::input(
                mat,
                None,
                Some(&format!("{}.data", ex.var)),
                format!(
                    "dimensions {dims:?}: expected {n_axes} axes then {} outputs",
                    ex.outputs.len()
                ),
            ));
        }
        let mut axes = Vec::with_capacity(n_axes);
        for (d, (f, name)) in ex.axis_fields.iter().zip(ex.axis_names).enumerate() {
            let bps = match f {
                Some(f) => numbers(mat, &format!("{}.{f}", ex.var), field(mat, ex.var, var, f)?)?,
                None => (0..dims[d]).map(|i| i as f64).collect(),
            };
            if bps.len() != dims[d] {
                return Err(Error::input(
                    mat,
                    None,
                    Some(&format!("{}.{}", ex.var, f.unwrap_or("?"))),
                    format!(
                        "{} breakpoints for a data dimension of {}",
                        bps.len(),
                        dims[d]
                    ),
                ));
            }
            axes.push(Axis::new(*name, bps)?);
        }
        // Column-major (first index fastest, outputs last) to node-major row-major.
        let k = ex.outputs.len();
        let nodes: usize = dims[..n_axes].iter().product();
        let mut values = vec![0.0; nodes * k];
        let mut idx = vec![0usize; n_axes];
        for node in 0..nodes {
            let mut col = 0;
            let mut stride = 1;
            for d in 0..n_axes {
                col += idx[d] * stride;
                stride *= dims[d];
            }
            for o in 0..k {
                values[node * k + o] = data[col + o * stride];
            }
            for d in (0..n_axes).rev() {
                idx[d] += 1;
                if idx[d] < dims[d] {
                    break;
                }
                idx[d] = 0;
            }
        }
        tables.push(GridTable::new(
            ex.csv,
            mat,
            axes,
            ex.outputs.iter().map(|s| s.to_string()).collect(),
            values,
        )?);
    }
    Ok(tables)
}

/// Writes `OUTDIR/tables/*.csv` and `OUTDIR/spinx-db.toml`, each atomically.
pub fn import(mat: &Path, outdir: &Path) -> Result<Vec<String>> {
    let tables = read_mat(mat)?;
    let tdir = outdir.join("tables");
    crate::output::create_dir(&tdir)?;
    let mut written = Vec::new();
    for t in &tables {
        let path = tdir.join(format!("{}.csv", t.name));
        crate::output::write_atomic(&path, |w| t.to_csv(w))?;
        written.push(path.display().to_string());
    }
    let manifest = outdir.join(MANIFEST_FILE);
    crate::output::write_atomic(&manifest, |w| w.write_all(BUILTIN_MANIFEST.as_bytes()))?;
    written.push(manifest.display().to_string());
    Ok(written)
}
