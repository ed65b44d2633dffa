"""Experiments as data: `experiments/<name>.yaml` says which evaluator runs, on which methods and settings.

A method has a stable `id` (metric keys, the paper's numbers and sweeps refer to it) and a display
`label`; its builder and thresholds say what it is. A threshold left out takes the components' value
from params (`thresholds.<components>`), so one spec serves oracle and learned runs. The experiments
live beside params.yaml (`experiments/`), and so does `reports/paper.yaml`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from ptm.config import UniqueKeyLoader
from ptm.errors import InputError
from ptm.experiments.evaluators import CONTROLLER_BUILDERS, EVALUATORS, MAP_BUILDERS


class SpecError(InputError):
    """An experiment or paper file that does not fit its schema (one line: file, key, what was expected)."""


SWEPT_THRESHOLDS = ("shortcut", "sparsify", "reach", "fix", "local")  # a method's thresholds a sweep may set


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MethodSpec(_Strict):
    """One row family of a table: a map builder (or controller) and its thresholds."""

    id: str = Field(pattern=r"^[a-z][a-z0-9_]*$", description="stable key: metrics, paper numbers, sweeps")
    label: str = Field(min_length=1, description="what the report and the CSV call it")
    builder: Literal[MAP_BUILDERS + CONTROLLER_BUILDERS]  # type: ignore[valid-type]
    shortcut: float | None = Field(default=None, gt=0.0, lt=1.0, description="theta_shortcut (default: params)")
    sparsify: float | None = Field(default=None, gt=0.0, lt=1.0, description="theta_sparsify (default: params)")
    reach: float | None = Field(
        default=None,
        gt=0.0,
        lt=1.0,
        description="theta_reach; for SPTM its s_reach, a waypoint's score (default: params; SPTM: "
        "nav.sptm.waypoint_threshold)",
    )
    local: float | None = Field(
        default=None,
        gt=0.0,
        lt=1.0,
        description="SPTM: s_local, localization along the last path (default: nav.sptm.local_threshold)",
    )
    fix: float | None = Field(
        default=None,
        gt=0.0,
        lt=1.0,
        description="theta_fix, the L value above which C's visual fix places the target (default: "
        "nav.fix.gate_l for the learned L, the oracle L at nav.fix.gate_m for the oracle's)",
    )
    unsparsified: bool = Field(default=False, description="PTM with every observation kept (Table 2)")
    keep_fraction: float = Field(default=1.0, gt=0.0, le=1.0, description="SPTM: share of its memory kept")
    ways: int = Field(default=1, ge=1, description="localization: k-way cross-check with R (1: none)")
    hint: bool = Field(default=True, description="controller: with the pose hint delta p")
    visual_fix: bool = Field(
        default=False,
        description="controller without delta p: C's visual fix places a target it sees every step and the "
        "hinted C drives on that, C w/o delta p while it sees none (ptm.models.sighted; ours)",
    )
    swept: bool = Field(default=False, description="takes the thresholds it leaves out from `thresholds_from`")
    oracles: list[Literal["c", "l", "r"]] = Field(
        default=[], description="navigation, learned runs: these networks handed to their oracles (an ablation)"
    )
    swapped_panoramas: bool = Field(
        default=False,
        description="navigation: every panorama the navigator reads of its map is a random place's instead (the "
        "graph and its metric edges unchanged): how much navigation relies on what the map shows",
    )
    l_of_learned_c: bool = Field(
        default=False,
        description="with L handed over: the oracle L follows the learned C's measured success even where C is "
        "handed over too (the local oracle C driving on the learned C's oracle L and map)",
    )

    @model_validator(mode="after")
    def _fix_without_hint(self) -> MethodSpec:
        if self.visual_fix and self.hint:
            raise ValueError("visual_fix: the fix stands in for delta p, so the method needs hint: false")
        if self.local is not None and self.builder != "sptm":
            raise ValueError(f"local: SPTM's s_local, for builder sptm only (got builder {self.builder})")
        return self


class ExperimentSpec(_Strict):
    """One table or figure of the paper: what every evaluator's spec holds (`load_experiment` reads the
    evaluator's own, a subclass below with its options)."""

    name: str
    title: str
    evaluator: Literal[tuple(EVALUATORS)]  # type: ignore[valid-type]
    paper: str = Field(description="where in the paper it comes from")
    key: Literal["length", "r_m", "distance_m"] = Field(description="the column that varies along a row family")
    headline: str = Field(description="the column compared with the paper")
    higher_is_better: bool = True
    scenes: str | list[str] = Field(default="test", description="a split's name, or house names (meshes too)")
    methods: list[MethodSpec] = Field(min_length=1)
    lengths: list[int] | Literal["longest"] | None = Field(
        default=None, description="exploration lengths (default: explore.lengths; `longest`: its longest)"
    )
    min_units: int = Field(
        default=0,
        ge=0,
        description="the fewest units (episodes, queries, pairs) a cell needs: the report marks a cell with fewer, "
        "and a claim resting on one, not measured",
    )
    thresholds_from: str | None = Field(default=None, description="a sweep's best.yaml, for the methods marked `swept`")

    def method(self, method_id: str) -> MethodSpec:
        """The method with this id."""
        for method in self.methods:
            if method.id == method_id:
                return method
        raise SpecError(f"{self.name}: no method {method_id!r} (have {[method.id for method in self.methods]})")


