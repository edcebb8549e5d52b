//! Runs the `l2e load` function against a shard: `cargo run --release -p l2e-replay --example replay_load -- ADDR EPISODES ACTORS [SCENARIO]`.

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let addr = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "127.0.0.1:50061".into());
    let episodes: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(100);
    let actors: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(4);
    let scenario: l2e_core::Scenario = args
        .get(4)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(l2e_core::Scenario::PushBasic);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let report = rt.block_on(l2e_replay::load::run_load(
        &addr, episodes, actors, scenario, 0,
    ))?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
