//! Discovery over a campaign: several synthetic records made with several hidden effects at
//! once, a shared defect of the model and a tether of its own on each launch.

mod common;

use spinx::identify::discover::campaign::{Campaign, CampaignOptions, discover_campaign};
use spinx::identify::discover::{Criterion, Effect};
use spinx::identify::measure::{self, ReduceOptions, Reduced, Run, SynthOptions};
use spinx::model::aero::Controls;
use spinx::model::blending::Method;
use spinx::model::effects::{Effects, StaticAsymmetry, Tether};
use spinx::sim::initial::InitialCondition;
use spinx::sim::run::RunSpec;

/// A measured record made from `spec` with the noise `noise`, reduced; None when the run
/// leaves the tunnel.
fn record(spec: &RunSpec, noise: &SynthOptions) -> Option<(Run, Vec<Reduced>, tempfile::TempDir)> {
    let db = common::gtm()?;
    let (info, m, _) = measure::synthesize(db, spec, noise).ok()?;
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let rows = measure::reduce(&run, &ReduceOptions::default()).unwrap();
    Some((run, rows, dir))
}

/// Typical measurement noise, seeded; none at all under `SPINX_NOISE_FREE` (to tell a bias
/// of the method from one the noise makes). To tell which noise makes a bias:
/// `SPINX_NOISE_ONLY=angle,position` keeps only the sources named (position, angle, pitot),
/// and `SPINX_PITOT_FPS` sets the pitot's (-1 flips the sign of every pitot error: a bias
/// that flips with it is first order in that record's errors, not a bias of the method).
fn noise(seed: u64) -> SynthOptions {
    if std::env::var("SPINX_NOISE_FREE").is_ok() {
        return SynthOptions {
            seed,
            ..SynthOptions::default()
        };
    }
    let only = std::env::var("SPINX_NOISE_ONLY").unwrap_or_default();
    let on = |k: &str| only.is_empty() || only.split(',').any(|o| o == k);
    SynthOptions {
        position_noise_ft: if on("position") { 0.005 } else { 0.0 },
        angle_noise_deg: if on("angle") { 0.3 } else { 0.0 },
        pitot_noise_fps: if on("pitot") {
            std::env::var("SPINX_PITOT_FPS")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(1.0)
        } else {
            0.0
        },
        seed,
        ..SynthOptions::default()
    }
}

/// A rudder-only launch in the b29r11 style, `seconds` long: rudder `rudder` deg (its sign
/// sets the spin's direction), launched at `alpha_deg` and `v_fps`.
fn launch(rudder: f64, alpha_deg: f64, v_fps: f64, seconds: f64, effects: Effects) -> RunSpec {
    let mut s = common::b29r11(seconds);
    s.controls = Controls {
        rudder,
        ..Controls::default()
    };
    s.effects = effects;
    s.initial = InitialCondition::Launch {
        alpha_deg,
        beta_deg: 0.0,
        v_fps,
        spin_rate_deg_s: -250.0 * rudder.signum(),
        heading_deg: 0.0,
    };
    s
}

fn tether(lb: f64) -> Option<Tether> {
    Some(Tether {
        rearward_lb: lb,
        down_lb: 0.0,
        arm_ft: Tether::DEFAULT_ARM_FT,
    })
}

fn run_campaign(made: &[(Run, Vec<Reduced>, tempfile::TempDir)], method: Method) -> Campaign {
    let db = common::gtm().unwrap();
    let pairs: Vec<(&Run, &[Reduced])> = made.iter().map(|(r, rows, _)| (r, &rows[..])).collect();
    let names: Vec<String> = (0..made.len()).map(|i| format!("r{}", i + 1)).collect();
    discover_campaign(
        db,
        &pairs,
        &names,
        method,
        &ReduceOptions::default(),
        &Criterion::default(),
        &CampaignOptions::default(),
    )
    .unwrap()
}

fn print(c: &Campaign) {
    eprintln!("{} {:?}", c.verdict.name(), c.effect_names());
    for s in &c.steps {
        eprintln!(
            "  {} {} F {:.1} ({:.1}) share {:.3}",
            s.action, s.effect, s.f, s.threshold, s.share
        );
    }
    for x in &c.estimates {
        eprintln!(
            "  {} {:?} {} = {:.5} +/- {:.5}",
            x.effect, x.record, x.parameter, x.value, x.se
        );
    }
    for a in &c.ambiguous {
        eprintln!(
            "  ambiguous {} / {} r {:.2} F {:?}",
            a.named, a.with, a.correlation, a.encompassing_f
        );
    }
}

