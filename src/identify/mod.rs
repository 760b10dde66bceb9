//! The model against measurement: free-spin records (`measure`: the run format, the synthetic
//! tunnel, the Appendix A reduction), the model along the measured states (`matching`), and
//! the effect the model misses (`discover`).
//!
//! ```text
//! measured.csv, run.toml -> measure (filter, reduce) -> matching (RMS per axis and method)
//!                                                    -> discover (catalog, fit, select, report)
//! ```

pub mod discover;
pub mod matching;
pub mod measure;
