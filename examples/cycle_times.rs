//! The MPC's cycle-time histogram with the machine's noise taken out: the same deterministic
//! closed-loop run `R` times (identical inputs, so identical work), per cycle the fastest of the
//! `R` step times, then p50 / p90 / p99 / max over the cycles. A single run's histogram
//! (`simulate --json`) also counts the preemptions of a shared machine.
//!
//! Usage: `cargo run --release --example cycle_times -- R TASK...`.

use pathvel::setup::Scenario;
use pathvel::task::{ControllerKind, Task};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(reps), true) = (args.get(1).and_then(|s| s.parse::<usize>().ok()), args.len() > 2) else {
        eprintln!("usage: cycle_times R TASK...");
        std::process::exit(2);
    };
    for file in &args[2..] {
        let task = match Task::from_file(file) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("{file}: {e}");
                std::process::exit(1);
            }
        };
        let mut best: Vec<f64> = Vec::new();
        let mut duration = 0.0;
        for _ in 0..reps.max(1) {
            let mut sc = Scenario::new(task.clone(), ControllerKind::Mpc, None).expect("scenario");
            let log = sc.run(None);
            if best.is_empty() {
                best = log.solve_us.clone();
            } else {
                best.iter_mut().zip(&log.solve_us).for_each(|(b, x)| *b = b.min(*x));
            }
            duration = log.finish_time.unwrap_or(f64::NAN);
        }
        let mut v = best;
        v.sort_by(f64::total_cmp);
        let p = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        println!(
            "{:24} cycles {:5} duration {duration:.3} s  p50 {:6.1}  p90 {:6.1}  p99 {:6.1}  max {:6.1} µs",
            file.rsplit('/').next().unwrap_or(file),
            v.len(),
            p(0.5),
            p(0.9),
            p(0.99),
            v[v.len() - 1]
        );
    }
}
