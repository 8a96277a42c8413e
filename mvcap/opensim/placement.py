"""Marker placement for ``mvcap opensim --markers anatomical``: each model marker put where the fitted body has it.

Pose2Sim's anatomical (LSTM) marker set sits on the generic model where OpenCap's augmenter puts its markers; the
fitted body's markers follow their own anatomical rules (:mod:`mvcap.body.anatomical`), and the thigh and shank
clusters in particular are free points on the surface. Left where the generic model has them, the markers would bias
IK by the difference. So after scaling, a first IK over the trial poses the scaled model, and each marker is moved,
on its body, to the median over frames of the fitted body's marker expressed in that body's frame (in that frame's
pose). The second, reported IK runs on the placed model.

Why not OpenSim's MarkerPlacer: it averages the marker *positions* over a static window and places the markers from
one IK of that average. mvcap's trials have no static trial (the subject moves from the first frame), and an
average of moving markers is no pose at all. Placing per frame and taking the median over many frames is the same
idea made for a dynamic trial. What it cannot undo: a marker the first IK places badly (its generic spot far from
the fitted one) pulls that IK's pose, and the placement keeps that pose's offset (a constant bias of a few degrees
at most, the same in every frame, where the keypoint set has none to give).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.io.timeline import nearest_index

#: the most IK frames placement reads (evenly spread over the trial): the median is settled long before
MAX_PLACEMENT_FRAMES = 200
_ROTATIONAL = 1  # OpenSim's Coordinate::MotionType Rotational


def place_markers(osim, model_file: Path, motion_file: Path, trc_file: Path, out_model: Path) -> dict[str, float]:
    """Write ``out_model``: ``model_file`` (a scaled .osim) with each marker that ``trc_file`` (metres, Y-up, the IK
    markers) holds moved, in its parent body's frame, to the median over frames of that marker's TRC position in the
    body frame of ``motion_file``'s pose (IK's .mot of ``model_file`` on ``trc_file``; up to :data:`MAX_PLACEMENT_FRAMES`
    frames). Returns {marker: metres it moved}."""
    from mvcap.export.mot import read_storage
    from mvcap.export.trc import read_trc

    model = osim.Model(str(model_file))
    state = model.initSystem()
    mot, trc = read_storage(motion_file), read_trc(trc_file)
    rows = np.unique(np.linspace(0, mot.time.size - 1, min(mot.time.size, MAX_PLACEMENT_FRAMES)).round().astype(int))
    frames = nearest_index(trc.times, mot.time[rows])  # the TRC frame of each IK row
    mset, ground = model.getMarkerSet(), model.getGround()
    cols = {
        mset.get(i).getName(): trc.marker_names.index(mset.get(i).getName())
        for i in range(mset.getSize())
        if mset.get(i).getName() in trc.marker_names
    }
    samples: dict[str, list[np.ndarray]] = {n: [] for n in cols}
    for row, frame in zip(rows, frames):
        _set_pose(model, state, mot, row)
        for name, col in cols.items():
            x = trc.positions[frame, col]
            if np.isfinite(x).all():
                body = mset.get(name).getParentFrame()
                samples[name].append(ground.findStationLocationInAnotherFrame(state, osim.Vec3(*x), body).to_numpy())
    moved = {}
    for name, points in samples.items():
        if points:
            marker = mset.get(name)
            new = np.median(np.asarray(points), axis=0)
            moved[name] = float(np.linalg.norm(new - marker.get_location().to_numpy()))
            marker.set_location(osim.Vec3(*new))
    model.printToXML(str(out_model))
    return moved


def _set_pose(model, state, mot, row: int) -> None:
    """Set ``state`` to row ``row`` of IK's motion ``mot`` (a :class:`mvcap.export.mot.Storage`; degrees when
    ``in_degrees``, translations in metres) and realise positions; locked coordinates keep their value."""
    coords = model.getCoordinateSet()
    for j, label in enumerate(mot.labels):
        if not coords.contains(label):
            continue
        c = coords.get(label)
        if c.getLocked(state):
            continue
        v = float(mot.data[row, j])
        c.setValue(state, np.radians(v) if mot.in_degrees and c.getMotionType() == _ROTATIONAL else v, False)
    model.realizePosition(state)
