//! Scenario files (TOML): one configuration, or a short list of cases that override a base.
//!
//! ```toml
//! name = "b29r11"
//! [airframe]             # preset: target | m1s9 | m2s2 | m2s4; any value overridable
//! preset = "m2s2"
//! [cg]                   # percent MAC (defaults from the preset)
//! x = 15.02
//! [controls]             # degrees: rudder +TEL, ailerons and elevator +TED
//! rudder = 30.0
//! aileron_left = 0.0
//! aileron_right = 0.0
//! elevator = 0.0
//! [aero]
//! method = "hykal"       # dir | hykal | kal2d | exrr | foo | rbo
//! [initial]              # launch (free-spin) or entry (level flight, pro-spin controls)
//! type = "launch"
//! alpha_deg = 50.0
//! v_fps = 60.0
//! spin_rate_deg_s = -250.0
//! [run]
//! duration_s = 60.0
//! window_s = 30.0
//! stop = "settled"       # optional: end once the mode is decided (default "duration")
//! [settle]               # optional: the rules of "settled" (sim::settle::SettleRules)
//! block_s = 5.0
//! [[case]]               # optional: each case overrides any of the sections above
//! name = "dir"
//! aero = { method = "dir" }
//! ```
//! Unknown keys are errors; a missing required field is an error naming it.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result, toml_error};
use crate::model::aero::{AeroOptions, Controls};
use crate::model::airframe::RHO_SLUG_FT3;
use crate::model::airframe::{Airframe, Cg, Geometry, MassProperties, Preset};
use crate::model::blending::Method;
use crate::sim::dynamics::DT_THESIS;
use crate::sim::initial::InitialCondition;
use crate::sim::run::RunSpec;
use crate::sim::settle::{SettleRules, Stop};
use crate::sim::spin::ModeThresholds;

/// Field-by-field "this, else that" for the partial sections.
macro_rules! partial {
    ($(#[$m:meta])* $name:ident { $($(#[$fm:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Default, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $($(#[$fm])* pub $field: Option<$ty>),* }
        impl $name {
            fn or(self, base: &Self) -> Self {
                $name { $($field: self.$field.or_else(|| base.$field.clone())),* }
            }
        }
    };
}

partial!(
    /// `[airframe]`: a preset and overrides (lb, slug ft^2, ft^2, ft).
    AirframeSection {
        preset: Preset,
        weight_lb: f64,
        ixx: f64,
        iyy: f64,
        izz: f64,
        ixz: f64,
        s_ft2: f64,
        b_ft: f64,
        cbar_ft: f64,
        /// The model's scale N (full size / model size; 49 for the free-spin model), for the
        /// full-scale recovery figures.
        scale: f64,
    }
);
partial!(
    /// `[cg]`: percent MAC.
    CgSection { x: f64, y: f64, z: f64 }
);
partial!(
    /// `[controls]`: degrees, and the schedule (`[[controls.schedule]]`, `sim::schedule`).
    ControlsSection {
        rudder: f64,
        aileron_left: f64,
        aileron_right: f64,
        elevator: f64,
        schedule: Vec<ScheduleEntryFile>,
    }
);

/// A `[[controls.schedule]]` entry as written: one of `after_s` and `on`, any controls, a rate
/// limit, a named input (`sim::schedule::ScheduleEntry`).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleEntryFile {
    pub after_s: Option<f64>,
    pub after_turns: Option<f64>,
    /// `"settled"`: once the run's mode is decided.
    pub on: Option<String>,
    pub rudder: Option<f64>,
    pub aileron_left: Option<f64>,
    pub aileron_right: Option<f64>,
    pub elevator: Option<f64>,
    pub rate_deg_s: Option<f64>,
    /// `"pare"`, `"rudder-only"` or `"with-spin-aileron"`.
    pub recovery: Option<String>,
}

