//! No code. Its manifest makes every build of the workspace that has the command line (the tests,
//! the Python extension, `cargo run -p chaindyn-cli`) compile a few shared crates the same way;
//! crates/chaindyn-unify/Cargo.toml says why.
