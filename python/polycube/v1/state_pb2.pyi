from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Stage(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    STAGE_UNSPECIFIED: _ClassVar[Stage]
    STAGE_CUT: _ClassVar[Stage]
    STAGE_QUATERNION_FIELD: _ClassVar[Stage]
    STAGE_ROUNDING: _ClassVar[Stage]
    STAGE_HARD_ALIGN: _ClassVar[Stage]
    STAGE_QUANTIZE: _ClassVar[Stage]
    STAGE_REPAIR: _ClassVar[Stage]
    STAGE_EXTRACT_HEX: _ClassVar[Stage]
    STAGE_IMPROVE_HEX: _ClassVar[Stage]
    STAGE_TETRAHEDRALIZE: _ClassVar[Stage]
STAGE_UNSPECIFIED: Stage
STAGE_CUT: Stage
STAGE_QUATERNION_FIELD: Stage
STAGE_ROUNDING: Stage
STAGE_HARD_ALIGN: Stage
STAGE_QUANTIZE: Stage
STAGE_REPAIR: Stage
STAGE_EXTRACT_HEX: Stage
STAGE_IMPROVE_HEX: Stage
STAGE_TETRAHEDRALIZE: Stage

class StageParams(_message.Message):
    __slots__ = ("values",)
    class ValuesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    VALUES_FIELD_NUMBER: _ClassVar[int]
    values: _containers.ScalarMap[str, str]
    def __init__(self, values: _Optional[_Mapping[str, str]] = ...) -> None: ...

class TopologySummary(_message.Message):
    __slots__ = ("components", "boundary_components", "genus", "voids")
    COMPONENTS_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_COMPONENTS_FIELD_NUMBER: _ClassVar[int]
    GENUS_FIELD_NUMBER: _ClassVar[int]
    VOIDS_FIELD_NUMBER: _ClassVar[int]
    components: int
    boundary_components: int
    genus: int
    voids: int
    def __init__(self, components: _Optional[int] = ..., boundary_components: _Optional[int] = ..., genus: _Optional[int] = ..., voids: _Optional[int] = ...) -> None: ...

class PreparedMesh(_message.Message):
    __slots__ = ("name", "input_vertices", "input_tets", "positions", "tets", "tet_origin", "split_tets", "warnings", "topology", "split_edges", "split_facets", "boundary_refs")
    NAME_FIELD_NUMBER: _ClassVar[int]
    INPUT_VERTICES_FIELD_NUMBER: _ClassVar[int]
    INPUT_TETS_FIELD_NUMBER: _ClassVar[int]
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    TETS_FIELD_NUMBER: _ClassVar[int]
    TET_ORIGIN_FIELD_NUMBER: _ClassVar[int]
    SPLIT_TETS_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    TOPOLOGY_FIELD_NUMBER: _ClassVar[int]
    SPLIT_EDGES_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FACETS_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_REFS_FIELD_NUMBER: _ClassVar[int]
    name: str
    input_vertices: int
    input_tets: int
    positions: _containers.RepeatedScalarFieldContainer[float]
    tets: _containers.RepeatedScalarFieldContainer[int]
    tet_origin: _containers.RepeatedScalarFieldContainer[int]
    split_tets: int
    warnings: _containers.RepeatedScalarFieldContainer[str]
    topology: TopologySummary
    split_edges: int
    split_facets: int
    boundary_refs: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, name: _Optional[str] = ..., input_vertices: _Optional[int] = ..., input_tets: _Optional[int] = ..., positions: _Optional[_Iterable[float]] = ..., tets: _Optional[_Iterable[int]] = ..., tet_origin: _Optional[_Iterable[int]] = ..., split_tets: _Optional[int] = ..., warnings: _Optional[_Iterable[str]] = ..., topology: _Optional[_Union[TopologySummary, _Mapping]] = ..., split_edges: _Optional[int] = ..., split_facets: _Optional[int] = ..., boundary_refs: _Optional[_Iterable[int]] = ...) -> None: ...

