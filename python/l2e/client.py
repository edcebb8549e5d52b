"""A gRPC client of the running services: status of every service, plans from the planner, batches sampled from a replay shard as NumPy arrays.

The stubs are :mod:`l2e.v1`, generated from ``proto/`` by the stock tool
(``grpcio-tools``); this module needs ``grpcio`` and ``protobuf``
(``pip install './python[client]'``).

- :func:`status` (any service: planner, replay shard, learner, actor or
  evaluator) returns the service's ``l2e.v1.Status`` as a dict; :func:`health`
  its gRPC health; :func:`services` both for every service of a run directory
  of ``l2e up`` (``RUN_DIR/services.json``), as ``l2e status --run-dir`` does.
- :func:`sample` draws one batch from a replay shard: ``obs`` ``[B, obs_dim]``
  (the observation followed by the plan encoding), ``action`` ``[B,
  action_dim]``, ``reward`` ``[B, 1]``, ``next_obs`` ``[B, obs_dim]``, ``done``
  ``[B, 1]`` (1 for a terminal transition), all float32, as the learner builds
  its tensors; :meth:`Client.sample_batches` streams many.
- :func:`plan` asks the planner for the plan of a :func:`push_problem` or a
  :func:`maze_problem`: a :class:`Plan` whose ``states`` are ``[L, D]``.

Every function takes the connection's options as keywords: ``token`` (the
services' shared token, sent as ``authorization: Bearer <token>``; default the
``L2E_TOKEN`` environment variable, as the CLI), ``tls_ca`` (a PEM CA bundle
or self-signed certificate: TLS on), ``tls_domain`` (the name the certificate
must be valid for) and ``timeout`` (seconds per call). A failed call raises
:class:`ServiceError` with the gRPC code and the server's message, which names
the offending field (``INVALID_ARGUMENT: SampleRequest.agent: ...``).
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, Dict, Iterable, Iterator, List, Optional, Sequence, Union

import grpc
import numpy as np

from l2e.v1 import agent_pb2_grpc, common_pb2, learner_pb2_grpc, planner_pb2, planner_pb2_grpc
from l2e.v1 import replay_pb2, replay_pb2_grpc

__all__ = [
    "Client",
    "Plan",
    "PlanError",
    "ServiceError",
    "health",
    "maze_problem",
    "plan",
    "plan_batch",
    "push_problem",
    "sample",
    "services",
    "status",
]

#: The environment variable holding the shared token (as for every service and the CLI).
TOKEN_ENV = "L2E_TOKEN"
#: Seconds a call may take by default (a sample waits for the shard's ``replay.min_size``
#: transitions and its rate limiter within this too).
DEFAULT_TIMEOUT = 10.0
#: Largest message the client accepts (a batch of B rows is about 8 B (obs_dim + 1) + 4 B action_dim bytes).
MAX_MESSAGE_BYTES = 256 << 20

# The service of each role, for Status; `status` without a role asks them in this order, as
# `l2e status` does (a service that is not there answers UNIMPLEMENTED).
_STATUS_STUBS = {
    "replay": replay_pb2_grpc.ReplayStub,
    "planner": planner_pb2_grpc.PlannerStub,
    "learner": learner_pb2_grpc.LearnerStub,
    "agent": agent_pb2_grpc.AgentStub,
}
_ROLE_SERVICE = {
    "replay": "replay",
    "planner": "planner",
    "learner": "learner",
    "actor": "agent",
    "evaluator": "agent",
}
_HEALTH = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}
_SCENARIOS = {
    "push-basic": common_pb2.SCENARIO_PUSH_BASIC,
    "push-obstacle": common_pb2.SCENARIO_PUSH_OBSTACLE,
    "maze": common_pb2.SCENARIO_MAZE,
}


class ServiceError(RuntimeError):
    """A failed call: ``code`` is the gRPC status code's name (``"INVALID_ARGUMENT"``), ``details`` the server's message."""

    def __init__(self, address: str, method: str, code: str, details: str, hint: str = ""):
        self.address = address
        self.method = method
        self.code = code
        self.details = details
        text = f"{method} on {address}: {code}: {details}"
        if hint:
            text += f" ({hint})"
        super().__init__(text)


class PlanError(RuntimeError):
    """The planner found no plan for one problem of a :func:`plan_batch` (its reason, as the planner says it)."""


@dataclasses.dataclass
class Plan:
    """A plan: ``states`` ``[L, D]`` from start to goal, its ``encoding`` as the policy sees it
    (empty for ``plan.encoding = "none"``), the box ``keyframes`` ``[K, 2]`` of a pushing plan
    (start first, goal last; empty for the maze) and the planner's ``id``."""

    states: np.ndarray
    encoding: np.ndarray
    keyframes: np.ndarray
    id: Optional[int]

    @property
    def length(self) -> int:
        """L, the number of plan states."""
        return int(self.states.shape[0])

    @property
    def dim(self) -> int:
        """D, the dimension of one state."""
        return int(self.states.shape[1])


