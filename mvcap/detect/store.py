"""2D detections of one camera, and their file format (OUT/detections/CAM.npz).

The same NPZ layout is mvcap's documented import format for precomputed 2D
(``--keypoints DIR`` with one ``CAM.npz`` per camera):

=============  ===========  ==========================================================
key            shape/dtype  meaning
=============  ===========  ==========================================================
keypoints      (T, K, 3)    f32 u, v pixels in the original (distorted) image; confidence
                            in [0, 1]. Unseen keypoints: confidence 0 (u, v may be NaN).
box            (T, 4)       f32 person box x0, y0, x1, y1 in pixels (NaN if absent)
present        (T,) bool    a person was found in that frame
keypoint_set   str          a name known to :func:`mvcap.skeletons.get_keypoint_set`
times          (T,) f64     frame times, seconds on the common timeline (optional on import)
camera         str          camera name (optional on import; the file stem is used)
person_score   (T,) f32     detector's person/presence score (optional)
=============  ===========  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_savez
from mvcap.io.npz import field_arrays

DETECTIONS_DIR = "detections"


@dataclass(frozen=True, eq=False)
class Detections:
    """One camera's 2D keypoints over T frames.

    keypoints: (T, K, 3) float32; u, v in pixels of the original distorted image, confidence in [0, 1].
    box: (T, 4) float32 x0, y0, x1, y1 pixels (NaN where no person).
    present: (T,) bool. keypoint_set: set name. times: (T,) float64 seconds.
    person_score: (T,) float32 detector score (1 for imported data without one).
    lost_runs: ((start, stop), ...) frame ranges [start, stop) without a person.
    """

    camera: str
    keypoints: np.ndarray
    box: np.ndarray
    present: np.ndarray
    keypoint_set: str
    times: np.ndarray
    person_score: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        kp = np.asarray(self.keypoints, np.float32)
        where = f"detections for camera '{self.camera}'"
        if kp.ndim != 3 or kp.shape[-1] != 3:
            raise MvcapInputError(f"{where}: keypoints has shape {kp.shape} (expected (T, K, 3): u, v, confidence)")
        T = kp.shape[0]
        box = np.asarray(self.box, np.float32)
        if box.shape != (T, 4):
            raise MvcapInputError(f"{where}: box has shape {box.shape} (expected ({T}, 4): x0, y0, x1, y1)")
        present = np.asarray(self.present).astype(bool)
        if present.shape != (T,):
            raise MvcapInputError(f"{where}: present has shape {present.shape} (expected ({T},))")
        times = np.asarray(self.times, np.float64)
        if times.shape != (T,):
            raise MvcapInputError(f"{where}: times has shape {times.shape} (expected ({T},))")
        score = (
            np.asarray(present, np.float32) if self.person_score is None else np.asarray(self.person_score, np.float32)
        )
        if score.shape != (T,):
            raise MvcapInputError(f"{where}: person_score has shape {score.shape} (expected ({T},))")
        set_(self, "keypoints", kp)
        set_(self, "box", box)
        set_(self, "present", present)
        set_(self, "times", times)
        set_(self, "person_score", score)
        set_(self, "keypoint_set", str(self.keypoint_set))

    @property
    def n_frames(self) -> int:
        return self.keypoints.shape[0]

    @property
    def lost_runs(self) -> tuple[tuple[int, int], ...]:
        """Frame ranges [start, stop) where nobody was found."""
        miss = ~self.present
        runs, t, T = [], 0, len(miss)
        while t < T:
            if miss[t]:
                s = t
                while t < T and miss[t]:
                    t += 1
                runs.append((s, t))
            else:
                t += 1
        return tuple(runs)

    def summary(self) -> dict:
        runs = self.lost_runs
        return {
            "camera": self.camera,
            "frames": self.n_frames,
            "present": int(self.present.sum()),
            "lost_runs": [list(r) for r in runs],
            "longest_loss_frames": max((b - a for a, b in runs), default=0),
        }

    def save(self, path: str | Path) -> None:
        atomic_savez(path, **field_arrays(self, "keypoints box present keypoint_set times camera person_score"))

    @classmethod
    def load(cls, path: str | Path, camera: str | None = None, keypoint_set: str | None = None) -> "Detections":
        """Read a CAM.npz (this module's format). ``camera`` defaults to the stored
        name or the file stem; ``keypoint_set`` overrides/provides the set name."""
        from mvcap.skeletons import get_keypoint_set, sets_with_count

        path = Path(path)
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise MvcapInputError(
                f"{path}: not a readable .npz file ({e}); expected mvcap detections (keys keypoints, box, present, keypoint_set)"
            ) from None
        with z:
            keys = set(z.files)
            for key in sorted(keys):  # an object array needs pickle, which is never loaded: say which key holds one
                try:
                    z[key]
                except ValueError as e:
                    raise MvcapInputError(
                        f"{path}: key '{key}' holds an array that cannot be read without pickle ({str(e)[:80]}); expected numeric arrays "
                        "(keypoints (T, K, 3) float, present (T,) bool, times (T,) float) and text for keypoint_set and camera: save it with "
                        "plain numpy arrays (no dtype=object)"
                    ) from None
            if "keypoints" not in keys:
                raise MvcapInputError(
                    f"{path}: no 'keypoints' array (found: {', '.join(sorted(keys)) or 'nothing'}); expected (T, K, 3) u, v, confidence"
                )
            kp = np.asarray(z["keypoints"], np.float32)
            if kp.ndim != 3 or kp.shape[-1] != 3:
                raise MvcapInputError(
                    f"{path}: field 'keypoints' has shape {kp.shape} (expected (T, K, 3): u, v, confidence)"
                )
            T, K = kp.shape[:2]
            name = keypoint_set or (str(z["keypoint_set"]) if "keypoint_set" in keys else None)
            if name is None:
                cands = sets_with_count(K)
                if len(cands) != 1:
                    raise MvcapInputError(
                        f"{path}: no 'keypoint_set' and {K} keypoints fit "
                        + (f"several sets ({', '.join(s.name for s in cands)})" if cands else "no known set")
                        + "; pass --keypoint-set NAME"
                    )
                name = cands[0].name
            kset = get_keypoint_set(name)
            if len(kset) != K:
                raise MvcapInputError(
                    f"{path}: field 'keypoints' has {K} keypoints per frame but keypoint set '{kset.name}' has {len(kset)}"
                )
            conf = kp[..., 2]
            present = np.asarray(z["present"]).astype(bool) if "present" in keys else (np.nan_to_num(conf) > 0).any(1)
            box = np.asarray(z["box"], np.float32) if "box" in keys else boxes_from_keypoints(kp)
            times = np.asarray(z["times"], np.float64) if "times" in keys else np.full(T, np.nan)
            score = np.asarray(z["person_score"], np.float32) if "person_score" in keys else None
            cam = camera or (str(z["camera"]) if "camera" in keys else path.stem)
        return cls(cam, kp, box, present, kset.name, times, score)


def boxes_from_keypoints(keypoints: np.ndarray, min_confidence: float = 0.1) -> np.ndarray:
    """(T, K, 3) -> (T, 4) x0, y0, x1, y1 around the confident keypoints (NaN where none)."""
    kp = np.asarray(keypoints, np.float64)
    ok = (np.nan_to_num(kp[..., 2]) > min_confidence) & np.isfinite(kp[..., :2]).all(-1)
    big = np.where(ok[..., None], kp[..., :2], np.nan)
    out = np.full((kp.shape[0], 4), np.nan, np.float32)
    has = ok.any(1)
    if has.any():
        with np.errstate(all="ignore"):
            out[has, :2] = np.nanmin(big[has], axis=1)
            out[has, 2:] = np.nanmax(big[has], axis=1)
    return out


def save_detections(out_dir: str | Path, detections: dict[str, Detections]) -> list[Path]:
    """Write OUT/detections/CAM.npz for every camera; returns the paths."""
    root = Path(out_dir) / DETECTIONS_DIR
    paths = []
    for name, det in detections.items():
        p = root / f"{name}.npz"
        det.save(p)
        paths.append(p)
    return paths


def load_detections(out_dir: str | Path, camera_names: list[str] | None = None) -> dict[str, Detections]:
    """Read OUT/detections/*.npz (only ``camera_names``, in that order, when given)."""
    root = Path(out_dir) / DETECTIONS_DIR
    if camera_names is None:
        files = sorted(root.glob("*.npz"))
        if not files:
            raise MvcapInputError(f"{root}: no detections (*.npz) found; run 'mvcap detect' first")
        return {d.camera: d for d in (Detections.load(p, camera=p.stem) for p in files)}
    out = {}
    for n in camera_names:
        p = root / f"{n}.npz"
        if not p.exists():
            raise MvcapInputError(f"{p}: missing detections for camera '{n}'; run 'mvcap detect' first")
        out[n] = Detections.load(p, camera=n)
    return out
