"""Known-answer tests for mvcap.geometry.triangulation on synthetic 1080p cameras."""

from __future__ import annotations


import numpy as np
import pytest

from mvcap.skeletons import BLAZEPOSE33, BODY25
from mvcap.detect.store import Detections
from mvcap.synth.keypoints import DetectorNoise, project_detections, walking_body
from mvcap.synth.rigs import ring_rig
from mvcap.errors import MvcapInputError
from mvcap.geometry import triangulation as tri


@pytest.fixture(scope="module")
def ring4_rig():
    return ring_rig(4)


def _obs(rig, X, conf=None):
    """World points (N, 3) -> normalised undistorted obs (N, V, 2) through the distorted pixels."""
    cams, Rt, f = tri.camera_arrays(rig, rig.names)
    xy = np.stack([c.undistort_points(c.project(X), normalized=True) for c in cams], 1)
    return Rt, f, xy


def test_weighted_dlt_is_exact_without_noise(ring4_rig):
    rng = np.random.default_rng(1)
    X = rng.uniform([-1, -1, 0], [1, 1, 2], (500, 3))
    Rt, f, xy = _obs(ring4_rig, X)
    w = rng.uniform(0.2, 1.0, (500, 4))
    for focal in (None, f):
        est = tri.dlt(Rt, xy, w, focal)
        assert np.abs(est - X).max() < 1e-6
    # any two views are enough; a single view is not
    w2 = w.copy()
    w2[:, 2:] = 0
    assert np.abs(tri.dlt(Rt, xy, w2) - X).max() < 1e-6
    w1 = w.copy()
    w1[:, 1:] = 0
    assert np.isnan(tri.dlt(Rt, xy, w1)).all()


def test_robust_rejects_a_200px_outlier_view(ring4_rig):
    rng = np.random.default_rng(2)
    X = rng.uniform([-1, -1, 0.5], [1, 1, 1.5], (300, 3))
    cams = list(ring4_rig)
    px = np.stack([c.project(X) for c in cams], 1) + rng.normal(0, 0.5, (300, 4, 2))
    bad = rng.integers(0, 4, 300)  # a different corrupted view for every point
    ang = rng.uniform(0, 2 * np.pi, 300)
    px[np.arange(300), bad] += 200 * np.stack([np.cos(ang), np.sin(ang)], -1)
    xy = np.stack([c.undistort_points(px[:, v], normalized=True) for v, c in enumerate(cams)], 1)
    _, Rt, f = tri.camera_arrays(ring4_rig, ring4_rig.names)
    w = np.full((300, 4), 0.9)
    plain = tri.dlt(Rt, xy, w, f)
    res = tri.triangulate_robust(Rt, f, xy, w, threshold_px=15)
    assert np.linalg.norm(plain - X, axis=1).max() > 0.03  # the outlier does hurt plain DLT
    assert np.linalg.norm(res.points - X, axis=1).max() < 0.01
    good = np.ones((300, 4))
    good[np.arange(300), bad] = 0
    np.testing.assert_allclose(res.points, tri.dlt(Rt, xy, w * good, f), atol=1e-9)  # = DLT on the good views
    assert not res.inliers[np.arange(300), bad].any()
    assert (res.n_views == 3).all() and res.valid.all()
    assert (res.errors[np.arange(300), bad] > 150).all()


