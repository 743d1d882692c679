//! The data loop's report (Markdown) and pictures.

use crate::app::JobError;
use crate::config::Config;
use crate::fit::selection::{Diagnosis, ModelFit, Verdict};
use crate::fit::{Objective, ResidualStats, Scale};
use crate::output::{plot_lines, plot_with_residual_labelled, LineSeries, SeriesStyle};
use std::fmt::Write as _;
use std::path::Path;

/// Data with error bars, the fitted curve and the residual panel, in % of A(t_ab).
pub fn write_fit_figure(
    obj: &Objective,
    m: &ModelFit,
    base: &Path,
    title: &str,
) -> Result<(), JobError> {
    let t = obj.data.times_min();
    let y: Vec<f64> = obj.data.values.iter().map(|v| 100.0 * v).collect();
    let err: Vec<f64> = obj.sigma.iter().map(|s| 100.0 * s).collect();
    let curve = curve(obj, m);
    let residual: Vec<(f64, f64)> = m
        .stats
        .times_min
        .iter()
        .zip(&m.stats.error_percent)
        .filter(|(_, e)| e.is_finite())
        .map(|(&t, &e)| (t, -e))
        .collect();
    plot_with_residual_labelled(
        base,
        &format!("{title}: A(t)/A(t_ab), data ±σ and fit; residual data − fit [%]"),
        "time after ablation [min]",
        "wound area [% of A(t_ab)]",
        (&t, &y, &err),
        curve,
        residual,
    )?;
    Ok(())
}

/// The fitted curve on a fine grid of data time.
fn curve(obj: &Objective, m: &ModelFit) -> Vec<(f64, f64)> {
    let Some(traj) = &m.fit.best.trajectory else {
        return Vec::new();
    };
    let offset = m.fit.value(crate::fit::TIME_OFFSET).unwrap_or(0.0);
    let t0 = obj.data.times_s[0];
    let t1 = *obj.data.times_s.last().expect("non-empty series");
    let grid: Vec<f64> = (0..=240)
        .map(|k| t0 + (t1 - t0) * k as f64 / 240.0)
        .collect();
    traj.observe(&grid, offset)
        .into_iter()
        .zip(&grid)
        .filter_map(|(v, &t)| v.map(|v| (t / 60.0, 100.0 * v)))
        .collect()
}

pub fn write_csv(obj: &Objective, m: &ModelFit, path: &Path) -> Result<(), JobError> {
    let mut s = String::from("time_min,data_percent,sigma_percent,model_percent,residual_sigma\n");
    for i in 0..obj.data.len() {
        let model = m.fit.best.prediction[i].map_or(f64::NAN, |v| 100.0 * v);
        let r = if i == 0 {
            0.0
        } else {
            m.fit.best.residuals[i - 1]
        };
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            obj.data.times_s[i] / 60.0,
            100.0 * obj.data.values[i],
            100.0 * obj.sigma[i],
            model,
            r
        );
    }
    std::fs::write(path, s)?;
    Ok(())
}

pub fn one_line(m: &ModelFit) -> String {
    let vals: Vec<String> = m
        .fit
        .specs
        .iter()
        .zip(m.fit.values())
        .map(|(s, v)| format!("{}={:.4e}", short(&s.key), v))
        .collect();
    format!(
        "{}: χ² = {:.1} (n = {}), RMS {:.1} %, max {:.1} %; {}",
        m.name,
        m.fit.chi2(),
        m.stats.n,
        m.stats.rms_percent,
        m.stats.max_percent,
        vals.join(", ")
    )
}

