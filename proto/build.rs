//! Compiles the l2e.v1 protos with protox (no system protoc) and generates
//! the prost messages and tonic clients and servers.

use std::{env, fs, path::PathBuf};

use prost::Message as _;

/// The proto files of the protocol, relative to the include root.
const PROTOS: &[&str] = &[
    "l2e/v1/common.proto",
    "l2e/v1/planner.proto",
    "l2e/v1/replay.proto",
    "l2e/v1/learner.proto",
    "l2e/v1/agent.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env::var("CARGO_MANIFEST_DIR")?);
    let out_dir = PathBuf::from(env::var("OUT_DIR")?);

    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=l2e");
    for proto in PROTOS {
        println!("cargo:rerun-if-changed={proto}");
    }

    // Source info is kept so that comments reach the generated code, the
    // reflection service and the doc-comment test.
    let fds = protox::compile(PROTOS.iter().map(|p| root.join(p)), [&root])?;
    fs::write(out_dir.join("l2e_v1_descriptor.bin"), fds.encode_to_vec())?;

    tonic_prost_build::configure().bytes(".").compile_fds(fds)?;
    Ok(())
}
