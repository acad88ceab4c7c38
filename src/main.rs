//! `isotherm` command line (the commands live in `cli/`).

mod cli;

fn main() {
    if let Err(error) = cli::main() {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}
