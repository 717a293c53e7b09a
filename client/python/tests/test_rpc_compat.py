"""google.rpc compatibility: our hand-written proto/google/rpc/*.proto against upstream
googleapis, and no descriptor-pool clash when both this package and
googleapis-common-protos (or grpcio-status) are imported in one process.

Debian 12 packages neither googleapis-common-protos nor grpcio-status. When
they are installed, the tests use them; otherwise they use REFERENCE below: the
upstream file names, package, message names and field numbers of
googleapis/google/rpc/{status,error_details}.proto (checked against the
descriptors in Debian's ruby-googleapis-common-protos-types 1.4.0), with the
upstream file options, so that — like the real package — its serialized
files differ from ours and a second registration would clash.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
REPO = PACKAGE_ROOT.parents[1]
OUR_PROTOS = REPO / "proto"
HAVE_UPSTREAM = importlib.util.find_spec("google.rpc") is not None and \
    importlib.util.find_spec("google.rpc.status_pb2") is not None

_OPTIONS = '''
option go_package = "google.golang.org/genproto/googleapis/rpc/{go};{go}";
option java_multiple_files = true;
option java_outer_classname = "{java}";
option java_package = "com.google.rpc";
option objc_class_prefix = "RPC";
'''

REFERENCE: dict[str, str] = {
    "google/rpc/status.proto": '''
syntax = "proto3";
package google.rpc;
import "google/protobuf/any.proto";
''' + _OPTIONS.format(go="status", java="StatusProto") + '''
message Status {
  int32 code = 1;
  string message = 2;
  repeated google.protobuf.Any details = 3;
}
''',
    "google/rpc/error_details.proto": '''
syntax = "proto3";
package google.rpc;
import "google/protobuf/duration.proto";
''' + _OPTIONS.format(go="errdetails", java="ErrorDetailsProto") + '''
message RetryInfo { google.protobuf.Duration retry_delay = 1; }
message DebugInfo { repeated string stack_entries = 1; string detail = 2; }
message QuotaFailure {
  message Violation { string subject = 1; string description = 2; }
  repeated Violation violations = 1;
}
message ErrorInfo { string reason = 1; string domain = 2; map<string, string> metadata = 3; }
message PreconditionFailure {
  message Violation { string type = 1; string subject = 2; string description = 3; }
  repeated Violation violations = 1;
}
message BadRequest {
  message FieldViolation { string field = 1; string description = 2; }
  repeated FieldViolation field_violations = 1;
}
message RequestInfo { string request_id = 1; string serving_data = 2; }
message ResourceInfo {
  string resource_type = 1; string resource_name = 2; string owner = 3; string description = 4;
}
message Help {
  message Link { string description = 1; string url = 2; }
  repeated Link links = 1;
}
message LocalizedMessage { string locale = 1; string message = 2; }
''',
}


def _gen_protos() -> Any:
    spec = importlib.util.spec_from_file_location("gen_protos", PACKAGE_ROOT / "tools" / "gen_protos.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _protoc(args: list[str]) -> None:
    gen = _gen_protos()
    cmd = gen._compiler_command() + gen._well_known_include() + args
    subprocess.run(cmd, check=True)


@pytest.fixture(scope="module")
def reference_tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("reference_protos")
    for name, text in REFERENCE.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text, encoding="utf-8")
    return root


def _descriptor_set(proto_root: Path, out: Path) -> descriptor_pb2.FileDescriptorSet:
    files = ["google/rpc/status.proto", "google/rpc/error_details.proto"]
    _protoc([f"-I{proto_root}", "--include_imports", f"--descriptor_set_out={out}", *files])
    return descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes())


def _private_pool(fds: descriptor_pb2.FileDescriptorSet) -> descriptor_pool.DescriptorPool:
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return pool


def _message_class(pool: descriptor_pool.DescriptorPool, name: str) -> Any:
    desc = pool.FindMessageTypeByName(name)
    get_class = getattr(message_factory, "GetMessageClass", None)
    return get_class(desc) if get_class else message_factory.MessageFactory(pool).GetPrototype(desc)


def _messages(fds: descriptor_pb2.FileDescriptorSet) -> dict[str, tuple[str, descriptor_pb2.DescriptorProto]]:
    out: dict[str, tuple[str, descriptor_pb2.DescriptorProto]] = {}

    def walk(prefix: str, file_name: str, message: descriptor_pb2.DescriptorProto) -> None:
        full = f"{prefix}.{message.name}"
        out[full] = (file_name, message)
        for nested in message.nested_type:
            walk(full, file_name, nested)

    for f in fds.file:
        if f.package == "google.rpc":
            for m in f.message_type:
                walk(f.package, f.name, m)
    return out


def test_our_google_rpc_protos_match_upstream(reference_tree: Path, tmp_path: Path) -> None:
    ours = _messages(_descriptor_set(OUR_PROTOS, tmp_path / "ours.pb"))
    upstream = _messages(_descriptor_set(reference_tree, tmp_path / "upstream.pb"))
    assert {"google.rpc.Status", "google.rpc.BadRequest", "google.rpc.ErrorInfo"} <= set(ours)
    for full_name, (file_name, message) in ours.items():
        assert full_name in upstream, f"{full_name} is not an upstream message"
        upstream_file, upstream_message = upstream[full_name]
        assert file_name == upstream_file, full_name
        if message.options.map_entry:
            continue
        theirs = {f.number: f for f in upstream_message.field}
        for field in message.field:
            assert field.number in theirs, f"{full_name}.{field.name}: no upstream field {field.number}"
            u = theirs[field.number]
            assert (field.name, field.type, field.label, field.type_name) == \
                   (u.name, u.type, u.label, u.type_name), f"{full_name}.{field.name}"


def test_wire_round_trip_between_ours_and_upstream(reference_tree: Path, tmp_path: Path) -> None:
    ours = _private_pool(_descriptor_set(OUR_PROTOS, tmp_path / "ours.pb"))
    upstream = _private_pool(_descriptor_set(reference_tree, tmp_path / "upstream.pb"))
    status_cls = _message_class(ours, "google.rpc.Status")
    bad_cls = _message_class(ours, "google.rpc.BadRequest")
    info_cls = _message_class(ours, "google.rpc.ErrorInfo")
    retry_cls = _message_class(ours, "google.rpc.RetryInfo")

    bad = bad_cls()
    bad.field_violations.add(field="actors[1].states[3].x", description="actor 'car-north': x is NaN")
    info = info_cls(reason="ERROR_REASON_INVALID_FIELD", domain="lanercnn.v1")
    info.metadata["actor_id"] = "car-north"
    retry = retry_cls()
    retry.retry_delay.seconds = 1
    status = status_cls(code=3, message="invalid argument")
    for detail in (bad, info, retry):
        status.details.add().Pack(detail)

    parsed = _message_class(upstream, "google.rpc.Status").FromString(status.SerializeToString())
    assert (parsed.code, parsed.message) == (3, "invalid argument")
    assert [d.type_url for d in parsed.details] == [
        "type.googleapis.com/google.rpc.BadRequest", "type.googleapis.com/google.rpc.ErrorInfo",
        "type.googleapis.com/google.rpc.RetryInfo"]
    u_bad = _message_class(upstream, "google.rpc.BadRequest").FromString(parsed.details[0].value)
    assert [(v.field, v.description) for v in u_bad.field_violations] == \
           [("actors[1].states[3].x", "actor 'car-north': x is NaN")]
    u_info = _message_class(upstream, "google.rpc.ErrorInfo").FromString(parsed.details[1].value)
    assert (u_info.reason, u_info.domain, dict(u_info.metadata)) == \
           ("ERROR_REASON_INVALID_FIELD", "lanercnn.v1", {"actor_id": "car-north"})
    u_retry = _message_class(upstream, "google.rpc.RetryInfo").FromString(parsed.details[2].value)
    assert u_retry.retry_delay.seconds == 1
    # And back: upstream bytes parse with ours unchanged.
    assert status_cls.FromString(parsed.SerializeToString()) == status


@pytest.fixture(scope="module")
def upstream_site(reference_tree: Path, tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """Folders to prepend to sys.path so that ``google.rpc.status_pb2`` imports: nothing when
    googleapis-common-protos is installed, else modules generated from REFERENCE."""
    if HAVE_UPSTREAM:
        return []
    site = tmp_path_factory.mktemp("site")
    _protoc([f"-I{reference_tree}", f"--python_out={site}",
             "google/rpc/status.proto", "google/rpc/error_details.proto"])
    return [str(site)]


def _run(code: str, extra_path: list[str]) -> subprocess.CompletedProcess[str]:
    """Runs ``code`` in a fresh interpreter (a fresh descriptor pool) that sees this package."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(extra_path + [p or os.getcwd() for p in sys.path])
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, text=True,
                          capture_output=True)


