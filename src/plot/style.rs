//! What every plot shares: the axis labels of the sweep columns, the mode colours, and the
//! font.

use std::path::PathBuf;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::sim::spin::Mode;

/// Lines of a legend's note (13 pt), the first at (`x`, `y`), each `step` pixels below the
/// last.
pub fn note_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    lines: &[&str],
    (x, y): (i32, i32),
    step: i32,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    for (i, line) in lines.iter().enumerate() {
        area.draw(&Text::new(
            *line,
            (x, y + step * i as i32),
            ("sans-serif", 13),
        ))?;
    }
    Ok(())
}

/// Axis and colour labels with units, for the columns sweeps write.
pub fn label(column: &str) -> String {
    let known: &[(&str, &str)] = &[
        ("controls.aileron_with_spin", "with-spin aileron, deg"),
        ("rudder", "rudder (+TEL), deg"),
        ("controls.rudder", "rudder (+TEL), deg"),
        ("aileron_left", "left aileron (+TED), deg"),
        ("aileron_right", "right aileron (+TED), deg"),
        ("elevator", "elevator (+TED), deg"),
        ("controls.elevator", "elevator (+TED), deg"),
        ("cg_x", "CG, % MAC"),
        ("cg.x", "CG, % MAC"),
        ("controls.schedule.0.rudder", "recovery rudder (+TEL), deg"),
        (
            "controls.schedule.0.elevator",
            "recovery elevator (+TED, nose down), deg",
        ),
        ("controls.schedule.0.after_s", "recovery input at, s"),
        ("recovery_turns", "turns for recovery"),
        ("recovery_s", "time to recover, s"),
        ("altitude_lost_ft", "altitude lost, ft"),
        ("full_scale_recovery_s", "time to recover, full scale, s"),
        (
            "full_scale_altitude_lost_ft",
            "altitude lost, full scale, ft",
        ),
        ("cg_z", "CG z (down), % MAC"),
        ("alpha0_deg", "launch angle of attack, deg"),
        ("initial.alpha_deg", "launch angle of attack, deg"),
        ("spin_rate0_deg_s", "launch spin rate (+ right), deg/s"),
        (
            "initial.spin_rate_deg_s",
            "launch spin rate (+ right), deg/s",
        ),
        ("v0_fps", "launch airspeed, ft/s"),
        ("initial.v_fps", "launch airspeed, ft/s"),
        (
            "effects.aileron_effectiveness",
            "aileron effectiveness (factor on the tables)",
        ),
        (
            "effects.rate_damping",
            "rate damping (factor on the forced-oscillation increments)",
        ),
        (
            "effects.rotary_scale",
            "rotary factor (on the rotary-balance increments)",
        ),
        (
            "effects.rudder_effectiveness",
            "rudder effectiveness (factor on the tables)",
        ),
        ("effects.asymmetry_cn0", "yawing-moment asymmetry Cn0"),
        ("mean_alpha_deg", "mean angle of attack, deg"),
        ("rms_alpha_deg", "RMS angle of attack, deg"),
        ("mean_beta_deg", "mean sideslip, deg"),
        ("rms_beta_deg", "RMS sideslip, deg"),
        ("mean_spin_rate_hat", "mean spin rate Omega b/2V"),
        ("rms_spin_rate_hat", "RMS spin rate Omega b/2V"),
        ("mean_sec_per_turn", "mean seconds per turn"),
        ("rms_sec_per_turn", "RMS seconds per turn"),
        ("mean_v_fps", "mean airspeed, ft/s"),
        ("rms_v_fps", "RMS airspeed, ft/s"),
    ];
    known
        .iter()
        .find(|(k, _)| *k == column)
        .map_or_else(|| column.to_owned(), |(_, l)| l.to_string())
}

/// The least and greatest of `values` (`(inf, -inf)` when there are none, so `lo <= hi` says
/// whether there was one).
pub fn extent(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    values
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
}

/// The smallest gap between distinct values of `v` (in any order); infinite with fewer than
/// two distinct values. A grid's spacing, a lattice's step.
pub fn min_spacing(v: &[f64]) -> f64 {
    let mut u = v.to_vec();
    u.sort_by(f64::total_cmp);
    u.windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
}

/// The colour of periodic orbits (cycle branches on a bifurcation diagram, their boundaries on
/// a map). Dark brown: apart from the branches' colours and from the oscillatory mode's
/// orange.
pub const CYCLE_COLOR: RGBColor = RGBColor(120, 40, 0);

/// The colour of steady spins (their branches on a bifurcation diagram, their boundaries on a
/// map); spiral dives take the spiral dive's map colour on the diagram.
pub const SPIN_COLOR: RGBColor = RGBColor(30, 30, 30);

/// The colour of each mode on a map.
pub fn mode_color(m: Mode) -> RGBColor {
    match m {
        Mode::None => RGBColor(200, 200, 200),
        Mode::SpiralDive => RGBColor(0, 109, 91),
        Mode::SteepNonoscillatory => RGBColor(31, 119, 180),
        Mode::Oscillatory => RGBColor(255, 127, 14),
        Mode::Flat => RGBColor(148, 103, 189),
        Mode::Erratic => RGBColor(214, 39, 40),
        Mode::Divergent => RGBColor(30, 30, 30),
        Mode::NoStart => RGBColor(255, 255, 255),
    }
}

/// The font, registered once: `$SPINX_FONT` (a .ttf file) if set, else DejaVu Sans compiled
/// into the binary (the `dejavu` crate), so plots need no font on a slim cluster image.
pub fn ensure_font() -> Result<()> {
    use std::sync::OnceLock;
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let (bytes, from): (&'static [u8], String) = match std::env::var_os("SPINX_FONT") {
            Some(p) => {
                let p = PathBuf::from(p);
                let bytes =
                    std::fs::read(&p).map_err(|e| format!("SPINX_FONT={}: {e}", p.display()))?;
                // The plotting library keeps fonts for the whole process.
                (
                    Box::leak(bytes.into_boxed_slice()),
                    format!("SPINX_FONT={}", p.display()),
                )
            }
            None => (
                dejavu::sans::regular(),
                "the compiled-in DejaVu Sans".to_owned(),
            ),
        };
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{from}: not a TrueType font the plots can use"))
    })
    .clone()
    .map_err(Error::Invalid)
}

/// A tick label: the fewest decimals that give the value (`10`, not `10.0`; `0.25`). Fewer
/// decimal points also means fewer of the plotting library's small-size points, which it sets
/// a pixel high.
pub fn tick(v: &f64) -> String {
    let v = *v + 0.0;
    for d in 0..6 {
        let s = format!("{v:.d$}");
        if s.parse::<f64>()
            .is_ok_and(|r| (r - v).abs() <= 1e-9 * v.abs().max(1.0))
        {
            return if s == "-0" { "0".into() } else { s };
        }
    }
    format!("{v:.6}")
}

#[cfg(test)]
mod tick_tests {
    #[test]
    fn ticks_use_the_fewest_decimals() {
        use super::tick;
        assert_eq!(tick(&10.0), "10");
        assert_eq!(tick(&-500.0), "-500");
        assert_eq!(tick(&0.25), "0.25");
        assert_eq!(tick(&0.30000000000000004), "0.3");
        assert_eq!(tick(&-0.0), "0");
    }
}
