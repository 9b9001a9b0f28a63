"""The shape of the package (ARCHITECTURE.md), checked from the source with ``ast``.

Every ``import`` counts, including those inside functions: a lazy import still
ties two modules together. Only imports written in the code count; the
package's ``__init__`` that Python runs first for a submodule does not.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MAX_LINES = 600

#: the study's layers, lowest first: a study module imports only study modules of
#: a lower layer (or, in layer 0, of its own); see ARCHITECTURE.md
STUDY_LAYERS = {
    "spec": 0, "resources": 0, "scenes": 0, "cache": 0, "convergence": 0, "brdf": 0, "prism": 0,
    "viewer": 0, "runner": 1, "bench": 2, "figures": 2, "distributed": 2, "page": 2, "report": 3,
    "cli": 4,
}
PLUGIN_PACKAGES = ("mi_local.bsdfs", "mi_local.emitters", "mi_local.integrators")
CLI_MODULES = ("mi_local.cli", "mi_local.study.cli", "mi_local.stability.cli")


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path) -> dict[str, set[str]]:
    """module -> the mi_local modules it imports (a ``from X import y`` that names a
    submodule counts as importing ``X.y``, like ``import X.y``, not ``X``)."""
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: resolve against this module's package
                    pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                    pkg = pkg[:len(pkg) - node.level + 1]
                    base = ".".join(pkg + ([base] if base else []))
                subs = {f"{base}.{a.name}" for a in node.names} & files.keys()
                deps.update(subs)
                if len(subs) < len(node.names):  # names defined in ``base`` itself
                    deps.add(base)
        graph[name] = {d for d in deps if d in files and d != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (as a path a -> ... -> a), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                return stack[stack.index(dep):] + [dep]
            if dep not in state and (cycle := visit(dep)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def study_layer(name: str) -> int:
    """The layer of a study module (the package itself counts as layer 0)."""
    parts = name.split(".")
    return STUDY_LAYERS[parts[2]] if len(parts) > 2 else 0


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that goes against a rule of ARCHITECTURE.md."""
    bad = []

    def under(name: str, *packages: str) -> bool:
        return any(name == p or name.startswith(p + ".") for p in packages)

    for mod, deps in graph.items():
        for dep in deps:
            edge = f"{mod} imports {dep}"
            if under(mod, *PLUGIN_PACKAGES) and under(dep, "mi_local.study", "mi_local.stability",
                                                     *CLI_MODULES):
                bad.append(f"{edge}: plugins never import the study, stability or a CLI")
            if under(dep, *CLI_MODULES) and not under(mod, *CLI_MODULES) and \
                    dep.rpartition(".")[0] != mod:  # a package may re-export its own CLI
                bad.append(f"{edge}: only command lines import command lines")
            if under(mod, "mi_local.stability") and under(dep, "mi_local.study") and \
                    study_layer(dep) > 0:
                bad.append(f"{edge}: the stability package uses only the study's base layer")
            if under(mod, "mi_local.study") and under(dep, "mi_local.study"):
                lm, ld = study_layer(mod), study_layer(dep)
                if ld > lm or (ld == lm and lm > 0):
                    bad.append(f"{edge}: study layers import downwards only")
            core = mod.count(".") == 1 and not under(mod, *PLUGIN_PACKAGES, *CLI_MODULES,
                                                      "mi_local.study", "mi_local.stability")
            if core and under(dep, "mi_local.study", "mi_local.stability", *PLUGIN_PACKAGES):
                bad.append(f"{edge}: the core modules import no plugin, study or stability")
    return sorted(bad)


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(REPO / "mi_local")


def test_no_import_cycle(graph):
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_layers_import_downwards_only(graph):
    assert set(STUDY_LAYERS) == {m.split(".")[2] for m in graph if m.startswith("mi_local.study.")}
    assert layer_violations(graph) == []


def test_experiments_only_declare():
    """Experiments build specs; running, drawing and writing is the study's job."""
    running = ("mi_local.study.runner", "mi_local.study.figures", "mi_local.study.report")
    bad = []
    for path in sorted((REPO / "experiments").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            bad += [f"{path.name} imports {n}" for n in names if n in running]
    assert bad == []


@pytest.mark.parametrize("folder", ["mi_local", "experiments"])
def test_no_module_over_600_lines(folder):
    long = {str(p.relative_to(REPO)): n for p in (REPO / folder).rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def test_the_checks_can_fail():
    """The checker sees a cycle through a lazy import and a layer broken upwards."""
    graph = {"mi_local.study.runner": {"mi_local.study.report"},
             "mi_local.study.report": {"mi_local.study.runner"},
             "mi_local.bsdfs.phong": {"mi_local.study.scenes"}, "mi_local.study.scenes": set()}
    assert find_cycle(graph) == ["mi_local.study.report", "mi_local.study.runner",
                                 "mi_local.study.report"]
    assert len(layer_violations(graph)) == 2


def test_lazy_imports_are_seen(tmp_path):
    pkg = tmp_path / "mi_local"
    (pkg / "study").mkdir(parents=True)
    for name in ("__init__.py", "study/__init__.py"):
        (pkg / name).write_text("")
    (pkg / "study" / "runner.py").write_text("def f():\n    from mi_local.study import report\n")
    (pkg / "study" / "report.py").write_text("from .runner import f\n")
    graph = import_graph(pkg)
    assert graph["mi_local.study.runner"] == {"mi_local.study.report"}
    assert find_cycle(graph) is not None