_CHECK_SHARED = '''
    import sys
    import google.rpc.status_pb2 as upstream_status
    import google.rpc.error_details_pb2 as upstream_details
    from lanercnn_client import _rpc
    from lanercnn_client._proto import pb
    from lanercnn_client.results import StreamResult
    assert _rpc.SOURCE == "googleapis-common-protos", _rpc.SOURCE
    assert _rpc.status_pb2 is upstream_status and _rpc.error_details_pb2 is upstream_details
    assert "lanercnn_client._gen.google.rpc.status_pb2" not in sys.modules
    field = pb.PredictStreamResponse.DESCRIPTOR.fields_by_name["status"]
    assert field.message_type is upstream_status.Status.DESCRIPTOR
    # A failed tick built with the upstream classes decodes through our layer.
    bad = upstream_details.BadRequest()
    bad.field_violations.add(field="actors[0].states[0].x", description="x is NaN")
    tick = pb.PredictStreamResponse(sequence=7, request_id="r")
    tick.status.code = 3
    tick.status.details.add().Pack(bad)
    result = StreamResult.from_proto(pb.PredictStreamResponse.FromString(tick.SerializeToString()))
    assert not result.ok and result.error.field_violations[0].field == "actors[0].states[0].x"
    print("ok")
'''


def test_upstream_imported_first_then_ours(upstream_site: list[str]) -> None:
    proc = _run("import google.rpc.status_pb2, google.rpc.error_details_pb2\nimport lanercnn_client\n"
                + textwrap.dedent(_CHECK_SHARED), upstream_site)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_ours_imported_first_then_upstream(upstream_site: list[str]) -> None:
    proc = _run("import lanercnn_client\nimport google.rpc.status_pb2, google.rpc.error_details_pb2\n"
                + textwrap.dedent(_CHECK_SHARED), upstream_site)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


