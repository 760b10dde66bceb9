//! Where the SIMD kernel's time goes: each stage of a derivative timed alone (`spinx bench`).

use crate::model::aero::AeroModel;
use crate::model::aero_lanes::{AeroLanes, CellHints, LaneModels};
use crate::sim::dynamics::State;
use crate::sim::ensemble::step::{LaneBody, LaneState, derivative_lanes};
use crate::sim::ensemble::{Kernel, cpu_features};
use crate::sim::run::RunSpec;

/// Where a lane kernel's time goes, ns per lane and model evaluation (`spinx bench`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageTimes {
    /// Airspeed, angles and direction cosines from (u, v, w), with libm's atan2 and asin.
    pub aero_state_ns: f64,
    /// The cell searches alone.
    pub lookups_ns: f64,
    /// The blending split alone.
    pub blending_ns: f64,
    /// The whole model (lookups, blending, interpolation, CG transfer), from the state.
    pub model_ns: f64,
    /// One derivative: the aerodynamic state, the model and the equations of motion.
    pub derivative_ns: f64,
}

/// Times the stages of `kernel`'s model evaluation and derivative over `states`, with lane l
/// of each block using `models[l % len]` and every lane the body of `spec`.
pub fn profile(
    kernel: Kernel,
    models: &[AeroModel],
    spec: &RunSpec,
    states: &[State],
) -> StageTimes {
    #[cfg(target_arch = "x86_64")]
    {
        let (avx2, avx512) = cpu_features();
        if kernel == Kernel::Avx2x4 && avx2 {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            return unsafe { profile_avx2(models, spec, states) };
        }
        if kernel == Kernel::Avx512x8 && avx512 {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { profile_avx512(models, spec, states) };
        }
    }
    match kernel {
        Kernel::Avx512x8 => profile_lanes::<8>(models, spec, states),
        _ => profile_lanes::<4>(models, spec, states),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn profile_avx2(models: &[AeroModel], spec: &RunSpec, states: &[State]) -> StageTimes {
    profile_lanes::<4>(models, spec, states)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn profile_avx512(models: &[AeroModel], spec: &RunSpec, states: &[State]) -> StageTimes {
    profile_lanes::<8>(models, spec, states)
}

/// The stages [`profile`] times.
#[derive(Clone, Copy)]
enum Stage {
    AeroState,
    Lookups,
    Blending,
    Model,
    Derivative,
}

#[inline(always)]
fn profile_lanes<const L: usize>(
    models: &[AeroModel],
    spec: &RunSpec,
    states: &[State],
) -> StageTimes {
    use std::hint::black_box;
    use std::time::Instant;
    let lane_of: [&AeroModel; L] = std::array::from_fn(|l| &models[l % models.len()]);
    let body = LaneBody::<L>::splat(lane_of[0], spec);
    let mut blocks: Vec<LaneState<L>> = Vec::new();
    for c in states.chunks_exact(L) {
        let mut s = LaneState::splat(&c[0]);
        for (l, x) in c.iter().enumerate() {
            s.set(l, x);
        }
        blocks.push(s);
    }
    let mut aero = Vec::with_capacity(blocks.len());
    for s in &blocks {
        aero.push(AeroLanes::from_body_velocity(s.vel, s.omega));
    }
    // Each block keeps its own cell hints, as a block of runs does: after the first pass they
    // hold, as they mostly do from one step to the next.
    let hints: Vec<CellHints<L>> = blocks.iter().map(|_| CellHints::new()).collect();
    let lane_models: Vec<LaneModels<L>> =
        hints.iter().map(|h| LaneModels::new(lane_of, h)).collect();
    let evals = (blocks.len() * L).max(1);
    let reps = (400_000 / evals).max(1);
    let mut ns = [0.0; 5];
    for (i, stage) in [
        Stage::AeroState,
        Stage::Lookups,
        Stage::Blending,
        Stage::Model,
        Stage::Derivative,
    ]
    .into_iter()
    .enumerate()
    {
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t0 = Instant::now();
            let mut sink = 0.0;
            for _ in 0..reps {
                for ((s, a), lane_models) in blocks.iter().zip(&aero).zip(&lane_models) {
                    let (s, a) = (black_box(s), black_box(a));
                    sink += match stage {
                        Stage::AeroState => {
                            AeroLanes::from_body_velocity(s.vel, s.omega).alpha_deg.0[0]
                        }
                        Stage::Lookups => lane_models.lookups(a).0[0],
                        Stage::Blending => lane_models.split(a)[0].0[0],
                        Stage::Model => lane_models.eval(a)[4].0[0],
                        Stage::Derivative => derivative_lanes(&body, lane_models, s).omega[1].0[0],
                    };
                }
            }
            black_box(sink);
            best = best.min(t0.elapsed().as_secs_f64());
        }
        ns[i] = best * 1e9 / (reps * evals) as f64;
    }
    StageTimes {
        aero_state_ns: ns[0],
        lookups_ns: ns[1],
        blending_ns: ns[2],
        model_ns: ns[3],
        derivative_ns: ns[4],
    }
}
