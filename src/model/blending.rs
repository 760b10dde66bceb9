//! How the body rates are split between the rotary-balance (steady coning) data and the
//! forced-oscillation data (MODEL.md section 4, thesis 2.3.2): pure functions of the rates and
//! of the direction of the air-relative velocity.

use std::fmt;
use std::str::FromStr;

use crate::model::lanes::{Lanes, Mask};

/// A blending method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase", try_from = "String")]
pub enum Method {
    /// Direct Resolution: the rate vector projected on the velocity vector is the steady part.
    Dir,
    /// Hybrid Kalviste: one of three candidate splits, chosen as NASA's GTM code does.
    Hykal,
    /// Two-dimensional Kalviste: HY-KAL with beta = 0 in the equations.
    Kal2d,
    /// Excess Roll Rate: HY-KAL case 2 always, HY-KAL below 15 deg angle of attack.
    Exrr,
    /// Forced-oscillation data only.
    Foo,
    /// Rotary-balance data only (not viable for general motion).
    Rbo,
}

impl Method {
    pub const ALL: [Method; 6] = [
        Method::Dir,
        Method::Hykal,
        Method::Kal2d,
        Method::Exrr,
        Method::Foo,
        Method::Rbo,
    ];

    /// The methods the thesis compared in simulation (RBO is not viable for general motion).
    pub const THESIS: [Method; 5] = [
        Method::Dir,
        Method::Hykal,
        Method::Kal2d,
        Method::Exrr,
        Method::Foo,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Dir => "dir",
            Method::Hykal => "hykal",
            Method::Kal2d => "kal2d",
            Method::Exrr => "exrr",
            Method::Foo => "foo",
            Method::Rbo => "rbo",
        }
    }

    /// The label the thesis uses.
    pub fn label(self) -> &'static str {
        match self {
            Method::Dir => "DIR",
            Method::Hykal => "HY-KAL",
            Method::Kal2d => "2D-KAL",
            Method::Exrr => "EXRR",
            Method::Foo => "FOO",
            Method::Rbo => "RBO",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl TryFrom<String> for Method {
    type Error = String;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut norm = s.to_ascii_lowercase().replace(['-', '_'], "");
        if norm == "2dkal" {
            norm = "kal2d".into();
        }
        Method::ALL
            .into_iter()
            .find(|m| m.name() == norm)
            .ok_or_else(|| {
                format!(
                    "unknown blending method `{s}` (expected one of {})",
                    Method::ALL.map(Method::name).join(", ")
                )
            })
    }
}

/// Below this angle of attack EXRR falls back to HY-KAL (its split is singular at alpha = 0).
pub const EXRR_MIN_ALPHA_DEG: f64 = 15.0;

/// Direction cosines below this magnitude are treated as zero in divisions.
pub const DIVISION_GUARD: f64 = 1e-9;

/// Direction of the air-relative velocity in body axes: (ca cb, sb, sa cb) and the angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flow {
    pub alpha_deg: f64,
    pub ca: f64,
    pub sa: f64,
    pub cb: f64,
    pub sb: f64,
}

impl Flow {
    pub fn from_angles_deg(alpha_deg: f64, beta_deg: f64) -> Flow {
        let (sa, ca) = alpha_deg.to_radians().sin_cos();
        let (sb, cb) = beta_deg.to_radians().sin_cos();
        Flow {
            alpha_deg,
            ca,
            sa,
            cb,
            sb,
        }
    }
}

/// The split of the body rates (rad/s): Omega_ss along the velocity vector, the rest
/// oscillatory. `kalviste_case` is 1, 2 or 3 for the Kalviste-family methods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Split {
    pub omega_ss: f64,
    pub p_osc: f64,
    pub q_osc: f64,
    pub r_osc: f64,
    pub kalviste_case: Option<u8>,
}

