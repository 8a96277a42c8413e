"""Sanity checks of a loaded calibration, shared by every command that uses one.

A calibration can load cleanly and still be wrong in a way that ruins a whole
run without any error: translations in millimetres in a file that says metres,
a rig a thousand times too small, focal lengths that cannot belong to the
image size, or rotations given camera->world so that the cameras look away
from each other. :func:`calibration_problems` finds those; :func:`check_rig`
refuses the rig (MvcapInputError) with one paragraph that names the file, the
cameras and the override (``--units`` for the length unit, else
``--no-calib-checks`` to use the file as it is).

Thresholds (a body-capture rig, metres):

* the largest distance between camera centres above 30 m: wrong units
  (a 7 m rig read in mm as metres is 7000 m across);
* with two or more cameras, the largest distance below 5 cm: wrong units the
  other way (a 5 m rig read in m as mm is 5 mm across);
* fx or fy outside 0.1-20 times the larger image side (a 1920-wide image:
  192 to 38,400 px; real lenses from fisheye to long telephoto sit within);
* the point nearest every camera's optical axis lies behind most cameras:
  they look away from each other (OpenGL camera axes, or camera->world extrinsics);
  cameras that all look (nearly) the same way, a stereo pair, are not checked.

A file of intrinsics only (``Rig.has_extrinsics`` false: rig.yaml's
``intrinsics_only: true``, as ``mvcap calib intrinsics`` writes, or every camera
at R = I, t = 0) gets the focal-length check only. Where a command uses its
extrinsics (``extrinsics=True``: ``run``, ``sync``, ``detect``, ``convert``) it is
refused with what to do instead; as ``--intrinsics`` of ``calib extrinsics`` and
``calib from-person`` (``extrinsics=False``, R and t ignored) it is what they expect.
"""

from __future__ import annotations

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.errors import MvcapInputError

MAX_SPREAD_M = 30.0
MIN_SPREAD_M = 0.05
FOCAL_RANGE = (0.1, 20.0)
OVERRIDE = "--no-calib-checks"


def _unit_guess(spread_m: float, too_big: bool) -> str:
    if too_big:
        return "mm" if spread_m > 300 else "cm"
    return "m (the file probably says mm or cm)"


def calibration_problems(rig: Rig, extrinsics: bool = True) -> list[str]:
    """Human-readable reasons why ``rig`` cannot be a body-capture calibration (empty: plausible).

    extrinsics: whether the caller uses the cameras' R and t. False (the ``--intrinsics`` of
    ``calib extrinsics``/``from-person``) checks the focal lengths only."""
    with np.errstate(all="ignore"):  # absurd values overflow; they are reported, not warned about
        return _problems(rig, extrinsics)


def intrinsics_only_problem(rig: Rig) -> str:
    """Why a file of intrinsics only cannot serve as a rig's calibration, and what to do instead."""
    how = "it says intrinsics_only: true" if rig.intrinsics_only else "every camera is at R = I, t = 0"
    return (
        f"it holds intrinsics only ({how}, as 'mvcap calib intrinsics' writes), so the cameras have no positions yet; "
        f"make the extrinsics first with 'mvcap calib extrinsics VIDEOS... --board SPEC --intrinsics {str(rig.source)[:60]} -o rig.yaml' "
        "(or 'mvcap calib from-person'), then use that rig.yaml (--units cannot help here)"
    )


def _problems(rig: Rig, extrinsics: bool) -> list[str]:
    out: list[str] = []
    for cam in rig:
        w, h = cam.size
        side = max(w, h)
        lo, hi = FOCAL_RANGE[0] * side, FOCAL_RANGE[1] * side
        fx, fy = float(cam.K[0, 0]), float(cam.K[1, 1])
        if not (lo <= fx <= hi and lo <= fy <= hi):
            out.append(
                f"camera '{cam.name}': focal length fx = {fx:.4g}, fy = {fy:.4g} px cannot belong to its {w}x{h} image "
                f"(expected {lo:.0f} to {hi:.0f} px); is the image size or K in another unit (mm, normalised)?"
            )
    if not extrinsics:
        return out
    if not rig.has_extrinsics:
        if len(rig) >= 2:
            out.append(intrinsics_only_problem(rig))
        return out
    if len(rig) >= 2:
        d = rig.distances()
        iu = np.triu_indices(len(rig), 1)
        spread = float(d[iu].max())
        if spread > MAX_SPREAD_M:
            i, j = (int(k[np.argmax(d[iu])]) for k in iu)
            out.append(
                f"camera centres are up to {spread:.1f} m apart ('{rig[i].name}' to '{rig[j].name}'), more than the "
                f"{MAX_SPREAD_M:.0f} m of any capture room: the translations are probably in {_unit_guess(spread, True)}; "
                f"pass --units {_unit_guess(spread, True)} (or set 'units' in the file)"
            )
        elif spread < MIN_SPREAD_M:
            out.append(
                f"camera centres are at most {spread * 1000:.1f} mm apart, too close for a multi-camera body capture "
                f"(expected at least {MIN_SPREAD_M * 100:.0f} cm): the translations are probably in metres but were read "
                "as millimetres or centimetres; pass --units m (or fix 'units' in the file)"
            )
        if MIN_SPREAD_M <= spread <= MAX_SPREAD_M:  # with wrong units the directions mean nothing
            behind = _looking_away(rig)
            if behind:
                out.append(
                    f"cameras {', '.join(repr(n) for n in behind)} look away from the point the rig looks at: "
                    f"it lies behind them, so they see each other's backs; the rotations may use OpenGL's camera axes "
                    "(looking down -z, y up; mvcap's are OpenCV's: +z forward, y down) or be camera->world instead of world->camera"
                )
    return out


def _looking_away(rig: Rig) -> list[str]:
    """Names of the cameras behind which the rig's common target lies, when that is most of them.

    The target is the least-squares point nearest every optical axis, pulled
    lightly toward the camera centres' mean so that parallel axes stay defined.
    """
    centres = np.stack([c.center for c in rig]).astype(np.float64)
    dirs = np.stack([c.view_direction for c in rig])
    if np.linalg.norm(dirs.mean(0)) > 0.9:
        return []  # (nearly) parallel axes, one way: a stereo pair or a row of cameras; the target is far ahead
    mean = centres.mean(0)
    scale = max(float(np.linalg.norm(centres - mean, axis=1).max()), 1e-9)
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for c, v in zip(centres, dirs):
        P = np.eye(3) - np.outer(v, v)
        A += P
        b += P @ c
    reg = 1e-3
    X = np.linalg.solve(A + reg * np.eye(3), b + reg * mean)
    depth = np.einsum("vk,vk->v", X - centres, dirs)
    behind = [c.name for c, z in zip(rig, depth) if z <= 0.01 * scale]
    in_front = len(rig) - len(behind)
    return behind if in_front < 2 or len(behind) > len(rig) / 2 else []


def check_rig(rig: Rig, enabled: bool = True, extrinsics: bool = True) -> None:
    """Raise MvcapInputError naming every problem of :func:`calibration_problems` (unless not ``enabled``).

    extrinsics: as for :func:`calibration_problems`."""
    if not enabled:
        return
    if extrinsics and len(rig) >= 2 and not rig.has_extrinsics:
        raise MvcapInputError(f"{rig.source}: refused as a rig's calibration: " + intrinsics_only_problem(rig))
    problems = calibration_problems(rig, extrinsics)
    if problems:
        raise MvcapInputError(
            f"{rig.source}: refused, the calibration is implausible: "
            + "; ".join(problems)
            + f". If the file is right after all, pass {OVERRIDE} to use it as it is"
        )
