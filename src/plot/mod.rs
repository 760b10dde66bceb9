//! Pictures (PNG, each written atomically): maps of sweep results, stacked time histories, a
//! run's standard spin pictures (`history`), bifurcation diagrams of steady spins, and grouped
//! bars (`bars`: a campaign's gap per record). `style` holds what they share.

pub mod bars;
pub mod bifurcation;
pub mod boundaries;
pub mod history;
pub mod map;
pub mod panels;
pub mod sensitivity;
pub mod style;

pub use bifurcation::{BranchCurve, BranchMarker, OverlayPoint, bifurcation};
pub use history::{HistoryColumns, plot_run, plot_run_span};
pub use map::{MapSpec, draw_map};
pub use panels::{Panel, Series, time_panels};
pub use style::{ensure_font, label, mode_color};
