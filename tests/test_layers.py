"""Imports only go down the data flow (DESIGN.md; the README's Development section lists the layers).

Every module of the mvcap package is parsed (no import runs), and each ``import mvcap...`` /
``from mvcap... import`` in it, at module level or inside a function, is checked: a module may import its
own package, or a package of a lower layer. A higher layer, or another package of the same layer (a
sideways import), fails with the file, line and both layers. The modules' import graph, function-level imports
included, has no cycle either (within a package too): a cycle fails naming its modules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import mvcap

PACKAGE = Path(mvcap.__file__).parent

#: bottom first; a unit is a package (or module) under mvcap; the longest unit that prefixes a module wins
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("__init__",),  # mvcap/__init__.py: the version and MvcapInputError
    ("io", "skeletons", "rotations"),  # plain data and maths (the rotation maths and Procrustes), no mvcap types
    ("calib",),
    ("geometry",),  # triangulation, up axis: over cameras
    ("detect", "body"),
    ("fit", "estimator", "sync", "selfcal"),
    ("export",),
    ("eval", "render", "opensim"),
    ("gait",),  # gait analysis: over export (smpl.npz, .mot), body (the feet) and eval (SMPL's angles)
    ("report",),  # quality.json, report.html and the suspect-result checks: over eval, export and fit
    ("synth",),  # synthetic data for tests, benchmarks, mvcap synth and training
    ("run",),  # mvcap run: its settings and the driver that joins the stages
    ("training",),
    ("batch",),  # studies: many pipelines
    ("cli",),
)


def _unit(module: str) -> tuple[int, str]:
    """'mvcap.fit.stage' -> (layer index, unit 'fit')."""
    rest = module.split(".", 1)[1] if "." in module else "__init__"
    best: tuple[int, str] | None = None
    for i, units in enumerate(LAYERS):
        for u in units:
            if (rest == u or rest.startswith(u + ".")) and (best is None or len(u) > len(best[1])):
                best = (i, u)
    if best is None:
        raise AssertionError(f"{module}: in no layer of tests/test_layers.py LAYERS; add its package there")
    return best


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" and len(parts) > 1 else parts)


def _imports(path: Path, root: Path) -> list[tuple[str, int]]:
    """(imported mvcap module, line) for every import in the file, relative ones resolved."""
    module = _module_name(path, root)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "mvcap"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] != "mvcap":
                continue
            if name == "mvcap":  # "from mvcap import x": x may be a subpackage
                out += [
                    (
                        f"mvcap.{a.name}" if (root / a.name).exists() or (root / f"{a.name}.py").exists() else "mvcap",
                        node.lineno,
                    )
                    for a in node.names
                ]
            else:
                out.append((name, node.lineno))
    return out


def layer_violations(root: Path = PACKAGE) -> list[str]:
    bad = []
    for path in sorted(root.rglob("*.py")):
        module = _module_name(path, root)
        layer, unit = _unit(module)
        for target, line in _imports(path, root):
            t_layer, t_unit = _unit(target)
            if t_unit == unit:
                continue
            if t_layer > layer:
                bad.append(
                    f"{path.relative_to(root.parent)}:{line}: {module} (layer {layer}, {unit}) imports {target} (layer {t_layer}, {t_unit}): upwards"
                )
            elif t_layer == layer:
                bad.append(
                    f"{path.relative_to(root.parent)}:{line}: {module} imports {target}: sideways within layer {layer} ({unit} -> {t_unit})"
                )
    return bad


def _module_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """{module: the mvcap modules it imports}, at module level or inside a function; ``from pkg import sub``
    counts as importing the submodule ``pkg.sub`` when ``sub`` is one, else the package ``pkg``."""
    modules = {_module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = ".".join(
                        package.split(".")[: len(package.split(".")) - node.level + 1]
                        + ([node.module] if node.module else [])
                    )
                else:
                    base = node.module or ""
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            else:
                continue
            for name in names:
                while name not in modules and "." in name:  # "import mvcap.a.b" of a name: its module
                    name = name.rsplit(".", 1)[0]
                if name in modules and name != module:
                    targets.add(name)
        graph[module] = targets
    return graph


def import_cycles(root: Path = PACKAGE) -> list[list[str]]:
    """The module import cycles (strongly connected components of two or more modules), each sorted."""
    graph = _module_graph(root)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []
    for start in graph:  # Tarjan's algorithm, iterative (no recursion limit)
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    cycles.append(sorted(comp))
    return cycles


def test_imports_only_go_down():
    bad = layer_violations()
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_every_package_is_in_a_layer():
    for path in PACKAGE.rglob("*.py"):
        _unit(_module_name(path, PACKAGE))  # raises for a module no layer names


def test_no_module_imports_itself_through_others():
    """Within a package too, imports form no cycle: 0 cycles between modules, function-level imports included."""
    cycles = import_cycles()
    assert not cycles, "module import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_check_finds_a_cycle_through_a_function_level_import(tmp_path):
    pkg = tmp_path / "mvcap"
    for sub, text in {
        "__init__.py": "",
        "calib/__init__.py": "from mvcap.calib import camera\n",  # a package importing its submodule: no cycle
        "calib/camera.py": "from mvcap.calib import formats\n",
        "calib/formats.py": "def f():\n    from .camera import Camera\n",  # back to camera, inside a function
        "calib/io.py": "from mvcap.calib.camera import Camera\n",
    }.items():
        (pkg / sub).parent.mkdir(parents=True, exist_ok=True)
        (pkg / sub).write_text(text)
    assert import_cycles(pkg) == [["mvcap.calib.camera", "mvcap.calib.formats"]]


def test_the_check_catches_an_upward_and_a_sideways_import(tmp_path):
    pkg = tmp_path / "mvcap"
    for sub, text in {
        "__init__.py": "",
        "skeletons.py": "from mvcap.fit.result import SmplResult\n",  # bottom importing the fit: upwards
        "fit/__init__.py": "",
        "fit/result.py": "def f():\n    from mvcap.estimator import network\n",  # sideways, inside a function
        "estimator/__init__.py": "",
        "estimator/network.py": "from ..skeletons import KeypointSet\n",  # relative, downwards: fine
    }.items():
        (pkg / sub).parent.mkdir(parents=True, exist_ok=True)
        (pkg / sub).write_text(text)
    bad = layer_violations(pkg)
    assert len(bad) == 2, bad
    assert "mvcap/skeletons.py:1" in bad[1] and "upwards" in bad[1]
    assert "mvcap/fit/result.py:2" in bad[0] and "sideways" in bad[0]


def test_a_run_without_the_estimator_loads_none_of_it():
    """``mvcap run`` without ``--estimator`` imports no estimator module (the up axis is geometry's)."""
    import subprocess
    import sys

    entries = "mvcap.run.pipeline, mvcap.fit.stage, mvcap.geometry.up_axis, mvcap.export.from_result, mvcap.report.html, mvcap.cli.run"
    code = f"import sys, {entries}; print(sorted(m for m in sys.modules if m.startswith('mvcap.estimator')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", f"the run's modules load {out}"
