from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Scenario(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SCENARIO_UNSPECIFIED: _ClassVar[Scenario]
    SCENARIO_PUSH_BASIC: _ClassVar[Scenario]
    SCENARIO_PUSH_OBSTACLE: _ClassVar[Scenario]
    SCENARIO_MAZE: _ClassVar[Scenario]

class Role(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ROLE_UNSPECIFIED: _ClassVar[Role]
    ROLE_PLANNER: _ClassVar[Role]
    ROLE_REPLAY: _ClassVar[Role]
    ROLE_LEARNER: _ClassVar[Role]
    ROLE_ACTOR: _ClassVar[Role]
    ROLE_EVALUATOR: _ClassVar[Role]

class Throttle(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    THROTTLE_UNSPECIFIED: _ClassVar[Throttle]
    THROTTLE_OPEN: _ClassVar[Throttle]
    THROTTLE_INSERTS: _ClassVar[Throttle]
    THROTTLE_SAMPLES: _ClassVar[Throttle]
    THROTTLE_WARMUP: _ClassVar[Throttle]
SCENARIO_UNSPECIFIED: Scenario
SCENARIO_PUSH_BASIC: Scenario
SCENARIO_PUSH_OBSTACLE: Scenario
SCENARIO_MAZE: Scenario
ROLE_UNSPECIFIED: Role
ROLE_PLANNER: Role
ROLE_REPLAY: Role
ROLE_LEARNER: Role
ROLE_ACTOR: Role
ROLE_EVALUATOR: Role
THROTTLE_UNSPECIFIED: Throttle
THROTTLE_OPEN: Throttle
THROTTLE_INSERTS: Throttle
THROTTLE_SAMPLES: Throttle
THROTTLE_WARMUP: Throttle

class Plan(_message.Message):
    __slots__ = ("length", "dim", "states", "encoding", "keyframes", "id")
    LENGTH_FIELD_NUMBER: _ClassVar[int]
    DIM_FIELD_NUMBER: _ClassVar[int]
    STATES_FIELD_NUMBER: _ClassVar[int]
    ENCODING_FIELD_NUMBER: _ClassVar[int]
    KEYFRAMES_FIELD_NUMBER: _ClassVar[int]
    ID_FIELD_NUMBER: _ClassVar[int]
    length: int
    dim: int
    states: _containers.RepeatedScalarFieldContainer[float]
    encoding: _containers.RepeatedScalarFieldContainer[float]
    keyframes: _containers.RepeatedScalarFieldContainer[float]
    id: int
    def __init__(self, length: _Optional[int] = ..., dim: _Optional[int] = ..., states: _Optional[_Iterable[float]] = ..., encoding: _Optional[_Iterable[float]] = ..., keyframes: _Optional[_Iterable[float]] = ..., id: _Optional[int] = ...) -> None: ...

class StatusRequest(_message.Message):
    __slots__ = ("actor_id",)
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    def __init__(self, actor_id: _Optional[str] = ...) -> None: ...

class Status(_message.Message):
    __slots__ = ("role", "version", "uptime_seconds", "config_digest", "counters", "labels", "instance", "latency_histograms", "replay", "learner", "planner", "actor")
    class CountersEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    class LabelsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    class LatencyHistogramsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: LatencyHistogram
        def __init__(self, key: _Optional[str] = ..., value: _Optional[_Union[LatencyHistogram, _Mapping]] = ...) -> None: ...
    ROLE_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    UPTIME_SECONDS_FIELD_NUMBER: _ClassVar[int]
    CONFIG_DIGEST_FIELD_NUMBER: _ClassVar[int]
    COUNTERS_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_FIELD_NUMBER: _ClassVar[int]
    LATENCY_HISTOGRAMS_FIELD_NUMBER: _ClassVar[int]
    REPLAY_FIELD_NUMBER: _ClassVar[int]
    LEARNER_FIELD_NUMBER: _ClassVar[int]
    PLANNER_FIELD_NUMBER: _ClassVar[int]
    ACTOR_FIELD_NUMBER: _ClassVar[int]
    role: Role
    version: str
    uptime_seconds: float
    config_digest: str
    counters: _containers.ScalarMap[str, float]
    labels: _containers.ScalarMap[str, str]
    instance: str
    latency_histograms: _containers.MessageMap[str, LatencyHistogram]
    replay: ReplayStatus
    learner: LearnerStatus
    planner: PlannerStatus
    actor: ActorStatus
    def __init__(self, role: _Optional[_Union[Role, str]] = ..., version: _Optional[str] = ..., uptime_seconds: _Optional[float] = ..., config_digest: _Optional[str] = ..., counters: _Optional[_Mapping[str, float]] = ..., labels: _Optional[_Mapping[str, str]] = ..., instance: _Optional[str] = ..., latency_histograms: _Optional[_Mapping[str, LatencyHistogram]] = ..., replay: _Optional[_Union[ReplayStatus, _Mapping]] = ..., learner: _Optional[_Union[LearnerStatus, _Mapping]] = ..., planner: _Optional[_Union[PlannerStatus, _Mapping]] = ..., actor: _Optional[_Union[ActorStatus, _Mapping]] = ...) -> None: ...

class LatencyHistogram(_message.Message):
    __slots__ = ("upper_bounds_seconds", "cumulative_counts", "count", "sum_seconds")
    UPPER_BOUNDS_SECONDS_FIELD_NUMBER: _ClassVar[int]
    CUMULATIVE_COUNTS_FIELD_NUMBER: _ClassVar[int]
    COUNT_FIELD_NUMBER: _ClassVar[int]
    SUM_SECONDS_FIELD_NUMBER: _ClassVar[int]
    upper_bounds_seconds: _containers.RepeatedScalarFieldContainer[float]
    cumulative_counts: _containers.RepeatedScalarFieldContainer[int]
    count: int
    sum_seconds: float
    def __init__(self, upper_bounds_seconds: _Optional[_Iterable[float]] = ..., cumulative_counts: _Optional[_Iterable[int]] = ..., count: _Optional[int] = ..., sum_seconds: _Optional[float] = ...) -> None: ...

class RateLimiterState(_message.Message):
    __slots__ = ("samples_per_insert", "tolerance", "current_ratio", "throttle")
    SAMPLES_PER_INSERT_FIELD_NUMBER: _ClassVar[int]
    TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    CURRENT_RATIO_FIELD_NUMBER: _ClassVar[int]
    THROTTLE_FIELD_NUMBER: _ClassVar[int]
    samples_per_insert: float
    tolerance: float
    current_ratio: float
    throttle: Throttle
    def __init__(self, samples_per_insert: _Optional[float] = ..., tolerance: _Optional[float] = ..., current_ratio: _Optional[float] = ..., throttle: _Optional[_Union[Throttle, str]] = ...) -> None: ...

class ReplayStatus(_message.Message):
    __slots__ = ("shard_id", "episodes", "real_transitions", "relabelled_transitions", "episodes_inserted", "episodes_evicted", "duplicates", "rejected", "samples_served", "batches_served", "relabel_p50_ms", "relabel_p99_ms", "rate_limiter", "recent_success_rate", "actor_episodes", "capacity_transitions", "relabel_queue_depth", "plan_pool_size", "strategy", "actor_next_sequence", "actors_known", "agent", "tables")
    class ActorEpisodesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    class ActorNextSequenceEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    SHARD_ID_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    REAL_TRANSITIONS_FIELD_NUMBER: _ClassVar[int]
    RELABELLED_TRANSITIONS_FIELD_NUMBER: _ClassVar[int]
    EPISODES_INSERTED_FIELD_NUMBER: _ClassVar[int]
    EPISODES_EVICTED_FIELD_NUMBER: _ClassVar[int]
    DUPLICATES_FIELD_NUMBER: _ClassVar[int]
    REJECTED_FIELD_NUMBER: _ClassVar[int]
    SAMPLES_SERVED_FIELD_NUMBER: _ClassVar[int]
    BATCHES_SERVED_FIELD_NUMBER: _ClassVar[int]
    RELABEL_P50_MS_FIELD_NUMBER: _ClassVar[int]
    RELABEL_P99_MS_FIELD_NUMBER: _ClassVar[int]
    RATE_LIMITER_FIELD_NUMBER: _ClassVar[int]
    RECENT_SUCCESS_RATE_FIELD_NUMBER: _ClassVar[int]
    ACTOR_EPISODES_FIELD_NUMBER: _ClassVar[int]
    CAPACITY_TRANSITIONS_FIELD_NUMBER: _ClassVar[int]
    RELABEL_QUEUE_DEPTH_FIELD_NUMBER: _ClassVar[int]
    PLAN_POOL_SIZE_FIELD_NUMBER: _ClassVar[int]
    STRATEGY_FIELD_NUMBER: _ClassVar[int]
    ACTOR_NEXT_SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    ACTORS_KNOWN_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    TABLES_FIELD_NUMBER: _ClassVar[int]
    shard_id: int
    episodes: int
    real_transitions: int
    relabelled_transitions: int
    episodes_inserted: int
    episodes_evicted: int
    duplicates: int
    rejected: int
    samples_served: int
    batches_served: int
    relabel_p50_ms: float
    relabel_p99_ms: float
    rate_limiter: RateLimiterState
    recent_success_rate: float
    actor_episodes: _containers.ScalarMap[str, int]
    capacity_transitions: int
    relabel_queue_depth: int
    plan_pool_size: int
    strategy: str
    actor_next_sequence: _containers.ScalarMap[str, int]
    actors_known: int
    agent: int
    tables: _containers.RepeatedCompositeFieldContainer[ReplayStatus]
    def __init__(self, shard_id: _Optional[int] = ..., episodes: _Optional[int] = ..., real_transitions: _Optional[int] = ..., relabelled_transitions: _Optional[int] = ..., episodes_inserted: _Optional[int] = ..., episodes_evicted: _Optional[int] = ..., duplicates: _Optional[int] = ..., rejected: _Optional[int] = ..., samples_served: _Optional[int] = ..., batches_served: _Optional[int] = ..., relabel_p50_ms: _Optional[float] = ..., relabel_p99_ms: _Optional[float] = ..., rate_limiter: _Optional[_Union[RateLimiterState, _Mapping]] = ..., recent_success_rate: _Optional[float] = ..., actor_episodes: _Optional[_Mapping[str, int]] = ..., capacity_transitions: _Optional[int] = ..., relabel_queue_depth: _Optional[int] = ..., plan_pool_size: _Optional[int] = ..., strategy: _Optional[str] = ..., actor_next_sequence: _Optional[_Mapping[str, int]] = ..., actors_known: _Optional[int] = ..., agent: _Optional[int] = ..., tables: _Optional[_Iterable[_Union[ReplayStatus, _Mapping]]] = ...) -> None: ...

class LearnerStatus(_message.Message):
    __slots__ = ("gradient_steps", "updates_per_second", "actor_loss", "critic_loss", "entropy_coefficient", "entropy_coefficient_loss", "weight_version", "shard_lag_seconds", "shard_batches", "device", "batch_size", "agents")
    class ShardLagSecondsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: int
        value: float
        def __init__(self, key: _Optional[int] = ..., value: _Optional[float] = ...) -> None: ...
    class ShardBatchesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: int
        value: int
        def __init__(self, key: _Optional[int] = ..., value: _Optional[int] = ...) -> None: ...
    GRADIENT_STEPS_FIELD_NUMBER: _ClassVar[int]
    UPDATES_PER_SECOND_FIELD_NUMBER: _ClassVar[int]
    ACTOR_LOSS_FIELD_NUMBER: _ClassVar[int]
    CRITIC_LOSS_FIELD_NUMBER: _ClassVar[int]
    ENTROPY_COEFFICIENT_FIELD_NUMBER: _ClassVar[int]
    ENTROPY_COEFFICIENT_LOSS_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_VERSION_FIELD_NUMBER: _ClassVar[int]
    SHARD_LAG_SECONDS_FIELD_NUMBER: _ClassVar[int]
    SHARD_BATCHES_FIELD_NUMBER: _ClassVar[int]
    DEVICE_FIELD_NUMBER: _ClassVar[int]
    BATCH_SIZE_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    gradient_steps: int
    updates_per_second: float
    actor_loss: float
    critic_loss: float
    entropy_coefficient: float
    entropy_coefficient_loss: float
    weight_version: int
    shard_lag_seconds: _containers.ScalarMap[int, float]
    shard_batches: _containers.ScalarMap[int, int]
    device: str
    batch_size: int
    agents: _containers.RepeatedCompositeFieldContainer[LearnerAgentStatus]
    def __init__(self, gradient_steps: _Optional[int] = ..., updates_per_second: _Optional[float] = ..., actor_loss: _Optional[float] = ..., critic_loss: _Optional[float] = ..., entropy_coefficient: _Optional[float] = ..., entropy_coefficient_loss: _Optional[float] = ..., weight_version: _Optional[int] = ..., shard_lag_seconds: _Optional[_Mapping[int, float]] = ..., shard_batches: _Optional[_Mapping[int, int]] = ..., device: _Optional[str] = ..., batch_size: _Optional[int] = ..., agents: _Optional[_Iterable[_Union[LearnerAgentStatus, _Mapping]]] = ...) -> None: ...

class LearnerAgentStatus(_message.Message):
    __slots__ = ("agent", "actor_loss", "critic_loss", "entropy_coefficient", "entropy", "q_mean")
    AGENT_FIELD_NUMBER: _ClassVar[int]
    ACTOR_LOSS_FIELD_NUMBER: _ClassVar[int]
    CRITIC_LOSS_FIELD_NUMBER: _ClassVar[int]
    ENTROPY_COEFFICIENT_FIELD_NUMBER: _ClassVar[int]
    ENTROPY_FIELD_NUMBER: _ClassVar[int]
    Q_MEAN_FIELD_NUMBER: _ClassVar[int]
    agent: int
    actor_loss: float
    critic_loss: float
    entropy_coefficient: float
    entropy: float
    q_mean: float
    def __init__(self, agent: _Optional[int] = ..., actor_loss: _Optional[float] = ..., critic_loss: _Optional[float] = ..., entropy_coefficient: _Optional[float] = ..., entropy: _Optional[float] = ..., q_mean: _Optional[float] = ...) -> None: ...

class PlannerStatus(_message.Message):
    __slots__ = ("plans_served", "requests", "failures", "plan_p50_ms", "plan_p99_ms")
    PLANS_SERVED_FIELD_NUMBER: _ClassVar[int]
    REQUESTS_FIELD_NUMBER: _ClassVar[int]
    FAILURES_FIELD_NUMBER: _ClassVar[int]
    PLAN_P50_MS_FIELD_NUMBER: _ClassVar[int]
    PLAN_P99_MS_FIELD_NUMBER: _ClassVar[int]
    plans_served: int
    requests: int
    failures: int
    plan_p50_ms: float
    plan_p99_ms: float
    def __init__(self, plans_served: _Optional[int] = ..., requests: _Optional[int] = ..., failures: _Optional[int] = ..., plan_p50_ms: _Optional[float] = ..., plan_p99_ms: _Optional[float] = ...) -> None: ...

class ActorStatus(_message.Message):
    __slots__ = ("actor_id", "deterministic", "envs", "env_steps", "episodes", "episodes_acked", "weight_version", "spool_depth", "recent_success_rate", "evaluations", "last_evaluation_success_rate", "last_evaluation_env_steps", "agent")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    DETERMINISTIC_FIELD_NUMBER: _ClassVar[int]
    ENVS_FIELD_NUMBER: _ClassVar[int]
    ENV_STEPS_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    EPISODES_ACKED_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_VERSION_FIELD_NUMBER: _ClassVar[int]
    SPOOL_DEPTH_FIELD_NUMBER: _ClassVar[int]
    RECENT_SUCCESS_RATE_FIELD_NUMBER: _ClassVar[int]
    EVALUATIONS_FIELD_NUMBER: _ClassVar[int]
    LAST_EVALUATION_SUCCESS_RATE_FIELD_NUMBER: _ClassVar[int]
    LAST_EVALUATION_ENV_STEPS_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    deterministic: bool
    envs: int
    env_steps: int
    episodes: int
    episodes_acked: int
    weight_version: int
    spool_depth: int
    recent_success_rate: float
    evaluations: int
    last_evaluation_success_rate: float
    last_evaluation_env_steps: int
    agent: int
    def __init__(self, actor_id: _Optional[str] = ..., deterministic: _Optional[bool] = ..., envs: _Optional[int] = ..., env_steps: _Optional[int] = ..., episodes: _Optional[int] = ..., episodes_acked: _Optional[int] = ..., weight_version: _Optional[int] = ..., spool_depth: _Optional[int] = ..., recent_success_rate: _Optional[float] = ..., evaluations: _Optional[int] = ..., last_evaluation_success_rate: _Optional[float] = ..., last_evaluation_env_steps: _Optional[int] = ..., agent: _Optional[int] = ...) -> None: ...
