//! One configuration's equations of motion, owned: the aerodynamic model, the rigid body and
//! the loads' geometry of a [`RunSpec`]. Its derivative is [`crate::sim::dynamics::derivative`],
//! the one `run` integrates, so an equilibrium here is a fixed point of the runs.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use crate::model::aero::AeroModel;
use crate::model::effects::Tether;
use crate::sim::dynamics::{AeroLoads, RigidBody, State, derivative};
use crate::sim::run::RunSpec;
use crate::sim::spin::ModeThresholds;

/// The model and airframe of one configuration.
#[derive(Debug, Clone)]
pub struct Plant {
    pub model: AeroModel,
    pub body: RigidBody,
    /// Air density, slug/ft^3.
    pub rho: f64,
    pub airframe: crate::model::airframe::Airframe,
    pub tether: Option<Tether>,
    /// The speed and rate limits beyond which a run counts as divergent; an equilibrium
    /// beyond them is not reported.
    pub thresholds: ModeThresholds,
}

impl Plant {
    /// The plant of `spec` with its model (built for it: [`RunSpec::aero_model`]); the effects'
    /// Ixz and tether act here as in `run`.
    pub fn new(model: AeroModel, spec: &RunSpec) -> Plant {
        Plant {
            model,
            body: RigidBody::from_airframe(&spec.effective_airframe()),
            rho: spec.rho_slug_ft3,
            airframe: spec.airframe,
            tether: spec.effects.tether,
            thresholds: spec.thresholds,
        }
    }

    /// Span, ft.
    pub fn b_ft(&self) -> f64 {
        self.airframe.geometry.b_ft
    }

    /// The loads `run` applies: the aerodynamics and the tether.
    pub fn loads(&self) -> AeroLoads<'_> {
        let mut loads = AeroLoads::new(&self.model, &self.airframe, self.rho);
        loads.tether = self.tether;
        loads
    }

    /// The state derivative of `run` at `s`.
    #[inline]
    pub fn derivative(&self, s: &State) -> State {
        derivative(&self.body, &self.loads(), s)
    }

    /// Weight, lb.
    pub fn weight_lb(&self) -> f64 {
        self.airframe.mass.weight_lb
    }
}

/// A family of plants over one parameter, each built on demand and kept for the last
/// [`PlantMemo::KEEP`] values asked. A continuation asks for one value several times (a
/// residual, then the Jacobian at the same point, then the point's stability and orbit), and
/// a plant's build folds the control tables: about a hundred derivatives' worth of work. The
/// same value always builds the same plant, so the memo changes no number.
pub struct PlantMemo<F> {
    build: F,
    recent: Mutex<VecDeque<(u64, Arc<Plant>)>>,
}

impl<F: Fn(f64) -> Result<Plant, String>> PlantMemo<F> {
    /// Plants kept (a residual's and the forward-difference one of its Jacobian, with room).
    pub const KEEP: usize = 4;

    pub fn new(build: F) -> Self {
        PlantMemo {
            build,
            recent: Mutex::new(VecDeque::new()),
        }
    }

    /// The plant at `lambda`: kept, or built now.
    pub fn get(&self, lambda: f64) -> Result<Arc<Plant>, String> {
        let key = lambda.to_bits();
        let kept = |r: &VecDeque<(u64, Arc<Plant>)>| {
            r.iter().find(|(k, _)| *k == key).map(|(_, p)| p.clone())
        };
        if let Some(p) = kept(&self.recent.lock().expect("no panic holds the memo")) {
            return Ok(p);
        }
        let p = Arc::new((self.build)(lambda)?);
        let mut r = self.recent.lock().expect("no panic holds the memo");
        r.push_front((key, p.clone()));
        r.truncate(Self::KEEP);
        Ok(p)
    }
}
