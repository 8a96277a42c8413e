"""``mvcap gait RUN``: a fitted walk in, ``RUN/gait/`` out.

Read: RUN/smpl.npz (the fitted body; the body model run.json records poses it, so the contact points are on the
same mesh the fit made), RUN/opensim/ when it was made from this fit. Written, atomically (a new folder swapped in
for the old one):

* ``events.csv``: ``time_s,frame,side,event`` (heel_strike / toe_off), one row per event, frame order;
* ``parameters.csv``: ``parameter,side,mean,sd,n,unit,trial``, one row per parameter and side (left, right, both)
  over the included cycles, then the symmetry indices; ``trial`` is overground or treadmill on every row; no
  comment lines, so a spreadsheet opens it as it is;
* ``cycles.npz``: every cycle (side, heel-strike frames, included, reason, its parameters), the per-frame contacts
  and the floor, and the angle curves of :func:`mvcap.gait.curves.cycle_curves` with ``percent`` (101,);
* ``summary.json``: the trial (overground / treadmill), the floor, the feet on it in stance
  (:meth:`GaitAnalysis.feet_on_floor`), the angle source, counts and notes (the cycles left out and why).

A trial that is not a walk (fewer than :data:`MIN_STRIKES` heel strikes of a foot, or no complete cycle of straight
walking: every cycle is partial, a turn or over frames without a fit) raises
:class:`NotAWalk` (a :class:`~mvcap.errors.MvcapInputError`: exit 2) and writes nothing: no invented numbers.
"""

from __future__ import annotations

import csv
import io
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.gait.contacts import ContactSettings, Contacts, detect_contacts, events
from mvcap.gait.cycles import TREADMILL_MAX_M_S, Cycle, Kinematics, find_cycles, summarise, trial_rates
from mvcap.gait.floor import Floor, estimate_floor

#: a walk has at least this many heel strikes of each foot (one complete cycle each)
MIN_STRIKES = 2
GAIT_DIR = "gait"


class NotAWalk(MvcapInputError):
    """The trial has no gait cycle to measure."""


@dataclass(frozen=True, eq=False)
class GaitAnalysis:
    """times: (T,) s; floor; contacts; events [(frame, side, kind)]; cycles; rows: parameters.csv's rows; treadmill;
    curves: {name: array} of :func:`mvcap.gait.curves.cycle_curves`; angle_source: "opensim" | "smpl"; notes."""

    times: np.ndarray
    floor: Floor
    contacts: Contacts
    events: list
    cycles: list[Cycle]
    rows: list[dict]
    treadmill: bool
    curves: dict
    angle_source: str
    notes: list[str]

    @property
    def trial(self) -> str:
        return "treadmill" if self.treadmill else "overground"

    def feet_on_floor(self) -> dict:
        """Over the contact points' frames of contact: the median of |height| above the estimated floor (m) and of
        the slide along it relative to the ground (m/s; a still stance foot has 0), and how many point-frames."""
        c = self.contacts
        on = c.points & np.isfinite(c.height_m)
        if not on.any():
            return {"height_median_m": None, "slide_median_m_s": None, "samples": 0}
        return {
            "height_median_m": float(np.median(np.abs(c.height_m[on]))),
            "slide_median_m_s": float(np.median(c.slide_m_s[on])),
            "samples": int(on.sum()),
        }


def up_vector(up_axis: str, joints: np.ndarray) -> np.ndarray:
    """(3,) the world's up from smpl.npz ``up_axis`` ("+z", ...), else the body's head-minus-feet direction."""
    if up_axis != "unknown":
        v = np.zeros(3)
        v["xyz".index(up_axis[1])] = 1.0 if up_axis[0] == "+" else -1.0
        return v
    from mvcap.geometry.up_axis import person_up
    from mvcap.skeletons import SMPL24

    up = person_up(joints, SMPL24)
    if up is None:
        raise MvcapInputError("smpl.npz: up_axis is 'unknown' and the body gives no up direction; give --up")
    return up


def facing(global_orient: np.ndarray) -> np.ndarray:
    """(T, 3) the pelvis's forward (the body model's +z) in the world, from (T, 3) axis-angle orientations."""
    from mvcap.rotations import axis_angle_to_matrix_np

    return axis_angle_to_matrix_np(global_orient)[..., :, 2]


