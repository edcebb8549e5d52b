from l2e.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class InsertStatus(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    INSERT_STATUS_UNSPECIFIED: _ClassVar[InsertStatus]
    INSERT_STATUS_STORED: _ClassVar[InsertStatus]
    INSERT_STATUS_DUPLICATE: _ClassVar[InsertStatus]
    INSERT_STATUS_REJECTED: _ClassVar[InsertStatus]
INSERT_STATUS_UNSPECIFIED: InsertStatus
INSERT_STATUS_STORED: InsertStatus
INSERT_STATUS_DUPLICATE: InsertStatus
INSERT_STATUS_REJECTED: InsertStatus

class Episode(_message.Message):
    __slots__ = ("actor_id", "sequence", "scenario", "plan", "steps", "obs_dim", "observations", "action_dim", "actions", "goal_dim", "achieved_goals", "weights_version", "episode_return", "success", "env_steps", "terminated", "agent")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    PLAN_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    OBS_DIM_FIELD_NUMBER: _ClassVar[int]
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    ACTION_DIM_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    GOAL_DIM_FIELD_NUMBER: _ClassVar[int]
    ACHIEVED_GOALS_FIELD_NUMBER: _ClassVar[int]
    WEIGHTS_VERSION_FIELD_NUMBER: _ClassVar[int]
    EPISODE_RETURN_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    ENV_STEPS_FIELD_NUMBER: _ClassVar[int]
    TERMINATED_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    sequence: int
    scenario: _common_pb2.Scenario
    plan: _common_pb2.Plan
    steps: int
    obs_dim: int
    observations: _containers.RepeatedScalarFieldContainer[float]
    action_dim: int
    actions: _containers.RepeatedScalarFieldContainer[float]
    goal_dim: int
    achieved_goals: _containers.RepeatedScalarFieldContainer[float]
    weights_version: int
    episode_return: float
    success: bool
    env_steps: int
    terminated: bool
    agent: int
    def __init__(self, actor_id: _Optional[str] = ..., sequence: _Optional[int] = ..., scenario: _Optional[_Union[_common_pb2.Scenario, str]] = ..., plan: _Optional[_Union[_common_pb2.Plan, _Mapping]] = ..., steps: _Optional[int] = ..., obs_dim: _Optional[int] = ..., observations: _Optional[_Iterable[float]] = ..., action_dim: _Optional[int] = ..., actions: _Optional[_Iterable[float]] = ..., goal_dim: _Optional[int] = ..., achieved_goals: _Optional[_Iterable[float]] = ..., weights_version: _Optional[int] = ..., episode_return: _Optional[float] = ..., success: _Optional[bool] = ..., env_steps: _Optional[int] = ..., terminated: _Optional[bool] = ..., agent: _Optional[int] = ...) -> None: ...

class InsertEpisodesRequest(_message.Message):
    __slots__ = ("episode",)
    EPISODE_FIELD_NUMBER: _ClassVar[int]
    episode: Episode
    def __init__(self, episode: _Optional[_Union[Episode, _Mapping]] = ...) -> None: ...

class InsertAck(_message.Message):
    __slots__ = ("actor_id", "sequence", "status", "error", "stored_episodes", "stored_transitions", "shard_id")
    ACTOR_ID_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    STORED_EPISODES_FIELD_NUMBER: _ClassVar[int]
    STORED_TRANSITIONS_FIELD_NUMBER: _ClassVar[int]
    SHARD_ID_FIELD_NUMBER: _ClassVar[int]
    actor_id: str
    sequence: int
    status: InsertStatus
    error: str
    stored_episodes: int
    stored_transitions: int
    shard_id: int
    def __init__(self, actor_id: _Optional[str] = ..., sequence: _Optional[int] = ..., status: _Optional[_Union[InsertStatus, str]] = ..., error: _Optional[str] = ..., stored_episodes: _Optional[int] = ..., stored_transitions: _Optional[int] = ..., shard_id: _Optional[int] = ...) -> None: ...

class SampleRequest(_message.Message):
    __slots__ = ("batch_size", "num_batches", "seed", "min_size", "agent")
    BATCH_SIZE_FIELD_NUMBER: _ClassVar[int]
    NUM_BATCHES_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    MIN_SIZE_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    batch_size: int
    num_batches: int
    seed: int
    min_size: int
    agent: int
    def __init__(self, batch_size: _Optional[int] = ..., num_batches: _Optional[int] = ..., seed: _Optional[int] = ..., min_size: _Optional[int] = ..., agent: _Optional[int] = ...) -> None: ...

class SampleBatch(_message.Message):
    __slots__ = ("batch_size", "obs_dim", "action_dim", "obs", "action", "reward", "next_obs", "done", "shard_id", "batch_index", "relabelled", "agent")
    BATCH_SIZE_FIELD_NUMBER: _ClassVar[int]
    OBS_DIM_FIELD_NUMBER: _ClassVar[int]
    ACTION_DIM_FIELD_NUMBER: _ClassVar[int]
    OBS_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    NEXT_OBS_FIELD_NUMBER: _ClassVar[int]
    DONE_FIELD_NUMBER: _ClassVar[int]
    SHARD_ID_FIELD_NUMBER: _ClassVar[int]
    BATCH_INDEX_FIELD_NUMBER: _ClassVar[int]
    RELABELLED_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    batch_size: int
    obs_dim: int
    action_dim: int
    obs: bytes
    action: bytes
    reward: bytes
    next_obs: bytes
    done: bytes
    shard_id: int
    batch_index: int
    relabelled: int
    agent: int
    def __init__(self, batch_size: _Optional[int] = ..., obs_dim: _Optional[int] = ..., action_dim: _Optional[int] = ..., obs: _Optional[bytes] = ..., action: _Optional[bytes] = ..., reward: _Optional[bytes] = ..., next_obs: _Optional[bytes] = ..., done: _Optional[bytes] = ..., shard_id: _Optional[int] = ..., batch_index: _Optional[int] = ..., relabelled: _Optional[int] = ..., agent: _Optional[int] = ...) -> None: ...