impl ScheduleEntryFile {
    /// The entry, or the field at fault (`controls.schedule.N.FIELD`) and why.
    fn resolve(
        &self,
        i: usize,
    ) -> std::result::Result<crate::sim::schedule::ScheduleEntry, (String, String)> {
        use crate::sim::schedule::{NamedInput, ScheduleEntry, Trigger};
        let field = |f: &str| format!("controls.schedule.{i}.{f}");
        if self.after_turns.is_some() && (self.after_s.is_some() || self.on.is_some()) {
            return Err((
                field("after_turns"),
                "give one of after_s, after_turns and on, not two".into(),
            ));
        }
        let trigger = match (self.after_s, self.on.as_deref()) {
            (None, None) if self.after_turns.is_some() => {
                Trigger::AfterTurns(self.after_turns.unwrap_or_default())
            }
            (Some(t), None) => Trigger::AfterS(t),
            (None, Some("settled")) => Trigger::Settled,
            (None, Some("stopped")) => Trigger::Stopped,
            (None, Some(other)) => {
                return Err((
                    field("on"),
                    format!(
                        "`{other}`: the events are \"settled\" (the mode is decided) and \
                         \"stopped\" (the rotation has stopped); or give after_s"
                    ),
                ));
            }
            (Some(_), Some(_)) => {
                return Err((field("on"), "give one of after_s and on, not both".into()));
            }
            (None, None) => {
                return Err((
                    field("after_s"),
                    "missing: say when the entry takes effect, after_s = SECONDS, after_turns = N \
                     or on = \"settled\" (the input), or on = \"stopped\" (a later entry)"
                        .into(),
                ));
            }
        };
        let recovery = match self.recovery.as_deref() {
            None => None,
            Some(n) => Some(NamedInput::parse(n).ok_or_else(|| {
                (
                    field("recovery"),
                    format!(
                        "unknown input `{n}` (expected one of {})",
                        NamedInput::ALL.map(NamedInput::name).join(", ")
                    ),
                )
            })?),
        };
        let e = ScheduleEntry {
            trigger,
            rudder: self.rudder,
            aileron_left: self.aileron_left,
            aileron_right: self.aileron_right,
            elevator: self.elevator,
            rate_deg_s: self.rate_deg_s,
            recovery,
        };
        if e.recovery.is_none()
            && [e.rudder, e.aileron_left, e.aileron_right, e.elevator]
                .iter()
                .all(Option::is_none)
        {
            return Err((
                field("rudder"),
                "the entry changes nothing: name a control (rudder, aileron_left, aileron_right, \
                 elevator) or a recovery input"
                    .into(),
            ));
        }
        Ok(e)
    }
}
partial!(
    /// `[aero]`: blending method and options.
    AeroSection {
        method: Method,
        new_lookup: bool,
        symmetric_rotary: bool,
        clamp: bool,
        osc_through_zero: bool,
    }
);
partial!(
    /// `[initial]`: `type = "launch"`, `"entry"` or `"equilibrium"` and its values.
    InitialSection {
        #[serde(rename = "type")]
        kind: String,
        alpha_deg: f64,
        beta_deg: f64,
        v_fps: f64,
        spin_rate_deg_s: f64,
        heading_deg: f64,
        /// equilibrium: "right" or "left" (default: either).
        direction: crate::sim::initial::SpinSense,
        /// equilibrium: the perturbation of alpha, deg, and of the spin rate, percent.
        d_alpha_deg: f64,
        d_spin_rate_pct: f64,
        /// periodic: where on the orbit the run starts, a fraction of its period (default 0).
        phase: f64,
    }
);
partial!(
    /// `[run]`: durations (s), air density (slug/ft^3), and the most RK4 steps a run may
    /// take (default [`DEFAULT_MAX_STEPS`]).
    RunSection {
        duration_s: f64,
        window_s: f64,
        dt_s: f64,
        rho_slug_ft3: f64,
        max_steps: u64,
        /// `"duration"` (default) or `"settled"`: end once the mode is decided (`[settle]`).
        stop: Stop,
    }
);

