//! What a campaign's discovery writes: `report.json`, `campaign.md` (readable on its own) and
//! `effects.toml` (the shared effects at the top, each record's own values in
//! `[records.NAME]`).

use crate::error::{Error, Result};
use crate::model::blending::Method;
use crate::model::coeffs::BODY;
use crate::output::write_atomic;

use super::campaign::Campaign;
use super::catalog::Scope;

/// Writes the campaign's `report.json`, `campaign.md`, `effects.toml` and `campaign.png` (the
/// gap per record and axis, before and after) into `dir`.
pub fn write_campaign(
    dir: &std::path::Path,
    c: &Campaign,
    baseline: Option<(Method, f64)>,
    record_dirs: &[std::path::PathBuf],
    suggestions: &[super::suggest::Suggestion],
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut report = serde_json::to_value(c).map_err(|e| Error::Invalid(e.to_string()))?;
    report["baseline_match_rms"] = baseline.map_or(serde_json::Value::Null, |b| b.1.into());
    report["record_dirs"] = record_dirs
        .iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .into();
    report["suggestions"] =
        serde_json::to_value(suggestions).map_err(|e| Error::Invalid(e.to_string()))?;
    let text = serde_json::to_string_pretty(&report).expect("plain data");
    write_atomic(&dir.join("report.json"), |w| w.write_all(text.as_bytes()))?;
    let toml_text = effects_toml(c)?;
    write_atomic(&dir.join("effects.toml"), |w| {
        w.write_all(toml_text.as_bytes())
    })?;
    gap_picture(&dir.join("campaign.png"), c)?;
    let md = markdown(c, baseline, &toml_text, suggestions);
    write_atomic(&dir.join("campaign.md"), |w| w.write_all(md.as_bytes()))?;
    Ok(())
}

/// The corrected model as one overlay file: the shared effects, then per record what its own
/// overlay sets beyond them (its per-record effects; an Ixz where its own Ixz differs from
/// the first record's).
fn effects_toml(c: &Campaign) -> Result<String> {
    let err = |e: toml::ser::Error| Error::Invalid(e.to_string());
    let shared = toml::Table::try_from(&c.shared_overlay).map_err(err)?;
    let mut records = toml::Table::new();
    for (r, o) in c.records.iter().zip(&c.overlays) {
        let own = toml::Table::try_from(o).map_err(err)?;
        let extra: toml::Table = own
            .into_iter()
            .filter(|(k, v)| shared.get(k) != Some(v))
            .collect();
        // Every record gets its table, empty where it adds nothing, so that `--record NAME`
        // takes any of them.
        records.insert(r.name.clone(), toml::Value::Table(extra));
    }
    let mut all = shared;
    all.insert("records".into(), toml::Value::Table(records));
    Ok(format!(
        "# The campaign's corrected model, found by `spinx discover` on {} records ({}).\n\
         # The shared effects apply to every run; [records.NAME] holds what record NAME adds.\n\
         # `spinx run|sweep --effects effects.toml --record NAME` takes NAME's values with the\n\
         # shared ones; without --record, the shared ones alone.\n{}",
        c.records.len(),
        c.method.label(),
        toml::to_string(&all).map_err(err)?
    ))
}

