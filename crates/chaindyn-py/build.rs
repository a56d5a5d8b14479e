//! Link the extension with identical code folding: the linker keeps one copy of each set of
//! functions whose machine code is the same (generic code instantiated for types of one
//! layout, mostly), which Rust allows (function addresses are not significant). Only where the
//! linker is LLVM's lld, the default of x86_64 Linux (rust-lld) unless a linker is configured.
fn main() {
    println!("cargo:rerun-if-env-changed=CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER");
    println!("cargo:rerun-if-env-changed=CARGO_ENCODED_RUSTFLAGS");
    let target = std::env::var("TARGET").unwrap_or_default();
    let flags = std::env::var("CARGO_ENCODED_RUSTFLAGS").unwrap_or_default();
    let own_linker = std::env::var_os("CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER").is_some() || flags.contains("linker") || flags.contains("link-self-contained");
    if target == "x86_64-unknown-linux-gnu" && !own_linker {
        println!("cargo:rustc-cdylib-link-arg=-Wl,--icf=all");
    }
}
