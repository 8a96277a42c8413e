"""Extrinsic calibration of a rig from a board seen by several cameras at once.

1. Every camera's board detections give a board pose per frame (PnP on
   undistorted corners; IPPE's two planar solutions, the better one kept).
2. Every pair of cameras that saw the board in the same frames gets a relative
   pose (the medoid of the largest group of frames that agree); the view graph's
   maximum spanning tree (edges weighted by the frames that agree) chains all cameras
   to a reference camera.
3. A bundle adjustment (:mod:`mvcap.calib.bundle`) refines every camera and every
   board pose on all corners with a robust loss; views with a gross error are
   dropped and the adjustment redone.

A checkerboard's corners carry no id: the detector numbers them from one end of
the grid, and which end can change from view to view (a board whose pattern looks
the same turned by 180°, COLS + ROWS even, flips often; a square grid also turns by
90°). So every symmetry of the corner grid (:func:`board_symmetries`) is tried: in
step 2, per frame, the relative pose under each relabelling, the largest group of
frames that agree deciding; before step 3, each view's corners are relabelled to
agree with the board pose that the camera which saw it best gives. A ChArUco
board's corners have ids from their markers and need none of this. Cameras whose
median error stays far above the corner accuracy of their own views (the board
seen from behind through a transparent sheet, unsynchronised videos, wrong
intrinsics) are named in :attr:`ExtrinsicsResult.warnings`; a rig whose camera
centres are implausibly far apart or close together (a wrong unit in ``--board``)
is refused.

World frame: the board's in the reference frame (the frame seen by the most
cameras, then with the most corners; or the one chosen), as adjusted by the
bundle adjustment, in metres (+z into the board); or a camera's frame. The
world is one board observation, so it carries that view's pose error (a few mm
when two cameras saw it), while the cameras relative to each other are tighter.
Videos are paired by frame index: they must be synchronised (start together, same rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mvcap.calib.boards import Board, BoardDetection
from mvcap.calib.bundle import BundleObservations, BundleSettings, bundle_adjust
from mvcap.calib.camera import Camera, Rig
from mvcap.calib.sanity import MAX_SPREAD_M, MIN_SPREAD_M
from mvcap.errors import MvcapInputError
from mvcap.rotations import axis_angle_to_matrix_np, rotation_angle_deg

# detections per camera: {frame index: BoardDetection}
CameraDetections = dict[int, BoardDetection]
#: a camera's median error after the adjustment above this many times its views' one-view RMS, and above
#: the floor (pixels), is warned about: the rig does not explain what the camera saw
RESIDUAL_RATIO = 3.0
RESIDUAL_FLOOR_PX = 0.5


def _inv(R, t):
    return R.T, -R.T @ t


def _compose(Ra, ta, Rb, tb):
    """(Ra, ta) ∘ (Rb, tb): x -> Ra (Rb x + tb) + ta."""
    return Ra @ Rb, Ra @ tb + ta


def board_symmetries(board: Board) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The rigid motions of the board's plane that map its corner grid onto itself, identity first.

    Each is (R (3, 3), t (3,) metres, perm (N,) int) with ``object_points()[perm] == object_points() @ R.T + t``:
    corner k seen where the detector put it, relabelled ``perm[k]``, is the board turned by (R, t).
    A checkerboard whose pattern looks the same turned by 180° (COLS + ROWS even): that turn about its centre,
    and ±90° when the grid is square. An asymmetric checkerboard (COLS + ROWS odd; OpenCV numbers its corners
    from the same end in every view) and ChArUco (ids from the markers): none."""
    obj = board.object_points()
    out = [(np.eye(3), np.zeros(3), np.arange(len(obj)))]
    c, r = board.corner_grid
    if board.kind != "checker" or (c + r) % 2:
        return out
    centre = obj.mean(0)
    turns = [180] + ([90, 270] if c == r else [])
    for deg in turns:
        a = np.radians(deg)
        R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]]).round(12)
        t = centre - R @ centre
        moved = obj @ R.T + t
        d = np.linalg.norm(moved[:, None] - obj[None], axis=-1)
        perm = np.argmin(d, 1)
        assert np.allclose(d[np.arange(len(obj)), perm], 0.0, atol=1e-9 * max(board.square, 1.0))
        out.append((R, t, perm))
    return out