fn short(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

fn table1(key: &str) -> Option<f64> {
    let spec = crate::fit::ParamSpec::linear(key, 0.0, 1.0, "");
    if spec.is_offset() {
        return Some(0.0);
    }
    spec.read(&Config::default())
}

/// Parameters, errors, residual structure and identifiability of one fit.
pub fn fit_section(s: &mut String, obj: &Objective, m: &ModelFit, config: &Config) {
    let _ = writeln!(
        s,
        "Tissue: disc of {} rings; closure Δt {} s; {} frames fitted (the first is the \
         normalisation and carries no information).\n",
        obj.config.tissue.rings, obj.config.protocol.closure_dt, m.stats.n
    );
    parameter_table(s, m, config);
    statistics(s, m);
    phase_table(s, &m.stats);
    residual_structure(s, &m.stats);
    identifiability(s, m);
    s.push('\n');
}

/// Each fitted parameter with its start, its Table 1 value and its uncertainty.
fn parameter_table(s: &mut String, m: &ModelFit, config: &Config) {
    let _ = writeln!(
        s,
        "| parameter | fitted | start config | Table 1 | ±1σ (factor or abs.) | meaning |\n|---|---|---|---|---|---|"
    );
    for (i, (p, v)) in m.fit.specs.iter().zip(m.fit.values()).enumerate() {
        let su = m.ident.sigma_u[i];
        let unc = match p.scale {
            Scale::Log if su.is_finite() && su < 20.0 => format!("×/÷ {:.2}", su.exp()),
            Scale::Log => "undetermined".into(),
            Scale::Linear | Scale::Magnitude { .. } if su.is_finite() => format!("± {su:.3e} in u"),
            Scale::Linear | Scale::Magnitude { .. } => "undetermined".into(),
        };
        let start = p.read(config).map_or("–".into(), |x| format!("{x:.4e}"));
        let t1 = table1(&p.key).map_or("–".into(), |x| format!("{x:.4e}"));
        let _ = writeln!(
            s,
            "| {} | {:.4e} | {} | {} | {} | {} |",
            p.key, v, start, t1, unc, p.meaning
        );
    }
}

/// χ², the information criteria, the errors and how the fit ended.
fn statistics(s: &mut String, m: &ModelFit) {
    let st = &m.stats;
    let _ = writeln!(
        s,
        "\nχ² = {:.2} for n = {} frames, k = {} parameters (χ²/(n−k) = {:.2}); AIC = {:.2}, \
         BIC = {:.2}. RMS error {:.2} %, max {:.2} % of A(t_ab). Termination: {}; χ² at \
         the end of each start: {}; {} evaluations in {:.1} s.\n",
        st.chi2,
        st.n,
        m.k,
        // check_data guarantees n > k.
        st.chi2 / (st.n as f64 - m.k as f64),
        m.aic,
        m.bic,
        st.rms_percent,
        st.max_percent,
        m.fit.termination,
        m.fit
            .start_chi2
            .iter()
            .map(|c| format!("{c:.1}"))
            .collect::<Vec<_>>()
            .join(", "),
        m.fit.evaluations,
        m.fit.seconds
    );
    if let Some(f) = &m.fit.best.failure {
        let _ = writeln!(s, "**The best run did not reach the last frame:** {f}\n");
    }
}

/// The errors per phase of the protocol.
fn phase_table(s: &mut String, st: &ResidualStats) {
    let _ = writeln!(
        s,
        "| phase | RMS [%] | max [%] | mean model − data [%] | share of χ² |\n|---|---|---|---|---|"
    );
    for p in &st.phases {
        if p.frames == 0 {
            let _ = writeln!(s, "| {} | no frames | | | |", p.name);
            continue;
        }
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {:+.2} | {:.0} % |",
            p.name,
            p.rms_percent,
            p.max_percent,
            p.bias_percent,
            100.0 * p.chi2_share
        );
    }
}

/// Whether the residual looks like independent noise.
fn residual_structure(s: &mut String, st: &ResidualStats) {
    let _ = writeln!(
        s,
        "\nResidual structure: {} sign runs (expected {:.1} for independent noise, z = {:.2}, \
         P(so few or fewer) = {:.2} %); lag-1 autocorrelation {:.2}. {}\n",
        st.runs,
        st.runs_expected,
        st.runs_z,
        100.0 * st.runs_p,
        st.lag1,
        if st.structured() {
            "**Structured**: not noise."
        } else {
            "Consistent with independent noise."
        }
    );
}

