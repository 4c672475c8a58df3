//! `sil`: the Fluxpin SIL launcher. See `sil --help` and the library docs.
#![deny(missing_docs)]

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    std::process::exit(fluxpin_deploy::cli::main_with_args(&args));
}
