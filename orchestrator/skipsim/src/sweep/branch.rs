//! Branching: the base scenario run once to the `[branch] when` output, every component's
//! state saved there, and each throw restored from it.

use crate::error::Error;
use cosim::master::{self, End, Settings};

use super::{Sweep, Worker};

/// The base run up to the branch point: the time and every component's serialised state.
pub struct BranchPoint {
    pub time: f64,
    pub states: Vec<Vec<u8>>,
    pub wall_s: f64,
}

/// The base run: `w` from the start, held at the load-up (`hold`), until the branch
/// condition holds, with `settings` as to what it records.
pub(super) fn run_to_branch(
    sweep: &Sweep,
    w: &mut Worker,
    mut settings: Settings,
) -> Result<master::Record, Error> {
    let b = sweep.spec.branch.as_ref().expect("branch");
    w.initialise(&sweep.job, &sweep.hold)?;
    settings.end_when = vec![w.sys.variable_path(&b.when)?];
    let rec = master::run(&w.sys, &settings, |_| {});
    match &rec.end {
        End::Condition(_) => Ok(rec),
        End::StopTime => Err(Error::run(format!(
            "the base run reached its stop time {} s without `{}` becoming true",
            settings.stop, b.when
        ))),
        End::Failed(f) => Err(Error::run(format!(
            "the base run failed before the branch point: {f}"
        ))),
        End::Interrupted => Err(Error::interrupted("the base run was interrupted")),
    }
}

pub(super) fn branch_point(sweep: &Sweep) -> Result<BranchPoint, Error> {
    let mut w = Worker::new(sweep)?;
    let mut settings = w.settings.clone();
    settings.record = Vec::new();
    let rec = run_to_branch(sweep, &mut w, settings)?;
    let mut states = Vec::new();
    for c in &w.sys.components {
        let s = c
            .instance
            .get_state()
            .map_err(|e| Error::from(e).context(&c.name))?;
        states.push(
            c.instance
                .serialize_state(&s)
                .map_err(|e| Error::from(e).context(&c.name))?,
        );
    }
    Ok(BranchPoint {
        time: rec.end_time,
        states,
        wall_s: rec.wall_s,
    })
}
