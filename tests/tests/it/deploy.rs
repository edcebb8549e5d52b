//! Deployment tests: the Kubernetes manifests (kustomize) render and pass schema
//! validation with the topology the architecture asks for, TLS and the token
//! switched on (Secrets from `l2e certs` and a token file, exec probes); the
//! compose file validates, shares shared memory with the learner and gives
//! every service the certificates of its one-shot `certs` service; the image
//! entrypoint maps roles to binaries and passes the TLS and token flags; the
//! image builds offline from the binaries this test run built and loads
//! libtorch; a compose cluster trains over TLS, answers status with the CA and
//! the token, and refuses plaintext, untrusting and tokenless clients.
//!
//! Tools: `kubectl` (kustomize), `docker` with compose (v2 plugin or v1
//! `docker-compose`), and Python tools installed by `scripts/py-tools.sh` into a
//! venv under the cache (kubernetes-validate, PyYAML). A missing tool fails the
//! test, naming the tool.
//!
//! The image and compose tests take a minute or two when the base image
//! exists (`deploy/base-image.sh` makes it once, about 80 s).

use anyhow::{Context, Result, bail, ensure};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The repository root.
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

fn deploy() -> PathBuf {
    repo().join("deploy")
}

/// Runs `cmd`, failing with its stderr when it exits non-zero.
fn run(cmd: &mut Command) -> Result<Output> {
    let shown = format!("{cmd:?}");
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("starting {shown} (is the tool installed?)"))?;
    if !out.status.success() {
        bail!(
            "{shown} failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(out)
}

fn stdout(cmd: &mut Command) -> Result<String> {
    Ok(String::from_utf8(run(cmd)?.stdout)?)
}

/// The bin directory of the Python tools' venv (made once by scripts/py-tools.sh).
fn py_tools() -> Result<&'static Path> {
    static BIN: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();
    let bin = BIN.get_or_init(|| {
        let out =
            stdout(Command::new("bash").arg(repo().join("scripts/py-tools.sh"))).map_err(|e| {
                format!(
                    "scripts/py-tools.sh could not install the Python tools (pip needs PyPI): {e:#}"
                )
            })?;
        let line = out.lines().last().unwrap_or_default().trim().to_owned();
        Ok(PathBuf::from(line))
    });
    match bin {
        Ok(p) => Ok(p.as_path()),
        Err(e) => bail!("{e}"),
    }
}

