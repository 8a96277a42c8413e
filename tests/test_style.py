"""The linter and the formatter configured in pyproject.toml (``[tool.ruff]``: pyflakes and pycodestyle's errors;
``[tool.ruff.format]``) pass on the tree.

ruff comes with the test extras (``pip install -e '.[test]'``); run ``ruff check --fix`` to mend what it can, and
``ruff format mvcap tests bench scripts`` to format.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing():
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--no-cache", "mvcap", "tests", "bench", "scripts"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert "No module named ruff" not in proc.stderr, (
        "ruff is missing: install the test extras (pip install -e '.[test]')"
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_the_tree_is_formatted():
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--check", "--no-cache", "mvcap", "tests", "bench", "scripts"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert "No module named ruff" not in proc.stderr, (
        "ruff is missing: install the test extras (pip install -e '.[test]')"
    )
    assert proc.returncode == 0, (
        "run `ruff format mvcap tests bench scripts`:\n" + proc.stdout[-4000:] + proc.stderr[-2000:]
    )
