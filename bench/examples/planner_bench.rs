//! Prints the planner's `l2e bench` figures: `cargo run --release -p l2e-bench --example planner_bench [-- SEED]`.

fn main() -> anyhow::Result<()> {
    let seed = std::env::args().nth(1).map_or(Ok(0), |s| s.parse())?;
    use l2e_bench::planner::{grpc_plans_per_s, manhattan_plans_per_s, rrt_bench};
    let m = manhattan_plans_per_s(200_000, seed);
    println!("manhattan_plans_per_s {m:.0} (basic pushing, L = 50, one thread)");
    let r = rrt_bench(2_000, seed);
    println!(
        "rrt_ms_per_plan {:.4} (per plan obtained; {:.4} per attempt; {} of {} random mazes planned)",
        r.ms_per_plan, r.ms_per_attempt, r.plans, r.attempts
    );
    for workers in [1, 2] {
        let g = grpc_plans_per_s(500, 64, workers, seed)?;
        println!(
            "grpc_plans_per_s {g:.0} (PlanBatch of 64 push-basic problems, one client, {workers} workers)"
        );
    }
    Ok(())
}
