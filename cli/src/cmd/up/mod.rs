//! `l2e up`: a whole training cluster as local processes on loopback (planner, replay shards, learner, actors, evaluator) with shared-memory weights, one progress line, a run directory, restarts of crashed services and an ordered drain.

pub mod procs;
pub mod restart;
pub mod rundir;

use anyhow::{Context, Result, bail};
use l2e_core::config::{ConfigSource, RunConfig};
use procs::{Proc, Spec};
use rundir::{RunDir, ServiceEntry, Services};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The embedded default run: the maze smoke configuration.
pub const DEFAULT_CONFIG: &str = include_str!("../../../../deploy/configs/maze-smoke.toml");

/// Flags of `l2e up`.
#[derive(clap::Args, Debug)]
pub struct UpArgs {
    /// Run configuration (TOML); default: the embedded maze smoke run
    /// (deploy/configs/maze-smoke.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run directory (logs, resolved config, replay data, checkpoints,
    /// curve.csv, curve.png, services.json); default runs/<name>-<unix time>.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Stop by itself after this many environment steps (counted by the
    /// shards), after a last evaluation; overrides run.max_env_steps.
    #[arg(long)]
    max_env_steps: Option<u64>,
    /// Continue the run in this directory (its config, replay data and checkpoint).
    #[arg(long, conflicts_with_all = ["config", "run_dir"])]
    resume: Option<PathBuf>,
    /// Overrides one config key, as `section.key=value` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// VAE plan-encoder weights for `plan.encoding = "vae"` (from
    /// `l2e-train vae`), handed to the actors and the evaluator.
    #[arg(long)]
    vae: Option<PathBuf>,
    /// Folder of the service binaries; default: this binary's folder.
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Seconds between progress lines when stderr is not a terminal.
    #[arg(long, default_value_t = 10.0)]
    progress_every_s: f64,
}

const START_TIMEOUT: Duration = Duration::from_secs(120);

fn load_config(args: &UpArgs) -> Result<(RunConfig, PathBuf, u32)> {
    let (mut source, root, launch) = match &args.resume {
        Some(dir) => {
            let path = dir.join(rundir::CONFIG_FILE);
            let source = ConfigSource::load(&path).with_context(|| {
                format!("--resume {}: loading {}", dir.display(), path.display())
            })?;
            (source, dir.clone(), rundir::next_launch(dir))
        }
        None => {
            let source = match &args.config {
                Some(p) => {
                    ConfigSource::load(p).with_context(|| format!("--config {}", p.display()))?
                }
                None => ConfigSource::from_toml_str(DEFAULT_CONFIG)?,
            };
            (source, PathBuf::new(), 1)
        }
    };
    // as every service reads its config: the file, the L2E_* variables, the
    // --set flags; config.toml records the result (a resumed run's file holds
    // the variables it started with, and new ones apply on top)
    source.apply_env(std::env::vars())?;
    for flag in &args.set {
        source.set_flag(flag)?;
    }
    if let Some(n) = args.max_env_steps {
        source.set("run.max_env_steps", &n.to_string())?;
    }
    let run = source.build()?;
    let root = if args.resume.is_some() {
        root
    } else if let Some(d) = &args.run_dir {
        d.clone()
    } else {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from("runs").join(format!("{}-{secs}", run.run().name))
    };
    Ok((run, root, launch))
}

/// The cluster being supervised.
struct Cluster {
    dir: RunDir,
    run_name: String,
    launch: u32,
    planner: Proc,
    shards: Vec<Proc>,
    learner: Proc,
    actors: Vec<Proc>,
    /// One evaluator per agent (none with `cluster.evaluator = false`).
    evaluators: Vec<Proc>,
}

impl Cluster {
    fn all(&mut self) -> impl Iterator<Item = &mut Proc> {
        std::iter::once(&mut self.planner)
            .chain(self.shards.iter_mut())
            .chain(std::iter::once(&mut self.learner))
            .chain(self.actors.iter_mut())
            .chain(self.evaluators.iter_mut())
    }

