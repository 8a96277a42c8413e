"""``requires-python = ">=3.10"`` is kept true: every module compiles under the oldest Python it allows.

Python 3.10 (``python3.10`` on the PATH, or pyenv's) compiles the whole package (syntax of 3.11+, such as ``except*``, fails
there); the standard-library modules new in 3.11 are imported only behind a fallback. Skips, saying why, when
no ``python3.10`` is installed.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "mvcap"
#: standard-library modules that Python 3.10 does not have
NEW_IN_311 = {"tomllib", "wsgiref.types"}


def test_requires_python_is_the_floor_the_classifiers_name():
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["requires-python"] == ">=3.10"
    assert "Programming Language :: Python :: 3.10" in project["classifiers"]


def _python_3_10() -> str | None:
    """A working Python 3.10 interpreter: ``python3.10`` on the PATH, else pyenv's; None when there is none."""
    candidates = [
        shutil.which("python3.10"),
        *map(str, sorted(Path.home().glob(".pyenv/versions/3.10*/bin/python3.10"))),
    ]
    for exe in filter(None, candidates):
        proc = subprocess.run([exe, "-c", "import sys; print(sys.version_info[:2])"], capture_output=True, text=True)
        if proc.returncode == 0 and proc.stdout.strip() == "(3, 10)":
            return exe
    return None


def test_the_package_compiles_under_python_3_10(tmp_path):
    exe = _python_3_10()
    if exe is None:
        pytest.skip(
            "no working python3.10 (PATH or pyenv): the oldest Python requires-python allows is not installed here"
        )
    files = sorted(str(p) for p in PACKAGE.rglob("*.py"))
    script = (
        "import py_compile, sys\n"
        "bad = []\n"
        "for f in sys.argv[1:]:\n"
        "    try:\n"
        f"        py_compile.compile(f, cfile={str(tmp_path / 'x.pyc')!r}, doraise=True)\n"
        "    except py_compile.PyCompileError as e:\n"
        "        bad.append(str(e))\n"
        "print('\\n'.join(bad))\n"
        "sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([exe, "-c", script, *files], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _unguarded_imports(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, module) of each import of a 3.11-only module that no ``try ... except ImportError`` guards."""
    guarded: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
            h.type is not None
            and ("ImportError" in ast.unparse(h.type) or "ModuleNotFoundError" in ast.unparse(h.type))
            for h in node.handlers
        ):
            guarded.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    found = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            if name in NEW_IN_311 and id(node) not in guarded:
                found.append((node.lineno, name))
    return found


def test_modules_new_in_3_11_are_imported_behind_a_fallback():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for line, name in _unguarded_imports(ast.parse(path.read_text(encoding="utf-8"))):
            offenders.append(f"{path.relative_to(REPO)}:{line}: import {name}")
    assert not offenders, "Python 3.10 has no such module (add a fallback):\n" + "\n".join(offenders)


def test_the_guard_check_finds_an_unguarded_import():
    assert _unguarded_imports(ast.parse("import tomllib\n")) == [(1, "tomllib")]
    assert _unguarded_imports(ast.parse("try:\n    import tomllib\nexcept ImportError:\n    import tomli\n")) == []
