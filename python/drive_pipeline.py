#!/usr/bin/env python3
"""Drives polycubed from Python through the generated gRPC client: the proof
that any language with protobuf support can run the pipeline.

    python3 python/drive_pipeline.py --server 127.0.0.1:50051 MODEL.mesh
    python3 python/drive_pipeline.py --server 127.0.0.1:50051 --list-services

It uploads MODEL in chunks, runs the cut as its own RPC, then the rest of
the pipeline with RunPipeline (stopping where a stage has no implementation
yet), fetches the report with ExportArtifact, deletes the mesh and prints a
JSON summary on stdout. Progress goes to stderr. With --list-services it
prints the services the daemon lists through gRPC reflection, one per line.
Exit status: 0 on success, 1 on a gRPC error (code and message on stderr).
"""

import argparse
import json
import os
import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent
CHUNK = 1 << 20


def import_client(generated: pathlib.Path):
    """Imports the generated modules from `generated` (default: python/)."""
    sys.path.insert(0, str(generated))
    from polycube.v1 import polycube_pb2, polycube_pb2_grpc, state_pb2  # noqa: E402

    return polycube_pb2, polycube_pb2_grpc, state_pb2


def metadata(token):
    return [("authorization", f"Bearer {token}")] if token else []


def list_services(channel, token):
    """The service names the daemon's reflection service lists."""
    from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc

    stub = reflection_pb2_grpc.ServerReflectionStub(channel)
    request = reflection_pb2.ServerReflectionRequest(list_services="")
    for response in stub.ServerReflectionInfo(iter([request]), metadata=metadata(token)):
        return sorted(s.name for s in response.list_services_response.service)
    return []


def upload(stub, pb, path, token):
    data = pathlib.Path(path).read_bytes()

    def messages():
        yield pb.UploadMeshRequest(header=pb.UploadHeader(name=os.path.basename(path), total_bytes=len(data)))
        for start in range(0, len(data), CHUNK):
            yield pb.UploadMeshRequest(chunk=data[start : start + CHUNK])

    return stub.UploadMesh(messages(), metadata=metadata(token))


def drive(stub, pb, st, model, token):
    info = upload(stub, pb, model, token)
    print(f"loaded {model} as {info.mesh_id}: {info.tets} tets, genus {info.topology.genus}", file=sys.stderr)
    cut = stub.Cut(pb.StageRequest(mesh_id=info.mesh_id), metadata=metadata(token))
    print(f"cut: {cut.implementation} in {cut.seconds:.3f} s", file=sys.stderr)
    stages = [{"stage": st.Stage.Name(cut.stage), "implementation": cut.implementation}]
    request = pb.RunPipelineRequest(
        mesh_id=info.mesh_id, first=st.STAGE_QUATERNION_FIELD, stop_at_unimplemented=True
    )
    done = None
    for event in stub.RunPipeline(request, metadata=metadata(token)):
        kind = event.WhichOneof("event")
        if kind == "progress":
            p = event.progress
            print(f"  {st.Stage.Name(p.stage)}: {p.message}", file=sys.stderr)
        elif kind == "stage_done":
            r = event.stage_done
            stages.append({"stage": st.Stage.Name(r.stage), "implementation": r.implementation})
        elif kind == "done":
            done = event.done
    chunks = stub.ExportArtifact(
        pb.ExportArtifactRequest(mesh_id=info.mesh_id, artifact=pb.ARTIFACT_REPORT), metadata=metadata(token)
    )
    report = json.loads(b"".join(c.data for c in chunks))
    stub.DeleteMesh(pb.DeleteMeshRequest(mesh_id=info.mesh_id), metadata=metadata(token))
    return {
        "mesh_id": info.mesh_id,
        "stages": stages,
        "not_implemented": [st.Stage.Name(s) for s in done.not_implemented] if done else [],
        "pipeline_report": json.loads(done.report_json) if done else None,
        "verdict": (
            {"valid": done.verdict.valid, "reasons": list(done.verdict.reasons), "labels": done.verdict.labels}
            if done and done.HasField("verdict")
            else None
        ),
        "report": report,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default=os.environ.get("POLYCUBE_SERVER", "127.0.0.1:50051"))
    parser.add_argument("--token", default=os.environ.get("POLYCUBE_TOKEN"), help="bearer token, if the daemon has one")
    parser.add_argument("--generated", type=pathlib.Path, default=HERE, help="directory of the generated client")
    parser.add_argument("--list-services", action="store_true", help="print the services reflection lists")
    parser.add_argument("model", nargs="?", help="the mesh file to run")
    args = parser.parse_args()

    import grpc

    pb, pb_grpc, st = import_client(args.generated)
    target = args.server.split("://", 1)[-1]
    with grpc.insecure_channel(target) as channel:
        try:
            if args.list_services:
                for name in list_services(channel, args.token):
                    print(name)
                return 0
            if not args.model:
                parser.error("give a MODEL or --list-services")
            summary = drive(pb_grpc.PolycubeServiceStub(channel), pb, st, args.model, args.token)
        except grpc.RpcError as e:
            print(f"error: {e.code().name}: {e.details()}", file=sys.stderr)
            return 1
    print(json.dumps(summary, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