def board_pose(board: Board, cam: Camera, det: BoardDetection) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Board -> camera (R, t) from one detection, and its RMS reprojection error (px); None if PnP fails."""
    obj = board.object_points()[det.ids]
    xy = cam.undistort_points(det.corners, normalized=True)
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, xy, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error:
        return None
    best = None
    for rv, tv in zip(rvecs[:n], tvecs[:n]):
        R = axis_angle_to_matrix_np(rv.ravel())
        t = tv.ravel()
        if np.any((obj @ R.T + t)[:, 2] <= 0):
            continue
        proj = cam.with_(R=R, t=t).project(obj)
        rms = float(np.sqrt(np.mean(np.sum((proj - det.corners) ** 2, -1))))
        if best is None or rms < best[2]:
            best = (R, t, rms)
    return best


@dataclass(frozen=True)
class ExtrinsicsResult:
    """rig: the calibrated cameras; per_camera: name -> {frames, corners, median_px, rms_px};
    edges: view-graph tree edges (camera a, camera b, shared frames); world: how the world frame was chosen;
    dropped: (camera, frame) views removed as gross errors; relabelled: views of a symmetric board whose corners
    were renumbered to agree with the other cameras; warnings: what makes the rig doubtful (see the module docstring)."""

    rig: Rig
    per_camera: dict[str, dict]
    edges: list[tuple[str, str, int]]
    world: str
    dropped: list[tuple[str, int]]
    frames_used: int
    relabelled: int = 0
    warnings: tuple[str, ...] = ()

    def summary(self) -> dict:
        return {
            "cameras": self.rig.names,
            "per_camera": self.per_camera,
            "tree": [list(e) for e in self.edges],
            "world": self.world,
            "dropped_views": [list(d) for d in self.dropped],
            "frames_used": self.frames_used,
            "centres_m": {c.name: c.center.tolist() for c in self.rig},
            "views_relabelled": self.relabelled,
            "warnings": list(self.warnings),
        }


def _pose_gaps(Ra: np.ndarray, ta: np.ndarray, Rb: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) rotation angles (degrees) and translation distances between two stacks of poses (A, 3, 3), (B, 3, 3)."""
    c = (np.einsum("aij,bij->ab", Ra, Rb) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0))), np.linalg.norm(ta[:, None] - tb[None], axis=-1)


def _consensus_pose(
    cands: list[list[tuple[np.ndarray, np.ndarray]]], max_deg: float = 5.0, max_rel: float = 0.15
) -> tuple[tuple[np.ndarray, np.ndarray], int, bool]:
    """The relative pose most frames agree on.

    cands: per frame, the same number G of candidate poses (one per board symmetry, identity first).
    Two candidates agree within ``max_deg`` degrees and ``max_rel`` times the median baseline.
    Returns (the medoid of the agreeing candidates, one per frame; how many frames agree; whether
    another candidate, not the same pose, had as many frames: the board's turn cannot be told)."""
    F, G = len(cands), len(cands[0])
    R = np.stack([p[0] for fc in cands for p in fc])
    t = np.stack([p[1] for fc in cands for p in fc])
    scale = float(np.median(np.linalg.norm(t, axis=1))) + 1e-9
    deg, dist = _pose_gaps(R, t, R, t)
    close = (deg < max_deg) & (dist < max_rel * scale)  # (F*G, F*G)
    agree = close.reshape(F * G, F, G).any(2)  # candidate -> frames with an agreeing candidate
    score = agree.sum(1)
    best = int(np.argmax(score))  # the first of the best: identity candidates come first in each frame
    tie = bool(((score == score[best]) & ~close[best]).any())
    near = np.where(close[best], deg[best], np.inf).reshape(F, G)
    members = [k * G + int(np.argmin(near[k])) for k in range(F) if agree[best, k]]
    return _medoid_pose([(R[i], t[i]) for i in members]), int(score[best]), tie


