//! The names of the aerodynamic coefficients, defined once: every 6-vector of coefficients in
//! spinx is in the order of [`BODY`] (body axes, moments about the CG unless said otherwise),
//! and every wind-axis one in the order of [`WIND`].

/// Body-axis force and moment coefficients: X forward, Y right, Z down; roll, pitch, yaw.
pub const BODY: [&str; 6] = ["CX", "CY", "CZ", "Cl", "Cm", "Cn"];

/// The longitudinal three of [`BODY`] (the tables that carry only these: pitch rate,
/// elevator).
pub const LONGITUDINAL: [&str; 3] = ["CX", "CZ", "Cm"];

/// The lateral-directional three of [`BODY`] (roll and yaw rate tables, ailerons, rudder).
pub const LATERAL: [&str; 3] = ["CY", "Cl", "Cn"];

/// The axes the thesis matched measured runs in (Fig. 4.50): lift and drag (wind axes in the
/// plane of symmetry), then side force and the three body moments.
pub const WIND: [&str; 6] = ["CL", "CD", "CY", "Cl", "Cm", "Cn"];

/// The blending split the model reports beside the coefficients, nondimensional: the steady
/// (rotary) rate Omega^ss b/2V and the oscillatory rates p b/2V, q cbar/2V, r b/2V.
pub const SPLIT: [&str; 4] = ["omega_ss_hat", "p_osc_hat", "q_osc_hat", "r_osc_hat"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_subsets_are_in_body_order() {
        let pos = |n: &str| BODY.iter().position(|b| *b == n).expect("a body name");
        for set in [&LONGITUDINAL[..], &LATERAL[..]] {
            assert!(set.windows(2).all(|w| pos(w[0]) < pos(w[1])));
        }
        // The moments are named alike in both frames.
        assert_eq!(BODY[3..], WIND[3..]);
    }
}
