//! A scenario's `[[on]]` tables: values set when a Boolean output first becomes true, the
//! run going on from there. This is how a scenario throws what a sweep's or a search's
//! branched throw does: the base run held at the load-up with the scenario's own request,
//! and the throw's request set when the arm is there (`skipsim optimize`'s `best.toml`).
//!
//! ```toml
//! [[on]]
//! when = "planner.loaded"                       # a Boolean output that can change
//! set = { "planner.hold_at_load_up" = false, "planner.release.speed" = 3.6 }
//! stop_after = 10.0                             # optional: the run ends 10 s later
//! ```

use serde::Deserialize;

use crate::error::Error;
use cosim::master::{self, End, Record, Settings, Watch};
use cosim::ssp::Value;
use cosim::system::{System, VarRef, VarType};

/// One `[[on]]` table as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnSpec {
    /// The Boolean output (`component.variable`) whose first true value, after an accepted
    /// step, sets the values.
    pub when: String,
    /// The values set then, `"component.variable" = value` (a shared quantity without a
    /// component, as in `[parameters]`): tunable parameters and inputs.
    #[serde(default)]
    pub set: toml::Table,
    /// The run ends this long (s) after the condition, if that is before its stop time.
    pub stop_after: Option<f64>,
}

/// The longest `stop_after` (s): a year of simulated time, far beyond any run's size limit.
const MAX_STOP_AFTER_S: f64 = 3.2e7;

/// A checked `[[on]]` table.
#[derive(Debug, Clone)]
pub struct On {
    /// `[[on]] K (when = "...")`, for messages.
    pub label: String,
    pub when: VarRef,
    pub set: Vec<(String, Value)>,
    pub stop_after: Option<f64>,
}

/// A Boolean that can change during a run, for `field` (`end_when`, `[[on]] 1 when`).
pub(super) fn condition(sys: &System, path: &str, field: &str) -> Result<VarRef, Error> {
    let v = sys
        .variable_path(path)
        .map_err(|e| Error::scenario(format!("{field}: {e}")))?;
    if v.ty != VarType::Boolean {
        return Err(Error::scenario(format!(
            "{field} `{path}` is {:?}: expected a Boolean (it acts when it becomes true)",
            v.ty
        )));
    }
    super::can_change(sys, &v, field)?;
    Ok(v)
}

/// The scenario's `[[on]]` tables, each name, kind and time checked against the system: the
/// condition a Boolean that can change, every value a tunable parameter's or an input's (a
/// fixed parameter shapes initialisation and cannot change after it), `stop_after` a
/// positive time.
pub fn checked(specs: &[OnSpec], sys: &System) -> Result<Vec<On>, Error> {
    specs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let label = format!("[[on]] {} (when = \"{}\")", i + 1, s.when);
            let when = condition(sys, &s.when, &format!("[[on]] {} when", i + 1))?;
            let mut set = Vec::new();
            for (name, v) in &s.set {
                let value = super::toml_value(name, v)
                    .map_err(|e| Error::scenario(format!("{label} set: {e}")))?;
                settable(sys, name).map_err(|e| Error::scenario(format!("{label} set: {e}")))?;
                set.push((name.clone(), value));
            }
            if let Some(t) = s.stop_after
                && !(t.is_finite() && t > 0.0 && t <= MAX_STOP_AFTER_S)
            {
                return Err(Error::scenario(format!(
                    "{label} stop_after = {t:?}: expected a time in seconds above 0 and at \
                     most {MAX_STOP_AFTER_S:e}"
                )));
            }
            Ok(On {
                label,
                when,
                set,
                stop_after: s.stop_after,
            })
        })
        .collect()
}

/// Refuses a name that no component has, or whose variable cannot change during a run.
fn settable(sys: &System, name: &str) -> Result<(), String> {
    for var in sys.holders(name).map_err(|e| e.to_string())? {
        let c = &sys.components[var.component];
        let local = &var.name[c.name.len() + 1..];
        let Some(d) = c.description().variable(local) else {
            continue;
        };
        match (d.causality(), d.variability()) {
            ("input", _) | ("parameter", "tunable") => {}
            ("parameter", variability) => {
                return Err(format!(
                    "`{}` is a {variability} parameter, which cannot change after \
                     initialisation: set it in [parameters]",
                    var.name
                ));
            }
            (causality, _) => {
                return Err(format!(
                    "`{}` is {} {causality}: expected a tunable parameter or an input",
                    var.name,
                    cosim::system::article(causality)
                ));
            }
        }
    }
    Ok(())
}