class SurfaceMesh(_message.Message):
    __slots__ = ("name", "positions", "triangles", "refs", "lines", "shells", "warnings")
    NAME_FIELD_NUMBER: _ClassVar[int]
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    TRIANGLES_FIELD_NUMBER: _ClassVar[int]
    REFS_FIELD_NUMBER: _ClassVar[int]
    LINES_FIELD_NUMBER: _ClassVar[int]
    SHELLS_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    name: str
    positions: _containers.RepeatedScalarFieldContainer[float]
    triangles: _containers.RepeatedScalarFieldContainer[int]
    refs: _containers.RepeatedScalarFieldContainer[int]
    lines: _containers.RepeatedScalarFieldContainer[int]
    shells: int
    warnings: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, name: _Optional[str] = ..., positions: _Optional[_Iterable[float]] = ..., triangles: _Optional[_Iterable[int]] = ..., refs: _Optional[_Iterable[int]] = ..., lines: _Optional[_Iterable[int]] = ..., shells: _Optional[int] = ..., warnings: _Optional[_Iterable[str]] = ...) -> None: ...

class Chart(_message.Message):
    __slots__ = ("tet_vertices", "vertex_origin")
    TET_VERTICES_FIELD_NUMBER: _ClassVar[int]
    VERTEX_ORIGIN_FIELD_NUMBER: _ClassVar[int]
    tet_vertices: _containers.RepeatedScalarFieldContainer[int]
    vertex_origin: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, tet_vertices: _Optional[_Iterable[int]] = ..., vertex_origin: _Optional[_Iterable[int]] = ...) -> None: ...

class Cut(_message.Message):
    __slots__ = ("cut_facets", "sides", "patch_of", "patch_count", "cut_edges", "complex_edges", "chart")
    CUT_FACETS_FIELD_NUMBER: _ClassVar[int]
    SIDES_FIELD_NUMBER: _ClassVar[int]
    PATCH_OF_FIELD_NUMBER: _ClassVar[int]
    PATCH_COUNT_FIELD_NUMBER: _ClassVar[int]
    CUT_EDGES_FIELD_NUMBER: _ClassVar[int]
    COMPLEX_EDGES_FIELD_NUMBER: _ClassVar[int]
    CHART_FIELD_NUMBER: _ClassVar[int]
    cut_facets: _containers.RepeatedScalarFieldContainer[int]
    sides: _containers.RepeatedScalarFieldContainer[int]
    patch_of: _containers.RepeatedScalarFieldContainer[int]
    patch_count: int
    cut_edges: _containers.RepeatedScalarFieldContainer[int]
    complex_edges: _containers.RepeatedScalarFieldContainer[int]
    chart: Chart
    def __init__(self, cut_facets: _Optional[_Iterable[int]] = ..., sides: _Optional[_Iterable[int]] = ..., patch_of: _Optional[_Iterable[int]] = ..., patch_count: _Optional[int] = ..., cut_edges: _Optional[_Iterable[int]] = ..., complex_edges: _Optional[_Iterable[int]] = ..., chart: _Optional[_Union[Chart, _Mapping]] = ...) -> None: ...

class Quaternions(_message.Message):
    __slots__ = ("values",)
    VALUES_FIELD_NUMBER: _ClassVar[int]
    values: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, values: _Optional[_Iterable[float]] = ...) -> None: ...

class Labels(_message.Message):
    __slots__ = ("values",)
    VALUES_FIELD_NUMBER: _ClassVar[int]
    values: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, values: _Optional[_Iterable[int]] = ...) -> None: ...

class RoundingProgress(_message.Message):
    __slots__ = ("iterations", "label_changes", "complete")
    ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    LABEL_CHANGES_FIELD_NUMBER: _ClassVar[int]
    COMPLETE_FIELD_NUMBER: _ClassVar[int]
    iterations: int
    label_changes: _containers.RepeatedScalarFieldContainer[int]
    complete: bool
    def __init__(self, iterations: _Optional[int] = ..., label_changes: _Optional[_Iterable[int]] = ..., complete: _Optional[bool] = ...) -> None: ...

class Transition(_message.Message):
    __slots__ = ("rotation", "translation")
    ROTATION_FIELD_NUMBER: _ClassVar[int]
    TRANSLATION_FIELD_NUMBER: _ClassVar[int]
    rotation: int
    translation: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, rotation: _Optional[int] = ..., translation: _Optional[_Iterable[float]] = ...) -> None: ...

