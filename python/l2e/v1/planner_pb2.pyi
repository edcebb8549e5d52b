from l2e.v1 import common_pb2 as _common_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Rect(_message.Message):
    __slots__ = ("x0", "y0", "x1", "y1")
    X0_FIELD_NUMBER: _ClassVar[int]
    Y0_FIELD_NUMBER: _ClassVar[int]
    X1_FIELD_NUMBER: _ClassVar[int]
    Y1_FIELD_NUMBER: _ClassVar[int]
    x0: float
    y0: float
    x1: float
    y1: float
    def __init__(self, x0: _Optional[float] = ..., y0: _Optional[float] = ..., x1: _Optional[float] = ..., y1: _Optional[float] = ...) -> None: ...

class PushProblem(_message.Message):
    __slots__ = ("finger_x", "finger_y", "finger_z", "box_x", "box_y", "box_z", "goal_x", "goal_y")
    FINGER_X_FIELD_NUMBER: _ClassVar[int]
    FINGER_Y_FIELD_NUMBER: _ClassVar[int]
    FINGER_Z_FIELD_NUMBER: _ClassVar[int]
    BOX_X_FIELD_NUMBER: _ClassVar[int]
    BOX_Y_FIELD_NUMBER: _ClassVar[int]
    BOX_Z_FIELD_NUMBER: _ClassVar[int]
    GOAL_X_FIELD_NUMBER: _ClassVar[int]
    GOAL_Y_FIELD_NUMBER: _ClassVar[int]
    finger_x: float
    finger_y: float
    finger_z: float
    box_x: float
    box_y: float
    box_z: float
    goal_x: float
    goal_y: float
    def __init__(self, finger_x: _Optional[float] = ..., finger_y: _Optional[float] = ..., finger_z: _Optional[float] = ..., box_x: _Optional[float] = ..., box_y: _Optional[float] = ..., box_z: _Optional[float] = ..., goal_x: _Optional[float] = ..., goal_y: _Optional[float] = ...) -> None: ...

class MazeProblem(_message.Message):
    __slots__ = ("start_x", "start_y", "goal_x", "goal_y", "obstacles")
    START_X_FIELD_NUMBER: _ClassVar[int]
    START_Y_FIELD_NUMBER: _ClassVar[int]
    GOAL_X_FIELD_NUMBER: _ClassVar[int]
    GOAL_Y_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    start_x: float
    start_y: float
    goal_x: float
    goal_y: float
    obstacles: _containers.RepeatedCompositeFieldContainer[Rect]
    def __init__(self, start_x: _Optional[float] = ..., start_y: _Optional[float] = ..., goal_x: _Optional[float] = ..., goal_y: _Optional[float] = ..., obstacles: _Optional[_Iterable[_Union[Rect, _Mapping]]] = ...) -> None: ...

class PlanProblem(_message.Message):
    __slots__ = ("scenario", "push", "maze", "length", "intermediate_keyframes", "seed")
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    PUSH_FIELD_NUMBER: _ClassVar[int]
    MAZE_FIELD_NUMBER: _ClassVar[int]
    LENGTH_FIELD_NUMBER: _ClassVar[int]
    INTERMEDIATE_KEYFRAMES_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    scenario: _common_pb2.Scenario
    push: PushProblem
    maze: MazeProblem
    length: int
    intermediate_keyframes: int
    seed: int
    def __init__(self, scenario: _Optional[_Union[_common_pb2.Scenario, str]] = ..., push: _Optional[_Union[PushProblem, _Mapping]] = ..., maze: _Optional[_Union[MazeProblem, _Mapping]] = ..., length: _Optional[int] = ..., intermediate_keyframes: _Optional[int] = ..., seed: _Optional[int] = ...) -> None: ...

class PlanRequest(_message.Message):
    __slots__ = ("problem",)
    PROBLEM_FIELD_NUMBER: _ClassVar[int]
    problem: PlanProblem
    def __init__(self, problem: _Optional[_Union[PlanProblem, _Mapping]] = ...) -> None: ...

class PlanResponse(_message.Message):
    __slots__ = ("plan",)
    PLAN_FIELD_NUMBER: _ClassVar[int]
    plan: _common_pb2.Plan
    def __init__(self, plan: _Optional[_Union[_common_pb2.Plan, _Mapping]] = ...) -> None: ...

class PlanBatchRequest(_message.Message):
    __slots__ = ("problems",)
    PROBLEMS_FIELD_NUMBER: _ClassVar[int]
    problems: _containers.RepeatedCompositeFieldContainer[PlanProblem]
    def __init__(self, problems: _Optional[_Iterable[_Union[PlanProblem, _Mapping]]] = ...) -> None: ...

class PlanResult(_message.Message):
    __slots__ = ("plan", "error")
    PLAN_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    plan: _common_pb2.Plan
    error: str
    def __init__(self, plan: _Optional[_Union[_common_pb2.Plan, _Mapping]] = ..., error: _Optional[str] = ...) -> None: ...

class PlanBatchResponse(_message.Message):
    __slots__ = ("results",)
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[PlanResult]
    def __init__(self, results: _Optional[_Iterable[_Union[PlanResult, _Mapping]]] = ...) -> None: ...
