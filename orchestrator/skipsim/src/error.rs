//! The application's error: a message (the one the `skipsim` program prints) and its
//! [`Kind`], what went wrong in the terms a caller acts on: fix the input, fix or replace an
//! FMU, look at the run, free the disk, or resume. The Python module raises one exception
//! class per kind; the program chooses its exit code by it.
//!
//! The library's errors ([`SystemError`], [`SspError`], [`ImportError`], [`WriteError`]) come
//! in through `?` with their kind decided once, here. Parsing helpers that return a message
//! name the kind where their stage is known (`.map_err(Error::scenario)` where a scenario is
//! read, [`Error::output`] where a file is written): the kind belongs to where the failure
//! happened, not to the text.

use cosim::record::WriteError;
use cosim::ssp::SspError;
use cosim::system::SystemError;
use fmi2::import::ImportError;

/// What kind of failure an [`Error`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// What the user gave is wrong: a scenario, sweep or optimize file, an SSP system, a
    /// parameter's value, a command-line value. Nothing was run.
    Scenario,
    /// An FMU cannot be opened, loaded or instantiated, or refused a call or did not return.
    Fmu,
    /// The simulation itself failed (a step refused, a base run that did not get to its
    /// branch point, a throw the planner could not make where one was required).
    Run,
    /// A file could not be read or written (an output folder in use, a full disk, a
    /// journal that is not one).
    Output,
    /// Stopped by Ctrl-C or a termination signal; what was done is kept.
    Interrupted,
}

/// A failure of the application: its kind and the message the program prints.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct Error {
    pub kind: Kind,
    pub message: String,
}

impl Error {
    pub fn new(kind: Kind, message: impl std::fmt::Display) -> Error {
        Error {
            kind,
            message: message.to_string(),
        }
    }
    /// What the user gave is wrong.
    pub fn scenario(message: impl std::fmt::Display) -> Error {
        Error::new(Kind::Scenario, message)
    }
    /// The simulation failed.
    pub fn run(message: impl std::fmt::Display) -> Error {
        Error::new(Kind::Run, message)
    }
    /// A file could not be read or written.
    pub fn output(message: impl std::fmt::Display) -> Error {
        Error::new(Kind::Output, message)
    }
    /// Stopped by the user; what was done is kept.
    pub fn interrupted(message: impl std::fmt::Display) -> Error {
        Error::new(Kind::Interrupted, message)
    }
    /// A failure while a system takes the values it was given (its parameters, the start
    /// values), then initialises: an FMU that refuses a value (`fmi2SetReal`) or refuses to
    /// initialise with it (`fmi2ExitInitializationMode`, where a model checks its parameters
    /// together, and logs why) says the values are wrong, so the kind is [`Kind::Scenario`];
    /// an FMU that times out or cannot be called stays [`Kind::Fmu`].
    pub fn refused_values(e: SystemError) -> Error {
        let refused = matches!(
            &e,
            SystemError::Fmu {
                source: ImportError::Call { function, .. },
                ..
            } if function.starts_with("fmi2Set") || function.ends_with("InitializationMode")
        );
        let mut out = Error::from(e);
        if refused {
            out.kind = Kind::Scenario;
        }
        out
    }
    /// The same error with `context` (a file, a field) before its message.
    pub fn context(self, context: impl std::fmt::Display) -> Error {
        Error {
            kind: self.kind,
            message: format!("{context}: {}", self.message),
        }
    }
}

/// The result of the application's functions.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The kind of an FMU's failure: a value refused before the FMU was called is the value's
/// fault; anything else the FMU's.
fn import_kind(e: &ImportError) -> Kind {
    match e {
        ImportError::Argument { .. } => Kind::Scenario,
        _ => Kind::Fmu,
    }
}

impl From<ImportError> for Error {
    fn from(e: ImportError) -> Error {
        Error::new(import_kind(&e), e)
    }
}

impl From<SystemError> for Error {
    fn from(e: SystemError) -> Error {
        let kind = match &e {
            SystemError::Fmu { source, .. } => import_kind(source),
            // the system's description, a name or a value the user gave
            SystemError::Spec(_)
            | SystemError::UnknownComponent { .. }
            | SystemError::UnknownVariable { .. }
            | SystemError::NotHeld { .. }
            | SystemError::NotAPath(_)
            | SystemError::NotAnEnumeration(_)
            | SystemError::UnknownItem { .. }
            | SystemError::Value(_)
            | SystemError::Disagrees { .. } => Kind::Scenario,
        };
        Error::new(kind, e)
    }
}

impl From<SspError> for Error {
    fn from(e: SspError) -> Error {
        Error::scenario(e)
    }
}

impl From<WriteError> for Error {
    fn from(e: WriteError) -> Error {
        Error::output(e)
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Error {
        Error::output(e)
    }
}

impl From<csv::Error> for Error {
    fn from(e: csv::Error) -> Error {
        Error::output(e)
    }
}

impl From<serde_json::Error> for Error {
    fn from(e: serde_json::Error) -> Error {
        Error::output(e)
    }
}

impl From<toml::ser::Error> for Error {
    fn from(e: toml::ser::Error) -> Error {
        Error::output(e)
    }
}

impl<W> From<csv::IntoInnerError<W>> for Error {
    fn from(e: csv::IntoInnerError<W>) -> Error {
        Error::output(e.error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_errors_keep_their_kind() {
        let unknown = SystemError::UnknownVariable {
            component: "water".into(),
            model: "water".into(),
            variable: "nope".into(),
        };
        let e = Error::from(unknown);
        assert_eq!(e.kind, Kind::Scenario);
        assert_eq!(
            e.message,
            "component `water` (water) has no variable `nope`"
        );
        let refused = SystemError::Fmu {
            component: "arm".into(),
            source: ImportError::Call {
                instance: "arm".into(),
                function: "fmi2DoStep",
                status: "fmi2Error",
                log: vec![],
            },
        };
        assert_eq!(Error::from(refused).kind, Kind::Fmu);
        let e = Error::scenario("x must be positive").context("a.toml");
        assert_eq!(
            (e.kind, e.to_string().as_str()),
            (Kind::Scenario, "a.toml: x must be positive")
        );
    }
}