/// The most cases one scenario may have: 100000 (a sweep's grid is the place for more).
pub const MAX_CASES: usize = 100_000;

/// The most RK4 steps one run may take unless `[run] max_steps` says otherwise: 10^7, 18.5
/// hours of flight at the thesis' 150 Hz, about 10 s of one core; a duration of 1e12 s or a
/// step of 1e-300 s would otherwise run for ever.
pub const DEFAULT_MAX_STEPS: u64 = 10_000_000;

/// A `[[case]]` entry: a name and overrides of any section.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSection {
    pub name: Option<String>,
    #[serde(default)]
    pub airframe: AirframeSection,
    #[serde(default)]
    pub cg: CgSection,
    #[serde(default)]
    pub controls: ControlsSection,
    #[serde(default)]
    pub aero: AeroSection,
    #[serde(default)]
    pub initial: InitialSection,
    #[serde(default)]
    pub run: RunSection,
    pub modes: Option<ModeThresholds>,
    /// The rules of `stop = "settled"` (defaults: [`SettleRules`]).
    pub settle: Option<SettleRules>,
    /// Replaces the base's effects overlay for this case.
    pub effects: Option<crate::model::effects::Effects>,
    /// The recovery criterion (defaults: [`RecoveryRules`](crate::sim::recovery::RecoveryRules)).
    pub recovery: Option<crate::sim::recovery::RecoveryRules>,
}

/// The whole file: the base configuration's sections, and optional cases. The sections are
/// listed here and in [`CaseSection`] rather than shared through `#[serde(flatten)]`, which
/// would lose the line numbers of errors.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: Option<String>,
    pub description: Option<String>,
    /// Database directory, relative to the scenario file.
    pub db: Option<PathBuf>,
    #[serde(default)]
    pub airframe: AirframeSection,
    #[serde(default)]
    pub cg: CgSection,
    #[serde(default)]
    pub controls: ControlsSection,
    #[serde(default)]
    pub aero: AeroSection,
    #[serde(default)]
    pub initial: InitialSection,
    #[serde(default)]
    pub run: RunSection,
    pub modes: Option<ModeThresholds>,
    /// The rules of `stop = "settled"` (defaults: [`SettleRules`]).
    pub settle: Option<SettleRules>,
    /// Effects beyond the database (see `effects`).
    pub effects: Option<crate::model::effects::Effects>,
    /// The recovery criterion of a run with a schedule (`sim::recovery`).
    pub recovery: Option<crate::sim::recovery::RecoveryRules>,
    #[serde(default)]
    pub case: Vec<CaseSection>,
    /// Makes the file a sweep (`spinx sweep`): grids and distributions over the cases.
    pub sweep: Option<crate::explore::plan::SweepSpec>,
    /// What a free-spin test of this configuration showed (`[observed]`), for comparison.
    pub observed: Option<Observed>,
}

/// `[observed]`: what the tunnel saw for this configuration (a thesis run: Table 4.1), printed
/// beside the model's mode by `spinx run`.
///
/// ```toml
/// [observed]
/// mode = "oscillatory"        # a mode name (sim::spin::Mode)
/// direction = "left"          # optional
/// source = "thesis Table 4.1"  # optional
/// repeat_of = "b27r5"         # optional: a repeated run of that run's configuration
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Observed {
    pub mode: String,
    pub direction: Option<crate::sim::spin::Direction>,
    pub source: Option<String>,
    pub repeat_of: Option<String>,
}

impl ScenarioFile {
    /// The base configuration, as a case without a name.
    fn base(&self) -> CaseSection {
        CaseSection {
            name: None,
            airframe: self.airframe.clone(),
            cg: self.cg.clone(),
            controls: self.controls.clone(),
            aero: self.aero.clone(),
            initial: self.initial.clone(),
            run: self.run.clone(),
            modes: self.modes,
            settle: self.settle,
            effects: self.effects.clone(),
            recovery: self.recovery,
        }
    }
}

