"""Several people in view: which 2D skeletons in different views are the same person, and who is who over time.

Input: for each view and frame, the 2D skeletons found there (any number, in any order): pixels of the
distorted image and a confidence per keypoint. Output: 3D people with identities kept over time, and for
each person, view and frame the index of its skeleton (or -1).

Per frame:

1. **Affinity of two skeletons in two views**: each keypoint confident in both is triangulated from that
   pair of views (linear triangulation on undistorted coordinates: the lens distortion is taken into
   account) and reprojected; the affinity is the median pixel error over those keypoints (at least
   ``min_common`` of them, and the point in front of both cameras). Two views of one person reproject
   to the detector's noise; two people give tens to hundreds of pixels.
2. **Grouping**: pairs below ``threshold_px`` are merged greedily, best first, never putting two
   skeletons of one view in one group, and only while every pair across the two groups being merged
   is below the threshold too (complete linkage: one good pair cannot chain two people together).
3. **3D person**: each group seen in at least two views is triangulated over all its views; its
   centre (median of its triangulated keypoints) places it in the world.

Over time: the people of each frame are matched to tracks by the Hungarian method on the distance of
their centres, gated by how far a person can walk since the track was last seen (``max_speed_m_s``
times the elapsed time, plus ``gate_m``). A track unseen for a moment keeps its identity; one unseen
for longer than ``lost_after_s`` can still be re-found by a person who reappears within
``refind_m`` of where it was lost; anyone else starts a new identity.

Who is the subject (``--person auto``): the person seen by the most views for the longest time (the
sum over frames of the views seeing it), ties broken by the least median reprojection error.
See :func:`choose_person`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mvcap.calib.camera import Rig
from mvcap.geometry.triangulation import camera_arrays, dlt, pixel_errors


@dataclass(frozen=True)
class AssociationConfig:
    """Settings of :func:`associate_people` (pixels, metres, seconds)."""

    threshold_px: float = 40.0
    min_confidence: float = 0.3
    min_common: int = 5
    gate_m: float = 0.4
    max_speed_m_s: float = 3.0
    lost_after_s: float = 1.0
    refind_m: float = 1.0


@dataclass(frozen=True)
class People:
    """The people found over T frames and V views.

    ids: (N,) int identities, 0.. in order of first appearance.
    index: (N, T, V) int: the skeleton of person n in view v at frame t (an index into that view's
      list for that frame), -1 where the view does not see it.
    centre: (N, T, 3) metres, NaN where the person was not reconstructed.
    error_px: (N, T) median reprojection error of the person's keypoints, NaN where not reconstructed.
    camera_names: (V,); frame_times: (T,) seconds.
    """

    ids: np.ndarray
    index: np.ndarray
    centre: np.ndarray
    error_px: np.ndarray
    camera_names: tuple[str, ...]
    frame_times: np.ndarray
    settings: dict = field(default_factory=dict)

    @property
    def n_people(self) -> int:
        return len(self.ids)

    def view_frames(self) -> np.ndarray:
        """(N,) the number of (frame, view) pairs in which each person was seen and reconstructed."""
        return ((self.index >= 0) & np.isfinite(self.centre[..., :1])).sum((1, 2))

    def frames_seen(self) -> np.ndarray:
        """(N,) frames in which each person was reconstructed (seen in two views or more)."""
        return np.isfinite(self.centre[..., 0]).sum(1)

    def record(self) -> list[dict]:
        """Per person, for run.json and logs."""
        out = []
        for n, pid in enumerate(self.ids):
            seen = np.isfinite(self.centre[n, :, 0])
            first = int(np.argmax(seen)) if seen.any() else None
            err = self.error_px[n][seen]
            out.append(
                {
                    "id": int(pid),
                    "frames": int(seen.sum()),
                    "view_frames": int(self.view_frames()[n]),
                    "first_frame": first,
                    "median_reproj_error_px": float(np.median(err)) if err.size else None,
                    "mean_position_m": [float(x) for x in np.nanmean(self.centre[n][seen], 0)] if seen.any() else None,
                }
            )
        return out


PERSON_RULE = "auto: the person seen by the most views for the longest time (sum over frames of the views seeing it); ties: least median reprojection error"
#: ``--person all`` fits everyone reconstructed (seen in two views or more) in at least this many frames
PERSON_MIN_FRAMES = 10
PERSON_ALL_RULE = (
    f"all: everyone reconstructed in at least {PERSON_MIN_FRAMES} frames, each under people/ID/; "
    "the root's detections are the subject's (" + PERSON_RULE + ")"
)


def choose_person(people: People) -> int:
    """The subject's identity for ``--person auto`` (see :data:`PERSON_RULE`)."""
    if people.n_people == 0:
        raise ValueError("no person was seen in two views")
    vf = people.view_frames()
    err = np.array(
        [r["median_reproj_error_px"] if r["median_reproj_error_px"] is not None else np.inf for r in people.record()]
    )
    order = np.lexsort((err, -vf))  # most view-frames first, then least error
    return int(people.ids[order[0]])


