//! Build script: rpath to libtorch so binaries and tests run without LD_LIBRARY_PATH,
//! and an explicit libtorch_cuda link where the libtorch has CUDA.
//!
//! torch-sys finds libtorch through `LIBTORCH` (set from `scripts/libtorch.sh`);
//! it links `-ltorch_cuda`, but rustc links with `--as-needed` and nothing
//! references libtorch_cuda's symbols, so the CUDA backend would be dropped and
//! `Cuda::is_available()` would be false on a GPU host. The link arguments below
//! apply to this crate's own binaries, tests, benches and examples; a crate that
//! depends on l2e-learner and links a binary reads `DEP_L2E_LEARNER_LIBTORCH_LIB`
//! and `DEP_L2E_LEARNER_LIBTORCH_CUDA` in its own build script to do the same.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-env-changed=LIBTORCH_LIB");
    println!("cargo:rerun-if-changed=build.rs");
    let lib = match (
        std::env::var_os("LIBTORCH_LIB"),
        std::env::var_os("LIBTORCH"),
    ) {
        (Some(lib), _) => PathBuf::from(lib).join("lib"),
        (None, Some(root)) => PathBuf::from(root).join("lib"),
        (None, None) => {
            println!(
                "cargo:warning=LIBTORCH is not set: run `export LIBTORCH=$(bash scripts/libtorch.sh | tail -1)`"
            );
            return;
        }
    };
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    println!("cargo:libtorch_lib={}", lib.display());
    let cuda = lib.join("libtorch_cuda.so").exists();
    if cuda {
        println!("cargo:rustc-link-search=native={}", lib.display());
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch_cuda");
        println!("cargo:rustc-link-arg=-Wl,--as-needed");
    }
    println!("cargo:libtorch_cuda={}", if cuda { 1 } else { 0 });
}
