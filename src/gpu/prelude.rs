//! The WGSL prelude: every constant the kernels share with the Rust side, generated from the
//! Rust definitions when the pipeline is built and put in front of `shaders/*.wgsl`, so the
//! two cannot drift. The shader files declare none of these themselves (`tests/gpu.rs`).

use std::fmt::Write as _;

use super::pack::{INDEX_CONSTANTS, TABLES};
use super::pack_runs::method_index;
use crate::model::aero::MIN_AIRSPEED_FPS;
use crate::model::airframe::G_FTPS2;
use crate::model::blending::{DIVISION_GUARD, EXRR_MIN_ALPHA_DEG, Method};
use crate::sim::spin::Mode;

/// A prelude constant's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// An index or bit (`u32` in WGSL).
    Index(u32),
    /// A physical constant (`f32` in WGSL), from its f64 definition.
    Real(f64),
}

/// Every shared constant as (WGSL name, value), in the order the prelude declares them:
/// buffer indices (`P_*` parameters, `F_*` option bits, `S_*` state, `X_*`/`Y_*` of the
/// coefficient kernel), table descriptors (`T_*`), blending methods (`M_*`, from
/// `Method::ALL`), mode labels (`MODE_*`, from `Mode::ALL`), then the physical constants.
pub fn constants() -> Vec<(String, Value)> {
    let index = |v: usize| Value::Index(u32::try_from(v).expect("an index fits in u32"));
    let mut out: Vec<(String, Value)> = INDEX_CONSTANTS
        .iter()
        .map(|(name, v)| (name.to_string(), index(*v)))
        .collect();
    out.extend(
        TABLES
            .iter()
            .enumerate()
            .map(|(i, name)| (name.to_string(), index(i))),
    );
    out.extend(Method::ALL.iter().map(|m| {
        (
            format!("M_{}", m.name().to_ascii_uppercase()),
            Value::Index(method_index(*m)),
        )
    }));
    // The labels the kernel's settle rule gives (spin.wgsl, `acc_mode`): each mode's place in
    // `Mode::ALL`. A run without a start never reaches the device.
    out.extend(
        Mode::ALL
            .iter()
            .enumerate()
            .filter(|(_, m)| **m != Mode::NoStart)
            .map(|(i, m)| (format!("MODE_{}", m.name().to_ascii_uppercase()), index(i))),
    );
    for (name, v) in [
        ("TAU", std::f64::consts::TAU),
        ("DEG", 180.0 / std::f64::consts::PI),
        ("G_FTPS2", G_FTPS2),
        ("MIN_AIRSPEED_FPS", MIN_AIRSPEED_FPS),
        ("DIVISION_GUARD", DIVISION_GUARD),
        ("EXRR_MIN_ALPHA_DEG", EXRR_MIN_ALPHA_DEG),
    ] {
        out.push((name.to_owned(), Value::Real(v)));
    }
    out
}

/// The prelude's WGSL source: one `const` per shared constant.
pub fn wgsl_prelude() -> String {
    let mut s = String::from(
        "// Generated from the Rust definitions by src/gpu/prelude.rs when the pipeline is \
         built: do not declare these in shaders/*.wgsl.\n",
    );
    for (name, v) in constants() {
        let _ = match v {
            Value::Index(i) => writeln!(s, "const {name}: u32 = {i}u;"),
            // `{:?}` prints the shortest decimal that reads back as the same f64, always with
            // a decimal point or an exponent: a valid WGSL float literal.
            Value::Real(x) => writeln!(s, "const {name}: f32 = {x:?};"),
        };
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_reals_are_float_literals() {
        let c = constants();
        let mut names: Vec<&str> = c.iter().map(|(n, _)| n.as_str()).collect();
        names.sort_unstable();
        let before = names.len();
        names.dedup();
        assert_eq!(names.len(), before, "a prelude constant is named twice");
        for (name, v) in &c {
            if let Value::Real(x) = v {
                let lit = format!("{x:?}");
                assert!(
                    lit.contains(['.', 'e']),
                    "{name} = {lit} is no float literal"
                );
                assert_eq!(lit.parse::<f64>().unwrap(), *x);
            }
        }
    }
}
