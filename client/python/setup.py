"""Build hook: generates the protobuf/gRPC modules from ../../proto before packaging.

Everything else is in pyproject.toml. The generated code (lanercnn_client/_gen)
is never committed; tools/gen_protos.py writes it at build time.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from setuptools import setup

HERE = Path(__file__).resolve().parent

PACKAGES = [
    "lanercnn_client",
    "lanercnn_client._gen",
    "lanercnn_client._gen.lanercnn",
    "lanercnn_client._gen.lanercnn.v1",
    "lanercnn_client._gen.google",
    "lanercnn_client._gen.google.rpc",
]


def _generate() -> None:
    spec = importlib.util.spec_from_file_location("gen_protos", HERE / "tools" / "gen_protos.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.generate()


# Every setuptools step (metadata, wheel, editable) needs the generated packages to exist,
# so they are (re)generated whenever setup.py runs; protoc takes well under a second.
_generate()

setup(packages=PACKAGES, package_data={"lanercnn_client": ["py.typed"]})
