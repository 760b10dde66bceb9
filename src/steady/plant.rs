//! One configuration's equations of motion, owned: the aerodynamic model, the rigid body and
//! the loads' geometry of a [`RunSpec`]. Its derivative is [`crate::sim::dynamics::derivative`],
//! the one `run` integrates, so an equilibrium here is a fixed point of the runs.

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
