//! `sandstir`, the command line of the sandstir engine: scenes in, HDF5 files and pictures out.
//!
//! The commands live in the library (`sandstir_cli`), which the Python package's `sandstir`
//! console script enters too.

fn main() {
    std::process::exit(sandstir_cli::main(std::env::args_os()));
}