fn markdown(
    c: &Campaign,
    baseline: Option<(Method, f64)>,
    toml_text: &str,
    suggestions: &[super::suggest::Suggestion],
) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let names = c.effect_names();
    let _ = writeln!(
        s,
        "# Discovery over a campaign of {} records\n",
        c.records.len()
    );
    let _ = writeln!(
        s,
        "**Verdict: {}.** {}\n",
        c.verdict.name(),
        if names.is_empty() {
            "No effect of the catalog passes its test on the records together.".to_owned()
        } else {
            format!(
                "The model misses {} ({} named of at most {}).",
                names.join(", "),
                names.len(),
                c.max_effects
            )
        }
    );
    let _ = writeln!(
        s,
        "Baseline: {}{}. Records: {}.\n",
        c.method.label(),
        baseline.map_or(" (as requested)".to_owned(), |b| format!(
            " (of the methods coefficient matching ranks first, the one that matches best with \
             the effects it finds: mean RMS {:.4})",
            b.1
        )),
        c.records
            .iter()
            .map(|r| format!("`{}`", r.name))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !c.effects.is_empty() {
        let _ = writeln!(s, "## Effects found\n");
        let _ = writeln!(
            s,
            "Each effect's partial F is that of its columns added to all the others named (the \
             backward check), against its critical value at the stated significance; the share \
             is the part of the baseline's weighted residual it removes beside them.\n"
        );
        let _ = writeln!(s, "| effect | scope | F | critical F | share |");
        let _ = writeln!(s, "|---|---|---:|---:|---:|");
        for e in &c.effects {
            let _ = writeln!(
                s,
                "| {} | {} | {:.1} | {:.1} | {:.1}% |",
                e.effect,
                e.scope.name(),
                e.f,
                e.threshold,
                100.0 * e.share
            );
        }
        let _ = writeln!(s);
        let shared: Vec<_> = c.estimates.iter().filter(|x| x.record.is_none()).collect();
        if !shared.is_empty() {
            let _ = writeln!(s, "### Shared by every record\n");
            let _ = writeln!(
                s,
                "| effect | parameter | value | std. error | 95% interval |"
            );
            let _ = writeln!(s, "|---|---|---:|---:|---|");
            for x in shared {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.5} | {:.5} | [{:.5}, {:.5}] |",
                    x.effect, x.parameter, x.value, x.se, x.ci95[0], x.ci95[1]
                );
            }
            let _ = writeln!(s);
        }
        let per: Vec<_> = c
            .effects
            .iter()
            .filter(|e| e.scope == Scope::PerRecord)
            .collect();
        if !per.is_empty() {
            let _ = writeln!(s, "### Each record its own\n");
            let _ = writeln!(
                s,
                "| record | effect | parameter | value | std. error | 95% interval |"
            );
            let _ = writeln!(s, "|---|---|---|---:|---:|---|");
            for r in &c.records {
                for x in c
                    .estimates
                    .iter()
                    .filter(|x| x.record.as_deref() == Some(&r.name))
                {
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {:.4} | {:.4} | [{:.4}, {:.4}] |",
                        r.name, x.effect, x.parameter, x.value, x.se, x.ci95[0], x.ci95[1]
                    );
                }
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "Standard errors are Newey-West (HAC) over the stacked records, each parameter's \
             from its own regressor's score series (Bartlett lags by Andrews' plug-in, raised \
             to a fifth of each record's samples, at most {} samples at 10 Hz here, never \
             across two records), from the refit under noise weights, with each record's \
             steady tunnel-speed error (which no residual shows) added in quadrature. The 95% \
             intervals are the errors times the fixed-b critical value of their bandwidth \
             (Kiefer and Vogelsang 2005: about 2.6 for a record's own parameter, less for a \
             shared one; a Newey-West error of a short record is low and noisy, and 1.96 of \
             it covers too little), or Student's t on the effective count where larger.{}\n",
            c.hac_max_lag,
            if c.effect_names().contains(&"ixz") {
                " Ixz is fitted by instrumental variables: its regressor the term it leaves in \
                 the reduced moments, from the measured rates and accelerations; its \
                 instrument the same term from the state through a low-pass (2 Hz by default: \
                 `Criterion::ixz_state_cutoff_hz`), whose noise the reduced moments do not share."
            } else {
                ""
            }
        );
    }
    if !c.ambiguous.is_empty() {
        let _ = writeln!(s, "## What the records cannot tell apart\n");
        for a in &c.ambiguous {
            let _ = writeln!(
                s,
                "- **{}** or **{}**: {} adds F {:.1} (critical {:.1}) to {}. A record that \
                 would separate them: {}.",
                a.named,
                a.with,
                a.named,
                a.encompassing_f[0],
                a.encompassing_f[1],
                a.with,
                a.separating_run
            );
        }
        let _ = writeln!(s);
    }
    if !suggestions.is_empty() {
        let _ = writeln!(s, "## Suggested next records\n");
        let _ = writeln!(
            s,
            "Each candidate launch simulated with the campaign's model ({} s), ranked by how \
             far the two explanations' coefficients part along it: the RMS over its samples of \
             their gap, each axis over the noise the campaign's records carry on it. The \
             campaign's own records part them by the figure in the last column.\n",
            super::suggest::SUGGEST_SECONDS
        );
        let _ = writeln!(
            s,
            "| tells apart | direction | rudder | aileron L/R | elevator | separation | now |"
        );
        let _ = writeln!(s, "|---|---|---:|---|---:|---:|---:|");
        for x in suggestions {
            let _ = writeln!(
                s,
                "| {} / {} | {} | {:.0} | {:.0}/{:.0} | {:.0} | {:.2} | {:.2} |",
                x.named,
                x.with,
                x.direction,
                x.controls.rudder,
                x.controls.aileron_left,
                x.controls.aileron_right,
                x.controls.elevator,
                x.separation,
                x.separation_now
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## The gap per record and axis\n");
    let _ = writeln!(s, "![The gap per record and axis](campaign.png)\n");
    let _ = writeln!(
        s,
        "RMS of measured minus model coefficients (body axes, after the transient, each \
         record's pitot errors projected off), before and after the effects found.\n"
    );
    let _ = writeln!(
        s,
        "| record | {} |",
        BODY.map(|k| format!("{k} before / after")).join(" | ")
    );
    let _ = writeln!(s, "|---|{}", "---:|".repeat(6));
    for r in &c.records {
        let _ = writeln!(
            s,
            "| {} | {} |",
            r.name,
            (0..6)
                .map(|k| format!("{:.4} / {:.4}", r.rms_before[k], r.rms_after[k]))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    let _ = writeln!(
        s,
        "\nThe slow part of the residual left stands at {:.2} of what the noise leaves (above \
         0.6: unexplained).\n",
        c.residual_over_noise
    );
    let _ = writeln!(s, "## How the selection went\n");
    if c.steps.is_empty() {
        let _ = writeln!(s, "No effect passed its test against the baseline.\n");
    }
    for (i, st) in c.steps.iter().enumerate() {
        let _ = writeln!(
            s,
            "{}. {} {}: F {:.1} (critical {:.1}), {:.1}% of the baseline's residual",
            i + 1,
            st.action,
            st.effect,
            st.f,
            st.threshold,
            100.0 * st.share
        );
    }
    let _ = writeln!(
        s,
        "\nForward selection: at each step the effect that passes its partial F test beside \
         those named, removes enough of the baseline's residual (the first 5%, each later one 1%) \
         and is clean (a tether's \
         CX and Cm agree) with the lowest predicted squared error is added; then each named \
         effect must still pass its own test beside the others and stay clean: one that fails \
         its test is dropped for good, one that is no longer clean until the next effect is \
         named (once; an Ixz's pitching moment can make a tether's Cm disagree until the Ixz \
         is in).\n"
    );
    let _ = writeln!(s, "## The corrected model (`effects.toml`)\n");
    let _ = writeln!(s, "```toml\n{}```", toml_text);
    s
}

/// `campaign.png`: per body axis, each record's RMS gap before and after the effects found.
fn gap_picture(path: &std::path::Path, c: &Campaign) -> Result<()> {
    use plotters::style::RGBColor;
    let groups: Vec<String> = c.records.iter().map(|r| r.name.clone()).collect();
    let panels: Vec<crate::plot::bars::BarPanel> = (0..6)
        .map(|k| crate::plot::bars::BarPanel {
            title: format!("{} RMS, measured - model", BODY[k]),
            values: vec![
                c.records.iter().map(|r| r.rms_before[k]).collect(),
                c.records.iter().map(|r| r.rms_after[k]).collect(),
            ],
        })
        .collect();
    let names = c.effect_names();
    let title = if names.is_empty() {
        format!("{} records: no effect found", c.records.len())
    } else {
        format!(
            "{} records: the gap before and after {} ({})",
            c.records.len(),
            names.join(" + "),
            c.method.label()
        )
    };
    crate::plot::bars::grouped_bars(
        path,
        &title,
        &groups,
        &[
            ("baseline", RGBColor(170, 170, 170)),
            ("with the effects", RGBColor(31, 119, 180)),
        ],
        &panels,
        3,
        (1200, 700),
    )
}
