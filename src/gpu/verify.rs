//! `spinx verify`: the same work on the GPU and on the CPU reference, and how well they agree.
//! (a) coefficients at random states (f32 against f64); (b) states after a short horizon,
//! before chaos amplifies rounding; (c) spin characteristics and modes over full runs.

use std::fmt::Write as _;

use crate::error::Result;
use crate::gpu::{GpuContext, GpuError, GpuTables};
use crate::model::aero::{AeroModel, AeroOptions, AeroState, Controls};
use crate::model::airframe::Preset;
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::sim::initial::InitialCondition;
use crate::sim::run::RunSpec;
use crate::sim::spin::Mode;

/// Pass/fail limits, each with its unit.
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// Largest |GPU - CPU| of a coefficient where both chose the same Kalviste case. 1e-4.
    pub coeff_abs: f64,
    /// Largest |GPU - CPU| of a nondimensional rate (same case). 1e-5.
    pub rate_abs: f64,
    /// Largest share of states whose Kalviste case differs (f32 rounding at a boundary). 1%.
    pub case_mismatch_fraction: f64,
    /// Largest relative state difference after the short horizon (scale max(|x|, 1)). 1e-4.
    pub state_rel: f64,
    /// Smallest share of full runs with the same mode label. 0.85.
    pub mode_agreement: f64,
    /// Largest median |difference| of mean alpha over runs spinning on both, deg. 1.0.
    pub mean_alpha_median_deg: f64,
    /// Largest median |difference| of the mean nondimensional spin rate. 0.01.
    pub spin_rate_median: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            coeff_abs: 1e-4,
            rate_abs: 1e-5,
            case_mismatch_fraction: 0.01,
            state_rel: 1e-4,
            mode_agreement: 0.85,
            mean_alpha_median_deg: 1.0,
            spin_rate_median: 0.01,
        }
    }
}

/// How big each part of the check is.
#[derive(Debug, Clone, Copy)]
pub struct VerifySize {
    /// Random states for (a).
    pub points: usize,
    /// Trajectories for (b) and (c).
    pub runs: usize,
    /// Short horizon of (b), s. The launches of the ensemble are violent (rates up to
    /// ~15 rad/s at high alpha): f32 rounding there grows with an e-folding time of a few
    /// hundredths of a second, from ~1e-6 at 0.25 s to ~1e-3 at 0.5 s, so the horizon where
    /// chaos has not amplified rounding yet is 0.25 s. (Thesis-like launches agree to ~1e-5
    /// after a full second: tests/gpu.rs.)
    pub horizon_s: f64,
    /// Length of the full runs of (c), s (statistics over the second half).
    pub run_s: f64,
    pub seed: u64,
    pub steps_per_dispatch: u32,
}

impl VerifySize {
    /// Checks the sizes make a test: at least one point and one run, and positive, finite
    /// times (a negative or NaN length had compared nothing and reported PASS).
    pub fn check(&self) -> Result<()> {
        if self.points == 0 || self.runs == 0 {
            return Err(crate::error::Error::Invalid(
                "--points and --runs must be at least 1".into(),
            ));
        }
        for (flag, v) in [("--seconds", self.run_s), ("horizon", self.horizon_s)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(crate::error::Error::Invalid(format!(
                    "{flag} {v}: must be positive"
                )));
            }
        }
        Ok(())
    }
}

impl Default for VerifySize {
    fn default() -> Self {
        VerifySize {
            points: 2400,
            runs: 48,
            horizon_s: 0.25,
            run_s: 40.0,
            seed: 2007,
            steps_per_dispatch: crate::gpu::DEFAULT_STEPS_PER_DISPATCH,
        }
    }
}

/// A deterministic generator (xorshift64*), so every run of verify checks the same cases.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[((self.next() * xs.len() as f64) as usize).min(xs.len() - 1)]
    }
}

/// Random controls, model, method and options.
fn random_config(rng: &mut Rng) -> (Preset, Controls, AeroOptions) {
    let preset = rng.pick(&[Preset::M1s9, Preset::M2s2, Preset::M2s4]);
    let controls = Controls {
        rudder: rng.pick(&[-30.0, -15.0, 15.0, 30.0]),
        aileron_left: rng.uniform(-20.0, 20.0),
        aileron_right: rng.uniform(-20.0, 20.0),
        elevator: rng.uniform(-30.0, 20.0),
    };
    let options = AeroOptions {
        method: rng.pick(&Method::ALL),
        new_lookup: rng.next() < 0.25,
        symmetric_rotary: rng.next() < 0.25,
        clamp: rng.next() < 0.25,
        osc_through_zero: rng.next() < 0.25,
    };
    (preset, controls, options)
}

