"""L2E from Python: the project's environments as Gymnasium environments, trained policies as PyTorch modules, and a client of the services.

- :mod:`l2e.envs`: basic pushing, obstacle pushing and the maze, backed by the
  Rust environments the actors step (``l2e/PushBasic-v0``, ``l2e/PushObstacle-v0``,
  ``l2e/Maze-v0``; registered on import), and their vectorised variants.
- :mod:`l2e.policy`: ``load(path)`` reads a policy export
  (``checkpoints/policy.safetensors``) into a ``torch.nn.Module``.
- :mod:`l2e.layout`: the observation, goal, plan and policy-input layout, in one place.
- :mod:`l2e.client`: status of every service, plans from the planner, batches sampled
  from a replay shard as NumPy arrays (needs the ``client`` extra: grpcio, protobuf);
  :mod:`l2e.v1`: the protocol's messages and stubs, generated from ``proto/``.
  Neither is imported by ``import l2e``.
"""

from l2e import _l2e
from l2e import envs  # noqa: F401  (registers the environments)

__version__ = _l2e.__version__

__all__ = ["envs", "__version__"]
