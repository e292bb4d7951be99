"""The import graph keeps the layers of docs/refdem.md#the-code: every refdem module imports only
modules of its own layer or below, the graph has no cycle, stressgrid never imports refdem, and
refdem uses only stressgrid's public names."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

# the layers of refdem, bottom first (docs/refdem.md, "The code")
LAYERS = [
    ("base", {"config", "errors", "placement", "_numba"}),
    ("contact laws and shapes", {"physics", "physics.hertz_mindlin", "physics.ellipsoid"}),
    ("kernels", {"kernels", "kernels.spheres", "kernels.ellipsoids", "kernels.cell",
                 "kernels.stepping"}),
    ("parallel and parameters", {"parallel", "materials"}),
    ("state and model", {"state", "neighbours", "shapes"}),
    ("observation and files", {"observe", "writers", "checkpoint"}),
    ("simulation", {"simulation", "runner"}),
    ("command line", {"cli", "__main__", "__init__"}),
]
LAYER = {m: k for k, (_, mods) in enumerate(LAYERS) for m in mods}


def _module_name(path: Path, root: Path) -> str:
    name = str(path.relative_to(root)).removesuffix(".py").replace("/", ".")
    return name.removesuffix(".__init__") if name != "__init__" else name


def _imports(path: Path, package: str, root: Path):
    """(module imported, within the package: a dotted name relative to it; or an absolute
    name of another package), for every import statement of a file."""
    mod = _module_name(path, root)
    here = mod.split(".") if path.name == "__init__.py" and mod != "__init__" else \
        mod.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = here[:len(here) - (node.level - 1)]
            if node.module:
                yield ".".join(base + node.module.split(".")), [a.name for a in node.names]
            else:
                for a in node.names:
                    yield ".".join(base + [a.name]), []
        elif isinstance(node, ast.ImportFrom):
            yield "@" + node.module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield "@" + a.name, []


def _graph(package):
    root = SRC / package
    graph = {}
    for f in sorted(root.rglob("*.py")):
        graph[_module_name(f, root)] = list(_imports(f, package, root))
    return graph


def _resolve(name, graph):
    """A relative import's module: ``kernels.spheres`` or, for ``from .kernels import x``
    where x is a module, that module."""
    return name if name in graph else name.rsplit(".", 1)[0]


def test_every_refdem_module_has_a_layer():
    assert set(_graph("refdem")) == set(LAYER), set(_graph("refdem")) ^ set(LAYER)


def test_refdem_imports_only_downward():
    graph = _graph("refdem")
    upward = []
    for mod, imports in graph.items():
        for name, names in imports:
            if name.startswith("@"):
                continue
            targets = [name + "." + n for n in names if name + "." + n in graph] or \
                [_resolve(name, graph)]
            for t in targets:
                if LAYER[t] > LAYER[mod]:
                    upward.append(f"{mod} ({LAYERS[LAYER[mod]][0]}) imports {t} "
                                  f"({LAYERS[LAYER[t]][0]})")
    assert not upward, upward


def test_refdem_import_graph_has_no_cycle():
    graph = _graph("refdem")
    edges = {m: {_resolve(n, graph) for n, _ in imps if not n.startswith("@")} - {m}
             for m, imps in graph.items()}
    state = {}

    def visit(m, path):
        if state.get(m) == "done":
            return
        assert state.get(m) != "open", " -> ".join(path + [m])
        state[m] = "open"
        for t in edges[m]:
            if t in edges:
                visit(t, path + [m])
        state[m] = "done"

    for m in edges:
        visit(m, [])


def test_stressgrid_never_imports_refdem_and_refdem_uses_public_names():
    for mod, imports in _graph("stressgrid").items():
        assert not any(n.startswith("@refdem") for n, _ in imports), mod
    for mod, imports in _graph("refdem").items():
        for name, names in imports:
            if name.startswith("@stressgrid"):
                # the package or a public module of it, and only the names in its __all__
                module = importlib.import_module(name[1:])
                assert not any(p.startswith("_") for p in name[1:].split(".")), (mod, name)
                public = set(getattr(module, "__all__", ()))
                assert set(names) <= public, f"refdem.{mod}: {set(names) - public} " \
                                             f"not in {name[1:]}.__all__"