class NavigationSpec(ExperimentSpec):
    """Navigation episodes on every method's maps (Tables 1 and 3, the ablation)."""

    evaluator: Literal["navigation"]
    summary: Literal["success", "relative_path"] = "success"
    reference: str | None = Field(default=None, description="relative_path: the method others are relative to")


class ConnectivitySpec(ExperimentSpec):
    """Map connectivity of close pairs (Table 2)."""

    evaluator: Literal["connectivity"]
    radii_m: list[float] = Field(default=[0.2, 0.5, 1.0], description="pairs of vertices this close (paper: Table 2)")


class LocalizationSpec(ExperimentSpec):
    """Localization queries against every method's maps (Table 4)."""

    evaluator: Literal["localization"]


class ControllerSpec(ExperimentSpec):
    """The local controller on pairs of exploration frames (Table 5)."""

    evaluator: Literal["controller"]
    distances_m: list[float] = Field(default=[0.5, 1.0, 3.0, 5.0])
    tolerance_m: float = Field(default=0.2, gt=0.0)
    target_order: Literal["later", "either"] = Field(
        default="later",
        description="the target frame comes later in the sequence than the start (along the exploration's "
        "travel, our reading of 'sampled on exploration trajectories'), or either side of it",
    )


class VisionSpec(ExperimentSpec):
    """The controllers with an input replaced, on Table 5's pairs (`ptm.experiments.control_probes`)."""

    evaluator: Literal["vision"]
    distances_m: list[float] = Field(default=[0.5, 1.0, 3.0, 5.0])
    tolerance_m: float = Field(default=0.2, gt=0.0)


class MapSizeSpec(ExperimentSpec):
    """Map size and coverage as exploration goes on (Figure 5)."""

    evaluator: Literal["map_size"]
    marks: int = Field(default=20, ge=2, description="points on the curve")


class MapsSpec(ExperimentSpec):
    """Pictures of each method's maps (Figure 4)."""

    evaluator: Literal["maps"]


EVALUATOR_SPECS = (
    NavigationSpec,
    ConnectivitySpec,
    LocalizationSpec,
    ControllerSpec,
    VisionSpec,
    MapSizeSpec,
    MapsSpec,
)
ANY_EXPERIMENT: TypeAdapter[ExperimentSpec] = TypeAdapter(
    Annotated[
        NavigationSpec | ConnectivitySpec | LocalizationSpec | ControllerSpec | VisionSpec | MapSizeSpec | MapsSpec,
        Field(discriminator="evaluator"),
    ]
)


def resolve_lengths(lengths: Sequence[int] | Literal["longest"] | None, profile_lengths: Sequence[int]) -> list[int]:
    """Exploration lengths as a spec gives them (a list, `longest` or None: the profile's) made a list."""
    if lengths == "longest":
        return [max(profile_lengths)]
    return list(lengths or profile_lengths)


def with_swept_thresholds(spec: ExperimentSpec) -> ExperimentSpec:
    """The spec with its `thresholds_from` file's thresholds in each `swept` method, where it leaves them out."""
    if spec.thresholds_from is None:
        return spec
    path = Path(spec.thresholds_from)
    best = read_yaml(path, "best thresholds (run the sweep that writes them: `ptm sweep sweeps/<name>.yaml`)")
    try:
        thresholds = {name: float(value) for name, value in best["thresholds"].items()}
    except (KeyError, AttributeError, TypeError, ValueError):
        raise SpecError(f"{path}: thresholds: expected a mapping of threshold names to numbers") from None
    unknown = set(thresholds) - set(SWEPT_THRESHOLDS)
    if unknown:
        raise SpecError(
            f"{path}: thresholds: unknown {sorted(unknown)} (expected some of {', '.join(SWEPT_THRESHOLDS)})"
        )
    methods = [
        method.model_copy(update={name: value for name, value in thresholds.items() if getattr(method, name) is None})
        if method.swept
        else method
        for method in spec.methods
    ]
    return spec.model_copy(update={"methods": methods})


