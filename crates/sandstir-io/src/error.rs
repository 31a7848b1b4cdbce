//! The run-file error: what went wrong reading or writing a file, worded for the user, with the
//! engine's own error kept typed when the engine is what refused (a scene in a file, a state
//! that does not validate), so that callers can map it as they map any engine error.

/// A run-file failure.
#[derive(Debug)]
pub enum Error {
    /// The caller's input is wrong: a path that cannot be written, a file that is not a run
    /// file, an existing file without `force`, a file another run is writing.
    Input(String),
    /// Reading or writing failed (I/O, HDF5, a full disk).
    Runtime(String),
    /// The engine refused what the file holds, with `context` naming the file (may be empty).
    Engine {
        /// Where: the file, or what was being done with it.
        context: String,
        /// The engine's error.
        source: sandstir::Error,
    },
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Input(m) | Error::Runtime(m) => f.write_str(&one_line(m)),
            Error::Engine { context, source } if context.is_empty() => {
                f.write_str(&one_line(&source.to_string()))
            }
            Error::Engine { context, source } => write!(f, "{}", one_line(&format!("{context}: {source}"))),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Engine { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Result alias of the run-file crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Prefixes the message with some context (`run.h5: ...`).
    pub fn context(self, what: impl std::fmt::Display) -> Error {
        match self {
            Error::Input(m) => Error::Input(format!("{what}: {m}")),
            Error::Runtime(m) => Error::Runtime(format!("{what}: {m}")),
            Error::Engine { context, source } => {
                Error::Engine { context: format!("{what}: {context}"), source }
            }
        }
    }
}

impl From<sandstir::Error> for Error {
    fn from(source: sandstir::Error) -> Self {
        Error::Engine { context: String::new(), source }
    }
}

impl From<hdf5::Error> for Error {
    fn from(e: hdf5::Error) -> Self {
        Error::Runtime(format!("HDF5: {e}"))
    }
}

/// Shorthand for an input failure.
pub fn input(msg: impl Into<String>) -> Error {
    Error::Input(msg.into())
}

/// Shorthand for a runtime failure.
pub fn runtime(msg: impl Into<String>) -> Error {
    Error::Runtime(msg.into())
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
