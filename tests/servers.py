"""Real servers for the tests, on 127.0.0.1: PostgreSQL (Debian's binaries, run as `nobody` when the tests run
as root, which PostgreSQL refuses) and an MLflow tracking server on any backend store."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

POSTGRES_USER = "ptm"


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _as_owner(command: list[str]) -> list[str]:
    return ["runuser", "-u", "nobody", "--", *command] if os.geteuid() == 0 else command


def _postgres_binary(name: str) -> str:
    found = shutil.which(name) or next(iter(sorted(Path("/usr/lib/postgresql").glob(f"*/bin/{name}"))), None)
    if found is None:
        pytest.fail(f"PostgreSQL's {name} is not installed (.ci/run installs Debian's postgresql)")
    return str(found)


@contextmanager
def postgres_server(database: str) -> Iterator[str]:
    """A throwaway PostgreSQL cluster on 127.0.0.1 holding an empty `database`; its SQLAlchemy URL."""
    folder = Path(tempfile.mkdtemp(prefix="ptm-postgres-"))  # not under pytest's root-only tmp folders
    data, port = folder / "data", free_port()
    folder.chmod(0o755)
    if os.geteuid() == 0:
        shutil.chown(folder, "nobody")
    started = False
    try:
        subprocess.run(
            _as_owner([_postgres_binary("initdb"), "-D", str(data), "-U", POSTGRES_USER, "--auth=trust"]),
            check=True,
            capture_output=True,
        )
        options = f"-h 127.0.0.1 -p {port} -k {folder}"
        subprocess.run(
            _as_owner(
                [_postgres_binary("pg_ctl"), "-D", str(data), "-o", options, "-l", str(folder / "log"), "-w", "start"]
            ),
            check=True,
            capture_output=True,
        )
        started = True
        subprocess.run(
            [_postgres_binary("createdb"), "-h", "127.0.0.1", "-p", str(port), "-U", POSTGRES_USER, database],
            check=True,
            capture_output=True,
        )
        yield f"postgresql+psycopg://{POSTGRES_USER}@127.0.0.1:{port}/{database}"
    finally:
        if started:
            subprocess.run(
                _as_owner([_postgres_binary("pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop"]),
                capture_output=True,
            )
        shutil.rmtree(folder, ignore_errors=True)


@contextmanager
def mlflow_server(backend_store: str, artifacts: Path, cwd: Path) -> Iterator[str]:
    """`mlflow server` on 127.0.0.1 with `backend_store` and an artifact root; its URL once /health answers."""
    port = free_port()
    command = [
        str(Path(sys.executable).parent / "mlflow"),
        "server",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--backend-store-uri",
        backend_store,
        "--artifacts-destination",
        str(artifacts),
        "--workers",
        "1",
    ]
    log = (cwd / "mlflow-server.log").open("w")
    server = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, cwd=cwd)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(240):  # bounded: at most two minutes (a PostgreSQL store runs its migrations first)
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as answer:
                    if answer.status == 200:
                        break
            except OSError:
                if server.poll() is not None:
                    pytest.fail(f"mlflow server exited: {(cwd / 'mlflow-server.log').read_text()[-2000:]}")
                time.sleep(0.5)
        else:
            pytest.fail("mlflow server did not answer /health within two minutes")
        yield url
    finally:
        server.terminate()
        server.wait(timeout=30)
        log.close()