    fn write_services(&mut self) -> Result<()> {
        let (run, launch) = (self.run_name.clone(), self.launch);
        let services = self
            .all()
            .map(|p| ServiceEntry {
                role: p.spec.role.to_owned(),
                instance: p.spec.instance.clone(),
                address: p.addr.clone(),
                pid: p.child.id(),
                restarts: p.restarts,
            })
            .collect();
        self.dir.write_services(&Services {
            run,
            launch,
            supervisor_pid: std::process::id(),
            services,
        })
    }
}

fn spec(
    dir: &RunDir,
    bins: &Path,
    role: &'static str,
    instance: String,
    bin: &str,
    args: Vec<String>,
) -> Spec {
    Spec {
        role,
        log: dir.log(&instance),
        instance,
        bin: bins.join(bin),
        args,
        listen: "127.0.0.1:0".to_owned(),
    }
}

fn start_cluster(
    run: &RunConfig,
    dir: RunDir,
    launch: u32,
    bins: &Path,
    vae: Option<&Path>,
) -> Result<Cluster> {
    let cfg = dir.config().display().to_string();
    let tensorboard = dir.tensorboard().display().to_string();
    let c = run.cluster();
    let common = |mut v: Vec<String>| {
        v.extend([
            "--config".to_owned(),
            cfg.clone(),
            "--tensorboard".to_owned(),
            tensorboard.clone(),
        ]);
        v
    };
    let planner = procs::start(
        &spec(
            &dir,
            bins,
            "planner",
            "planner".into(),
            "l2e-planner",
            common(vec![
                "--workers".into(),
                c.planner_workers.max(1).to_string(),
            ]),
        ),
        START_TIMEOUT,
    )?;
    let mut shards = Vec::new();
    for i in 0..c.replay_shards.max(1) {
        shards.push(procs::start(
            &spec(
                &dir,
                bins,
                "replay",
                format!("replay-{i}"),
                "l2e-replay",
                common(vec![
                    "--shard".into(),
                    i.to_string(),
                    "--data-dir".into(),
                    dir.replay(i).display().to_string(),
                ]),
            ),
            START_TIMEOUT,
        )?);
    }
    let replay = shards
        .iter()
        .map(|s| s.addr.clone())
        .collect::<Vec<_>>()
        .join(",");
    let ckpt = dir.checkpoints();
    let mut learner_args = common(vec![
        "--replay".into(),
        replay.clone(),
        "--checkpoint-dir".into(),
        ckpt.display().to_string(),
    ]);
    if ckpt.join(l2e_core::formats::CHECKPOINT_FILE).exists() {
        learner_args.extend(["--resume".into(), ckpt.display().to_string()]);
    }
    let learner = procs::start(
        &spec(
            &dir,
            bins,
            "learner",
            "learner-0".into(),
            "l2e-learner",
            learner_args,
        ),
        START_TIMEOUT,
    )?;
    let actor_args = |id: String, agent: usize| {
        let mut v = common(vec![
            "--id".into(),
            id,
            "--agent".into(),
            agent.to_string(),
            "--planner".into(),
            planner.addr.clone(),
            "--replay".into(),
            replay.clone(),
            "--weights".into(),
            "shm".into(),
            // a short spool: while the shard's rate limiter holds inserts back
            // the actor pauses instead of collecting far ahead with old weights
            "--spool-episodes".into(),
            (2 * c.envs_per_actor.max(1)).to_string(),
        ]);
        if let Some(p) = vae {
            v.extend(["--vae".into(), p.display().to_string()]);
        }
        v
    };
    let agents = run.run().agents;
    // a one-agent run's names are as they always were; agent g of a group's are `agent-<g>-...`
    let named = |g: usize, name: String| {
        if agents > 1 {
            format!("agent-{g}-{name}")
        } else {
            name
        }
    };
    let mut actors = Vec::new();
    for g in 0..agents {
        for i in 0..c.actors.max(1) {
            // the same id in every launch and after a restart: the actor continues
            // the episode sequence its shard has stored for it
            let id = named(g, format!("actor-{i}"));
            actors.push(procs::start(
                &spec(
                    &dir,
                    bins,
                    "actor",
                    id.clone(),
                    "l2e-actor",
                    actor_args(id, g),
                ),
                START_TIMEOUT,
            )?);
        }
    }
    let mut evaluators = Vec::new();
    for g in (0..agents).filter(|_| c.evaluator) {
        let mut args = actor_args(named(g, format!("evaluator-l{launch}")), g);
        args.extend([
            "--evaluate".into(),
            "--curve".into(),
            dir.curve().display().to_string(),
        ]);
        if let Some(n) = run.run().max_env_steps {
            args.extend(["--max-env-steps".into(), n.to_string()]);
        }
        evaluators.push(procs::start(
            &spec(
                &dir,
                bins,
                "evaluator",
                named(g, "evaluator".into()),
                "l2e-actor",
                args,
            ),
            START_TIMEOUT,
        )?);
    }
    let mut cluster = Cluster {
        dir,
        run_name: run.run().name.clone(),
        launch,
        planner,
        shards,
        learner,
        actors,
        evaluators,
    };
    cluster.write_services()?;
    Ok(cluster)
}

