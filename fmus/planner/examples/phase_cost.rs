//! Where a pick and throw spends its time, phase by phase: the planner driving the arm's
//! physics directly (no FMI, no master), the wall time per 1 ms control period of the
//! machine's tick and of the world's physics step, and the contact pairs the world has.
//!
//! `cargo run --release -p planner --example phase_cost -- [iiwa7|iiwa14] [speed m/s]`

#[path = "../tests/common/drive.rs"]
mod drive;

use models::ArmModel;
use planner::machine::Phase;

fn main() {
    let mut args = std::env::args().skip(1);
    let model = match args.next().as_deref() {
        None | Some("iiwa7") => ArmModel::Iiwa7,
        Some("iiwa14") => ArmModel::Iiwa14,
        Some(other) => {
            eprintln!("phase_cost: unknown arm `{other}` (iiwa7 or iiwa14)");
            std::process::exit(2);
        }
    };
    let speed: f64 = match args.next().map(|s| s.parse()) {
        None => 4.0,
        Some(Ok(v)) => v,
        Some(Err(e)) => {
            eprintln!("phase_cost: speed: {e}");
            std::process::exit(2);
        }
    };
    // per phase, in the machine's order: periods, arm wall, planner wall, contact pairs
    let mut rows: Vec<(Phase, usize, f64, f64, usize)> = vec![];
    let m = drive::pick_and_throw(model, speed, |tick| {
        let phase = tick.machine.phase();
        if rows.last().is_none_or(|r| r.0 != phase) {
            rows.push((phase, 0, 0.0, 0.0, 0));
        }
        let r = rows.last_mut().expect("a row");
        r.1 += 1;
        r.2 += tick.arm_s;
        r.3 += tick.planner_s;
        r.4 += tick.world.contacts().len();
    });
    if let Some(f) = &m.failure {
        eprintln!("phase_cost: the pick and throw failed: {f}");
        std::process::exit(1);
    }
    println!("{model:?} at {speed} m/s, 1 ms control periods and physics steps");
    println!("phase        periods   arm us   planner us   contact pairs");
    let (mut n, mut arm, mut planner) = (0, 0.0, 0.0);
    for (phase, k, a, p, c) in &rows {
        let kf = *k as f64;
        println!(
            "{:<12} {k:>7} {:>8.1} {:>12.1} {:>15.1}",
            phase.name(),
            a / kf * 1e6,
            p / kf * 1e6,
            *c as f64 / kf
        );
        n += k;
        arm += a;
        planner += p;
    }
    println!(
        "whole run    {n:>7} {:>8.1} {:>12.1}   ({:.2} s arm, {:.2} s planner)",
        arm / n as f64 * 1e6,
        planner / n as f64 * 1e6,
        arm,
        planner
    );
}
