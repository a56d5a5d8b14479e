//! The default simulation: two Pandas lift a 2 kg box by 0.2 m while turning it 30° in 2 s,
//! then hold it, squeezing with 20 N — Unseren's decoupled position / internal-force control
//! of the closed chain, integrated with RK4 at 1 kHz.
//!
//!     cargo run --release --example lift [-- DURATION_SECONDS]

use chaindyn::sim::Record;
use chaindyn::Vec6;
use std::time::Instant;

fn main() {
    let duration: f64 = match std::env::args().nth(1).map(|s| s.parse::<f64>()) {
        None => 4.0,
        Some(Ok(d)) if d > 0.0 && d.is_finite() => d,
        Some(_) => {
            eprintln!("error: the duration must be a positive number of seconds");
            std::process::exit(2);
        }
    };
    let run = || -> Result<(), Box<dyn std::error::Error>> {
        // The command line's default scenario, every step recorded for the summary below.
        let mut task = chaindyn::tasks::two_panda_lift_task()?;
        task.options.record_every = 1;
        let mut sim = task.simulation()?;
        let wall = Instant::now();
        let outcome = sim.run(duration);
        let wall = wall.elapsed().as_secs_f64();
        summarize(sim.record(), wall);
        outcome?;
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn summarize(rec: &Record, wall: f64) {
    let k = rec.len() - 1;
    let row = |ch: &[f64], k: usize| Vec6::from_column_slice(Record::row6(ch, k));
    let e = row(&rec.pose_error, k);
    let eps_err = (row(&rec.eps, k) - row(&rec.eps_ref, k)).norm();
    let closure = (0..rec.len()).map(|k| row(&rec.closure_error, k).norm()).fold(0.0, f64::max);
    let z0 = rec.object_pose[11];
    let z1 = rec.object_pose[16 * k + 11];
    println!("two Pandas lift and turn a 2 kg box, squeezing 20 N (RK4, 1 kHz)");
    println!("  simulated {:.3} s in {:.3} s of wall time: {:.0}× real time", rec.t[k] + 1e-3, wall, (rec.t[k] + 1e-3) / wall);
    println!("  box rose {:.4} m; final pose error {:.2e} m, {:.2e} deg", z1 - z0, e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm().to_degrees());
    println!("  squeeze {:.4} N (error {:.2e} N); max closure error {:.1e}", row(&rec.eps, k).norm(), eps_err, closure);
    println!("  saturated steps: {}", rec.saturated.iter().filter(|&&s| s > 0).count());
}
