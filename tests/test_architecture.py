"""The package's shape: imports go down the layers, no import cycles, no private names taken
across modules, and plant declarations, config and CLI help free of JAX (the plots' imports:
tests/test_plots.py)."""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "fpijax"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(ancestors: bool = False):
    """module → set of fpijax modules it imports (anywhere in it), and private names taken.
    Imports of a module's own ancestor packages are left out unless ``ancestors``."""
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    edges, private = {m: set() for m in files}, []
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    if sub in files:
                        edges[mod].add(sub)
                    elif target in files:
                        edges[mod].add(target)
                        if alias.name.startswith("_") and not alias.name.startswith("__"):
                            private.append(f"{mod} takes {alias.name} from {target}")
            elif isinstance(node, ast.Import):
                edges[mod].update(a.name for a in node.names if a.name in files)
    # A package's __init__ re-exporting its children is not a cycle of design.
    for mod in edges:
        edges[mod] = {t for t in edges[mod]
                      if t != mod and (ancestors or not mod.startswith(t + "."))}
    return edges, private


def cycles(edges):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_and_no_private_cross_imports():
    edges, private = import_graph()
    assert cycles(edges) == []
    assert private == []


#: The layers, lowest first: a module imports only from its own layer or a lower one
#: (imports inside functions count, and so do another subpackage's private modules).
#: config sits between the plug-ins (whose Params give its keys) and batch (which runs a
#: Config); the package __init__ is the facade above every layer, which only the CLI (a
#: user of the public API) imports.
LAYERS = (
    ("core",),
    ("plants", "laws", "kinematics", "nominals"),
    ("config",),
    ("batch",),
    ("io",),
    ("analysis",),
    ("plots",),
    ("report",),
    ("cli",),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def layer_of(module: str) -> str:
    """fpijax.<sub>... → <sub> for a subpackage; a top-level module is "core"; the package
    itself is "facade"."""
    parts = module.split(".")
    if len(parts) == 1:
        return "facade"
    return parts[1] if parts[1] in RANK else "core"


def upward_imports(edges) -> list[str]:
    """Every import of a higher layer (or of the facade) by a lower one."""
    found = []
    for mod, targets in edges.items():
        here = layer_of(mod)
        for target in sorted(targets):
            there = layer_of(target)
            if here == "facade" or there == here or (there == "facade" and here == "cli"):
                continue
            if there == "facade" or RANK[there] > RANK[here]:
                found.append(f"{mod} ({here}) imports {target} ({there})")
    return sorted(found)


def test_every_import_goes_down_the_layers():
    edges, _ = import_graph(ancestors=True)  # fpijax.batch._sweep → fpijax counts
    assert upward_imports(edges) == []


def test_every_module_has_a_layer():
    edges, _ = import_graph()
    assert {layer_of(m) for m in edges} <= set(RANK) | {"facade"}


def test_the_layer_check_finds_planted_upward_imports():
    planted = {
        "fpijax._loop": {"fpijax.laws.rotation"},  # core → plug-in
        "fpijax.batch._sweep": {"fpijax.io._results", "fpijax.config._config"},  # → io: up
        "fpijax.io._results": {"fpijax.plots"},  # io → plots
        "fpijax.analysis._rank": {"fpijax"},  # → the facade
        "fpijax.plots._run": {"fpijax.io._atomic"},  # down: fine
        "fpijax.cli._commands": {"fpijax"},  # the CLI uses the public API: fine
    }
    assert upward_imports(planted) == [
        "fpijax._loop (core) imports fpijax.laws.rotation (laws)",
        "fpijax.analysis._rank (analysis) imports fpijax (facade)",
        "fpijax.batch._sweep (batch) imports fpijax.io._results (io)",
        "fpijax.io._results (io) imports fpijax.plots (plots)",
    ]


def test_the_cycle_finder_finds_a_planted_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_declarations_config_and_help_import_no_jax():
    code = (
        "import sys, fpijax.cli, fpijax.config as c, fpijax.plants as p;"
        "[p.get_plant(t) for t in p.plant_types()];"
        "c.load_config({'plant': {'type': 'arm2'}}); c.describe_keys('bergman');"
        "print('jax' in sys.modules, 'matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"


def test_import_fpijax_registers_the_results_without_jax_or_matplotlib():
    code = (
        "import sys, fpijax; from fpijax import _result as r;"
        "kinds = (fpijax.RunResult, fpijax.SweepResult);"
        "print(all(f.dispatch(k) is not f.dispatch(object) for f in (r.draw, r.write, r.figures)"
        " for k in kinds), all(k in r._readers for k in kinds),"
        " 'jax' in sys.modules, 'matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True True False False"
