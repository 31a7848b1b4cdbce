//! The `sandstir` command line as a library: scenes in, HDF5 files and pictures out.
//!
//! Nothing physical lives here: the commands parse arguments, call the core crate and print.
//! [`main`] is the whole command (the `sandstir` binary and the Python package's console
//! script both call it); [`error`] is the failure type with its exit codes. Run files are the
//! `sandstir-io` crate's, which the Python package uses directly.

#![warn(missing_docs)]

mod animate;
mod cli;
mod converge;
pub mod error;
mod info;
mod lyapunov;
mod plot;
mod report;
mod run;
mod scene_arg;

// The run-file crate under the name the commands use.
use sandstir_io as output;

use clap::Parser;
use cli::{Cli, Command};
use error::{CliResult, EXIT_RUNTIME};
use std::ffi::OsString;
use std::io::Write;

fn dispatch(cli: Cli, command_line: &str) -> CliResult<i32> {
    let mut out = std::io::stdout().lock();
    let print = |out: &mut std::io::StdoutLock, text: String| {
        // A closed pipe (`sandstir check x | head`) is not an error worth reporting.
        let _ = out.write_all(text.as_bytes());
        let _ = out.flush();
    };
    match cli.command {
        Command::Scenes => print(&mut out, report::scenes()?),
        Command::Check(a) => {
            let loaded = scene_arg::load(&a.scene.scene, &a.scene.set, a.scene.seed)?;
            print(&mut out, report::check(&a.scene.scene, &loaded)?);
        }
        Command::Run(a) => return run::run(a, command_line),
        Command::Lyapunov(a) => print(&mut out, lyapunov::lyapunov(&a)?),
        Command::Converge(a) => return converge::converge(&a),
        Command::Info(a) => print(&mut out, info::info(&a.file)?),
        Command::Plot(a) => print(&mut out, plot::plot(&a)?),
        Command::Animate(a) => print(&mut out, animate::animate(&a)?),
        Command::Sweep { .. } => {
            return Err(error::Fail::Input(
                "`sandstir sweep` is provided by the Python package, which runs sweeps on Dask: \
                 `pip install .[sweep]` from the source tree, then run `sandstir sweep SWEEP.toml --out DIR` \
                 with the `sandstir` command it installs (docs/sweeps.md)"
                    .into(),
            ));
        }
    }
    Ok(0)
}

/// Runs the command line `args` (the program name first, as `std::env::args_os` gives it) and
/// returns the process exit code: 0, 2 for bad input, 1 for a failure while running, 130 after
/// Ctrl-C. Output goes to stdout and stderr; errors are one line `error: ...`.
///
/// `sandstir run` installs a Ctrl-C handler for the rest of the process (the first Ctrl-C stops
/// the run at the next record, a second ends the process), and `--threads` sets the global
/// worker pool, which can be done once per process: call this from a process of its own.
pub fn main<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    // Gridded flows read their field files through sandstir-io.
    sandstir_io::field::install();
    let command_line = args.iter().map(|a| a.to_string_lossy()).collect::<Vec<_>>().join(" ");
    // A bug must not print a backtrace at the user: one line, and the place to report it. The
    // caller's hook is put back afterwards.
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let place = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        eprintln!(
            "error: internal error{place}: {}; this is a bug in sandstir, please report it",
            msg.replace('\n', " ")
        );
    }));
    let code = match Cli::try_parse_from(args) {
        // --help and --version go to stdout, with exit code 0.
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            e.exit_code()
        }
        Err(e) => {
            eprintln!("{}", clap_one_line(&e.render().to_string()));
            error::EXIT_INPUT
        }
        Ok(cli) => match std::panic::catch_unwind(|| dispatch(cli, &command_line)) {
            Ok(Ok(code)) => code,
            Ok(Err(fail)) => {
                eprintln!("error: {fail}");
                fail.code()
            }
            Err(_) => EXIT_RUNTIME,
        },
    };
    std::panic::set_hook(previous);
    code
}

/// clap's usage errors span several lines (message, tip, usage); keep the message and the tip
/// on one line and point at `--help` for the rest.
fn clap_one_line(rendered: &str) -> String {
    let mut parts: Vec<&str> = Vec::new();
    for line in rendered.lines().map(str::trim) {
        if line.starts_with("Usage:") || line.starts_with("For more information") {
            break;
        }
        if !line.is_empty() {
            parts.push(line);
        }
    }
    let mut msg = String::new();
    for p in parts {
        if !msg.is_empty() {
            msg.push_str(if msg.ends_with(':') { " " } else { "; " });
        }
        msg.push_str(p);
    }
    if !msg.starts_with("error:") {
        msg = format!("error: {msg}");
    }
    format!("{msg} (see `sandstir --help`)")
}