/// A random effects overlay (every aerodynamic effect at once; the tether and Ixz act in the
/// dynamics, which the state checks cover).
fn random_effects(rng: &mut Rng) -> crate::model::effects::Effects {
    let mut asym = [0.0; 9];
    for a in &mut asym {
        *a = rng.uniform(-0.01, 0.01);
    }
    crate::model::effects::Effects {
        aileron_effectiveness: Some(rng.uniform(0.3, 1.5)),
        rudder_effectiveness: Some(rng.uniform(0.3, 1.5)),
        elevator_effectiveness: Some(rng.uniform(0.3, 1.5)),
        rate_damping: Some(rng.uniform(0.5, 1.5)),
        rotary_scale: Some(rng.uniform(0.5, 1.5)),
        static_asymmetry: Some(crate::model::effects::StaticAsymmetry {
            cy: [asym[0], asym[1], asym[2]],
            cl: [asym[3], asym[4], asym[5]],
            cn: [asym[6], asym[7], asym[8]],
        }),
        ..Default::default()
    }
}

/// The full-run ensemble: thesis-like launches with random controls, over the viable methods.
pub fn ensemble(size: &VerifySize) -> Vec<RunSpec> {
    let mut rng = Rng(size.seed ^ 0x9e37_79b9_7f4a_7c15);
    (0..size.runs)
        .map(|i| {
            let (preset, controls, mut options) = random_config(&mut rng);
            options.method = [Method::Dir, Method::Hykal, Method::Kal2d, Method::Exrr][i % 4];
            let spin = -controls.rudder.signum() * rng.uniform(150.0, 300.0);
            let mut s = RunSpec::new(
                format!("verify-{i}"),
                preset.airframe(),
                controls,
                options,
                InitialCondition::Launch {
                    alpha_deg: rng.uniform(40.0, 60.0),
                    beta_deg: rng.uniform(-5.0, 5.0),
                    v_fps: rng.uniform(50.0, 70.0),
                    spin_rate_deg_s: spin,
                    heading_deg: 0.0,
                },
            );
            s.duration_s = size.run_s;
            s.window_s = size.run_s / 2.0;
            s
        })
        .collect()
}

/// One line of the coefficient table.
#[derive(Debug, Clone)]
pub struct Agreement {
    pub name: &'static str,
    pub max_abs: f64,
    pub p99_abs: f64,
    pub limit: f64,
}

/// Everything verify measured.
#[derive(Debug, Clone)]
pub struct VerifyReport {
    pub adapter: String,
    pub points: usize,
    pub coefficients: Vec<Agreement>,
    pub case_mismatches: usize,
    pub horizon_runs: usize,
    pub horizon_s: f64,
    pub state_max_rel: f64,
    pub state_median_rel: f64,
    pub runs: usize,
    pub modes_agree: usize,
    pub both_spinning: usize,
    /// (median, 90th percentile, max) of |GPU - CPU|.
    pub d_mean_alpha: (f64, f64, f64),
    pub d_spin_rate: (f64, f64, f64),
    pub mode_pairs: Vec<(Mode, Mode)>,
    pub tolerances: Tolerances,
    pub failures: Vec<String>,
}

