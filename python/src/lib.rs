//! `spinx._native`: the spinx library for Python. Each function takes its request as JSON
//! (built by `spinx/__init__.py`, whose docstrings are the user's documentation), runs
//! `spinx::api` with the GIL released, and returns JSON. A library error is a `ValueError`
//! with the CLI's message; a panic is PyO3's `PanicException`, never a crash of the
//! interpreter.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use spinx::explore::scenario::ScenarioSource;

/// The CLI's message for an error (`error: ...` without the prefix).
fn value_error(e: spinx::error::Error) -> PyErr {
    let msg = format!("{:#}", anyhow::Error::from(e)).replace('\n', " ");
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
        "dict" => spinx::api::scenario_from_json(value, "<scenario dict>").map_err(value_error),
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
    if states.len() % 6 != 0 {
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

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(coeffs, m)?)?;
    m.add_function(wrap_pyfunction!(coeffs_many, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(equilibria, m)?)?;
    m.add_function(wrap_pyfunction!(periodic, m)?)?;
    m.add_function(wrap_pyfunction!(discover, m)?)?;
    Ok(())
}
