//! Every steady spin of a configuration: damped Newton from a grid of starts over alpha 0-90
//! deg, both spin directions and several rates, then the solutions deduplicated and their
//! stability found.

use serde::Serialize;

use crate::model::aero::AeroState;
use crate::steady::equilibrium::{MAX_ALPHA_DEG, SteadySpin, Unknowns, solve, state};
use crate::steady::plant::Plant;
use crate::steady::stability::{Stability, stability};

/// The starts: every alpha with every |Omega b/2V|, in both directions, at beta 0; and the
/// low alphas (`sideslip_alpha_deg`) again at each large sideslip of `beta_deg`, where steady
/// spins of large sideslip lie (b25r4's saddle near alpha 8.7 deg and beta 28 deg is
/// reached only from there). The velocity straight down (eta = 0), V from the weight balance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StartGrid {
    pub alpha_deg: Vec<f64>,
    pub spin_rate_hat: Vec<f64>,
    /// The sideslips of the extra starts, deg.
    pub beta_deg: Vec<f64>,
    /// The alphas of the extra starts, deg.
    pub sideslip_alpha_deg: Vec<f64>,
}

impl Default for StartGrid {
    /// Alpha 0-90 deg every 5 deg; |Omega b/2V| 0.05, 0.15, 0.3 and 0.5; and alpha 5-30 deg
    /// every 5 deg at beta -25 and +25 deg.
    fn default() -> Self {
        StartGrid {
            alpha_deg: (0..=18).map(|i| 5.0 * i as f64).collect(),
            spin_rate_hat: vec![0.05, 0.15, 0.3, 0.5],
            beta_deg: vec![-25.0, 25.0],
            sideslip_alpha_deg: (1..=6).map(|i| 5.0 * i as f64).collect(),
        }
    }
}

impl StartGrid {
    /// Every start as (alpha deg, beta deg, |Omega b/2V|), each taken in both directions.
    pub fn starts(&self) -> Vec<(f64, f64, f64)> {
        let mut v = Vec::new();
        for &a in &self.alpha_deg {
            for &w in &self.spin_rate_hat {
                v.push((a, 0.0, w));
            }
        }
        for &b in &self.beta_deg {
            for &a in &self.sideslip_alpha_deg {
                for &w in &self.spin_rate_hat {
                    v.push((a, b, w));
                }
            }
        }
        v
    }

    pub fn len(&self) -> usize {
        2 * self.starts().len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// What the grid covers, for messages.
    pub fn describe(&self) -> String {
        let range = |v: &[f64]| match (v.first(), v.last()) {
            (Some(a), Some(b)) => format!("{a}-{b}"),
            _ => "none".into(),
        };
        let sideslip = if self.beta_deg.is_empty() {
            String::new()
        } else {
            format!(
                ", and alpha {} deg at beta {} deg",
                range(&self.sideslip_alpha_deg),
                self.beta_deg
                    .iter()
                    .map(|b| b.to_string())
                    .collect::<Vec<_>>()
                    .join(" and ")
            )
        };
        format!(
            "{} starts: alpha {} deg ({} values) x |Omega b/2V| {} ({} values) x both directions{sideslip}",
            self.len(),
            range(&self.alpha_deg),
            self.alpha_deg.len(),
            range(&self.spin_rate_hat),
            self.spin_rate_hat.len()
        )
    }
}

/// The start at `alpha_deg`, `beta_deg` and signed rate `w`: the airspeed at which the
/// aerodynamic force equals the weight (the coefficients do not depend on V at a fixed
/// Omega b/2V).
pub fn start(plant: &Plant, alpha_deg: f64, beta_deg: f64, w: f64) -> Unknowns {
    let mut z = [
        alpha_deg.to_radians(),
        beta_deg.to_radians(),
        60.0,
        w,
        0.0,
        0.0,
    ];
    let s = state(&z, plant.b_ft());
    let c = plant
        .model
        .eval(&AeroState::from_body_velocity(s.vel, s.omega))
        .coeffs;
    let cf = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().max(0.05);
    let q_s = plant.rho * plant.airframe.geometry.s_ft2;
    z[2] = (2.0 * plant.weight_lb() / (q_s * cf)).sqrt();
    z
}

/// No table holds data past |beta| = 45 deg, nor below alpha = -30 deg (the lowest breakpoint
/// of any table): a steady spin found there rests on linear extrapolation alone and is not
/// reported. Above, |alpha| <= [`MAX_ALPHA_DEG`].
pub const MAX_BETA_DEG: f64 = 45.0;
pub const MIN_ALPHA_DEG: f64 = -30.0;

/// Whether the steady spin `z` lies where the tables hold data (see [`MAX_BETA_DEG`]).
fn within_the_data(z: &Unknowns) -> bool {
    let (a, b) = (z[0].to_degrees(), z[1].to_degrees());
    a.abs() <= MAX_ALPHA_DEG && a >= MIN_ALPHA_DEG && b.abs() <= MAX_BETA_DEG
}

/// One steady spin, found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Found {
    #[serde(flatten)]
    pub spin: SteadySpin,
    /// None where the eigenvalues could not be found.
    pub stability: Option<Stability>,
    /// The unknowns (for seeding a run or a continuation).
    #[serde(skip)]
    pub z: Unknowns,
}

impl Found {
    pub fn of(plant: &Plant, z: Unknowns, residual: f64) -> Found {
        Found {
            spin: SteadySpin::of(&z, plant.b_ft(), residual),
            stability: stability(plant, &z),
            z,
        }
    }

    pub fn stable(&self) -> bool {
        self.stability.as_ref().is_some_and(|s| s.stable)
    }
}

/// Two solutions are one when alpha and beta agree within 0.01 deg, Omega b/2V (signed) within
/// 1e-4 and V within 0.01%.
pub fn same(a: &Unknowns, b: &Unknowns) -> bool {
    (a[0] - b[0]).abs().to_degrees() < 0.01
        && (a[1] - b[1]).abs().to_degrees() < 0.01
        && (a[3] - b[3]).abs() < 1e-4
        && (a[2] - b[2]).abs() < 1e-4 * a[2].abs().max(b[2].abs())
}

/// The outcome of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    /// Distinct steady spins, right spins first, each direction by alpha.
    pub found: Vec<Found>,
    /// Starts tried.
    pub tried: usize,
}

/// Every steady spin reachable from the starts of `grid`.
pub fn find_all(plant: &Plant, grid: &StartGrid) -> Search {
    let mut sols: Vec<(Unknowns, f64)> = Vec::new();
    // The starts at beta 0 in both directions first, then those at large sideslip: a solution
    // reached from both is kept as the first found it.
    let starts = grid.starts();
    let (level, sideslip): (Vec<_>, Vec<_>) = starts.iter().partition(|s| s.1 == 0.0);
    for group in [level, sideslip] {
        for sign in [1.0, -1.0] {
            for &(a, b, w) in &group {
                let Ok(c) = solve(plant, start(plant, a, sign * b, sign * w)) else {
                    continue;
                };
                if !within_the_data(&c.x) {
                    continue;
                }
                if !sols.iter().any(|(z, _)| same(z, &c.x)) {
                    sols.push((c.x, c.residual));
                }
            }
        }
    }
    sols.sort_by(|a, b| {
        (b.0[3] >= 0.0)
            .cmp(&(a.0[3] >= 0.0))
            .then(a.0[0].total_cmp(&b.0[0]))
    });
    Search {
        found: sols
            .into_iter()
            .map(|(z, r)| Found::of(plant, z, r))
            .collect(),
        tried: grid.len(),
    }
}