impl Split {
    /// The split with a steady part `omega` along (ca cb, sb, sa cb).
    fn steady(
        omega: f64,
        (p, q, r): (f64, f64, f64),
        d: (f64, f64, f64),
        case: Option<u8>,
    ) -> Self {
        Split {
            omega_ss: omega,
            p_osc: p - omega * d.0,
            q_osc: q - omega * d.1,
            r_osc: r - omega * d.2,
            kalviste_case: case,
        }
    }
}

/// Splits body rates (p, q, r) in rad/s by `method`.
pub fn split(method: Method, rates: (f64, f64, f64), flow: &Flow) -> Split {
    let d = (flow.ca * flow.cb, flow.sb, flow.sa * flow.cb);
    match method {
        Method::Dir | Method::Rbo => {
            let omega = rates.0 * d.0 + rates.1 * d.1 + rates.2 * d.2;
            let mut s = Split::steady(omega, rates, d, None);
            if method == Method::Rbo {
                (s.p_osc, s.q_osc, s.r_osc) = (0.0, 0.0, 0.0);
            }
            s
        }
        Method::Foo => Split::steady(0.0, rates, d, None),
        Method::Hykal => kalviste(rates, d),
        Method::Kal2d => {
            // beta = 0 in the equations: d = (ca, 0, sa).
            kalviste(rates, (flow.ca, 0.0, flow.sa))
        }
        Method::Exrr => {
            if flow.alpha_deg < EXRR_MIN_ALPHA_DEG {
                kalviste(rates, d)
            } else {
                let case2 = kalviste_case2(rates, d);
                // Case 2 needs sa cb != 0: at alpha >= 15 deg only beta = +-90 deg fails.
                case2.unwrap_or(Split::steady(0.0, rates, d, Some(3)))
            }
        }
    }
}

/// HY-KAL case 2: Omega_ss = r / (sa cb), r_osc = 0.
fn kalviste_case2((p, q, r): (f64, f64, f64), d: (f64, f64, f64)) -> Option<Split> {
    if d.2.abs() <= DIVISION_GUARD {
        return None;
    }
    let mut s = Split::steady(r / d.2, (p, q, r), d, Some(2));
    s.r_osc = 0.0;
    Some(s)
}

/// The hybrid Kalviste selection over the three candidate splits.
fn kalviste((p, q, r): (f64, f64, f64), d: (f64, f64, f64)) -> Split {
    // Case 2 wins when both 1 and 2 are acceptable, so test it first.
    if r != 0.0
        && let Some(s) = kalviste_case2((p, q, r), d)
        && s.p_osc.abs() <= p.abs()
        && s.p_osc * p >= 0.0
    {
        return s;
    }
    if p != 0.0 && d.0.abs() > DIVISION_GUARD {
        let mut s = Split::steady(p / d.0, (p, q, r), d, Some(1));
        s.p_osc = 0.0;
        if s.r_osc.abs() <= r.abs() && s.r_osc * r >= 0.0 {
            return s;
        }
    }
    Split::steady(0.0, (p, q, r), d, Some(3))
}

/// [`split`] over the lanes of the CPU ensemble kernel, for one method: the same candidate
/// splits, each computed in every lane, and the scalar code's choice made by masks. The
/// operations are the scalar ones in the same order, so every lane equals [`split`] bit for
/// bit (`tests/ensemble.rs`).
#[inline(always)]
pub fn split_lanes<const L: usize>(
    method: Method,
    (p, q, r): (Lanes<L>, Lanes<L>, Lanes<L>),
    alpha_deg: Lanes<L>,
    (ca, sa, cb, sb): (Lanes<L>, Lanes<L>, Lanes<L>, Lanes<L>),
) -> [Lanes<L>; 4] {
    let d = (ca * cb, sb, sa * cb);
    let steady = steady_lanes;
    let zero = Lanes::ZERO;
    match method {
        Method::Dir | Method::Rbo => {
            let omega = p * d.0 + q * d.1 + r * d.2;
            let s = steady(omega, (p, q, r), d);
            if method == Method::Rbo {
                [s[0], zero, zero, zero]
            } else {
                s
            }
        }
        Method::Foo => steady(zero, (p, q, r), d),
        Method::Hykal => kalviste_lanes((p, q, r), d),
        Method::Kal2d => kalviste_lanes((p, q, r), (ca, zero, sa)),
        Method::Exrr => {
            let k = kalviste_lanes((p, q, r), d);
            let (case2, ok2) = kalviste_case2_lanes((p, q, r), d);
            let high = pick(ok2, case2, steady(zero, (p, q, r), d));
            pick(alpha_deg.lt(Lanes::splat(EXRR_MIN_ALPHA_DEG)), k, high)
        }
    }
}