/// Where a scenario's text comes from: a file, or text a caller holds (a Python dict, turned
/// into TOML), named by `origin` in messages; a relative `db` is read against `origin`'s
/// directory in both cases.
#[derive(Debug, Clone)]
pub enum ScenarioSource {
    File(PathBuf),
    Text { origin: PathBuf, text: String },
}

impl ScenarioSource {
    /// The path that names it in messages (and anchors a relative `db`).
    pub fn origin(&self) -> &Path {
        match self {
            ScenarioSource::File(p) => p,
            ScenarioSource::Text { origin, .. } => origin,
        }
    }

    pub fn load(&self) -> Result<Scenario> {
        match self {
            ScenarioSource::File(p) => Scenario::load(p),
            ScenarioSource::Text { origin, text } => Scenario::parse(origin, text),
        }
    }
}

impl From<PathBuf> for ScenarioSource {
    fn from(p: PathBuf) -> Self {
        ScenarioSource::File(p)
    }
}

/// A loaded scenario: where it came from, its database (if it names one) and its runs.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub path: PathBuf,
    pub name: String,
    pub db: Option<PathBuf>,
    pub runs: Vec<RunSpec>,
    /// The `[sweep]` section, if the file is a sweep.
    pub sweep: Option<crate::explore::plan::SweepSpec>,
    /// The file's text (a sweep's outputs record its hash, so a resume can check it).
    pub text: String,
    /// What a free-spin test of the configuration showed (`[observed]`).
    pub observed: Option<Observed>,
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(path, &text)
    }

    /// Parses scenario `text`; `path` names it in messages and anchors a relative `db`.
    pub fn parse(path: &Path, text: &str) -> Result<Scenario> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| toml_error(path, text, &e))?;
        let name = file.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into())
        });
        if let Some(o) = &file.observed
            && crate::sim::spin::Mode::parse(&o.mode).is_none()
        {
            return Err(Error::input(
                path,
                crate::error::toml_line_of(text, "observed.mode"),
                Some("observed.mode"),
                format!(
                    "unknown mode `{}` (expected one of {})",
                    o.mode,
                    crate::sim::spin::Mode::ALL
                        .map(crate::sim::spin::Mode::name)
                        .join(", ")
                ),
            ));
        }
        let db = file
            .db
            .as_ref()
            .map(|d| path.parent().unwrap_or(Path::new(".")).join(d));
        if file.case.len() > MAX_CASES {
            return Err(Error::input(
                path,
                None,
                Some("case"),
                format!(
                    "{} cases: more than {MAX_CASES} (use a [sweep] axis for many values)",
                    file.case.len()
                ),
            ));
        }
        let cases = if file.case.is_empty() {
            vec![CaseSection::default()]
        } else {
            file.case.clone()
        };
        let base = file.base();
        let mut runs = Vec::with_capacity(cases.len());
        for (i, case) in cases.into_iter().enumerate() {
            let case_name = match &case.name {
                Some(n) => format!("{name}/{n}"),
                None if file.case.len() > 1 => format!("{name}/{}", i + 1),
                None => name.clone(),
            };
            let where_ = if file.case.is_empty() {
                String::new()
            } else {
                format!(" (case {})", i + 1)
            };
            if let Some(j) = runs.iter().position(|r: &RunSpec| r.name == case_name) {
                // Two runs of one name would share their history file and their rows' name.
                return Err(Error::input(
                    path,
                    None,
                    Some("case.name"),
                    format!(
                        "cases {} and {} are both named `{case_name}`: give each case its own name",
                        j + 1,
                        i + 1
                    ),
                ));
            }
            let run = resolve(&base, case, case_name, path, &where_)
                .map_err(|e| e.with_toml_line(text))?;
            runs.push(run);
        }
        Ok(Scenario {
            path: path.to_path_buf(),
            name,
            db,
            runs,
            sweep: file.sweep.clone(),
            text: text.to_owned(),
            observed: file.observed.clone(),
        })
    }
}