/// Tries every table's values on the initialised system and puts it back as it was, so that
/// a value the FMUs refuse (its range, its type) is an error before the run rather than when
/// the condition comes. Needs every component to save its state (fmi2GetFMUstate); without
/// that the values are checked when they are set.
pub fn try_values(sys: &System, ons: &[On]) -> Result<(), Error> {
    if ons.iter().all(|o| o.set.is_empty()) || sys.components.iter().any(|c| !c.can_get_set_state) {
        return Ok(());
    }
    let saved = sys
        .components
        .iter()
        .map(|c| {
            c.instance
                .get_state()
                .map_err(|e| Error::from(e).context(&c.name))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let tried = ons.iter().try_for_each(|o| {
        sys.apply(&o.set)
            .map_err(|e| Error::scenario(format!("{} set: {e}", o.label)))
    });
    for (c, s) in sys.components.iter().zip(&saved) {
        c.instance
            .set_state(s)
            .map_err(|e| Error::from(e).context(&c.name))?;
    }
    tried
}

/// Runs an initialised system as [`master::run_watched`] does, setting each table's values
/// the first time its condition holds after an accepted step and going on from there, the
/// record one run's. `settings.end_when` are the scenario's own end conditions; the
/// settings the run ended with (a `stop_after` lowers the stop time) are returned beside the
/// record. A value refused when it is set ends the run as a failure at that time.
pub fn run(
    sys: &System,
    mut settings: Settings,
    ons: &[On],
    mut watch: impl Watch,
) -> (Settings, Record) {
    let own_end = settings.end_when.clone();
    let start = settings.start;
    let mut pending: Vec<&On> = ons.iter().collect();
    let with_pending = |s: &mut Settings, pending: &[&On]| {
        s.end_when = own_end.clone();
        s.end_when.extend(pending.iter().map(|o| o.when.clone()));
    };
    with_pending(&mut settings, &pending);
    let mut rec = master::run_watched(sys, &settings, ByRef(&mut watch));
    'run: while let End::Condition(_) = &rec.end {
        // which conditions hold now: a scenario's own end condition ends the run
        let holds = |v: &VarRef| sys.get_f64(v).map(|x| x > 0.5);
        match own_end.iter().map(holds).collect::<Result<Vec<_>, _>>() {
            Ok(own) if own.iter().any(|&b| b) => break,
            Ok(_) => {}
            Err(e) => {
                rec.end = failed(
                    sys,
                    rec.end_time,
                    format!("reading the end conditions: {e}"),
                );
                break;
            }
        }
        let t = rec.end_time;
        let mut fired = Vec::new();
        for (k, o) in pending.iter().enumerate() {
            match holds(&o.when) {
                Ok(true) => fired.push(k),
                Ok(false) => {}
                Err(e) => {
                    rec.end = failed(sys, t, format!("{}: {e}", o.label));
                    break 'run;
                }
            }
        }
        if fired.is_empty() {
            break;
        }
        for &k in &fired {
            let o = pending[k];
            if let Err(e) = sys.apply(&o.set) {
                rec.end = failed(sys, t, format!("{} set: {e}", o.label));
                break 'run;
            }
            if let Some(d) = o.stop_after {
                settings.stop = settings.stop.min(t + d);
            }
        }
        let mut k = 0;
        pending.retain(|_| {
            k += 1;
            !fired.contains(&(k - 1))
        });
        if t >= settings.stop {
            rec.end = End::StopTime;
            break;
        }
        with_pending(&mut settings, &pending);
        settings.start = t;
        rec = master::run_on(sys, &settings, rec, ByRef(&mut watch));
    }
    settings.start = start;
    settings.end_when = own_end;
    (settings, rec)
}

/// A caller's [`Watch`] lent to each part of the run.
struct ByRef<'a, W>(&'a mut W);

impl<W: Watch> Watch for ByRef<'_, W> {
    fn accepted(&mut self, t: f64, rec: &Record) -> std::ops::ControlFlow<()> {
        self.0.accepted(t, rec)
    }
}

fn failed(sys: &System, time: f64, message: String) -> End {
    End::Failed(master::StepFailure {
        time,
        component: sys.name.clone(),
        message,
    })
}
