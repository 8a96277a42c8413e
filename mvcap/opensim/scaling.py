"""Scale factors of ``mvcap opensim``: a scaling setup's marker-pair measurements measured on the fitted body.

Each measurement of a ScaleTool setup (Pose2Sim's, in ``mvcap/opensim/assets/``) names marker pairs and the bodies
(and their axes) it scales. The subject's distance of each pair is measured on the fitted body's markers (median over
frames); the generic model's on the unscaled model in its default pose; a measurement's factor is the mean ratio over
its pairs, applied to the axes its BodyScale elements name (Pose2Sim's LSTM setup scales the pelvis and torso per axis:
X Y from one measurement, Z from another).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from mvcap.errors import MvcapInputError

_AXES = "XYZ"


def segment_lengths(
    positions: np.ndarray, names: list[str], pairs: list[tuple[str, str]]
) -> dict[tuple[str, str], float]:
    """Median distance (metres) over frames of each marker pair found in ``names``.

    positions: (T, M, 3) metres, NaN for missing; frames where a pair is missing are skipped.
    """
    out = {}
    for a, b in pairs:
        if a in names and b in names:
            d = np.linalg.norm(positions[:, names.index(a)] - positions[:, names.index(b)], axis=-1)
            d = d[np.isfinite(d)]
            if d.size:
                out[(a, b)] = float(np.median(d))
    return out


def _scaling_measurements(scaling_root: ET.Element):
    """The setup's measurements that scale a body (``apply`` not false, at least one BodyScale): (name, its marker
    pairs [(a, b)], its BodyScale elements) each."""
    for m in scaling_root.iter("Measurement"):
        scaled = list(m.iter("BodyScale"))
        if (m.findtext("apply") or "true").strip().lower() == "false" or not scaled:
            continue  # scales no body: a factor for it would be listed but never used
        yield m.get("name"), [tuple(p.findtext("markers").split()) for p in m.iter("MarkerPair")], scaled


def unmeasured(scaling_root: ET.Element, subject: dict) -> dict[str, list[str]]:
    """{measurement: its marker pairs as "a-b"} of the measurements (that scale a body) none of whose pairs is in
    ``subject`` ({(marker, marker): metres}, :func:`segment_lengths`)."""
    return {
        name: [f"{a}-{b}" for a, b in pairs]
        for name, pairs, _ in _scaling_measurements(scaling_root)
        if not any((a, b) in subject or (b, a) in subject for a, b in pairs)
    }


def scale_factors(
    scaling_root: ET.Element, subject: dict, generic: dict
) -> tuple[dict[str, tuple[float, float, float]], dict[str, float]]:
    """Per body (x, y, z) and per measurement scale factor from the setup's measurements.

    subject / generic: {(marker, marker): metres}. Returns ({body: (fx, fy, fz)}, {measurement: factor}) over the
    measurements that scale a body; a measurement with no usable pair gets the median factor of the others. A body's
    axis takes the factor of the last measurement naming it (``axes``, "X Y Z" when absent); an axis no measurement
    names, the mean of the body's others.
    """
    per_measurement: dict[str, float | None] = {}
    axes_of: dict[str, dict[int, str]] = {}  # body -> {axis: measurement}
    for name, pairs, scaled in _scaling_measurements(scaling_root):
        ratios = []
        for a, b in pairs:
            key = (a, b) if (a, b) in subject else (b, a)
            if key in subject and key in generic and generic[key] > 1e-6:
                ratios.append(subject[key] / generic[key])
        per_measurement[name] = float(np.mean(ratios)) if ratios else None
        for bs in scaled:
            for axis in (bs.findtext("axes") or "X Y Z").split():
                axes_of.setdefault(bs.get("name"), {})[_AXES.index(axis.upper())] = name
    known = [v for v in per_measurement.values() if v is not None]
    if not known:
        raise MvcapInputError("OpenSim scaling: no measurement of the setup has both markers in the run's markers")
    fallback = float(np.median(known))
    per_measurement = {k: (v if v is not None else fallback) for k, v in per_measurement.items()}
    bodies = {}
    for body, by_axis in axes_of.items():
        f = {i: per_measurement[m] for i, m in by_axis.items()}
        rest = float(np.mean(list(f.values())))
        bodies[body] = tuple(f.get(i, rest) for i in range(3))
    return bodies, per_measurement
