"""Imports only go down the data flow (DESIGN.md; the README's Development section lists the layers).

Every module of the mvcap package is parsed (no import runs), and each ``import mvcap...`` /
``from mvcap... import`` in it, at module level or inside a function, is checked: a module may import its
own package, or a package of a lower layer. A higher layer, or another package of the same layer (a
sideways import), fails with the file, line and both layers.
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
    ("io", "skeletons", "geometry.rotations", "geometry.procrustes"),  # plain data and maths, no mvcap types
    ("calib",),
    ("geometry",),  # triangulation, up axis: over cameras
    ("detect", "body"),
    ("fit", "estimator", "sync", "selfcal"),
    ("export",),
    ("eval", "render", "opensim"),
    ("synth",),  # synthetic data for tests, benchmarks, mvcap synth and training
    ("training", "pipeline"),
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
                out += [(f"mvcap.{a.name}" if (root / a.name).exists() or (root / f"{a.name}.py").exists() else "mvcap", node.lineno) for a in node.names]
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
                bad.append(f"{path.relative_to(root.parent)}:{line}: {module} (layer {layer}, {unit}) imports {target} (layer {t_layer}, {t_unit}): upwards")
            elif t_layer == layer:
                bad.append(f"{path.relative_to(root.parent)}:{line}: {module} imports {target}: sideways within layer {layer} ({unit} -> {t_unit})")
    return bad


def test_imports_only_go_down():
    bad = layer_violations()
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_every_package_is_in_a_layer():
    for path in PACKAGE.rglob("*.py"):
        _unit(_module_name(path, PACKAGE))  # raises for a module no layer names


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

    entries = "mvcap.pipeline, mvcap.fit.stage, mvcap.geometry.up_axis, mvcap.export.from_result, mvcap.eval.report, mvcap.cli.run"
    code = f"import sys, {entries}; print(sorted(m for m in sys.modules if m.startswith('mvcap.estimator')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", f"the run's modules load {out}"