impl VerifyReport {
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }

    /// The agreement table, for a terminal.
    pub fn table(&self) -> String {
        let t = &self.tolerances;
        let mut s = String::new();
        let _ = writeln!(s, "GPU: {}", self.adapter);
        let _ = writeln!(
            s,
            "(a) model at {} random states (all methods and options; every other one with random effects), GPU f32 vs CPU f64, same Kalviste case:",
            self.points
        );
        let _ = writeln!(
            s,
            "    {:<13} {:>11} {:>11} {:>9}",
            "output", "max |err|", "p99 |err|", "limit"
        );
        for a in &self.coefficients {
            let _ = writeln!(
                s,
                "    {:<13} {:>11.2e} {:>11.2e} {:>9.0e} {}",
                a.name,
                a.max_abs,
                a.p99_abs,
                a.limit,
                if a.max_abs <= a.limit { "ok" } else { "FAIL" }
            );
        }
        let _ = writeln!(
            s,
            "    Kalviste case differs at {} of {} states (limit {:.0}%)",
            self.case_mismatches,
            self.points,
            100.0 * t.case_mismatch_fraction
        );
        let _ = writeln!(
            s,
            "(b) state after {} s, {} runs: max relative difference {:.2e} (median {:.2e}, limit {:.0e})",
            self.horizon_s,
            self.horizon_runs,
            self.state_max_rel,
            self.state_median_rel,
            t.state_rel
        );
        let _ = writeln!(
            s,
            "(c) full runs: mode label agrees in {}/{} ({:.0}%, limit {:.0}%)",
            self.modes_agree,
            self.runs,
            100.0 * self.modes_agree as f64 / self.runs.max(1) as f64,
            100.0 * t.mode_agreement
        );
        let _ = writeln!(
            s,
            "    spinning on both ({} runs): |d mean alpha| median {:.3} deg, p90 {:.3}, max {:.3} (median limit {})",
            self.both_spinning,
            self.d_mean_alpha.0,
            self.d_mean_alpha.1,
            self.d_mean_alpha.2,
            t.mean_alpha_median_deg
        );
        let _ = writeln!(
            s,
            "    |d mean spin rate| median {:.4}, p90 {:.4}, max {:.4} (median limit {})",
            self.d_spin_rate.0, self.d_spin_rate.1, self.d_spin_rate.2, t.spin_rate_median
        );
        let disagree: Vec<String> = self
            .mode_pairs
            .iter()
            .filter(|(a, b)| a != b)
            .map(|(c, g)| format!("cpu {} / gpu {}", c.name(), g.name()))
            .collect();
        if !disagree.is_empty() {
            let _ = writeln!(s, "    disagreements: {}", disagree.join(", "));
        }
        let _ = write!(
            s,
            "{}",
            if self.passed() {
                "verify: PASS".to_owned()
            } else {
                format!("verify: FAIL: {}", self.failures.join("; "))
            }
        );
        s
    }
}

fn quantiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.9), v[v.len() - 1])
}