def _enum_name(field, number: int) -> Union[str, int]:
    """``ROLE_REPLAY`` -> ``"replay"``, ``SCENARIO_PUSH_BASIC`` -> ``"push-basic"`` (the CLI's names)."""
    value = field.enum_type.values_by_number.get(number)
    if value is None:
        return number
    name = value.name
    prefix = "".join("_" + c if c.isupper() else c.upper() for c in field.enum_type.name).lstrip("_") + "_"
    if name.startswith(prefix):
        name = name[len(prefix):]
    return name.lower().replace("_", "-")


def _value(field, v):
    if field.type == field.TYPE_MESSAGE:
        return _to_dict(v)
    if field.type == field.TYPE_ENUM:
        return _enum_name(field, v)
    return v


def _repeated(field) -> bool:
    # protobuf >= 6 has is_repeated (and 7 no longer has label)
    if hasattr(field, "is_repeated"):
        return field.is_repeated
    return field.label == field.LABEL_REPEATED


def _to_dict(msg) -> Dict[str, Any]:
    """Every field of a message (unset ones at their defaults, an unset oneof left out);
    64-bit integers stay ints, enums become their short names."""
    out: Dict[str, Any] = {}
    for field in msg.DESCRIPTOR.fields:
        if field.containing_oneof is not None and not msg.HasField(field.name):
            continue
        v = getattr(msg, field.name)
        if field.message_type is not None and field.message_type.GetOptions().map_entry:
            vf = field.message_type.fields_by_name["value"]
            out[field.name] = {k: _value(vf, x) for k, x in v.items()}
        elif _repeated(field):
            out[field.name] = [_value(field, x) for x in v]
        elif field.type == field.TYPE_MESSAGE and not msg.HasField(field.name):
            out[field.name] = None
        else:
            out[field.name] = _value(field, v)
    return out


def _target(address: str):
    """``host:port``, ``http://host:port`` or ``https://host:port`` -> (target, tls)."""
    for scheme, tls in (("http://", False), ("https://", True)):
        if address.startswith(scheme):
            return address[len(scheme):].rstrip("/"), tls
    return address, False


def _column(name: str, data: bytes, rows: int, width: int) -> np.ndarray:
    want = rows * width * 4
    if len(data) != want:
        raise ValueError(f"SampleBatch.{name}: {len(data)} bytes, expected {rows} x {width} f32 = {want}")
    return np.frombuffer(data, dtype="<f4").astype(np.float32).reshape(rows, width)


def _batch(b) -> Dict[str, Any]:
    rows = b.batch_size
    return {
        "obs": _column("obs", b.obs, rows, b.obs_dim),
        "action": _column("action", b.action, rows, b.action_dim),
        "reward": _column("reward", b.reward, rows, 1),
        "next_obs": _column("next_obs", b.next_obs, rows, b.obs_dim),
        "done": _column("done", b.done, rows, 1),
        "shard_id": b.shard_id,
        "batch_index": b.batch_index,
        "relabelled": b.relabelled,
        "agent": b.agent,
    }


