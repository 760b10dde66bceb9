//! A fixed batch of trajectories flown together in lanes for a given number of steps, each
//! with its own model, body and step: the perturbed trajectories of a shooting method's
//! finite-difference Jacobian (`steady::periodic`, `steady::cycles`). Each lane computes the
//! scalar `rk4_step`'s bits, as the ensemble's lanes do (`tests/ensemble.rs`), so the batch
//! changes the speed of a Jacobian, not its numbers.

use rayon::prelude::*;

use crate::model::aero::AeroModel;
use crate::model::aero_lanes::{CellHints, lane_compatible};
use crate::sim::dynamics::{AeroLoads, RigidBody, State, rk4_step};
use crate::sim::ensemble::Kernel;
use crate::sim::ensemble::block::step_lanes;
use crate::sim::ensemble::step::{LaneBody, LaneState};
use crate::sim::run::divergence;
use crate::sim::spin::ModeThresholds;

/// One trajectory of a batch: from `s0`, under `loads` on `body`, in steps of `dt_s`;
/// divergent (and ended) past `thresholds`' limits, as `run` ends a run.
#[derive(Clone, Copy)]
pub struct Flight<'a> {
    pub body: &'a RigidBody,
    pub loads: &'a AeroLoads<'a>,
    pub thresholds: &'a ModeThresholds,
    pub s0: State,
    pub dt_s: f64,
}

impl Flight<'_> {
    /// The scalar path: `steps` RK4 steps, calling `each` after every step with its index
    /// (1..=steps) and state; None once a state is divergent.
    pub fn fly_each(&self, steps: usize, mut each: impl FnMut(usize, &State)) -> Option<State> {
        let mut s = self.s0;
        for i in 1..=steps {
            s = rk4_step(self.body, self.loads, &s, self.dt_s);
            if divergence(&s, self.thresholds).is_some() {
                return None;
            }
            each(i, &s);
        }
        Some(s)
    }

    /// [`Flight::fly_each`] without a look at each step.
    pub fn fly_scalar(&self, steps: usize) -> Option<State> {
        self.fly_each(steps, |_, _| {})
    }
}

/// Each flight's state after `steps` steps (None where it diverged), in blocks of `kernel`'s
/// lanes, the blocks on rayon's threads. A block whose models cannot share lanes (an unfolded
/// model, other axes) flies on the scalar path; so does a lone flight.
pub fn fly(kernel: Kernel, flights: &[Flight<'_>], steps: usize) -> Vec<Option<State>> {
    match kernel {
        Kernel::Avx2x4 if flights.len() > 1 => fly_blocks::<4>(kernel, flights, steps),
        Kernel::Avx512x8 if flights.len() > 1 => fly_blocks::<8>(kernel, flights, steps),
        _ => flights.par_iter().map(|f| f.fly_scalar(steps)).collect(),
    }
}

fn fly_blocks<const L: usize>(
    kernel: Kernel,
    flights: &[Flight<'_>],
    steps: usize,
) -> Vec<Option<State>> {
    flights
        .par_chunks(L)
        .flat_map_iter(|c| fly_block::<L>(kernel, c, steps))
        .collect()
}

/// Up to L flights in one block of lanes; the idle lanes (a short block) fly copies of the
/// last one and are ignored.
fn fly_block<const L: usize>(kernel: Kernel, c: &[Flight<'_>], steps: usize) -> Vec<Option<State>> {
    let m0: &AeroModel = c[0].loads.model;
    let shared = m0.is_folded() && c.iter().all(|f| lane_compatible(m0, f.loads.model));
    if !shared || c.len() == 1 {
        return c.iter().map(|f| f.fly_scalar(steps)).collect();
    }
    let lane = |l: usize| &c[l.min(c.len() - 1)];
    let mut models = [m0; L];
    let mut body = LaneBody::<L>::zeroed();
    let mut state = LaneState::<L>::splat(&c[0].s0);
    for l in 0..L {
        let f = lane(l);
        models[l] = f.loads.model;
        body.set_flight(l, f.body, f.loads, f.dt_s, f.thresholds);
        state.set(l, &f.s0);
    }
    let hints = CellHints::new();
    let mut alive = vec![true; c.len()];
    for _ in 0..steps {
        let (next, observed) = step_lanes(kernel, models, &hints, &body, &state, false);
        state = next;
        if observed.flagged.any() {
            for (l, f) in c.iter().enumerate() {
                if alive[l] && observed.flagged.get(l) {
                    let s = state.get(l);
                    if divergence(&s, f.thresholds).is_some() {
                        // Ended, as the scalar path ends it; the lane flies on from its start,
                        // finite, and is ignored.
                        alive[l] = false;
                        state.set(l, &f.s0);
                    }
                }
            }
            if !alive.iter().any(|&a| a) {
                break;
            }
        }
    }
    (0..c.len())
        .map(|l| alive[l].then(|| state.get(l)))
        .collect()
}
