"""Trained L2E policies as PyTorch modules: ``load(path)`` reads the actor's policy export (``checkpoints/policy.safetensors``).

The format is the learner's ``l2e-policy-v1`` (``learner/src/weights.rs``): F32
tensors ``latent.{i}.weight`` ``[out, in]`` and ``latent.{i}.bias`` (ReLU hidden
layers), ``mu.weight`` ``[A, L]`` and ``mu.bias`` (the pre-squash mean, clamped to
+-``clip_mean`` when ``use_sde``), and either ``log_std`` ``[L, A]`` (gSDE) or
``log_std.weight`` / ``log_std.bias`` (diagonal Gaussian); metadata ``format``,
``version``, ``input_dim``, ``action_dim``, ``net_arch``, ``use_sde``,
``clip_mean``, ``activation``.

``module(obs)`` is the deterministic action ``tanh(mu(obs))`` the evaluator
takes, in [-1, 1]^A (the environment receives ``0.1 *`` it); the input is the
policy observation of :mod:`l2e.layout` (``info["policy_obs"]``).
"""

from __future__ import annotations

import os
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch
from torch import nn

from safetensors import safe_open

#: The format this module reads.
POLICY_FORMAT = "l2e-policy-v1"
#: Bounds of the diagonal head's log standard deviation.
LOG_STD_BOUNDS = (-20.0, 2.0)


class L2EPolicy(nn.Module):
    """The actor's policy MLP (parameter names as in the export)."""

    def __init__(
        self,
        input_dim: int,
        action_dim: int,
        net_arch: List[int],
        use_sde: bool,
        clip_mean: float,
        version: int = 0,
    ):
        super().__init__()
        self.input_dim, self.action_dim = int(input_dim), int(action_dim)
        self.net_arch = [int(n) for n in net_arch]
        self.use_sde, self.clip_mean, self.version = bool(use_sde), float(clip_mean), int(version)
        widths = [self.input_dim] + self.net_arch
        self.latent = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))
        last = widths[-1]
        self.mu = nn.Linear(last, self.action_dim)
        if self.use_sde:
            self.log_std = nn.Parameter(torch.zeros(last, self.action_dim))
        else:
            self.log_std = nn.Linear(last, self.action_dim)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        """The last hidden layer's output (the gSDE features)."""
        h = obs
        for layer in self.latent:
            h = torch.relu(layer(h))
        return h

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        """The pre-squash mean (clamped to +-clip_mean with gSDE)."""
        m = self.mu(self.features(obs))
        return m.clamp(-self.clip_mean, self.clip_mean) if self.use_sde else m

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action ``tanh(mu(obs))``."""
        return torch.tanh(self.mean(obs))

    def explore(self, obs: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """The exploring action for given standard normals: gSDE ``tanh(mu + z (exp(log_std) * eps))``
        with ``eps`` ``[L, A]`` (one draw per episode), or diagonal ``tanh(mu + exp(log_std(z)) * eps)``
        with ``eps`` ``[N, A]``."""
        z = self.features(obs)
        m = self.mu(z)
        if self.use_sde:
            m = m.clamp(-self.clip_mean, self.clip_mean)
            return torch.tanh(m + z @ (torch.exp(self.log_std) * eps))
        lo, hi = LOG_STD_BOUNDS
        return torch.tanh(m + torch.exp(self.log_std(z).clamp(lo, hi)) * eps)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions for NumPy observations (one row each, or a single row)."""
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
            return self.forward(x).numpy()


def _meta(metadata: Dict[str, str], key: str) -> str:
    if key not in metadata:
        raise ValueError(f"invalid policy: metadata.{key} missing")
    return metadata[key]


def from_tensors(tensors: Dict[str, np.ndarray], metadata: Dict[str, str]) -> L2EPolicy:
    """A module from an export's tensors and metadata (validated as the actor validates them)."""
    fmt = _meta(metadata, "format")
    if fmt != POLICY_FORMAT:
        raise ValueError(f"invalid policy: metadata.format {fmt!r}, expected {POLICY_FORMAT!r}")
    if _meta(metadata, "activation") != "relu":
        raise ValueError("invalid policy: only relu is supported")
    net_arch = [int(s) for s in _meta(metadata, "net_arch").split(",")]
    use_sde = _meta(metadata, "use_sde").strip() == "true"
    module = L2EPolicy(
        int(_meta(metadata, "input_dim")),
        int(_meta(metadata, "action_dim")),
        net_arch,
        use_sde,
        float(_meta(metadata, "clip_mean")),
        int(_meta(metadata, "version")),
    )
    state = module.state_dict()
    missing = set(state) - set(tensors)
    extra = set(tensors) - set(state)
    if missing or extra:
        raise ValueError(f"invalid policy: missing tensors {sorted(missing)}, unexpected {sorted(extra)}")
    for name, t in state.items():
        if tuple(tensors[name].shape) != tuple(t.shape):
            raise ValueError(f"invalid policy: {name} has shape {tensors[name].shape}, expected {tuple(t.shape)}")
        if not np.all(np.isfinite(tensors[name])):
            raise ValueError(f"invalid policy: {name} has non-finite values")
    module.load_state_dict({k: torch.from_numpy(np.asarray(v, dtype=np.float32)) for k, v in tensors.items()})
    return module.eval()


def load(path, device: Optional[str] = None) -> L2EPolicy:
    """The policy export at ``path`` as a module (in eval mode, float32, on ``device``)."""
    tensors, metadata = read(path)
    module = from_tensors(tensors, metadata)
    return module.to(device) if device is not None else module


def read(path) -> Tuple[Dict[str, np.ndarray], Dict[str, str]]:
    """``(tensors, metadata)`` of a safetensors file (the ``safetensors`` package's reader)."""
    with safe_open(os.fspath(path), framework="np") as f:
        return {k: f.get_tensor(k) for k in f.keys()}, dict(f.metadata() or {})