/// Every YAML document of `text` as JSON (null documents dropped), via PyYAML.
fn yaml_docs(text: &str) -> Result<Vec<Value>> {
    let py = py_tools()?.join("python");
    let mut child = Command::new(&py)
        .args([
            "-c",
            "import json, sys, yaml; print(json.dumps([d for d in yaml.safe_load_all(sys.stdin) if d is not None]))",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", py.display()))?;
    child
        .stdin
        .take()
        .expect("piped stdin")
        .write_all(text.as_bytes())?;
    let out = child.wait_with_output()?;
    ensure!(
        out.status.success(),
        "YAML parse failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    match serde_json::from_slice(&out.stdout)? {
        Value::Array(docs) => Ok(docs),
        other => bail!("expected a list of documents, got {other}"),
    }
}

// ---------------------------------------------------------------- Kubernetes

/// Kubernetes versions the manifests are validated against: the oldest we
/// claim, and kubernetes-validate's newest.
const K8S_VERSIONS: [&str; 2] = ["1.30.0", "1.37.0"];

/// The names deploy/README.md tells users to give `l2e certs` for Kubernetes:
/// every Service and shard name a client in the manifests dials.
const K8S_TLS_HOSTS: &str = "planner,*.replay.l2e,learner,evaluator";

/// The `l2e` binary of this test run's profile (`cargo build -p l2e` when the
/// run did not build it, as `cargo test -p l2e-tests` does not).
fn l2e_bin() -> Result<PathBuf> {
    static BIN: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();
    let bin = BIN.get_or_init(|| {
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .ok_or("test binary outside a target dir")?
            .to_path_buf();
        let bin = profile_dir.join("l2e");
        if !bin.exists() {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
            let mut c = Command::new(cargo);
            c.args(["build", "-p", "l2e", "--bin", "l2e"]);
            if profile_dir.file_name().is_some_and(|n| n == "release") {
                c.arg("--release");
            }
            run(c.current_dir(repo()).stderr(Stdio::inherit()))
                .map_err(|e| format!("building l2e for `l2e certs`: {e:#}"))?;
        }
        if bin.exists() {
            Ok(bin)
        } else {
            Err(format!(
                "{} missing after cargo build -p l2e",
                bin.display()
            ))
        }
    });
    match bin {
        Ok(p) => Ok(p.clone()),
        Err(e) => bail!("{e}"),
    }
}

/// A copy of deploy/k8s and deploy/configs with the files the Secrets are
/// generated from made as deploy/README.md says (`l2e certs`, a token file):
/// generated keys stay out of the tree. Made once per test binary.
fn k8s_tree() -> Result<&'static Path> {
    static TREE: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();
    let tree = TREE.get_or_init(|| {
        let make = || -> Result<PathBuf> {
            let root = std::env::temp_dir().join(format!("l2e-deploy-k8s-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&root);
            std::fs::create_dir_all(root.join("deploy"))?;
            for d in ["k8s", "configs"] {
                run(Command::new("cp")
                    .arg("-r")
                    .arg(deploy().join(d))
                    .arg(root.join("deploy")))?;
            }
            let base = root.join("deploy/k8s/base");
            // a stray copy of real secrets in the clone must not be what is tested
            let _ = std::fs::remove_dir_all(base.join("tls"));
            let _ = std::fs::remove_file(base.join("token"));
            run(Command::new(l2e_bin()?)
                .args(["certs", "--out"])
                .arg(base.join("tls"))
                .args(["--hosts", K8S_TLS_HOSTS]))?;
            std::fs::write(base.join("token"), "k8s-test-token\n")?;
            Ok(root)
        };
        make().map_err(|e| format!("{e:#}"))
    });
    match tree {
        Ok(p) => Ok(p.as_path()),
        Err(e) => bail!("making the Kubernetes secrets' files: {e}"),
    }
}

fn kustomize(dir: &str) -> Result<String> {
    stdout(
        Command::new("kubectl")
            .arg("kustomize")
            .arg(k8s_tree()?.join("deploy").join(dir)),
    )
}

/// Schema-validates rendered manifests (strict: unknown fields are errors).
fn validate_k8s(name: &str, rendered: &str) -> Result<()> {
    let dir = std::env::temp_dir().join(format!("l2e-deploy-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let file = dir.join(format!("{}.yaml", name.replace('/', "-")));
    std::fs::write(&file, rendered)?;
    for version in K8S_VERSIONS {
        run(Command::new(py_tools()?.join("kubernetes-validate"))
            .args(["--strict", "--quiet", "-k", version])
            .arg(&file))
        .with_context(|| format!("{name} against Kubernetes {version}"))?;
    }
    Ok(())
}

/// The rendered objects of one kustomization, by (kind, name without a generator hash).
struct Rendered {
    name: String,
    objects: Vec<Value>,
}

impl Rendered {
    fn load(dir: &str) -> Result<Self> {
        let text = kustomize(dir)?;
        validate_k8s(dir, &text)?;
        Ok(Rendered {
            name: dir.to_owned(),
            objects: yaml_docs(&text)?,
        })
    }

    fn find(&self, kind: &str, name: &str) -> Result<&Value> {
        self.objects
            .iter()
            .find(|o| o["kind"] == kind && o["metadata"]["name"] == name)
            .with_context(|| format!("{}: no {kind} {name}", self.name))
    }

    /// A generated ConfigMap (its name carries a content hash).
    fn config_map(&self, prefix: &str) -> Result<&Value> {
        self.generated("ConfigMap", prefix)
    }

    /// A generated object of `kind` whose name is `prefix-HASH`.
    fn generated(&self, kind: &str, prefix: &str) -> Result<&Value> {
        self.objects
            .iter()
            .find(|o| {
                o["kind"] == kind
                    && o["metadata"]["name"]
                        .as_str()
                        .is_some_and(|n| n.starts_with(&format!("{prefix}-")))
            })
            .with_context(|| format!("{}: no {kind} {prefix}-*", self.name))
    }

    /// The shard list the entrypoint makes of `--replay=auto` with this
    /// rendering's ConfigMaps (the entrypoint itself, run with stub binaries).
    fn shard_list(&self) -> Result<Vec<String>> {
        let overrides = self.config_map("l2e-overrides")?;
        let run_cm = self.config_map("l2e-run")?;
        let dir = std::env::temp_dir().join(format!(
            "l2e-deploy-shards-{}-{}",
            std::process::id(),
            self.name.replace('/', "-")
        ));
        let bin = stub_bins(&dir)?;
        let mut cmd = entrypoint_cmd("learner-x", &["learner", "--replay=auto"], &bin, &[]);
        for (cm, key) in [
            (overrides, "L2E_CLUSTER_REPLAY_SHARDS"),
            (run_cm, "L2E_SHARD_ENDPOINT"),
        ] {
            cmd.env(key, cm["data"][key].as_str().context(key)?);
        }
        let out = stdout(&mut cmd)?;
        std::fs::remove_dir_all(&dir).ok();
        let list = out
            .trim()
            .strip_prefix("l2e-learner --replay=")
            .with_context(|| format!("entrypoint printed {out:?}"))?;
        Ok(list.split(',').map(str::to_owned).collect())
    }

    fn workloads(&self) -> impl Iterator<Item = &Value> {
        self.objects
            .iter()
            .filter(|o| matches!(o["kind"].as_str(), Some("Deployment" | "StatefulSet")))
    }
}

fn container(workload: &Value) -> &Value {
    &workload["spec"]["template"]["spec"]["containers"][0]
}

fn args(workload: &Value) -> Vec<String> {
    container(workload)["args"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default()
}

/// The value of `--flag=value` in a workload's args.
fn flag(workload: &Value, flag: &str) -> Option<String> {
    let prefix = format!("{flag}=");
    args(workload)
        .into_iter()
        .find_map(|a| a.strip_prefix(&prefix).map(str::to_owned))
}

/// Every workload serves /metrics on 9464 and is annotated for Prometheus;
/// the network policy admits Prometheus to that port; the documented scrape
/// job sends the token.
fn check_k8s_metrics(r: &Rendered) -> Result<()> {
    let name = &r.name;
    for w in r.workloads() {
        let wname = w["metadata"]["name"].as_str().unwrap_or_default();
        ensure!(
            flag(w, "--metrics-listen").as_deref() == Some("0.0.0.0:9464"),
            "{name}/{wname}: no --metrics-listen=0.0.0.0:9464"
        );
        let ports = container(w)["ports"].as_array().context("ports")?;
        ensure!(
            ports
                .iter()
                .any(|p| p["name"] == "metrics" && p["containerPort"] == 9464),
            "{name}/{wname}: no metrics port: {ports:?}"
        );
        let a = &w["spec"]["template"]["metadata"]["annotations"];
        ensure!(
            a["prometheus.io/scrape"] == "true" && a["prometheus.io/port"] == "9464",
            "{name}/{wname}: not annotated for Prometheus: {a}"
        );
    }
    let policy = r.find("NetworkPolicy", "l2e-internal")?;
    let admits = policy["spec"]["ingress"]
        .as_array()
        .into_iter()
        .flatten()
        .any(|rule| {
            rule["ports"]
                .as_array()
                .into_iter()
                .flatten()
                .any(|p| p["port"] == 9464)
                && rule["from"].as_array().into_iter().flatten().any(|f| {
                    f["podSelector"]["matchLabels"]["app.kubernetes.io/name"] == "prometheus"
                })
        });
    ensure!(
        admits,
        "{name}: the network policy keeps Prometheus off port 9464"
    );
    let scrape = yaml_docs(&std::fs::read_to_string(
        deploy().join("k8s/prometheus-scrape.yml"),
    )?)?;
    let job = &scrape[0]["scrape_configs"][0];
    ensure!(
        job["authorization"]["credentials_file"].is_string()
            && job["kubernetes_sd_configs"][0]["role"] == "pod",
        "prometheus-scrape.yml: {job}"
    );
    Ok(())
}

/// What operators expect: disruption budgets, shards spread over nodes, and an
/// image tag that names a version (the workspace's), not `latest`.
fn check_k8s_operations(r: &Rendered) -> Result<()> {
    let name = &r.name;
    for (pdb, app) in [
        ("replay", "l2e-replay"),
        ("planner", "l2e-planner"),
        ("actor", "l2e-actor"),
    ] {
        let p = r.find("PodDisruptionBudget", pdb)?;
        ensure!(
            p["spec"]["selector"]["matchLabels"]["app.kubernetes.io/name"] == app
                && (p["spec"]["maxUnavailable"].is_string()
                    || p["spec"]["maxUnavailable"].is_u64()),
            "{name}: PodDisruptionBudget {pdb}: {p}"
        );
    }
    let replay = r.find("StatefulSet", "replay")?;
    let anti = &replay["spec"]["template"]["spec"]["affinity"]["podAntiAffinity"];
    ensure!(
        anti.to_string().contains("kubernetes.io/hostname")
            && anti.to_string().contains("l2e-replay"),
        "{name}: replay shards are not spread over nodes: {anti}"
    );
    let cargo = std::fs::read_to_string(repo().join("Cargo.toml"))?;
    let version = cargo
        .lines()
        .find_map(|l| l.strip_prefix("version = \"")?.strip_suffix('"'))
        .context("workspace version")?;
    for w in r.workloads() {
        let image = container(w)["image"].as_str().unwrap_or_default();
        ensure!(
            image.ends_with(&format!(":{version}")),
            "{name}/{}: image {image} does not name version {version}",
            w["metadata"]["name"]
        );
    }
    Ok(())
}

fn check_k8s(r: &Rendered, gpu: bool, actors: u64, config_file: &str) -> Result<()> {
    let name = &r.name;
    // Namespace and configs: the ConfigMap holds deploy/configs verbatim.
    r.find("Namespace", "l2e")?;
    let configs = r.config_map("l2e-configs")?;
    let smoke = std::fs::read_to_string(deploy().join("configs/maze-smoke.toml"))?;
    ensure!(
        configs["data"]["maze-smoke.toml"] == smoke.as_str(),
        "{name}: l2e-configs does not hold deploy/configs/maze-smoke.toml verbatim"
    );
    let run_cm = r.config_map("l2e-run")?;
    ensure!(
        run_cm["data"]["CONFIG_FILE"] == config_file,
        "{name}: CONFIG_FILE is {}, expected {config_file}",
        run_cm["data"]["CONFIG_FILE"]
    );
    ensure!(
        configs["data"][config_file].is_string(),
        "{name}: {config_file} is not in l2e-configs"
    );
    let overrides = r.config_map("l2e-overrides")?;
    let shards: u64 = overrides["data"]["L2E_CLUSTER_REPLAY_SHARDS"]
        .as_str()
        .context("L2E_CLUSTER_REPLAY_SHARDS")?
        .parse()?;

    check_k8s_metrics(r)?;
    check_k8s_operations(r)?;

    // Planner: Deployment behind a Service.
    r.find("Deployment", "planner")?;
    r.find("Service", "planner")?;

    // Replay: StatefulSet with a volume per shard, headless Service, shard = ordinal.
    let replay = r.find("StatefulSet", "replay")?;
    ensure!(
        replay["spec"]["replicas"] == shards,
        "{name}: replay replicas != cluster.replay_shards ({shards})"
    );
    ensure!(replay["spec"]["serviceName"] == "replay");
    let vct = replay["spec"]["volumeClaimTemplates"]
        .as_array()
        .context("replay has no volumeClaimTemplates")?;
    ensure!(
        vct.len() == 1 && vct[0]["metadata"]["name"] == "data",
        "{name}: replay volumeClaimTemplates: {vct:?}"
    );
    let mounts = container(replay)["volumeMounts"]
        .as_array()
        .context("mounts")?;
    let data_dir = flag(replay, "--data-dir").context("replay --data-dir")?;
    ensure!(
        mounts
            .iter()
            .any(|m| m["name"] == "data" && m["mountPath"] == data_dir.as_str()),
        "{name}: the shard volume is not mounted at --data-dir {data_dir}"
    );
    ensure!(flag(replay, "--shard").as_deref() == Some("auto"));
    let headless = r.find("Service", "replay")?;
    ensure!(
        headless["spec"]["clusterIP"] == "None",
        "{name}: replay Service is not headless"
    );

    // Every client takes the shard list from the one count (`--replay=auto`,
    // expanded by the entrypoint from its ConfigMaps), and the list names
    // every shard's pod behind the headless Service, in order.
    for (kind, w) in [
        ("Deployment", "learner"),
        ("StatefulSet", "actor"),
        ("Deployment", "evaluator"),
    ] {
        let obj = r.find(kind, w)?;
        ensure!(
            flag(obj, "--replay").as_deref() == Some("auto"),
            "{name}: {w} --replay is not auto"
        );
        let from: BTreeSet<String> = container(obj)["envFrom"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|e| e["configMapRef"]["name"].as_str())
            .map(|n| n.rsplit_once('-').map_or(n, |(p, _)| p).to_owned())
            .collect();
        ensure!(
            from.contains("l2e-run") && from.contains("l2e-overrides"),
            "{name}: {w} does not read l2e-run and l2e-overrides: {from:?}"
        );
    }
    let namespace = replay["metadata"]["namespace"]
        .as_str()
        .context("namespace")?;
    let expected_replay: Vec<String> = (0..shards)
        .map(|i| format!("replay-{i}.replay.{namespace}:50061"))
        .collect();
    ensure!(
        r.shard_list()? == expected_replay,
        "{name}: --replay=auto gives {:?}, expected {expected_replay:?}",
        r.shard_list()?
    );
    // The planner's Service is headless: its name resolves to every replica,
    // over which actors balance their calls.
    ensure!(
        r.find("Service", "planner")?["spec"]["clusterIP"] == "None",
        "{name}: the planner Service is not headless"
    );

    // Learner: GPU limit (or none), checkpoints on a PVC, gRPC-only weights.
    let learner = r.find("Deployment", "learner")?;
    let limits = &container(learner)["resources"]["limits"];
    if gpu {
        ensure!(
            limits["nvidia.com/gpu"] == 1,
            "{name}: learner has no nvidia.com/gpu: 1 limit"
        );
        ensure!(overrides["data"]["L2E_SAC_DEVICE"] == "cuda");
    } else {
        ensure!(
            limits.get("nvidia.com/gpu").is_none(),
            "{name}: learner asks for a GPU"
        );
        ensure!(
            learner["spec"]["template"]["spec"]
                .get("tolerations")
                .is_none()
        );
        ensure!(overrides["data"]["L2E_SAC_DEVICE"] == "cpu");
    }
    let ckpt = flag(learner, "--checkpoint-dir").context("learner --checkpoint-dir")?;
    let claim = learner["spec"]["template"]["spec"]["volumes"]
        .as_array()
        .into_iter()
        .flatten()
        .find_map(|v| v["persistentVolumeClaim"]["claimName"].as_str())
        .context("learner has no PVC volume")?;
    r.find("PersistentVolumeClaim", claim)?;
    ensure!(
        container(learner)["volumeMounts"]
            .as_array()
            .into_iter()
            .flatten()
            .any(|m| m["mountPath"] == ckpt.as_str()),
        "{name}: nothing mounted at --checkpoint-dir {ckpt}"
    );
    ensure!(args(learner).contains(&"--no-shm".to_owned()));
    r.find("Service", "learner")?;

    // Actors: spread over nodes, weights over gRPC, ids from pod names, and
    // shards from their ordinals (a StatefulSet, in parallel, with its headless Service).
    let actor = r.find("StatefulSet", "actor")?;
    ensure!(
        actor["spec"]["replicas"] == actors,
        "{name}: actor replicas"
    );
    ensure!(flag(actor, "--weights").as_deref() == Some("grpc://learner:50071"));
    ensure!(flag(actor, "--id").as_deref() == Some("auto"));
    ensure!(
        flag(actor, "--shard").as_deref() == Some("auto"),
        "{name}: actors do not take their shard from the ordinal"
    );
    ensure!(
        actor["spec"]["podManagementPolicy"] == "Parallel"
            && actor["spec"]["serviceName"] == "actor",
        "{name}: actor StatefulSet {}",
        actor["spec"]
    );
    ensure!(r.find("Service", "actor")?["spec"]["clusterIP"] == "None");
    let spread = &actor["spec"]["template"]["spec"]["topologySpreadConstraints"][0];
    ensure!(
        spread["topologyKey"] == "kubernetes.io/hostname",
        "{name}: actors are not spread over nodes"
    );

    // Evaluator: the evaluator role, a curve on a volume.
    let evaluator = r.find("Deployment", "evaluator")?;
    ensure!(args(evaluator).first().map(String::as_str) == Some("evaluator"));
    ensure!(flag(evaluator, "--weights").as_deref() == Some("grpc://learner:50071"));
    ensure!(flag(evaluator, "--curve").is_some());

    // Every workload: native gRPC probes on its serving port, the configs
    // mounted, the config file and overrides from the generated ConfigMaps.
    let generated: BTreeSet<&str> = r
        .objects
        .iter()
        .filter(|o| o["kind"] == "ConfigMap")
        .filter_map(|o| o["metadata"]["name"].as_str())
        .collect();
    let mut roles = BTreeSet::new();
    for w in r.workloads() {
        let wname = w["metadata"]["name"].as_str().unwrap_or("?");
        let c = container(w);
        let port = &c["ports"][0]["containerPort"];
        ensure!(port.is_u64(), "{name}: {wname} has no container port");
        // Exec probes through the entrypoint's TLS- and token-aware `health`
        // (native gRPC probes cannot do TLS), with time for its 3 s timeout.
        let health = serde_json::json!([
            "/usr/local/bin/l2e-entrypoint",
            "health",
            format!("127.0.0.1:{port}")
        ]);
        for probe in ["readinessProbe", "livenessProbe", "startupProbe"] {
            ensure!(
                c[probe]["exec"]["command"] == health && c[probe].get("grpc").is_none(),
                "{name}: {wname} {probe} is not the entrypoint's health on port {port}: {}",
                c[probe]
            );
            ensure!(
                c[probe]["timeoutSeconds"].as_u64().is_some_and(|t| t >= 4),
                "{name}: {wname} {probe} times out before `health` does"
            );
        }
        check_k8s_security(r, w)?;
        ensure!(
            flag(w, "--listen").is_some_and(|l| l.ends_with(&format!(":{port}"))),
            "{name}: {wname} does not listen on its container port {port}"
        );
        ensure!(flag(w, "--config").as_deref() == Some("/etc/l2e/configs/$(CONFIG_FILE)"));
        let env_from: Vec<&str> = c["envFrom"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|e| e["configMapRef"]["name"].as_str())
            .collect();
        ensure!(env_from.len() == 2, "{name}: {wname} envFrom {env_from:?}");
        for cm in env_from {
            ensure!(
                generated.contains(cm),
                "{name}: {wname} refers to a missing ConfigMap {cm}"
            );
        }
        let volumes = w["spec"]["template"]["spec"]["volumes"]
            .as_array()
            .context("volumes")?;
        let configs_volume = volumes
            .iter()
            .find(|v| v["name"] == "configs")
            .context("configs volume")?;
        let cm = configs_volume["configMap"]["name"]
            .as_str()
            .unwrap_or_default();
        ensure!(
            generated.contains(cm),
            "{name}: {wname} mounts a missing ConfigMap {cm}"
        );
        ensure!(
            w["spec"]["template"]["metadata"]["labels"]["app.kubernetes.io/part-of"] == "l2e",
            "{name}: {wname} pods lack the part-of label the NetworkPolicy admits"
        );
        roles.insert(args(w).first().cloned().unwrap_or_default());
    }
    let expected: BTreeSet<String> = ["planner", "replay", "learner", "actor", "evaluator"]
        .map(str::to_owned)
        .into();
    ensure!(roles == expected, "{name}: roles {roles:?}");
    Ok(())
}

/// The TLS Secret (`l2e certs`' three files, verbatim) and the token Secret
/// (required) of a workload: TLS mounted read-only at L2E_TLS_DIR, the token
/// in L2E_TOKEN, and every service its clients dial named in the certificate.
fn check_k8s_security(r: &Rendered, w: &Value) -> Result<()> {
    let name = &r.name;
    let wname = w["metadata"]["name"].as_str().unwrap_or("?");
    let c = container(w);
    let tls = r.generated("Secret", "l2e-tls")?;
    ensure!(
        tls["type"] == "kubernetes.io/tls",
        "{name}: l2e-tls type {}",
        tls["type"]
    );
    let keys: BTreeSet<&str> = tls["data"]
        .as_object()
        .context("l2e-tls data")?
        .keys()
        .map(String::as_str)
        .collect();
    ensure!(
        keys == BTreeSet::from(["ca.crt", "tls.crt", "tls.key"]),
        "{name}: l2e-tls keys {keys:?}"
    );
    let files = k8s_tree()?.join("deploy/k8s/base/tls");
    for key in keys {
        let b64 = stdout(Command::new("base64").arg("-w0").arg(files.join(key)))?;
        let rendered: String = tls["data"][key]
            .as_str()
            .unwrap_or_default()
            .split_whitespace()
            .collect();
        ensure!(
            rendered == b64.trim(),
            "{name}: l2e-tls {key} is not the file `l2e certs` wrote"
        );
    }
    let token = r.generated("Secret", "l2e-token")?;
    ensure!(
        token["data"]["token"].is_string(),
        "{name}: l2e-token has no key token"
    );

    let envs = c["env"].as_array().context("env")?;
    let env = |k: &str| envs.iter().find(|e| e["name"] == k);
    let tls_dir = env("L2E_TLS_DIR")
        .and_then(|e| e["value"].as_str())
        .with_context(|| format!("{name}: {wname} has no L2E_TLS_DIR"))?;
    let volume = w["spec"]["template"]["spec"]["volumes"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|v| v["secret"]["secretName"] == tls["metadata"]["name"])
        .with_context(|| format!("{name}: {wname} does not mount the TLS Secret"))?;
    ensure!(
        volume["secret"]["optional"] != true,
        "{name}: {wname}: the TLS Secret is optional"
    );
    ensure!(
        c["volumeMounts"]
            .as_array()
            .into_iter()
            .flatten()
            .any(|m| m["name"] == volume["name"]
                && m["mountPath"] == tls_dir
                && m["readOnly"] == true),
        "{name}: {wname} does not mount the TLS Secret read-only at L2E_TLS_DIR {tls_dir}"
    );
    let token_ref = &env("L2E_TOKEN")
        .with_context(|| format!("{name}: {wname} has no L2E_TOKEN"))?["valueFrom"]["secretKeyRef"];
    ensure!(
        token_ref["name"] == token["metadata"]["name"]
            && token_ref["key"] == "token"
            && token_ref["optional"] != true,
        "{name}: {wname} L2E_TOKEN is not the required l2e-token Secret: {token_ref}"
    );

    // Clients verify the certificate for the host they dial.
    let hosts: BTreeSet<&str> = K8S_TLS_HOSTS.split(',').collect();
    let mut dialled = Vec::new();
    for f in ["--planner", "--replay", "--weights"] {
        if let Some(mut v) = flag(w, f) {
            if f == "--replay" && v == "auto" {
                v = r.shard_list()?.join(",");
            }
            dialled.extend(v.split(',').map(|e| {
                let e = e.strip_prefix("grpc://").unwrap_or(e);
                e.rsplit_once(':').map_or(e, |(h, _)| h).to_owned()
            }));
        }
    }
    for h in dialled {
        // a wildcard matches exactly one leading label (RFC 6125, as rustls does)
        let wildcard = h.split_once('.').map(|(_, rest)| format!("*.{rest}"));
        ensure!(
            hosts.contains(h.as_str()) || wildcard.is_some_and(|w| hosts.contains(w.as_str())),
            "{name}: {wname} dials {h}, which the certificate (--hosts {K8S_TLS_HOSTS}) does not name"
        );
    }
    Ok(())
}

#[test]
fn k8s_secrets_are_required_documented_and_kept_out_of_git() -> Result<()> {
    // The README's commands make exactly the files the kustomization reads.
    let readme = std::fs::read_to_string(deploy().join("README.md"))?;
    let certs = format!("l2e certs --out deploy/k8s/base/tls --hosts '{K8S_TLS_HOSTS}'");
    ensure!(
        readme.contains(&certs),
        "deploy/README.md does not say `{certs}`"
    );
    ensure!(
        readme.contains("deploy/k8s/base/token"),
        "deploy/README.md does not say where the token file goes"
    );
    // Without the token file (or the certificates) nothing renders: the Secrets are required.
    let tree = k8s_tree()?;
    for (missing, what) in [("token", "token"), ("tls/tls.key", "tls.key")] {
        let copy = std::env::temp_dir().join(format!(
            "l2e-deploy-k8s-missing-{}-{what}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&copy);
        run(Command::new("cp").arg("-r").arg(tree).arg(&copy))?;
        std::fs::remove_file(copy.join("deploy/k8s/base").join(missing))?;
        let out = Command::new("kubectl")
            .arg("kustomize")
            .arg(copy.join("deploy/k8s/overlays/cpu"))
            .output()?;
        std::fs::remove_dir_all(&copy).ok();
        ensure!(
            !out.status.success() && String::from_utf8_lossy(&out.stderr).contains(what),
            "rendering without {missing} did not fail naming it: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // Generated keys and tokens in the clone are ignored by git.
    for path in ["deploy/k8s/base/tls/tls.key", "deploy/k8s/base/token"] {
        let ignored = Command::new("git")
            .args(["check-ignore", "-q", path])
            .current_dir(repo())
            .status()?;
        ensure!(ignored.success(), "{path} is not ignored by git");
    }
    Ok(())
}

#[test]
fn k8s_base_and_overlays_render_validate_and_hold_the_topology() -> Result<()> {
    let start = Instant::now();
    check_k8s(&Rendered::load("k8s/base")?, true, 4, "maze-smoke.toml")?;
    check_k8s(
        &Rendered::load("k8s/overlays/cpu")?,
        false,
        2,
        "maze-smoke.toml",
    )?;
    check_k8s(
        &Rendered::load("k8s/overlays/paper-maze")?,
        true,
        16,
        "maze.toml",
    )?;
    println!(
        "k8s manifests checked in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The shard count is one setting: an overlay that changes only
/// L2E_CLUSTER_REPLAY_SHARDS (as deploy/README.md shows) gets that many shard
/// pods and every client's list names each of them.
#[test]
fn k8s_shard_count_is_one_setting() -> Result<()> {
    let overlay = k8s_tree()?.join("deploy/k8s/overlays/three-shards");
    std::fs::create_dir_all(&overlay)?;
    std::fs::write(
        overlay.join("kustomization.yaml"),
        "resources: [../cpu]\n\
         configMapGenerator:\n  - name: l2e-overrides\n    behavior: merge\n    \
         literals: [L2E_CLUSTER_REPLAY_SHARDS=3]\n\
         components: [../../components/shard-count]\n",
    )?;
    let r = Rendered::load("k8s/overlays/three-shards")?;
    ensure!(
        r.find("StatefulSet", "replay")?["spec"]["replicas"] == 3,
        "three-shards: replay replicas {}",
        r.find("StatefulSet", "replay")?["spec"]["replicas"]
    );
    ensure!(r.shard_list()?.len() == 3);
    check_k8s(&r, false, 2, "maze-smoke.toml")
}

// ---------------------------------------------------------------- compose

/// `docker compose` (v2 plugin) when present, else `docker-compose` (v1).
fn compose() -> Command {
    static V2: OnceLock<bool> = OnceLock::new();
    let v2 = *V2.get_or_init(|| {
        Command::new("docker")
            .args(["compose", "version"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    });
    let mut cmd = if v2 {
        let mut c = Command::new("docker");
        c.arg("compose");
        c
    } else {
        Command::new("docker-compose")
    };
    cmd.current_dir(deploy());
    cmd
}

/// `docker compose config` of the given files, as JSON.
fn compose_config(files: &[&str]) -> Result<Value> {
    let mut cmd = compose();
    for f in files {
        cmd.arg("-f").arg(f);
    }
    let text = stdout(cmd.arg("config"))?;
    yaml_docs(&text)?
        .into_iter()
        .next()
        .context("empty compose config")
}

/// A compose size (`1gb`, `512m`, bytes) in bytes.
fn size_bytes(v: &Value) -> Result<u64> {
    if let Some(n) = v.as_u64() {
        return Ok(n);
    }
    let s = v.as_str().context("size")?.to_ascii_lowercase();
    let digits: String = s.chars().take_while(char::is_ascii_digit).collect();
    let n: u64 = digits.parse().with_context(|| format!("size {s}"))?;
    let unit = s[digits.len()..].trim_end_matches('b');
    Ok(n * match unit {
        "" => 1,
        "k" => 1 << 10,
        "m" => 1 << 20,
        "g" => 1 << 30,
        other => bail!("unit {other} in {s}"),
    })
}

/// Volume mounts of a compose service as (target -> source).
fn mounts(service: &Value) -> BTreeMap<String, String> {
    service["volumes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| match v {
            Value::String(s) => {
                let mut parts = s.split(':');
                let source = parts.next()?.to_owned();
                Some((parts.next()?.to_owned(), source))
            }
            obj => Some((
                obj["target"].as_str()?.to_owned(),
                obj["source"].as_str().unwrap_or_default().to_owned(),
            )),
        })
        .collect()
}

fn command(service: &Value) -> Vec<String> {
    service["command"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v.as_str().map(str::to_owned))
        .collect()
}

fn env(service: &Value, key: &str) -> Option<String> {
    match &service["environment"] {
        Value::Object(m) => m.get(key).and_then(|v| v.as_str().map(str::to_owned)),
        Value::Array(a) => a.iter().find_map(|e| {
            e.as_str()?
                .strip_prefix(&format!("{key}="))
                .map(str::to_owned)
        }),
        _ => None,
    }
}

/// Every l2e role serves /metrics on 9464, and the Prometheus service's
/// configuration scrapes each of them with the token (actors by DNS).
fn check_compose_prometheus(services: &serde_json::Map<String, Value>) -> Result<()> {
    for (name, s) in services
        .iter()
        .filter(|(n, _)| *n != "certs" && *n != "prometheus")
    {
        ensure!(
            command(s).contains(&"--metrics-listen=0.0.0.0:9464".to_owned()),
            "{name}: no --metrics-listen=0.0.0.0:9464"
        );
    }
    let prom = &services["prometheus"];
    ensure!(
        env(prom, "L2E_TOKEN").is_some_and(|t| !t.is_empty()),
        "prometheus: no L2E_TOKEN"
    );
    let text = std::fs::read_to_string(deploy().join("prometheus/prometheus.yml"))?;
    let config = yaml_docs(&text)?.remove(0);
    let jobs = config["scrape_configs"]
        .as_array()
        .context("scrape_configs")?;
    let mut targets = BTreeSet::new();
    for job in jobs {
        ensure!(
            job["authorization"]["credentials_file"] == "/tmp/l2e-token",
            "job {} scrapes without the token",
            job["job_name"]
        );
        for sc in job["static_configs"].as_array().into_iter().flatten() {
            for t in sc["targets"].as_array().into_iter().flatten() {
                targets.insert(t.as_str().unwrap_or_default().to_owned());
            }
        }
        for sd in job["dns_sd_configs"].as_array().into_iter().flatten() {
            for n in sd["names"].as_array().into_iter().flatten() {
                targets.insert(format!("{}:{}", n.as_str().unwrap_or_default(), sd["port"]));
            }
        }
    }
    for name in services
        .keys()
        .filter(|n| *n != "certs" && *n != "prometheus")
    {
        ensure!(
            targets.contains(&format!("{name}:9464")),
            "Prometheus does not scrape {name}: {targets:?}"
        );
    }
    Ok(())
}

#[test]
fn compose_file_validates_with_health_checks_and_shared_memory() -> Result<()> {
    let c = compose_config(&["docker-compose.yml"])?;
    let services = c["services"].as_object().context("services")?;
    let names: BTreeSet<&str> = services.keys().map(String::as_str).collect();
    let expected: BTreeSet<&str> = [
        "certs",
        "planner",
        "replay-0",
        "replay-1",
        "learner",
        "actor",
        "evaluator",
        "prometheus",
    ]
    .into();
    ensure!(names == expected, "services {names:?}");
    check_compose_prometheus(services)?;
    // the l2e roles, below: every service but the one-shot certs and Prometheus
    let services: serde_json::Map<String, Value> = services
        .iter()
        .filter(|(n, _)| *n != "prometheus")
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let services = &services;

    // TLS: the one-shot `certs` service writes the certificates for every
    // service name into the `tls` volume, only when none are there yet.
    let volumes = c["volumes"].as_object().context("volumes")?;
    let certs = &services["certs"];
    let tls_volume = mounts(certs)
        .get("/tls")
        .cloned()
        .context("certs: nothing mounted at /tls")?;
    ensure!(
        volumes.contains_key(&tls_volume),
        "certs: {tls_volume} is not a named volume"
    );
    let script = command(certs).join(" ");
    ensure!(
        script.contains("[ -e /tls/tls.crt ]") && script.contains("l2e certs --out /tls"),
        "certs does not make the certificates only when absent: {script}"
    );
    let hosts: BTreeSet<&str> = script
        .split_once("--hosts ")
        .and_then(|(_, rest)| rest.split([' ', ';']).next())
        .context("certs: no --hosts")?
        .split(',')
        .collect();
    for name in services.keys().filter(|n| *n != "certs") {
        ensure!(
            hosts.contains(name.as_str()),
            "the certificate does not name the service {name}: {hosts:?}"
        );
    }
    ensure!(
        certs["restart"] == "no" && env(certs, "L2E_TLS_DIR").is_none(),
        "certs: restart {} / L2E_TLS_DIR set",
        certs["restart"]
    );

    let smoke = deploy().join("configs/maze-smoke.toml");
    for (name, s) in services.iter().filter(|(n, _)| *n != "certs") {
        // One image for all roles, chosen by the command's first word.
        ensure!(s["image"].is_string(), "{name}: no image");
        let role = command(s).first().cloned().unwrap_or_default();
        ensure!(
            name.starts_with(&role),
            "{name}: command starts with {role:?}"
        );
        // Health check through the entrypoint's gRPC health probe on the listen port.
        let test = s["healthcheck"]["test"].as_array().context("healthcheck")?;
        let listen = command(s)
            .iter()
            .find_map(|a| a.strip_prefix("--listen=0.0.0.0:").map(str::to_owned))
            .with_context(|| format!("{name}: no --listen=0.0.0.0:PORT"))?;
        ensure!(
            test.iter().any(|t| t == "health")
                && test
                    .iter()
                    .any(|t| *t == format!("127.0.0.1:{listen}").as_str()),
            "{name}: healthcheck {test:?} does not probe port {listen}"
        );
        // The smoke config mounted where --config points.
        let m = mounts(s);
        ensure!(
            m.get("/etc/l2e/config.toml").map(PathBuf::from) == Some(smoke.clone()),
            "{name}: config mount {:?}",
            m.get("/etc/l2e/config.toml")
        );
        ensure!(command(s).contains(&"--config=/etc/l2e/config.toml".to_owned()));
        ensure!(
            env(s, "L2E_CLUSTER_REPLAY_SHARDS").as_deref() == Some("2"),
            "{name}: cluster.replay_shards override"
        );
        ensure!(
            env(s, "L2E_TOKEN").is_some_and(|t| !t.is_empty()),
            "{name}: no shared token L2E_TOKEN"
        );
        // TLS on: the certificates mounted read-only where L2E_TLS_DIR points,
        // after the certs service made them.
        let tls_dir = env(s, "L2E_TLS_DIR").with_context(|| format!("{name}: no L2E_TLS_DIR"))?;
        let tls_mount = s["volumes"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|v| {
                v["target"] == tls_dir.as_str()
                    || v.as_str()
                        .is_some_and(|v| v.contains(&format!(":{tls_dir}")))
            })
            .with_context(|| format!("{name}: nothing mounted at L2E_TLS_DIR {tls_dir}"))?;
        ensure!(
            mounts(s).get(&tls_dir) == Some(&tls_volume)
                && (tls_mount["read_only"] == true
                    || tls_mount.as_str().is_some_and(|v| v.ends_with(":ro"))),
            "{name}: the tls volume is not mounted read-only at {tls_dir}: {tls_mount}"
        );
        ensure!(
            s["depends_on"]["certs"]["condition"] == "service_completed_successfully",
            "{name} does not wait for the certs service: {}",
            s["depends_on"]
        );
    }

    // Each shard has its own named volume at its --data-dir.
    for shard in ["replay-0", "replay-1"] {
        let s = &services[shard];
        let dir = command(s)
            .iter()
            .find_map(|a| a.strip_prefix("--data-dir=").map(str::to_owned))
            .context("--data-dir")?;
        let source = mounts(s)
            .get(&dir)
            .cloned()
            .context("no volume at --data-dir")?;
        ensure!(
            volumes.contains_key(&source),
            "{shard}: {source} is not a named volume"
        );
        ensure!(command(s).contains(&format!("--shard={}", &shard[7..])));
    }

    // The learner owns the IPC namespace with room for iceoryx2's segments;
    // actors and the evaluator join it and share its /tmp/iceoryx2.
    let learner = &services["learner"];
    ensure!(
        learner["ipc"] == "shareable",
        "learner ipc {}",
        learner["ipc"]
    );
    let shm = size_bytes(&learner["shm_size"])?;
    ensure!(shm >= 256 << 20, "learner shm_size {shm} < 256 MiB");
    let iox = mounts(learner)
        .get("/tmp/iceoryx2")
        .cloned()
        .context("learner /tmp/iceoryx2")?;
    ensure!(volumes.contains_key(&iox));
    for name in ["actor", "evaluator"] {
        let s = &services[name];
        ensure!(s["ipc"] == "service:learner", "{name} ipc {}", s["ipc"]);
        ensure!(
            mounts(s).get("/tmp/iceoryx2") == Some(&iox),
            "{name} does not share the learner's /tmp/iceoryx2"
        );
        ensure!(command(s).contains(&"--weights=shm".to_owned()));
        ensure!(
            s["depends_on"]["learner"]["condition"] == "service_healthy",
            "{name} does not wait for a healthy learner"
        );
    }
    // Scalable actors: no fixed name or host port, ids from the host name.
    let actor = &services["actor"];
    ensure!(actor.get("container_name").is_none());
    ensure!(command(actor).contains(&"--id=auto".to_owned()));
    for p in actor["ports"].as_array().into_iter().flatten() {
        let published = match p {
            Value::String(s) => s.matches(':').count() == 2 && s.contains("::"),
            obj => obj.get("published").is_none_or(|v| v.is_null() || v == ""),
        };
        ensure!(published, "actor publishes a fixed host port: {p}");
    }
    ensure!(
        mounts(&services["learner"]).contains_key("/var/lib/l2e/checkpoints"),
        "learner checkpoints volume"
    );
    ensure!(mounts(&services["evaluator"]).contains_key("/var/lib/l2e/curves"));

    // The GPU override reserves one NVIDIA GPU for the learner only.
    let g = compose_config(&["docker-compose.yml", "docker-compose.gpu.yml"])?;
    let dev = &g["services"]["learner"]["deploy"]["resources"]["reservations"]["devices"][0];
    ensure!(
        dev["driver"] == "nvidia" && dev["capabilities"][0] == "gpu",
        "gpu reservation {dev}"
    );
    ensure!(env(&g["services"]["learner"], "L2E_SAC_DEVICE").as_deref() == Some("cuda"));
    ensure!(g["services"]["actor"].get("deploy").is_none());
    Ok(())
}

// ---------------------------------------------------------------- entrypoint

/// The entrypoint with stub binaries in `dir`, the security variables unset
/// unless `env` sets them.
fn entrypoint_cmd(hostname: &str, args: &[&str], dir: &Path, env: &[(&str, &Path)]) -> Command {
    let mut c = Command::new("bash");
    c.arg(deploy().join("entrypoint.sh"))
        .args(args)
        .env("L2E_BIN_DIR", dir)
        .env("HOSTNAME", hostname);
    for k in [
        "L2E_TLS_DIR",
        "L2E_TOKEN_FILE",
        "L2E_TLS_DOMAIN",
        "STUB_LOG",
    ] {
        c.env_remove(k);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

/// The entrypoint, run with stub binaries that print their name and arguments.
fn entrypoint(hostname: &str, args: &[&str], dir: &Path) -> Result<String> {
    let out = stdout(&mut entrypoint_cmd(hostname, args, dir, &[]))?;
    Ok(out.trim().to_owned())
}

/// Stub binaries in `dir/bin` that print their name and arguments (and
/// append them to $STUB_LOG when set: `health` discards stdout).
fn stub_bins(dir: &Path) -> Result<PathBuf> {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin)?;
    for b in [
        "l2e",
        "l2e-planner",
        "l2e-replay",
        "l2e-learner",
        "l2e-actor",
    ] {
        let path = bin.join(b);
        std::fs::write(
            &path,
            "#!/bin/sh\necho \"$(basename \"$0\") $*\"\n[ -z \"$STUB_LOG\" ] || echo \"$(basename \"$0\") $*\" >>\"$STUB_LOG\"\n",
        )?;
        run(Command::new("chmod").arg("+x").arg(&path))?;
    }
    Ok(bin)
}

#[test]
fn entrypoint_passes_tls_and_token_flags_and_fails_without_the_material() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("l2e-entrypoint-tls-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bin = stub_bins(&dir)?;
    let tls = dir.join("tls");
    std::fs::create_dir_all(&tls)?;
    for f in ["tls.crt", "tls.key", "ca.crt"] {
        std::fs::write(tls.join(f), b"pem")?;
    }
    let token = dir.join("token");
    std::fs::write(&token, "t0k\n")?;
    let t = tls.display();
    let server = format!(
        "--tls-cert {t}/tls.crt --tls-key {t}/tls.key --tls-ca {t}/ca.crt --token-file {}",
        token.display()
    );
    let client = format!("--tls-ca {t}/ca.crt --token-file {}", token.display());
    let on: &[(&str, &Path)] = &[("L2E_TLS_DIR", &tls), ("L2E_TOKEN_FILE", &token)];
    let e = |host: &str, args: &[&str]| -> Result<String> {
        Ok(stdout(&mut entrypoint_cmd(host, args, &bin, on))?
            .trim()
            .to_owned())
    };

    // every server (each is also a client of the others) gets all of it
    assert_eq!(
        e("h", &["planner", "--listen=x"])?,
        format!("l2e-planner --listen=x {server}")
    );
    assert_eq!(
        e("replay-1", &["replay", "--shard=auto"])?,
        format!("l2e-replay --shard 1 {server}")
    );
    assert_eq!(
        e("l", &["learner", "--replay", "r:1"])?,
        format!("l2e-learner --replay r:1 {server}")
    );
    assert_eq!(e("a1", &["actor"])?, format!("l2e-actor --id a1 {server}"));
    assert_eq!(
        e("e", &["evaluator"])?,
        format!("l2e-actor --evaluate --id evaluator {server}")
    );
    // clients: status (the role and `l2e status`) and the health probe
    assert_eq!(
        e("h", &["status", "--endpoint", "p:1"])?,
        format!("l2e status --endpoint p:1 {client}")
    );
    assert_eq!(
        e("h", &["l2e", "status", "--endpoint", "p:1"])?,
        format!("l2e status --endpoint p:1 {client}")
    );
    let log = dir.join("health.log");
    let mut health = entrypoint_cmd("h", &["health", "127.0.0.1:5"], &bin, on);
    health.env("STUB_LOG", &log);
    assert_eq!(stdout(&mut health)?.trim(), "", "health prints nothing");
    assert_eq!(
        std::fs::read_to_string(&log)?.trim(),
        format!("l2e status --timeout-s 3 --endpoint 127.0.0.1:5 {client}")
    );
    // flags given explicitly are not doubled (clap refuses repeats)
    assert_eq!(
        e(
            "h",
            &[
                "planner",
                "--tls-ca=/my/ca.pem",
                "--token-file",
                "/my/token"
            ]
        )?,
        format!(
            "l2e-planner --tls-ca=/my/ca.pem --token-file /my/token --tls-cert {t}/tls.crt --tls-key {t}/tls.key"
        )
    );
    let mut domain = entrypoint_cmd("h", &["status", "--endpoint", "1.2.3.4:1"], &bin, on);
    domain.env("L2E_TLS_DOMAIN", "planner");
    assert_eq!(
        stdout(&mut domain)?.trim(),
        format!("l2e status --endpoint 1.2.3.4:1 --tls-domain planner {client}")
    );
    // other commands run untouched
    assert_eq!(e("h", &["echo", "x"])?, "x");

    // TLS switched on but a file missing, or an unreadable token file: exit 2, saying what
    std::fs::remove_file(tls.join("tls.key"))?;
    for (args, env, why) in [
        (&["planner"][..], on, "tls.key"),
        (&["health", "127.0.0.1:5"][..], on, "tls.key"),
        (
            &["actor"][..],
            &[("L2E_TOKEN_FILE", dir.join("nope").as_path())][..],
            "L2E_TOKEN_FILE",
        ),
    ] {
        let out = entrypoint_cmd("h", args, &bin, env).output()?;
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(why), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} ran a binary");
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}

#[test]
fn entrypoint_maps_roles_ids_shards_and_resume() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("l2e-entrypoint-test-{}", std::process::id()));
    let bin = stub_bins(&dir)?;
    let ck = dir.join("ck");
    std::fs::create_dir_all(&ck)?;
    std::fs::write(ck.join(l2e_core::formats::CHECKPOINT_FILE), b"")?;
    let ck = ck.display().to_string();
    let e = |host: &str, args: &[&str]| entrypoint(host, args, &bin);

    assert_eq!(
        e("h", &["planner", "--listen=x"])?,
        "l2e-planner --listen=x"
    );
    assert_eq!(
        e("replay-3", &["replay", "--shard=auto"])?,
        "l2e-replay --shard 3"
    );
    assert_eq!(
        e("replay-3", &["replay", "--shard", "1"])?,
        "l2e-replay --shard 1"
    );
    assert_eq!(
        e("abc123", &["actor", "--id=auto", "--planner", "p"])?,
        "l2e-actor --id abc123 --planner p"
    );
    assert_eq!(
        e("abc123", &["actor", "--planner", "p"])?,
        "l2e-actor --planner p --id abc123"
    );
    assert_eq!(e("a", &["actor", "--id", "a7"])?, "l2e-actor --id a7");
    // an actor StatefulSet's ordinal modulo the shards: every shard gets actors evenly
    let routed: Vec<String> = (0..5)
        .map(|i| {
            e(
                &format!("actor-{i}"),
                &["actor", "--id=auto", "--replay=r0:1,r1:1", "--shard=auto"],
            )
        })
        .collect::<Result<_>>()?;
    for (i, line) in routed.iter().enumerate() {
        assert_eq!(
            *line,
            format!(
                "l2e-actor --id actor-{i} --replay=r0:1,r1:1 --shard {}",
                i % 2
            )
        );
    }
    assert_eq!(
        e(
            "actor-07",
            &["actor", "--replay", "a,b,c", "--shard", "auto"]
        )?,
        "l2e-actor --replay a,b,c --shard 1 --id actor-07"
    );
    assert_eq!(
        e("e", &["evaluator", "--curve", "c"])?,
        "l2e-actor --evaluate --curve c --id evaluator"
    );
    // `--replay auto`: every shard's endpoint from the one count.
    let shards = |host: &str, args: &[&str], env: &[(&str, &str)]| {
        let mut c = entrypoint_cmd(host, args, &bin, &[]);
        c.env_remove("L2E_CLUSTER_REPLAY_SHARDS")
            .env_remove("L2E_SHARD_ENDPOINT");
        for (k, v) in env {
            c.env(k, v);
        }
        c.output()
    };
    let three = [("L2E_CLUSTER_REPLAY_SHARDS", "3")];
    for (host, args, expect) in [
        (
            "actor-4",
            &["actor", "--replay=auto", "--shard=auto"][..],
            "l2e-actor --replay=replay-0.replay:50061,replay-1.replay:50061,replay-2.replay:50061 --shard 1 --id actor-4",
        ),
        (
            "l",
            &["learner", "--replay", "auto"],
            "l2e-learner --replay replay-0.replay:50061,replay-1.replay:50061,replay-2.replay:50061",
        ),
        (
            "e",
            &["evaluator", "--replay=auto"],
            "l2e-actor --evaluate --replay=replay-0.replay:50061,replay-1.replay:50061,replay-2.replay:50061 --id evaluator",
        ),
    ] {
        let out = shards(host, args, &three)?;
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            expect,
            "{args:?}"
        );
    }
    let out = shards(
        "l",
        &["learner", "--replay=auto"],
        &[
            ("L2E_CLUSTER_REPLAY_SHARDS", "2"),
            ("L2E_SHARD_ENDPOINT", "s{i}.x:7"),
        ],
    )?;
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "l2e-learner --replay=s0.x:7,s1.x:7"
    );
    for (env, says) in [
        (&[][..], "L2E_CLUSTER_REPLAY_SHARDS"),
        (&[("L2E_CLUSTER_REPLAY_SHARDS", "0")], "positive integer"),
        (&[("L2E_CLUSTER_REPLAY_SHARDS", "two")], "positive integer"),
        (&[("L2E_CLUSTER_REPLAY_SHARDS", "5000")], "limit of 1024"),
        (
            &[
                ("L2E_CLUSTER_REPLAY_SHARDS", "2"),
                ("L2E_SHARD_ENDPOINT", "replay:1"),
            ],
            "no {i}",
        ),
    ] {
        let out = shards("l", &["learner", "--replay=auto"], env)?;
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{env:?}");
        assert!(
            out.stdout.is_empty() && err.contains(says),
            "{env:?}: {err}"
        );
    }
    assert_eq!(
        e(
            "l",
            &[
                "learner",
                &format!("--resume-if-present={ck}"),
                "--listen",
                "a"
            ]
        )?,
        format!("l2e-learner --listen a --resume {ck}")
    );
    assert_eq!(
        e("l", &["learner", "--resume-if-present", "/nonexistent"])?,
        "l2e-learner"
    );
    assert_eq!(e("h", &["echo", "plain", "command"])?, "plain command");
    // A StatefulSet-less host name cannot give a shard index.
    let bad = entrypoint_cmd("web", &["replay", "--shard", "auto"], &bin, &[]).output()?;
    assert_eq!(bad.status.code(), Some(2));
    for args in [
        &["actor", "--replay=a", "--shard", "auto"][..],
        &["actor", "--shard", "auto"],
    ] {
        let host = if args.len() == 4 { "web" } else { "actor-1" };
        let bad = entrypoint_cmd(host, args, &bin, &[]).output()?;
        assert_eq!(bad.status.code(), Some(2), "{host} {args:?}");
        assert!(bad.stdout.is_empty(), "{args:?} ran a binary");
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}

// ---------------------------------------------------------------- image

/// Image tag of the tests (kept apart from a user's l2e:latest).
const TEST_IMAGE: &str = "l2e:deploy-test";
/// The Prometheus image build-image.sh makes beside it.
const TEST_PROMETHEUS_IMAGE: &str = "l2e-prometheus:deploy-test";

/// Builds the image once per test binary: base image (offline: made from
/// Debian's packages), release build, stage, docker build.
fn image() -> Result<&'static str> {
    static BUILT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let start = Instant::now();
        // the binaries this test run built (cargo test builds every binary
        // of the workspace): target/<profile>/deps/deploy-HASH
        let exe = std::env::current_exe().expect("test binary path");
        let profile = exe
            .parent()
            .and_then(|d| d.parent())
            .and_then(|d| d.file_name())
            .and_then(|n| n.to_str())
            .unwrap_or("debug")
            .to_owned();
        let r = stdout(
            Command::new("bash")
                .arg(deploy().join("build-image.sh"))
                .args(["--tag", TEST_IMAGE, "--no-build", "--profile", &profile])
                .stderr(Stdio::inherit()),
        );
        println!(
            "image {TEST_IMAGE} built in {:.0} s",
            start.elapsed().as_secs_f64()
        );
        r.map(|_| ()).map_err(|e| format!("{e:#}"))
    });
    match built {
        Ok(()) => Ok(TEST_IMAGE),
        Err(e) => bail!("building the image: {e}"),
    }
}

fn docker_run(image: &str, args: &[&str]) -> Result<String> {
    stdout(
        Command::new("docker")
            .args(["run", "--rm", "--shm-size=256m"])
            .arg(image)
            .args(args),
    )
}

#[test]
fn image_builds_offline_and_loads_libtorch() -> Result<()> {
    let start = Instant::now();
    let image = image()?;
    let help = docker_run(image, &["l2e-planner", "--help"])?;
    ensure!(help.contains("--listen"), "l2e-planner --help: {help}");
    let help = docker_run(image, &["replay", "--help"])?;
    ensure!(help.contains("--data-dir"), "replay --help: {help}");
    // The learner and its benchmark link libtorch: one SAC step proves it loads in the image.
    let help = docker_run(image, &["l2e-learner", "--help"])?;
    ensure!(help.contains("--replay"), "l2e-learner --help: {help}");
    let bench = docker_run(image, &["l2e-bench-learner", "--steps", "1"])?;
    let line = bench.lines().last().context("no bench output")?;
    let v: Value = serde_json::from_str(line).with_context(|| format!("bench output {bench}"))?;
    let ups = v["sac_updates_per_s_paper_nets"]
        .as_f64()
        .context("updates per second")?;
    ensure!(ups > 0.0, "bench: {v}");
    println!("in-image learner bench: {v}");
    let status = Command::new("docker")
        .args([
            "run",
            "--rm",
            image,
            "l2e",
            "status",
            "--endpoint",
            "127.0.0.1:1",
            "--timeout-s",
            "1",
        ])
        .output()?;
    ensure!(!status.status.success(), "l2e status of nothing succeeded");
    println!("image test done in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}

// ---------------------------------------------------------------- compose cluster

/// The CA the compose services' certificates are signed by (the `tls` volume).
const COMPOSE_CA: &str = "/etc/l2e/tls/ca.crt";

/// A compose project that is taken down (with its volumes) when dropped.
struct Project {
    name: String,
}

impl Project {
    fn cmd(&self) -> Command {
        let mut c = compose();
        c.args(["-f", "docker-compose.yml", "-p", &self.name])
            .env("L2E_IMAGE", TEST_IMAGE)
            .env("L2E_PROMETHEUS_IMAGE", TEST_PROMETHEUS_IMAGE);
        c
    }

    fn exec(&self, service: &str, args: &[&str]) -> Result<String> {
        stdout(self.cmd().args(["exec", "-T", service]).args(args))
    }

    /// `exec` that may fail: (success, stdout and stderr).
    fn try_exec(&self, service: &str, args: &[&str]) -> Result<(bool, String)> {
        let out = self
            .cmd()
            .args(["exec", "-T", service])
            .args(args)
            .stdin(Stdio::null())
            .output()?;
        Ok((
            out.status.success(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        ))
    }

    fn service_logs(&self, service: &str) -> String {
        self.cmd()
            .args(["logs", "--no-color", service])
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    }

    fn logs(&self) -> String {
        self.cmd()
            .args(["logs", "--no-color", "--tail", "40"])
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    }
}

impl Drop for Project {
    fn drop(&mut self) {
        let _ = self
            .cmd()
            .args(["down", "-v", "--remove-orphans", "-t", "30"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
}

#[test]
fn compose_cluster_trains_over_tls_and_refuses_other_clients() -> Result<()> {
    let start = Instant::now();
    image()?;
    let project = Project {
        name: format!("l2etest{}", std::process::id()),
    };
    run(project
        .cmd()
        .args(["up", "-d", "--no-build", "--scale", "actor=2"]))
    .with_context(|| project.logs())?;
    println!("cluster up in {:.0} s", start.elapsed().as_secs_f64());

    // Endpoints inside the compose network: fixed services by name, actors by container name.
    let ids = stdout(project.cmd().args(["ps", "-q", "actor"]))?;
    let mut actors = Vec::new();
    for id in ids.split_whitespace() {
        let name = stdout(Command::new("docker").args(["inspect", "-f", "{{.Name}}", id]))?;
        actors.push(format!("{}:50081", name.trim().trim_start_matches('/')));
    }
    ensure!(actors.len() == 2, "actor containers: {actors:?}");
    let mut endpoints = vec![
        "planner:50051".to_owned(),
        "replay-0:50061".to_owned(),
        "replay-1:50061".to_owned(),
        "learner:50071".to_owned(),
        "evaluator:50081".to_owned(),
    ];
    endpoints.extend(actors);

    // Training: the learner makes updates and the evaluator writes a curve row.
    let deadline = Instant::now() + Duration::from_secs(900);
    let (mut steps, mut rows) = (0u64, 0usize);
    while Instant::now() < deadline && (steps < 200 || rows < 1) {
        std::thread::sleep(Duration::from_secs(10));
        if let Ok(s) = project.exec(
            "learner",
            &[
                "l2e",
                "status",
                "--json",
                "--tls-ca",
                COMPOSE_CA,
                "--endpoint",
                "learner:50071",
            ],
        ) {
            let v: Value = serde_json::from_str(s.trim()).unwrap_or_default();
            steps = v[0]["gradient_steps"].as_u64().unwrap_or(0);
        }
        rows = project
            .exec("evaluator", &["cat", "/var/lib/l2e/curves/curve.csv"])
            .map(|t| t.lines().skip(1).filter(|l| !l.trim().is_empty()).count())
            .unwrap_or(0);
        println!(
            "{:>4.0} s: learner gradient_steps {steps}, curve rows {rows}",
            start.elapsed().as_secs_f64()
        );
    }
    ensure!(
        steps >= 200 && rows >= 1,
        "no training after {:.0} s (steps {steps}, curve rows {rows}):\n{}",
        start.elapsed().as_secs_f64(),
        project.logs()
    );

    // Prometheus scrapes every role (both shards and both actors) with the token
    let want: BTreeMap<&str, usize> = [
        ("planner", 1),
        ("replay", 2),
        ("learner", 1),
        ("evaluator", 1),
        ("actor", 2),
    ]
    .into();
    // an instant PromQL query in the Prometheus container (empty when it fails)
    let query = |expr: &str| {
        project
            .exec(
                "prometheus",
                &[
                    "promtool",
                    "query",
                    "instant",
                    "http://127.0.0.1:9090",
                    expr,
                ],
            )
            .unwrap_or_default()
    };
    let deadline = Instant::now() + Duration::from_secs(90);
    let up = loop {
        let out = query("up");
        let mut up: BTreeMap<String, usize> = BTreeMap::new();
        for line in out.lines().filter(|l| l.contains("=> 1 @")) {
            if let Some(job) = line
                .split("job=\"")
                .nth(1)
                .and_then(|r| r.split('"').next())
            {
                *up.entry(job.to_owned()).or_default() += 1;
            }
        }
        if want.iter().all(|(j, n)| up.get(*j) == Some(n)) {
            break up;
        }
        ensure!(
            Instant::now() < deadline,
            "Prometheus does not scrape every role: {up:?} (want {want:?}):\n{out}\n{}",
            project.service_logs("prometheus")
        );
        std::thread::sleep(Duration::from_secs(5));
    };
    println!("prometheus: every role up: {up:?}");
    // the latency histograms arrive as histograms: a bucket series per shard and bound
    let buckets = query("count by (job) (l2e_replay_relabel_seconds_bucket{le=\"+Inf\"})");
    ensure!(
        buckets.contains("job=\"replay\"") && buckets.contains("=> 2 @"),
        "no relabel latency histogram of both shards in Prometheus:\n{buckets}"
    );

    // `l2e status` answers for every role over TLS with the CA and the token;
    // actors share the certificate name `actor` (their containers' names are not in it).
    let mut rows: Vec<Value> = Vec::new();
    for (list, domain) in [(&endpoints[..5], None), (&endpoints[5..], Some("actor"))] {
        let mut args = vec!["l2e", "status", "--json", "--tls-ca", COMPOSE_CA];
        if let Some(d) = domain {
            args.extend(["--tls-domain", d]);
        }
        for e in list {
            args.extend(["--endpoint", e.as_str()]);
        }
        let out = project
            .exec("learner", &args)
            .with_context(|| project.logs())?;
        rows.extend(serde_json::from_str::<Vec<Value>>(out.trim())?);
    }
    let roles: BTreeSet<&str> = rows.iter().filter_map(|r| r["role"].as_str()).collect();
    for role in ["planner", "replay", "learner", "actor", "evaluator"] {
        ensure!(roles.contains(role), "no {role} in status: {rows:?}");
    }
    ensure!(
        rows.iter().all(|r| r["health"] == "SERVING"),
        "not all SERVING: {rows:?}"
    );
    // the entrypoint's `status` adds the CA (and takes the token) by itself
    let out = project.exec(
        "evaluator",
        &[
            "l2e-entrypoint",
            "status",
            "--json",
            "--endpoint",
            "replay-1:50061",
        ],
    )?;
    ensure!(out.contains("\"SERVING\""), "entrypoint status: {out}");

    let status = |extra: &[&str]| -> Result<(bool, String)> {
        let mut args = vec!["l2e", "status", "--json", "--timeout-s", "5"];
        args.extend_from_slice(extra);
        args.extend(["--endpoint", "learner:50071"]);
        project.try_exec("learner", &args)
    };
    // plaintext against the TLS port: no answer
    let (ok, out) = status(&[])?;
    ensure!(
        !ok && out.contains("UNREACHABLE"),
        "a plaintext client was answered: {out}"
    );
    // a client trusting another CA: the server's certificate is refused
    let (made, out) = project.try_exec(
        "learner",
        &[
            "l2e",
            "certs",
            "--out",
            "/tmp/other-ca",
            "--hosts",
            "learner",
            "--force",
        ],
    )?;
    ensure!(made, "l2e certs in the container: {out}");
    let (ok, out) = status(&["--tls-ca", "/tmp/other-ca/ca.crt"])?;
    ensure!(
        !ok && out.to_lowercase().contains("certificate"),
        "a client trusting another CA was answered: {out}"
    );
    // the right CA but no token: refused, and the service logs the refusal
    let (ok, out) = status(&["--tls-ca", COMPOSE_CA])?;
    ensure!(ok, "with the CA and the token: {out}");
    let (ok, out) = project.try_exec(
        "learner",
        &[
            "env",
            "-u",
            "L2E_TOKEN",
            "l2e",
            "status",
            "--json",
            "--tls-ca",
            COMPOSE_CA,
            "--endpoint",
            "learner:50071",
        ],
    )?;
    ensure!(
        !ok && out.contains("Unauthenticated"),
        "a status client without the token was answered: {out}"
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let logs = project.service_logs("learner");
        if logs.contains("request without a valid token refused") {
            break;
        }
        ensure!(
            Instant::now() < deadline,
            "the learner did not log the refused client:\n{}",
            logs.lines().rev().take(20).collect::<Vec<_>>().join("\n")
        );
        std::thread::sleep(Duration::from_secs(1));
    }
    println!(
        "compose cluster test done in {:.0} s",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
