"""``mvcap synth --motion walk``: a straight overground walk whose stance foot stays on the floor, and its true
contacts and gait events (issue 30).

The legs follow textbook sagittal curves of normal walking (hip, knee and ankle flexion over the gait cycle,
heel strike at 0 %; Perry & Burnfield's *Gait Analysis*, Winter's *Biomechanics and Motor Control of Human
Movement*, read off at a few points and made smooth and periodic by a 5-harmonic Fourier fit), the right leg half
a cycle after the left, the arms and trunk as :func:`mvcap.synth.motions.gait_pose`. The root is not prescribed:
it is *moved by the feet*:

* forward: each frame the root advances by as much as the stance foot's contact point (heel, then forefoot: the
  lower of the two, :mod:`mvcap.body.feet`) would slide back (and sideways), so the stance foot stays put; the stance foot is the
  lower foot, so the weight passes from one foot to the other at the heel strike (double support is short: the
  textbook angles do not close the chain of both legs on the floor, and the trailing foot would slide);
* up: the lowest contact point of either foot is on the floor (y = 0 in the model frame, z = 0 in the world).

The hips are adducted so that the heels are :data:`STEP_WIDTH_M` apart (the default body stands with its feet
about 37 cm apart). The walking speed is then the hip amplitude's: the hip, knee and ankle curves are scaled about their means until
the step length is ``speed / cadence`` (a few fixed-point iterations). The capture's truth is its feet against
its floor (z = 0, +z up): a contact point touches where it is within :data:`CONTACT_HEIGHT_M` of the floor, a
foot where either of its points does; heel strike is a foot's first frame of contact, toe off its first frame
without. Written beside ``gt_smpl.npz``: ``gt_gait.npz`` (:func:`save_gait_truth`) and ``gt_events.csv``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.body.feet import CONTACT_POINTS, contact_vertices
from mvcap.gait import GT_EVENTS, GT_GAIT
from mvcap.gait.contacts import events
from mvcap.io.atomic import atomic_savez, atomic_write_text
from mvcap.synth.motions import J, gait_pose

#: a true contact: a contact point within this height of the floor (metres)
CONTACT_HEIGHT_M = 0.01
#: the walk's defaults: metres per second and steps per minute; the heels' distance across the walk (m)
SPEED_M_S, CADENCE_STEPS_MIN, STEP_WIDTH_M = 1.0, 105.0, 0.12


# (percent of the gait cycle, degrees) of normal walking, heel strike at 0 %
_HIP_FLEXION = ((0, 30), (10, 27), (30, 10), (50, -8), (60, -4), (75, 16), (88, 32))
_KNEE_FLEXION = ((0, 5), (15, 18), (40, 5), (60, 40), (72, 64), (85, 32), (97, 4))
_ANKLE_DORSIFLEXION = ((0, 0), (8, -6), (30, 5), (48, 10), (62, -15), (75, 2), (90, 4))


def _fourier(knots, harmonics: int = 5):
    """The least-squares periodic curve (cycle -> radians) through ``knots`` ((percent, degrees), ...)."""
    p = np.array([k[0] for k in knots]) / 100.0
    y = np.radians([k[1] for k in knots])
    p, y = np.concatenate([p - 1, p, p + 1]), np.tile(y, 3)  # wrap so that the fit is periodic and smooth

    def basis(x):
        x = np.asarray(x, np.float64)[..., None]
        k = np.arange(1, harmonics + 1)
        return np.concatenate([np.ones_like(x), np.cos(2 * np.pi * k * x), np.sin(2 * np.pi * k * x)], -1)

    coef = np.linalg.lstsq(basis(p), y, rcond=1e-6)[0]
    return lambda x: basis(np.mod(x, 1.0)) @ coef


_CURVES = {"hip": _fourier(_HIP_FLEXION), "knee": _fourier(_KNEE_FLEXION), "ankle": _fourier(_ANKLE_DORSIFLEXION)}


def walk_pose(phase, scale: float = 1.0, adduction: float = 0.0) -> np.ndarray:
    """(..., 23, 3) axis-angle body pose of walking at ``phase`` (cycles, the left heel strike at 0): the leg
    curves of the module docstring scaled by ``scale`` about their means (a longer or shorter step), the right
    leg half a cycle later, both hips adducted by ``adduction`` (rad; the ankles turned back by as much, soles
    flat); arms and trunk of :func:`mvcap.synth.motions.gait_pose` (opposite to the legs). SMPL's axes: hip
    flexion -x, knee flexion +x, ankle dorsiflexion -x, left hip adduction -z (the right's mirrored)."""
    ph = np.asarray(phase, np.float64)
    p = gait_pose(ph + 0.35)  # its left hip flexes most at 0.25: ours at about 0.9
    grid = np.linspace(0, 1, 200, endpoint=False)
    for side, shift in (("left", 0.0), ("right", 0.5)):
        for joint, sign in (("hip", -1.0), ("knee", 1.0), ("ankle", -1.0)):
            curve = _CURVES[joint]
            mean = curve(grid).mean()
            p[..., J[f"{side}_{joint}"], :] = 0.0
            p[..., J[f"{side}_{joint}"], 0] = sign * (mean + scale * (curve(ph - shift) - mean))
        mirror = 1.0 if side == "left" else -1.0
        p[..., J[f"{side}_hip"], 2] = -mirror * adduction
        p[..., J[f"{side}_ankle"], 2] = mirror * adduction
    return p


def hip_adduction(model, betas: np.ndarray, step_width: float = STEP_WIDTH_M) -> float:
    """The hip adduction (rad, both sides) that puts the heels ``step_width`` m apart in the rest pose of the body
    of shape ``betas``: a rotation of the leg about the hip joint in the frontal plane."""
    rest = model.rest_vertices(np.asarray(betas)[None])[0].double().cpu().numpy()
    hip = model.rest_joints(np.asarray(betas)[None])[0, J["left_hip"] + 1].double().cpu().numpy()
    heel = rest[contact_vertices(model)[0]]
    dx, dy = heel[0] - hip[0], heel[1] - hip[1]  # the left leg: +x out, -y down
    a = np.linspace(0.0, 0.4, 801)
    x = hip[0] + dx * np.cos(a) + dy * np.sin(a)
    return float(a[np.argmin(np.abs(x - step_width / 2))])


def _foot_locked_root(points: np.ndarray) -> np.ndarray:
    """(T, 3) root path (model frame, metres) that keeps the stance foot still and the lowest contact point on the
    floor. points: (T, 4, 3) the contact points of the body posed with its root at the origin. The stance foot is
    the lower one (it carries the body); its lower point (heel, then forefoot) is held still along the walk."""
    T = len(points)
    feet = points.reshape(T, 2, 2, 3)  # (T, foot, heel/forefoot, xyz)
    foot = np.argmin(feet[..., 1].min(2), 1)
    which = np.argmin(feet[np.arange(T), foot, :, 1], 1)
    k = 2 * foot + which
    move = np.zeros((T, 3))
    move[1:] = points[np.arange(1, T), k[1:]] - points[np.arange(T - 1), k[1:]]  # that point's move, root fixed
    root = -np.cumsum(move, 0)
    root[:, 0] -= root[0, 0]
    root[:, 1] = -points[..., 1].min(1)
    return root


def walk(model, betas: np.ndarray, T: int, fps: float, speed: float = SPEED_M_S, cadence: float = CADENCE_STEPS_MIN):
    """A straight walk of T frames at ``fps``: ``speed`` m/s at ``cadence`` steps/min, by the body of shape ``betas``
    (n,) (the foot-locked root of the module docstring depends on the body). Returns (global_orient (T, 3),
    body_pose (T, 23, 3), root (T, 3)) in the model frame (+y up, walking towards +z, starting at z = 0)."""
    idx = contact_vertices(model)
    phase = cadence / 120.0 * np.arange(T) / fps  # a cycle is two steps
    step = speed / (cadence / 60.0)  # metres
    probe_T = int(np.ceil(fps * 120.0 / cadence)) + 1  # one cycle, to find the scale
    probe_phase = phase[:probe_T] if T >= probe_T else cadence / 120.0 * np.arange(probe_T) / fps
    scale, adduction = 1.0, hip_adduction(model, betas)
    for _ in range(4):
        pts = _posed_points(model, walk_pose(probe_phase, scale, adduction), betas, idx)
        root = _foot_locked_root(pts)
        got = (root[-1, 2] - root[0, 2]) / (probe_phase[-1] - probe_phase[0]) / 2.0  # metres per step
        scale *= step / max(got, 1e-3)
    body_pose = walk_pose(phase, scale, adduction)
    root = _foot_locked_root(_posed_points(model, body_pose, betas, idx))
    return np.zeros((T, 3)), body_pose, root


def _posed_points(model, body_pose: np.ndarray, betas: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(T, 4, 3) model-frame contact points (vertices ``idx``) of ``body_pose`` (T, 23, 3), the root at the origin."""
    T = len(body_pose)
    zeros = np.zeros((T, 3))
    J0 = model.rest_joints(np.asarray(betas)[None])[0, 0].double().cpu().numpy()
    return model.posed(zeros, body_pose, betas, zeros - J0)[0][:, idx]


def true_contacts(points: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0]), floor: float = 0.0) -> np.ndarray:
    """(T, 4) bool: each contact point within :data:`CONTACT_HEIGHT_M` of the floor {x: up . x = floor}.
    points: (T, 4, 3) world metres of :data:`mvcap.body.feet.CONTACT_POINTS`."""
    return points @ up - floor <= CONTACT_HEIGHT_M


def true_events(contact: np.ndarray) -> list[tuple[int, str, str]]:
    """[(frame, side, "heel_strike" | "toe_off"), ...] in frame order from (T, 4) contacts: a foot's first frame of
    contact (either point) and its first frame without (:func:`mvcap.gait.contacts.events`)."""
    return events(np.stack([contact[:, :2].any(1), contact[:, 2:].any(1)], 1))


def save_gait_truth(out: Path, points: np.ndarray, times: np.ndarray, walk_settings: dict) -> dict:
    """Write ``out``/gt_gait.npz (``points`` (T, 4, 3) world metres of :data:`~mvcap.body.feet.CONTACT_POINTS`,
    ``contact`` (T, 4) bool, ``times`` (T,) s, ``up`` (3,), ``floor_offset_m`` 0-d, ``speed_m_s`` and
    ``cadence_steps_min`` 0-d: the walk's settings) and ``out``/gt_events.csv (``time_s,frame,side,event``).
    Returns a summary (paths, event count)."""
    contact = true_contacts(points)
    found = true_events(contact)
    atomic_savez(
        out / GT_GAIT,
        points=points,
        contact=contact,
        contact_points=np.array(CONTACT_POINTS),
        times=times,
        up=np.array([0.0, 0.0, 1.0]),
        floor_offset_m=np.float64(0.0),
        speed_m_s=np.float64(walk_settings["speed"]),
        cadence_steps_min=np.float64(walk_settings["cadence"]),
    )
    rows = ["time_s,frame,side,event"] + [f"{times[t]:.6f},{t},{s},{e}" for t, s, e in found]
    atomic_write_text(out / GT_EVENTS, "\n".join(rows) + "\n")
    return {"gt_gait": str(out / GT_GAIT), "gt_events": str(out / GT_EVENTS), "events": len(found)}