class Transitions(_message.Message):
    __slots__ = ("values",)
    VALUES_FIELD_NUMBER: _ClassVar[int]
    values: _containers.RepeatedCompositeFieldContainer[Transition]
    def __init__(self, values: _Optional[_Iterable[_Union[Transition, _Mapping]]] = ...) -> None: ...

class Map(_message.Message):
    __slots__ = ("positions", "stage")
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    STAGE_FIELD_NUMBER: _ClassVar[int]
    positions: _containers.RepeatedScalarFieldContainer[float]
    stage: Stage
    def __init__(self, positions: _Optional[_Iterable[float]] = ..., stage: _Optional[_Union[Stage, str]] = ...) -> None: ...

class HexMesh(_message.Message):
    __slots__ = ("positions", "hexes", "boundary_faces", "boundary_patches", "boundary_labels", "boundary_refs")
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    HEXES_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_FACES_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_PATCHES_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_LABELS_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_REFS_FIELD_NUMBER: _ClassVar[int]
    positions: _containers.RepeatedScalarFieldContainer[float]
    hexes: _containers.RepeatedScalarFieldContainer[int]
    boundary_faces: _containers.RepeatedScalarFieldContainer[int]
    boundary_patches: _containers.RepeatedScalarFieldContainer[int]
    boundary_labels: _containers.RepeatedScalarFieldContainer[int]
    boundary_refs: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, positions: _Optional[_Iterable[float]] = ..., hexes: _Optional[_Iterable[int]] = ..., boundary_faces: _Optional[_Iterable[int]] = ..., boundary_patches: _Optional[_Iterable[int]] = ..., boundary_labels: _Optional[_Iterable[int]] = ..., boundary_refs: _Optional[_Iterable[int]] = ...) -> None: ...

class HistoryEntry(_message.Message):
    __slots__ = ("stage", "implementation")
    STAGE_FIELD_NUMBER: _ClassVar[int]
    IMPLEMENTATION_FIELD_NUMBER: _ClassVar[int]
    stage: Stage
    implementation: str
    def __init__(self, stage: _Optional[_Union[Stage, str]] = ..., implementation: _Optional[str] = ...) -> None: ...

class PipelineState(_message.Message):
    __slots__ = ("mesh", "cut", "quaternions", "labels", "rounding", "transitions", "map", "hex", "history", "report_json", "raw_hex", "surface")
    MESH_FIELD_NUMBER: _ClassVar[int]
    CUT_FIELD_NUMBER: _ClassVar[int]
    QUATERNIONS_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    ROUNDING_FIELD_NUMBER: _ClassVar[int]
    TRANSITIONS_FIELD_NUMBER: _ClassVar[int]
    MAP_FIELD_NUMBER: _ClassVar[int]
    HEX_FIELD_NUMBER: _ClassVar[int]
    HISTORY_FIELD_NUMBER: _ClassVar[int]
    REPORT_JSON_FIELD_NUMBER: _ClassVar[int]
    RAW_HEX_FIELD_NUMBER: _ClassVar[int]
    SURFACE_FIELD_NUMBER: _ClassVar[int]
    mesh: PreparedMesh
    cut: Cut
    quaternions: Quaternions
    labels: Labels
    rounding: RoundingProgress
    transitions: Transitions
    map: Map
    hex: HexMesh
    history: _containers.RepeatedCompositeFieldContainer[HistoryEntry]
    report_json: str
    raw_hex: HexMesh
    surface: SurfaceMesh
    def __init__(self, mesh: _Optional[_Union[PreparedMesh, _Mapping]] = ..., cut: _Optional[_Union[Cut, _Mapping]] = ..., quaternions: _Optional[_Union[Quaternions, _Mapping]] = ..., labels: _Optional[_Union[Labels, _Mapping]] = ..., rounding: _Optional[_Union[RoundingProgress, _Mapping]] = ..., transitions: _Optional[_Union[Transitions, _Mapping]] = ..., map: _Optional[_Union[Map, _Mapping]] = ..., hex: _Optional[_Union[HexMesh, _Mapping]] = ..., history: _Optional[_Iterable[_Union[HistoryEntry, _Mapping]]] = ..., report_json: _Optional[str] = ..., raw_hex: _Optional[_Union[HexMesh, _Mapping]] = ..., surface: _Optional[_Union[SurfaceMesh, _Mapping]] = ...) -> None: ...