/// What the progress line shows.
#[derive(Debug, Default, Clone)]
struct Progress {
    env_steps: u64,
    updates: u64,
    updates_per_s: f64,
    success: Option<(u64, f64)>,
}

async fn poll(cluster_addrs: &Addrs, curve: &Path) -> Progress {
    let timeout = Duration::from_secs(2);
    let mut p = Progress::default();
    for a in &cluster_addrs.shards {
        let row = super::status::query(a, timeout).await;
        p.env_steps += row["env_steps"].as_u64().unwrap_or(0);
    }
    let row = super::status::query(&cluster_addrs.learner, timeout).await;
    p.updates = row["gradient_steps"].as_u64().unwrap_or(0);
    p.updates_per_s = row["updates_per_second"].as_f64().unwrap_or(0.0);
    p.success = last_curve_row(curve);
    p
}

/// (env steps, success rate) of the last complete row of a learning curve;
/// for a group, the mean of every agent's last success at the fewest steps among them.
fn last_curve_row(curve: &Path) -> Option<(u64, f64)> {
    let curve = crate::plot::read_curve(curve).ok()?;
    let last: Vec<_> = curve
        .by_agent()
        .into_iter()
        .filter_map(|(_, c)| c.points.last().copied())
        .collect();
    let steps = last.iter().map(|p| p.env_steps).min()?;
    let success = last.iter().map(|p| p.success_rate).sum::<f64>() / last.len() as f64;
    Some((steps, success))
}

struct Addrs {
    shards: Vec<String>,
    learner: String,
}

