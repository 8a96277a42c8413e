"""mvcap's OpenSim model, marker sets and tool setups (taken from Pose2Sim 0.10.49, BSD-3-Clause; see README.md here).

``ASSETS`` is this folder. Per mvcap keypoint set: the marker set (``MARKER_SETS``),
the ScaleTool setup (``SCALING_SETUPS``) and the InverseKinematicsTool setup (``IK_SETUPS``). The anatomical marker
set (OpenCap's "LSTM" markers, :mod:`mvcap.body.anatomical`): ``ANATOMICAL_MARKER_SET``, ``ANATOMICAL_SCALING_SETUP``
and ``ANATOMICAL_IK_SETUP``.
"""

from __future__ import annotations

from pathlib import Path

ASSETS = Path(__file__).resolve().parent
MODEL = "Model_Pose2Sim_simple.osim"
_FILES = {  # mvcap keypoint set -> Pose2Sim's name for it
    "blazepose33": ("BlazePose", "Blazepose"),
    "body25": ("Body25", "Body25"),
    "body25b": ("Body25b", "Body25b"),
    "halpe26": ("Halpe26", "Halpe26"),
    "coco17": ("Coco17", "Coco17"),
    "openpose_coco18": ("Coco17", "Coco17"),
}
MARKER_SETS = {k: f"Markers_{m}.xml" for k, (m, _) in _FILES.items() if k != "openpose_coco18"}
SCALING_SETUPS = {k: f"Scaling_Setup_Pose2Sim_{s}.xml" for k, (_, s) in _FILES.items()}
IK_SETUPS = {k: f"IK_Setup_Pose2Sim_{s}.xml" for k, (_, s) in _FILES.items()}
ANATOMICAL_MARKER_SET = "Markers_LSTM.xml"
ANATOMICAL_SCALING_SETUP = "Scaling_Setup_Pose2Sim_LSTM.xml"
ANATOMICAL_IK_SETUP = "IK_Setup_Pose2Sim_withoutHands_LSTM.xml"  # the hands' markers are not on the fitted body


def marker_set_file(keypoint_set: str) -> str:
    return f"Markers_{_FILES[keypoint_set][0]}.xml"
