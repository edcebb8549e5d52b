//! The `l2e-bench-learner` binary: its report parses as the contract type `l2e bench` reads, and bad flags exit 2 naming the flag.

use std::process::{Command, Output};

use l2e_bench::learner::{GroupReport, LearnerReport};

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_l2e-bench-learner"))
        .args(args)
        .env("OMP_WAIT_POLICY", "PASSIVE")
        .output()
        .expect("l2e-bench-learner starts")
}

fn last_line(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines().last().unwrap_or_default().to_owned()
}

#[test]
fn the_report_parses_with_every_figure_measured() {
    let out = bench(&["--steps", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: LearnerReport = serde_json::from_str(&last_line(&out)).unwrap();
    assert_eq!(report.sac_bench_device, "Cpu");
    assert_eq!(report.sac_bench_steps, 1);
    assert!(report.policy_bytes_paper_nets > 1_000_000, "{report:?}");
    for (name, figure) in [
        ("sac", report.sac_updates_per_s_paper_nets),
        ("shm", report.weights_shm_latency_us),
        ("grpc", report.weights_grpc_latency_ms),
    ] {
        assert!(figure.is_some_and(|x| x > 0.0), "{name}: {report:?}");
    }
}

#[test]
fn agent_groups_report_one_row_per_network_and_size() {
    let out = bench(&["--steps", "1", "--agents", "1,2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: GroupReport = serde_json::from_str(&last_line(&out)).unwrap();
    assert_eq!(report.rows.len(), 12, "{report:?}");
    let sizes: Vec<usize> = report.rows.iter().map(|r| r.agents).collect();
    assert_eq!(sizes, [1, 2, 1, 2, 1, 2, 1, 2, 1, 2, 1, 2]);
    let backends: Vec<&str> = report.rows.iter().map(|r| r.backend.as_str()).collect();
    assert_eq!(&backends[..4], ["tch", "tch", "native", "native"]);
    assert_eq!(report.rows[0].net_arch, [64, 64]);
    assert!(report.rows.iter().all(|r| r.agent_updates_per_s > 0.0));
    // the same networks cost the same operations on either backend
    assert_eq!(
        report.rows[0].flops_per_update,
        report.rows[2].flops_per_update
    );
    assert!(report.rows[0].flops_per_update < report.rows[4].flops_per_update);
    assert!(report.gemm_gflops.is_some_and(|g| g > 0.0), "{report:?}");
    assert!(
        report
            .rows
            .iter()
            .all(|r| r.share_of_gemm.is_some_and(|s| s > 0.0))
    );
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    for (args, flag) in [
        (&["--agents", "0"][..], "--agents"),
        (&["--steps", "0"][..], "--steps"),
        (&["--device", "tpu"][..], "--device"),
        (&["--agents", "1", "--backends", "jax"][..], "--backends"),
        (&["--threads", "0"][..], "--threads"),
    ] {
        let out = bench(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{args:?}: {err}");
    }
}
