"""The options every verb takes, and the argparse types that check a value before any work starts."""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

from ptm.config import HOUSE_NAME, ParamsError

TRACKING_SCHEMES = ("sqlite", "postgresql", "mysql", "mssql", "http", "https", "file", "databricks")


def folder_arg(text: str) -> Path:
    """An argparse type: a folder, present or to be made, but not a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, expected a folder")
    return path


def house_name_arg(text: str) -> str:
    """An argparse type: a house name (letters, digits, '_' and '-'), so nothing it names leaves the data folder."""
    if not HOUSE_NAME.fullmatch(text):
        raise argparse.ArgumentTypeError(f"{text!r}: expected letters, digits, '_' and '-' only")
    return text


def split_name_arg(text: str) -> str:
    """An argparse type: a split's name (lowercase letters), as an imported mesh's `split` in params."""
    if not re.fullmatch(r"[a-z]+", text):
        raise argparse.ArgumentTypeError(f"{text!r}: expected lowercase letters only (train, test, val, mesh, ...)")
    return text


def _number(text: str, kind: type[int] | type[float], what: str) -> int | float:
    """`text` read as `kind`, or an argparse error saying `what` was expected."""
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    return value


def positive_number(text: str) -> float:
    """An argparse type: a finite number above 0."""
    value = float(_number(text, float, "a finite number above 0"))
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number above 0, got {text}")
    return value


def at_least_one(text: str) -> int:
    """An argparse type: an integer of at least 1."""
    value = int(_number(text, int, "an integer of at least 1"))
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer of at least 1, got {value}")
    return value


def _sqlite_folder(url: str, what: str) -> None:
    """A sqlite URL's folder must exist (sqlite would fail later with 'unable to open database file')."""
    path = url.split(":///", 1)[1] if ":///" in url else ""
    if path and path != ":memory:" and not Path(path).parent.is_dir():
        raise argparse.ArgumentTypeError(f"{what} {url!r}: folder {Path(path).parent} does not exist")


def tracking_uri_arg(text: str) -> str:
    """An argparse type: an MLflow tracking URI with a scheme MLflow knows (sqlite:///..., http://..., ...)."""
    scheme = text.split(":", 1)[0].split("+", 1)[0] if ":" in text else ""
    if scheme not in TRACKING_SCHEMES:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a tracking URI (expected one of {', '.join(f'{name}:' for name in TRACKING_SCHEMES)}...)"
        )
    if scheme == "sqlite":
        _sqlite_folder(text, "tracking URI")
    return text


def storage_arg(text: str) -> str:
    """An argparse type: an Optuna storage, a journal file (*.log, journal:PATH) in an existing folder or a
    SQLAlchemy URL."""
    from ptm.sweeps.run import is_journal

    if is_journal(text):
        folder = Path(text.removeprefix("journal:")).parent
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(f"journal {text!r}: folder {folder} does not exist")
        return text
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        make_url(text)
    except ArgumentError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a SQLAlchemy URL (sqlite:///PATH, postgresql://...) nor a journal file (*.log)"
        ) from None
    if text.startswith("sqlite"):
        _sqlite_folder(text, "storage")
    return text


def common_parser() -> argparse.ArgumentParser:
    """The parent parser of every verb: params, profile, overrides, backend, data, output and tracking options."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--params", default="params.yaml", help="params file (default: params.yaml)")
    parent.add_argument("--profile", default=None, help="profile name (default: the file's `profile`)")
    parent.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one parameter, e.g. --set render.workers=1 (repeatable)",
    )
    parent.add_argument(
        "--backend",
        choices=["local", "ray"],
        default=None,
        help="where the work fans out: this machine's process pool or a Ray cluster (default: parallel.backend)",
    )
    parent.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDRESS",
        help="fan out on Ray (parallel.backend: ray): `auto` (this machine's cluster), HOST:PORT, or `local`",
    )
    parent.add_argument("--data", default="data", type=folder_arg, help="artifact root (default: ./data)")
    parent.add_argument("--quiet", action="store_true", help="no progress bars (as PTM_NO_PROGRESS=1 does)")
    parent.add_argument("--verbose", action="store_true", help="also print the stages' INFO log lines")
    parent.add_argument("--no-mlflow", action="store_true", help="do not log this run to MLflow")
    parent.add_argument(
        "--tracking-uri",
        default=None,
        type=tracking_uri_arg,
        help="MLflow tracking URI (default: MLFLOW_TRACKING_URI, else sqlite:///./mlflow.db)",
    )
    parent.add_argument(
        "--outputs",
        default=None,
        type=folder_arg,
        help="where metrics/ and results/ go (default: beside --data, in its parent folder: the "
        "pipeline's ./metrics and ./results for ./data)",
    )
    return parent


def backend_overrides(args: argparse.Namespace) -> list[str]:
    """The `--set`s that --backend and --ray-address stand for (an address alone means Ray)."""
    out = [f"parallel.backend={args.backend or 'ray'}"] if args.backend or args.ray_address else []
    if args.ray_address:
        if args.backend == "local":
            raise ParamsError(f"--ray-address {args.ray_address}: given with --backend local (drop one)")
        out.append(f"parallel.ray_address={json.dumps(args.ray_address)}")
    return out
