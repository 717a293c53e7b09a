#!/usr/bin/env python3
"""Generates the Python protobuf and gRPC modules of the LaneRCNN API.

Reads ``proto/lanercnn/v1/*.proto`` (and, for the bundled fallback only,
``proto/google/rpc/*.proto``) and writes them under
``lanercnn_client/_gen/``. The package build (``setup.py``) calls it; it can
also be run by hand for working from the source tree::

    python3 client/python/tools/gen_protos.py

Compilers, in order of preference:
  1. ``protoc`` + ``grpc_python_plugin`` on PATH (Debian: protobuf-compiler,
     protobuf-compiler-grpc), which match Debian's python3-protobuf runtime;
  2. ``python3 -m grpc_tools.protoc`` (Debian: python3-grpc-tools).

The generated ``lanercnn/v1`` modules are rewritten to import each other from
``lanercnn_client._gen.lanercnn.v1`` and ``google.rpc.status_pb2`` from
``lanercnn_client._rpc``, which prefers googleapis-common-protos and falls
back to ``_gen/google/rpc`` only when that package is not installed (see
``lanercnn_client/_rpc.py``), so a process never registers two different
``google/rpc/status.proto`` files in the descriptor pool.

Environment: ``LANERCNN_PROTO_DIR`` overrides where the ``.proto`` tree is
(default: ``../../proto`` relative to client/python).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # client/python
GEN_PACKAGE = "lanercnn_client._gen"
API_PROTO_SUBDIR = Path("lanercnn") / "v1"
RPC_PROTO_SUBDIR = Path("google") / "rpc"


def find_proto_dir() -> Path:
    """Returns the root of the .proto tree (the folder that holds lanercnn/)."""
    env = os.environ.get("LANERCNN_PROTO_DIR")
    candidates = [Path(env)] if env else []
    candidates.append(PACKAGE_ROOT.parent.parent / "proto")
    for candidate in candidates:
        if (candidate / API_PROTO_SUBDIR / "forecaster.proto").is_file():
            return candidate.resolve()
    raise SystemExit(
        "gen_protos: cannot find lanercnn/v1/forecaster.proto under "
        + ", ".join(str(c) for c in candidates)
        + " (build from the repository checkout, or set LANERCNN_PROTO_DIR)"
    )


def _compiler_command() -> list[str]:
    """The protoc command line prefix, with the gRPC plugin configured."""
    protoc = shutil.which("protoc")
    plugin = shutil.which("grpc_python_plugin")
    if protoc and plugin:
        return [protoc, f"--plugin=protoc-gen-grpc_python={plugin}"]
    if importlib.util.find_spec("grpc_tools") is None:
        raise SystemExit(
            "gen_protos: need protoc and grpc_python_plugin on PATH "
            "(apt-get install protobuf-compiler protobuf-compiler-grpc) or "
            "grpc_tools (apt-get install python3-grpc-tools)"
        )
    return [sys.executable, "-m", "grpc_tools.protoc"]


def _well_known_include() -> list[str]:
    """-I flags for google/protobuf/*.proto when the compiler lacks them."""
    for candidate in (Path("/usr/include"), Path("/usr/local/include")):
        if (candidate / "google" / "protobuf" / "any.proto").is_file():
            return [f"-I{candidate}"]
    try:
        import grpc_tools

        bundled = Path(grpc_tools.__file__).parent / "_proto"
        if (bundled / "google" / "protobuf" / "any.proto").is_file():
            return [f"-I{bundled}"]
    except ImportError:
        pass
    return []


def _run_protoc(proto_dir: Path, out_dir: Path, files: list[Path], grpc: bool) -> None:
    cmd = _compiler_command() + [f"-I{proto_dir}"] + _well_known_include()
    cmd.append(f"--python_out={out_dir}")
    if grpc:
        cmd.append(f"--grpc_python_out={out_dir}")
    cmd += [str(f) for f in files]
    subprocess.run(cmd, check=True)


_IMPORT_API = re.compile(r"^from lanercnn\.v1 import ", re.MULTILINE)
_IMPORT_RPC = re.compile(r"^from google\.rpc import ", re.MULTILINE)


def _rewrite_imports(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    text = _IMPORT_API.sub(f"from {GEN_PACKAGE}.lanercnn.v1 import ", text)
    text = _IMPORT_RPC.sub("from lanercnn_client._rpc import ", text)
    path.write_text(text, encoding="utf-8")


def generate(target: Path | None = None) -> Path:
    """Generates every module into ``target`` (default lanercnn_client/_gen).

    Returns the folder written. The folder is replaced as a whole, so stale
    modules of removed protos never survive.
    """
    proto_dir = find_proto_dir()
    target = target or (PACKAGE_ROOT / "lanercnn_client" / "_gen")
    api_files = sorted((proto_dir / API_PROTO_SUBDIR).glob("*.proto"))
    rpc_files = sorted((proto_dir / RPC_PROTO_SUBDIR).glob("*.proto"))
    if not api_files:
        raise SystemExit(f"gen_protos: no .proto files in {proto_dir / API_PROTO_SUBDIR}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "_gen"
        out.mkdir()
        _run_protoc(proto_dir, out, [f.relative_to(proto_dir) for f in api_files], grpc=True)
        # The google.rpc fallback: messages only, used when googleapis-common-protos is absent.
        _run_protoc(proto_dir, out, [f.relative_to(proto_dir) for f in rpc_files], grpc=False)
        for module in (out / API_PROTO_SUBDIR).glob("*.py"):
            _rewrite_imports(module)
        for folder in [out, out / "lanercnn", out / API_PROTO_SUBDIR, out / "google", out / RPC_PROTO_SUBDIR]:
            (folder / "__init__.py").write_text(
                '"""Generated by tools/gen_protos.py from proto/; do not edit."""\n', encoding="utf-8"
            )
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(out, target)
    return target


if __name__ == "__main__":
    written = generate(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
    print(f"gen_protos: wrote {written}")