def _plan(p) -> Plan:
    if p.dim == 0 or len(p.states) != p.length * p.dim:
        raise ValueError(f"Plan: {len(p.states)} state values for length {p.length} x dim {p.dim}")
    return Plan(
        states=np.asarray(p.states, dtype=np.float32).reshape(p.length, p.dim),
        encoding=np.asarray(p.encoding, dtype=np.float32),
        keyframes=np.asarray(p.keyframes, dtype=np.float32).reshape(-1, 2),
        id=p.id if p.HasField("id") else None,
    )


def _scenario(name: str) -> int:
    try:
        return _SCENARIOS[name]
    except KeyError:
        raise ValueError(f"scenario: {name!r} is not one of {sorted(_SCENARIOS)}") from None


def push_problem(
    box: Sequence[float],
    goal: Sequence[float],
    finger: Sequence[float] = (0.0, 0.0, 0.14),
    *,
    scenario: str = "push-basic",
    length: int = 0,
    intermediate_keyframes: Optional[int] = None,
    seed: int = 0,
) -> planner_pb2.PlanProblem:
    """A pushing problem in plan-state coordinates: the box start ``(x, y)`` or ``(x, y, z)``
    (z absolute, 0.65 at rest), the box goal ``(x, y)``, the finger start ``(x, y, z)`` (z
    relative to 0.5, nominal 0.14). ``length`` 0 asks for the planner's default (its config's
    ``plan.length`` for its own scenario, else the scenario's); ``intermediate_keyframes``
    defaults to 0 for basic and 1 for obstacle pushing."""
    if scenario not in ("push-basic", "push-obstacle"):
        raise ValueError(f"scenario: {scenario!r} is not a pushing scenario (push-basic, push-obstacle)")
    box = tuple(box)
    if len(box) not in (2, 3) or len(goal) != 2 or len(finger) != 3:
        raise ValueError("box is (x, y) or (x, y, z), goal (x, y) and finger (x, y, z)")
    if intermediate_keyframes is None:
        intermediate_keyframes = 1 if scenario == "push-obstacle" else 0
    return planner_pb2.PlanProblem(
        scenario=_scenario(scenario),
        push=planner_pb2.PushProblem(
            finger_x=finger[0], finger_y=finger[1], finger_z=finger[2],
            box_x=box[0], box_y=box[1], box_z=box[2] if len(box) == 3 else 0.65,
            goal_x=goal[0], goal_y=goal[1],
        ),
        length=length,
        intermediate_keyframes=intermediate_keyframes,
        seed=seed,
    )


def maze_problem(
    start: Sequence[float],
    goal: Sequence[float],
    obstacles: Iterable[Sequence[float]] = (),
    *,
    length: int = 0,
    seed: int = 0,
) -> planner_pb2.PlanProblem:
    """A maze problem in the unit square: ``start`` and ``goal`` ``(x, y)``, ``obstacles`` as
    ``(x0, y0, x1, y1)`` rectangles (corners in any order). The same problem and ``seed`` give
    the same RRT* plan."""
    if len(start) != 2 or len(goal) != 2:
        raise ValueError("start and goal are (x, y)")
    rects = []
    for i, r in enumerate(obstacles):
        if len(r) != 4:
            raise ValueError(f"obstacles[{i}]: a rectangle is (x0, y0, x1, y1)")
        rects.append(planner_pb2.Rect(x0=r[0], y0=r[1], x1=r[2], y1=r[3]))
    return planner_pb2.PlanProblem(
        scenario=common_pb2.SCENARIO_MAZE,
        maze=planner_pb2.MazeProblem(start_x=start[0], start_y=start[1], goal_x=goal[0], goal_y=goal[1], obstacles=rects),
        length=length,
        seed=seed,
    )


