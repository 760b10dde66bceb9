//! Agreement with `../shared/reference/coeff-vectors.csv`: coefficients about the CG and the
//! blended nondimensional rates from an independent implementation of MODEL.md, at 120 seeded
//! states over every method and option, to 1e-9.

mod common;

use std::collections::HashMap;

use spinx::model::aero::{AeroModel, AeroOptions, AeroState, Controls};
use spinx::model::airframe::Preset;
use spinx::model::blending::Method;

const TOL: f64 = 1e-9;

#[test]
fn coefficients_match_the_independent_implementation() {
    let Some(db) = common::gtm() else { return };
    let path = common::reference_file("coeff-vectors.csv");
    let mut reader = csv::Reader::from_path(&path).expect("reference vectors readable");
    let header = reader.headers().unwrap().clone();
    let mut worst: HashMap<String, (f64, usize)> = HashMap::new();
    let mut failures = Vec::new();
    let mut rows = 0;
    for (i, rec) in reader.records().enumerate() {
        let rec = rec.unwrap();
        let get = |name: &str| -> &str { &rec[header.iter().position(|h| h == name).unwrap()] };
        let num = |name: &str| -> f64 { get(name).parse().unwrap() };
        let method: Method = get("method").parse().unwrap();
        let mut options = AeroOptions {
            method,
            ..AeroOptions::default()
        };
        match get("option") {
            "none" => {}
            "new_lookup" => options.new_lookup = true,
            "symmetric_rotary" => options.symmetric_rotary = true,
            "clamp" => options.clamp = true,
            other => panic!("unknown option {other}"),
        }
        let airframe = get("model").parse::<Preset>().unwrap().airframe();
        let controls = Controls {
            rudder: num("rudder"),
            aileron_left: num("aileron_left"),
            aileron_right: num("aileron_right"),
            elevator: num("elevator"),
        };
        let state = AeroState::from_angles(
            num("alpha_deg"),
            num("beta_deg"),
            num("p_deg_s").to_radians(),
            num("q_deg_s").to_radians(),
            num("r_deg_s").to_radians(),
            num("v_fps"),
        );
        let out = AeroModel::new(db, options, controls, &airframe)
            .unwrap()
            .eval(&state);
        let got = [
            ("CX", out.coeffs[0]),
            ("CY", out.coeffs[1]),
            ("CZ", out.coeffs[2]),
            ("Cl", out.coeffs[3]),
            ("Cm", out.coeffs[4]),
            ("Cn", out.coeffs[5]),
            ("omega_ss_hat", out.omega_ss_hat),
            ("p_osc_hat", out.p_osc_hat),
            ("q_osc_hat", out.q_osc_hat),
            ("r_osc_hat", out.r_osc_hat),
        ];
        for (name, v) in got {
            let want = num(name);
            let err = (v - want).abs();
            let e = worst.entry(name.to_owned()).or_insert((0.0, 0));
            if err > e.0 {
                *e = (err, i);
            }
            if err > TOL {
                failures.push(format!(
                    "row {} ({} {} {}): {name} = {v}, reference {want} (error {err:.3e})",
                    i + 2,
                    get("method"),
                    get("option"),
                    get("model")
                ));
            }
        }
        rows += 1;
    }
    assert_eq!(rows, 120);
    let mut w: Vec<_> = worst.into_iter().collect();
    w.sort_by(|a, b| a.0.cmp(&b.0));
    eprintln!("worst errors: {w:?}");
    assert!(
        failures.is_empty(),
        "{} mismatches:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
