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
            E::Parameter { .. } | E::Inconsistent(_) | E::Scene(_) | E::TimeStep { .. } => Fail::Input(msg),
            E::State(_) | E::Collapse { .. } => Fail::Runtime(msg),
        }
    }
}

impl From<hdf5::Error> for Fail {
    fn from(e: hdf5::Error) -> Self {
        Fail::Runtime(format!("HDF5: {e}"))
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

/// Folds a multi-line message (the TOML parser draws the offending line with a caret) into one
/// line: the snippet lines (`  |`, `3 | text`, `  |   ^`) are dropped and the rest joined.
pub fn one_line(msg: &str) -> String {
    let is_snippet = |l: &str| {
        let t = l.trim_start();
        let digits = t.trim_start_matches(|c: char| c.is_ascii_digit());
        t.starts_with('|') || (digits.len() < t.len() && digits.trim_start().starts_with('|'))
    };
    let parts: Vec<&str> = msg.lines().map(str::trim).filter(|l| !l.is_empty() && !is_snippet(l)).collect();
    let mut out = String::new();
    for p in parts {
        if !out.is_empty() {
            out.push_str(if out.ends_with(':') { " " } else { ": " });
        }
        out.push_str(p);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_snippets_fold_into_one_line() {
        let m = "TOML parse error at line 2, column 9\n  |\n2 | count = \n  |         ^\nstring values must be quoted, expected literal string\n";
        assert_eq!(
            one_line(m),
            "TOML parse error at line 2, column 9: string values must be quoted, expected literal string"
        );
        assert_eq!(one_line("plain"), "plain");
    }
}
