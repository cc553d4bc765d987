//! A run as `skipsim run` and the Python module make it, by the same code: a [`Request`]
//! (the file and every option), [`prepare`]d (everything checked and the output folder
//! claimed before any work), then [`Prepared::perform`]ed: the run stepped with its partial
//! results streamed to disk, its plots, its files committed whole.

use std::ops::ControlFlow;
use std::path::PathBuf;

use crate::error::Error;
use crate::output::Folder;

use super::{Format, Job, Outcome, RunArgs};

/// The longest `--step-timeout` (s): a week.
pub const MAX_STEP_TIMEOUT_S: f64 = 7.0 * 24.0 * 3600.0;

/// What to run and how.
#[derive(Debug, Clone, Default)]
pub struct Request {
    /// An FMU, an SSP, or a scenario (`None`: the default scenario).
    pub file: Option<PathBuf>,
    /// `component.variable=value` overrides.
    pub sets: Vec<String>,
    pub stop_time: Option<f64>,
    pub step: Option<f64>,
    /// The variables to record (empty: the scenario's outputs, or every connected output).
    pub outputs: Vec<String>,
    /// The results folder (`None`: nothing is written; the outcome is only returned).
    pub out: Option<PathBuf>,
    /// Record the sampled track and write the 3-D replay.
    pub replay: bool,
    pub timing: bool,
    pub no_events: bool,
    pub fmu_log: bool,
    /// Seconds after which an fmi2DoStep that has not returned is abandoned.
    pub step_timeout: Option<f64>,
    pub format: Format,
}

impl Request {
    /// The request `skipsim run` makes of its arguments.
    pub fn of_args(a: &RunArgs) -> Request {
        Request {
            file: a.file.clone(),
            sets: a.set.clone(),
            stop_time: a.stop_time,
            step: a.step,
            outputs: a.outputs.clone(),
            out: Some(a.out.clone()),
            replay: !a.no_replay,
            timing: a.timing,
            no_events: a.no_events,
            fmu_log: a.fmu_log,
            step_timeout: a.step_timeout,
            format: a.format,
        }
    }

    /// The file the run reads.
    pub fn file(&self) -> PathBuf {
        self.file.clone().unwrap_or_else(super::default_scenario)
    }
}

/// A request checked and its folder claimed, ready to run.
pub struct Prepared {
    pub job: Job,
    file: PathBuf,
    request: Request,
    folder: Option<Folder>,
}

/// Checks the request before any work: the file (scenario, SSP or FMU, its parameters), the
/// step timeout, and the output folder, which is claimed (locked) for the run.
pub fn prepare(request: &Request) -> Result<Prepared, Error> {
    let file = request.file();
    let mut job = super::job(&file, &request.sets)?;
    job.timing = request.timing;
    job.replay = request.replay;
    job.no_events = request.no_events;
    job.fmu_log = request.fmu_log;
    match request.step_timeout {
        // a week at most: a longer wait for one fmi2DoStep is no timeout
        Some(t) if !(t > 0.0 && t <= MAX_STEP_TIMEOUT_S) => {
            return Err(Error::scenario(format!(
                "--step-timeout {t:?}: expected a number of seconds above 0 and at most \
                 {MAX_STEP_TIMEOUT_S:?} (a week)"
            )));
        }
        Some(t) => job.step_timeout = Some(std::time::Duration::from_secs_f64(t)),
        None => {}
    }
    let folder = match &request.out {
        Some(dir) => {
            let f = Folder::claim(dir, "skipsim run")?;
            Some(if request.format.csv() {
                f
            } else {
                f.without_partial()
            })
        }
        None => None,
    };
    Ok(Prepared {
        job,
        file,
        request: request.clone(),
        folder,
    })
}

/// What a performed run produced.
pub struct Done {
    pub outcome: Outcome,
    /// The results folder, if one was written.
    pub out: Option<PathBuf>,
    /// The 3-D replay page, if written.
    pub replay: Option<PathBuf>,
    /// The plots written (PNG and SVG).
    pub plots: Vec<PathBuf>,
    /// Why the plots were not written, if they were not (the run's files are written all the
    /// same).
    pub plots_skipped: Option<String>,
}

