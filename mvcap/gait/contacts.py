"""Foot contact per frame and the gait events (heel strike, toe off).

Each contact point (:data:`mvcap.body.feet.CONTACT_POINTS`: heel and forefoot of each foot) is in contact in a
frame when it is low and still, with hysteresis:

* low: its height above the floor (:mod:`mvcap.gait.floor`) minus its own stance level (its median height over
  the frames where it is the lowest of the four points, so on the floor: a fitted point that sits a centimetre
  through the floor in every stance is still found) is under ``height_on_m`` to enter contact, over
  ``height_off_m`` to leave it;
* still: its speed relative to the ground is under ``speed_on_m_s`` to enter (leaving is by height alone: at toe
  off the forefoot speeds up before it rises, and a speed limit ends the contact frames early). The ground's velocity is the median velocity of each frame's lowest point along the floor: zero overground, the belt's
  on a treadmill, where a stance foot moves back with the belt (this is what makes one rule serve both);
* speeds come from a Savitzky-Golay derivative over ``smooth_s`` (2nd order).

A foot is in contact when its heel or its forefoot is; stance or swing phases shorter than ``min_phase_s`` are
merged into their neighbours (a blip of noise is not a step). Heel strike is a foot's first frame of contact, toe
off its first frame without; a phase cut by the trial's start or end gives no event there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

EVENTS = ("heel_strike", "toe_off")


@dataclass(frozen=True)
class ContactSettings:
    """Thresholds of the module docstring: metres, metres per second, seconds. Chosen on five synthetic walks
    (``mvcap synth --motion walk``, seeds 1-5, fitted by ``mvcap run``) from a grid of 60: heights 0.8-2 cm,
    bands 0.5-1 cm, speeds 0.3-1 m/s, smoothing 67-100 ms (bench/RESULTS.md, issue 30)."""

    height_on_m: float = 0.01
    height_off_m: float = 0.02
    speed_on_m_s: float = 0.5
    smooth_s: float = 0.1
    min_phase_s: float = 0.1


@dataclass(frozen=True, eq=False)
class Contacts:
    """points: (T, 4) bool contact of each contact point; feet: (T, 2) bool, left and right; height_m: (T, 4) metres
    above the floor; speed_m_s: (T, 4) relative to the ground (smoothed, :func:`velocities`); ground_velocity: (3,)
    m/s world (the belt's on a treadmill, about 0 overground); slide_m_s: (T, 4) speed along the floor relative to
    the ground from plain central differences (no smoothing to spread a swing's speed into the stance frames)."""

    points: np.ndarray
    feet: np.ndarray
    height_m: np.ndarray
    speed_m_s: np.ndarray
    ground_velocity: np.ndarray
    slide_m_s: np.ndarray


def velocities(points: np.ndarray, fps: float, smooth_s: float) -> np.ndarray:
    """(T, P, 3) world metres -> (T, P, 3) m/s, Savitzky-Golay (2nd order) over about ``smooth_s`` seconds."""
    window = max(5, int(round(smooth_s * fps)) | 1)
    if len(points) < window:
        return np.gradient(points, axis=0) * fps
    return savgol_filter(points, window, 2, deriv=1, axis=0) * fps


def _hysteresis(low_on: np.ndarray, high_off: np.ndarray) -> np.ndarray:
    """(T,) bool: on from a frame where ``low_on`` until the first frame where ``high_off``."""
    out = np.zeros(len(low_on), bool)
    state = False
    for t in range(len(low_on)):
        state = (not high_off[t]) if state else bool(low_on[t])
        out[t] = state
    return out


def merge_short(on: np.ndarray, min_frames: int) -> np.ndarray:
    """(T,) bool with every inner run shorter than ``min_frames`` flipped to its neighbours' value, shortest first."""
    on = on.copy()
    while True:
        edges = np.flatnonzero(np.diff(on.astype(np.int8))) + 1
        starts, ends = np.r_[0, edges], np.r_[edges, len(on)]
        inner = [(e - s, s, e) for s, e in zip(starts[1:-1], ends[1:-1]) if e - s < min_frames]
        if not inner:
            return on
        _, s, e = min(inner)
        on[s:e] = ~on[s]


def stance_levels(height: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """(4,) metres: each point's median height (T, 4) over the frames where it is the lowest ``ok`` point (0 where
    it never is)."""
    lowest = np.argmin(np.where(ok, height, np.inf), 1)
    out = np.zeros(height.shape[1])
    for k in range(height.shape[1]):
        sel = (lowest == k) & ok[:, k]
        out[k] = np.median(height[sel, k]) if sel.any() else 0.0
    return out


def detect_contacts(points: np.ndarray, floor, fps: float, settings: ContactSettings = ContactSettings()) -> Contacts:
    """:class:`Contacts` of (T, 4, 3) world-metre contact points (NaN: not fitted, never in contact) on ``floor``
    (a :class:`mvcap.gait.floor.Floor`) at ``fps``."""
    pts = np.asarray(points, np.float64)
    ok = np.isfinite(pts).all(2)
    filled = np.where(ok[..., None], pts, np.nanmedian(pts, 0))
    height = floor.height(filled)
    vel = velocities(filled, fps, settings.smooth_s)
    lowest = np.argmin(np.where(ok, height, np.inf), 1)
    ground = np.median(vel[np.arange(len(pts)), lowest], 0)
    ground = ground - (ground @ floor.up) * floor.up  # along the floor
    speed = np.linalg.norm(vel - ground, axis=-1)
    rel = height - stance_levels(height, ok)
    contact = np.zeros(height.shape, bool)
    for k in range(4):
        on = (rel[:, k] < settings.height_on_m) & (speed[:, k] < settings.speed_on_m_s) & ok[:, k]
        off = (rel[:, k] > settings.height_off_m) | ~ok[:, k]
        contact[:, k] = _hysteresis(on, off)
    min_frames = max(1, int(round(settings.min_phase_s * fps)))
    feet = np.stack([merge_short(contact[:, 2 * f : 2 * f + 2].any(1), min_frames) for f in (0, 1)], 1)
    raw = np.gradient(filled, axis=0) * fps - ground
    slide = np.linalg.norm(raw - (raw @ floor.up)[..., None] * floor.up, axis=-1)
    nan = lambda a: np.where(ok, a, np.nan)  # noqa: E731
    return Contacts(contact, feet, nan(height), nan(speed), ground, nan(slide))


def events(feet: np.ndarray) -> list[tuple[int, str, str]]:
    """[(frame, side, "heel_strike" | "toe_off"), ...] in frame order from (T, 2) foot contact (left, right)."""
    out = []
    for f, side in enumerate(("left", "right")):
        on = np.asarray(feet[:, f], bool)
        for t in np.flatnonzero(np.diff(on.astype(np.int8)) != 0) + 1:
            out.append((int(t), side, EVENTS[0] if on[t] else EVENTS[1]))
    return sorted(out)
