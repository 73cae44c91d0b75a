//! The `mochi` command line: parse, set up logging, call the library, map errors to exit codes.

fn main() -> std::process::ExitCode {
    mochi::cli::main()
}