def pick_person(people: People, person: str) -> tuple[int | None, dict]:
    """Who ``--person`` names: ``person`` "auto" (:func:`choose_person`), "all" or an id. Returns (the id, or
    None when nobody was seen in two views with "auto" or "all"; the record for run.json: ``people`` and
    ``person``). With "all" the id is the subject's (as "auto") and ``person["written"]`` lists everyone
    :data:`PERSON_ALL_RULE` keeps. Raises MvcapInputError for an id that is not there."""
    from mvcap.errors import MvcapInputError

    record = {"people": people.record()}
    if person == "all":
        written = [r["id"] for r in record["people"] if r["frames"] >= PERSON_MIN_FRAMES]
        chosen = choose_person(people) if people.n_people else None
        record["person"] = {"rule": PERSON_ALL_RULE, "requested": person, "chosen": chosen, "written": written}
        return chosen, record
    if people.n_people == 0 and person == "auto":
        record["person"] = {"rule": PERSON_RULE, "requested": person, "chosen": None}
        return None, record
    chosen = choose_person(people) if person == "auto" else int(person)
    if chosen not in people.ids:
        listing = (
            "; ".join(f"{r['id']}: {r['frames']} frames, {r['view_frames']} view-frames" for r in record["people"])
            or "nobody seen in two views"
        )
        raise MvcapInputError(f"--person {person}: no such person here (found {listing})")
    record["person"] = {"rule": PERSON_RULE if person == "auto" else "--person", "requested": person, "chosen": chosen}
    return chosen, record


def _normalised(rig: Rig, names: list[str], cand: list[list[np.ndarray]], min_conf: float):
    """Per view and frame: (P, K, 2) undistorted normalised coordinates and (P, K) weights (one
    undistortion call per view)."""
    out = []
    for v, n in enumerate(names):
        arrays = [np.asarray(p, np.float64).reshape(len(p), -1, 3) if len(p) else None for p in cand[v]]
        K = next((a.shape[1] for a in arrays if a is not None), 0)
        flat = np.concatenate([a for a in arrays if a is not None]) if K else np.zeros((0, 0, 3))
        ok = np.isfinite(flat[..., :2]).all(-1) & np.isfinite(flat[..., 2]) & (flat[..., 2] >= min_conf)
        xy = (
            rig[n].undistort_points(np.where(ok[..., None], flat[..., :2], 0.0), normalized=True)
            if flat.size
            else flat[..., :2]
        )
        xy, w = np.where(ok[..., None], xy, 0.0), np.where(ok, flat[..., 2], 0.0)
        frames, at = [], 0
        for a in arrays:
            P = 0 if a is None else len(a)
            frames.append((xy[at : at + P], w[at : at + P]))
            at += P
        out.append(frames)
    return out


