"""l2e.client against the real services: a replay shard (`l2e-replay`, filled by `l2e load`) and the planner (`l2e-planner`), started from the release binaries in $L2E_BIN_DIR; and the stubs in l2e/v1 against a fresh run of the stock protoc on proto/."""

import json
import os
import pathlib
import select
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

grpc = pytest.importorskip("grpc", reason="l2e.client needs grpcio: pip install './python[client]'")

import l2e.client as client  # noqa: E402
import l2e.v1  # noqa: E402

from conftest import REPO  # noqa: E402

# A maze shard: `l2e load --scenario maze` makes episodes of the published maze shapes
# (250 steps, a 20 x 2 plan seen whole), so a batch row is 2 + 40 wide.
MAZE_SHARD = """
[run]
scenario = "maze"

[replay]
strategy = "bias"
n = 4
m = 16
capacity = 1000000
min_size = 64
batch_size = 32
rate_limiter = false
"""
EPISODES, ACTORS, STEPS = 12, 3, 250
OBS_DIM, ACTION_DIM = 2 + 20 * 2, 2
MAX_BATCH = 1000
TOKEN = "s3cret-token"


def bin_dir() -> pathlib.Path:
    """$L2E_BIN_DIR, else $CARGO_TARGET_DIR/release, else the cache's root target (where scripts/env.sh puts it)."""
    if os.environ.get("L2E_BIN_DIR"):
        return pathlib.Path(os.environ["L2E_BIN_DIR"])
    if os.environ.get("CARGO_TARGET_DIR"):
        return pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "release"
    return pathlib.Path(os.environ.get("L2E_CACHE", "/var/cache/l2e")) / "target" / "release"


def binary(name: str) -> str:
    path = bin_dir() / name
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.skip(f"{path} is missing: build the services (cargo build --release --bins in the repository root) "
                    f"or point L2E_BIN_DIR at their directory")
    return str(path)


class Service:
    """A service binary on 127.0.0.1:0; its address from its first stdout line, its log in `log`."""

    def __init__(self, name, args, log_dir: pathlib.Path):
        self.log = log_dir / f"{name}.log"
        with open(self.log, "wb") as err:
            self.proc = subprocess.Popen(
                [binary(name), "--listen", "127.0.0.1:0", *args],
                stdout=subprocess.PIPE, stderr=err, env={**os.environ, "RUST_LOG": "warn"},
            )
        ready, _, _ = select.select([self.proc.stdout], [], [], 30)
        line = self.proc.stdout.readline().decode() if ready else ""
        if not line.startswith("listening on "):
            self.stop()
            raise AssertionError(f"{name}: first line {line!r}; log:\n{self.log.read_text()}")
        self.address = line.split()[-1]
        assert not self.address.endswith(":0"), self.address

    def stop(self):
        self.proc.kill()
        self.proc.wait()
        self.proc.stdout.close()


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """A maze shard holding EPISODES episodes of `l2e load` from ACTORS actors."""
    d = tmp_path_factory.mktemp("replay")
    (d / "config.toml").write_text(MAZE_SHARD)
    svc = Service("l2e-replay", ["--shard", "0", "--workers", "1", "--config", str(d / "config.toml"),
                                 "--data-dir", str(d / "data"), "--max-sample-batch", str(MAX_BATCH)], d)
    out = subprocess.run(
        [binary("l2e"), "load", "--replay", svc.address, "--episodes", str(EPISODES), "--actors", str(ACTORS),
         "--scenario", "maze", "--seed", "5"],
        check=True, capture_output=True, text=True, timeout=120,
    )
    report = json.loads(out.stdout)
    assert report["acked"] == EPISODES and report["rejected"] == 0, report
    yield svc
    svc.stop()


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    """The planner on the maze smoke config with 12-state plans."""
    d = tmp_path_factory.mktemp("planner")
    svc = Service("l2e-planner", ["--config", str(REPO / "deploy/configs/maze-smoke.toml"),
                                  "--set", "plan.length=12", "--workers", "1"], d)
    yield svc
    svc.stop()


# -- the stubs


