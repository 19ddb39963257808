//! `sitl`: fly the whole swarm on a laptop (see `sitl --help`).

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(sitl::cli::main_with(std::env::args_os()) as u8)
}
