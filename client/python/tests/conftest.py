"""Fixtures: a real lanercnn-server on a free port, with the demo map ingested.

The binaries come from ``$LANERCNN_BUILD_DIR`` (default: the repository's
``build/``): ``server/lanercnn-server`` and ``mapdb/lanercnn-map``. The
weights are ``$LANERCNN_WEIGHTS`` (default models/lanercnn_interaction.safetensors).
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import pytest

from lanercnn_client import Client

REPO = Path(__file__).resolve().parents[3]
BUILD_DIR = Path(os.environ.get("LANERCNN_BUILD_DIR", REPO / "build"))
if not BUILD_DIR.is_absolute():
    BUILD_DIR = (REPO / BUILD_DIR).resolve()
SERVER_BIN = BUILD_DIR / "server" / "lanercnn-server"
MAP_TOOL_BIN = BUILD_DIR / "mapdb" / "lanercnn-map"
WEIGHTS = Path(os.environ.get("LANERCNN_WEIGHTS", REPO / "models" / "lanercnn_interaction.safetensors"))
DEMO_MAP = REPO / "data" / "demo_intersection.osm"
DEMO_SCENE = REPO / "client" / "examples" / "demo_intersection_scene.json"
#: Upper bound on server start-up (model load + warm-up) on a busy machine; not a test assertion.
STARTUP_TIMEOUT_S = float(os.environ.get("LANERCNN_TEST_STARTUP_TIMEOUT", "180"))


@dataclass
class RunningServer:
    target: str
    token: str
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(encoding="utf-8", errors="replace")


def _require(path: Path, what: str) -> None:
    if not path.exists():
        pytest.fail(f"{what} not found at {path}; build it (scripts/build.sh build) or set "
                    "LANERCNN_BUILD_DIR to the build tree that holds it", pytrace=False)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    """A lanercnn-server with the demo map and a bearer token for writes."""
    for path, what in [(SERVER_BIN, "lanercnn-server"), (MAP_TOOL_BIN, "lanercnn-map"),
                       (WEIGHTS, "model weights"), (DEMO_MAP, "demo map")]:
        _require(path, what)
    work = tmp_path_factory.mktemp("server")
    store = work / "maps.db"
    subprocess.run([str(MAP_TOOL_BIN), "ingest", "--db", str(store), str(DEMO_MAP)], check=True,
                   stdout=subprocess.DEVNULL)
    token = secrets.token_hex(16)
    token_file = work / "token"
    token_file.write_text(token + "\n", encoding="utf-8")
    log_path = work / "server.log"
    process = subprocess.Popen(
        [str(SERVER_BIN), "--listen", "127.0.0.1:0", "--store", str(store), "--weights", str(WEIGHTS),
         "--auth-token-file", str(token_file), "--drain-seconds", "5"],
        cwd=work, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    # Port 0: the server logs the port it got in its `event=listening address=...` line.
    address: dict[str, str] = {}
    found = threading.Event()

    def pump() -> None:
        assert process.stdout is not None
        with log_path.open("w", encoding="utf-8") as log:
            for line in process.stdout:
                log.write(line)
                log.flush()
                if "event=listening" in line and not found.is_set():
                    for word in line.split():
                        if word.startswith("address="):
                            address["value"] = word[len("address="):]
                    found.set()
        found.set()  # the process ended

    threading.Thread(target=pump, daemon=True).start()
    try:
        if not found.wait(STARTUP_TIMEOUT_S) or "value" not in address:
            pytest.fail(f"lanercnn-server did not report its address; log:\n{log_path.read_text()}",
                        pytrace=False)
        running = RunningServer(address["value"], token, log_path)
        with Client(running.target) as probe:
            try:
                probe.wait_until_serving(STARTUP_TIMEOUT_S)
            except TimeoutError as e:
                pytest.fail(f"{e}; log:\n{running.log()}", pytrace=False)
        yield running
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


@pytest.fixture()
def client(server: RunningServer) -> Iterator[Client]:
    """A client without a token (reads; writes are refused)."""
    with Client(server.target, timeout=60.0) as c:
        yield c


@pytest.fixture()
def writer(server: RunningServer) -> Iterator[Client]:
    """A client with the server's bearer token."""
    with Client(server.target, token=server.token, timeout=60.0) as c:
        yield c


@pytest.fixture()
def demo_scene() -> dict[str, Any]:
    """client/examples/demo_intersection_scene.json as a dict (a fresh copy per test)."""
    data: dict[str, Any] = json.loads(DEMO_SCENE.read_text(encoding="utf-8"))
    return data
