//! The CLI's failure type: every error ends as one line `error: ...` on stderr, with exit
//! code 2 when the input was wrong (scene, arguments, paths) and 1 when something failed while
//! running (I/O, HDF5, a collapse the scene asked to stop on).

use std::fmt;

/// Exit code for bad input.
pub const EXIT_INPUT: i32 = 2;
/// Exit code for a failure at run time.
pub const EXIT_RUNTIME: i32 = 1;
/// Exit code of a run stopped by Ctrl-C (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: i32 = 130;

/// A failure, already worded for the user.
#[derive(Debug)]
pub enum Fail {
    /// The user's input is wrong: fixing the command line or the scene fixes it.
    Input(String),
    /// Something went wrong while working.
    Runtime(String),
}

/// Result alias of the CLI.
pub type CliResult<T> = Result<T, Fail>;

impl Fail {
    /// The process exit code for this failure.
    pub fn code(&self) -> i32 {
        match self {
            Fail::Input(_) => EXIT_INPUT,
            Fail::Runtime(_) => EXIT_RUNTIME,
        }
    }
    /// Prefixes the message with some context (`scene.toml: ...`).
    pub fn context(self, what: impl fmt::Display) -> Fail {
        match self {
            Fail::Input(m) => Fail::Input(format!("{what}: {m}")),
            Fail::Runtime(m) => Fail::Runtime(format!("{what}: {m}")),
        }
    }
}

impl fmt::Display for Fail {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fail::Input(m) | Fail::Runtime(m) => f.write_str(&one_line(m)),
        }
    }
}

impl From<sandstir::Error> for Fail {
    fn from(e: sandstir::Error) -> Self {
        use sandstir::Error as E;
        let msg = e.to_string();
        match e {
            E::Parameter { .. } | E::Inconsistent(_) | E::Scene(_) | E::TimeStep { .. } | E::Field(_) => {
                Fail::Input(msg)
            }
            E::State(_) | E::Collapse { .. } => Fail::Runtime(msg),
        }
    }
}

impl From<sandstir_io::Error> for Fail {
    fn from(e: sandstir_io::Error) -> Self {
        use sandstir_io::Error as E;
        match e {
            E::Input(m) => Fail::Input(m),
            E::Runtime(m) => Fail::Runtime(m),
            E::Engine { context, source } => {
                let f = Fail::from(source);
                if context.is_empty() { f } else { f.context(context) }
            }
        }
    }
}

/// Shorthand for an input failure.
pub fn input(msg: impl Into<String>) -> Fail {
    Fail::Input(msg.into())
}

/// Shorthand for a runtime failure.
pub fn runtime(msg: impl Into<String>) -> Fail {
    Fail::Runtime(msg.into())
}

/// Folds a multi-line message into one line (shared with the run-file crate).
pub use sandstir_io::error::one_line;
