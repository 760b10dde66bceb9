//! `spinx._native`: the spinx library for Python. Each function takes its request as JSON
//! (built by `spinx/__init__.py`, whose docstrings are the user's documentation), runs
//! `spinx::api` with the GIL released, and returns JSON. A library error is a `ValueError`
//! with the CLI's message; a panic is PyO3's `PanicException`, never a crash of the
//! interpreter.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use spinx::explore::scenario::ScenarioSource;

/// The name a dict scenario goes by in the library's messages.
const DICT_ORIGIN: &str = "<scenario dict>";

/// The CLI's message for an error (`error: ...` without the prefix). An error in a dict
/// scenario is named by its field path alone (the line of the TOML it was turned into means
/// nothing to the caller), and a value of the wrong type there is a `TypeError`.
fn value_error(e: spinx::error::Error) -> PyErr {
    if let spinx::error::Error::Input { location, message } = &e
        && location.file == std::path::Path::new(DICT_ORIGIN)
    {
        let field = location
            .field
            .as_deref()
            .map_or(String::new(), |f| format!(" field `{f}`:"));
        let msg = format!("scenario:{field} {message}");
        return if message.starts_with("invalid type") {
            PyTypeError::new_err(msg)
        } else {
            PyValueError::new_err(msg)
        };
    }
    // The database's messages name the CLI's flag; the package's argument is `db=`.
    let msg = spinx::error::one_line(&e);
    if matches!(e, spinx::error::Error::DatabaseNotFound(_)) {
        return PyValueError::new_err(
            msg.replace("Pass --db DIR", "Pass db=DIR")
                .replace("--db ", "db="),
        );
    }
    PyValueError::new_err(msg)
}