def _pair_errors(Rt, f, obs, t0: int, t1: int, min_common: int, flip: np.ndarray | None = None) -> dict:
    """Affinities of every pair of skeletons in two views, frames t0..t1-1: one triangulation per pair of views.

    obs[v][t] = ((P, K, 2), (P, K)). flip: (K,) the left/right permutation of the keypoint set; with it,
    each keypoint's error is the smaller of the labels as given and swapped in the second view, so that
    a detector's left/right swap in one view (common seen from behind) does not split a person. Returns {t: [(error px, (a, i), (b, j)), ...]} (median over the
    keypoints confident in both; pairs sharing fewer than ``min_common`` keypoints are left out).
    """
    V = len(Rt)
    out: dict = {}
    for a in range(V):
        for b in range(a + 1, V):
            keys, xys, ws = [], [], []
            for t in range(t0, t1):
                (xa, wa), (xb, wb) = obs[a][t], obs[b][t]
                Pa, Pb = len(xa), len(xb)
                if Pa == 0 or Pb == 0:
                    continue
                K = xa.shape[1]
                xy = np.stack(np.broadcast_arrays(xa[:, None], xb[None]), 3)  # (Pa, Pb, K, 2 views, 2)
                both = (wa[:, None] > 0) & (wb[None] > 0)
                w = np.stack([np.where(both, wa[:, None], 0.0), np.where(both, wb[None], 0.0)], -1)  # (Pa, Pb, K, 2)
                keys += [(t, i, j) for i in range(Pa) for j in range(Pb)]
                xys.append(xy.reshape(Pa * Pb * K, 2, 2))
                ws.append(w.reshape(Pa * Pb * K, 2))
            if not keys:
                continue
            pair, fp = Rt[[a, b]], f[[a, b]]
            xy, w = np.concatenate(xys), np.concatenate(ws)
            err = _pair_keypoint_errors(pair, fp, xy, w, len(keys))
            if flip is not None:
                K = xy.shape[0] // len(keys)
                xs = xy.reshape(len(keys), K, 2, 2).copy()
                ws_ = w.reshape(len(keys), K, 2).copy()
                xs[:, :, 1], ws_[:, :, 1] = xs[:, flip, 1], ws_[:, flip, 1]
                both = (ws_ > 0).all(-1, keepdims=True)
                err = np.fmin(
                    err,
                    _pair_keypoint_errors(
                        pair, fp, xs.reshape(-1, 2, 2), np.where(both, ws_, 0.0).reshape(-1, 2), len(keys)
                    ),
                )
            counts = (~np.isnan(err)).sum(-1)
            med = np.nanmedian(np.where(counts[:, None] > 0, err, 0.0), -1)
            for (t, i, j), m, c in zip(keys, med, counts):
                if c >= min_common:
                    out.setdefault(t, []).append((float(m), (a, i), (b, j)))
    return out


def _pair_keypoint_errors(pair, fp, xy, w, n: int) -> np.ndarray:
    """(n, K) pixel error per keypoint of n skeleton pairs triangulated from two views (the worse of the two;
    inf behind a camera; NaN where a keypoint is not seen in both). xy: (n*K, 2, 2), w: (n*K, 2)."""
    err = pixel_errors(pair, fp, dlt(pair, xy, w, fp), xy, w).reshape(n, -1, 2)
    return np.where(np.isnan(err).any(-1), np.nan, err.max(-1))


def _group(edges: list, threshold_px: float) -> list[dict]:
    """Greedy complete-linkage grouping of one frame's skeletons: pairs merged best first while every
    pair across the two groups is below ``threshold_px`` and no view appears twice. Returns the groups
    ({view: skeleton index}) of two views or more."""
    cost = {}
    for m, na, nb in edges:
        cost[(na, nb)] = cost[(nb, na)] = m
    group_of: dict = {}
    for m, na, nb in sorted(edges, key=lambda e: e[0]):
        if m >= threshold_px:
            break
        ga = group_of.get(na, {na[0]: na[1]})
        gb = group_of.get(nb, {nb[0]: nb[1]})
        if ga is gb or set(ga) & set(gb):
            continue
        if any(
            cost.get(((va, pa), (vb, pb)), np.inf) >= threshold_px for va, pa in ga.items() for vb, pb in gb.items()
        ):
            continue
        merged = {**ga, **gb}
        for v, p in merged.items():
            group_of[(v, p)] = merged
    groups, seen = [], set()
    for g in group_of.values():
        if id(g) not in seen:
            seen.add(id(g))
            groups.append(g)
    return groups


def _frame_people(
    Rt, f, obs, frame_groups: list[tuple[int, dict]], min_common: int
) -> list[tuple[int, dict, np.ndarray, float]]:
    """Triangulate every group (all frames at once): (t, group, centre (3,) m, median px error)."""
    if not frame_groups:
        return []
    V = len(Rt)
    K = next(obs[v][t][0].shape[1] for t, g in frame_groups for v in g)
    xy = np.zeros((len(frame_groups), K, V, 2))
    w = np.zeros((len(frame_groups), K, V))
    for n, (t, g) in enumerate(frame_groups):
        for v, p in g.items():
            xy[n, :, v], w[n, :, v] = obs[v][t][0][p], obs[v][t][1][p]
    X = dlt(Rt, xy.reshape(-1, V, 2), w.reshape(-1, V), f).reshape(len(frame_groups), K, 3)
    err = pixel_errors(Rt, f, X.reshape(-1, 3), xy.reshape(-1, V, 2), w.reshape(-1, V)).reshape(len(frame_groups), K, V)
    out = []
    for n, (t, g) in enumerate(frame_groups):
        ok = np.isfinite(X[n]).all(-1)
        e = err[n][~np.isnan(err[n])]
        if ok.sum() < min_common or e.size == 0:
            continue
        out.append((t, g, np.median(X[n][ok], 0), float(np.median(e))))
    return out


