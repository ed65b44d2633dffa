"""Artifact IO: atomic writes (temp file + rename), byte-stable npz and JSON, checksums."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ptm.errors import InputError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


class ArtifactError(InputError):
    """A stored artifact that is missing, truncated or altered."""


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temp path beside `path`; on success it is renamed onto `path`, on failure removed (an OSError
    that names no file, such as a full disk's, is raised again naming `path`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except OSError as exc:
        if exc.filename is not None or exc.errno is None:
            raise
        raise type(exc)(exc.errno, exc.strerror, str(path)) from exc
    finally:
        tmp_path.unlink(missing_ok=True)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` atomically; a file that already holds exactly `data` is left as it is, so a
    complete store is never rewritten (and a read-only folder that holds one can still be run on)."""
    if same_bytes(path, data):
        return
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def same_bytes(path: str | Path, data: bytes) -> bool:
    """Whether `path` is a file holding exactly `data`."""
    path = Path(path)
    return path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write `obj` as indented, key-sorted JSON (byte-stable for equal content)."""
    write_bytes_atomic(path, (json.dumps(obj, indent=1, sort_keys=True) + "\n").encode())


def read_json(path: str | Path, what: str = "file") -> Any:
    """Read JSON with an error that names the file."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ArtifactError(f"{path}: missing {what}") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ArtifactError(f"{path}: {what} is not valid JSON ({exc})") from exc


def npz_bytes(arrays: dict[str, np.ndarray], compress_level: int = 6) -> bytes:
    """Serialize arrays as an .npz archive with fixed timestamps, so equal arrays give equal bytes."""
    buffer = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compress_level > 0 else zipfile.ZIP_STORED
    with zipfile.ZipFile(buffer, "w", compression=method, compresslevel=compress_level or None) as archive:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_ZIP_TIME)
            info.compress_type = method
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(arrays[name], order="C"), allow_pickle=False)
            archive.writestr(info, member.getvalue(), compress_type=method, compresslevel=compress_level or None)
    return buffer.getvalue()


def write_png_atomic(figure: Figure, path: str | Path) -> Path:
    """Save a matplotlib figure as a PNG atomically; returns the path."""
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png")
    return Path(path)


def write_npz_atomic(path: str | Path, arrays: dict[str, np.ndarray], compress_level: int = 6) -> str:
    """Write a byte-stable .npz atomically and return its sha256."""
    data = npz_bytes(arrays, compress_level)
    write_bytes_atomic(path, data)
    return hashlib.sha256(data).hexdigest()


def read_npz(path: str | Path, keys: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Load every array of an .npz (never with pickle), checking that `keys` are present."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except FileNotFoundError as exc:
        raise ArtifactError(f"{path}: missing file") from exc
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ArtifactError(f"{path}: damaged or not an .npz archive ({exc})") from exc
    missing = [key for key in keys if key not in arrays]
    if missing:
        raise ArtifactError(f"{path}: missing arrays {missing}")
    return arrays


def remove_other_dirs(root: str | Path, keep: list[str]) -> list[str]:
    """Delete the sub-folders of `root` not named in `keep` (stale houses of another profile)."""
    root = Path(root)
    removed = []
    if root.is_dir():
        for child in sorted(root.iterdir()):
            if child.is_dir() and child.name not in keep:
                shutil.rmtree(child)
                removed.append(child.name)
    return removed


def sha256_file(path: str | Path) -> str:
    """The sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
