//! `coeffs` and `import-gtm`: the model at one state, and NASA's MAT file as a database.

use std::path::Path;

use anyhow::Result;
use clap::Args;

use spinx::model::airframe::{Cg, Preset};

use super::{AeroArgs, DbArg};

#[derive(Args)]
pub struct CoeffsArgs {
    #[command(flatten)]
    db: DbArg,
    /// Angle of attack, deg.
    #[arg(value_parser = crate::cli::finite, long)]
    alpha: f64,
    /// Sideslip, deg.
    #[arg(value_parser = crate::cli::finite, long)]
    beta: f64,
    /// Body roll rate, deg/s (default 0, as in Python's `spinx.coeffs`).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    p: f64,
    /// Body pitch rate, deg/s (default 0, as in Python's `spinx.coeffs`).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    q: f64,
    /// Body yaw rate, deg/s (default 0, as in Python's `spinx.coeffs`).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    r: f64,
    /// Airspeed, ft/s.
    #[arg(value_parser = crate::cli::finite, long)]
    v: f64,
    /// Rudder, deg (+TEL).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    rudder: f64,
    /// Left aileron, deg (+TED).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    aileron_left: f64,
    /// Right aileron, deg (+TED).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    aileron_right: f64,
    /// Elevator, deg (+TED).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 0.0)]
    elevator: f64,
    /// Free-spin model preset for CG and geometry: target, m1s9, m2s2, m2s4 (default target:
    /// CG at the 25% MAC reference).
    #[arg(long, conflicts_with = "cg")]
    model: Option<Preset>,
    /// CG as X,Y,Z in percent MAC (with the free-spin model's geometry).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_cg)]
    cg: Option<Cg>,
    #[command(flatten)]
    aero: AeroArgs,
    /// Refuse controls outside the tables' range instead of warning.
    #[arg(long)]
    strict: bool,
}

pub fn parse_cg(s: &str) -> Result<Cg, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e} (expected X,Y,Z in percent MAC)"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Cg { x, y, z }),
        _ => Err(format!("`{s}`: expected three finite numbers X,Y,Z")),
    }
}

pub fn coeffs(a: CoeffsArgs) -> Result<()> {
    let opts = a.aero.options();
    let req = spinx::api::CoeffsRequest {
        alpha: a.alpha,
        beta: a.beta,
        p: a.p,
        q: a.q,
        r: a.r,
        v: a.v,
        rudder: a.rudder,
        aileron_left: a.aileron_left,
        aileron_right: a.aileron_right,
        elevator: a.elevator,
        model: a.model.map(|m| m.name().to_owned()),
        cg: a.cg.map(|c| [c.x, c.y, c.z]),
        method: opts.method.name().to_owned(),
        new_lookup: opts.new_lookup,
        symmetric_rotary: opts.symmetric_rotary,
        clamp: opts.clamp,
        osc_through_zero: opts.osc_through_zero,
        strict: a.strict,
        db: a.db.db.clone(),
    };
    let (json, warnings) = spinx::api::coeffs(&req)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    println!("{}", serde_json::Value::Object(json));
    Ok(())
}

pub fn import(mat: &Path, outdir: &Path) -> Result<()> {
    let written = spinx::model::import::import(mat, outdir)?;
    for w in written {
        println!("wrote {w}");
    }
    Ok(())
}
