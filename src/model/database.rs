//! The aerodynamic database: a directory of CSV tables plus a manifest saying which table feeds
//! which model term (MODEL.md section 2), found and loaded with errors that name the file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::error::{Error, Result, toml_error};
use crate::model::table::{Bounds, GridTable};

use crate::model::coeffs::BODY as COEFFS;

/// The manifest spinx uses when a database directory has none of its own.
pub const BUILTIN_MANIFEST: &str = include_str!("gtm-t2.manifest.toml");

/// File name of a manifest inside a database directory.
pub const MANIFEST_FILE: &str = "spinx-db.toml";

const WHERE_TO_GET: &str = "no GTM aerodynamic database found. Pass --db DIR or set SPINX_DB \
to a directory holding tables/*.csv (looked in ../shared/gtm-t2 and ./data/gtm-t2 from the \
working directory, and beside the source tree spinx was built from). The NASA \
Generic Transport Model DesignSim package (NASA Open Source Agreement, from NASA's software \
catalog, search for 'GTM DesignSim') contains T2_polynomial_aerodatabase.mat; convert it with \
`spinx import-gtm path/to/T2_polynomial_aerodatabase.mat ./data/gtm-t2`";

/// The database beside the source tree spinx was compiled from (`../shared/gtm-t2` of the
/// clone): the last place [`locate`] looks.
pub const BUILT_BESIDE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/gtm-t2");

/// Finds the database directory (as [`locate`]) and loads it.
pub fn load(explicit: Option<&Path>) -> Result<Database> {
    Database::load(&locate(explicit)?)
}

/// Finds the database directory: `explicit` (from `--db`), else `$SPINX_DB`, else
/// `../shared/gtm-t2`, else `./data/gtm-t2`.
pub fn locate(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(dir) = explicit {
        return if dir.is_dir() {
            Ok(dir.to_path_buf())
        } else {
            Err(Error::DatabaseNotFound(format!(
                "--db {}: not a directory; {WHERE_TO_GET}",
                dir.display()
            )))
        };
    }
    if let Some(env) = std::env::var_os("SPINX_DB") {
        let dir = PathBuf::from(env);
        return if dir.is_dir() {
            Ok(dir)
        } else {
            Err(Error::DatabaseNotFound(format!(
                "SPINX_DB={}: not a directory; {WHERE_TO_GET}",
                dir.display()
            )))
        };
    }
    // From the working directory, then beside the source tree this binary (or the Python
    // package) was built from, so that a clone's build finds its database from anywhere.
    for candidate in ["../shared/gtm-t2", "./data/gtm-t2", BUILT_BESIDE] {
        let dir = PathBuf::from(candidate);
        if dir.join("tables").is_dir() || dir.join(MANIFEST_FILE).is_file() {
            return Ok(dir);
        }
    }
    Err(Error::DatabaseNotFound(WHERE_TO_GET.to_owned()))
}

/// The manifest file's schema.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub name: String,
    pub reference: ReferenceGeometry,
    pub terms: BTreeMap<String, TermSpec>,
    pub mirror: MirrorSpec,
}

/// Geometry of the wind-tunnel model the coefficients were reduced with.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceGeometry {
    pub s_ft2: f64,
    pub b_ft: f64,
    pub cbar_ft: f64,
    /// x position of the moment reference point, percent MAC.
    pub moment_reference_pct_mac: f64,
}

/// One table: its file (relative to the database directory), axis and output columns, and
/// axes held at fixed values.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermSpec {
    pub file: PathBuf,
    pub axes: Vec<String>,
    pub outputs: Vec<String>,
    #[serde(default)]
    pub hold: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MirrorSpec {
    /// Signs of the mirror image on (CX, CY, CZ, Cl, Cm, Cn).
    pub signs: [f64; 6],
    pub aileron_left: MirrorRule,
    pub rudder_positive: MirrorRule,
}

/// A term obtained from another by the lateral mirror: negate these input axes, apply `signs`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MirrorRule {
    pub source: String,
    pub negate: Vec<String>,
}

/// The model terms spinx needs, with the axis count each has after `hold`.
const TERMS: [(&str, usize); 8] = [
    ("static", 2),
    ("elevator", 3),
    ("aileron_right", 3),
    ("rudder", 3),
    ("roll_osc", 2),
    ("pitch_osc", 2),
    ("yaw_osc", 2),
    ("rotary", 3),
];

