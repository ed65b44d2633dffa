"""The MLflow tracking store: a sqlite file is created once, whole, however the processes that need it run.

MLflow builds a fresh sqlite store by running its migrations in place. Two processes doing that at once
break each other's migrations, and a process killed midway leaves a half-migrated file that every later
run trips on. So a missing sqlite store is built here instead: under an exclusive lock on a file beside
it, in a temporary file that is renamed into place only once MLflow has finished with it.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

DEFAULT_ARTIFACT_ROOT = "./mlruns"  # what MLflow gives a sqlite store it creates itself


def sqlite_file(uri: str) -> Path | None:
    """The file a sqlite tracking URI names (None for other stores and in-memory databases)."""
    from sqlalchemy.engine import make_url

    if not uri.startswith("sqlite:"):
        return None
    database = make_url(uri).database
    return Path(database) if database and database != ":memory:" else None


def ensure_store(uri: str) -> str:
    """`uri`, its sqlite store created first if it does not exist yet (other stores are MLflow's to make)."""
    path = sqlite_file(uri)
    if path is None or path.exists():
        return uri
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(f".{path.name}.lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released by the kernel even if this process is killed
        if not path.exists():
            _build(path)
    return uri


def _build(path: Path) -> None:
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    for left in path.parent.glob(f".{path.name}.*.tmp*"):  # of a build killed midway (the lock is ours now)
        left.unlink()
    partial = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        store = SqlAlchemyStore(f"sqlite:///{partial}", DEFAULT_ARTIFACT_ROOT)
        store.engine.dispose()
        os.replace(partial, path)
    finally:
        for left in path.parent.glob(f"{partial.name}*"):  # the file and its sqlite journal
            left.unlink()
