"""Gait cycles and their spatiotemporal parameters, overground or on a treadmill.

A cycle of a side runs from its heel strike to its next one, and is *complete* when the events inside are, in this
order, the other foot's toe off, the other's heel strike and this foot's toe off. Incomplete cycles (the partial
steps at a trial's ends, a missed or extra event), cycles over frames the fit did not give (``valid`` False) and
turns (the pelvis turns more than :data:`TURN_DEG` within the cycle) are kept in the cycle list with the reason and
left out of the averages.

Definitions (Perry & Burnfield; Robinson et al. 1987 for the symmetry index), for a cycle of side S with heel
strikes HS_S and HS_S', the other foot O, ``d`` the walking direction along the floor and ``l`` the floor direction
across it:

* stride time HS_S -> HS_S'; step time of S: HS_O -> HS_S'; cadence of S: 60 / its step time (steps/min);
* footprints: a heel where its foot strikes; on a treadmill a footprint moves with the belt (the ground velocity
  of :mod:`mvcap.gait.contacts`) until the next strike, overground it stays;
* step length of S: (heel_S(HS_S') - footprint_O) . d, step width: |(heel_S(HS_S') - footprint_O) . l|, the
  other foot's footprint of HS_O carried to HS_S';
* stride length: (heel_S(HS_S') - footprint_S) . d, its footprint of HS_S carried to HS_S'; gait speed: stride
  length / stride time (on a treadmill: the speed relative to the belt);
* stance: HS_S -> TO_S in % of the stride, swing 100 - stance, double support: (HS_S -> TO_O) + (HS_O -> TO_S),
  each at least 0;
* symmetry index of a parameter: 100 (L - R) / ((L + R) / 2) from the sides' means (0: symmetric);
* over both sides (side "both"), cadence and gait speed are the trial's (:func:`trial_rates`): from the heel
  strikes' times over the included cycles (a straight-line fit against their count), and the pelvis's advance over
  that time (overground); an event's error then weighs one part in the whole span rather than one in a step.

The trial is a treadmill trial when the pelvis advances at under :data:`TREADMILL_MAX_M_S` on average; then ``d``
is against the belt's velocity (the ground velocity of :mod:`mvcap.gait.contacts`), else the pelvis's displacement
over the cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: a turn: the pelvis's heading changes by more than this within a cycle (degrees)
TURN_DEG = 20.0
#: the pelvis's mean speed along the floor under which a walk is on a treadmill (m/s)
TREADMILL_MAX_M_S = 0.2
#: (name, unit) of each cycle's parameters, in the order of parameters.csv
PARAMETERS = (
    ("cadence", "steps/min"),
    ("gait_speed", "m/s"),
    ("stride_time", "s"),
    ("step_time", "s"),
    ("stride_length", "m"),
    ("step_length", "m"),
    ("step_width", "m"),
    ("stance", "% cycle"),
    ("swing", "% cycle"),
    ("double_support", "% cycle"),
)
SYMMETRY = ("step_length", "step_time", "stance", "swing")
SIDES = ("left", "right")


@dataclass(frozen=True)
class Cycle:
    """One side's cycle: side "left" | "right"; start, end: frames of its heel strikes; included: in the averages;
    reason: why not ("" when included); values: {parameter: value} in the units of :data:`PARAMETERS` (complete
    cycles only)."""

    side: str
    start: int
    end: int
    included: bool
    reason: str
    values: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Kinematics:
    """What the parameters are measured on: times (T,) s; heels (T, 2, 3) world metres, left and right heel contact
    points; pelvis (T, 3) world metres; facing (T, 3) the pelvis's forward unit vector; valid (T,) bool; up (3,)
    the floor's normal; ground_velocity (3,) m/s (the belt's on a treadmill)."""

    times: np.ndarray
    heels: np.ndarray
    pelvis: np.ndarray
    facing: np.ndarray
    valid: np.ndarray
    up: np.ndarray
    ground_velocity: np.ndarray

    def flat(self, v: np.ndarray) -> np.ndarray:
        """(..., 3) -> the part along the floor."""
        return v - (v @ self.up)[..., None] * self.up

    def pelvis_speed(self) -> float:
        """Mean speed of the pelvis along the floor over the valid frames, m/s."""
        ok = np.flatnonzero(self.valid)
        if len(ok) < 2:
            return 0.0
        d = np.linalg.norm(self.flat(self.pelvis[ok[-1]] - self.pelvis[ok[0]]))
        return float(d / max(self.times[ok[-1]] - self.times[ok[0]], 1e-9))


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else v


def _heading_change_deg(k: Kinematics, a: int, b: int) -> float:
    fa, fb = _unit(k.flat(k.facing[a])), _unit(k.flat(k.facing[b]))
    return float(np.degrees(np.arccos(np.clip(fa @ fb, -1.0, 1.0))))


def _complete(events: list, side: str, a: int, b: int) -> bool:
    """Whether the cycle a -> b of ``side`` holds one heel strike of the other foot and one toe off of ``side``
    after the other's toe off. A frame with both feet off the floor (the synthetic walk's double support is short,
    a frame's error can swap two events) gives no double support, not a lost cycle: the other's toe off may then
    be its last event before a, and its next toe off may come before b, after ``side``'s."""
    other = "right" if side == "left" else "left"
    inside = [(t, s, e) for t, s, e in events if a < t < b or (t == a and s == other and e == "toe_off")]
    hs_o = [t for t, s, e in inside if s == other and e == "heel_strike"]
    to_s = [t for t, s, e in inside if s == side]
    if len(hs_o) != 1 or len(to_s) != 1 or [e for t, s, e in inside if s == side] != ["toe_off"]:
        return False
    early = [t for t, s, e in inside if s == other and e == "toe_off" and t <= hs_o[0]]
    late = [t for t, s, e in inside if s == other and e == "toe_off" and t > hs_o[0]]
    if len(early) > 1 or len(late) > 1 or (late and late[0] < to_s[0]):
        return False
    if early:
        return True
    before = [e for t, s, e in events if s == other and t < a]
    return bool(before) and before[-1] == "toe_off"


