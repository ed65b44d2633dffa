"""The environment a scratch DVC workspace's stages run in (`ptm bench slice`, `ptm bench pipeline`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

TOOLS = Path(sys.executable).parent  # this virtual environment's commands (dvc), beside the interpreter


def pipeline_env(store: Path) -> dict[str, str]:
    """The environment a workspace's `dvc repro` runs in: this interpreter's tools first on PATH, no progress
    bars, MLflow on the sqlite file `store`."""
    return {
        **os.environ,
        "PATH": f"{TOOLS}{os.pathsep}{os.environ.get('PATH', '')}",
        "PTM_NO_PROGRESS": "1",
        "MLFLOW_TRACKING_URI": f"sqlite:///{store}",
    }
