//! Shared by the protocol-level tests: a small disc without files, and a run that keeps
//! the rows after ablation.

use epimech::config::Config;
use epimech::output::StepRecord;
use epimech::protocol::{run, RecordLog, Summary};
use std::sync::atomic::AtomicBool;

/// A disc of `rings` rings with no pictures, VTK or data file.
pub fn config(rings: usize) -> Config {
    let mut c = Config::default();
    c.tissue.rings = rings;
    c.output.pictures = false;
    c.output.vtk = false;
    c.output.data_file = None;
    c
}

/// The parameter set of Fig 6 (e)–(h), (k_D, k_V, ε_w, δ) = (0.2, 2.0, 3.0, 0.2), on `c`:
/// a wound that closes through intercalations. (With Table 1's ε_w = 2.1 and δ = 1 the
/// wound stalls open under the per-length reading of Eq (7); docs/MODEL.md §2a.)
#[allow(dead_code)]
pub fn fig6_efgh(mut c: Config) -> Config {
    c.material.k_d = 0.2;
    c.material.k_v = 2.0;
    c.purse_string.eps_w = 3.0;
    c.remodel.delta = 0.2;
    c
}

/// Runs `c` in memory; returns the summary and the rows after ablation (preconditioning
/// rows keep their own clock and have no A(t_ab) to be normalised by).
#[allow(dead_code)]
pub fn simulate(c: &Config) -> (Summary, Vec<StepRecord>) {
    let mut obs = RecordLog::default();
    let s = run(c, &mut obs, &AtomicBool::new(false)).expect("run");
    let post = obs
        .0
        .into_iter()
        .filter(|r| r.phase != "precondition")
        .collect();
    (s, post)
}

/// max |ΔA/A(t_ab)| between two runs, over the times of `a` that `b` has too.
#[allow(dead_code)]
pub fn worst_difference(a: &[StepRecord], b: &[StepRecord]) -> f64 {
    a.iter()
        .filter_map(|r| {
            let k = b.partition_point(|f| f.time_s < r.time_s - 1e-9);
            b.get(k)
                .filter(|f| (f.time_s - r.time_s).abs() < 1e-9)
                .map(|f| (f.wound_area_rel - r.wound_area_rel).abs())
        })
        .fold(0.0, f64::max)
}

/// max |ΔA/A(t_ab)| between two runs when event times may differ by up to `tol_s`: each
/// point of one run is compared with the other run's curve, linear between its rows,
/// anywhere within `tol_s` of the point's time, both ways (at `tol_s` = 0, the difference
/// to the other curve at the same time). A curve that jumps at topology events differs pointwise
/// by a whole jump when one run takes an event a step before the other; this counts that
/// as a time error of at most `tol_s` instead (docs/MODEL.md §2d, session 13).
#[allow(dead_code)]
pub fn worst_difference_within(a: &[StepRecord], b: &[StepRecord], tol_s: f64) -> f64 {
    let one_way = |a: &[StepRecord], b: &[StepRecord]| {
        a.iter()
            .filter_map(|r| {
                b.windows(2)
                    .filter_map(|w| gap_to_segment(r, &w[0], &w[1], tol_s))
                    .reduce(f64::min)
            })
            .fold(0.0, f64::max)
    };
    one_way(a, b).max(one_way(b, a))
}

/// The least |A − f(s)| of row `r` against the line f from row `p` to row `q`, over the
/// times s of that segment within `tol_s` of `r`'s time; `None` if there are none.
fn gap_to_segment(r: &StepRecord, p: &StepRecord, q: &StepRecord, tol_s: f64) -> Option<f64> {
    let lo = p.time_s.max(r.time_s - tol_s - 1e-9);
    let hi = q.time_s.min(r.time_s + tol_s + 1e-9);
    if lo > hi {
        return None;
    }
    let span = q.time_s - p.time_s;
    let at = |s: f64| {
        let w = if span > 0.0 {
            (s - p.time_s) / span
        } else {
            0.0
        };
        p.wound_area_rel + w * (q.wound_area_rel - p.wound_area_rel)
    };
    let (fa, fb) = (at(lo), at(hi));
    let v = r.wound_area_rel;
    Some(if fa.min(fb) <= v && v <= fa.max(fb) {
        0.0
    } else {
        (v - fa).abs().min((v - fb).abs())
    })
}

/// The rows of `rows` before its first topology change after ablation.
#[allow(dead_code)]
pub fn before_first_event(rows: &[StepRecord]) -> &[StepRecord] {
    let start = rows.first().map_or(0, |r| r.n_remodel);
    let k = rows.partition_point(|r| r.n_remodel == start);
    &rows[..k]
}

/// The tissue of `c` after `steps` steps of 100 s (each followed by remodelling if
/// `remodel`), with the Newton options and linear solver it was stepped with.
#[allow(dead_code)]
pub fn relaxed(
    c: &Config,
    steps: usize,
    remodel: bool,
) -> (
    epimech::model::Tissue,
    epimech::newton::NewtonOptions,
    epimech::linsolve::LinearSolver,
) {
    let mut t = epimech::protocol::build_tissue(c).unwrap();
    let opts = epimech::protocol::newton_options(c);
    let mut linear = epimech::linsolve::LinearSolver::new();
    for k in 0..steps {
        t.step(
            100.0 * k as f64,
            100.0,
            &epimech::stepping::StepOptions::new(opts.clone(), 5),
            &mut linear,
        )
        .unwrap();
        if remodel {
            t.remodel().unwrap();
        }
    }
    (t, opts, linear)
}