def experiments_dir(params_path: str | Path) -> Path:
    """`experiments/` beside the params file."""
    return Path(params_path).resolve().parent / "experiments"


def experiment_names(folder: str | Path) -> list[str]:
    """Every experiment in `folder`, by file stem."""
    return sorted(path.stem for path in Path(folder).glob("*.yaml"))


def _location(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def spec_error(path: Path, exc: ValidationError, tagged: bool = False) -> SpecError:
    """The first schema error as one line: file, key, what was wrong (`tagged`: a discriminated union's, whose
    locations start with the member's tag)."""
    error = exc.errors()[0]
    got = error.get("input")
    shown = "" if isinstance(got, (dict, list)) else f" (got {got!r})"
    message = "unknown field" if error["type"] == "extra_forbidden" else error["msg"]
    loc = tuple(error["loc"])
    if tagged:
        loc = ("evaluator",) if error["type"].startswith("union_tag") else loc[1:]
    return SpecError(f"{path}: {_location(loc)}: {message}{shown}")


def read_yaml(path: Path, what: str) -> dict:
    """A YAML mapping, with errors that name the file."""
    try:
        raw = yaml.load(path.read_text(), Loader=UniqueKeyLoader)
    except FileNotFoundError:
        raise SpecError(f"{path}: no such {what}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
    if not isinstance(raw, dict):
        raise SpecError(f"{path}: expected a mapping at the top level")
    return raw


Model = TypeVar("Model", bound=BaseModel)


def load_named_spec(path: str | Path, model: type[Model], what: str) -> Model:
    """A YAML spec named by its file stem (unless it says `name`), checked against `model`; one-line errors."""
    path = Path(path)
    raw = read_yaml(path, what)
    raw.setdefault("name", path.stem)
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise spec_error(path, exc) from None


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Read and check one experiment file; every problem is one line naming the file and key."""
    path = Path(path)
    raw = read_yaml(path, "experiment (see experiments/ for the shipped ones)")
    raw.setdefault("name", path.stem)
    try:
        spec = ANY_EXPERIMENT.validate_python(raw)
    except ValidationError as exc:
        raise spec_error(path, exc, tagged=True) from None
    for index, method in enumerate(spec.methods):
        if method.builder not in EVALUATORS[spec.evaluator]:
            raise SpecError(
                f"{path}: methods[{index}].builder: {spec.evaluator} takes "
                f"{' or '.join(EVALUATORS[spec.evaluator])} (got {method.builder!r})"
            )
        if method.oracles and spec.evaluator != "navigation":
            raise SpecError(
                f"{path}: methods[{index}].oracles: only the navigation evaluator hands networks to "
                f"the oracles (this is {spec.evaluator})"
            )
        if method.l_of_learned_c and "l" not in method.oracles:
            raise SpecError(f"{path}: methods[{index}].l_of_learned_c: needs `l` among its oracles")
    if (spec.thresholds_from is not None) != any(method.swept for method in spec.methods):
        raise SpecError(f"{path}: thresholds_from: needed by, and only by, methods marked `swept`")
    if spec.thresholds_from is not None:
        spec = spec.model_copy(update={"thresholds_from": str(path.resolve().parent.parent / spec.thresholds_from)})
    ids = [method.id for method in spec.methods]
    if len(set(ids)) != len(ids):
        raise SpecError(f"{path}: methods: ids must be unique (got {ids})")
    if isinstance(spec, NavigationSpec) and spec.summary == "relative_path" and spec.reference not in ids:
        raise SpecError(f"{path}: reference: expected one of the method ids {ids} (got {spec.reference!r})")
    return spec


def find_experiment(name_or_path: str, folder: str | Path) -> ExperimentSpec:
    """An experiment by name (a file of `folder`) or by path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        return load_experiment(candidate)
    path = Path(folder) / f"{name_or_path}.yaml"
    if not path.is_file():
        raise SpecError(f"{path}: no such experiment (known: {', '.join(experiment_names(folder)) or 'none'})")
    return load_experiment(path)