#[test]
fn an_unmeasured_ixz_a_rudder_loss_and_a_tether_per_launch_are_all_named() {
    // The campaign the single-effect discovery got wrong: four rudder-only launches, both
    // directions, the model's Ixz unmeasured (0 in run.toml, 0.002 true), the rudder at 60% of
    // its tabled power, and each launch its own tether.
    let Some(_) = common::gtm() else { return };
    let pulls = [0.25, 0.4, 0.3, 0.45];
    let launches = [
        (30.0, 50.0, 60.0),
        (-30.0, 46.0, 55.0),
        (25.0, 54.0, 65.0),
        (-25.0, 48.0, 60.0),
    ];
    let made: Vec<_> = launches
        .iter()
        .zip(pulls)
        .enumerate()
        .map(|(i, (&(rudder, alpha, v), pull))| {
            let effects = Effects {
                ixz: Some(0.002),
                rudder_effectiveness: Some(0.6),
                tether: tether(pull),
                ..Default::default()
            };
            record(
                &launch(rudder, alpha, v, 20.0, effects),
                &noise(10 + i as u64),
            )
            .unwrap()
        })
        .collect();
    let c = run_campaign(&made, Method::Hykal);
    print(&c);
    let mut found = c.effect_names();
    found.sort();
    assert_eq!(found, ["ixz", "rudder_effectiveness", "tether"]);
    let ixz = c.values(Effect::Ixz, "ixz_slug_ft2")[0].value;
    assert!((ixz - 0.002).abs() < 0.2 * 0.002, "{ixz}");
    let k = c.values(Effect::RudderEffectiveness, "factor")[0].value;
    assert!((k - 0.6).abs() < 0.2 * 0.6, "{k}");
    let t = c.values(Effect::Tether, "rearward_lb");
    assert_eq!(t.len(), 4);
    for (x, truth) in t.iter().zip(pulls) {
        assert!(
            (x.value - truth).abs() < 0.2 * truth,
            "{} {}",
            x.value,
            truth
        );
    }
}