def _last_before(events: list, side: str, kind: str, b: int) -> int:
    return max(t for t, s, e in events if t <= b and s == side and e == kind)


def _event_after(events: list, side: str, kind: str, a: int) -> int:
    return next(t for t, s, e in events if t >= a and s == side and e == kind)


def _values(k: Kinematics, events: list, side: str, a: int, b: int, treadmill: bool) -> dict:
    """The parameters of :data:`PARAMETERS` of the complete cycle a -> b of ``side``."""
    f, o = SIDES.index(side), 1 - SIDES.index(side)
    other = SIDES[o]
    hs_o = _event_after(events, other, "heel_strike", a + 1)
    to_o = _last_before(events, other, "toe_off", hs_o)
    to_s = _event_after(events, side, "toe_off", a + 1)
    t = k.times
    if treadmill and np.linalg.norm(k.flat(k.ground_velocity)) > 0.1:
        d = _unit(-k.flat(k.ground_velocity))
    elif treadmill:
        d = _unit(k.flat(k.facing[a : b + 1].mean(0)))
    else:
        d = _unit(k.flat(k.pelvis[b] - k.pelvis[a]))
    lat = np.cross(k.up, d)
    g = k.flat(k.ground_velocity) if treadmill else np.zeros(3)  # footprints move with a belt
    step = k.heels[b, f] - (k.heels[hs_o, o] + g * (t[b] - t[hs_o]))
    stride_len = float((k.heels[b, f] - (k.heels[a, f] + g * (t[b] - t[a]))) @ d)
    step_len = float(step @ d)
    stride = t[b] - t[a]
    stance = 100 * (t[to_s] - t[a]) / stride
    return {
        "cadence": 60.0 / (t[b] - t[hs_o]),
        "gait_speed": stride_len / stride,
        "stride_time": stride,
        "step_time": t[b] - t[hs_o],
        "stride_length": stride_len,
        "step_length": step_len,
        "step_width": abs(float(step @ lat)),
        "stance": stance,
        "swing": 100 - stance,
        "double_support": 100 * (max(0.0, t[to_o] - t[a]) + max(0.0, t[to_s] - t[hs_o])) / stride,
    }