def _medoid_pose(poses: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    if len(poses) == 1:
        return poses[0]
    scale = np.median([np.linalg.norm(t) for _, t in poses]) + 1e-9
    n = len(poses)
    cost = np.zeros(n)
    for i in range(n):
        for j in range(n):
            if i != j:
                cost[i] += (
                    np.radians(rotation_angle_deg(poses[i][0], poses[j][0]))
                    + np.linalg.norm(poses[i][1] - poses[j][1]) / scale
                )
    return poses[int(np.argmin(cost))]


#: a board pose: board -> camera rotation (3, 3), translation (3,) metres, one-view RMS reprojection error (px)
BoardPose = tuple[np.ndarray, np.ndarray, float]


def _board_poses(
    board: Board, cams: dict[str, Camera], detections: dict[str, CameraDetections], max_view_rms_px: float
) -> dict[str, dict[int, BoardPose]]:
    """Step 1: camera -> {frame: board pose} from each view alone (:func:`board_pose`), views above
    ``max_view_rms_px`` left out; MvcapInputError naming the cameras that never saw the board."""
    poses: dict[str, dict[int, BoardPose]] = {}
    for n in cams:
        poses[n] = {}
        for f, det in detections[n].items():
            bp = board_pose(board, cams[n], det)
            if bp is not None and bp[2] <= max_view_rms_px:
                poses[n][f] = bp
    never = [n for n in cams if not poses[n]]
    if never:
        raise MvcapInputError(
            f"the board ({board.spec}) was never found in camera(s) {', '.join(never)}; "
            "check --board (size, square count, dictionary) and that those videos show the board"
        )
    return poses


def _relative_poses(
    names: list[str], poses: dict[str, dict[int, BoardPose]], sym_inv: list
) -> tuple[np.ndarray, dict, dict]:
    """Step 2: the view graph. Returns (shared (V, V) frames that agree on each pair's relative pose,
    {(i, j): cam i -> cam j (R, t) for i < j}, {(i, j): frames in common} of the pairs whose frames cannot tell
    how a symmetric board was turned). sym_inv: the inverse motions of :func:`board_symmetries`."""
    V = len(names)
    shared = np.zeros((V, V), int)
    rel: dict[tuple[int, int], tuple] = {}
    ambiguous: dict[tuple[int, int], int] = {}
    for i in range(V):
        for j in range(i + 1, V):
            common = sorted(set(poses[names[i]]) & set(poses[names[j]]))
            if not common:
                continue
            cand = []
            for f in common:
                Ri, ti, _ = poses[names[i]][f]
                Rj, tj, _ = poses[names[j]][f]
                inv_i = _inv(Ri, ti)
                cand.append(
                    [_compose(*_compose(Rj, tj, *g), *inv_i) for g in sym_inv]
                )  # cam i -> cam j, per relabelling of j
            rel[(i, j)], agree, tie = _consensus_pose(cand)
            shared[i, j] = shared[j, i] = agree
            if tie and len(sym_inv) > 1:
                ambiguous[(i, j)] = len(common)
    return shared, rel, ambiguous


def _spanning_tree(board: Board, names: list[str], shared: np.ndarray, rel: dict, ambiguous: dict, warnings: list[str]):
    """The view graph's maximum spanning tree (Prim) from the reference camera (the one sharing the most
    frames). Returns (ref, {camera index: ref -> camera (R, t)}, tree edges (a, b, shared frames)); a tree edge
    between cameras whose frames cannot tell the board's turn adds a warning to ``warnings``."""
    V = len(names)
    ref = int(np.argmax(shared.sum(1)))
    in_tree = {ref}
    to_ref = {ref: (np.eye(3), np.zeros(3))}  # stored as ref -> c
    edges = []
    while len(in_tree) < V:
        best = None
        for a in in_tree:
            for b in range(V):
                # edges whose frames tell how a symmetric board was turned first, then the most frames agreeing
                key = ((min(a, b), max(a, b)) not in ambiguous, shared[a, b])
                if b not in in_tree and shared[a, b] > 0 and (best is None or key > best[3]):
                    best = (a, b, shared[a, b], key)
        if best is None:
            lost = [names[b] for b in range(V) if b not in in_tree]
            raise MvcapInputError(
                f"camera(s) {', '.join(lost)} never saw the board in the same frames as camera(s) {', '.join(names[a] for a in sorted(in_tree))}; "
                "record the board where neighbouring cameras see it at the same time (videos must be synchronised)"
            )
        a, b, _, _ = best
        if (min(a, b), max(a, b)) in ambiguous:
            warnings.append(
                f"cameras {names[a]} and {names[b]} saw the board together in {ambiguous[(min(a, b), max(a, b))]} frame(s) that do not tell "
                f"how the symmetric board ({board.spec}) was turned; their relative pose may be off: record more frames seen by both, "
                "or use a board whose pattern is not symmetric (checker COLS + ROWS odd, or ChArUco)"
            )
        R_ab, t_ab = rel[(a, b)] if (a, b) in rel else _inv(*rel[(b, a)])  # cam a -> cam b
        to_ref[b] = _compose(R_ab, t_ab, *to_ref[a])  # ref -> b
        in_tree.add(b)
        edges.append((names[a], names[b], int(best[2])))
    return ref, to_ref, edges


def _frame_poses(
    names: list[str], poses: dict, detections: dict[str, CameraDetections], to_ref: dict, sym: list, sym_inv: list
):
    """Step 3: the board -> ref camera pose (R, t) of every frame, from the camera that saw it with the lowest
    error. With a symmetric board (``sym``, :func:`board_symmetries`; ``sym_inv`` their inverses) the other views'
    corners are relabelled to agree with that pose, in ``detections`` and ``poses`` (both changed in place).
    Returns (the frames, sorted; frame -> indices of the cameras that saw it; frame -> board -> ref; views relabelled)."""
    V = len(names)
    frames = sorted(set().union(*[set(poses[n]) for n in names]))
    seen_by = {f: [c for c in range(V) if f in poses[names[c]]] for f in frames}
    frame_ref = {}
    relabelled = 0
    for f in frames:
        c = min(seen_by[f], key=lambda c: poses[names[c]][f][2])
        Rb, tb, _ = poses[names[c]][f]
        frame_ref[f] = _compose(*_inv(*to_ref[c]), Rb, tb)  # board -> ref
        if len(sym) == 1:
            continue
        for o in seen_by[f]:  # relabel the other views' corners to agree with this board pose
            if o == c:
                continue
            Rp, tp = _compose(*to_ref[o], *frame_ref[f])  # board -> cam o, predicted
            Ro, to, rms = poses[names[o]][f]
            gaps = [rotation_angle_deg(_compose(Ro, to, *g)[0], Rp) for g in sym_inv]
            g = int(np.argmin(gaps))
            if g:
                det = detections[names[o]][f]
                detections[names[o]][f] = BoardDetection(sym[g][2][det.ids], det.corners)
                poses[names[o]][f] = (*_compose(Ro, to, *sym_inv[g]), rms)
                relabelled += 1
    return frames, seen_by, frame_ref, relabelled


def _world_frame(
    origin: str, names: list[str], frames: list[int], seen_by: dict, detections: dict[str, CameraDetections]
) -> int:
    """The frame whose board is the world (see :func:`calibrate_extrinsics`): N for "frame:N", else the frame
    seen by the most cameras, then with the most corners found, then the earliest. MvcapInputError for an
    origin that is none of board, frame:N (a frame where the board was found) or a camera name."""
    if origin.startswith("frame:"):
        try:
            f0 = int(origin.split(":", 1)[1])
        except ValueError:
            raise MvcapInputError(f"--origin {origin!r}: expected board, frame:N or a camera name") from None
        if f0 not in seen_by:
            raise MvcapInputError(
                f"--origin {origin}: the board was not found in frame {f0} (found in frames {frames[0]}..{frames[-1]}, {len(frames)} in all)"
            )
    else:
        # the frame seen by the most cameras; among those, the one with the most corners found
        f0 = max(frames, key=lambda f: (len(seen_by[f]), sum(len(detections[names[c]][f]) for c in seen_by[f]), -f))
    if origin not in ("board",) and not origin.startswith("frame:") and origin not in names:
        raise MvcapInputError(f"--origin {origin!r}: expected board, frame:N or a camera name ({', '.join(names)})")
    return f0


def _starting_point(intrinsics: list[Camera], to_ref: dict, frame_ref: dict, frames: list[int], f0: int):
    """The bundle adjustment's start in the world of frame f0's board: (cameras with world -> camera poses,
    (F, 3, 3) board -> world rotations, (F, 3) translations in metres, one per frame of ``frames``)."""
    Rw, tw = frame_ref[f0]  # world(board f0) -> ref
    start = []
    for c, cam in enumerate(intrinsics):
        R_c, t_c = _compose(*to_ref[c], Rw, tw)  # world -> ref -> c
        start.append(cam.with_(R=R_c, t=t_c))
    # board poses in the world: board -> world = (world -> ref)^-1 ∘ (board -> ref)
    Rwi, twi = _inv(Rw, tw)
    fR = np.stack([_compose(Rwi, twi, *frame_ref[f])[0] for f in frames])
    ft = np.stack([_compose(Rwi, twi, *frame_ref[f])[1] for f in frames])
    return start, fR, ft


def _board_observations(
    names: list[str], poses: dict, detections: dict[str, CameraDetections], fidx: dict[int, int]
) -> BundleObservations:
    """Every corner of every view with a board pose: camera index, frame index (``fidx``), corner id, pixels; weight 1."""
    obs_c, obs_f, obs_l, obs_uv = [], [], [], []
    for c, n in enumerate(names):
        for f in poses[n]:
            det = detections[n][f]
            obs_c.append(np.full(len(det), c))
            obs_f.append(np.full(len(det), fidx[f]))
            obs_l.append(det.ids)
            obs_uv.append(det.corners)
    return BundleObservations(
        np.concatenate(obs_c),
        np.concatenate(obs_f),
        np.concatenate(obs_l),
        np.concatenate(obs_uv),
        np.ones(sum(map(len, obs_c))),
    )


def _adjust(
    start: list[Camera],
    frame_poses: tuple,
    local: np.ndarray,
    obs: BundleObservations,
    ref: int,
    loss: str,
    names: list[str],
    frames: list[int],
):
    """Step 4: the bundle adjustment of cameras and board poses (``frame_poses``: (F, 3, 3), (F, 3) board -> world),
    the reference camera held; views (camera, frame) with a gross error (RMS above 3 px and 5 times the median
    view's) are dropped and the adjustment redone, at most 3 adjustments in all.
    Returns (the last result, the observations it used, the (camera name, frame) views dropped)."""
    fR, ft = frame_poses
    dropped: list[tuple[str, int]] = []
    for attempt in range(3):
        # gauge: the reference camera is held; the world is re-anchored on the adjusted board of frame f0 after,
        # so that board's pose comes from every camera that saw it, not from the first PnP
        res = bundle_adjust(
            start,
            ft,
            local,
            obs,
            frame_R=fR,
            fixed_cameras=(ref,),
            settings=BundleSettings(loss=loss, f_scale_px=1.0, max_nfev=100),
        )
        # drop views (camera, frame) with a gross error
        key = obs.camera * (len(frames) + 1) + obs.frame
        uk, inv = np.unique(key, return_inverse=True)
        view_rms = np.sqrt(np.bincount(inv, res.errors_px**2) / np.bincount(inv))
        thr = max(3.0, 5 * float(np.median(view_rms)))
        bad = view_rms > thr
        if not bad.any() or attempt == 2:  # the last adjustment's errors are those of the views it used
            break
        for k in uk[bad]:
            dropped.append((names[int(k // (len(frames) + 1))], frames[int(k % (len(frames) + 1))]))
        obs = obs.subset(~bad[inv])
        start = list(res.cameras)
        fR, ft = res.frame_R, res.frame_t
    return res, obs, dropped


def _world_cameras(res, board_f0: int, f0: int, origin: str, names: list[str]) -> tuple[list[Camera], str]:
    """The adjusted cameras in the chosen world: the adjusted board of frame f0 (index ``board_f0`` among the
    adjusted frames), or the camera named ``origin``. Returns (cameras, how the world was chosen)."""
    # world := the adjusted board of frame f0 (board -> world was (R0, t0); make it the identity)
    R0, t0 = res.frame_R[board_f0], res.frame_t[board_f0]
    rig_cams = [c.with_(R=c.R @ R0, t=c.R @ t0 + c.t) for c in res.cameras]
    world = f"board in frame {f0}"
    if origin in names:
        c0 = rig_cams[names.index(origin)]
        R0, t0 = c0.R, c0.t  # world -> c0; new world = c0's frame: X_old = R0ᵀ (X_new - t0)
        rig_cams = [c.with_(R=c.R @ R0.T, t=c.t - c.R @ R0.T @ t0) for c in rig_cams]
        world = f"camera {origin}"
    return rig_cams, world


def _per_camera(
    names: list[str], res, obs: BundleObservations, frames: list[int], poses: dict, dropped: list, warnings: list[str]
) -> dict[str, dict]:
    """camera -> {frames, corners, median_px, rms_px, one_view_rms_px} after the adjustment (pixels); a camera
    that lost half its views or whose median error is far above its one-view fits adds a warning to ``warnings``."""
    per = {}
    for c, n in enumerate(names):
        e = res.errors_px[obs.camera == c]
        used = set(frames[k] for k in np.unique(obs.frame[obs.camera == c]))
        accuracy = (
            float(np.median([poses[n][f][2] for f in used])) if used else None
        )  # one-view PnP fits: corner accuracy
        per[n] = {
            "frames": len(used),
            "corners": int(len(e)),
            "median_px": float(np.median(e)) if len(e) else None,
            "rms_px": float(np.sqrt(np.mean(e**2))) if len(e) else None,
            "one_view_rms_px": accuracy,
        }
        views = len(poses[n])
        lost = sum(1 for cam, _ in dropped if cam == n)
        if lost and 2 * lost >= views:
            warnings.append(
                f"camera {n}: {lost} of its {views} views were left out for a gross error, so its pose rests on the few left: "
                "is its video in sync with the others (same start, same frame rate) and are its intrinsics its own?"
            )
        if len(e) and accuracy is not None and per[n]["median_px"] > max(RESIDUAL_FLOOR_PX, RESIDUAL_RATIO * accuracy):
            warnings.append(
                f"camera {n}: median reprojection error {per[n]['median_px']:.2f} px, against {accuracy:.2f} px when each of its views is "
                "fitted alone: the rig does not explain its views (the board seen from behind through a transparent sheet, "
                "videos out of sync, wrong intrinsics, or a board that moved or bent); do not trust this rig before checking"
            )
    return per


def _check_spread(rig: Rig, board: Board) -> None:
    """Refuse a rig whose camera centres are implausibly far apart or close together (a wrong unit in --board)."""
    V = len(rig)
    if V >= 2:
        d = rig.distances()[np.triu_indices(V, 1)]
        if d.max() > MAX_SPREAD_M or d.max() < MIN_SPREAD_M:
            raise MvcapInputError(
                f"the rig found from the board ({board.spec}) has its camera centres up to {d.max():.4g} m apart, outside the "
                f"{MIN_SPREAD_M * 100:.0f} cm to {MAX_SPREAD_M:.0f} m of a capture room, so it was not written: check the square "
                "size and its unit in --board (the side of one printed square, e.g. checker:4x7:60mm)"
            )


def calibrate_extrinsics(
    board: Board,
    intrinsics: list[Camera],
    detections: dict[str, CameraDetections],
    origin: str = "board",
    max_view_rms_px: float = 10.0,
    loss: str = "soft_l1",
) -> ExtrinsicsResult:
    """World->camera poses of every camera from synchronised board detections (steps 1-4 of the module docstring).

    intrinsics: the cameras (K, dist, size used; R, t ignored), in output order.
    detections: camera name -> {frame index: detection}.
    origin: "board" (the board in the frame seen by the most cameras), "frame:N" (the board in frame N)
      or a camera name (that camera at the origin, looking down +z).
    max_view_rms_px: views whose one-view board pose fits worse (pixels) are not used; loss: the adjustment's.
    Raises MvcapInputError when fewer than 2 cameras are given, a camera never saw the board,
    or the cameras do not share views that link them all.
    """
    names = [c.name for c in intrinsics]
    if len(names) < 2:
        raise MvcapInputError(
            f"extrinsics need at least 2 cameras seeing the board together (got {len(names)}: {', '.join(names)}); pass one video per camera"
        )
    cams = {c.name: c for c in intrinsics}
    detections = {n: dict(detections.get(n, {})) for n in names}  # relabelled below, the caller's left as given
    sym = board_symmetries(board)
    sym_inv = [_inv(R, t) for R, t, _ in sym]  # a view's pose relabelled by symmetry g: P ∘ G_g⁻¹
    warnings: list[str] = []
    poses = _board_poses(board, cams, detections, max_view_rms_px)
    shared, rel, ambiguous = _relative_poses(names, poses, sym_inv)
    ref, to_ref, edges = _spanning_tree(board, names, shared, rel, ambiguous, warnings)
    frames, seen_by, frame_ref, relabelled = _frame_poses(names, poses, detections, to_ref, sym, sym_inv)
    f0 = _world_frame(origin, names, frames, seen_by, detections)
    fidx = {f: k for k, f in enumerate(frames)}
    start, fR, ft = _starting_point([cams[n] for n in names], to_ref, frame_ref, frames, f0)
    obs = _board_observations(names, poses, detections, fidx)
    res, obs, dropped = _adjust(start, (fR, ft), board.object_points(), obs, ref, loss, names, frames)
    rig_cams, world = _world_cameras(res, fidx[f0], f0, origin, names)
    per = _per_camera(names, res, obs, frames, poses, dropped, warnings)
    rig = Rig(tuple(rig_cams), source="<extrinsics>", notes=(f"world frame: {world}, metres",))
    _check_spread(rig, board)
    return ExtrinsicsResult(rig, per, edges, world, dropped, len(np.unique(obs.frame)), relabelled, tuple(warnings))


def detect_in_videos(board: Board, videos: dict[str, str], step: int = 1, on_frame=None) -> dict[str, CameraDetections]:
    """Board detections in every ``step``-th frame of each camera's video (frame index = position in the video)."""
    from mvcap.io.video import VideoReader

    out: dict[str, CameraDetections] = {}
    for name, path in videos.items():
        dets: CameraDetections = {}
        for fr in VideoReader(path):
            if fr.index % step:
                continue
            d = board.detect(fr.image)
            if d is not None:
                dets[fr.index] = d
            if on_frame is not None:
                on_frame(1)
        out[name] = dets
    return out