class Client:
    """One connection to one service (``host:port``, ``http://host:port`` or ``https://host:port``).

    ``with Client("127.0.0.1:50061") as c: c.status(); c.sample(256)``.
    """

    def __init__(
        self,
        address: str,
        *,
        token: Optional[str] = None,
        tls_ca: Optional[Union[str, os.PathLike]] = None,
        tls_domain: Optional[str] = None,
        timeout: float = DEFAULT_TIMEOUT,
    ):
        self.address = address
        self.timeout = timeout
        target, tls = _target(address)
        if token is None:
            token = os.environ.get(TOKEN_ENV) or None
        if token is not None:
            token = token.strip()
            if not token or any(not (0x21 <= ord(c) <= 0x7E) for c in token):
                raise ValueError("token: visible ASCII without spaces, not empty")
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()
        options = [
            ("grpc.max_receive_message_length", MAX_MESSAGE_BYTES),
            ("grpc.max_send_message_length", MAX_MESSAGE_BYTES),
        ]
        if tls_domain:
            options.append(("grpc.ssl_target_name_override", tls_domain))
        if tls_ca is not None or tls:
            root = None
            if tls_ca is not None:
                with open(tls_ca, "rb") as f:
                    root = f.read()
            self._channel = grpc.secure_channel(target, grpc.ssl_channel_credentials(root_certificates=root), options)
        else:
            self._channel = grpc.insecure_channel(target, options)
        self._stubs: Dict[str, Any] = {}

    # -- plumbing

    def close(self) -> None:
        """Closes the connection."""
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _stub(self, service: str):
        if service not in self._stubs:
            self._stubs[service] = _STATUS_STUBS[service](self._channel)
        return self._stubs[service]

    def _error(self, method: str, e: grpc.RpcError, hint: str = "") -> ServiceError:
        code = e.code().name if e.code() is not None else "UNKNOWN"
        return ServiceError(self.address, method, code, e.details() or "", hint)

    def _call(self, method: str, fn, request, timeout: Optional[float]):
        try:
            return fn(request, timeout=self.timeout if timeout is None else timeout, metadata=self._metadata)
        except grpc.RpcError as e:
            raise self._error(method, e) from None

    # -- every service

    def status(self, *, role: Optional[str] = None, actor_id: str = "", timeout: Optional[float] = None) -> Dict[str, Any]:
        """The service's ``l2e.v1.Status`` as a dict: ``role`` (``"replay"``, ``"planner"``,
        ``"learner"``, ``"actor"``, ``"evaluator"``), ``version``, ``instance``,
        ``uptime_seconds``, ``config_digest``, ``counters``, ``labels`` and the role's detail
        under its name (``status["replay"]["episodes"]``, ``status["learner"]["gradient_steps"]``,
        ...), plus ``address``. ``role`` (a role or ``"agent"``) picks the service to ask;
        without it the services are asked in turn until one implements Status, as ``l2e status``
        does. ``actor_id``: a replay shard lists only this actor in its per-actor maps."""
        if role is not None:
            if role not in _ROLE_SERVICE and role != "agent":
                raise ValueError(f"role: {role!r} is not one of {sorted(set(_ROLE_SERVICE) | {'agent'})}")
            order = [_ROLE_SERVICE.get(role, role)]
        else:
            order = list(_STATUS_STUBS)
        request = common_pb2.StatusRequest(actor_id=actor_id)
        for service in order:
            method = f"l2e.v1.{service.capitalize()}/Status"
            try:
                s = self._stub(service).Status(
                    request, timeout=self.timeout if timeout is None else timeout, metadata=self._metadata
                )
            except grpc.RpcError as e:
                if e.code() == grpc.StatusCode.UNIMPLEMENTED and len(order) > 1:
                    continue
                raise self._error(method, e) from None
            d = _to_dict(s)
            d["address"] = self.address
            return d
        raise ServiceError(self.address, "Status", "UNIMPLEMENTED", "no l2e.v1 service (replay, planner, learner, agent) answers Status there")

    def health(self, service: str = "", *, timeout: Optional[float] = None) -> str:
        """gRPC health (``grpc.health.v1.Health/Check``) of the server or of one of its services
        (``"l2e.v1.Replay"``, ...): ``"SERVING"``, ``"NOT_SERVING"``, ... Open without the token."""
        check = self._channel.unary_unary("/grpc.health.v1.Health/Check")
        request = b""
        if service:
            raw = service.encode()
            if len(raw) > 127:
                raise ValueError("service: at most 127 bytes")
            request = b"\x0a" + bytes([len(raw)]) + raw
        try:
            reply = check(request, timeout=self.timeout if timeout is None else timeout, metadata=self._metadata)
        except grpc.RpcError as e:
            raise self._error("grpc.health.v1.Health/Check", e) from None
        # HealthCheckResponse { ServingStatus status = 1; }: one varint field (or nothing for 0).
        status = reply[1] if len(reply) >= 2 and reply[0] == 0x08 else 0
        return _HEALTH.get(status, str(status))

    # -- replay shards

    def sample_batches(
        self,
        batch_size: Optional[int] = None,
        num_batches: int = 0,
        *,
        agent: int = 0,
        seed: int = 0,
        min_size: int = 0,
        timeout: Optional[float] = None,
    ) -> Iterator[Dict[str, Any]]:
        """Streams batches from a replay shard (``num_batches`` of them; 0 until the iterator is
        closed), drawn uniformly over the stored real and relabelled transitions of ``agent``'s
        table and paced by the shard's rate limiter; nothing comes until the shard stores
        ``max(min_size, replay.min_size)`` transitions. ``batch_size`` ``None`` takes the shard's
        ``replay.batch_size``. ``timeout`` (default: none) bounds the whole stream.
        Each batch is the dict :func:`sample` describes."""
        if batch_size is not None and (not isinstance(batch_size, (int, np.integer)) or batch_size < 1):
            raise ValueError(f"batch_size: {batch_size!r} must be an integer >= 1 (None: the shard's replay.batch_size)")
        for name, v in (("agent", agent), ("seed", seed), ("min_size", min_size), ("num_batches", num_batches)):
            if not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{name}: {v!r} must be an integer >= 0")
        request = replay_pb2.SampleRequest(
            batch_size=batch_size or 0, num_batches=num_batches, seed=seed, min_size=min_size, agent=agent
        )
        # validated above, at the call; the stream opens on the first next()
        return self._stream(request, timeout)

    def _stream(self, request, timeout: Optional[float]) -> Iterator[Dict[str, Any]]:
        stream = self._stub("replay").Sample(request, timeout=timeout, metadata=self._metadata)
        try:
            for b in stream:
                yield _batch(b)
        except grpc.RpcError as e:
            hint = ""
            if e.code() == grpc.StatusCode.DEADLINE_EXCEEDED:
                hint = ("no batch in time: the shard may hold fewer than max(min_size, replay.min_size) "
                        "transitions, or its rate limiter holds samples back")
            raise self._error("l2e.v1.Replay/Sample", e, hint) from None
        finally:
            stream.cancel()

    def sample(
        self,
        batch_size: Optional[int] = None,
        *,
        agent: int = 0,
        seed: int = 0,
        min_size: int = 0,
        timeout: Optional[float] = None,
    ) -> Dict[str, Any]:
        """One batch of ``batch_size`` transitions from a replay shard: float32 arrays ``obs``
        ``[B, obs_dim]`` (observation, then the plan encoding), ``action`` ``[B, action_dim]``,
        ``reward`` ``[B, 1]`` (recomputed for the transition's plan), ``next_obs`` ``[B,
        obs_dim]``, ``done`` ``[B, 1]``; and ints ``shard_id``, ``batch_index``, ``relabelled``
        (how many rows are relabelled copies), ``agent``. See :meth:`sample_batches` for the
        arguments; ``timeout`` defaults to the client's."""
        for b in self.sample_batches(
            batch_size, 1, agent=agent, seed=seed, min_size=min_size,
            timeout=self.timeout if timeout is None else timeout,
        ):
            return b
        raise ServiceError(self.address, "l2e.v1.Replay/Sample", "UNKNOWN", "the stream ended without a batch")

    # -- the planner

    def plan(self, problem: planner_pb2.PlanProblem, *, timeout: Optional[float] = None) -> Plan:
        """The plan of one problem (:func:`push_problem`, :func:`maze_problem`); a bad problem
        raises :class:`ServiceError` INVALID_ARGUMENT, one without a plan FAILED_PRECONDITION."""
        r = self._call("l2e.v1.Planner/Plan", self._stub("planner").Plan, planner_pb2.PlanRequest(problem=problem), timeout)
        return _plan(r.plan)

    def plan_batch(self, problems: Sequence[planner_pb2.PlanProblem], *, timeout: Optional[float] = None) -> List[Union[Plan, PlanError]]:
        """The plans of many problems in one call, in order: a :class:`Plan` or, for a problem
        the planner could not plan, a :class:`PlanError` (returned, not raised)."""
        r = self._call(
            "l2e.v1.Planner/PlanBatch", self._stub("planner").PlanBatch,
            planner_pb2.PlanBatchRequest(problems=list(problems)), timeout,
        )
        return [_plan(x.plan) if x.HasField("plan") else PlanError(x.error) for x in r.results]


