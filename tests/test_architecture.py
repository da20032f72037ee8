"""The layout the README promises, read from the source: each layer imports only from the
layers below it, no module-level import cycle, no private name imported across modules; and
within sim, the engines (fttpnn_pin.sim.engine) below the result and the batch, one module
per engine."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "fttpnn_pin"

LAYERS = (
    "base",
    "model",
    "control",
    "scenario",
    "sim",
    "validate",
    "viz",
    "study",
    "paper",
    "tune",
    "commands",
    "cli",
    "api",
)
"""Bottom to top, as the README's Layout lists them. ``base``: the root's shared modules
(errors, files, values, _version); ``commands``: the commands as Python functions (compare,
run_study, scale, validate_model), each composing the layers below; ``api``: the package's
``__init__`` and ``__main__``."""

ALLOWED_UPWARD = {
    # Run.plot is the thin delegate python-control's TimeResponseData.plot is: the import
    # sits in the method, so the simulation layer loads no plotting until a user plots.
    ("fttpnn_pin.sim.results", "fttpnn_pin.viz.run_plot"),
}
"""(importer, imported) pairs allowed against the order, each with its reason."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] == "__main__":
        return "api"
    if (PACKAGE / parts[1]).is_dir():
        return parts[1]
    return "base"


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(module: str, *, top_level_only: bool) -> Iterator[tuple[str, str, int]]:
    """(imported module, imported name or "", line) of every import of the package's own
    modules that runs: type-checking blocks are skipped; ``from a import b`` names module
    ``a.b`` when b is a module."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]

    def walk(parent: ast.AST) -> Iterator[ast.AST]:
        for node in ast.iter_child_nodes(parent):
            if isinstance(node, ast.If) and _is_type_checking(node):
                continue  # imports for annotations only: nothing is imported at run time
            yield node
            if top_level_only and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue  # runs when called, not when the module is imported
            yield from walk(node)

    for node in walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "fttpnn_pin":
                    yield alias.name, "", node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "fttpnn_pin":
                continue
            for alias in node.names:
                if f"{target}.{alias.name}" in MODULES:
                    yield f"{target}.{alias.name}", "", node.lineno
                else:
                    yield target, alias.name, node.lineno


def test_the_walker_sees_every_kind_of_import() -> None:
    """The checks below are only as good as the import reader: it must find a function-level
    import, resolve a relative one and skip a type-checking block."""
    found = {(t, n) for t, n, _ in _imports("fttpnn_pin.sim.results", top_level_only=False)}
    assert ("fttpnn_pin.viz.run_plot", "plot_run") in found
    assert not any(t.startswith("fttpnn_pin.viz") for t, _, _ in
                   _imports("fttpnn_pin.sim.results", top_level_only=True))  # fmt: skip
    assert len(MODULES) > 50 and {_layer(m) for m in MODULES} == set(LAYERS)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_a_layer_imports_only_from_the_layers_below(module: str) -> None:
    rank = LAYERS.index(_layer(module))
    upward = [
        f"{MODULES[module].relative_to(PACKAGE.parent)}:{line} imports {target} "
        f"({_layer(target)} is above {_layer(module)})"
        for target, _, line in _imports(module, top_level_only=False)
        if LAYERS.index(_layer(target)) > rank and (module, target) not in ALLOWED_UPWARD
    ]
    assert upward == []


ENGINE = "fttpnn_pin.sim.engine"
ENGINE_SHARED = (f"{ENGINE}.base", f"{ENGINE}.bridge")
"""What the engines share: the protocol (base) and the compiled module's bridge (bridge)."""
ENGINE_MODULES = sorted(m for m in MODULES if m.startswith(f"{ENGINE}.") and m not in ENGINE_SHARED)
"""One module per engine (the Python reference, the compiled sampled, the continuous)."""
ABOVE_ENGINES = ("fttpnn_pin.sim.finish", "fttpnn_pin.sim.run", "fttpnn_pin.sim.batch")
"""The result and the batch: they call the engines, never the other way round."""


def _engine_layer_breaches(module: str, imports: list[tuple[str, str, int]]) -> list[str]:
    """What ``module`` (of the engine package) imports against the engine sub-layer: the
    result, the batch or the ``sim`` package's ``__init__`` (which imports both; its
    compiled ``native`` is no Python module); and, for an engine module or a shared one,
    another engine module or the engine package's ``__init__`` (which imports every engine):
    an engine reaches another only through what they share."""
    breaches = []
    for target, name, line in imports:
        above = target in ABOVE_ENGINES or (target == "fttpnn_pin.sim" and name != "native")
        engine = target == ENGINE or (target in ENGINE_MODULES and target != module)
        if above or (engine and module != ENGINE):
            breaches.append(f"{module}:{line} imports {target} {name}".rstrip())
    return breaches


def test_the_engine_check_sees_a_breach() -> None:
    """The check below must be able to fail: an engine importing another engine, the result
    or the batch, or the engine package, is caught; what they share is not."""
    python, compiled = f"{ENGINE}.python", f"{ENGINE}.compiled"
    assert {python, compiled, f"{ENGINE}.continuous"} <= set(ENGINE_MODULES)
    bad = [(compiled, "native_stepper", 3), ("fttpnn_pin.sim.finish", "finish", 4),
           ("fttpnn_pin.sim.batch", "", 5), ("fttpnn_pin.sim", "simulate", 6),
           (ENGINE, "Engine", 7)]  # fmt: skip
    assert len(_engine_layer_breaches(python, bad)) == len(bad)
    assert len(_engine_layer_breaches(f"{ENGINE}.base", bad)) == len(bad)
    fine = [(f"{ENGINE}.base", "LoopResult", 1), (f"{ENGINE}.bridge", "native_arm", 2),
            ("fttpnn_pin.sim", "native", 3), ("fttpnn_pin.sim.setup", "Prepared", 4)]  # fmt: skip
    assert _engine_layer_breaches(python, fine) == []
    assert _engine_layer_breaches(ENGINE, [(python, "PythonEngine", 1)]) == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith(ENGINE)))
def test_the_engines_are_below_the_result_and_one_module_each(module: str) -> None:
    """fttpnn_pin.sim.engine is a sub-layer of sim: its modules import neither the result
    (sim.finish), a whole run (sim.run) nor the batch (sim.batch); each engine module
    imports no other engine module, only what they share (base, bridge)."""
    assert _engine_layer_breaches(module, list(_imports(module, top_level_only=False))) == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_is_imported_from_another_module(module: str) -> None:
    private = [
        f"{MODULES[module].relative_to(PACKAGE.parent)}:{line} imports {name} from {target}"
        for target, name, line in _imports(module, top_level_only=False)
        if name.startswith("_") and not name.startswith("__") and target != module
    ]
    assert private == []


def test_no_module_level_import_cycle() -> None:
    graph = {
        m: {t for t, _, _ in _imports(m, top_level_only=True) if t in MODULES and t != m}
        for m in MODULES
    }
    # A submodule importing its own package's __init__ (``from . import x`` where x is not a
    # module) is the cycle that once broke `fttpnn_pin.__version__`; it counts like any other.
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    assert cycles == []
