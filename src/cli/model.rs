//! `coeffs` and `import-gtm`: the model at one state, and NASA's MAT file as a database.

use std::path::Path;

use anyhow::{Result, bail};
use clap::Args;

use spinx::model::aero::{AeroModel, AeroState, Controls};
use spinx::model::airframe::{Cg, Preset};

use super::{AeroArgs, DbArg, check_controls};

#[derive(Args)]
pub struct CoeffsArgs {
    #[command(flatten)]
    db: DbArg,
    /// Angle of attack, deg.
    #[arg(long)]
    alpha: f64,
    /// Sideslip, deg.
    #[arg(long)]
    beta: f64,
    /// Body roll rate, deg/s.
    #[arg(long)]
    p: f64,
    /// Body pitch rate, deg/s.
    #[arg(long)]
    q: f64,
    /// Body yaw rate, deg/s.
    #[arg(long)]
    r: f64,
    /// Airspeed, ft/s.
    #[arg(long)]
    v: f64,
    /// Rudder, deg (+TEL).
    #[arg(long, default_value_t = 0.0)]
    rudder: f64,
    /// Left aileron, deg (+TED).
    #[arg(long, default_value_t = 0.0)]
    aileron_left: f64,
    /// Right aileron, deg (+TED).
    #[arg(long, default_value_t = 0.0)]
    aileron_right: f64,
    /// Elevator, deg (+TED).
    #[arg(long, default_value_t = 0.0)]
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
    for (name, v) in [
        ("alpha", a.alpha),
        ("beta", a.beta),
        ("p", a.p),
        ("q", a.q),
        ("r", a.r),
        ("v", a.v),
    ] {
        if !v.is_finite() {
            bail!("--{name}: must be finite, got {v}");
        }
    }
    if a.v <= 0.0 {
        bail!("--v: airspeed must be positive, got {}", a.v);
    }
    let db = a.db.load(None)?;
    let mut airframe = a.model.unwrap_or(Preset::Target).airframe();
    if let Some(cg) = a.cg {
        airframe.cg = cg;
    }
    let controls = Controls {
        rudder: a.rudder,
        aileron_left: a.aileron_left,
        aileron_right: a.aileron_right,
        elevator: a.elevator,
    };
    check_controls(&db, &controls, a.strict, "controls")?;
    let model = AeroModel::new_direct(&db, a.aero.options(), controls, &airframe)?;
    let out = model.eval(&AeroState::from_angles(
        a.alpha,
        a.beta,
        a.p.to_radians(),
        a.q.to_radians(),
        a.r.to_radians(),
        a.v,
    ));
    let c = out.coeffs;
    let json = serde_json::json!({
        "CX": c[0], "CY": c[1], "CZ": c[2], "Cl": c[3], "Cm": c[4], "Cn": c[5],
        "omega_ss_hat": out.omega_ss_hat,
        "p_osc_hat": out.p_osc_hat,
        "q_osc_hat": out.q_osc_hat,
        "r_osc_hat": out.r_osc_hat,
        "kalviste_case": out.kalviste_case,
    });
    if c.iter().any(|v| !v.is_finite()) {
        bail!("the model gave a non-finite coefficient at this state");
    }
    println!("{json}");
    Ok(())
}

pub fn import(mat: &Path, outdir: &Path) -> Result<()> {
    let written = spinx::model::import::import(mat, outdir)?;
    for w in written {
        println!("wrote {w}");
    }
    Ok(())
}