def test_sequence_pelvis_with_corrupted_view_and_gaps(ring4_rig):
    T = 80
    P = walking_body(T)
    dets = project_detections(ring4_rig, P, noise=DetectorNoise(px=0.7), seed=3)
    li, ri = BLAZEPOSE33.hip_indices
    # cam02 is 200 px off on both hips in every frame
    d = dets["cam02"]
    kp = d.keypoints.copy()
    kp[:, [li, ri], 0] += 200
    dets["cam02"] = Detections(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    # a short gap (frames 10-12) and a long one (40-59): only one view sees the person
    for name in ("cam01", "cam03", "cam04"):
        d = dets[name]
        present = d.present.copy()
        present[10:13] = False
        present[40:60] = False
        dets[name] = Detections(d.camera, d.keypoints, d.box, present, d.keypoint_set, d.times)
    out = tri.triangulate_sequence(ring4_rig, dets, tri.TriangulationConfig(threshold_px=15, max_gap=5))
    truth = 0.5 * (P[:, li] + P[:, ri])
    seen = np.r_[0:10, 13:40, 60:T]
    assert np.linalg.norm(out.pelvis[seen] - truth[seen], axis=1).max() < 0.01
    assert (out.views_used[seen] == 3).all()
    # short gap interpolated and flagged, long gap flagged and left invalid
    assert out.pelvis_valid[10:13].all() and (out.flags[10:13] & tri.FLAG_INTERPOLATED).all()
    assert np.linalg.norm(out.pelvis[10:13] - truth[10:13], axis=1).max() < 0.05
    assert not out.pelvis_valid[40:60].any() and (out.flags[40:60] & tri.FLAG_GAP).all()
    assert np.isnan(out.pelvis[40:60]).all()
    # reprojection errors: NaN where a view saw nothing, small elsewhere
    assert np.isnan(out.reproj_error_px[40:60, 0]).all()
    assert np.nanmedian(out.reproj_error_px[seen][:, [0, 2, 3]]) < 2.0
    # keypoints3d: accurate where seen, NaN + quality 0 where not
    k3 = out.keypoints3d
    assert k3.shape == (T, 33, 4)
    err = np.linalg.norm(k3[seen, :, :3] - P[seen], axis=-1)
    assert np.nanmedian(err) < 0.005
    assert (k3[40:60, :, 3] == 0).all() and np.isnan(k3[40:60, :, :3]).all()
    assert ((k3[seen, :, 3] > 0.3) & (k3[seen, :, 3] <= 1)).mean() > 0.9


def test_left_right_swap_in_one_view_is_detected_and_undone(ring4_rig):
    T = 60
    P = walking_body(T, seed=5)
    dets = project_detections(ring4_rig, P, noise=DetectorNoise(px=0.5), seed=4)
    perm = BLAZEPOSE33.flip_permutation
    d = dets["cam03"]
    kp = d.keypoints.copy()
    kp[15:35] = kp[15:35, perm]  # the detector swapped left and right for 20 frames
    dets["cam03"] = Detections(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    out = tri.triangulate_sequence(ring4_rig, dets, tri.TriangulationConfig(threshold_px=15))
    assert out.swapped[15:35, 2].all()
    assert out.swapped.sum() == 20
    assert (out.flags[15:35] & tri.FLAG_SWAP_FIXED).all()
    err = np.linalg.norm(out.keypoints3d[..., :3] - P, axis=-1)
    assert np.nanmax(err) < 0.01
    # the swapped view is used again once fixed
    assert np.nanmax(out.reproj_error_px[15:35, 2]) < 3.0

    off = tri.triangulate_sequence(ring4_rig, dets, tri.TriangulationConfig(threshold_px=15, fix_swaps=False))
    assert not off.swapped.any()
    assert np.nanmax(off.reproj_error_px[15:35, 2]) > 20  # left uncorrected, the view disagrees


def test_swap_decision_temporal_rule():
    s = np.log(1.5)
    ev = np.zeros((9, 1))
    ev[[1, 2, 4, 5], 0] = 2.0  # strong swap, frame 3 weak between them -> filled
    ev[7, 0] = 2.0  # a lone strong swap between strong non-swaps -> kept, marked unstable
    ev[[6, 8], 0] = -2.0
    sw, unstable = tri._swap_decisions(ev, s)
    assert sw[:, 0].tolist() == [False, True, True, True, True, True, False, True, False]
    assert unstable[7, 0] and not unstable[3, 0]


def test_save_load_roundtrip(tmp_path, ring4_rig):
    P = walking_body(12)
    out = tri.triangulate_sequence(ring4_rig, project_detections(ring4_rig, P, keypoint_set="blazepose33"))
    out.save(tmp_path / "triangulation.npz")
    back = tri.Triangulation.load(tmp_path / "triangulation.npz")
    for k in (
        "pelvis",
        "pelvis_valid",
        "keypoints3d",
        "reproj_error_px",
        "views_used",
        "flags",
        "swapped",
        "frame_times",
    ):
        np.testing.assert_array_equal(getattr(back, k), getattr(out, k))
    assert list(back.camera_names) == ring4_rig.names and back.keypoint_set == "blazepose33"
    with np.load(tmp_path / "triangulation.npz") as z:
        assert z["keypoints3d"].shape == (12, 33, 4) and z["reproj_error_px"].shape == (12, 4)
        assert z["views_used"].shape == (12,) and z["pelvis"].shape == (12, 3)


def test_other_keypoint_sets_work(ring4_rig):
    P = walking_body(10, keypoint_set="body25")
    out = tri.triangulate_sequence(ring4_rig, project_detections(ring4_rig, P, keypoint_set="body25"))
    li, ri = BODY25.hip_indices
    assert np.abs(out.pelvis - 0.5 * (P[:, li] + P[:, ri])).max() < 2e-3


def test_bad_input_is_reported(ring4_rig):
    dets = project_detections(ring4_rig, walking_body(10))
    d = dets["cam02"]
    dets["cam02"] = Detections(d.camera, d.keypoints[:8], d.box[:8], d.present[:8], d.keypoint_set, d.times[:8])
    with pytest.raises(MvcapInputError, match="different frame counts.*cam02: 8"):
        tri.triangulate_sequence(ring4_rig, dets)
    with pytest.raises(MvcapInputError, match="camera.*'?nope"):
        tri.triangulate_sequence(ring4_rig, {"nope": d, "cam01": dets["cam01"]})
    with pytest.raises(MvcapInputError, match="at least 2"):
        tri.triangulate_sequence(ring4_rig, {"cam01": dets["cam01"]})


@pytest.mark.parametrize("group", ["legs", "upper_body"])
def test_a_flip_of_the_legs_alone_or_the_arms_alone_is_found_and_undone(ring4_rig, group):
    """Detectors seen from behind (or with crossed legs) swap left/right for one body part only."""
    T = 40
    P = walking_body(T, seed=7)
    dets = project_detections(ring4_rig, P, noise=DetectorNoise(px=0.5), seed=3)
    bit = 1 << list(BLAZEPOSE33.flip_groups).index(group)
    d = dets["cam02"]
    kp = d.keypoints.copy()
    kp[10:25] = kp[10:25][:, BLAZEPOSE33.group_flip_permutation(bit)]
    dets["cam02"] = Detections(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    out = tri.triangulate_sequence(ring4_rig, dets, tri.TriangulationConfig(threshold_px=15))
    assert (out.swap_groups[10:25, 1] == bit).all()
    assert out.swap_groups.sum() == 15 * bit  # nothing else, in no other view
    assert np.nanmax(np.linalg.norm(out.keypoints3d[..., :3] - P, axis=-1)) < 0.01
    repaired = tri.repair_swaps(np.stack([d.keypoints for d in dets.values()], 1), out.swap_groups, BLAZEPOSE33)
    clean = project_detections(ring4_rig, P, noise=DetectorNoise(px=0.5), seed=3)["cam02"].keypoints
    np.testing.assert_allclose(repaired[:, 1], clean)


def test_swap_groups_survive_a_save_and_older_files_read_as_whole_body(ring4_rig, tmp_path):
    T = 20
    P = walking_body(T, seed=5)
    dets = project_detections(ring4_rig, P, noise=DetectorNoise(px=0.5), seed=4)
    d = dets["cam03"]
    kp = d.keypoints.copy()
    kp[5:12] = kp[5:12][:, BLAZEPOSE33.group_flip_permutation(1)]
    dets["cam03"] = Detections(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    out = tri.triangulate_sequence(ring4_rig, dets, tri.TriangulationConfig(threshold_px=15))
    out.save(tmp_path / "t.npz")
    back = tri.Triangulation.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(back.swap_groups, out.swap_groups)
    old = dict(np.load(tmp_path / "t.npz"))
    del old["swap_groups"]
    np.savez(tmp_path / "old.npz", **old)
    legacy = tri.Triangulation.load(tmp_path / "old.npz")
    assert ((legacy.swap_groups == tri.ALL_GROUPS) == out.swapped).all()


def test_a_hip_unseen_in_every_view_gets_a_pelvis_from_the_other_hip_and_the_trunk(ring4_rig):
    T = 30
    P = walking_body(T, seed=2)
    dets = project_detections(ring4_rig, P, noise=DetectorNoise(px=0.5), seed=1)
    ri = BLAZEPOSE33.index("right_hip")
    for n, d in dets.items():
        kp = d.keypoints.copy()
        kp[8:22, ri, 2] = 0.0  # 14 frames: longer than the gap interpolation may bridge
        dets[n] = Detections(d.camera, kp, d.box, d.present, d.keypoint_set, d.times)
    out = tri.triangulate_sequence(ring4_rig, dets, tri.TriangulationConfig(threshold_px=15, max_gap=5))
    li = BLAZEPOSE33.index("left_hip")
    truth = 0.5 * (P[:, li] + P[:, ri])
    assert out.pelvis_valid.all()
    assert (out.flags[8:22] & tri.FLAG_PELVIS_FROM_TRUNK).all() and not (
        out.flags[:8] & tri.FLAG_PELVIS_FROM_TRUNK
    ).any()
    assert np.linalg.norm(out.pelvis[8:22] - truth[8:22], axis=1).max() < 0.03
    assert np.isnan(out.keypoints3d[8:22, ri, :3]).all()  # the hip itself is not invented
