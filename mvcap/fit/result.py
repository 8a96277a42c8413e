"""The fit's result: one subject's SMPL motion and the numbers behind it (the content of smpl.npz).

``SmplResult`` and the table of its fields (DESIGN.md, "smpl.npz keys") live here, beside the fit that
makes them; :mod:`mvcap.export.smpl_npz` is only the file codec (save / load). Frames: T on the output
timeline (``frame_times``, seconds); V cameras; K keypoints of ``keypoint_set``. Positions are metres in
the calibration's world frame, whose up axis ``up_axis`` records ("+z", "-y", ... or "unknown").
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.geometry.up_axis import UP_AXES

GENDERS = ("neutral", "male", "female")

# key -> (expected shape with symbolic sizes, meaning); symbols: T frames, K keypoints, V views, B betas
ARRAY_KEYS: dict[str, tuple[tuple, str]] = {
    "poses": (("T", 72), "axis-angle radians, global orientation first (AMASS layout)"),
    "trans": (("T", 3), "root translation, metres, world frame"),
    "betas": (("B",), "shape coefficients, one per subject"),
    "joints": (("T", 24, 3), "SMPL joints, metres, world frame"),
    "model_keypoints": (("T", "K", 3), "the fitted body's keypoints, metres"),
    "keypoints3d": (("T", "K", 4), "triangulated keypoints xyz metres + quality"),
    "keypoint_names": (("K",), "keypoint names"),
    "camera_names": (("V",), "camera names"),
    "frame_times": (("T",), "seconds on the common timeline"),
    "valid": (("T",), "bool: a person was found and fitted"),
    "reproj_error_px": (("T", "V"), "median reprojection error per view, pixels, NaN where unseen"),
}
DERIVED_KEYS: dict[str, tuple[tuple, str]] = {
    "global_orient": (("T", 3), "poses[:, :3]"),
    "body_pose": (("T", 69), "poses[:, 3:]"),
    "transl": (("T", 3), "trans"),
}
# the keypoint calibration (mvcap.fit.keypoint_calibration); absent in files written before it
CALIBRATION_KEYS: dict[str, tuple[tuple, str]] = {
    "keypoint_offsets": (("K", 3), "per-keypoint offset, metres, in the frame of its bone"),
    "keypoint_bones": (("K",), "SMPL joint each keypoint rides on"),
    "segment_scales": (("S",), "length scale per segment, on top of betas"),
    "segment_names": (("S",), "segment names"),
}
# written by every save, derived from keypoints3d and valid (mvcap.fit.evidence, issue 32); not needed to read a file
EVIDENCE_KEYS: dict[str, tuple[tuple, str]] = {
    "joint_evidence": (
        ("T", 24),
        "float32 per SMPL joint: mean triangulation quality of its keypoints, NaN where unseen or not fitted",
    ),
}
STRING_KEYS = ("gender", "keypoint_set", "body_model", "body_model_sha256", "units", "up_axis")
FLOAT_KEYS = ("mocap_framerate",)
SMPL_NPZ_KEYS: tuple[str, ...] = tuple(ARRAY_KEYS) + tuple(DERIVED_KEYS) + STRING_KEYS + FLOAT_KEYS


@dataclass(frozen=True, eq=False)
class SmplResult:
    """One subject's fitted SMPL motion and the numbers behind it (the content of smpl.npz).

    poses: (T, 72) float64 axis-angle radians; poses[:, :3] is the global
        orientation (about the pelvis joint), poses[:, 3:] the 23 body joints
        relative to their parents (SMPL / AMASS layout).
    trans: (T, 3) float64 metres, world frame; SMPL's root translation (added
        after rotating about the pelvis, as smplx's ``transl``).
    betas: (B,) float64 shape coefficients (B = 10 for mvcap's estimator).
    joints: (T, 24, 3) float64 SMPL joints, metres, world frame.
    model_keypoints: (T, K, 3) float64 the fitted body's keypoints in ``keypoint_set``.
    keypoints3d: (T, K, 4) float64 triangulated xyz (metres) + quality.
    keypoint_set: name of the detector's set; keypoint_names: (K,) str.
    camera_names: (V,) str. frame_times: (T,) float64 seconds. valid: (T,) bool.
    reproj_error_px: (T, V) float64 pixels, NaN where a view did not see the person.
    mocap_framerate: frames per second of the output timeline.
    gender: "neutral" | "male" | "female". body_model, body_model_sha256: which
    model file produced the mesh. units: "m". up_axis: the world's up axis.
    keypoint_offsets (K, 3) float64 metres, keypoint_bones (K,) str, segment_scales (S,) float64,
    segment_names (S,) str: the subject's keypoint calibration, already applied to ``model_keypoints``
    (None in files written without one).

    smpl.npz also holds ``joint_evidence`` (T, 24) float32 (:data:`EVIDENCE_KEYS`, :meth:`joint_evidence`), derived
    from ``keypoints3d`` and ``valid`` on every save and not read back.

    Arrays are stored as read-only float64/bool/str copies. ``global_orient``,
    ``body_pose`` and ``transl`` are the smplx-named views of ``poses``/``trans``.
    """

    poses: np.ndarray
    trans: np.ndarray
    betas: np.ndarray
    joints: np.ndarray
    model_keypoints: np.ndarray
    keypoints3d: np.ndarray
    keypoint_set: str
    keypoint_names: np.ndarray
    camera_names: np.ndarray
    frame_times: np.ndarray
    valid: np.ndarray
    reproj_error_px: np.ndarray
    mocap_framerate: float
    body_model: str
    body_model_sha256: str
    gender: str = "neutral"
    units: str = "m"
    up_axis: str = "unknown"
    keypoint_offsets: np.ndarray | None = None
    keypoint_bones: np.ndarray | None = None
    segment_scales: np.ndarray | None = None
    segment_names: np.ndarray | None = None

    def __post_init__(self) -> None:
        clean = validate_fields({f.name: getattr(self, f.name) for f in fields(self)}, "SmplResult")
        for k, v in clean.items():
            object.__setattr__(self, k, v)

    @property
    def n_frames(self) -> int:
        return int(self.poses.shape[0])

    @property
    def global_orient(self) -> np.ndarray:
        """(T, 3) axis-angle of the root (pelvis) joint, world frame."""
        return self.poses[:, :3]

    @property
    def body_pose(self) -> np.ndarray:
        """(T, 69) axis-angle of joints 1..23 relative to their parents."""
        return self.poses[:, 3:]

    @property
    def transl(self) -> np.ndarray:
        """(T, 3) metres: the same as ``trans`` (smplx's name)."""
        return self.trans

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every smpl.npz key -> a plain numpy array (no Python objects)."""
        out: dict[str, np.ndarray] = {}
        for k in ARRAY_KEYS:
            out[k] = np.asarray(getattr(self, k))
        for k in DERIVED_KEYS:
            out[k] = np.ascontiguousarray(getattr(self, k))
        for k in STRING_KEYS:
            out[k] = np.array(getattr(self, k), dtype=np.str_)
        out["mocap_framerate"] = np.array(self.mocap_framerate, dtype=np.float64)
        for k in CALIBRATION_KEYS:
            if getattr(self, k) is not None:
                out[k] = np.asarray(getattr(self, k))
        out["joint_evidence"] = self.joint_evidence()
        return out

    def joint_evidence(self) -> np.ndarray:
        """(T, 24) float32 per SMPL joint: the mean triangulation quality of the keypoints that mark it, NaN where
        they were all unseen or the frame not fitted (:func:`mvcap.fit.evidence.joint_evidence`)."""
        from mvcap.fit.evidence import joint_evidence

        return joint_evidence(self.keypoints3d, self.valid, self.keypoint_names)


# fields stored as strings: names of keypoints, cameras, bones and segments
_NAME_KEYS = ("keypoint_names", "camera_names", "keypoint_bones", "segment_names")


def validate_fields(values: dict, where: str) -> dict:
    """Check and normalise every field; ``where`` (file name or 'SmplResult') starts each message.

    values: field name -> value, as :class:`SmplResult` holds them (arrays of ARRAY_KEYS and CALIBRATION_KEYS,
    strings of STRING_KEYS, ``mocap_framerate``). Returns a copy with every array read-only (str for names,
    bool for ``valid``, float64 otherwise) and ``mocap_framerate`` a float; raises MvcapInputError at the first
    fault, checking in this order: the arrays, the calibration, finite values and times, strings, frame rate.
    """
    out = dict(values)
    sizes: dict[str, tuple[int, str]] = {}  # symbol -> (size, key that fixed it)
    for key, (expected, meaning) in ARRAY_KEYS.items():
        if key not in values:
            raise MvcapInputError(f"{where}: missing key '{key}' ({meaning})")
        out[key] = _clean_array(values[key], f"{where}: key '{key}' ({meaning})", key, expected, sizes)
    for key in _present_calibration_keys(values, where):
        expected, meaning = CALIBRATION_KEYS[key]
        out[key] = _clean_array(values[key], f"{where}: key '{key}' ({meaning})", key, expected, sizes)
    _check_motion_values(out, where)
    _check_string_fields(out, where)
    out["mocap_framerate"] = _clean_framerate(out.get("mocap_framerate"), where)
    return out


def _clean_array(value, label: str, key: str, expected: tuple, sizes: dict[str, tuple[int, str]]) -> np.ndarray:
    """One array field checked and normalised: a read-only copy, str for _NAME_KEYS, bool for ``valid``, float64
    otherwise.

    label: "<where>: key '<key>' (<meaning>)", the start of each message; expected: the shape with ints and
    symbolic sizes ("T" frames, "K" keypoints, ...); sizes: symbol -> (size, key that fixed it), shared by the
    fields of one file and filled here, so that every field agrees on T, K, V, B and S.
    """
    arr = np.asarray(value)
    if key in _NAME_KEYS:
        if arr.size and arr.dtype.kind not in "US":
            raise MvcapInputError(f"{label}: expected strings, got dtype {arr.dtype}")
        arr = arr.astype(np.str_)
    elif key == "valid":
        if arr.dtype.kind not in "biu":
            raise MvcapInputError(f"{label}: expected booleans, got dtype {arr.dtype}")
        arr = arr.astype(bool)
    else:
        if arr.dtype.kind not in "fiu":
            raise MvcapInputError(f"{label}: expected numbers, got dtype {arr.dtype}")
        arr = arr.astype(np.float64)
    _check_field_shape(arr.shape, label, key, expected, sizes)
    arr = np.array(arr, copy=True)
    arr.setflags(write=False)
    return arr


def _check_field_shape(shape: tuple, label: str, key: str, expected: tuple, sizes: dict[str, tuple[int, str]]) -> None:
    """Check an array's shape against ``expected`` (ints, or symbols whose size ``sizes`` fixes).

    label: the start of each message; key: the field, recorded in ``sizes`` beside each symbol it fixes first.
    """
    if len(shape) != len(expected):
        raise MvcapInputError(
            f"{label}: expected {len(expected)} dimensions {pretty_shape(expected)}, got shape {shape}"
        )
    for e, s in zip(expected, shape):
        if isinstance(e, int):
            if e != s:
                raise MvcapInputError(f"{label}: expected shape {pretty_shape(expected)}, got {shape}")
        elif e in sizes and sizes[e][0] != s:
            size, source = sizes[e]
            raise MvcapInputError(
                f"{label}: expected shape {pretty_shape(expected)} with {e} = {size} (from '{source}'), got {shape}"
            )
        else:
            sizes.setdefault(e, (s, key))


def _present_calibration_keys(values: dict, where: str) -> list[str]:
    """The CALIBRATION_KEYS that ``values`` holds (not None): all of them or none, else MvcapInputError."""
    present = [k for k in CALIBRATION_KEYS if values.get(k) is not None]
    if present and len(present) != len(CALIBRATION_KEYS):
        missing = sorted(set(CALIBRATION_KEYS) - set(present))
        raise MvcapInputError(
            f"{where}: has {', '.join(present)} but not {', '.join(missing)}; the keypoint calibration needs all four"
        )
    return present


def _check_motion_values(out: dict, where: str) -> None:
    """Check the cleaned motion arrays: finite poses (T, 72) radians, trans (T, 3) metres, betas (B,) and
    frame_times (T,) seconds, the times strictly increasing."""
    for key in ("poses", "trans", "betas", "frame_times"):
        if not np.all(np.isfinite(out[key])):
            raise MvcapInputError(
                f"{where}: key '{key}' ({ARRAY_KEYS[key][1]}): contains NaN or inf; expected finite values"
            )
    if out["poses"].shape[0] > 1 and np.any(np.diff(out["frame_times"]) <= 0):
        raise MvcapInputError(f"{where}: key 'frame_times': expected strictly increasing seconds")


def _check_string_fields(out: dict, where: str) -> None:
    """Check STRING_KEYS: each a str; gender in GENDERS, units "m" (metres), up_axis in UP_AXES."""
    for key in STRING_KEYS:
        if not isinstance(out.get(key), str):
            raise MvcapInputError(f"{where}: key '{key}': expected a string, got {type(out.get(key)).__name__}")
    if out["gender"] not in GENDERS:
        raise MvcapInputError(f"{where}: key 'gender': expected one of {', '.join(GENDERS)}, got '{out['gender']}'")
    if out["units"] != "m":
        raise MvcapInputError(f"{where}: key 'units': expected 'm' (metres), got '{out['units']}'")
    if out["up_axis"] not in UP_AXES:
        raise MvcapInputError(f"{where}: key 'up_axis': expected one of {', '.join(UP_AXES)}, got '{out['up_axis']}'")


def _clean_framerate(fps, where: str) -> float:
    """``mocap_framerate`` as a float, frames per second, finite and > 0 (else MvcapInputError)."""
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise MvcapInputError(
            f"{where}: key 'mocap_framerate': expected a number of frames per second, got {fps!r}"
        ) from None
    if not np.isfinite(fps) or fps <= 0:
        raise MvcapInputError(f"{where}: key 'mocap_framerate': expected frames per second > 0, got {fps}")
    return fps


def pretty_shape(expected: tuple) -> str:
    return "(" + ", ".join(str(e) for e in expected) + (",)" if len(expected) == 1 else ")")
