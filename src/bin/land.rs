//! `land`: the paper's experiment and the model tools (`catland::cli`).

fn main() -> std::process::ExitCode {
    catland::cli::main()
}
