from l2e.v1 import common_pb2 as _common_pb2
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class Weights(_message.Message):
    __slots__ = ("version", "format", "data", "agent")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    FORMAT_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    version: int
    format: str
    data: bytes
    agent: int
    def __init__(self, version: _Optional[int] = ..., format: _Optional[str] = ..., data: _Optional[bytes] = ..., agent: _Optional[int] = ...) -> None: ...

class SubscribeWeightsRequest(_message.Message):
    __slots__ = ("after_version", "agent")
    AFTER_VERSION_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    after_version: int
    agent: int
    def __init__(self, after_version: _Optional[int] = ..., agent: _Optional[int] = ...) -> None: ...

class GetLatestWeightsRequest(_message.Message):
    __slots__ = ("agent",)
    AGENT_FIELD_NUMBER: _ClassVar[int]
    agent: int
    def __init__(self, agent: _Optional[int] = ...) -> None: ...