def gait_from_points(
    points: np.ndarray, kin: Kinematics, fps: float, settings: ContactSettings = ContactSettings()
) -> tuple[Floor, Contacts, list, bool, list[Cycle], list[dict]]:
    """Floor, contacts, events, treadmill, cycles and parameters.csv's rows of (T, 4, 3) contact points (NaN where
    not fitted); ``kin`` is completed with the floor's up and the ground velocity. NotAWalk when there is no cycle."""
    floor = estimate_floor(points, kin.up)
    contacts = detect_contacts(points, floor, fps, settings)
    found = events(contacts.feet)
    strikes = {s: sum(1 for _, side, e in found if side == s and e == "heel_strike") for s in ("left", "right")}
    if min(strikes.values()) < MIN_STRIKES:
        raise NotAWalk(
            f"not a walk: {strikes['left']} left and {strikes['right']} right heel strikes found (at least "
            f"{MIN_STRIKES} of each foot are needed for one gait cycle); no gait parameters written"
        )
    kin = Kinematics(
        kin.times, points[:, [0, 2]], kin.pelvis, kin.facing, kin.valid, floor.up, contacts.ground_velocity
    )
    treadmill = kin.pelvis_speed() < TREADMILL_MAX_M_S
    cycles = find_cycles(kin, found, treadmill)
    if not any(c.included for c in cycles):
        why = "; ".join(f"{c.side} {c.start}-{c.end}: {c.reason}" for c in cycles) or "none complete"
        raise NotAWalk(
            f"not a walk to measure: {len(found)} gait events, no cycle of straight walking ({why}); "
            "no gait parameters written"
        )
    rows = summarise(cycles, trial_rates(kin, found, cycles, treadmill))
    return floor, contacts, found, treadmill, cycles, rows


def analyse_result(result, model, run: Path | None = None, smpl_npz: Path | None = None) -> GaitAnalysis:
    """The gait of a :class:`mvcap.fit.result.SmplResult` posed by ``model`` (its body model); ``run`` and
    ``smpl_npz``: the run folder and its smpl.npz, for OpenSim's angles (SMPL's otherwise)."""
    from mvcap.body.feet import contact_points
    from mvcap.gait import curves

    valid = np.asarray(result.valid, bool)
    points = contact_points(model, result.global_orient, result.body_pose, result.betas, result.transl)
    points[~valid] = np.nan
    joints = np.asarray(result.joints)
    up = up_vector(result.up_axis, joints[valid])
    times = np.asarray(result.frame_times, np.float64)
    kin = Kinematics(times, points[:, [0, 2]], joints[:, 0], facing(result.global_orient), valid, up, np.zeros(3))
    floor, contacts, found, treadmill, cycles, rows = gait_from_points(points, kin, result.mocap_framerate)
    angle_times, source = times, "smpl"
    angles = curves.smpl_angles(np.asarray(result.poses))
    osim = curves.opensim_angles(run, smpl_npz) if run is not None and smpl_npz is not None else None
    if osim is not None and osim[1]:
        (angle_times, angles), source = osim, "opensim"
    notes = [f"{c.side} cycle {c.start}-{c.end} left out: {c.reason}" for c in cycles if not c.included]
    if not floor.tilted:
        notes.append(
            f"floor tilt not fitted: the feet cover {floor.extent_m[0]:.2f} x {floor.extent_m[1]:.2f} m "
            "(the recorded up axis is the floor's normal)"
        )
    return GaitAnalysis(
        times,
        floor,
        contacts,
        found,
        cycles,
        rows,
        treadmill,
        curves.cycle_curves(angle_times, angles, times, cycles),
        source,
        notes,
    )


def analyse_run(path: Path, body_model: str | Path | None = None) -> tuple[GaitAnalysis, Path]:
    """The gait of a finished run folder (its body model from run.json), or of a smpl.npz given by itself (posed by
    ``body_model``). Returns the analysis and the folder gait/ belongs in."""
    from mvcap.body import BodyModel
    from mvcap.export.smpl_npz import load_smpl_npz

    path = Path(path)
    if path.is_file() and path.suffix == ".npz":
        folder, smpl, model_path, run = path.parent, path, body_model, None
    else:
        from mvcap.io.rundir import RunDir

        rd = RunDir.open_finished(path, "fit")
        folder, smpl, model_path, run = rd.path, rd.file("smpl.npz"), rd.body_model_path(), rd.path
    result = load_smpl_npz(smpl)
    model = BodyModel.load(model_path)
    if result.body_model_sha256 and model.data.sha256 != result.body_model_sha256:
        raise MvcapInputError(
            f"{smpl}: made with body model {result.body_model!r} (sha256 {result.body_model_sha256[:12]}), not the "
            f"one loaded ({model.data.name}); give that model with --body-model"
        )
    return analyse_result(result, model, run, smpl), folder