impl Prepared {
    /// The run's stop time as far as it is known before building the system (for a progress
    /// bar): `--stop-time`, the scenario's, the system's default experiment.
    pub fn stop_hint(&self) -> Option<f64> {
        self.request
            .stop_time
            .or(self.job.scenario.as_ref().and_then(|s| s.stop_time))
            .or(self.job.spec.stop_time)
    }

    /// The file the run reads.
    pub fn file(&self) -> &std::path::Path {
        &self.file
    }

    /// Builds, initialises and runs the system, then writes its files (if a folder was
    /// asked for). `tick` is called at every accepted step with the simulated time; it
    /// stops the run by returning `Break` (the results up to then are kept and written, and
    /// the summary says `interrupted`). A build or initialisation failure is an error; a
    /// failure while stepping is in the outcome (its status `failed`), with everything
    /// written.
    pub fn perform(self, tick: impl FnMut(f64) -> ControlFlow<()>) -> Result<Done, Error> {
        let Prepared {
            job,
            file,
            request,
            folder,
        } = self;
        let mut stream = None;
        let mut stream_error = None;
        let watch = Watch {
            job: &job,
            path: folder.as_ref().map(Folder::partial_results),
            stream: &mut stream,
            error: &mut stream_error,
            flushed: std::time::Instant::now(),
            tick,
        };
        let (_sys, outcome) = super::execute(
            &job,
            request.stop_time,
            request.step,
            &request.outputs,
            watch,
        )
        .map_err(|e| e.context(file.display()))?;
        let Some(folder) = folder else {
            return Ok(Done {
                outcome,
                out: None,
                replay: None,
                plots: Vec::new(),
                plots_skipped: None,
            });
        };
        let streamed = match (stream, stream_error) {
            (_, Some(e)) => {
                return Err(Error::output(format!(
                    "results could not be written as the run went: {e}"
                )));
            }
            (Some(s), None) => {
                s.finish(&outcome.record)?;
                true
            }
            (None, None) => false,
        };
        let (plots, plots_skipped) = match super::plots(folder.staging(), &outcome) {
            Ok(files) => (files, None),
            Err(e) => (Vec::new(), Some(e.to_string())),
        };
        let replay = super::write(&folder, &outcome, streamed, request.format)?;
        let out = folder.dir().to_path_buf();
        // the plots were staged: they are in the folder now
        let plots = plots
            .iter()
            .filter_map(|p| p.file_name().map(|n| out.join(n)))
            .collect();
        drop(folder);
        Ok(Done {
            outcome,
            out: Some(out),
            replay,
            plots,
            plots_skipped,
        })
    }
}

/// What a run does at every accepted step: streams the new rows to results.partial.csv every
/// half second (so that a killed run leaves them on disk) and calls the caller's `tick`.
struct Watch<'a, F> {
    job: &'a Job,
    path: Option<PathBuf>,
    stream: &'a mut Option<cosim::record::CsvStream>,
    error: &'a mut Option<cosim::record::WriteError>,
    flushed: std::time::Instant,
    tick: F,
}

impl<F: FnMut(f64) -> ControlFlow<()>> cosim::master::Watch for Watch<'_, F> {
    fn accepted(&mut self, t: f64, rec: &cosim::master::Record) -> ControlFlow<()> {
        if let Some(path) = &self.path {
            if self.stream.is_none() {
                // the names results.csv gives them (a single FMU's own), as the run's record
                // gets them when it ends
                let names = super::own_names(self.job, &rec.names);
                match cosim::record::CsvStream::create(path, &names) {
                    Ok(s) => *self.stream = Some(s),
                    Err(e) => {
                        *self.error = Some(e);
                        return ControlFlow::Break(());
                    }
                }
            }
            if self.flushed.elapsed().as_secs_f64() >= 0.5 {
                self.flushed = std::time::Instant::now();
                if let Some(s) = self.stream.as_mut()
                    && let Err(e) = s.append(rec)
                {
                    *self.error = Some(e);
                    return ControlFlow::Break(());
                }
            }
        }
        (self.tick)(t)
    }
}
