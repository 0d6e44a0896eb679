//! `cargo portcheck`: prove that a controller stays in the safe set of every
//! VHC it ships to. The command line lives in the library, [`portcheck::cli`].

fn main() -> std::process::ExitCode {
    portcheck::cli::main()
}
