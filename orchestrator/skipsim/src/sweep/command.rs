//! `skipsim sweep` as the program and the Python module run it, by the same code: the sweep
//! loaded and checked, its folder claimed, the journal of an unfinished run resumed, the
//! throws run in parallel, the table, summary and plots written.

use std::sync::atomic::AtomicBool;

use crate::error::Error;

use super::{Journal, SweepArgs};

/// How far a sweep is: throws done now and failed, of `total` to do now.
#[derive(Debug, Clone, Copy)]
pub struct CommandProgress {
    pub done: usize,
    pub failed: usize,
    pub total: usize,
}

/// What a finished sweep says (the program prints these lines) and where its table is.
pub struct Done {
    pub lines: Vec<String>,
    pub table: std::path::PathBuf,
}

/// Runs the sweep of `args`. `say` gets the lines a person watching wants before and while
/// it runs (what is run, a resumed journal); `progress` is called after every throw. Stops
/// taking throws once `stop` is set: the error is then [`crate::Kind::Interrupted`], and
/// the finished throws are in the journal, which a rerun resumes.
pub fn command(
    args: &SweepArgs,
    stop: &AtomicBool,
    progress: impl Fn(CommandProgress) + Sync,
    say: impl Fn(&str),
) -> Result<Done, Error> {
    let shard = match &args.shard {
        Some(s) => super::parse_shard(s)?,
        None => (1, 1),
    };
    let sw = super::Sweep::load(&args.file, args.samples)?;
    let jobs = super::workers(args.jobs)?;
    if let Some(&k) = args.replay.iter().find(|&&k| k >= sw.points.len()) {
        let n = sw.points.len();
        return Err(Error::scenario(format!(
            "--replay {k}: the design has {n} point{} (indices 0 to {})",
            if n == 1 { "" } else { "s" },
            n - 1
        )));
    }
    let _folder = crate::output::Folder::claim(&args.out, "skipsim sweep")?;
    // the journal: finished throws of an unfinished run into this folder are kept
    let fingerprint = super::Fingerprint::of(&sw, shard)?;
    let done = if args.fresh {
        Vec::new()
    } else {
        Journal::done(&args.out, &fingerprint)?
    };
    let journal = Journal::open(&args.out, &super::header(&sw), &fingerprint, &done)?;
    let total = (0..sw.points.len())
        .filter(|k| k % shard.1 == shard.0 - 1)
        .count()
        - done.len();
    let branching = match &sw.no_branch {
        None => "every throw branches from the state saved at the branch point".to_string(),
        Some(why) => format!("no branching: {why}"),
    };
    say(&format!(
        "sweep {}: {} points ({:?} design), shard {}/{}: {total} throws on {jobs} workers; {branching}",
        args.file.display(),
        sw.points.len(),
        sw.spec.design,
        shard.0,
        shard.1
    ));
    if !done.is_empty() {
        say(&format!(
            "resuming the unfinished run in {}: {} throws done, {total} to go",
            args.out.display(),
            done.len()
        ));
    }
    let out = super::execute_with(&sw, shard, jobs, &done, Some(&journal), stop, |p| {
        progress(CommandProgress {
            done: p.done,
            failed: p.failed,
            total,
        })
    })?;
    if out.interrupted {
        return Err(Error::interrupted(format!(
            "interrupted: {} throws done ({} of them now); they are kept in {}: run the same \
             command again to resume",
            out.table.rows.len(),
            out.throws,
            args.out.join(super::JOURNAL_CSV).display()
        )));
    }
    let run = super::SweepRun::of(&args.file, &sw, shard, &out, &fingerprint);
    let per_throw = run.wall_per_throw_s;
    let summary = super::Summary::of(&out.table, super::Made::Sweep(run));
    let files = super::write(&args.out, &out.table, &summary, args.format)?;
    drop(journal);
    Journal::finish(&args.out);
    let mut lines = vec![format!(
        "skipsim: {} throws in {:.1} s wall on {} workers: {:.3} s per throw{}; {} ok, {} without a throw, {} failed; results in {} ({} plots)",
        out.throws,
        out.wall_s,
        out.workers,
        per_throw,
        out.branch.as_ref().map_or(String::new(), |b| format!(
            " (branched at t = {:.3} s after a {:.1} s base run)",
            b.time, b.wall_s
        )),
        summary.ok,
        summary.no_throw,
        summary.failed,
        args.out.display(),
        files.len()
    )];
    for &k in &args.replay {
        let page = super::replay_point(&sw, k, &args.out.join(format!("replay-{k}")))?;
        lines.push(format!("  3-D replay of point {k}: {}", page.display()));
    }
    if let Some(b) = summary.best.as_ref().and_then(|b| b.as_object()) {
        let parts: Vec<String> = b
            .iter()
            .filter(|(k, _)| {
                sw.names.contains(k)
                    || ["skips", "distance_m", "release_achieved_mps"].contains(&k.as_str())
            })
            .map(|(k, v)| format!("{k} = {}", v.as_str().unwrap_or("")))
            .collect();
        lines.push(format!("  most skips: {}", parts.join(", ")));
    }
    Ok(Done {
        lines,
        table: args.out.join("sweep.csv"),
    })
}