@pytest.mark.skipif(importlib.util.find_spec("grpc_status") is None,
                    reason="grpcio-status is not installed (Debian 12 does not package it)")
def test_with_grpc_status(upstream_site: list[str]) -> None:
    proc = _run("import grpc_status.rpc_status\nimport lanercnn_client\n"
                + textwrap.dedent(_CHECK_SHARED), upstream_site)
    assert proc.returncode == 0, proc.stderr


def test_the_clash_this_avoids_is_real(upstream_site: list[str]) -> None:
    """Control: registering our own copy beside upstream's fails, so the tests above would
    catch a package that shipped and loaded its own google/rpc modules."""
    proc = _run("import google.rpc.status_pb2\nimport lanercnn_client._gen.google.rpc.status_pb2\n",
                upstream_site)
    assert proc.returncode != 0
    assert "google/rpc/status.proto" in proc.stderr


@pytest.mark.skipif(HAVE_UPSTREAM, reason="googleapis-common-protos is installed")
def test_bundled_fallback_without_upstream() -> None:
    proc = _run('''
        from lanercnn_client import _rpc
        from lanercnn_client._proto import pb
        assert _rpc.SOURCE == "bundled", _rpc.SOURCE
        assert pb.PredictStreamResponse.DESCRIPTOR.fields_by_name["status"].message_type.full_name \\
            == "google.rpc.Status"
        print("ok")
    ''', [])
    assert proc.returncode == 0, proc.stderr