/// Runs the three checks.
pub fn verify(
    ctx: &GpuContext,
    tables: &GpuTables,
    db: &Database,
    size: &VerifySize,
    tol: Tolerances,
) -> Result<std::result::Result<VerifyReport, GpuError>> {
    size.check()?;
    // (a) Coefficients at random states, over every method and option.
    let mut rng = Rng(size.seed);
    // Every other point with an effects overlay, from a stream of its own.
    let mut effects_rng = Rng(size.seed ^ 0x0eff_ec75);
    let mut points = Vec::with_capacity(size.points);
    let mut cpu = Vec::with_capacity(size.points);
    for i in 0..size.points {
        let (preset, controls, options) = random_config(&mut rng);
        let effects = if i % 2 == 1 {
            random_effects(&mut effects_rng)
        } else {
            Default::default()
        };
        let x = [
            rng.uniform(-5.0, 90.0),
            rng.uniform(-40.0, 40.0),
            rng.uniform(-6.0, 6.0),
            rng.uniform(-2.5, 2.5),
            rng.uniform(-6.0, 6.0),
            rng.uniform(40.0, 95.0),
        ];
        let model = AeroModel::with_effects(db, options, controls, &preset.airframe(), &effects)?;
        let out = model.eval(&AeroState::from_angles(x[0], x[1], x[2], x[3], x[4], x[5]));
        cpu.push(out);
        let mut spec = RunSpec::new(
            "point",
            preset.airframe(),
            controls,
            options,
            InitialCondition::Entry {
                alpha_deg: 0.0,
                v_fps: 1.0,
                heading_deg: 0.0,
            },
        );
        spec.effects = effects;
        points.push((spec, x));
    }
    let gpu = match ctx.coefficients(tables, &points) {
        Ok(g) => g,
        Err(e) => return Ok(Err(e)),
    };
    // The six coefficients, then the blending split.
    let names: Vec<&'static str> = crate::model::coeffs::BODY
        .into_iter()
        .chain(crate::model::coeffs::SPLIT)
        .collect();
    let mut errs: Vec<Vec<f64>> = vec![Vec::new(); 10];
    let mut case_mismatches = 0;
    for (c, g) in cpu.iter().zip(&gpu) {
        let gcase = g[10] as u8;
        let ccase = c.kalviste_case.unwrap_or(0);
        if gcase != ccase {
            case_mismatches += 1;
            continue;
        }
        let want = [
            c.coeffs[0],
            c.coeffs[1],
            c.coeffs[2],
            c.coeffs[3],
            c.coeffs[4],
            c.coeffs[5],
            c.omega_ss_hat,
            c.p_osc_hat,
            c.q_osc_hat,
            c.r_osc_hat,
        ];
        for k in 0..10 {
            errs[k].push((g[k] - want[k]).abs());
        }
    }
    let coefficients: Vec<Agreement> = errs
        .into_iter()
        .enumerate()
        .map(|(k, e)| {
            let (_, _, max) = quantiles(e.clone());
            let mut s = e;
            s.sort_by(f64::total_cmp);
            let p99 = if s.is_empty() {
                0.0
            } else {
                s[((s.len() - 1) as f64 * 0.99) as usize]
            };
            Agreement {
                name: names[k],
                max_abs: max,
                p99_abs: p99,
                limit: if k < 6 { tol.coeff_abs } else { tol.rate_abs },
            }
        })
        .collect();

    // (b) The short horizon.
    let full = ensemble(size);
    let short: Vec<RunSpec> = full
        .iter()
        .map(|s| {
            let mut s = s.clone();
            s.duration_s = size.horizon_s;
            s.window_s = size.horizon_s / 2.0;
            s
        })
        .collect();
    let g_short = match ctx.simulate(tables, &short, size.steps_per_dispatch) {
        Ok(g) => g,
        Err(e) => return Ok(Err(e)),
    };
    let c_short = crate::sim::ensemble::simulate_ensemble(db, &short, 0)?;
    let mut rel = Vec::new();
    for (c, g) in c_short.iter().zip(&g_short) {
        let (a, b) = (c.final_state.to_array(), g.final_state.to_array());
        let e = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs() / x.abs().max(1.0))
            .fold(0.0, f64::max);
        rel.push(if e.is_finite() { e } else { f64::INFINITY });
    }
    let (state_median_rel, _, state_max_rel) = quantiles(rel);

    // (c) Full runs.
    let g_full = match ctx.simulate(tables, &full, size.steps_per_dispatch) {
        Ok(g) => g,
        Err(e) => return Ok(Err(e)),
    };
    let c_full = crate::sim::ensemble::simulate_ensemble(db, &full, 0)?;
    let mut mode_pairs = Vec::new();
    let mut da = Vec::new();
    let mut dr = Vec::new();
    for (c, g) in c_full.iter().zip(&g_full) {
        let (cc, gc) = (&c.characteristics, &g.characteristics);
        mode_pairs.push((cc.mode, gc.mode));
        let spinning = |m: Mode| !matches!(m, Mode::None | Mode::Divergent | Mode::NoStart);
        if spinning(cc.mode) && spinning(gc.mode) {
            if let (Some(x), Some(y)) = (cc.mean_alpha_deg, gc.mean_alpha_deg) {
                da.push((x - y).abs());
            }
            if let (Some(x), Some(y)) = (cc.mean_spin_rate_hat, gc.mean_spin_rate_hat) {
                dr.push((x - y).abs());
            }
        }
    }
    let modes_agree = mode_pairs.iter().filter(|(a, b)| a == b).count();
    let both_spinning = da.len();
    let d_mean_alpha = quantiles(da);
    let d_spin_rate = quantiles(dr);

    let mut failures = Vec::new();
    for a in &coefficients {
        if a.max_abs.is_nan() || a.max_abs > a.limit {
            failures.push(format!(
                "{} differs by {:.2e} (limit {:.0e})",
                a.name, a.max_abs, a.limit
            ));
        }
    }
    if case_mismatches as f64 > tol.case_mismatch_fraction * size.points as f64 {
        failures.push(format!("Kalviste case differs at {case_mismatches} states"));
    }
    if state_max_rel.is_nan() || state_max_rel > tol.state_rel {
        failures.push(format!(
            "short-horizon state differs by {state_max_rel:.2e}"
        ));
    }
    if (modes_agree as f64) < tol.mode_agreement * full.len() as f64 {
        failures.push(format!("modes agree in only {modes_agree}/{}", full.len()));
    }
    if d_mean_alpha.0 > tol.mean_alpha_median_deg {
        failures.push(format!(
            "median mean-alpha difference {:.3} deg",
            d_mean_alpha.0
        ));
    }
    if d_spin_rate.0 > tol.spin_rate_median {
        failures.push(format!("median spin-rate difference {:.4}", d_spin_rate.0));
    }
    Ok(Ok(VerifyReport {
        adapter: ctx.adapter.describe(),
        points: size.points,
        coefficients,
        case_mismatches,
        horizon_runs: short.len(),
        horizon_s: size.horizon_s,
        state_max_rel,
        state_median_rel,
        runs: full.len(),
        modes_agree,
        both_spinning,
        d_mean_alpha,
        d_spin_rate,
        mode_pairs,
        tolerances: tol,
        failures,
    }))
}
