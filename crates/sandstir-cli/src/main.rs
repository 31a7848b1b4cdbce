//! `sandstir`, the command line of the sandstir engine: scenes in, HDF5 files and pictures out.
//!
//! Nothing physical lives here: the commands parse arguments, call the core crate and print.

mod cli;
mod error;
mod info;
mod output;
mod plot;
mod regime;
mod report;
mod run;
mod scene_arg;

use clap::Parser;
use cli::{Cli, Command};
use error::{CliResult, EXIT_RUNTIME};
use std::io::Write;

fn dispatch(cli: Cli) -> CliResult<i32> {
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
        Command::Run(a) => return run::run(a),
        Command::Info(a) => print(&mut out, info::info(&a.file)?),
        Command::Plot(a) => print(&mut out, plot::plot(&a)?),
    }
    Ok(0)
}

fn main() {
    // A bug must not print a backtrace at the user: one line, and the place to report it.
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
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help and --version go to stdout
        Err(e) => {
            eprintln!("{}", clap_one_line(&e.render().to_string()));
            std::process::exit(error::EXIT_INPUT);
        }
    };
    let code = match std::panic::catch_unwind(|| dispatch(cli)) {
        Ok(Ok(code)) => code,
        Ok(Err(fail)) => {
            eprintln!("error: {fail}");
            fail.code()
        }
        Err(_) => EXIT_RUNTIME,
    };
    std::process::exit(code);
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