/// A table and where each of its outputs goes in the 6-vector (CX, CY, CZ, Cl, Cm, Cn).
#[derive(Debug, Clone)]
pub struct TermTable {
    pub table: GridTable,
    /// `slots[k]` is the 6-vector index of output `k`.
    pub slots: Vec<usize>,
    /// The same table with all six outputs (zeros where it has none), shared by every model
    /// built from this database: the hot loop's lookups have a fixed size.
    pub wide: Arc<GridTable>,
}

impl TermTable {
    pub fn new(table: GridTable, slots: Vec<usize>) -> TermTable {
        let wide = Arc::new(widen6(&table, &slots));
        TermTable { table, slots, wide }
    }

    /// Interpolates and adds `scale` times the result into the 6-vector `acc`.
    #[inline]
    pub fn add_into(&self, x: &[f64], bounds: Bounds, scale: f64, acc: &mut [f64; 6]) {
        let mut out = [0.0; 6];
        self.table.interpolate(x, bounds, &mut out);
        for (k, &slot) in self.slots.iter().enumerate() {
            acc[slot] += scale * out[k];
        }
    }

    /// The full 6-vector at `x` (zeros where the table has no output).
    pub fn eval6(&self, x: &[f64], bounds: Bounds) -> [f64; 6] {
        let mut acc = [0.0; 6];
        self.add_into(x, bounds, 1.0, &mut acc);
        acc
    }
}

/// `t` with all six outputs (CX..Cn), zeros where `slots` has none.
fn widen6(t: &GridTable, slots: &[usize]) -> GridTable {
    let k = t.n_out();
    let nodes = t.values.len() / k;
    let mut values = vec![0.0; nodes * 6];
    for n in 0..nodes {
        for (j, &slot) in slots.iter().enumerate() {
            values[n * 6 + slot] = t.values[n * k + j];
        }
    }
    GridTable::new(
        t.name.clone(),
        t.source.clone(),
        t.axes.clone(),
        COEFFS.iter().map(|s| s.to_string()).collect(),
        values,
    )
    .expect("same grid, six outputs, finite values")
}

/// A mirror rule resolved to axis indices.
#[derive(Debug, Clone)]
pub struct Mirror {
    /// Indices (in the source table's axes) that are negated.
    pub negate: Vec<usize>,
    pub signs: [f64; 6],
}

impl Mirror {
    /// Maps the inputs of the mirrored term to those of the source table.
    pub fn map_inputs<const N: usize>(&self, mut x: [f64; N]) -> [f64; N] {
        for &i in &self.negate {
            x[i] = -x[i];
        }
        x
    }
}

/// All tables of one database, validated against the manifest.
#[derive(Debug, Clone)]
pub struct Database {
    pub dir: PathBuf,
    pub manifest_path: PathBuf,
    pub manifest: Manifest,
    pub static_: TermTable,
    pub elevator: TermTable,
    pub aileron_right: TermTable,
    pub rudder: TermTable,
    pub roll_osc: TermTable,
    pub pitch_osc: TermTable,
    pub yaw_osc: TermTable,
    pub rotary: TermTable,
    pub aileron_left: Mirror,
    pub rudder_positive: Mirror,
}

impl Database {
    /// A fingerprint of everything the model reads from the database: the manifest (terms,
    /// reference geometry, mirror rules) and every table's axes, outputs and values; not where
    /// it lies. Two databases with the same fingerprint give the same model.
    pub fn fingerprint(&self) -> String {
        let mut h = crate::hash::Fnv1a::default();
        h.str(&format!("{:?}", self.manifest));
        for t in [
            &self.static_,
            &self.elevator,
            &self.aileron_right,
            &self.rudder,
            &self.roll_osc,
            &self.pitch_osc,
            &self.yaw_osc,
            &self.rotary,
        ] {
            h.str(&t.table.name);
            for a in &t.table.axes {
                h.str(&a.name).f64s(&a.breakpoints);
            }
            for o in &t.table.outputs {
                h.str(o);
            }
            h.f64s(&t.table.values);
        }
        for m in [&self.aileron_left, &self.rudder_positive] {
            h.str(&format!("{:?} {:?}", m.negate, m.signs));
        }
        h.hex()
    }

    /// Loads the database in `dir`, using its `spinx-db.toml` or else the built-in manifest.
    pub fn load(dir: &Path) -> Result<Database> {
        let own = dir.join(MANIFEST_FILE);
        let (manifest_path, text) = if own.is_file() {
            let text = std::fs::read_to_string(&own).map_err(|e| Error::io(&own, e))?;
            (own, text)
        } else {
            (
                PathBuf::from("<built-in gtm-t2.manifest.toml>"),
                BUILTIN_MANIFEST.to_owned(),
            )
        };
        Self::load_with_manifest(dir, &manifest_path, &text)
    }