type Rates<const L: usize> = (Lanes<L>, Lanes<L>, Lanes<L>);

/// [`Split::steady`] in lanes: (Omega_ss, p_osc, q_osc, r_osc).
#[inline(always)]
fn steady_lanes<const L: usize>(
    omega: Lanes<L>,
    (p, q, r): Rates<L>,
    d: Rates<L>,
) -> [Lanes<L>; 4] {
    [omega, p - omega * d.0, q - omega * d.1, r - omega * d.2]
}

#[inline(always)]
fn pick<const L: usize>(m: Mask<L>, a: [Lanes<L>; 4], b: [Lanes<L>; 4]) -> [Lanes<L>; 4] {
    crate::model::lanes::array(|k| m.select(a[k], b[k]))
}

/// HY-KAL case 2 in every lane, and where it is defined (|sa cb| above the guard).
#[inline(always)]
fn kalviste_case2_lanes<const L: usize>(
    (p, q, r): Rates<L>,
    d: Rates<L>,
) -> ([Lanes<L>; 4], Mask<L>) {
    let omega = r / d.2;
    let s = [omega, p - omega * d.0, q - omega * d.1, Lanes::ZERO];
    (s, d.2.abs().gt(Lanes::splat(DIVISION_GUARD)))
}

/// [`kalviste`] in every lane: case 2 where it qualifies, else case 1 where it does, else 3.
#[inline(always)]
fn kalviste_lanes<const L: usize>((p, q, r): Rates<L>, d: Rates<L>) -> [Lanes<L>; 4] {
    let zero = Lanes::ZERO;
    let (c2, defined2) = kalviste_case2_lanes((p, q, r), d);
    let ok2 = r
        .ne(zero)
        .and(defined2)
        .and(c2[1].abs().le(p.abs()))
        .and((c2[1] * p).ge(zero));
    let omega1 = p / d.0;
    let c1 = [omega1, zero, q - omega1 * d.1, r - omega1 * d.2];
    let ok1 = p
        .ne(zero)
        .and(d.0.abs().gt(Lanes::splat(DIVISION_GUARD)))
        .and(c1[3].abs().le(r.abs()))
        .and((c1[3] * r).ge(zero));
    let c3 = [zero, p - zero * d.0, q - zero * d.1, r - zero * d.2];
    pick(ok2, c2, pick(ok1, c1, c3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flow(a: f64, b: f64) -> Flow {
        Flow::from_angles_deg(a, b)
    }

    #[test]
    fn dir_reassembles_the_body_rates() {
        let f = flow(47.0, -8.0);
        let rates = (1.3, -0.4, 2.1);
        let s = split(Method::Dir, rates, &f);
        let d = (f.ca * f.cb, f.sb, f.sa * f.cb);
        assert!((s.omega_ss * d.0 + s.p_osc - rates.0).abs() < 1e-14);
        assert!((s.omega_ss * d.1 + s.q_osc - rates.1).abs() < 1e-14);
        assert!((s.omega_ss * d.2 + s.r_osc - rates.2).abs() < 1e-14);
        // The oscillatory part is perpendicular to the velocity.
        assert!((s.p_osc * d.0 + s.q_osc * d.1 + s.r_osc * d.2).abs() < 1e-14);
    }

    #[test]
    fn hykal_case_selection_at_its_boundaries() {
        // cos alpha = 0.6, sin alpha = 0.8 (alpha = 53.13 deg), beta = 0: tan(alpha) = 4/3,
        // and p = 3, r = 4 lies exactly on the case 1/2 boundary in floating point too.
        let f = Flow {
            alpha_deg: 0.8f64.atan2(0.6).to_degrees(),
            ca: 0.6,
            sa: 0.8,
            cb: 1.0,
            sb: 0.0,
        };
        let case = |p, r| split(Method::Hykal, (p, 0.0, r), &f).kalviste_case;
        assert_eq!(case(3.0, 4.1), Some(1)); // |r/p| > tan(alpha)
        assert_eq!(case(3.0, 3.9), Some(2)); // |r/p| < tan(alpha)
        assert_eq!(case(3.0, 4.0), Some(2)); // on the boundary both qualify: case 2 wins
        assert_eq!(case(-3.0, -4.1), Some(1));
        assert_eq!(case(1.0, -1.0), Some(3)); // opposite signs
        assert_eq!(case(0.0, 1.0), Some(3)); // p = 0
        assert_eq!(case(1.0, 0.0), Some(3)); // r = 0
        let s1 = split(Method::Hykal, (3.0, 0.3, 4.1), &f);
        assert_eq!(s1.p_osc, 0.0);
        assert!((s1.omega_ss - 3.0 / f.ca).abs() < 1e-14);
        let s2 = split(Method::Hykal, (3.0, 0.3, 3.9), &f);
        assert_eq!(s2.r_osc, 0.0);
        assert!((s2.omega_ss - 3.9 / f.sa).abs() < 1e-14);
    }

    #[test]
    fn exrr_is_hykal_below_15_deg_and_case_2_above() {
        let rates = (1.0, 0.2, 0.05);
        for a in [0.0, 5.0, 14.99] {
            let f = flow(a, 3.0);
            assert_eq!(
                split(Method::Exrr, rates, &f),
                split(Method::Hykal, rates, &f)
            );
        }
        for a in [15.0, 30.0, 60.0] {
            let f = flow(a, 3.0);
            let s = split(Method::Exrr, (1.0, 0.2, 3.0), &f);
            assert_eq!(s.kalviste_case, Some(2));
            assert_eq!(s.r_osc, 0.0);
        }
    }

    #[test]
    fn kal2d_counts_all_pitch_rate_as_oscillatory() {
        let f = flow(40.0, 12.0);
        let s = split(Method::Kal2d, (1.0, 0.7, 1.5), &f);
        assert_eq!(s.q_osc, 0.7);
    }

    #[test]
    fn foo_and_rbo() {
        let f = flow(40.0, 12.0);
        let foo = split(Method::Foo, (1.0, 0.7, 1.5), &f);
        assert_eq!(
            (foo.omega_ss, foo.p_osc, foo.q_osc, foo.r_osc),
            (0.0, 1.0, 0.7, 1.5)
        );
        let rbo = split(Method::Rbo, (1.0, 0.7, 1.5), &f);
        let dir = split(Method::Dir, (1.0, 0.7, 1.5), &f);
        assert_eq!(rbo.omega_ss, dir.omega_ss);
        assert_eq!((rbo.p_osc, rbo.q_osc, rbo.r_osc), (0.0, 0.0, 0.0));
    }

    #[test]
    fn method_names_parse() {
        assert_eq!("HY-KAL".parse::<Method>().unwrap(), Method::Hykal);
        assert_eq!("2D-KAL".parse::<Method>().unwrap(), Method::Kal2d);
        assert!("kalman".parse::<Method>().unwrap_err().contains("`kalman`"));
        assert_eq!("kal2d".parse::<Method>().unwrap(), Method::Kal2d);
    }
}