# -- one-call functions


def status(address: str, **connection) -> Dict[str, Any]:
    """:meth:`Client.status` of the service at ``address`` (``role=``/``actor_id=`` go to it;
    the other keywords are :class:`Client`'s)."""
    kw = {k: connection.pop(k) for k in ("role", "actor_id") if k in connection}
    with Client(address, **connection) as c:
        return c.status(**kw)


def health(address: str, service: str = "", **connection) -> str:
    """:meth:`Client.health` of the server at ``address``."""
    with Client(address, **connection) as c:
        return c.health(service)


def sample(address: str, batch_size: Optional[int] = None, *, agent: int = 0, seed: int = 0, min_size: int = 0, **connection) -> Dict[str, Any]:
    """:meth:`Client.sample`: one batch from the replay shard at ``address``."""
    with Client(address, **connection) as c:
        return c.sample(batch_size, agent=agent, seed=seed, min_size=min_size)


def plan(address: str, problem: planner_pb2.PlanProblem, **connection) -> Plan:
    """:meth:`Client.plan`: the plan of one problem from the planner at ``address``."""
    with Client(address, **connection) as c:
        return c.plan(problem)


def plan_batch(address: str, problems: Sequence[planner_pb2.PlanProblem], **connection) -> List[Union[Plan, PlanError]]:
    """:meth:`Client.plan_batch`: many problems in one call."""
    with Client(address, **connection) as c:
        return c.plan_batch(problems)


