from polycube.v1 import state_pb2 as _state_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class MeshFormat(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    MESH_FORMAT_UNSPECIFIED: _ClassVar[MeshFormat]
    MESH_FORMAT_MEDIT: _ClassVar[MeshFormat]
    MESH_FORMAT_VTK: _ClassVar[MeshFormat]
    MESH_FORMAT_VTU: _ClassVar[MeshFormat]
    MESH_FORMAT_MSH: _ClassVar[MeshFormat]
    MESH_FORMAT_MSH_BINARY: _ClassVar[MeshFormat]
    MESH_FORMAT_INP: _ClassVar[MeshFormat]
    MESH_FORMAT_STL: _ClassVar[MeshFormat]
    MESH_FORMAT_OBJ: _ClassVar[MeshFormat]
    MESH_FORMAT_PLY: _ClassVar[MeshFormat]
    MESH_FORMAT_OFF: _ClassVar[MeshFormat]

class Artifact(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ARTIFACT_UNSPECIFIED: _ClassVar[Artifact]
    ARTIFACT_LABELS: _ClassVar[Artifact]
    ARTIFACT_DOMAIN: _ClassVar[Artifact]
    ARTIFACT_HEX: _ClassVar[Artifact]
    ARTIFACT_REPORT: _ClassVar[Artifact]
    ARTIFACT_INPUT: _ClassVar[Artifact]
    ARTIFACT_STATE: _ClassVar[Artifact]
    ARTIFACT_INPUT_PNG: _ClassVar[Artifact]
    ARTIFACT_DOMAIN_PNG: _ClassVar[Artifact]
    ARTIFACT_HEX_PNG: _ClassVar[Artifact]
    ARTIFACT_REPORT_HTML: _ClassVar[Artifact]
    ARTIFACT_QUALITY_SVG: _ClassVar[Artifact]
    ARTIFACT_QUALITY_RAW_SVG: _ClassVar[Artifact]
MESH_FORMAT_UNSPECIFIED: MeshFormat
MESH_FORMAT_MEDIT: MeshFormat
MESH_FORMAT_VTK: MeshFormat
MESH_FORMAT_VTU: MeshFormat
MESH_FORMAT_MSH: MeshFormat
MESH_FORMAT_MSH_BINARY: MeshFormat
MESH_FORMAT_INP: MeshFormat
MESH_FORMAT_STL: MeshFormat
MESH_FORMAT_OBJ: MeshFormat
MESH_FORMAT_PLY: MeshFormat
MESH_FORMAT_OFF: MeshFormat
ARTIFACT_UNSPECIFIED: Artifact
ARTIFACT_LABELS: Artifact
ARTIFACT_DOMAIN: Artifact
ARTIFACT_HEX: Artifact
ARTIFACT_REPORT: Artifact
ARTIFACT_INPUT: Artifact
ARTIFACT_STATE: Artifact
ARTIFACT_INPUT_PNG: Artifact
ARTIFACT_DOMAIN_PNG: Artifact
ARTIFACT_HEX_PNG: Artifact
ARTIFACT_REPORT_HTML: Artifact
ARTIFACT_QUALITY_SVG: Artifact
ARTIFACT_QUALITY_RAW_SVG: Artifact

class UploadHeader(_message.Message):
    __slots__ = ("name", "format", "total_bytes")
    NAME_FIELD_NUMBER: _ClassVar[int]
    FORMAT_FIELD_NUMBER: _ClassVar[int]
    TOTAL_BYTES_FIELD_NUMBER: _ClassVar[int]
    name: str
    format: MeshFormat
    total_bytes: int
    def __init__(self, name: _Optional[str] = ..., format: _Optional[_Union[MeshFormat, str]] = ..., total_bytes: _Optional[int] = ...) -> None: ...

class UploadMeshRequest(_message.Message):
    __slots__ = ("header", "chunk")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    CHUNK_FIELD_NUMBER: _ClassVar[int]
    header: UploadHeader
    chunk: bytes
    def __init__(self, header: _Optional[_Union[UploadHeader, _Mapping]] = ..., chunk: _Optional[bytes] = ...) -> None: ...

class InspectResponse(_message.Message):
    __slots__ = ("report_json",)
    REPORT_JSON_FIELD_NUMBER: _ClassVar[int]
    report_json: str
    def __init__(self, report_json: _Optional[str] = ...) -> None: ...

class LoadMeshRequest(_message.Message):
    __slots__ = ("path", "format", "name")
    PATH_FIELD_NUMBER: _ClassVar[int]
    FORMAT_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    path: str
    format: MeshFormat
    name: str
    def __init__(self, path: _Optional[str] = ..., format: _Optional[_Union[MeshFormat, str]] = ..., name: _Optional[str] = ...) -> None: ...

class GetMeshInfoRequest(_message.Message):
    __slots__ = ("mesh_id",)
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    def __init__(self, mesh_id: _Optional[str] = ...) -> None: ...

class MeshInfo(_message.Message):
    __slots__ = ("mesh_id", "name", "input_vertices", "input_tets", "vertices", "tets", "boundary_facets", "split_tets", "topology", "warnings", "history", "runnable", "report_json", "memory_bytes", "surface_triangles")
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    INPUT_VERTICES_FIELD_NUMBER: _ClassVar[int]
    INPUT_TETS_FIELD_NUMBER: _ClassVar[int]
    VERTICES_FIELD_NUMBER: _ClassVar[int]
    TETS_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_FACETS_FIELD_NUMBER: _ClassVar[int]
    SPLIT_TETS_FIELD_NUMBER: _ClassVar[int]
    TOPOLOGY_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    HISTORY_FIELD_NUMBER: _ClassVar[int]
    RUNNABLE_FIELD_NUMBER: _ClassVar[int]
    REPORT_JSON_FIELD_NUMBER: _ClassVar[int]
    MEMORY_BYTES_FIELD_NUMBER: _ClassVar[int]
    SURFACE_TRIANGLES_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    name: str
    input_vertices: int
    input_tets: int
    vertices: int
    tets: int
    boundary_facets: int
    split_tets: int
    topology: _state_pb2.TopologySummary
    warnings: _containers.RepeatedScalarFieldContainer[str]
    history: _containers.RepeatedCompositeFieldContainer[_state_pb2.HistoryEntry]
    runnable: _containers.RepeatedScalarFieldContainer[_state_pb2.Stage]
    report_json: str
    memory_bytes: int
    surface_triangles: int
    def __init__(self, mesh_id: _Optional[str] = ..., name: _Optional[str] = ..., input_vertices: _Optional[int] = ..., input_tets: _Optional[int] = ..., vertices: _Optional[int] = ..., tets: _Optional[int] = ..., boundary_facets: _Optional[int] = ..., split_tets: _Optional[int] = ..., topology: _Optional[_Union[_state_pb2.TopologySummary, _Mapping]] = ..., warnings: _Optional[_Iterable[str]] = ..., history: _Optional[_Iterable[_Union[_state_pb2.HistoryEntry, _Mapping]]] = ..., runnable: _Optional[_Iterable[_Union[_state_pb2.Stage, str]]] = ..., report_json: _Optional[str] = ..., memory_bytes: _Optional[int] = ..., surface_triangles: _Optional[int] = ...) -> None: ...

class ListMeshesRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ListMeshesResponse(_message.Message):
    __slots__ = ("meshes",)
    MESHES_FIELD_NUMBER: _ClassVar[int]
    meshes: _containers.RepeatedCompositeFieldContainer[MeshInfo]
    def __init__(self, meshes: _Optional[_Iterable[_Union[MeshInfo, _Mapping]]] = ...) -> None: ...

class ExportArtifactRequest(_message.Message):
    __slots__ = ("mesh_id", "artifact", "format")
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    ARTIFACT_FIELD_NUMBER: _ClassVar[int]
    FORMAT_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    artifact: Artifact
    format: MeshFormat
    def __init__(self, mesh_id: _Optional[str] = ..., artifact: _Optional[_Union[Artifact, str]] = ..., format: _Optional[_Union[MeshFormat, str]] = ...) -> None: ...

class ExportChunk(_message.Message):
    __slots__ = ("file_name", "data")
    FILE_NAME_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    file_name: str
    data: bytes
    def __init__(self, file_name: _Optional[str] = ..., data: _Optional[bytes] = ...) -> None: ...

class DeleteMeshRequest(_message.Message):
    __slots__ = ("mesh_id",)
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    def __init__(self, mesh_id: _Optional[str] = ...) -> None: ...

class DeleteMeshResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class StageRequest(_message.Message):
    __slots__ = ("mesh_id", "implementation", "params")
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    IMPLEMENTATION_FIELD_NUMBER: _ClassVar[int]
    PARAMS_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    implementation: str
    params: _state_pb2.StageParams
    def __init__(self, mesh_id: _Optional[str] = ..., implementation: _Optional[str] = ..., params: _Optional[_Union[_state_pb2.StageParams, _Mapping]] = ...) -> None: ...

class StageResult(_message.Message):
    __slots__ = ("mesh_id", "stage", "implementation", "seconds", "report_json", "history")
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    STAGE_FIELD_NUMBER: _ClassVar[int]
    IMPLEMENTATION_FIELD_NUMBER: _ClassVar[int]
    SECONDS_FIELD_NUMBER: _ClassVar[int]
    REPORT_JSON_FIELD_NUMBER: _ClassVar[int]
    HISTORY_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    stage: _state_pb2.Stage
    implementation: str
    seconds: float
    report_json: str
    history: _containers.RepeatedCompositeFieldContainer[_state_pb2.HistoryEntry]
    def __init__(self, mesh_id: _Optional[str] = ..., stage: _Optional[_Union[_state_pb2.Stage, str]] = ..., implementation: _Optional[str] = ..., seconds: _Optional[float] = ..., report_json: _Optional[str] = ..., history: _Optional[_Iterable[_Union[_state_pb2.HistoryEntry, _Mapping]]] = ...) -> None: ...

class Progress(_message.Message):
    __slots__ = ("stage", "implementation", "fraction", "message")
    STAGE_FIELD_NUMBER: _ClassVar[int]
    IMPLEMENTATION_FIELD_NUMBER: _ClassVar[int]
    FRACTION_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    stage: _state_pb2.Stage
    implementation: str
    fraction: float
    message: str
    def __init__(self, stage: _Optional[_Union[_state_pb2.Stage, str]] = ..., implementation: _Optional[str] = ..., fraction: _Optional[float] = ..., message: _Optional[str] = ...) -> None: ...

class StageEvent(_message.Message):
    __slots__ = ("progress", "result")
    PROGRESS_FIELD_NUMBER: _ClassVar[int]
    RESULT_FIELD_NUMBER: _ClassVar[int]
    progress: Progress
    result: StageResult
    def __init__(self, progress: _Optional[_Union[Progress, _Mapping]] = ..., result: _Optional[_Union[StageResult, _Mapping]] = ...) -> None: ...

class StageChoice(_message.Message):
    __slots__ = ("stage", "implementation", "params")
    STAGE_FIELD_NUMBER: _ClassVar[int]
    IMPLEMENTATION_FIELD_NUMBER: _ClassVar[int]
    PARAMS_FIELD_NUMBER: _ClassVar[int]
    stage: _state_pb2.Stage
    implementation: str
    params: _state_pb2.StageParams
    def __init__(self, stage: _Optional[_Union[_state_pb2.Stage, str]] = ..., implementation: _Optional[str] = ..., params: _Optional[_Union[_state_pb2.StageParams, _Mapping]] = ...) -> None: ...

class RunPipelineRequest(_message.Message):
    __slots__ = ("mesh_id", "choices", "first", "last", "stop_at_unimplemented")
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    CHOICES_FIELD_NUMBER: _ClassVar[int]
    FIRST_FIELD_NUMBER: _ClassVar[int]
    LAST_FIELD_NUMBER: _ClassVar[int]
    STOP_AT_UNIMPLEMENTED_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    choices: _containers.RepeatedCompositeFieldContainer[StageChoice]
    first: _state_pb2.Stage
    last: _state_pb2.Stage
    stop_at_unimplemented: bool
    def __init__(self, mesh_id: _Optional[str] = ..., choices: _Optional[_Iterable[_Union[StageChoice, _Mapping]]] = ..., first: _Optional[_Union[_state_pb2.Stage, str]] = ..., last: _Optional[_Union[_state_pb2.Stage, str]] = ..., stop_at_unimplemented: _Optional[bool] = ...) -> None: ...

class PipelineDone(_message.Message):
    __slots__ = ("mesh_id", "report_json", "not_implemented", "message", "verdict")
    MESH_ID_FIELD_NUMBER: _ClassVar[int]
    REPORT_JSON_FIELD_NUMBER: _ClassVar[int]
    NOT_IMPLEMENTED_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    VERDICT_FIELD_NUMBER: _ClassVar[int]
    mesh_id: str
    report_json: str
    not_implemented: _containers.RepeatedScalarFieldContainer[_state_pb2.Stage]
    message: str
    verdict: Verdict
    def __init__(self, mesh_id: _Optional[str] = ..., report_json: _Optional[str] = ..., not_implemented: _Optional[_Iterable[_Union[_state_pb2.Stage, str]]] = ..., message: _Optional[str] = ..., verdict: _Optional[_Union[Verdict, _Mapping]] = ...) -> None: ...

class Verdict(_message.Message):
    __slots__ = ("valid", "reasons", "labels", "line")
    VALID_FIELD_NUMBER: _ClassVar[int]
    REASONS_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    LINE_FIELD_NUMBER: _ClassVar[int]
    valid: bool
    reasons: _containers.RepeatedScalarFieldContainer[str]
    labels: str
    line: str
    def __init__(self, valid: _Optional[bool] = ..., reasons: _Optional[_Iterable[str]] = ..., labels: _Optional[str] = ..., line: _Optional[str] = ...) -> None: ...

class PipelineEvent(_message.Message):
    __slots__ = ("started", "progress", "stage_done", "done")
    STARTED_FIELD_NUMBER: _ClassVar[int]
    PROGRESS_FIELD_NUMBER: _ClassVar[int]
    STAGE_DONE_FIELD_NUMBER: _ClassVar[int]
    DONE_FIELD_NUMBER: _ClassVar[int]
    started: StageChoice
    progress: Progress
    stage_done: StageResult
    done: PipelineDone
    def __init__(self, started: _Optional[_Union[StageChoice, _Mapping]] = ..., progress: _Optional[_Union[Progress, _Mapping]] = ..., stage_done: _Optional[_Union[StageResult, _Mapping]] = ..., done: _Optional[_Union[PipelineDone, _Mapping]] = ...) -> None: ...

class Implementation(_message.Message):
    __slots__ = ("stage", "name", "version", "builtin", "path", "is_default")
    STAGE_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    BUILTIN_FIELD_NUMBER: _ClassVar[int]
    PATH_FIELD_NUMBER: _ClassVar[int]
    IS_DEFAULT_FIELD_NUMBER: _ClassVar[int]
    stage: _state_pb2.Stage
    name: str
    version: str
    builtin: bool
    path: str
    is_default: bool
    def __init__(self, stage: _Optional[_Union[_state_pb2.Stage, str]] = ..., name: _Optional[str] = ..., version: _Optional[str] = ..., builtin: _Optional[bool] = ..., path: _Optional[str] = ..., is_default: _Optional[bool] = ...) -> None: ...

class ListImplementationsRequest(_message.Message):
    __slots__ = ("stage",)
    STAGE_FIELD_NUMBER: _ClassVar[int]
    stage: _state_pb2.Stage
    def __init__(self, stage: _Optional[_Union[_state_pb2.Stage, str]] = ...) -> None: ...

class ListImplementationsResponse(_message.Message):
    __slots__ = ("implementations", "unimplemented")
    IMPLEMENTATIONS_FIELD_NUMBER: _ClassVar[int]
    UNIMPLEMENTED_FIELD_NUMBER: _ClassVar[int]
    implementations: _containers.RepeatedCompositeFieldContainer[Implementation]
    unimplemented: _containers.RepeatedScalarFieldContainer[_state_pb2.Stage]
    def __init__(self, implementations: _Optional[_Iterable[_Union[Implementation, _Mapping]]] = ..., unimplemented: _Optional[_Iterable[_Union[_state_pb2.Stage, str]]] = ...) -> None: ...

class LoadPluginRequest(_message.Message):
    __slots__ = ("file_name",)
    FILE_NAME_FIELD_NUMBER: _ClassVar[int]
    file_name: str
    def __init__(self, file_name: _Optional[str] = ...) -> None: ...

class LoadPluginResponse(_message.Message):
    __slots__ = ("implementations",)
    IMPLEMENTATIONS_FIELD_NUMBER: _ClassVar[int]
    implementations: _containers.RepeatedCompositeFieldContainer[Implementation]
    def __init__(self, implementations: _Optional[_Iterable[_Union[Implementation, _Mapping]]] = ...) -> None: ...

class UnloadPluginRequest(_message.Message):
    __slots__ = ("file_name",)
    FILE_NAME_FIELD_NUMBER: _ClassVar[int]
    file_name: str
    def __init__(self, file_name: _Optional[str] = ...) -> None: ...

class UnloadPluginResponse(_message.Message):
    __slots__ = ("removed",)
    REMOVED_FIELD_NUMBER: _ClassVar[int]
    removed: _containers.RepeatedCompositeFieldContainer[Implementation]
    def __init__(self, removed: _Optional[_Iterable[_Union[Implementation, _Mapping]]] = ...) -> None: ...
