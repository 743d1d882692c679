//! Draws every step of a run inside a time window, to see what a failing step inherits.
//!
//! `cargo run --release --example trace_run -- T_FROM T_TO OUT_PREFIX [key=value]...`
//! writes OUT_PREFIX_<time>.png for each step with T_FROM <= t <= T_TO (time after
//! ablation) and prints one line per step: time, A/A(t_ab), N_remodel, iterations,
//! max |A - A0|/A0 and the cell where it occurs.

use epimech::config::Config;
use epimech::model::Tissue;
use epimech::output::{draw_tissue, StepRecord};
use epimech::protocol::{self, Observer};
use std::sync::atomic::AtomicBool;

struct Trace {
    from: f64,
    to: f64,
    prefix: String,
}

impl Observer for Trace {
    fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
        if r.time_s < self.from || r.time_s > self.to {
            return Ok(());
        }
        println!(
            "t = {:9.3}  A/A_ab = {:.4}  N = {:3}  it = {:3}  max dA = {:.3}",
            r.time_s, r.wound_area_rel, r.n_remodel, r.newton_iterations, r.max_area_change
        );
        let name = format!("{}_{:08.2}", self.prefix, r.time_s);
        draw_tissue(&t.snapshot(r.time_s, &r.phase), &name, &name).map_err(|e| e.to_string())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let from: f64 = args[0].parse()?;
    let to: f64 = args[1].parse()?;
    let mut c = Config::default();
    c.output.data_file = None;
    for kv in &args[3..] {
        c = c.with_assignment(kv)?;
    }
    let mut trace = Trace {
        from,
        to,
        prefix: args[2].clone(),
    };
    let s = protocol::run(&c, &mut trace, &AtomicBool::new(false))?;
    println!("{}", s.stop_reason);
    Ok(())
}
