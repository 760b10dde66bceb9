//! What discovery concludes and how sure it is, in words: the verdict, the runner-up, a
//! second effect named after the first, and the run that would tell two effects apart.

use serde::Serialize;

use super::catalog::Effect;

/// Named values written as a JSON object, `{"name": value}`: fitted parameters, their
/// standard errors, their intervals (`{"name": [lo, hi]}`).
pub fn named_as_map<V: Serialize, S: serde::Serializer>(
    p: &[(String, V)],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(p.len()))?;
    for (k, v) in p {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

/// What the discovery concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// One effect explains the discrepancy, significantly better than any other.
    Named,
    /// The best effect is not significantly better than the runner-up: both are named.
    Ambiguous,
    /// No effect is significant, and the residual is at the noise floor.
    None,
    /// The residual stays well above the noise floor after the best effect (or with none).
    Unexplained,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Named => "named",
            Verdict::Ambiguous => "ambiguous",
            Verdict::None => "none",
            Verdict::Unexplained => "unexplained",
        }
    }
}

/// A second effect, named beside the first (stepwise, or as the best pair): its parameters
/// from the joint fit, and the partial F of its columns added to the first's.
#[derive(Debug, Clone, Serialize)]
pub struct SecondEffect {
    pub effect: Effect,
    #[serde(serialize_with = "named_as_map")]
    pub parameters: Vec<(String, f64)>,
    #[serde(serialize_with = "named_as_map")]
    pub parameters_se: Vec<(String, f64)>,
    #[serde(rename = "F")]
    pub f: f64,
    pub threshold: f64,
    /// Share of the baseline's weighted residual it removes beyond the first.
    pub share: f64,
}

/// The candidate ranked next after the named one (after none: the first).
#[derive(Debug, Clone, Serialize)]
pub struct RunnerUp {
    pub effect: Effect,
    /// Its partial F against the baseline.
    #[serde(rename = "F")]
    pub f: f64,
    pub pse: f64,
    /// Its share of the weighted residual (the reduction it achieves alone).
    pub share: f64,
}

/// The run that would tell two effects apart, from what each depends on.
pub fn separating_run(a: Effect, b: Effect, r: f64) -> String {
    use Effect::*;
    let control = |e: Effect| match e {
        AileronEffectiveness => Some("aileron"),
        RudderEffectiveness => Some("rudder"),
        ElevatorEffectiveness => Some("elevator"),
        _ => None,
    };
    let why = match (control(a), control(b)) {
        (Some(c), None) | (None, Some(c)) => format!(
            "a run at another {c} setting: the {c} power's correction scales with the \
             deflection, the other effect's does not"
        ),
        (Some(c), Some(d)) => format!(
            "a run with the {c} and the {d} in other proportions (another setting of either)"
        ),
        (None, None) => match (a, b) {
            (StaticAsymmetry, _) | (_, StaticAsymmetry) => "the other spin direction: an \
                 asymmetry keeps its sign while the spin's moments reverse"
                .to_owned(),
            (Tether, _) | (_, Tether) => "another CG: a tether's moment about the CG changes \
                 with it"
                .to_owned(),
            (Ixz, _) | (_, Ixz) => "another inertia loading or CG: Ixz changes the inertial \
                 moments, not the aerodynamic ones"
                .to_owned(),
            _ => "a run with larger oscillations (another launch, or an oscillatory mode): the \
                 forced-oscillation increments grow with the oscillation rates, the rotary ones \
                 with the steady spin rate"
                .to_owned(),
        },
    };
    format!("{why} (their corrections correlate at r = {r:.2} over the data fitted)")
}