def services(run_dir: Union[str, os.PathLike], **connection) -> List[Dict[str, Any]]:
    """Every service of a run of ``l2e up`` (``RUN_DIR/services.json``, written while the run
    is up), one dict each, as ``l2e status --run-dir``: the file's ``role``, ``instance``,
    ``address``, ``pid``, ``restarts``, then ``health`` (``"SERVING"``, ..., or
    ``"UNREACHABLE"``), ``status`` (:func:`status`'s dict, ``None`` when unreachable) and
    ``error`` (why not, else ``None``)."""
    path = os.path.join(os.fspath(run_dir), "services.json")
    try:
        with open(path) as f:
            doc = json.load(f)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no services file (it exists while `l2e up` runs)") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("services"), list):
        raise ValueError(f"{path}: not a services file")
    rows = []
    for entry in doc["services"]:
        row = dict(entry)
        row.update(health="UNREACHABLE", status=None, error=None)
        with Client(entry["address"], **connection) as c:
            try:
                row["status"] = c.status(role=entry.get("role") if entry.get("role") in _ROLE_SERVICE else None)
                row["health"] = c.health()
            except ServiceError as e:
                row["error"] = str(e)
                if e.code not in ("UNAVAILABLE", "DEADLINE_EXCEEDED"):
                    row["health"] = "UNKNOWN"
        rows.append(row)
    return rows
