//! Child service processes of `l2e up`: start a binary with its log file, read the address it bound, stop it with SIGTERM (then SIGKILL), restart it on the same address.

use anyhow::{Context, Result, bail};
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What a service is started with, kept so that it can be restarted.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Role name (planner, replay, learner, actor, evaluator).
    pub role: &'static str,
    /// Instance name, e.g. "replay-1"; also the log file's stem.
    pub instance: String,
    /// The binary.
    pub bin: PathBuf,
    /// Arguments other than `--listen`.
    pub args: Vec<String>,
    /// The address to listen on (`127.0.0.1:0` at first; the bound address on restart).
    pub listen: String,
    /// The log file.
    pub log: PathBuf,
}

/// A running service.
pub struct Proc {
    /// How it was started.
    pub spec: Spec,
    /// The bound address it printed.
    pub addr: String,
    /// The process.
    pub child: Child,
    /// Times it was restarted.
    pub restarts: u32,
    /// When to start it again after a crash, and when to give up.
    pub policy: super::restart::Restarts,
}

/// Makes `cmd` a supervised child: its own process group (a terminal's ctrl-c
/// reaches the supervisor only, which drains its children in order), SIGTERM
/// when the supervisor dies (so that none outlives it), and passive OpenMP
/// waiting unless the user chose otherwise (libgomp's spinning worker threads
/// starve the other processes of a local cluster: measured 2 instead of about
/// 200 updates/s with two clusters on 2 cores).
pub fn supervised(cmd: &mut Command) {
    cmd.process_group(0);
    if std::env::var_os("OMP_WAIT_POLICY").is_none() {
        cmd.env("OMP_WAIT_POLICY", "PASSIVE");
    }
    // SAFETY: prctl is async-signal-safe; it only sets the signal the child
    // gets when its parent dies.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
}

/// Starts `spec` and waits (up to `timeout`) for its `listening on ADDR` line.
pub fn start(spec: &Spec, timeout: Duration) -> Result<Proc> {
    let log = File::options()
        .create(true)
        .append(true)
        .open(&spec.log)
        .with_context(|| format!("opening log {}", spec.log.display()))?;
    let mut cmd = command(spec, &log)?;
    let mut child = cmd
        .spawn()
        .with_context(|| format!("starting {} ({})", spec.instance, spec.bin.display()))?;
    let stdout = child.stdout.take().context("child stdout")?;
    let first_line = forward_stdout(stdout, log);
    let addr = wait_for_address(spec, &mut child, &first_line, timeout)?;
    Ok(Proc {
        spec: spec.clone(),
        addr,
        child,
        restarts: 0,
        policy: super::restart::Restarts::new(&spec.instance, Instant::now()),
    })
}

/// The command of `spec`: its binary on its address with its flags, stderr
/// into `log`, without the `L2E_*` variables (the run's config.toml already
/// holds them), ended with its parent.
fn command(spec: &Spec, log: &File) -> Result<Command> {
    let mut cmd = Command::new(&spec.bin);
    cmd.arg("--listen")
        .arg(&spec.listen)
        .args(&spec.args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(log.try_clone()?);
    // the run's config.toml already holds every L2E_* override (applied once,
    // before the --set flags): a child applying them again would undo a --set
    for (name, _) in std::env::vars_os() {
        if name
            .to_str()
            .and_then(l2e_core::config::env_var_key)
            .is_some()
        {
            cmd.env_remove(&name);
        }
    }
    supervised(&mut cmd);
    Ok(cmd)
}

/// Copies the child's stdout into its log from a thread of its own; the
/// receiver gets the first line (the address line).
fn forward_stdout(
    stdout: std::process::ChildStdout,
    mut log: File,
) -> std::sync::mpsc::Receiver<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut reader = BufReader::new(stdout);
        let mut first = String::new();
        let _ = reader.read_line(&mut first);
        let _ = tx.send(first.clone());
        let _ = log.write_all(first.as_bytes());
        for line in reader.lines().map_while(|l| l.ok()) {
            let _ = writeln!(log, "{line}");
        }
    });
    rx
}

/// The address of `listening on ADDR`, the child's first line; the child is
/// killed (and the error names its log) when it says anything else, exits
/// or stays silent past `timeout`.
fn wait_for_address(
    spec: &Spec,
    child: &mut Child,
    first_line: &std::sync::mpsc::Receiver<String>,
    timeout: Duration,
) -> Result<String> {
    let deadline = Instant::now() + timeout;
    loop {
        match first_line.recv_timeout(Duration::from_millis(100)) {
            Ok(line) => {
                if let Some(addr) = line.trim().strip_prefix("listening on ") {
                    return Ok(addr.to_owned());
                }
                let _ = child.kill();
                let _ = child.wait();
                bail!(
                    "{} did not start (first line {:?}); see {}",
                    spec.instance,
                    line.trim(),
                    spec.log.display()
                );
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if let Some(status) = child.try_wait()? {
                    bail!(
                        "{} exited at start ({status}); see {}",
                        spec.instance,
                        spec.log.display()
                    );
                }
                if Instant::now() > deadline {
                    let _ = child.kill();
                    let _ = child.wait();
                    bail!(
                        "{} did not report its address within {timeout:?}; see {}",
                        spec.instance,
                        spec.log.display()
                    );
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                let status = child.wait()?;
                bail!(
                    "{} exited at start ({status}); see {}",
                    spec.instance,
                    spec.log.display()
                );
            }
        }
    }
}

impl Proc {
    /// Whether the process has exited (and how).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// SIGTERM, then waits up to `grace`; SIGKILL after that. Returns the exit status.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(s) = self.exited() {
            return Some(s);
        }
        signal(self.child.id(), libc::SIGTERM);
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        tracing::warn!(instance = %self.spec.instance, "did not drain in time; killing");
        let _ = self.child.kill();
        self.child.wait().ok()
    }

    /// Starts the service again on the address it had (its restart policy
    /// carries over; a failed start leaves the exited process in place).
    pub fn restart(&mut self, timeout: Duration) -> Result<()> {
        let mut spec = self.spec.clone();
        spec.listen = self.addr.clone();
        self.policy.starting(Instant::now());
        let mut fresh = start(&spec, timeout)?;
        fresh.restarts = self.restarts + 1;
        std::mem::swap(&mut fresh.policy, &mut self.policy);
        *self = fresh;
        Ok(())
    }
}

/// Sends `sig` to a process.
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) with a pid this process started; no memory is involved.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// The folder holding the service binaries: `--bin-dir`, else this binary's folder.
pub fn bin_dir(flag: Option<&Path>) -> Result<PathBuf> {
    match flag {
        Some(p) => Ok(p.to_path_buf()),
        None => Ok(std::env::current_exe()?
            .parent()
            .context("the l2e binary has no folder")?
            .to_path_buf()),
    }
}
