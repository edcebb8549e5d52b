//! `l2e plot` end to end: run directories and CSV files in, a PNG out, exit code 2 on bad input.

use std::path::Path;
use std::process::{Command, Output};

const HEADER: &str = "env_steps,success_rate,mean_return,weight_version,wall_time_s\n";

fn l2e_plot(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_l2e"))
        .arg("plot")
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("l2e starts")
}

/// A run directory `name` under `root` whose curve rises linearly to `top`.
fn run_dir(root: &Path, name: &str, top: f64, torn_tail: bool) -> String {
    let dir = root.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = HEADER.to_owned();
    for k in 0..=20u64 {
        let s = top * k as f64 / 20.0;
        csv.push_str(&format!(
            "{},{s},{},{k},{}\n",
            k * 50_000,
            s * 10.0,
            k as f64 * 3.5
        ));
    }
    if torn_tail {
        csv.push_str("1050000,0.9");
    }
    std::fs::write(dir.join("curve.csv"), csv).unwrap();
    dir.display().to_string()
}

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn count(img: &[u8], colour: [u8; 3]) -> usize {
    img.chunks_exact(3).filter(|p| *p == colour).count()
}

const BLUE: [u8; 3] = [31, 119, 180];
const ORANGE: [u8; 3] = [255, 127, 14];
/// BLUE at 25 % over white.
const BLUE_BAND: [u8; 3] = [199, 221, 236];

#[test]
fn one_run_dir_writes_curve_png_beside_its_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = run_dir(tmp.path(), "run-a", 1.0, true);
    let out = l2e_plot(&[&dir], tmp.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed = String::from_utf8(out.stdout).unwrap();
    let png = Path::new(&dir).join("curve.png");
    assert_eq!(Path::new(printed.trim()), png);
    let (w, h, img) = decode(&png);
    assert_eq!((w, h), (960, 600));
    assert!(count(&img, BLUE) > 300);
    assert!(count(&img, BLUE_BAND) < 50, "no band without --mean");
}

#[test]
fn several_runs_with_mean_write_plot_png_in_cwd_with_a_band() {
    let tmp = tempfile::tempdir().unwrap();
    let runs: Vec<String> = [0.5, 0.7, 0.9]
        .iter()
        .enumerate()
        .map(|(i, &top)| run_dir(tmp.path(), &format!("seed{i}"), top, i == 1))
        .collect();
    let mut args: Vec<&str> = runs.iter().map(String::as_str).collect();
    args.extend(["--mean", "--title", "push: 3 seeds"]);
    let out = l2e_plot(&args, tmp.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8(out.stdout).unwrap().trim(), "plot.png");
    let (_, _, img) = decode(&tmp.path().join("plot.png"));
    assert!(count(&img, BLUE_BAND) > 500, "band missing");
    assert!(count(&img, BLUE) > 300, "mean line missing");
}

#[test]
fn csv_files_groups_and_explicit_out() {
    let tmp = tempfile::tempdir().unwrap();
    let a = run_dir(tmp.path(), "a", 1.0, false);
    let b = run_dir(tmp.path(), "b", 0.5, false);
    let c = run_dir(tmp.path(), "c", 0.8, false);
    let csv = Path::new(&a).join("curve.csv");
    let group = format!("bc={b},{c}");
    let out_png = tmp.path().join("out/x.png");
    std::fs::create_dir_all(out_png.parent().unwrap()).unwrap();
    let out = l2e_plot(
        &[
            csv.to_str().unwrap(),
            "--group",
            &group,
            "--out",
            out_png.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, _, img) = decode(&out_png);
    assert!(count(&img, BLUE) > 300, "run a");
    assert!(count(&img, ORANGE) > 300, "group mean");
}

#[test]
fn a_bad_row_exits_2_naming_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("broken");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("curve.csv"),
        format!("{HEADER}1000,0.1,0,1,1\n2000,0.x,0,2,2\n3000,0.3,0,3,3\n"),
    )
    .unwrap();
    let out = l2e_plot(&[dir.to_str().unwrap()], tmp.path());
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("curve.csv:3:"), "{err}");
    assert!(err.contains("success_rate"), "{err}");
    assert!(!dir.join("curve.png").exists());

    let out = l2e_plot(&["no-such-run"], tmp.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("no-such-run")
    );

    let out = l2e_plot(&["--group", "nonsense"], tmp.path());
    assert_eq!(out.status.code(), Some(2));
}

/// The highest row (smallest y) with a pixel of `colour` left of the legend (x < 600).
fn top_row(img: &[u8], colour: [u8; 3]) -> usize {
    img.chunks_exact(3)
        .enumerate()
        .filter(|(i, p)| i % 960 < 600 && *p == colour)
        .map(|(i, _)| i / 960)
        .min()
        .expect("the line is drawn")
}

#[test]
fn metric_return_draws_the_return_on_its_own_scale() {
    let tmp = tempfile::tempdir().unwrap();
    // success rises to 0.5, the return (10 x success) to 5
    let dir = run_dir(tmp.path(), "half", 0.5, false);
    let draw = |metric: &str, name: &str| {
        let png = tmp.path().join(name);
        let out = l2e_plot(
            &[&dir, "--metric", metric, "--out", png.to_str().unwrap()],
            tmp.path(),
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        decode(&png).2
    };
    let (success, ret) = (draw("success", "success.png"), draw("return", "return.png"));
    let default = {
        let png = tmp.path().join("default.png");
        let out = l2e_plot(&[&dir, "--out", png.to_str().unwrap()], tmp.path());
        assert!(out.status.success());
        decode(&png).2
    };
    assert_eq!(default, success, "the success rate is the default");
    // on the success axis [0, 1] a line to 0.5 ends mid-height; on the return's own axis at the top
    let (s_top, r_top) = (top_row(&success, BLUE), top_row(&ret, BLUE));
    assert!(
        r_top + 150 < s_top,
        "return's top row {r_top}, success's {s_top}"
    );

    let out = l2e_plot(&[&dir, "--metric", "bogus"], tmp.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("--metric"));
}

#[test]
fn metric_progress_draws_plan_progress_and_skips_evaluations_without_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(&dir).unwrap();
    // success stays 0 while plan progress climbs to 0.9; the first rows predate the measure
    let mut csv = format!("{}\n", l2e_core::curve::HEADER);
    for k in 0..=20u64 {
        let progress = if k < 5 {
            String::new()
        } else {
            format!("{}", 0.9 * k as f64 / 20.0)
        };
        csv.push_str(&format!(
            "{},0,1.0,{k},{},0,0,{progress},0.1,0.5,0.05,{k}\n",
            k * 50_000,
            k as f64 * 3.5
        ));
    }
    std::fs::write(dir.join("curve.csv"), csv).unwrap();
    let draw = |metric: &str| {
        let png = tmp.path().join(format!("{metric}.png"));
        let out = l2e_plot(
            &[
                dir.to_str().unwrap(),
                "--metric",
                metric,
                "--out",
                png.to_str().unwrap(),
            ],
            tmp.path(),
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        decode(&png).2
    };
    let (success, progress) = (draw("success"), draw("progress"));
    // on the same [0, 1] axis the progress line reaches near the top, success stays at the bottom
    let (s_top, p_top) = (top_row(&success, BLUE), top_row(&progress, BLUE));
    assert!(
        p_top + 200 < s_top,
        "progress top row {p_top}, success's {s_top}"
    );
    // the unsolved success and the distance draw too
    assert_ne!(draw("success-unsolved"), progress);
    assert_ne!(draw("distance"), progress);
}
