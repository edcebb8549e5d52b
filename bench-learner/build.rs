//! Build script: the rpath to libtorch, and libtorch_cuda linked where the libtorch has CUDA, for this crate's binary, tests and benches.
//!
//! l2e-learner's build script finds libtorch and hands its lib directory on
//! as `DEP_L2E_LEARNER_LIBTORCH_LIB` (and `DEP_L2E_LEARNER_LIBTORCH_CUDA`); see
//! `learner/build.rs` for why libtorch_cuda needs an explicit, not-as-needed link.

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_L2E_LEARNER_LIBTORCH_LIB");
    println!("cargo:rerun-if-env-changed=DEP_L2E_LEARNER_LIBTORCH_CUDA");
    let Some(lib) = std::env::var_os("DEP_L2E_LEARNER_LIBTORCH_LIB") else {
        return;
    };
    let lib = std::path::PathBuf::from(lib);
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    if std::env::var("DEP_L2E_LEARNER_LIBTORCH_CUDA").as_deref() == Ok("1") {
        println!("cargo:rustc-link-search=native={}", lib.display());
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch_cuda");
        println!("cargo:rustc-link-arg=-Wl,--as-needed");
    }
}
