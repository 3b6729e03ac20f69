"""A small typed wrapper over polycubed's gRPC API.

    from polycube_client import Client

    with Client("127.0.0.1:50051", token=None) as client:
        client.load("part.stl").run().export("hex", "part.msh")

`Client.load` uploads a file (tet mesh or surface) and returns a `Mesh`;
`Mesh.run` runs the pipeline (for a surface, with the first tetrahedralize
plugin the daemon has loaded, told the hex size asked of quantize);
`Mesh.export` writes an artifact, its format taken from the file's
extension. Errors are `PolycubeError`, carrying the gRPC code and the
daemon's message (which names file, line and element for bad input).
"""

from __future__ import annotations

import json
import pathlib
from typing import Dict, Iterator, List, Mapping, Optional, Union

import grpc

from polycube.v1 import polycube_pb2 as pb
from polycube.v1 import polycube_pb2_grpc as pb_grpc
from polycube.v1 import state_pb2 as state_pb

__all__ = ["Client", "Mesh", "PolycubeError", "ARTIFACTS", "FORMATS"]

CHUNK = 1 << 20

ARTIFACTS: Dict[str, int] = {
    "labels": pb.ARTIFACT_LABELS,
    "domain": pb.ARTIFACT_DOMAIN,
    "hex": pb.ARTIFACT_HEX,
    "report": pb.ARTIFACT_REPORT,
    "input": pb.ARTIFACT_INPUT,
    "state": pb.ARTIFACT_STATE,
    "input-png": pb.ARTIFACT_INPUT_PNG,
    "domain-png": pb.ARTIFACT_DOMAIN_PNG,
    "hex-png": pb.ARTIFACT_HEX_PNG,
    "report-html": pb.ARTIFACT_REPORT_HTML,
    "quality-svg": pb.ARTIFACT_QUALITY_SVG,
    "quality-raw-svg": pb.ARTIFACT_QUALITY_RAW_SVG,
}

FORMATS: Dict[str, int] = {
    "medit": pb.MESH_FORMAT_MEDIT,
    "vtk": pb.MESH_FORMAT_VTK,
    "vtu": pb.MESH_FORMAT_VTU,
    "msh": pb.MESH_FORMAT_MSH,
    "msh-binary": pb.MESH_FORMAT_MSH_BINARY,
    "inp": pb.MESH_FORMAT_INP,
}

# File extension to format, for `Mesh.export` without an explicit format.
_EXTENSIONS: Dict[str, str] = {".mesh": "medit", ".vtk": "vtk", ".vtu": "vtu", ".msh": "msh", ".inp": "inp"}


