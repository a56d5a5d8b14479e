#![forbid(unsafe_code)]

fn main() {
    std::process::exit(chaindyn_cli::main(std::env::args_os()));
}