def find_cycles(k: Kinematics, events: list, treadmill: bool) -> list[Cycle]:
    """Every cycle (heel strike to heel strike of a side) of ``events`` ([(frame, side, kind), ...] of
    :func:`mvcap.gait.contacts.events`), with its parameters and whether it is in the averages."""
    out = []
    for side in SIDES:
        strikes = [t for t, s, e in events if s == side and e == "heel_strike"]
        for a, b in zip(strikes[:-1], strikes[1:]):
            if not _complete(events, side, a, b):
                out.append(Cycle(side, a, b, False, "incomplete: not toe off, heel strike, toe off in order"))
                continue
            values = _values(k, events, side, a, b, treadmill)
            if not k.valid[a : b + 1].all():
                reason = "frames without a fit"
            elif _heading_change_deg(k, a, b) > TURN_DEG:
                reason = f"turn: the pelvis turns {_heading_change_deg(k, a, b):.0f} deg"
            else:
                reason = ""
            out.append(Cycle(side, a, b, not reason, reason, values))
    return sorted(out, key=lambda c: (c.start, c.side))


def trial_rates(k: Kinematics, events: list, cycles: list[Cycle], treadmill: bool) -> dict:
    """{"cadence": steps/min, "gait_speed": m/s} of the trial over the span of the included cycles: 60 over the
    least-squares step time of the heel strikes in it (both feet; their times against their count), and the
    pelvis's advance along the floor over it (overground) or the included cycles' mean (treadmill); {} without an
    included cycle."""
    inc = [c for c in cycles if c.included]
    if not inc:
        return {}
    a, b = min(c.start for c in inc), max(c.end for c in inc)
    strikes = [t for t, _, e in events if e == "heel_strike" and a <= t <= b]
    span = k.times[b] - k.times[a]
    slope = np.polyfit(np.arange(len(strikes)), k.times[strikes], 1)[0]  # seconds per step, every strike weighing
    out = {"cadence": 60.0 / slope}
    if treadmill:
        out["gait_speed"] = float(np.mean([c.values["gait_speed"] for c in inc]))
    else:
        out["gait_speed"] = float(np.linalg.norm(k.flat(k.pelvis[b] - k.pelvis[a])) / span)
    return out


def summarise(cycles: list[Cycle], rates: dict | None = None) -> list[dict]:
    """Rows of parameters.csv: {parameter, side (left | right | both), mean, sd, n, unit} over the included cycles,
    then the symmetry indices (side "both", unit "%"). mean and sd are NaN without cycles (sd with one). rates:
    :func:`trial_rates`, the side "both" values of cadence and gait speed (their sd is then the cycles')."""
    rows = []
    for name, unit in PARAMETERS:
        for side in (*SIDES, "both"):
            v = np.array([c.values[name] for c in cycles if c.included and side in (c.side, "both")])
            rows.append(_row(name, side, v, unit))
            if side == "both" and rates and name in rates:
                rows[-1]["mean"] = rates[name]
    means = {(r["parameter"], r["side"]): r["mean"] for r in rows}
    for name in SYMMETRY:
        left, right = means[(name, "left")], means[(name, "right")]
        si = 100 * (left - right) / ((left + right) / 2) if np.isfinite(left + right) and left + right else np.nan
        rows.append(
            {"parameter": f"symmetry_index_{name}", "side": "both", "mean": si, "sd": np.nan, "n": 1, "unit": "%"}
        )
    return rows


def _row(name: str, side: str, v: np.ndarray, unit: str) -> dict:
    mean = float(v.mean()) if len(v) else np.nan
    sd = float(v.std(ddof=1)) if len(v) > 1 else np.nan
    return {"parameter": name, "side": side, "mean": mean, "sd": sd, "n": int(len(v)), "unit": unit}
