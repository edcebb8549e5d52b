//! Build script: rpath to libtorch for the test binaries that link tch through l2e-learner.
fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-env-changed=LIBTORCH_LIB");
    let lib = match (
        std::env::var_os("LIBTORCH_LIB"),
        std::env::var_os("LIBTORCH"),
    ) {
        (Some(lib), _) => std::path::PathBuf::from(lib).join("lib"),
        (None, Some(root)) => std::path::PathBuf::from(root).join("lib"),
        (None, None) => return,
    };
    println!("cargo:rustc-link-arg-tests=-Wl,-rpath,{}", lib.display());
}