/// A request or options object from its JSON; a bad one is a `ValueError` naming `what`.
fn parse<T: serde::de::DeserializeOwned>(what: &str, json: &str) -> PyResult<T> {
    serde_json::from_str(json).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// A scenario: ("path", PATH) or ("dict", JSON).
fn source(kind: &str, value: &str) -> PyResult<ScenarioSource> {
    match kind {
        "path" => Ok(ScenarioSource::File(value.into())),
        "dict" => spinx::api::scenario_from_json(value, DICT_ORIGIN).map_err(value_error),
        other => Err(PyValueError::new_err(format!(
            "scenario kind `{other}`: expected path or dict"
        ))),
    }
}

/// coeffs(request_json) -> (result_json, warnings)
#[pyfunction]
fn coeffs(py: Python<'_>, request: &str) -> PyResult<(String, Vec<String>)> {
    let req: spinx::api::CoeffsRequest = parse("coeffs", request)?;
    let (json, warnings) = py
        .detach(|| spinx::api::coeffs(&req))
        .map_err(value_error)?;
    Ok((serde_json::Value::Object(json).to_string(), warnings))
}

/// coeffs_many(request_json, states) -> (keys, values, warnings): `states` is flat, six per
/// state (alpha, beta, p, q, r, v); `values` flat, one per key per state.
#[pyfunction]
fn coeffs_many(
    py: Python<'_>,
    request: &str,
    states: Vec<f64>,
) -> PyResult<(Vec<String>, Vec<f64>, Vec<String>)> {
    let req: spinx::api::CoeffsRequest = parse("coeffs", request)?;
    if !states.len().is_multiple_of(6) {
        return Err(PyValueError::new_err(format!(
            "coeffs: {} state values, not a multiple of six",
            states.len()
        )));
    }
    let states: Vec<[f64; 6]> = states
        .chunks_exact(6)
        .map(|c| [c[0], c[1], c[2], c[3], c[4], c[5]])
        .collect();
    let (values, warnings) = py
        .detach(|| spinx::api::coeffs_many(&req, &states))
        .map_err(value_error)?;
    let keys = spinx::api::COEFFS_KEYS
        .iter()
        .map(|k| k.to_string())
        .collect();
    Ok((keys, values, warnings))
}

/// run(sources, options_json) -> (runs_json, warnings, backend_line)
#[pyfunction]
fn run(
    py: Python<'_>,
    sources: Vec<(String, String)>,
    options: &str,
) -> PyResult<(String, Vec<String>, String)> {
    let opts: spinx::api::RunOptions = parse("run options", options)?;
    let sources = sources
        .iter()
        .map(|(k, v)| source(k, v))
        .collect::<PyResult<Vec<_>>>()?;
    let out = py
        .detach(|| spinx::api::run(sources, &opts))
        .map_err(value_error)?;
    Ok((
        serde_json::Value::Array(out.runs).to_string(),
        out.warnings,
        out.backend_line,
    ))
}

/// sweep(kind, value, options_json) -> (results_csv_path, warnings, backend_line)
#[pyfunction]
fn sweep(
    py: Python<'_>,
    kind: &str,
    value: &str,
    options: &str,
) -> PyResult<(String, Vec<String>, String)> {
    let opts: spinx::api::SweepOptions = parse("sweep options", options)?;
    let src = source(kind, value)?;
    let out = py
        .detach(|| spinx::api::sweep(src, &opts))
        .map_err(value_error)?;
    Ok((
        out.results_csv.display().to_string(),
        out.warnings,
        out.backend_line,
    ))
}

/// equilibria(kind, value, options_json) -> (equilibria_csv, branch_csv or "", warnings)
#[pyfunction]
fn equilibria(
    py: Python<'_>,
    kind: &str,
    value: &str,
    options: &str,
) -> PyResult<(String, String, Vec<String>)> {
    let opts: spinx::api::EquilibriaOptions = parse("equilibria options", options)?;
    let src = source(kind, value)?;
    let out = py
        .detach(|| spinx::api::equilibria(src, &opts))
        .map_err(value_error)?;
    Ok((
        out.equilibria_csv.display().to_string(),
        out.branch_csv
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        out.warnings,
    ))
}

/// periodic(kind, value, options_json) -> (periodic_csv, warnings)
#[pyfunction]
fn periodic(
    py: Python<'_>,
    kind: &str,
    value: &str,
    options: &str,
) -> PyResult<(String, Vec<String>)> {
    let opts: spinx::api::PeriodicOptions = parse("periodic options", options)?;
    let src = source(kind, value)?;
    let out = py
        .detach(|| spinx::api::periodic(src, &opts))
        .map_err(value_error)?;
    Ok((out.periodic_csv.display().to_string(), out.warnings))
}

/// boundaries(kind, value, options_json) -> (boundaries_csv, stable_csv, warnings)
#[pyfunction]
fn boundaries(
    py: Python<'_>,
    kind: &str,
    value: &str,
    options: &str,
) -> PyResult<(String, String, Vec<String>)> {
    let opts: spinx::api::BoundariesOptions = parse("boundaries options", options)?;
    let src = source(kind, value)?;
    let out = py
        .detach(|| spinx::api::boundaries(src, &opts))
        .map_err(value_error)?;
    Ok((
        out.boundaries_csv.display().to_string(),
        out.stable_csv.display().to_string(),
        out.warnings,
    ))
}

/// discover(run_dirs, options_json) -> (reports_json, notes)
#[pyfunction]
fn discover(
    py: Python<'_>,
    run_dirs: Vec<String>,
    options: &str,
) -> PyResult<(String, Vec<String>)> {
    let opts: spinx::api::DiscoverOptions = parse("discover options", options)?;
    let dirs = run_dirs.into_iter().map(Into::into).collect();
    let (reports, notes) = py
        .detach(|| spinx::api::discover(dirs, &opts))
        .map_err(value_error)?;
    Ok((serde_json::Value::Array(reports).to_string(), notes))
}

/// method_name(text) -> the blending method's name, or None: Rust's own reading of `method`
/// (any case, the thesis' labels too), for the package's argument check.
#[pyfunction]
fn method_name(text: &str) -> Option<String> {
    text.parse::<spinx::model::blending::Method>()
        .ok()
        .map(|m| m.name().to_owned())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The names the package checks its arguments against, from their one source in Rust.
    let keys: Vec<&str> = spinx::explore::axes::AXIS_KEYS
        .iter()
        .map(|k| k.0)
        .collect();
    m.add("AXIS_KEYS", keys)?;
    let methods: Vec<&str> = spinx::model::blending::Method::ALL
        .iter()
        .map(|m| m.name())
        .collect();
    m.add("METHODS", methods)?;
    let presets: Vec<&str> = spinx::model::airframe::Preset::ALL
        .iter()
        .map(|p| p.name())
        .collect();
    m.add("PRESETS", presets)?;
    let effects: Vec<&str> = spinx::identify::discover::Effect::ALL
        .iter()
        .map(|e| e.name())
        .collect();
    m.add("EFFECTS", effects)?;
    m.add_function(wrap_pyfunction!(method_name, m)?)?;
    m.add_function(wrap_pyfunction!(coeffs, m)?)?;
    m.add_function(wrap_pyfunction!(coeffs_many, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(equilibria, m)?)?;
    m.add_function(wrap_pyfunction!(periodic, m)?)?;
    m.add_function(wrap_pyfunction!(boundaries, m)?)?;
    m.add_function(wrap_pyfunction!(discover, m)?)?;
    Ok(())
}
