"""Shared fixtures: the reference trajectories the Rust `trajectory` example writes."""

import json
import os
import pathlib
import shutil
import subprocess

import pytest

PYTHON_DIR = pathlib.Path(__file__).resolve().parents[1]
REPO = PYTHON_DIR.parent
SCENARIOS = ["push-basic", "push-obstacle", "maze"]


@pytest.fixture(scope="session")
def reference_trajectories(tmp_path_factory):
    """The JSON of `cargo run --example trajectory` ($L2E_REFERENCE_JSON when set, else built here)."""
    path = os.environ.get("L2E_REFERENCE_JSON")
    if not path:
        cargo = shutil.which("cargo")
        if cargo is None:
            pytest.skip("cargo is not on PATH and L2E_REFERENCE_JSON is not set")
        path = str(tmp_path_factory.mktemp("reference") / "trajectories.json")
        subprocess.run(
            [cargo, "run", "--quiet", "--release", "--example", "trajectory",
             "--manifest-path", str(PYTHON_DIR / "Cargo.toml"), "--", path],
            check=True,
        )
    with open(path) as f:
        doc = json.load(f)
    assert doc["format"] == "l2e-reference-trajectories-v1"
    return doc["cases"]
