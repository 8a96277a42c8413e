"""Marker names in the OpenSim / Pose2Sim convention, per keypoint set.

mvcap's keypoint sets use snake_case names (``left_hip``); OpenSim marker sets
(Pose2Sim's ``Markers_*.xml``, and the ones mvcap ships in
``mvcap/opensim/assets``) use ``LHip``. TRC and C3D exports write these names so a
marker set matches the file unchanged.

The rule: ``left_X`` -> ``L`` + CamelCase(X), ``right_X`` -> ``R`` + CamelCase(X),
anything else -> CamelCase, with the exceptions below (the names Pose2Sim's
``skeletons.py`` gives the same points):

============================== ========================= =========================================
mvcap name                     OpenSim / Pose2Sim name   sets
============================== ========================= =========================================
nose                           Nose                      all
left_eye / right_eye           LEye / REye               all with eyes
left_ear / right_ear           LEar / REar
left_eye_inner, ..._outer      LEyeInner, LEyeOuter      blazepose33
mouth_left / mouth_right       LMouth / RMouth           blazepose33
left_shoulder ... right_wrist  LShoulder ... RWrist      all
left_pinky/index/thumb         LPinky / LIndex / LThumb  blazepose33 (R... likewise)
left_hip, left_knee, ...ankle  LHip, LKnee, LAnkle       all
left_heel                      LHeel                     blazepose33, body25(b), halpe26
left_foot_index                LBigToe                   blazepose33 (BlazePose's toe tip)
left_big_toe / left_small_toe  LBigToe / LSmallToe       body25, body25b, halpe26
neck                           Neck                      openpose_coco18, body25, halpe26
mid_hip                        CHip                      body25 (Pose2Sim's BODY_25 root)
mid_hip                        Hip                       halpe26 (Pose2Sim's HALPE_26 root)
upper_neck / head_top          Neck / Head               body25b
head                           Head                      halpe26
============================== ========================= =========================================

Points that no OpenSim marker set uses (BlazePose's eyes' corners, mouth,
ears) keep a name by the same rule; OpenSim's IK and scaling ignore markers
that the model does not define, so they never break a marker set that lacks them.
"""

from __future__ import annotations

from mvcap.errors import MvcapInputError

# (keypoint set or "*", mvcap name) -> OpenSim name; per-set entries win
_EXCEPTIONS: dict[tuple[str, str], str] = {
    ("*", "mouth_left"): "LMouth",
    ("*", "mouth_right"): "RMouth",
    ("blazepose33", "left_foot_index"): "LBigToe",
    ("blazepose33", "right_foot_index"): "RBigToe",
    ("body25", "mid_hip"): "CHip",
    ("halpe26", "mid_hip"): "Hip",
    ("body25b", "upper_neck"): "Neck",
    ("body25b", "head_top"): "Head",
}


def opensim_marker_name(name: str, keypoint_set: str = "") -> str:
    """One mvcap keypoint name -> its OpenSim marker name (see the module table)."""
    name = str(name)
    for key in ((keypoint_set, name), ("*", name)):
        if key in _EXCEPTIONS:
            return _EXCEPTIONS[key]
    parts = [p for p in name.split("_") if p]
    if not parts:
        raise MvcapInputError(f"keypoint name '{name}': expected a snake_case name such as 'left_hip'")
    prefix = ""
    if parts[0] in ("left", "right") and len(parts) > 1:
        prefix, parts = parts[0][0].upper(), parts[1:]
    return prefix + "".join(p[:1].upper() + p[1:] for p in parts)


def opensim_marker_names(names, keypoint_set: str = "") -> list[str]:
    """(K,) mvcap keypoint names -> (K,) OpenSim marker names; raises if two keypoints would share a name."""
    out = [opensim_marker_name(n, keypoint_set) for n in names]
    if len(set(out)) != len(out):
        dup = sorted({o for o in out if out.count(o) > 1})
        raise MvcapInputError(f"keypoint set '{keypoint_set}': OpenSim names {', '.join(dup)} would be used twice")
    return out
