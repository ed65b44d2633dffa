"""The paper's numbers and qualitative claims (`reports/paper.yaml`), read and checked once."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ptm.experiments.spec import read_yaml, spec_error


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PaperTable(_Strict):
    """One table's numbers: method id -> setting -> value (or, with `same_as`, another table's)."""

    source: str
    values: dict[str, dict[float, float]] = Field(default_factory=dict)
    same_as: str | None = None


class Claim(_Strict):
    """A qualitative claim of the paper, decided from our bootstrap intervals."""

    id: str
    text: str
    experiment: str
    kind: Literal["better", "slower_growth"]
    first: str
    second: str
    at: list[float] | None = Field(default=None, description="settings to check (default: every one measured)")
    max_growth: float | None = Field(
        default=None,
        gt=1.0,
        description="slower_growth: the first method's growth "
        "from half to full length must also stay below this (a map that converges)",
    )


class Paper(_Strict):
    """Everything `reports/paper.yaml` holds."""

    experiments: dict[str, PaperTable]
    claims: list[Claim]

    def value(self, experiment: str, method: str, setting: float) -> float | None:
        """The paper's number for this cell, or None where the paper has no such setting."""
        table = self.experiments.get(experiment)
        if table is None:
            return None
        if table.same_as is not None:
            return self.value(table.same_as, method, setting)
        row = table.values.get(method, {})
        return next((value for key, value in row.items() if abs(key - float(setting)) < 1e-9), None)


def paper_path(params_path: str | Path) -> Path:
    """`reports/paper.yaml` beside the params file."""
    return Path(params_path).resolve().parent / "reports" / "paper.yaml"


def load_paper(path: str | Path) -> Paper:
    """Read and check the paper file (one-line errors naming file and key)."""
    path = Path(path)
    raw = read_yaml(path, "paper file")
    try:
        return Paper.model_validate(raw)
    except ValidationError as exc:
        raise spec_error(path, exc) from None