fn fmt_eta(secs: f64) -> String {
    if !secs.is_finite() || secs < 0.0 {
        return "-".into();
    }
    let s = secs as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// Runs the cluster until `--max-env-steps` or a signal, then drains it.
pub fn run(args: &UpArgs) -> Result<()> {
    let (run, root, launch) = load_config(args)?;
    let bins = procs::bin_dir(args.bin_dir.as_deref())?;
    for b in ["l2e-planner", "l2e-replay", "l2e-learner", "l2e-actor"] {
        if !bins.join(b).exists() {
            bail!(
                "{} is missing in {} (build the workspace: cargo build --release, or pass --bin-dir)",
                b,
                bins.display()
            );
        }
    }
    let dir = RunDir::create(&root)?;
    std::fs::write(dir.config(), run.to_toml_string())
        .with_context(|| format!("writing {}", dir.config().display()))?;
    // every agent of a group runs to the limit: the shards count all of them
    let max = run.run().max_env_steps.map(|m| m * run.run().agents as u64);
    eprintln!(
        "l2e up: run {} in {} (launch {launch}, config digest {})",
        run.run().name,
        dir.root.display(),
        run.digest()
    );
    let mut cluster = start_cluster(&run, dir, launch, &bins, args.vae.as_deref())?;
    let addrs = Addrs {
        shards: cluster.shards.iter().map(|s| s.addr.clone()).collect(),
        learner: cluster.learner.addr.clone(),
    };
    eprintln!(
        "l2e up: planner {}, replay {}, learner {}, {} actor(s){}; l2e status --run-dir {}",
        cluster.planner.addr,
        addrs.shards.join(","),
        addrs.learner,
        cluster.actors.len(),
        match cluster.evaluators.len() {
            0 => String::new(),
            1 => " and an evaluator".to_owned(),
            n => format!(" and {n} evaluators (one per agent)"),
        },
        cluster.dir.root.display()
    );
    // a worker thread, not a current-thread runtime: the connections of the
    // status polls close as soon as a poll ends, not at the next poll, so a
    // draining service's graceful shutdown never waits on one
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    let tty = std::io::stderr().is_terminal();
    let started = Instant::now();
    let mut last_line = Instant::now() - Duration::from_secs(3600);
    let mut rate_window: std::collections::VecDeque<(Instant, u64)> = Default::default();
    let (sig_tx, mut sig_rx) = tokio::sync::oneshot::channel::<()>();
    rt.spawn(async move {
        l2e_runtime::shutdown::signal().await;
        let _ = sig_tx.send(());
    });
    let mut reached = false;
    let mut gave_up: Option<anyhow::Error> = None;
    let mut progress = Progress::default();
    loop {
        if sig_rx.try_recv().is_ok() {
            if tty {
                eprintln!();
            }
            eprintln!("l2e up: signal received, draining (a second one exits at once)");
            break;
        }
        // restart crashed services on their addresses, or give up on one
        match restart_crashed(&mut cluster) {
            Ok(true) => cluster.write_services()?,
            Ok(false) => {}
            Err(failed) => {
                gave_up = Some(failed);
                break;
            }
        }
        progress = rt.block_on(poll(&addrs, &cluster.dir.curve()));
        let now = Instant::now();
        rate_window.push_back((now, progress.env_steps));
        while rate_window.len() > 2
            && now.duration_since(rate_window[0].0) > Duration::from_secs(30)
        {
            rate_window.pop_front();
        }
        let steps_per_s = match (rate_window.front(), rate_window.back()) {
            (Some(a), Some(b)) if b.0 > a.0 => {
                b.1.saturating_sub(a.1) as f64 / b.0.duration_since(a.0).as_secs_f64()
            }
            _ => 0.0,
        };
        let eta = max.map(|m| (m.saturating_sub(progress.env_steps)) as f64 / steps_per_s);
        let line = format!(
            "env steps {}{} ({:.0}/s) | updates {} ({:.1}/s) | success {} | elapsed {} | eta {}",
            progress.env_steps,
            max.map(|m| format!("/{m}")).unwrap_or_default(),
            steps_per_s,
            progress.updates,
            progress.updates_per_s,
            progress
                .success
                .map(|(s, r)| format!("{:.0}% @ {s}", r * 100.0))
                .unwrap_or_else(|| "-".into()),
            fmt_eta(started.elapsed().as_secs_f64()),
            eta.map(fmt_eta).unwrap_or_else(|| "-".into()),
        );
        if tty {
            eprint!("\r\x1b[2K{line}");
        } else if now.duration_since(last_line).as_secs_f64() >= args.progress_every_s {
            eprintln!("{line}");
            last_line = now;
        }
        if let Some(m) = max
            && progress.env_steps >= m
        {
            reached = true;
            if tty {
                eprintln!();
            }
            eprintln!(
                "l2e up: {} environment steps reached; draining",
                progress.env_steps
            );
            break;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    drain(&mut cluster, reached, tty);
    let _ = std::fs::remove_file(cluster.dir.services());
    if let Some(mut e) = gave_up {
        if let Some(g) = e.downcast_mut::<restart::GaveUp>() {
            g.run_dir = cluster.dir.root.display().to_string();
        }
        return Err(e);
    }
    if reached {
        let finished = serde_json::json!({
            "env_steps": progress.env_steps,
            "updates": progress.updates,
        });
        std::fs::write(cluster.dir.finished(), finished.to_string())
            .with_context(|| format!("writing {}", cluster.dir.finished().display()))?;
    }
    let plotted = crate::plot::read_curve(&cluster.dir.curve()).and_then(|c| {
        // a group's agents: each a thin line, with their mean and standard-error band
        let runs = crate::plot::agent_runs(&run.run().name, c);
        crate::plot::render_png(
            &runs,
            runs.len() > 1,
            &cluster.dir.plot(),
            &format!("{} success rate", run.run().name),
        )
    });
    match plotted {
        Ok(()) => eprintln!("l2e up: learning curve {}", cluster.dir.plot().display()),
        Err(e) => eprintln!("l2e up: no plot ({e:#})"),
    }
    eprintln!(
        "l2e up: stopped after {} environment steps and {} updates; resume with: l2e up --resume {}",
        progress.env_steps,
        progress.updates,
        cluster.dir.root.display()
    );
    Ok(())
}

/// Restarts every crashed service whose backoff has passed; true when one
/// was started again (services.json changes), an error naming the service,
/// its failures and its log's last lines when one is given up on.
fn restart_crashed(cluster: &mut Cluster) -> Result<bool> {
    let mut changed = false;
    for p in cluster.all() {
        let Some(status) = p.exited() else {
            continue;
        };
        if p.spec.role == "evaluator" && status.success() {
            continue;
        }
        match p.policy.on_exit(Instant::now()) {
            restart::Decision::Wait => {}
            restart::Decision::Backoff(delay) => eprintln!(
                "\nl2e up: {} exited ({status}); restarting it on {} in {:.1} s (failure {} of {} in a row; log {})",
                p.spec.instance,
                p.addr,
                delay.as_secs_f64(),
                p.policy.failures(),
                restart::MAX_FAILURES,
                p.spec.log.display()
            ),
            restart::Decision::GiveUp(failures) => {
                return Err(restart::GaveUp {
                    instance: p.spec.instance.clone(),
                    failures,
                    status: status.to_string(),
                    log: p.spec.log.display().to_string(),
                    reason: restart::failure_reason(&p.spec.log),
                    run_dir: String::new(),
                }
                .into());
            }
            restart::Decision::Restart => {
                if p.spec.role == "learner"
                    && let Some(ckpt) = cluster_ckpt(&p.spec)
                    && !p.spec.args.iter().any(|a| a == "--resume")
                {
                    p.spec.args.extend(["--resume".into(), ckpt]);
                }
                match p.restart(START_TIMEOUT) {
                    Ok(()) => changed = true,
                    Err(e) => eprintln!("l2e up: restarting {} failed: {e:#}", p.spec.instance),
                }
            }
        }
    }
    Ok(changed)
}

fn cluster_ckpt(spec: &Spec) -> Option<String> {
    let i = spec.args.iter().position(|a| a == "--checkpoint-dir")?;
    let dir = PathBuf::from(spec.args.get(i + 1)?);
    dir.join(l2e_core::formats::CHECKPOINT_FILE)
        .exists()
        .then(|| dir.display().to_string())
}

/// Drains in order: actors (their spools flush), the evaluator (after its
/// last evaluation when the step limit was reached), the learner
/// (checkpoint), the shards (log flush, snapshot), the planner.
fn drain(cluster: &mut Cluster, reached: bool, _tty: bool) {
    let grace = Duration::from_secs(60);
    for a in &mut cluster.actors {
        a.stop(grace);
    }
    let deadline = Instant::now() + Duration::from_secs(300);
    for e in &mut cluster.evaluators {
        if reached {
            // it stops by itself after a last evaluation at the step limit
            while e.exited().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(200));
            }
        }
        e.stop(grace);
    }
    cluster.learner.stop(grace);
    for s in &mut cluster.shards {
        s.stop(grace);
    }
    cluster.planner.stop(grace);
}
