//! Writes reference trajectories as JSON: each scenario's actor environment reset with a seed and stepped with a fixed action stream through the `Env` trait alone.
//!
//! `cargo run --release --example trajectory -- OUT.json [STEPS]`; the Python
//! tests step the Gymnasium environments with the same actions and compare
//! every observation bit for bit (the `*_bits` arrays hold the f32 bit patterns).

use _l2e::reference::{actions, rollout};
use l2e_core::Scenario;
use l2e_core::config::RunConfig;
use serde_json::json;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args.next().ok_or("usage: trajectory OUT.json [STEPS]")?;
    let steps: usize = args.next().map_or(Ok(60), |s| s.parse())?;
    let mut cases = Vec::new();
    for (k, scenario) in Scenario::ALL.into_iter().enumerate() {
        let run = RunConfig::default_for(scenario);
        for seed in [k as u64, 1000 + k as u64] {
            let a = actions(scenario, seed ^ 0xAC7, steps);
            let t = rollout(scenario, run.env(), seed, &a)?;
            cases.push(json!({
                "scenario": scenario.name(),
                "seed": seed,
                "steps": steps,
                "actions_bits": bits(&a),
                "observations_bits": bits(&t.observations),
                "achieved_bits": bits(&t.achieved),
                "success": t.success,
                "obs_dim": scenario.obs_dim(),
                "state_dim": scenario.state_dim(),
                "action_dim": scenario.action_dim(),
            }));
        }
    }
    let doc = json!({ "format": "l2e-reference-trajectories-v1", "cases": cases });
    std::fs::write(&out, serde_json::to_string(&doc)?)?;
    println!(
        "wrote {} trajectories to {out}",
        doc["cases"].as_array().map_or(0, Vec::len)
    );
    Ok(())
}
