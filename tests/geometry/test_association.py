"""Several people in view (mvcap/geometry/association.py): synthetic people walking crossing paths, seen by a
distorted ring rig, their skeletons shuffled in every view and frame, some hidden; association across
views, identities over time and the choice of the subject are checked against the ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import views_of
from mvcap.io.openpose import write_folder
from mvcap.synth.rigs import ring_rig
from mvcap.skeletons import get_keypoint_set
from mvcap.synth.keypoints import walking_body
from mvcap.geometry.association import AssociationConfig, associate_people, choose_person

FPS = 30.0


def crossing_people(n: int, T: int) -> np.ndarray:
    """(n, T, K, 3): n walkers; person 0 walks +x, person 1 walks -x 0.35 m beside it (their paths cross
    at t = T/2, shoulders nearly touching), person 2 walks across both along y."""
    s = np.linspace(0, 1, T)
    paths = [
        np.stack([-1.5 + 3 * s, 0 * s], -1),
        np.stack([1.5 - 3 * s, 0.35 + 0 * s], -1),
        np.stack([0.5 + 0 * s, -1.8 + 3.2 * s], -1),
    ]
    out = []
    for i in range(n):
        body = walking_body(T, FPS, seed=i)
        body[..., :2] += (paths[i] - body[:, :, :2].mean(1))[:, None]
        out.append(body)
    return np.stack(out)


def identity_map(people, truth, n_true: int):
    """{true person: the set of found ids that carried it}, over every view and frame."""
    found = {p: set() for p in range(n_true)}
    N, T, V = people.index.shape
    for k in range(N):
        for t in range(T):
            for v in range(V):
                i = people.index[k, t, v]
                if i >= 0:
                    found[truth[v][t][i]].add(int(people.ids[k]))
    return found


@pytest.mark.parametrize("n", [2, 3])
def test_crossing_people_keep_their_identities(n):
    rig = ring_rig(4)
    T = 60
    truth3d = crossing_people(n, T)
    # person 0 hidden from two views for a while: seen by the other two only
    cands, truth = views_of(rig, truth3d, 2.0, {(0, 0): range(20, 35), (1, 0): range(20, 35)})
    people = associate_people(rig, rig.names, cands, np.arange(T) / FPS)
    assert people.n_people == n
    found = identity_map(people, truth, n)
    assert all(len(ids) == 1 for ids in found.values()), found  # no identity switch, no person split in two
    assert len({next(iter(ids)) for ids in found.values()}) == n  # nobody merged with anybody
    # everyone reconstructed in every frame; their centres where they truly are
    assert (people.frames_seen() == T).all()
    for p, ids in found.items():
        k = next(iter(ids))
        err = np.linalg.norm(people.centre[k] - np.median(truth3d[p], 1), axis=-1)
        assert np.nanmedian(err) < 0.05
    assert np.nanmedian(people.error_px) < 5.0


def test_identity_kept_through_an_occlusion_and_refound_after_a_long_one():
    rig = ring_rig(4)
    T = 120
    truth3d = crossing_people(2, T)[:, :, :, :]
    truth3d[1] = truth3d[1][:, :, :] * 0 + truth3d[1][:1]  # person 1 stands still
    short = range(40, 50)  # person 0 hidden from every view for a third of a second
    long_ = range(60, 110)  # person 1 hidden from every view for 1.7 s, then back at the same place
    hide = {(v, 0): short for v in range(4)} | {(v, 1): long_ for v in range(4)}
    cands, truth = views_of(rig, truth3d, 2.0, hide)
    people = associate_people(rig, rig.names, cands, np.arange(T) / FPS, AssociationConfig(lost_after_s=1.0))
    found = identity_map(people, truth, 2)
    assert all(len(ids) == 1 for ids in found.values()), found
    assert people.n_people == 2


def test_the_subject_is_the_person_seen_most():
    rig = ring_rig(4)
    T = 40
    truth3d = crossing_people(2, T)
    # person 1 (the experimenter) is seen by only two views, and only for half the trial
    hide = {(0, 1): range(T), (1, 1): range(T), (2, 1): range(20, T), (3, 1): range(20, T)}
    cands, truth = views_of(rig, truth3d, 2.0, hide)
    people = associate_people(rig, rig.names, cands, np.arange(T) / FPS)
    found = identity_map(people, truth, 2)
    subject = choose_person(people)
    assert found[0] == {subject}
    rec = {r["id"]: r for r in people.record()}
    assert rec[subject]["view_frames"] == 4 * T and rec[subject]["frames"] == T


def test_within_view_tracks_hold_an_identity_when_the_centre_jumps():
    """Two cameras 0.3 m apart, 5 m from the person: 3 px of noise moves the triangulated centre by tens of
    centimetres from frame to frame. The detector's within-view tracks keep the person one identity."""
    from mvcap.calib.camera import Camera, Rig
    from mvcap.synth.rigs import look_at

    K = np.array([[1000.0, 0, 960], [0, 1000.0, 540], [0, 0, 1]])
    cams = []
    for i, x in enumerate((-0.15, 0.15)):
        R, t = look_at([x, -5.0, 1.2], [0.0, 0.0, 1.0])
        cams.append(Camera(f"cam{i + 1:02d}", (1920, 1080), K, np.zeros(5), R, t))
    rig = Rig(tuple(cams))
    T = 40
    truth3d = crossing_people(1, T)
    cands, truth = views_of(rig, truth3d, 6.0, {}, seed=3)
    tracks = [[np.zeros(len(c), np.int64) for c in view] for view in cands]  # one detector track per view
    fast = AssociationConfig(gate_m=0.05, max_speed_m_s=0.5)  # a gate the jumping centre breaks
    without = associate_people(rig, rig.names, cands, np.arange(T) / FPS, fast)
    with_ = associate_people(rig, rig.names, cands, np.arange(T) / FPS, fast, view_tracks=tracks)
    assert without.n_people > 1  # the centre alone splits the person
    assert with_.n_people == 1 and with_.frames_seen()[0] == T


