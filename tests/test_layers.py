"""The package's layers only point down: every import of a ptm module (function-local ones included) goes to
its own package or to a lower layer, no modules import each other in a circle, and none imports another
module's `_private` names. The order is written once here and in docs/ARCHITECTURE.md."""

import ast
import importlib
import pkgutil
from pathlib import Path

import networkx as nx
import pytest

import ptm

LAYERS = (  # bottom first; a package may import its own modules and any package of a lower layer
    ("ptm.errors",),
    ("ptm.io", "ptm.config", "ptm.progress", "ptm.profiling", "ptm.allocator", "ptm.workspace_env"),
    ("ptm.parallel",),
    ("ptm.tracking",),
    ("ptm.sim",),
    ("ptm.data",),
    ("ptm.models",),
    ("ptm.memory",),
    ("ptm.nav", "ptm.viz"),
    ("ptm.learn",),
    ("ptm.experiments",),
    ("ptm.report", "ptm.sweeps", "ptm.diagnose"),
    ("ptm.bench", "ptm.plan"),
    ("ptm.cli",),
)
ROOT = Path(ptm.__file__).parent


def _modules() -> dict[str, Path]:
    found = {"ptm": ROOT / "__init__.py"}
    for info in pkgutil.walk_packages([str(ROOT)], prefix="ptm."):
        path = ROOT.joinpath(*info.name.split(".")[1:])
        found[info.name] = path / "__init__.py" if info.ispkg else path.with_suffix(".py")
    return found


def _unit(module: str) -> str:
    """The layer unit a module belongs to: its package under ptm (ptm.sim.motion -> ptm.sim), or itself."""
    return ".".join(module.split(".")[:2])


def _layer(module: str) -> int:
    return next(index for index, layer in enumerate(LAYERS) if _unit(module) in layer)


def _imports(modules: dict[str, Path]) -> list[tuple[str, str, list[str]]]:
    """(importer, imported module, names taken from it) for every import of a ptm module, wherever it stands."""
    out = []
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out += [(name, alias.name, []) for alias in node.names if alias.name in modules]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.startswith("ptm"):
                for alias in node.names:
                    target = f"{node.module}.{alias.name}"
                    if target in modules:
                        out.append((name, target, []))
                    else:
                        out.append((name, node.module, [alias.name]))
    return out


def test_every_module_imports_and_sits_in_exactly_one_layer():
    modules = _modules()
    for name in modules:
        importlib.import_module(name)
    units = {_unit(name) for name in modules} - {"ptm"}
    placed = [unit for layer in LAYERS for unit in layer]
    assert sorted(placed) == sorted(units)  # each unit once, and no layer names a unit that does not exist


def test_imports_point_down_and_run_in_no_circle():
    modules = {name: path for name, path in _modules().items() if name != "ptm"}
    graph = nx.DiGraph()
    upward = []
    for importer, imported, _ in _imports(modules):
        if importer == imported:
            continue
        graph.add_edge(importer, imported)
        same_unit = _unit(importer) == _unit(imported)
        if not same_unit and _layer(imported) >= _layer(importer):
            upward.append(f"{importer} -> {imported}")
    assert upward == []
    assert list(nx.simple_cycles(graph)) == []


def test_no_module_takes_another_modules_private_names():
    modules = _modules()
    taken = [
        f"{importer} takes {imported}.{name}"
        for importer, imported, names in _imports(modules)
        for name in names
        if name.startswith("_") and importer != imported
    ]
    assert taken == []


def test_every_registered_trainer_is_a_function_of_its_learn_module():
    """`ptm train`'s choices are the registry's names; each names a function under ptm.learn that takes the
    network's name exactly when the registry passes it."""
    import inspect

    from ptm.learn.train import TRAINERS

    assert list(TRAINERS)[:2] == ["encoder", "embeddings"]  # the pipeline's order: the cache needs the encoder
    for name, trainer in TRAINERS.items():
        module, function = trainer.target.split(":")
        found = getattr(importlib.import_module(f"ptm.learn.{module}"), function)
        assert list(inspect.signature(found).parameters)[:3] == ["params", "data_dir", "network"][: 2 + trainer.by_name]
        assert len(inspect.signature(found).parameters) == 2 + trainer.by_name, name


def test_every_registered_evaluator_is_the_function_of_its_own_module():
    from ptm.experiments.evaluators import EVALUATORS, load_evaluator

    for name in EVALUATORS:
        function = load_evaluator(name)
        assert function.__name__ == name and function.__module__ == f"ptm.experiments.{name}"
        assert (ROOT / "experiments" / f"{name}.py").is_file()  # the file dvc.yaml's evaluate stage depends on


def test_every_map_builder_is_a_registered_navigation_method_that_specs_accept():
    from ptm.experiments.evaluators import EVALUATORS, MAP_BUILDERS, NAVIGATION_METHODS, load_method
    from ptm.experiments.methods import NavigationMethod
    from ptm.experiments.spec import MethodSpec

    assert MAP_BUILDERS == tuple(NAVIGATION_METHODS) and set(EVALUATORS["navigation"]) == set(NAVIGATION_METHODS)
    for name in NAVIGATION_METHODS:
        assert isinstance(load_method(name), NavigationMethod)
        assert MethodSpec(id=name, label=name, builder=name).builder == name
    with pytest.raises(KeyError, match="unknown navigation method 'c'"):
        load_method("c")


def test_lightning_is_imported_under_one_namespace_only():
    """pytorch_lightning throughout: its siblings `lightning.pytorch` and `lightning_fabric` are other module trees,
    and a module from one does not register with a Trainer from the other."""
    files = [*_modules().values(), *(ROOT.parent / "tests").glob("*.py")]
    others = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [alias.name for alias in node.names]
                if isinstance(node, ast.Import)
                else ([node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            )
            others += [
                f"{path.name}: {name}" for name in names if name.split(".")[0] in ("lightning", "lightning_fabric")
            ]
    assert others == []


def test_the_components_are_built_from_a_houses_inputs_and_never_from_an_experiment_context():
    import typing

    from ptm.experiments.factory import HouseInputs, LearnedComponents, OracleComponents

    for kind in (OracleComponents, LearnedComponents):
        for name in ("observer", "reach", "rotation", "controller"):
            hints = typing.get_type_hints(getattr(kind, name))
            assert hints.get("house") is HouseInputs and "context" not in hints, f"{kind.__name__}.{name}"
