//! The pictures of a finished run: the four Fig 6-style snapshots on the run's tension
//! scale, A(t) over the area `protocol.normalisation` names with the measured curve, and
//! W_E(t).

use super::picture_shots::PICTURES;
use super::run::{Kept, RunOutputs};
use crate::config::Config;
use crate::data::Series;
use crate::output::{draw_tissue_scaled, plot_lines, LineSeries, SeriesStyle, StepRecord};

/// Pictures of a finished run: Fig 6-style snapshots (`kept`'s, on the run's tension
/// scale), A(t) over the area `protocol.normalisation` names with the measured curve,
/// and W_E(t). Returns warnings (e.g. a
/// missing data file), never fails the run.
pub fn write_pictures(out: &RunOutputs, kept: &Kept, config: &Config) -> Vec<String> {
    let mut warnings = Vec::new();
    let warn = |w: &mut Vec<String>, r: Result<(), crate::output::OutputError>| {
        if let Err(e) = r {
            w.push(e.to_string());
        }
    };
    let d = &out.dir;
    let scale = kept.tension_scale();
    for ((name, what), snap) in PICTURES.iter().zip(&kept.shots) {
        if let Some(s) = snap {
            warn(
                &mut warnings,
                draw_tissue_scaled(s, d.join(name), what, scale),
            );
        }
    }
    let post: Vec<&StepRecord> = out
        .records
        .iter()
        .filter(|r| r.phase != "precondition")
        .collect();
    let (area, measured) = wound_area_curves(&post, config);
    warnings.extend(measured.err());
    warn(
        &mut warnings,
        plot_lines(
            d.join("wound_area"),
            "Wound area",
            "time after ablation (min)",
            &wound_area_axis(config),
            &area,
        ),
    );
    let energy = vec![LineSeries::new(
        "W_E",
        post.iter()
            .map(|r| (r.time_s / 60.0, r.energy_elastic))
            .collect(),
        SeriesStyle::Line,
    )];
    warn(
        &mut warnings,
        plot_lines(
            d.join("energy"),
            "Elastic energy",
            "time after ablation (min)",
            "W_E",
            &energy,
        ),
    );
    warnings
}

/// The wound-area axis of a run's pictures: A over the area `protocol.normalisation`
/// names, in %.
pub fn wound_area_axis(config: &Config) -> String {
    format!("A / {} (%)", config.protocol.normalisation.symbol())
}

/// The model's A(t) after ablation over the area `protocol.normalisation` names, in %, and the measured series of
/// `output.data_file` when there is one; the error says why the measured curve is not
/// drawn.
fn wound_area_curves(
    post: &[&StepRecord],
    config: &Config,
) -> (Vec<LineSeries>, Result<(), String>) {
    let mut series = vec![LineSeries::new(
        "model",
        post.iter()
            .map(|r| (r.time_s / 60.0, 100.0 * r.wound_area_rel))
            .collect(),
        SeriesStyle::Line,
    )];
    let Some(setting) = &config.output.data_file else {
        return (series, Ok(()));
    };
    match Series::from_setting(setting) {
        Ok(s) => {
            let pts = s
                .times_s
                .iter()
                .zip(&s.values)
                .map(|(t, v)| (t / 60.0, 100.0 * v))
                .collect();
            series.push(LineSeries::new(
                format!("measured ({})", s.source),
                pts,
                SeriesStyle::Points,
            ));
            (series, Ok(()))
        }
        Err(e) => (series, Err(format!("measured curve not drawn: {e}"))),
    }
}
