//! Prints the replay benchmark figures as JSON: `cargo run --release -p l2e-bench --example replay_bench [EPISODES]`.

fn main() -> anyhow::Result<()> {
    let episodes: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(10);
    let insert = l2e_bench::replay::insert_bias_episodes_per_s(100, 1000, episodes, 0)?;
    let mem = l2e_bench::replay::memory_report("bias:100:1000", 40, 0)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let sample = rt.block_on(l2e_bench::replay::grpc_sample_transitions_per_s(
        40, 2000, 256, 0,
    ))?;
    let out = serde_json::json!({
        "replay_insert_bias_episodes_per_s": insert,
        "replay_bytes_per_relabelled_transition": mem.bytes_per_relabelled_transition,
        "replay_bytes_per_real_transition": mem.bytes_per_real_transition,
        "replay_grpc_sample_transitions_per_s": sample,
        "memory": mem,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
