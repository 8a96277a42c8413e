"""The true joint angles of a synthetic capture in OpenSim's coordinates (issue 28).

``mvcap synth`` knows the true body (``gt_smpl.npz``). Its anatomical markers go through exactly the scaling,
marker placement and IK that ``mvcap opensim`` runs on a fitted body (:func:`mvcap.opensim.workflow.run_opensim`
with its default settings), so a run's ``opensim/joint_angles.mot`` and the truth differ only by what the fit got
wrong. Written into the capture folder:

* ``gt_opensim/``: that ``mvcap opensim`` output of the truth: ``markers.trc`` the true anatomical markers,
  ``model_scaled.osim`` the true model, ``joint_angles.mot`` the true angles (degrees);
* ``gt_joint_angles.mot``: a copy of those angles beside ``gt_smpl.npz``, which ``mvcap eval RUN GT`` compares
  with ``RUN/opensim/joint_angles.mot``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Callable

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_text
from mvcap.opensim import GT_ANGLES
from mvcap.opensim.workflow import OpensimSettings, import_opensim, run_opensim

GT_OPENSIM = "gt_opensim"


def opensim_missing() -> str | None:
    """Why the true angles cannot be written here (OpenSim is not installed), or None."""
    try:
        import_opensim()
    except MvcapInputError as exc:  # the install hint
        return str(exc)
    return None


def truth_settings(fps: float) -> OpensimSettings:
    """``mvcap opensim``'s default settings, but without the marker filter where its cutoff is not below half the
    capture's frame rate ``fps`` (a run of such a capture needs ``--marker-filter none`` too, the same setting)."""
    settings = OpensimSettings()
    if settings.cutoff_hz < fps / 2:
        return settings
    return replace(settings, marker_filter="none")


def write_true_angles(out: Path, body_model: str | Path | None = None, log: Callable[[str], None] = print) -> dict:
    """``out``/gt_opensim/ and ``out``/gt_joint_angles.mot from ``out``/gt_smpl.npz (posed by ``body_model``, the one
    the capture was made with), with :func:`truth_settings`. Returns ``{"gt_angles": path, "gt_opensim": folder,
    "frames": rows, "marker_filter": the filter used}``."""
    from mvcap.export.smpl_npz import load_smpl_npz  # torch only once the capture is written

    settings = truth_settings(load_smpl_npz(out / "gt_smpl.npz").mocap_framerate)
    if settings.marker_filter == "none":
        log(
            f"note: the true angles are computed without the {OpensimSettings().cutoff_hz:g} Hz marker filter (at or "
            "above half the capture's frame rate); compare them with a run's 'mvcap opensim RUN --marker-filter none'"
        )
    summary = run_opensim(out / "gt_smpl.npz", settings, out_dir=out / GT_OPENSIM, log=log, body_model=body_model)
    mot = Path(summary["folder"]) / summary["files"]["mot"]
    atomic_write_text(out / GT_ANGLES, mot.read_text(encoding="utf-8"))
    return {
        "gt_angles": str(out / GT_ANGLES),
        "gt_opensim": str(out / GT_OPENSIM),
        "frames": summary["frames"],
        "marker_filter": settings.marker_filter,
    }
