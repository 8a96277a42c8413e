"""Python 3.10 (allowed by requires-python) has no ``tomllib``: TOML calibrations are read with ``tomli`` there."""

from __future__ import annotations

import subprocess
import sys

import pytest

from calib_fixtures import EXAMPLE_FILES, REPO

_SCRIPT = """
import sys
sys.modules["tomllib"] = None  # as on Python 3.10: 'import tomllib' raises ImportError
from mvcap.calib.io import load_rig
rig = load_rig(sys.argv[1])
assert "tomli" in sys.modules, "read without tomli?"
print(rig.format, ",".join(rig.names), rig["cam01"].center.round(3).tolist())
"""


def test_toml_calibration_reads_without_tomllib_through_tomli():
    pytest.importorskip("tomli")
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(EXAMPLE_FILES["toml"])],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "toml cam01,cam02,cam03,cam04 [3.5, 0.0, 1.8]"


def test_pyproject_installs_tomli_below_python_3_11():
    text = (REPO / "pyproject.toml").read_text()
    assert '"tomli>=2; python_version < \\"3.11\\""' in text