/// What A(t) determines: singular values, zero columns, determined and ridge directions.
fn identifiability(s: &mut String, m: &ModelFit) {
    let _ = writeln!(
        s,
        "Identifiability (Jacobian of the weighted residual in ln-parameters; a singular \
         value s means a factor e along its direction changes χ² by about s²): singular \
         values {}.",
        m.ident
            .singular_values
            .iter()
            .map(|v| format!("{v:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    // A zero column is a parameter that does not move A(t) at this point (e.g. a ramp
    // shorter than a step): a singular value 0 that is a fact, not round-off.
    for (j, p) in m.fit.specs.iter().enumerate() {
        if m.fit.jacobian_u.column(j).iter().all(|&x| x == 0.0) {
            let _ = writeln!(
                s,
                "- {} does not change A(t) at this point (its Jacobian column is zero)",
                p.key
            );
        }
    }
    for d in &m.ident.determined {
        let _ = writeln!(s, "- determined: {d}");
    }
    for r in &m.ident.ridges {
        let _ = writeln!(s, "- **ridge (not determined by A(t))**: {r}");
    }
}

pub fn timing(s: &mut String, wall: f64, sims: usize, sim_seconds: f64) {
    let _ = writeln!(
        s,
        "Timing: wall {:.0} s, {} simulations, {:.2} s per simulation (summed over \
         threads: {:.0} s).\n",
        wall,
        sims,
        sim_seconds / sims.max(1) as f64,
        sim_seconds
    );
}

pub fn verdict_text(d: &Diagnosis) -> String {
    let margin = d.calibration.threshold;
    match &d.verdict {
        Verdict::NoneNeeded => "verdict: none needed (the base residual is consistent with \
                                noise)"
            .into(),
        Verdict::NoCandidate => format!(
            "verdict: no candidate explains the residual (none improves BIC by more than \
             {margin:.2})"
        ),
        Verdict::Explained(i) => format!(
            "verdict: {} explains the residual (ΔBIC = {:.1})",
            d.candidates[*i].name,
            d.base.bic - d.candidates[*i].bic
        ),
        Verdict::Ambiguous(i, j) => format!(
            "verdict: {} and {} fit the data equally well (ΔBIC {:.1} and {:.1}; Cox's \
             pair of tests): the data do not tell which, neither is claimed",
            d.candidates[*i].name,
            d.candidates[*j].name,
            d.delta_bic(*i),
            d.delta_bic(*j)
        ),
        Verdict::Improves(i) => format!(
            "verdict: {} improves the fit (ΔBIC = {:.1}) but the residual stays structured: \
             no candidate explains the residual",
            d.candidates[*i].name,
            d.base.bic - d.candidates[*i].bic
        ),
    }
}

/// What the series could show of each candidate: the smallest detectable magnitude per
/// side of off, and the effects it cannot show at all (a "none needed" says nothing
/// about them).
fn detection_text(s: &mut String, d: &Diagnosis) {
    let _ = writeln!(
        s,
        "Smallest magnitude of each candidate this series could show (a claim with power \
         {:.0} %, at the base fit; below it, no claim is no evidence of absence):\n",
        100.0 * crate::fit::detection::POWER
    );
    for det in &d.detection {
        let sides: Vec<String> = det
            .sides
            .iter()
            .map(|side| match side.smallest {
                Some(m) => format!("{m:.3e} (bound {:.3e})", side.bound),
                None => format!(
                    "none up to the bound {:.3e} (signature there χ² {:.1})",
                    side.bound, side.reach
                ),
            })
            .collect();
        let note = if det.identifiable() {
            String::new()
        } else {
            " — **not identifiable from A(t) on this series**: the base parameters \
             absorb it"
                .into()
        };
        let _ = writeln!(s, "- {}: {}{note}", det.name, sides.join("; "));
    }
    s.push('\n');
}

/// What the base residual asks of an effect, and how each candidate's signature lies
/// against it (`fit::detection::Alignment`): an effect is claimed only if its refit
/// removes more than threshold + ln n of χ², which needs a signature whose cosine with
/// the residual's reverse is at least the one printed.
fn alignment_text(s: &mut String, d: &Diagnosis) {
    let Some(first) = d.detection.iter().flat_map(|det| &det.sides).next() else {
        return;
    };
    let a = &first.alignment;
    let needed = d.calibration.threshold + (d.base.stats.n as f64).ln();
    let cos = a
        .cosine_needed(needed)
        .map_or("more than the whole residual".into(), |c| {
            format!("cos ≥ {c:.2}")
        });
    let _ = writeln!(
        s,
        "What the base residual asks of an effect (linearised refit, the base parameters \
         refitted around it): the residual holds χ² {:.2}; a claim must remove more than \
         {needed:.2} (threshold + ln n), so the effect's signature must point against the \
         residual with {cos}. Each candidate's signature at the first magnitude of its \
         detection grid (cos with the residual's reverse, overall and per phase; 1 takes \
         its shape, < 0 adds to it) and the most χ² any magnitude up to the bound \
         removes:\n",
        a.residual_chi2
    );
    for det in &d.detection {
        for side in &det.sides {
            let al = &side.alignment;
            let phases: Vec<String> = al.by_phase.iter().map(|c| format!("{c:+.2}")).collect();
            let _ = writeln!(
                s,
                "- {} towards {:.3e}: cos {:+.2} (per phase {}), removes at most {:.2}",
                det.name,
                side.bound,
                al.cosine,
                phases.join(" / "),
                al.best_gain
            );
        }
    }
    s.push('\n');
}

/// `out/report.md` with every fit's figure.
pub fn write_diagnosis(d: &Diagnosis, config: &Config, out: &Path) -> Result<(), JobError> {
    let obj = &d.objective;
    let mut s = String::from("# Data loop: fit, residual, candidate effects\n\n");
    method(&mut s, d);
    let _ = writeln!(s, "**{}**\n", verdict_text(d));
    detection_text(&mut s, d);
    alignment_text(&mut s, d);
    timing(&mut s, d.wall_seconds, d.simulations, d.sim_seconds);
    s.push_str("## Base fit\n\n![base fit](fit_base.png)\n\n");
    fit_section(&mut s, obj, &d.base, config);
    write_fit_figure(obj, &d.base, &out.join("fit_base"), "base model")?;
    write_csv(obj, &d.base, &out.join("fit_base.csv"))?;
    s.push_str("## Candidates\n\n");
    candidate_table(&mut s, d);
    s.push_str("\nΔ = base − candidate: positive favours the candidate.\n\n");
    let overlay = candidate_sections(&mut s, d, out)?;
    plot_lines(
        out.join("fit_all"),
        "A(t)/A(t_ab): data and every fitted model",
        "time after ablation [min]",
        "wound area [% of A(t_ab)]",
        &overlay,
    )?;
    s.push_str("## All fits\n\n![all](fit_all.png)\n\n");
    chosen_section(&mut s, d, config);
    std::fs::write(out.join("report.md"), s)?;
    Ok(())
}

/// The noise model, the selection rule and its calibration.
fn method(s: &mut String, d: &Diagnosis) {
    let obj = &d.objective;
    let _ = writeln!(
        s,
        "Data: `{}`. Noise model: Gaussian, σ = √(({:.0} % · y)² + ({:.1} %)²) of A(t_ab), \
         fixed by the data (not the model); χ², AIC = χ² + 2k and BIC = χ² + k·ln n \
         under it. A candidate is chosen when the base residual is structured, it lowers BIC \
         by more than {:.2}, leaves a residual without structure and fits better than \
         every other candidate that passes (Cox's pair of tests, 2.5 % per side). The threshold is calibrated by a parametric bootstrap \
         under the fitted base model ({} replicates of base + noise, linearised refits): \
         the rate of false claims over the whole library is {:.1} % (set for ≤ {:.0} %); \
         per candidate {}.\n",
        obj.data.source,
        100.0 * d.options.noise.relative,
        100.0 * d.options.noise.floor,
        d.calibration.threshold,
        d.calibration.replicates,
        100.0 * d.calibration.false_claim_rate,
        100.0 * d.options.false_claim_rate,
        d.candidates
            .iter()
            .zip(&d.calibration.per_candidate_rate)
            .map(|(c, r)| format!("{} {:.1} %", c.name, 100.0 * r))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// One row per candidate: its extra parameters, criteria and residual structure.
fn candidate_table(s: &mut String, d: &Diagnosis) {
    let _ = writeln!(
        s,
        "| candidate | extra parameters | χ² | ΔAIC | ΔBIC | RMS [%] | max [%] | runs z | lag-1 | structured | evaluations | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in &d.candidates {
        let nb = d.base.k;
        let extra: Vec<String> = c.fit.specs[nb..]
            .iter()
            .zip(&c.fit.values()[nb..])
            .map(|(p, v)| format!("{} = {:.3e}", short(&p.key), v))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {:.1} |",
            c.name,
            extra.join(", "),
            c.fit.chi2(),
            d.base.aic - c.aic,
            d.base.bic - c.bic,
            c.stats.rms_percent,
            c.stats.max_percent,
            c.stats.runs_z,
            c.stats.lag1,
            if c.stats.structured() { "yes" } else { "no" },
            c.fit.evaluations,
            c.fit.seconds
        );
    }
}

/// A section and a figure per candidate; returns every curve, data first, for the
/// figure of all fits.
fn candidate_sections(
    s: &mut String,
    d: &Diagnosis,
    out: &Path,
) -> Result<Vec<LineSeries>, JobError> {
    let obj = &d.objective;
    let mut overlay = vec![LineSeries::new(
        "data",
        obj.data
            .times_min()
            .into_iter()
            .zip(obj.data.values.iter().map(|v| 100.0 * v))
            .collect(),
        SeriesStyle::PointsWithErrorBars(obj.sigma.iter().map(|s| 100.0 * s).collect()),
    )];
    overlay.push(LineSeries::new(
        "base",
        curve(obj, &d.base),
        SeriesStyle::Line,
    ));
    for c in &d.candidates {
        let file = format!("fit_{}", c.name);
        write_fit_figure(obj, c, &out.join(&file), &format!("base + {}", c.name))?;
        let desc = d
            .options
            .candidates
            .iter()
            .find(|k| k.name == c.name)
            .map_or("", |k| k.description.as_str());
        let _ = writeln!(
            s,
            "### {}\n\n{desc}.\n\n![{}]({file}.png)\n",
            c.name, c.name
        );
        let _ = writeln!(s, "{}\n", one_line(c));
        overlay.push(LineSeries::new(
            c.name.clone(),
            curve(obj, c),
            SeriesStyle::DashedLine,
        ));
    }
    Ok(overlay)
}

/// The chosen candidate's fit, and its errors beside the base model's.
fn chosen_section(s: &mut String, d: &Diagnosis, config: &Config) {
    let obj = &d.objective;
    if let Some(c) = d.chosen() {
        let _ = writeln!(s, "## Chosen: {}\n", c.name);
        fit_section(s, obj, c, config);
        let _ = writeln!(
            s,
            "| error | base | base + {} |\n|---|---|---|\n| RMS [%] | {:.2} | {:.2} |\n| max [%] | {:.2} | {:.2} |",
            c.name, d.base.stats.rms_percent, c.stats.rms_percent, d.base.stats.max_percent, c.stats.max_percent
        );
        for (a, b) in d.base.stats.phases.iter().zip(&c.stats.phases) {
            if a.frames == 0 {
                let _ = writeln!(s, "| {} RMS [%] | no frames | no frames |", a.name);
                continue;
            }
            let _ = writeln!(
                s,
                "| {} RMS [%] | {:.2} | {:.2} |",
                a.name, a.rms_percent, b.rms_percent
            );
        }
    }
}