def test_stubs_are_the_stock_protoc_output_of_proto(tmp_path):
    pytest.importorskip("grpc_tools.protoc", reason="needs grpcio-tools (pinned in scripts/python-tests.sh)")
    protos = sorted(str(p) for p in (REPO / "proto/l2e/v1").glob("*.proto"))
    assert len(protos) >= 5, protos
    out = subprocess.run(
        [sys.executable, "-m", "grpc_tools.protoc", "-I", str(REPO / "proto"), f"--python_out={tmp_path}",
         f"--pyi_out={tmp_path}", f"--grpc_python_out={tmp_path}", *protos],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, f"grpc_tools.protoc refused proto/: {out.stderr}"
    fresh = {p.name: p.read_bytes() for p in (tmp_path / "l2e/v1").iterdir()}
    assert len(fresh) == 3 * len(protos)
    for where in (REPO / "python/l2e/v1", pathlib.Path(l2e.v1.__file__).parent):  # the source tree and the installed package
        kept = {p.name: p.read_bytes() for p in where.iterdir() if p.is_file() and p.name != "__init__.py"}
        assert sorted(kept) == sorted(fresh), f"{where}: files differ from the stock protoc's"
        stale = [n for n in fresh if kept[n] != fresh[n]]
        assert not stale, (f"{where}: {stale} differ from proto/; regenerate (see l2e/v1/__init__.py)")
    # every service's Status returns the common message, not the rpc (the name clash of issue 15)
    for service in ["agent", "learner", "planner", "replay"]:
        assert b"common__pb2.Status.FromString" in fresh[f"{service}_pb2_grpc.py"], service


# -- a replay shard


def test_status_of_a_replay_shard_counts_what_it_stores(replay):
    s = client.status(replay.address)
    assert s["role"] == "replay"
    assert s["address"] == replay.address
    assert s["instance"] == "replay-0" and s["labels"]["scenario"] == "maze"
    assert s["version"] and len(s["config_digest"]) >= 8
    r = s["replay"]
    assert r["shard_id"] == 0
    assert r["episodes"] == EPISODES and r["episodes_inserted"] == EPISODES
    assert r["real_transitions"] == EPISODES * STEPS
    assert s["counters"]["env_steps"] == EPISODES * STEPS
    assert isinstance(r["real_transitions"], int)  # uint64 stays an int
    assert len(r["actor_episodes"]) == ACTORS and sum(r["actor_episodes"].values()) == EPISODES
    assert r["rate_limiter"]["throttle"] == "open"
    assert r["tables"] == []
    # asking the replay service alone gives the same; gRPC health is SERVING
    assert client.status(replay.address, role="replay")["replay"]["episodes"] == EPISODES
    assert client.health(replay.address) == "SERVING"
    assert client.health(replay.address, "l2e.v1.Replay") == "SERVING"


def test_sample_returns_columns_of_the_requested_batch(replay):
    before = client.status(replay.address)["replay"]
    b = client.sample(replay.address, 64, seed=3)
    assert b["obs"].shape == (64, OBS_DIM) and b["next_obs"].shape == (64, OBS_DIM)
    assert b["action"].shape == (64, ACTION_DIM)
    assert b["reward"].shape == (64, 1) and b["done"].shape == (64, 1)
    for k in ("obs", "action", "reward", "next_obs", "done"):
        assert b[k].dtype == np.float32 and np.isfinite(b[k]).all(), k
    # `l2e load`'s observations and actions are uniform in [-1, 1]; its episodes end by truncation
    assert np.abs(b["obs"][:, :2]).max() <= 1.0 and np.abs(b["action"]).max() <= 1.0
    assert not b["done"].any()
    # a transition's obs and next_obs carry the same plan (the columns are decoded at the right offsets)
    np.testing.assert_array_equal(b["obs"][:, 2:], b["next_obs"][:, 2:])
    assert np.abs(b["obs"][:, 2:]).max() <= 1.3 and np.abs(b["obs"][:, 2:]).max() > 0.1
    assert (b["reward"] >= 0).all()
    assert b["shard_id"] == 0 and b["batch_index"] == 0 and b["agent"] == 0
    assert 0 <= b["relabelled"] <= 64
    after = client.status(replay.address)["replay"]
    assert after["batches_served"] == before["batches_served"] + 1
    assert after["samples_served"] == before["samples_served"] + 64
    # the shard's replay.batch_size when none is given; a stream of several batches
    assert client.sample(replay.address)["obs"].shape == (32, OBS_DIM)
    with client.Client(replay.address) as c:
        batches = list(c.sample_batches(16, 3, seed=1))
    assert [x["batch_index"] for x in batches] == [0, 1, 2]
    assert all(x["action"].shape == (16, ACTION_DIM) for x in batches)


def test_bad_sample_requests_name_the_field(replay):
    with pytest.raises(client.ServiceError) as e:
        client.sample(replay.address, MAX_BATCH + 1)
    assert e.value.code == "RESOURCE_EXHAUSTED"
    assert "SampleRequest.batch_size" in str(e.value) and "--max-sample-batch" in str(e.value)
    with pytest.raises(client.ServiceError) as e:
        client.sample(replay.address, 8, agent=3)
    assert e.value.code == "INVALID_ARGUMENT" and "SampleRequest.agent" in str(e.value)
    assert "agent 3 does not exist" in e.value.details
    with pytest.raises(ValueError, match="batch_size"):
        client.sample(replay.address, 0)
    with pytest.raises(ValueError, match="agent"):
        client.sample(replay.address, 8, agent=-1)
    with client.Client(replay.address) as c, pytest.raises(ValueError, match="batch_size"):
        c.sample_batches(-4, 2)  # at the call, not at the first batch
    # more than the shard holds: no batch comes, and the error says why it may be
    with pytest.raises(client.ServiceError) as e:
        client.sample(replay.address, 8, min_size=10**9, timeout=0.5)
    assert e.value.code == "DEADLINE_EXCEEDED" and "min_size" in str(e.value)
    # nothing listens there
    with pytest.raises(client.ServiceError) as e:
        client.status(f"127.0.0.1:{free_port()}", timeout=2)
    assert e.value.code == "UNAVAILABLE"


def test_a_shard_with_a_token_needs_it(tmp_path, monkeypatch):
    (tmp_path / "config.toml").write_text(MAZE_SHARD)
    (tmp_path / "token").write_text(TOKEN + "\n")
    svc = Service("l2e-replay", ["--config", str(tmp_path / "config.toml"), "--token-file", str(tmp_path / "token")], tmp_path)
    try:
        monkeypatch.delenv(client.TOKEN_ENV, raising=False)
        with pytest.raises(client.ServiceError) as e:
            client.status(svc.address)
        assert e.value.code == "UNAUTHENTICATED"
        with pytest.raises(client.ServiceError) as e:
            client.status(svc.address, token="wrong")
        assert e.value.code == "UNAUTHENTICATED"
        assert client.status(svc.address, token=TOKEN)["replay"]["episodes"] == 0
        assert client.health(svc.address) == "SERVING"  # health stays open
        monkeypatch.setenv(client.TOKEN_ENV, TOKEN)  # as the CLI: the variable when no token is given
        assert client.status(svc.address)["role"] == "replay"
    finally:
        svc.stop()


def test_a_shard_with_tls(tmp_path):
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("openssl is not on PATH (it makes the test's self-signed certificate)")
    subprocess.run([openssl, "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                    "-keyout", str(tmp_path / "key.pem"), "-out", str(tmp_path / "cert.pem"), "-days", "2",
                    "-subj", "/CN=l2e-test", "-addext", "subjectAltName=DNS:l2e-test,IP:127.0.0.1"],
                   check=True, capture_output=True)
    (tmp_path / "config.toml").write_text(MAZE_SHARD)
    svc = Service("l2e-replay", ["--config", str(tmp_path / "config.toml"), "--tls-cert", str(tmp_path / "cert.pem"),
                                 "--tls-key", str(tmp_path / "key.pem")], tmp_path)
    try:
        ca = tmp_path / "cert.pem"
        assert client.status(svc.address, tls_ca=ca)["role"] == "replay"
        # the certificate's other name, as --tls-domain
        assert client.status(svc.address, tls_ca=ca, tls_domain="l2e-test")["role"] == "replay"
        with pytest.raises(client.ServiceError) as e:
            client.status(svc.address, tls_ca=ca, tls_domain="someone-else", timeout=3)
        assert e.value.code == "UNAVAILABLE"
        with pytest.raises(client.ServiceError) as e:  # plain text to a TLS server
            client.status(svc.address, timeout=3)
        assert e.value.code == "UNAVAILABLE"
    finally:
        svc.stop()


# -- the planner


def test_plans_from_the_planner(planner):
    p = client.plan(planner.address, client.maze_problem((0.1, 0.1), (0.9, 0.9), [(0.4, 0.0, 0.5, 0.6)], seed=3))
    assert isinstance(p.states, np.ndarray) and p.states.dtype == np.float32
    assert p.states.shape == (12, 2), "the config's plan.length, the maze's D"
    np.testing.assert_allclose(p.states[0], [0.1, 0.1], atol=1e-6)
    np.testing.assert_allclose(p.states[-1], [0.9, 0.9], atol=1e-6)
    assert p.encoding.shape == (24,)  # plan.encoding = "none": the plan seen whole
    np.testing.assert_array_equal(p.encoding, p.states.ravel())
    assert p.keyframes.shape == (0, 2)
    # the same problem and seed give the same plan; a length asked for is kept
    again = client.plan(planner.address, client.maze_problem((0.1, 0.1), (0.9, 0.9), [(0.4, 0.0, 0.5, 0.6)], seed=3))
    np.testing.assert_array_equal(again.states, p.states)
    assert client.plan(planner.address, client.maze_problem((0.2, 0.8), (0.7, 0.3), length=5)).states.shape == (5, 2)
    # pushing: 6-dimensional states from the box start to its goal, keyframes start, corner, goal
    push = client.plan(planner.address, client.push_problem((0.3, 0.2), (0.8, -0.3)))
    assert push.dim == 6 and push.length >= 2
    np.testing.assert_allclose(push.states[-1, 3:5], [0.8, -0.3], atol=1e-5)
    np.testing.assert_allclose(push.keyframes[[0, -1]], [[0.3, 0.2], [0.8, -0.3]], atol=1e-6)
    # many in one call, in order
    plans = client.plan_batch(planner.address, [client.maze_problem((0.1, 0.1), (0.9, 0.9), length=4),
                                                client.maze_problem((0.1, 0.1), (0.9, 0.9), length=6)])
    assert [x.length for x in plans] == [4, 6]
    s = client.status(planner.address)
    assert s["role"] == "planner" and s["planner"]["plans_served"] >= 6 and s["planner"]["failures"] == 0


def test_a_bad_plan_problem_names_the_field(planner):
    with pytest.raises(client.ServiceError) as e:
        client.plan(planner.address, client.maze_problem((2.0, 0.1), (0.9, 0.9)))
    assert e.value.code == "INVALID_ARGUMENT" and "problem.maze.start_x" in e.value.details
    with pytest.raises(ValueError, match="scenario"):
        client.push_problem((0.3, 0.2), (0.8, -0.3), scenario="maze")


# -- a run directory


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_services_of_a_run_directory(replay, planner, tmp_path):
    dead = f"127.0.0.1:{free_port()}"
    entries = [
        {"role": "planner", "instance": "planner", "address": planner.address, "pid": planner.proc.pid, "restarts": 0},
        {"role": "replay", "instance": "replay-0", "address": replay.address, "pid": replay.proc.pid, "restarts": 0},
        {"role": "learner", "instance": "learner", "address": dead, "pid": 1, "restarts": 2},
    ]
    (tmp_path / "services.json").write_text(json.dumps(
        {"run": "t", "launch": 1, "supervisor_pid": os.getpid(), "services": entries}))
    start = time.monotonic()
    rows = client.services(tmp_path, timeout=3)
    assert time.monotonic() - start < 30
    assert [r["instance"] for r in rows] == ["planner", "replay-0", "learner"]
    assert [r["health"] for r in rows] == ["SERVING", "SERVING", "UNREACHABLE"]
    assert rows[0]["status"]["role"] == "planner" and rows[1]["status"]["role"] == "replay"
    assert rows[1]["status"]["replay"]["episodes"] == EPISODES
    assert rows[2]["status"] is None and "UNAVAILABLE" in rows[2]["error"] and rows[2]["restarts"] == 2
    with pytest.raises(FileNotFoundError, match="services.json"):
        client.services(tmp_path / "nothing")