fn resolve(
    base: &CaseSection,
    case: CaseSection,
    name: String,
    path: &Path,
    where_: &str,
) -> Result<RunSpec> {
    let missing = |field: &str| {
        Error::input(
            path,
            None,
            Some(field),
            format!("missing required field{where_}"),
        )
    };
    let a = case.airframe.or(&base.airframe);
    let preset = a.preset.ok_or_else(|| missing("airframe.preset"))?;
    let p = preset.airframe();
    let cg = case.cg.or(&base.cg);
    let airframe = Airframe {
        geometry: Geometry {
            s_ft2: a.s_ft2.unwrap_or(p.geometry.s_ft2),
            b_ft: a.b_ft.unwrap_or(p.geometry.b_ft),
            cbar_ft: a.cbar_ft.unwrap_or(p.geometry.cbar_ft),
        },
        mass: MassProperties {
            weight_lb: a.weight_lb.unwrap_or(p.mass.weight_lb),
            ixx: a.ixx.unwrap_or(p.mass.ixx),
            iyy: a.iyy.unwrap_or(p.mass.iyy),
            izz: a.izz.unwrap_or(p.mass.izz),
            ixz: a.ixz.unwrap_or(p.mass.ixz),
        },
        cg: Cg {
            x: cg.x.unwrap_or(p.cg.x),
            y: cg.y.unwrap_or(p.cg.y),
            z: cg.z.unwrap_or(p.cg.z),
        },
    };
    let c = case.controls.or(&base.controls);
    let controls = Controls {
        rudder: c.rudder.ok_or_else(|| missing("controls.rudder"))?,
        aileron_left: c
            .aileron_left
            .ok_or_else(|| missing("controls.aileron_left"))?,
        aileron_right: c
            .aileron_right
            .ok_or_else(|| missing("controls.aileron_right"))?,
        elevator: c.elevator.ok_or_else(|| missing("controls.elevator"))?,
    };
    let ae = case.aero.or(&base.aero);
    let aero = AeroOptions {
        method: ae.method.ok_or_else(|| missing("aero.method"))?,
        new_lookup: ae.new_lookup.unwrap_or(false),
        symmetric_rotary: ae.symmetric_rotary.unwrap_or(false),
        clamp: ae.clamp.unwrap_or(false),
        osc_through_zero: ae.osc_through_zero.unwrap_or(false),
    };
    let ic = case.initial.or(&base.initial);
    let kind = ic.kind.clone().ok_or_else(|| missing("initial.type"))?;
    if kind != "equilibrium"
        && (ic.direction.is_some() || ic.d_alpha_deg.is_some() || ic.d_spin_rate_pct.is_some())
    {
        return Err(Error::input(
            path,
            None,
            Some("initial"),
            format!(
                "direction, d_alpha_deg and d_spin_rate_pct belong to type = \"equilibrium\", not \"{kind}\"{where_}"
            ),
        ));
    }
    if kind != "periodic" && ic.phase.is_some() {
        return Err(Error::input(
            path,
            None,
            Some("initial.phase"),
            format!("phase belongs to type = \"periodic\", not \"{kind}\"{where_}"),
        ));
    }
    // A launch's fields: a launch's, and a periodic start's (the launch that finds its orbit).
    let launch = || -> Result<crate::sim::initial::PeriodicStart> {
        Ok(crate::sim::initial::PeriodicStart {
            alpha_deg: ic.alpha_deg.ok_or_else(|| missing("initial.alpha_deg"))?,
            beta_deg: ic.beta_deg.unwrap_or(0.0),
            v_fps: ic.v_fps.ok_or_else(|| missing("initial.v_fps"))?,
            spin_rate_deg_s: ic
                .spin_rate_deg_s
                .ok_or_else(|| missing("initial.spin_rate_deg_s"))?,
            phase: ic.phase.unwrap_or(0.0),
            heading_deg: ic.heading_deg.unwrap_or(0.0),
        })
    };
    let initial = match kind.as_str() {
        "periodic" => InitialCondition::Periodic(launch()?),
        "launch" => launch()?.launch(),
        "equilibrium" => {
            if ic.v_fps.is_some() || ic.spin_rate_deg_s.is_some() || ic.beta_deg.is_some() {
                return Err(Error::input(
                    path,
                    None,
                    Some("initial"),
                    format!(
                        "an equilibrium start takes beta, V and the spin rate from the steady spin: \
                         remove beta_deg, v_fps and spin_rate_deg_s (alpha_deg picks the nearest \
                         steady spin; d_alpha_deg and d_spin_rate_pct perturb it){where_}"
                    ),
                ));
            }
            let d_alpha_deg = ic.d_alpha_deg.unwrap_or(0.0);
            let d_spin_rate_pct = ic.d_spin_rate_pct.unwrap_or(0.0);
            if !(d_alpha_deg.abs() <= 45.0 && d_spin_rate_pct.abs() <= 100.0) {
                return Err(Error::input(
                    path,
                    None,
                    Some("initial"),
                    format!(
                        "d_alpha_deg {d_alpha_deg} or d_spin_rate_pct {d_spin_rate_pct}: a \
                         perturbation of at most 45 deg and 100 percent{where_}"
                    ),
                ));
            }
            InitialCondition::Equilibrium {
                alpha_deg: ic.alpha_deg.ok_or_else(|| missing("initial.alpha_deg"))?,
                direction: ic.direction,
                d_alpha_deg,
                d_spin_rate_pct,
                heading_deg: ic.heading_deg.unwrap_or(0.0),
            }
        }
        "entry" => {
            if ic.spin_rate_deg_s.is_some() || ic.beta_deg.is_some() {
                return Err(Error::input(
                    path,
                    None,
                    Some("initial"),
                    format!(
                        "an entry starts wings level without rotation: remove beta_deg and spin_rate_deg_s{where_}"
                    ),
                ));
            }
            InitialCondition::Entry {
                alpha_deg: ic.alpha_deg.ok_or_else(|| missing("initial.alpha_deg"))?,
                v_fps: ic.v_fps.ok_or_else(|| missing("initial.v_fps"))?,
                heading_deg: ic.heading_deg.unwrap_or(0.0),
            }
        }
        other => {
            return Err(Error::input(
                path,
                None,
                Some("initial.type"),
                format!(
                    "`{other}`: expected \"launch\", \"entry\", \"equilibrium\" or \"periodic\"{where_}"
                ),
            ));
        }
    };
    let r = case.run.or(&base.run);
    let duration_s = r.duration_s.ok_or_else(|| missing("run.duration_s"))?;
    let window_s = r.window_s.ok_or_else(|| missing("run.window_s"))?;
    let dt_s = r.dt_s.unwrap_or(DT_THESIS);
    let check = |field: &str, ok: bool, what: &str| -> Result<()> {
        if ok {
            Ok(())
        } else {
            Err(Error::input(
                path,
                None,
                Some(field),
                format!("{what}{where_}"),
            ))
        }
    };
    check(
        "run.duration_s",
        duration_s > 0.0 && duration_s.is_finite(),
        "must be positive",
    )?;
    check(
        "run.dt_s",
        dt_s > 0.0 && dt_s <= duration_s,
        "must be positive and at most duration_s",
    )?;
    check(
        "run.window_s",
        window_s > 0.0 && window_s <= duration_s,
        "must be positive and at most duration_s",
    )?;
    let rho = r.rho_slug_ft3.unwrap_or(RHO_SLUG_FT3);
    check("run.rho_slug_ft3", rho > 0.0, "must be positive")?;
    let m = &airframe.mass;
    for (field, v) in [
        ("airframe.weight_lb", m.weight_lb),
        ("airframe.ixx", m.ixx),
        ("airframe.iyy", m.iyy),
        ("airframe.izz", m.izz),
        ("airframe.s_ft2", airframe.geometry.s_ft2),
        ("airframe.b_ft", airframe.geometry.b_ft),
        ("airframe.cbar_ft", airframe.geometry.cbar_ft),
    ] {
        check(field, v > 0.0 && v.is_finite(), "must be positive")?;
    }
    check(
        "airframe.ixz",
        m.ixz * m.ixz < m.ixx * m.izz,
        "Ixz^2 must be below Ixx Izz (inertia tensor positive definite)",
    )?;
    if let Err(msg) = m.check_inertia() {
        check("airframe.izz", false, &msg)?;
    }
    let max_steps = r.max_steps.unwrap_or(DEFAULT_MAX_STEPS);
    let steps = duration_s / dt_s;
    check(
        "run.duration_s",
        steps <= max_steps as f64,
        &format!(
            "{steps:.3e} RK4 steps of {dt_s} s over {duration_s} s: more than the limit of \
             {max_steps} per run (raise it with [run] max_steps)"
        ),
    )?;
    let settle_given = case.settle.or(base.settle);
    let stop = r.stop.unwrap_or_default();
    if settle_given.is_some() && stop != Stop::Settled {
        // The rules would be read by nothing: say so rather than run to the full duration.
        return Err(Error::input(
            path,
            None,
            Some("settle"),
            format!(
                "[settle] has no effect: the run ends at its duration; add stop = \"settled\" to \
                 [run], or remove [settle]{where_}"
            ),
        ));
    }
    let settle = settle_given.unwrap_or_default();
    if let Err((key, msg)) = settle.check() {
        check(key, false, &msg)?;
    }
    let schedule = crate::sim::schedule::Schedule {
        entries: c
            .schedule
            .iter()
            .flatten()
            .enumerate()
            .map(|(i, e)| e.resolve(i))
            .collect::<std::result::Result<_, _>>()
            .map_err(|(field, msg)| {
                Error::input(path, None, Some(&field), format!("{msg}{where_}"))
            })?,
    };
    let recovery_given = case.recovery.or(base.recovery);
    if recovery_given.is_some() && schedule.is_empty() {
        return Err(Error::input(
            path,
            None,
            Some("recovery"),
            format!(
                "[recovery] measures what follows a recovery input, and the run has none: add \
                 [[controls.schedule]], or remove [recovery]{where_}"
            ),
        ));
    }
    if !schedule.is_empty() && stop == Stop::Settled {
        return Err(Error::input(
            path,
            None,
            Some("run.stop"),
            format!(
                "a run with a schedule flies its spin until the input and then [recovery] max_s: \
                 to give the input once the mode is decided, write on = \"settled\" in the \
                 first [[controls.schedule]] entry and remove stop{where_}"
            ),
        ));
    }
    if let Some(n) = a.scale {
        check(
            "airframe.scale",
            n.is_finite() && (1.0..=1000.0).contains(&n),
            &format!(
                "{}: the full-scale airplane is N times the model, N from 1 to 1000",
                crate::error::number(n)
            ),
        )?;
    }
    let recovery = recovery_given.unwrap_or_default();
    if let Err((key, msg)) = recovery.check() {
        check(key, false, &msg)?;
    }
    let spec = RunSpec {
        name,
        airframe,
        controls,
        aero,
        initial,
        duration_s,
        window_s,
        dt_s,
        rho_slug_ft3: rho,
        thresholds: case.modes.or(base.modes).unwrap_or_default(),
        stop,
        settle,
        effects: {
            let e = case
                .effects
                .or_else(|| base.effects.clone())
                .unwrap_or_default();
            e.validate()
                .and_then(|()| e.check_ixz(&airframe.mass))
                .map_err(|m| Error::input(path, None, Some("effects"), format!("{m}{where_}")))?;
            e
        },
        schedule,
        recovery,
        scale: a.scale,
    };
    spec.check_inputs()
        .map_err(|(field, msg)| Error::input(path, None, Some(&field), format!("{msg}{where_}")))?;
    Ok(spec)
}