@pytest.mark.slow
def test_mvcap_run_on_openpose_json_with_two_people(tmp_path, capsys):
    """OpenPose BODY_25 JSON with two people per file, in a different order in every file: `mvcap run`
    reconstructs the subject (the one every view sees), and `--person` the other."""
    import json

    from mvcap.calib.io import save_rig
    from mvcap.cli.main import entry
    from mvcap.export.smpl_npz import load_smpl_npz

    rig = ring_rig(4, size=(1280, 720), f=800.0)
    T = 24
    people3d = np.stack([walking_body(T, FPS, keypoint_set="body25", seed=s) for s in (0, 1)])
    people3d[0, ..., :2] += np.array([-0.7, 0.0])  # two people 1.4 m apart, walking their small circles
    people3d[1, ..., :2] += np.array([0.7, 0.0])
    hide = {(0, 1): range(T), (1, 1): range(T // 2)}  # person 1 is not seen by cam01 and, for half the time, cam02
    cands, truth = views_of(rig, people3d, 1.0, hide, seed=5)
    root = tmp_path / "kp"
    for v, cam in enumerate(rig.names):
        write_folder(root / cam, cands[v], "trial")
    save_rig(rig, tmp_path / "rig.yaml")
    inputs = ["run", "--keypoints", str(root), "--calib", str(tmp_path / "rig.yaml"), "--fps", str(FPS)]

    def run(out, *extra):
        with pytest.raises(SystemExit) as exc:
            entry([*inputs, "-o", str(out), "--export", "npz", "--no-refine", *extra])
        err = capsys.readouterr().err
        assert exc.value.code == 0, err
        return json.loads((out / "run.json").read_text())["stages"]["detect"], load_smpl_npz(out / "smpl.npz")

    def who(res) -> set:
        """The true person nearest the fitted hips in every frame."""
        names = list(res.keypoint_names)
        hips = [names.index("left_hip"), names.index("right_hip")]
        fitted = res.model_keypoints[:, hips].mean(1)  # (T, 3)
        true = people3d[:, :, [get_keypoint_set("body25").index(n) for n in ("left_hip", "right_hip")]].mean(
            2
        )  # (2, T, 3)
        return set(np.argmin(np.linalg.norm(true - fitted[None], axis=-1), 0).tolist())

    detect, res = run(tmp_path / "auto")
    assert [p["frames"] for p in detect["people"]] == [T, T] and detect["person"]["requested"] == "auto"
    subject = detect["person"]["chosen"]
    assert who(res) == {0}  # auto: the person every view sees
    assert res.valid.all() and np.nanmedian(res.reproj_error_px) < 5.0  # one body, not two stitched
    other = 1 - subject
    detect, res = run(tmp_path / "other", "--person", str(other))
    assert detect["person"] == {"rule": "--person", "requested": str(other), "chosen": other}
    assert who(res) == {1} and np.nanmedian(res.reproj_error_px) < 5.0
    with pytest.raises(SystemExit) as exc:
        entry([*inputs, "-o", str(tmp_path / "x"), "--person", "7"])
    assert exc.value.code == 2 and "--person 7: no such person" in capsys.readouterr().err