    /// Loads `dir` with the manifest text given (`manifest_path` is used in messages).
    pub fn load_with_manifest(dir: &Path, manifest_path: &Path, text: &str) -> Result<Database> {
        let manifest: Manifest =
            toml::from_str(text).map_err(|e| toml_error(manifest_path, text, &e))?;
        let mut tables: BTreeMap<&str, TermTable> = BTreeMap::new();
        for (term, ndim) in TERMS {
            let spec = manifest.terms.get(term).ok_or_else(|| {
                Error::input(
                    manifest_path,
                    None,
                    Some(&format!("terms.{term}")),
                    "missing model term",
                )
            })?;
            let table = load_term(dir, manifest_path, term, spec, ndim)?;
            tables.insert(term, table);
        }
        if let Some(extra) = manifest
            .terms
            .keys()
            .find(|k| !TERMS.iter().any(|(t, _)| t == k))
        {
            return Err(Error::input(
                manifest_path,
                None,
                Some(&format!("terms.{extra}")),
                format!(
                    "unknown model term (known: {})",
                    TERMS.map(|t| t.0).join(", ")
                ),
            ));
        }
        let mirror = |field: &str, rule: &MirrorRule, expect: &str| -> Result<Mirror> {
            if rule.source != expect {
                return Err(Error::input(
                    manifest_path,
                    None,
                    Some(&format!("mirror.{field}.source")),
                    format!("must be `{expect}`, is `{}`", rule.source),
                ));
            }
            let table = &tables[expect].table;
            let negate = rule
                .negate
                .iter()
                .map(|name| {
                    table.axis_index(name).ok_or_else(|| {
                        Error::input(
                            manifest_path,
                            None,
                            Some(&format!("mirror.{field}.negate")),
                            format!("`{name}` is not an axis of `{expect}`"),
                        )
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(Mirror {
                negate,
                signs: manifest.mirror.signs,
            })
        };
        let aileron_left = mirror(
            "aileron_left",
            &manifest.mirror.aileron_left,
            "aileron_right",
        )?;
        let rudder_positive = mirror(
            "rudder_positive",
            &manifest.mirror.rudder_positive,
            "rudder",
        )?;
        let mut take = |t: &str| tables.remove(t).expect("every term was loaded above");
        Ok(Database {
            dir: dir.to_path_buf(),
            manifest_path: manifest_path.to_path_buf(),
            static_: take("static"),
            elevator: take("elevator"),
            aileron_right: take("aileron_right"),
            rudder: take("rudder"),
            roll_osc: take("roll_osc"),
            pitch_osc: take("pitch_osc"),
            yaw_osc: take("yaw_osc"),
            rotary: take("rotary"),
            manifest,
            aileron_left,
            rudder_positive,
        })
    }
}

fn load_term(
    dir: &Path,
    manifest_path: &Path,
    term: &str,
    spec: &TermSpec,
    ndim: usize,
) -> Result<TermTable> {
    let path = dir.join(&spec.file);
    if !path.is_file() {
        return Err(Error::input(
            manifest_path,
            None,
            Some(&format!("terms.{term}.file")),
            format!("table file {} does not exist", path.display()),
        ));
    }
    let slots = spec
        .outputs
        .iter()
        .map(|o| {
            COEFFS.iter().position(|c| c == o).ok_or_else(|| {
                Error::input(
                    manifest_path,
                    None,
                    Some(&format!("terms.{term}.outputs")),
                    format!("`{o}` is not one of {}", COEFFS.join(" ")),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut table = GridTable::from_csv(term, &path, &spec.axes, &spec.outputs)?;
    for (axis_name, &value) in &spec.hold {
        let axis = table.axis_index(axis_name).ok_or_else(|| {
            Error::input(
                manifest_path,
                None,
                Some(&format!("terms.{term}.hold")),
                format!("`{axis_name}` is not an axis of {}", path.display()),
            )
        })?;
        table = table.fix_axis(axis, value, Bounds::Extrapolate)?;
    }
    if table.ndim() != ndim {
        return Err(Error::input(
            manifest_path,
            None,
            Some(&format!("terms.{term}.axes")),
            format!(
                "term `{term}` needs {ndim} axes after `hold`, has {}",
                table.ndim()
            ),
        ));
    }
    Ok(TermTable::new(table, slots))
}