/// One drawn campaign: the effects hidden (name, parameter, truth, record or None), the
/// records made, and whether only turbulence disturbs it.
struct Drawn {
    label: &'static str,
    truths: Vec<(Effect, &'static str, f64, Option<String>)>,
    made: Vec<(Run, Vec<Reduced>, tempfile::TempDir)>,
}

/// A uniform number in [0, 1) from a xorshift seeded by `seed`.
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0xca3c;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Campaign `seed`: 3-6 records of 20 s, both spin directions, launches drawn; the kind of
/// campaign by `seed % 6`: an unmeasured Ixz with a rudder loss and a tether per launch; an
/// aileron loss with a yaw asymmetry in turbulence; rate damping with elevator power; a
/// rotary scale with a tether per launch; turbulence alone; the first again with the truth
/// made with DIR blending.
fn draw_campaign(seed: u64) -> Option<Drawn> {
    let mut u = uniform(seed);
    let n = 3 + (seed / 6 % 4) as usize;
    let kind = seed % 6;
    let label = [
        "ixz+rudder+tethers",
        "aileron+asymmetry, turbulence",
        "rate_damping+elevator",
        "rotary+tethers",
        "turbulence alone",
        "ixz+rudder+tethers, DIR truth",
    ][kind as usize];
    let mut shared = Effects::default();
    let mut truths = Vec::new();
    match kind {
        0 | 5 => {
            let ixz = 0.0015 + 0.0015 * u();
            let k = 0.5 + 0.3 * u();
            shared.ixz = Some(ixz);
            shared.rudder_effectiveness = Some(k);
            truths.push((Effect::Ixz, "ixz_slug_ft2", ixz, None));
            truths.push((Effect::RudderEffectiveness, "factor", k, None));
        }
        1 => {
            let k = 0.4 + 0.3 * u();
            let cn = 0.004 + 0.004 * u();
            shared.aileron_effectiveness = Some(k);
            shared.static_asymmetry = Some(StaticAsymmetry {
                cy: [0.0; 3],
                cl: [0.0; 3],
                cn: [cn, 0.0, 0.0],
            });
            truths.push((Effect::AileronEffectiveness, "factor", k, None));
            truths.push((Effect::StaticAsymmetry, "cn0", cn, None));
        }
        2 => {
            let k = if u() < 0.5 {
                0.6 + 0.2 * u()
            } else {
                1.2 + 0.3 * u()
            };
            let ke = 0.4 + 0.3 * u();
            shared.rate_damping = Some(k);
            shared.elevator_effectiveness = Some(ke);
            truths.push((Effect::RateDamping, "factor", k, None));
            truths.push((Effect::ElevatorEffectiveness, "factor", ke, None));
        }
        3 => {
            let k = if u() < 0.5 {
                0.7 + 0.15 * u()
            } else {
                1.15 + 0.15 * u()
            };
            shared.rotary_scale = Some(k);
            truths.push((Effect::RotaryScale, "factor", k, None));
        }
        _ => {}
    }
    let tethered = matches!(kind, 0 | 3 | 5);
    let mut made = Vec::new();
    for i in 0..n {
        let rudder = if i % 2 == 0 { 1.0 } else { -1.0 } * (22.0 + 8.0 * u());
        let mut s = launch(
            rudder,
            45.0 + 10.0 * u(),
            55.0 + 10.0 * u(),
            20.0,
            shared.clone(),
        );
        match kind {
            // Ailerons with the spin on most records, so their power shows; one without.
            1 if i > 0 => {
                let a = 8.0 + 8.0 * u();
                (s.controls.aileron_left, s.controls.aileron_right) =
                    if rudder > 0.0 { (-a, a) } else { (a, -a) };
            }
            2 => s.controls.elevator = -20.0 + 35.0 * u(),
            5 => s.aero.method = Method::Dir,
            _ => {}
        }
        let name = format!("r{}", i + 1);
        if tethered {
            let pull = 0.2 + 0.3 * u();
            s.effects.tether = tether(pull);
            truths.push((Effect::Tether, "rearward_lb", pull, Some(name)));
        }
        let mut nz = noise(seed * 10 + i as u64);
        if matches!(kind, 1 | 4) {
            nz.turbulence_fps = 0.5 + 0.5 * u();
            nz.turbulence_tau_s = 0.1 + 0.9 * u();
        }
        made.push(record(&s, &nz)?);
    }
    Some(Drawn {
        label,
        truths,
        made,
    })
}

#[test]
fn a_tether_dropped_as_unclean_before_the_ixz_is_named_comes_back_once_it_is() {
    // Drawn campaign 96 (three launches; Ixz 0.00256, rudder 0.585, a tether on each): the
    // tether enters first, then the rudder; beside the rudder alone the tether's Cm holds the
    // unmeasured Ixz's pitching moment, so it is unclean and dropped; the Ixz enters next.
    // Dropped for good, the tether was missing and the campaign unexplained (and DIR with a
    // rotary scale won the baseline); reopened once the Ixz is in, it comes back.
    if common::gtm().is_none() {
        return;
    }
    let d = draw_campaign(96).expect("campaign 96 stays in the tunnel");
    assert_eq!(d.label, "ixz+rudder+tethers");
    let c = run_campaign(&d.made, Method::Hykal);
    let mut found = c.effect_names();
    found.sort();
    assert_eq!(
        found,
        ["ixz", "rudder_effectiveness", "tether"],
        "{:?}",
        c.steps
    );
    let tether: Vec<&str> = c
        .steps
        .iter()
        .filter(|s| s.effect == Effect::Tether)
        .map(|s| s.action)
        .collect();
    assert_eq!(tether, ["add", "drop", "add"], "{:?}", c.steps);
    assert_eq!(c.verdict.name(), "named");
}

#[test]
#[ignore]
fn campaign_draws() {
    // SPINX_SEEDS campaigns (default 24, four of each kind), discovered as `spinx discover`
    // does on several records (the baseline chosen with the discovery). SPINX_IXZ_CUTOFF
    // overrides `Criterion::ixz_state_cutoff_hz` (the trade between Ixz's noise bias and the
    // low-pass's own, in results/discover-campaign.md).
    let Some(db) = common::gtm() else { return };
    let seeds: u64 = std::env::var("SPINX_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(24);
    use std::collections::BTreeMap;
    // label -> (draws, right set, all within 20%, wrong confident, diverged)
    let mut rows: BTreeMap<&str, [usize; 5]> = BTreeMap::new();
    // effect -> (intervals covering the truth, intervals)
    let mut cover: BTreeMap<&str, [usize; 2]> = BTreeMap::new();
    let mut within: BTreeMap<&str, [usize; 2]> = BTreeMap::new();
    let first: u64 = std::env::var("SPINX_SEED_FROM")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    // SPINX_KINDS=0,5 keeps only those kinds (seed % 6), to study one effect's draws.
    let kinds: Option<Vec<u64>> = std::env::var("SPINX_KINDS")
        .ok()
        .map(|s| s.split(',').filter_map(|k| k.trim().parse().ok()).collect());
    for seed in first..first + seeds {
        if kinds.as_ref().is_some_and(|k| !k.contains(&(seed % 6))) {
            continue;
        }
        let Some(d) = draw_campaign(seed) else {
            rows.entry(
                [
                    "ixz+rudder+tethers",
                    "aileron+asymmetry, turbulence",
                    "rate_damping+elevator",
                    "rotary+tethers",
                    "turbulence alone",
                    "ixz+rudder+tethers, DIR truth",
                ][(seed % 6) as usize],
            )
            .or_default()[4] += 1;
            continue;
        };
        let pairs: Vec<(&Run, &[Reduced])> =
            d.made.iter().map(|(r, rows, _)| (r, &rows[..])).collect();
        let names: Vec<String> = (0..d.made.len()).map(|i| format!("r{}", i + 1)).collect();
        let (method, _, c) = spinx::identify::discover::campaign_with_baseline(
            db,
            &pairs,
            &names,
            &ReduceOptions::default(),
            &Criterion {
                ixz_state_cutoff_hz: std::env::var("SPINX_IXZ_CUTOFF")
                    .ok()
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(Criterion::default().ixz_state_cutoff_hz),
                ..Criterion::default()
            },
            &CampaignOptions::default(),
        )
        .unwrap();
        let mut truth_set: Vec<&str> = d.truths.iter().map(|t| t.0.name()).collect();
        truth_set.sort();
        truth_set.dedup();
        let mut found = c.effect_names();
        found.sort();
        let row = rows.entry(d.label).or_default();
        row[0] += 1;
        let right = found == truth_set;
        row[1] += right as usize;
        let wrong = c.verdict.name() == "named" && found.iter().any(|f| !truth_set.contains(f));
        row[3] += wrong as usize;
        let mut all_within = true;
        for (e, param, truth, rec) in &d.truths {
            let est = c
                .estimates
                .iter()
                .find(|x| x.effect == *e && x.parameter == *param && x.record == *rec);
            let Some(x) = est else {
                all_within = false;
                continue;
            };
            let ok = (x.value - truth).abs() <= 0.2 * truth.abs();
            all_within &= ok;
            let w = within.entry(e.name()).or_default();
            w[0] += ok as usize;
            w[1] += 1;
            let cv = cover.entry(e.name()).or_default();
            cv[0] += (x.ci95[0] <= *truth && *truth <= x.ci95[1]) as usize;
            cv[1] += 1;
        }
        row[2] += (all_within && right) as usize;
        if std::env::var("SPINX_VERBOSE").is_ok() || !right {
            eprintln!(
                "seed {seed} {} ({} records, {}): {} {:?}",
                d.label,
                d.made.len(),
                method.name(),
                c.verdict.name(),
                c.effect_names()
            );
            for (e, param, truth, rec) in &d.truths {
                if let Some(x) = c
                    .estimates
                    .iter()
                    .find(|x| x.effect == *e && x.parameter == *param && x.record == *rec)
                {
                    eprintln!(
                        "    {e} {rec:?} {param}: truth {truth:.5} fitted {:.5} +/- {:.5}",
                        x.value, x.se
                    );
                }
            }
        }
    }
    println!(
        "campaign                          draws  right set  all within 20%  wrong named  diverged"
    );
    for (label, r) in &rows {
        println!(
            "{label:<33} {:>5}  {:>9}  {:>14}  {:>11}  {:>8}",
            r[0], r[1], r[2], r[3], r[4]
        );
    }
    println!("\neffect                  within 20%   95% intervals covering the truth");
    for (e, cv) in &cover {
        let w = within[e];
        println!(
            "{e:<23} {:>4}/{:<4}     {:>4}/{:<4} ({:.0}%)",
            w[0],
            w[1],
            cv[0],
            cv[1],
            100.0 * cv[0] as f64 / cv[1].max(1) as f64
        );
    }
}

#[test]
fn the_discover_command_on_a_campaign_writes_per_record_values_that_run_takes() {
    // Two launches with their own tethers: `discover` names a tether per record and writes
    // one effects.toml; `run --effects --record NAME` takes that record's pull.
    if common::gtm().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for (name, pull, rudder, spin) in [("left", 0.3, 30.0, -250.0), ("right", 0.5, -30.0, 250.0)] {
        let sc = dir.path().join(format!("{name}.toml"));
        let text = std::fs::read_to_string(common::b29r11_scenario())
            .unwrap()
            .replace("duration_s = 60.0", "duration_s = 16.0")
            .replace("window_s = 30.0", "window_s = 8.0")
            .replace("rudder = 30.0", &format!("rudder = {rudder:?}"))
            .replace(
                "spin_rate_deg_s = -250.0",
                &format!("spin_rate_deg_s = {spin:?}"),
            )
            + &format!("\n[effects]\ntether = {{ rearward_lb = {pull}, arm_ft = 0.42 }}\n");
        std::fs::write(&sc, text).unwrap();
        let run = dir.path().join(name);
        let (code, _, err) = common::spinx(&[
            "synth",
            sc.to_str().unwrap(),
            run.to_str().unwrap(),
            "--noise-free",
        ]);
        assert_eq!(code, 0, "{err}");
        dirs.push(run);
    }
    let out_dir = dir.path().join("campaign");
    let (code, out, err) = common::spinx(&[
        "discover",
        dirs[0].to_str().unwrap(),
        dirs[1].to_str().unwrap(),
        "--method",
        "hykal",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("2 records, one fit: tether"), "{out}");
    let effects = out_dir.join("effects.toml");
    let loaded = |record: Option<&str>| {
        spinx::model::effects::Effects::load_record(&effects, record)
            .unwrap()
            .tether
    };
    // Shared: no tether; each record its own pull, within 10% noise-free.
    assert!(loaded(None).is_none());
    for (name, pull) in [("left", 0.3), ("right", 0.5)] {
        let t = loaded(Some(name)).unwrap();
        assert!((t.rearward_lb - pull).abs() < 0.1 * pull, "{name}: {t:?}");
    }
    let md = std::fs::read_to_string(out_dir.join("campaign.md")).unwrap();
    assert!(
        md.contains("### Each record its own") && md.contains("| right | tether |"),
        "{md}"
    );
    let sc = dir.path().join("right.toml");
    let (code, out, err) = common::spinx(&[
        "run",
        sc.to_str().unwrap(),
        "--effects",
        effects.to_str().unwrap(),
        "--record",
        "right",
        "--backend",
        "cpu",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"mode\""), "{out}");
    // A record the file lacks is refused, naming those it holds.
    let (code, _, err) = common::spinx(&[
        "run",
        sc.to_str().unwrap(),
        "--effects",
        effects.to_str().unwrap(),
        "--record",
        "middle",
        "--backend",
        "cpu",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("no record `middle`") && err.contains("left, right"),
        "{err}"
    );
    // Without --record, a note says only the shared effects apply.
    let (code, _, err) = common::spinx(&[
        "run",
        sc.to_str().unwrap(),
        "--effects",
        effects.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("without --record NAME"), "{err}");
}

#[test]
fn two_spins_the_same_way_cannot_tell_a_rudder_loss_from_a_yaw_asymmetry_and_the_suggested_record_spins_the_other_way()
 {
    // Both launches spin left: a loss of rudder power and a yaw asymmetry shift Cn alike. The
    // campaign says so, and the best next record spins right, where the rudder's correction
    // reverses and the asymmetry's does not.
    let Some(db) = common::gtm() else { return };
    let effects = Effects {
        rudder_effectiveness: Some(0.6),
        ..Default::default()
    };
    let made: Vec<_> = [(30.0, 50.0, 60.0), (26.0, 46.0, 56.0)]
        .iter()
        .enumerate()
        .map(|(i, &(rudder, alpha, v))| {
            record(
                &launch(rudder, alpha, v, 20.0, effects.clone()),
                &noise(40 + i as u64),
            )
            .unwrap()
        })
        .collect();
    let c = run_campaign(&made, Method::Hykal);
    print(&c);
    assert_eq!(c.verdict.name(), "ambiguous");
    let a = &c.ambiguous[0];
    let pair = [a.named.name(), a.with.name()];
    assert!(
        pair.contains(&"rudder_effectiveness") && pair.contains(&"static_asymmetry"),
        "{pair:?}"
    );
    let pairs: Vec<(&Run, &[Reduced])> = made.iter().map(|(r, rows, _)| (r, &rows[..])).collect();
    let next =
        spinx::identify::discover::suggest::suggest(db, &c, &pairs, &Criterion::default(), 3)
            .unwrap();
    for x in &next {
        eprintln!(
            "  {} rudder {:.0} ailerons {:.0}/{:.0} elevator {:.0}: {:.2} (now {:.2})",
            x.direction,
            x.controls.rudder,
            x.controls.aileron_left,
            x.controls.aileron_right,
            x.controls.elevator,
            x.separation,
            x.separation_now
        );
    }
    assert_eq!(next.len(), 3);
    assert_eq!(next[0].direction, "right");
    assert!(next[0].separation > 2.0 * next[0].separation_now);
}

#[test]
fn bad_campaign_input_is_refused_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let fails = |args: &[&str], parts: &[&str]| {
        let (code, _, err) = common::spinx(args);
        assert_ne!(code, 0, "{args:?}");
        assert!(!err.contains("panicked"), "{err}");
        for p in parts {
            assert!(err.contains(p), "{args:?}: {err}");
        }
    };
    fails(
        &["discover", a, "--per-record", "tether"],
        &["two or more run directories"],
    );
    fails(
        &["discover", a, "--suggest", "2"],
        &["two or more run directories"],
    );
    fails(
        &["discover", a, b, "--per-record", "ixz", "--shared", "ixz"],
        &["--per-record ixz and --shared ixz"],
    );
    fails(
        &["discover", a, b, "--shared", "tethr"],
        &["unknown effect `tethr`", "tether"],
    );
    fails(&["discover", a, a], &["same run"]);
    fails(
        &["discover", a, b, "--max-effects", "0"],
        &["--max-effects"],
    );
    fails(
        &["run", "scenarios/b29r11.toml", "--record", "x"],
        &["--effects"],
    );
    fails(
        &["discover", a, b, "--out", b],
        &["would be written into the record"],
    );
    // Records' names are distinct however their directories are named.
    let names = spinx::identify::discover::record_names(&[
        "x/launch".into(),
        "y/launch".into(),
        "z/1-launch".into(),
    ]);
    assert_eq!(names, ["1-launch", "2-launch", "3-1-launch"]);
    let names = spinx::identify::discover::record_names(&["x/launch".into(), "y/launch".into()]);
    assert_eq!(names, ["1-launch", "2-launch"]);
    // An overlay's per-record tables: a table of tables, each field known.
    let f = dir.path().join("effects.toml");
    let load = |text: &str, record: Option<&str>| {
        std::fs::write(&f, text).unwrap();
        spinx::model::effects::Effects::load_record(&f, record)
            .unwrap_err()
            .to_string()
    };
    let e = load("ixz = 0.001\nrecords = 3\n", Some("a"));
    assert!(e.contains("effects.toml") && e.contains("records"), "{e}");
    let e = load("[records.a]\ntethr = 1.0\n", Some("a"));
    assert!(e.contains("records.a") && e.contains("tethr"), "{e}");
    let e = load("[records.a]\nixz = 0.001\n", Some("b"));
    assert!(
        e.contains("no record `b`") && e.contains("(it holds a)"),
        "{e}"
    );
    let e = load("ixz = 0.001\n", Some("a"));
    assert!(e.contains("holds no per-record values"), "{e}");
    let e = load("ixz = nan\n[records.a]\nixz = 0.001\n", None);
    assert!(e.contains("effects.toml"), "{e}");
}