def events_csv(analysis: GaitAnalysis) -> str:
    rows = ["time_s,frame,side,event"]
    rows += [f"{analysis.times[t]:.6f},{t},{side},{kind}" for t, side, kind in analysis.events]
    return "\n".join(rows) + "\n"


def parameters_csv(analysis: GaitAnalysis) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["parameter", "side", "mean", "sd", "n", "unit", "trial"])
    for r in analysis.rows:
        cells = [f"{r[k]:.6g}" if np.isfinite(r[k]) else "" for k in ("mean", "sd")]
        w.writerow([r["parameter"], r["side"], *cells, r["n"], r["unit"], analysis.trial])
    return buf.getvalue()


def cycles_arrays(analysis: GaitAnalysis) -> dict:
    """cycles.npz's arrays (see the module docstring)."""
    from mvcap.body.feet import CONTACT_POINTS
    from mvcap.gait.cycles import PARAMETERS
    from mvcap.gait.curves import SAMPLES

    c = analysis.cycles
    out = {
        "percent": np.linspace(0, 100, SAMPLES),
        "cycle_side": np.array([x.side for x in c]),
        "cycle_start_frame": np.array([x.start for x in c], np.int64),
        "cycle_end_frame": np.array([x.end for x in c], np.int64),
        "cycle_included": np.array([x.included for x in c], bool),
        "cycle_reason": np.array([x.reason for x in c]),
        "times": analysis.times,
        "contact": analysis.contacts.points,
        "foot_contact": analysis.contacts.feet,
        "contact_points": np.array(CONTACT_POINTS),
        "floor_up": analysis.floor.up,
        "floor_offset_m": np.float64(analysis.floor.offset_m),
        "angle_source": np.array(analysis.angle_source),
        "trial": np.array(analysis.trial),
    }
    for name, _ in PARAMETERS:
        out[f"cycle_{name}"] = np.array([x.values.get(name, np.nan) for x in c], np.float64)
    return {**out, **{f"angle_{k}": v for k, v in analysis.curves.items()}}


def summary(analysis: GaitAnalysis, smpl_sha256: str | None = None) -> dict:
    """summary.json's object; ``smpl_sha256``: of the smpl.npz analysed (the report shows gait/ only for that fit)."""
    included = [c for c in analysis.cycles if c.included]
    return {
        "smpl_sha256": smpl_sha256,
        "trial": analysis.trial,
        "floor": analysis.floor.to_dict(),
        "ground_velocity_m_s": [float(v) for v in analysis.contacts.ground_velocity],
        "angle_source": analysis.angle_source,
        "feet_on_floor": analysis.feet_on_floor(),
        "events": len(analysis.events),
        "cycles": {"found": len(analysis.cycles), "included": len(included)},
        "notes": analysis.notes,
    }


def write_gait(analysis: GaitAnalysis, folder: Path) -> Path:
    """Write ``folder``/gait/ (the module docstring's files) by a new folder swapped in; returns its path. summary.json
    records the sha256 of ``folder``/smpl.npz when there is one (a run folder)."""
    import os

    from mvcap.io.atomic import atomic_write_json, replace_dir
    from mvcap.io.rundir import sha256_file

    folder = Path(folder)
    smpl = folder / "smpl.npz"
    final = folder / GAIT_DIR
    work = Path(tempfile.mkdtemp(prefix=f".{GAIT_DIR}.", dir=folder))
    os.chmod(work, 0o755)  # mkdtemp's 0700 would stay on gait/
    (work / "events.csv").write_text(events_csv(analysis), encoding="utf-8")
    (work / "parameters.csv").write_text(parameters_csv(analysis), encoding="utf-8")
    np.savez_compressed(work / "cycles.npz", **cycles_arrays(analysis))
    atomic_write_json(work / "summary.json", summary(analysis, sha256_file(smpl) if smpl.is_file() else None))
    replace_dir(work, final)
    return final