class PolycubeError(Exception):
    """A call the daemon refused or that failed: `code` is the gRPC status
    code name (INVALID_ARGUMENT, FAILED_PRECONDITION, ...)."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message


def _error(e: grpc.RpcError) -> PolycubeError:
    return PolycubeError(e.code().name, e.details() or "")


def _stage(name: str) -> int:
    value = getattr(state_pb, "STAGE_" + name.replace("-", "_").upper(), None)
    if value is None:
        raise ValueError(f"unknown stage {name!r}")
    return value


def _upload(path: Union[str, pathlib.Path], name: Optional[str]) -> Iterator["pb.UploadMeshRequest"]:
    """The upload stream of a file: its header, then chunks."""
    path = pathlib.Path(path)
    data = path.read_bytes()
    yield pb.UploadMeshRequest(header=pb.UploadHeader(name=name or path.name, total_bytes=len(data)))
    for i in range(0, len(data), CHUNK):
        yield pb.UploadMeshRequest(chunk=data[i : i + CHUNK])


class Mesh:
    """A mesh resident on the daemon."""

    def __init__(self, client: "Client", info: "pb.MeshInfo") -> None:
        self._client = client
        self.info = info
        self.id: str = info.mesh_id
        self.report: Dict[str, object] = {}
        # RunPipeline's judgement of the hex mesh: {"valid", "reasons", "labels"}.
        self.verdict: Optional[Dict[str, object]] = None

    @property
    def is_surface(self) -> bool:
        """Whether the file was a surface (STL, OBJ, PLY, OFF)."""
        return self.info.surface_triangles > 0

    def run(
        self,
        use: Optional[Mapping[str, str]] = None,
        params: Optional[Mapping[str, Mapping[str, str]]] = None,
    ) -> "Mesh":
        """Runs every stage (RunPipeline): `use` maps stage to implementation,
        `params` stage to parameters, e.g. {"quantize": {"hexes": "500"}}.
        Keeps the final report in `self.report` and the verdict (whether the
        hex mesh is valid, and why not) in `self.verdict`; returns self."""
        use = dict(use or {})
        params = {k: dict(v) for k, v in (params or {}).items()}
        if self.is_surface and "tetrahedralize" not in use:
            use["tetrahedralize"] = self._client.tetrahedralizer()
            quantize = params.get("quantize", {})
            size = params.setdefault("tetrahedralize", {})
            if not {"edge_length", "hex_edge_length", "hexes"} & size.keys():
                if "edge_length" in quantize:
                    size["hex_edge_length"] = quantize["edge_length"]
                elif "hexes" in quantize:
                    size["hexes"] = quantize["hexes"]
        choices = [
            pb.StageChoice(
                stage=_stage(s),
                implementation=use.get(s, ""),
                params=state_pb.StageParams(values=params.get(s, {})),
            )
            for s in sorted(set(use) | set(params))
        ]
        request = pb.RunPipelineRequest(mesh_id=self.id, choices=choices)
        done = None
        try:
            for event in self._client._stub.RunPipeline(request, metadata=self._client._metadata):
                if event.HasField("done"):
                    done = event.done
        except grpc.RpcError as e:
            raise _error(e) from None
        if done is None:
            raise PolycubeError("UNKNOWN", "the pipeline stream ended without its final event")
        self.report = json.loads(done.report_json or "{}")
        if done.HasField("verdict"):
            v = done.verdict
            self.verdict = {"valid": v.valid, "reasons": list(v.reasons), "labels": v.labels}
        self.info = self._client._call("GetMeshInfo", pb.GetMeshInfoRequest(mesh_id=self.id))
        return self

    def export(self, artifact: str, path: Union[str, pathlib.Path], format: Optional[str] = None) -> pathlib.Path:
        """Writes `artifact` (see ARTIFACTS) to `path`; the format (see
        FORMATS) is taken from the extension unless given. Returns the path."""
        path = pathlib.Path(path)
        if artifact not in ARTIFACTS:
            raise ValueError(f"unknown artifact {artifact!r}: one of {', '.join(ARTIFACTS)}")
        name = format or _EXTENSIONS.get(path.suffix.lower(), "medit")
        if name not in FORMATS:
            raise ValueError(f"unknown format {name!r}: one of {', '.join(FORMATS)}")
        request = pb.ExportArtifactRequest(mesh_id=self.id, artifact=ARTIFACTS[artifact], format=FORMATS[name])
        try:
            data = b"".join(c.data for c in self._client._stub.ExportArtifact(request, metadata=self._client._metadata))
        except grpc.RpcError as e:
            raise _error(e) from None
        path.write_bytes(data)
        return path

    def delete(self) -> None:
        """Drops the mesh from the daemon."""
        self._client._call("DeleteMesh", pb.DeleteMeshRequest(mesh_id=self.id))


class Client:
    """A connection to polycubed at `url` ("host:port" or "http://host:port"),
    with the bearer `token` when the daemon requires one."""

    def __init__(self, url: str, token: Optional[str] = None) -> None:
        target = url.split("://", 1)[-1]
        self._channel = grpc.insecure_channel(target)
        self._stub = pb_grpc.PolycubeServiceStub(self._channel)
        self._metadata = [("authorization", f"Bearer {token}")] if token else []

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Closes the connection."""
        self._channel.close()

    def _call(self, method: str, request):
        try:
            return getattr(self._stub, method)(request, metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error(e) from None

    def load(self, path: Union[str, pathlib.Path], name: Optional[str] = None) -> Mesh:
        """Uploads a mesh or surface file and returns it resident."""
        try:
            info = self._stub.UploadMesh(_upload(path, name), metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error(e) from None
        return Mesh(self, info)

    def inspect(self, path: Union[str, pathlib.Path]) -> Dict[str, object]:
        """What the pipeline sees in a file (counts, genus, boundary surfaces,
        the cut), as `polycube info FILE --json` prints it; nothing stays
        resident (Inspect)."""
        try:
            r = self._stub.Inspect(_upload(path, None), metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error(e) from None
        return json.loads(r.report_json or "{}")

    def load_plugin(self, file_name: str) -> List[str]:
        """Loads the plugin library `file_name` from the daemon's --plugin-dir
        (the daemon must run with --allow-plugin-rpc; it loads no paths from
        clients); returns "stage/name" of what it adds."""
        r = self._call("LoadPlugin", pb.LoadPluginRequest(file_name=file_name))
        return [f"{state_pb.Stage.Name(i.stage)}/{i.name}" for i in r.implementations]

    def implementations(self, stage: Optional[str] = None) -> List["pb.Implementation"]:
        """The implementations of `stage` (all when None)."""
        request = pb.ListImplementationsRequest(stage=_stage(stage) if stage else 0)
        return list(self._call("ListImplementations", request).implementations)

    def tetrahedralizer(self) -> str:
        """The first tetrahedralize implementation from a plugin; raises when none is loaded."""
        for i in self.implementations("tetrahedralize"):
            if not i.builtin:
                return i.name
        raise PolycubeError(
            "FAILED_PRECONDITION",
            "no tetrahedralize plugin is loaded: build it (cargo build --release -p polycube-plugin-tetgen) "
            "and start the daemon with --plugin PATH, or put it in the daemon's --plugin-dir and "
            "load it with Client.load_plugin(file_name)",
        )