_CHUNK = 128


def associate_people(
    rig: Rig,
    names: list[str],
    candidates: list[list[np.ndarray]],
    frame_times: np.ndarray,
    config: AssociationConfig = AssociationConfig(),
    flip: np.ndarray | None = None,
    view_tracks: list[list[np.ndarray]] | None = None,
) -> People:
    """Find the people in every frame and follow them over time (see the module docstring).

    candidates[v][t]: (P, K, 3) skeletons of view ``names[v]`` at frame t (pixels of the distorted
    image, confidence), P >= 0, in any order. frame_times: (T,) seconds. flip: the keypoint set's
    left/right permutation (``KeypointSet.flip_permutation``), to be robust to left/right swaps.
    view_tracks[v][t]: (P,) the within-view track id of each skeleton (from a detector that tracks;
    None: OpenPose-style files without ids). A person whose skeletons continue a track's within-view
    tracks in some view (and contradict none) is that track's, wherever its triangulated centre lands:
    with a short baseline or a noisy view the centre can jump further than anyone walks.
    """
    from scipy.optimize import linear_sum_assignment

    cfg = config
    _, Rt, f = camera_arrays(rig, list(names))
    T, V = len(frame_times), len(names)
    obs = _normalised(rig, list(names), candidates, cfg.min_confidence)
    found: list[tuple[int, dict, np.ndarray, float]] = []
    for t0 in range(0, T, _CHUNK):  # bounded memory: a chunk of frames per triangulation
        t1 = min(T, t0 + _CHUNK)
        edges = _pair_errors(Rt, f, obs, t0, t1, cfg.min_common, flip)
        groups = [(t, g) for t in range(t0, t1) for g in _group(edges.get(t, []), cfg.threshold_px) if len(g) >= 2]
        found += _frame_people(Rt, f, obs, groups, cfg.min_common)
    by_frame: dict[int, list] = {}
    for t, g, c, e in found:
        by_frame.setdefault(t, []).append((g, c, e))
    tracks: list[dict] = []  # {"last": (3,) m, "t": frame of the last sighting, "rows": {t: (group, centre, err)}}
    times = np.asarray(frame_times, np.float64)
    for t in sorted(by_frame):
        groups = by_frame[t]
        cost = np.full((len(tracks), len(groups)), np.inf)
        for i, tr in enumerate(tracks):
            dt = times[t] - times[tr["t"]]
            gate = cfg.gate_m + cfg.max_speed_m_s * dt if dt <= cfg.lost_after_s else cfg.refind_m
            last = tr["rows"][tr["t"]][0]
            for j, (g, c, _) in enumerate(groups):
                d = float(np.linalg.norm(c - tr["last"]))
                shared = conflicts = 0
                if view_tracks is not None and dt <= cfg.lost_after_s:
                    for v, p in g.items():
                        if v in last:
                            same = view_tracks[v][t][p] == view_tracks[v][tr["t"]][last[v]]
                            shared, conflicts = shared + same, conflicts + (not same)
                if shared and not conflicts:
                    cost[i, j] = 1e-3 * d / shared  # the same skeletons, followed within the views
                elif d <= gate:
                    cost[i, j] = d
        taken = set()
        if tracks and np.isfinite(cost).any():
            big = 1e6
            rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, big))
            for i, j in zip(rows, cols):
                if cost[i, j] < big:
                    tracks[i]["last"], tracks[i]["t"] = groups[j][1], t
                    tracks[i]["rows"][t] = groups[j]
                    taken.add(j)
        for j, g in enumerate(groups):
            if j not in taken:
                tracks.append({"last": g[1], "t": t, "rows": {t: g}})
    N = len(tracks)
    index = np.full((N, T, V), -1, np.int64)
    centre = np.full((N, T, 3), np.nan)
    error = np.full((N, T), np.nan)
    for n, tr in enumerate(tracks):
        for t, (g, c, e) in tr["rows"].items():
            for v, p in g.items():
                index[n, t, v] = p
            centre[n, t], error[n, t] = c, e
    return People(
        np.arange(N), index, centre, error, tuple(names), times, {k: getattr(cfg, k) for k in cfg.__dataclass_fields__}
    )
