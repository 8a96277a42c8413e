"""Bad input never ends in a wrong body with exit 0 (issue 17): one table of cases.

Each case builds its own tiny inputs, runs one ``mvcap`` command through the real
entry point and states what must happen: the exit code, words the message must
contain, and optionally a check of the files afterwards. A case that is given an
earlier run folder (``w.finished_run()``) and is refused must leave that folder
exactly as it was. The next case is one line in CASES.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from conftest import call, circle_rig, counter_frames, write_keypoint_capture, write_openpose
from mvcap.calib.camera import Rig
from mvcap.calib.io import save_rig
from mvcap.io.video import write_video

FPS_ARGS = ["--fps", "30", "--no-refine"]  # imported keypoints at 30 fps; the fit to the triangulated keypoints only


# --- shared inputs, made once per module ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    """A synthetic body's 2D keypoints in 4 views (CAM.npz), its rig.yaml, and OpenPose BODY_25 / BODY_25B folders."""
    from mvcap.synth.keypoints import project_detections, walking_body
    from mvcap.synth.rigs import ring_rig

    root = tmp_path_factory.mktemp("bad_input")
    rig = ring_rig()
    cap = write_keypoint_capture(root, "npz")
    op = {}
    for kset, T in (("body25", 12), ("body25b", 6)):
        P = walking_body(T, keypoint_set=kset)
        dets = project_detections(rig, P, keypoint_set=kset)
        write_openpose(root / kset, dets)
        op[kset] = {"dir": root / kset, "points": P, "dets": dets}
    return {
        "root": root,
        "rig": rig,
        "calib": root / "rig.yaml",
        "npz": root / "npz",
        "joints": cap.joints,
        "op": op,
        "runs": {},
    }


def tree_digest(folder: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under ``folder``."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


# --- the workspace each case builds its inputs in -----------------------------------------------------------


class W:
    """A case's workspace: ``tmp`` (its own folder), the shared capture, helpers that write bad inputs."""

    def __init__(self, tmp: Path, shared: dict) -> None:
        self.tmp, self.s = tmp, shared
        self.guarded: list[tuple[Path, dict]] = []  # run folders that a refused case must leave untouched
        self.out = tmp / "out"

    # calibrations
    def rig_yaml(self, change: Callable, rig: Rig | None = None, name: str = "rig.yaml") -> Path:
        """rig.yaml of the shared rig with every camera changed by ``change(camera)``."""
        rig = rig or self.s["rig"]
        path = self.tmp / name
        save_rig(Rig(tuple(change(c) for c in rig), source=str(path)), path)
        return path

    def rig_text(self, edit: Callable[[str], str], name: str = "rig.yaml") -> Path:
        path = self.tmp / name
        path.write_text(edit(self.s["calib"].read_text()))
        return path

    # runs
    def run_args(self, calib=None, keypoints=None, out=None, *extra) -> list:
        return [
            "run",
            "--calib",
            calib or self.s["calib"],
            "--keypoints",
            keypoints or self.s["npz"],
            *FPS_ARGS,
            "-o",
            out or self.out,
            *extra,
        ]

    def finished_run(self, exports: str = "npz,glb,trc,bvh") -> Path:
        """A copy of a finished run of the shared capture (made once per module), guarded."""
        runs = self.s["runs"]
        if exports not in runs:
            src = self.s["root"] / f"run_{exports.replace(',', '_')}"
            code, _, err = call(self.run_args(None, None, src, "--export", exports))
            assert code == 0, err
            runs[exports] = src
        dst = self.tmp / "earlier_run"
        shutil.copytree(runs[exports], dst)
        self.out = dst
        self.guarded.append((dst, tree_digest(dst)))
        return dst

    # videos
    def videos(self, n: int = 4, frames: int = 20, noise: bool = False) -> tuple[list[Path], Path]:
        """``n`` tiny 25 fps videos named after the cameras of a circle rig, and its rig.yaml."""
        rig = circle_rig(n)
        paths = []
        rng = np.random.default_rng(0)
        for cam in rig:
            p = self.tmp / "videos" / f"{cam.name}.mp4"
            imgs = (
                [(rng.random((48, 64, 3)) * 255).astype(np.uint8) for _ in range(frames)]
                if noise
                else counter_frames(frames)
            )
            write_video(p, imgs, fps=25)
            paths.append(p)
        calib = self.tmp / "circle.yaml"
        save_rig(rig, calib)
        return paths, calib


# --- the cases --------------------------------------------------------------------------------------------------


def _scaled(k: float):
    return lambda c: c.with_(t=c.t * k)


def _mm_file_saying_m(w: W) -> Path:
    return w.rig_yaml(_scaled(1000.0))  # written as metres: the numbers are millimetres


def _opengl_axes(w: W) -> Path:
    gl = np.diag([1.0, -1.0, -1.0])  # OpenGL's camera (y up, looking down -z) taken for OpenCV's
    return w.rig_yaml(lambda c: c.with_(R=gl @ c.R, t=gl @ c.t))


def _focal_in_mm(w: W) -> Path:
    return w.rig_yaml(lambda c: c.with_(K=np.array([[4.0, 0, c.K[0, 2]], [0, 4.0, c.K[1, 2]], [0, 0, 1]])))


def _cameras_swapped(w: W) -> Path:
    cams = list(w.s["rig"])  # cam01 and cam02 trade places: every check of the file alone passes
    a, b = cams[0], cams[1]
    cams[0], cams[1] = a.with_(R=b.R, t=b.t), b.with_(R=a.R, t=a.t)
    return w.rig_yaml(lambda c: c, rig=Rig(tuple(cams)))


def _check_disagree(w: W, out: str, err: str) -> None:
    warnings = json.loads((w.out / "quality.json").read_text())["warnings"]
    assert any("views disagree" in x for x in warnings), warnings


def _transposed(w: W) -> Path:
    return w.rig_yaml(lambda c: c.with_(R=c.R.T))


def _one_camera(w: W) -> list:
    calib = w.rig_yaml(lambda c: c, rig=w.s["rig"].subset(["cam01"]))
    kp = w.tmp / "kp1"
    kp.mkdir()
    shutil.copy(w.s["npz"] / "cam01.npz", kp / "cam01.npz")
    return w.run_args(calib, kp)


def _malicious_body_model(w: W) -> list:
    class Evil:
        def __reduce__(self):
            return (Path.touch, (w.tmp / "pwned",))

    (w.tmp / "SMPL_EVIL.pkl").write_bytes(pickle.dumps({"v_template": Evil()}))
    return w.run_args(None, None, None, "--body-model", w.tmp / "SMPL_EVIL.pkl")


def _crafted_checkpoint(w: W) -> list:
    class Evil:
        def __reduce__(self):
            return (Path.touch, (w.tmp / "pwned",))

    cfg = w.tmp / "tiny.yaml"
    cfg.write_text("train:\n  steps: 1\n  batch_size: 1\n  val_size: 1\n  threads: 1\n")
    (w.tmp / "train").mkdir()
    import torch

    torch.save({"model": {}, "config": {}, "evil": Evil()}, w.tmp / "train" / "last.pt")
    return ["train", cfg, "-o", w.tmp / "train"]


def _gap_in_one_camera(w: W) -> list:
    op = w.s["op"]["body25"]
    kp = write_openpose(w.tmp / "gap", op["dets"], skip={"cam01": range(4, 9)}, empty={"cam03": [2]})
    return w.run_args(None, kp, None, "--export", "npz")


def _check_gap(w: W, out: str, err: str) -> None:
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.geometry.triangulation import Triangulation

    tri = Triangulation.load(w.out / "triangulation.npz")
    P = w.s["op"]["body25"]["points"]
    ok = tri.keypoints3d[..., 3] > 0
    err3d = np.linalg.norm(tri.keypoints3d[..., :3] - P, axis=-1)[ok]
    assert np.median(err3d) < 0.01 and err3d.max() < 0.05  # paired by frame number: no slip
    assert load_smpl_npz(w.out / "smpl.npz").n_frames == 12
    with np.load(w.out / "detections" / "cam01.npz") as z:
        assert not z["present"][4:9].any() and z["present"][[0, 3, 9, 11]].all()
    quality = json.loads((w.out / "quality.json").read_text())
    assert quality["cameras"]["cam01"]["missing_frames"] == 5 and quality["cameras"]["cam02"]["missing_frames"] == 0
    warnings = quality["warnings"]
    assert any("cam01" in x and "4-8" in x for x in warnings) and any(
        "cam03" in x and "no person" in x for x in warnings
    )


def _truncated_camera(w: W) -> list:
    videos, calib = w.videos(frames=40, noise=True)
    data = videos[2].read_bytes()
    videos[2].write_bytes(data[: len(data) // 2])
    return ["sync", *videos, "--calib", calib, "-o", w.tmp / "sync.npz", "--json"]


def _check_truncated(w: W, out: str, err: str) -> None:
    s = json.loads(out)
    assert s["frames"] == 40  # the other cameras carry on
    missing = {r["camera"]: r["missing"] for r in s["cameras"]}
    assert missing["cam01"] == missing["cam02"] == missing["cam04"] == 0 and 10 < missing["cam03"] < 30


def _corrupt_middle(w: W) -> list:
    videos, calib = w.videos(frames=40, noise=True)
    data = bytearray(videos[1].read_bytes())
    n = len(data)
    data[n // 2 : n // 2 + 3000] = b"\xff" * 3000
    videos[1].write_bytes(bytes(data))
    return ["detect", *videos, "--calib", calib, "-o", w.out]


def _check_corrupt(w: W, out: str, err: str) -> None:
    from mvcap.io.timeline import SyncTable

    table = SyncTable.load(w.out / "sync.npz")
    missing = (table.source_index < 0).sum(0)
    assert missing[1] > 0 and missing[[0, 2, 3]].sum() == 0
    detect = json.loads((w.out / "run.json").read_text())["stages"]["detect"]
    assert any("cam02" in x and "could not be decoded" in x for x in detect["warnings"])


def _moov_at_end_truncated(w: W) -> list:
    import av

    videos, calib = w.videos(frames=30, noise=True)
    rng = np.random.default_rng(1)
    with av.open(str(videos[0]), "w") as out:  # no faststart: the index goes last, as a camera writes it
        st = out.add_stream("libx264", rate=25)
        st.width, st.height, st.pix_fmt = 64, 48, "yuv420p"
        for _ in range(30):
            for p in st.encode(
                av.VideoFrame.from_ndarray((rng.random((48, 64, 3)) * 255).astype(np.uint8), format="rgb24")
            ):
                out.mux(p)
        for p in st.encode():
            out.mux(p)
    data = videos[0].read_bytes()
    videos[0].write_bytes(data[: len(data) // 2])  # the recording was interrupted
    return ["sync", *videos, "--calib", calib, "-o", w.tmp / "s.npz"]


def _fewer_exports(w: W) -> list:
    run = w.finished_run()
    w.guarded.clear()  # this one is meant to change the folder
    code, _, err = call(
        w.run_args(None, None, run, "--export", "npz")
    )  # the same fit: its exports are still current, kept
    manifest = json.loads((run / "run.json").read_text())
    assert code == 0 and "fit: unchanged" in err and (run / "body.glb").is_file()
    assert manifest["exports"]["body.glb"]["fit_key"] == manifest["stages"]["fit"]["key"]
    return w.run_args(
        None, None, run, "--export", "npz", "--filter", "one-euro"
    )  # a new fit: the old exports would be stale


def _check_fewer_exports(w: W, out: str, err: str) -> None:
    for f in ("body.glb", "keypoints.trc", "body.bvh"):
        assert not (w.out / f).exists(), f
    assert "fit: unchanged" not in err
    assert json.loads((w.out / "run.json").read_text()).get("exports", {}) == {}


def _other_trial(w: W) -> list:
    run = w.finished_run()
    other = w.tmp / "other_kp"
    shutil.copytree(w.s["npz"], other)
    with np.load(other / "cam02.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["keypoints"][..., 0] += 3.0
    np.savez(other / "cam02.npz", **arrays)
    return w.run_args(None, other, run)


def _damaged_result(w: W) -> list:
    run = w.finished_run("npz")
    w.guarded.clear()
    data = (run / "smpl.npz").read_bytes()
    (run / "smpl.npz").write_bytes(data[: len(data) // 3])
    return w.run_args(None, None, run, "--export", "npz")


def _check_damaged(w: W, out: str, err: str) -> None:
    from mvcap.export.smpl_npz import load_smpl_npz

    assert load_smpl_npz(w.out / "smpl.npz").valid.all()


def _read_only(w: W) -> list:
    run = w.finished_run("npz")
    _make_read_only(run)
    w.cleanup = lambda: _make_writable(run)
    return w.run_args(None, None, run, "--export", "npz", "--force")


def _make_read_only(path: Path) -> None:
    import os

    if os.geteuid() == 0:  # root ignores permission bits; the immutable flag stops even root
        if (
            shutil.which("chattr") is None
            or subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0
        ):
            pytest.skip("running as root without chattr +i: cannot make a folder read-only")
    else:
        path.chmod(0o555)


def _make_writable(path: Path) -> None:
    import os

    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(path)], capture_output=True)
    path.chmod(0o755)


def _swapped_videos(w: W) -> list:
    from run_fixtures import make_run

    path, _ = make_run(w.tmp)
    a, b = w.tmp / "videos" / "cam01.mp4", w.tmp / "videos" / "cam02.mp4"
    write_video(b, [np.full((72, 96, 3), 200, np.uint8)] * 6, fps=25)  # cam02's file now holds other footage
    a.rename(w.tmp / "x.mp4")
    b.rename(a)
    (w.tmp / "x.mp4").rename(b)
    return ["render", path]


def _missing_keypoint_folder(w: W) -> list:
    kp = w.tmp / "kp3"
    shutil.copytree(w.s["npz"], kp)
    (kp / "cam04.npz").unlink()
    return w.run_args(None, kp)


def _unrelated_captures(w: W) -> list:
    from mvcap.export.smpl_npz import load_smpl_npz, save_smpl_npz
    from dataclasses import replace

    run = w.finished_run("npz")
    r = load_smpl_npz(run / "smpl.npz")
    far = replace(
        r,
        trans=r.trans + [1.5, 0.0, 0.0],
        joints=r.joints + [1.5, 0.0, 0.0],
        model_keypoints=r.model_keypoints + [1.5, 0.0, 0.0],
    )
    save_smpl_npz(w.tmp / "other.npz", far)
    return ["eval", run, w.tmp / "other.npz"]


@dataclass(frozen=True)
class Case:
    id: str
    args: Callable[[W], list]  # builds the inputs in the workspace, returns the mvcap arguments
    code: int  # the exit code
    says: tuple[str, ...] = ()  # each must be in the messages (stderr)
    check: Callable[[W, str, str], None] | None = None  # more checks: (workspace, stdout, stderr)
    nothing_written: bool = False  # the output folder must not even be created
    slow: bool = False


CASES = [
    # 1: translations in mm in a file that says metres
    Case(
        "01-mm-in-a-metre-file",
        lambda w: w.run_args(_mm_file_saying_m(w)),
        2,
        ("refused", "--units mm", "--no-calib-checks"),
        nothing_written=True,
    ),
    Case("01-mm-in-a-metre-file-show", lambda w: ["calib", "show", _mm_file_saying_m(w)], 2, ("--units mm",)),
    Case("01-mm-with-units-accepted", lambda w: ["calib", "show", _mm_file_saying_m(w), "--units", "mm"], 0),
    # 2: a rig 1000 times too small, and the other sanity checks
    Case(
        "02-rig-1000x-too-small",
        lambda w: w.run_args(w.rig_yaml(_scaled(1e-3))),
        2,
        ("too close", "--units m"),
        nothing_written=True,
    ),
    Case("02-rig-too-small-show", lambda w: ["calib", "show", w.rig_yaml(_scaled(1e-3))], 2, ("too close",)),
    Case(
        "02-cameras-see-each-others-backs",
        lambda w: w.run_args(_opengl_axes(w)),
        2,
        ("look away", "OpenGL", "--no-calib-checks"),
        nothing_written=True,
    ),
    Case(
        "02-focal-length-in-mm",
        lambda w: w.run_args(_focal_in_mm(w)),
        2,
        ("focal length", "cam01", "1920x1080"),
        nothing_written=True,
    ),
    Case(
        "02-checks-apply-to-sync",
        lambda w: ["sync", *w.videos()[0], "--calib", w.rig_yaml(_scaled(1000.0), rig=circle_rig())],
        2,
        ("--units mm",),
    ),
    Case(
        "02-cameras-swapped-views-disagree",
        lambda w: w.run_args(_cameras_swapped(w), None, None, "--export", "npz"),
        0,
        ("views disagree", "median reprojection error"),
        _check_disagree,
        slow=True,
    ),
    Case(
        "02-no-frame-fits",
        lambda w: w.run_args(_transposed(w), None, None, "--export", "npz"),
        2,
        ("no frame that at least two views agree on", "No smpl.npz was written"),
        lambda w, o, e: not (w.out / "smpl.npz").exists() or pytest.fail(),
        slow=True,
    ),
    # 3: a --keypoint-set that the data contradict
    Case(
        "03-body25-named-on-body25b",
        lambda w: w.run_args(None, w.s["op"]["body25b"]["dir"], None, "--keypoint-set", "body25"),
        2,
        ("contradicts", "BODY_25B", "--keypoint-set body25b"),
    ),
    # 4: a gap in one camera's OpenPose files (and Pose2Sim's {} person, issue 11): paired by the frame number
    Case(
        "04-openpose-gap-paired-by-frame-number",
        _gap_in_one_camera,
        0,
        ("cam01", "no keypoint file for 5 of 12 frames", "without keypoints"),
        _check_gap,
        slow=True,
    ),
    # 5: one truncated camera among four: the others carry on
    Case("05-one-truncated-camera", _truncated_camera, 0, ("cam03", "ends early"), _check_truncated),
    # 6: a re-run with fewer exports removes the exports of the earlier fit
    Case("06-fewer-exports-on-rerun", _fewer_exports, 0, ("removed", "body.glb"), _check_fewer_exports, slow=True),
    # 7: another trial into an existing run folder
    Case(
        "07-other-trial-into-a-run-folder",
        _other_trial,
        2,
        ("holds a run of other inputs", "keypoints differs", "--force"),
        slow=True,
    ),
    # 8: a crafted last.pt does not run its code
    Case(
        "08-crafted-checkpoint",
        _crafted_checkpoint,
        2,
        ("refused", "nothing in it was run"),
        lambda w, o, e: not (w.tmp / "pwned").exists() or pytest.fail("the pickle's code ran"),
        slow=True,
    ),
    # 9: --units on every command that reads a calibration
    Case(
        "09-run-accepts-units",
        lambda w: w.run_args(_mm_file_saying_m(w), None, None, "--units", "mm", "--body-model", w.tmp / "b.pkl"),
        2,
        ("b.pkl",),
        nothing_written=True,
    ),  # past the calibration: the next check (the body model) speaks
    Case(
        "09-sync-accepts-units",
        lambda w: [
            "sync",
            *w.videos()[0],
            "--calib",
            w.rig_yaml(_scaled(1000.0), rig=circle_rig()),
            "--units",
            "mm",
            "-o",
            w.tmp / "s.npz",
        ],
        0,
    ),
    # 10: a read-only output folder
    Case("10-read-only-run-folder", _read_only, 2, ("not writable", "earlier_run"), slow=True),
    # 11: corruption in the middle of a video: a decoding fault per camera and frame
    Case(
        "11-corrupt-middle-of-a-video", _corrupt_middle, 0, ("cam02", "could not be decoded"), _check_corrupt, slow=True
    ),
    # 12: found before any stage runs
    Case("12-one-camera", _one_camera, 2, ("at least two",), nothing_written=True),
    Case(
        "12-mistyped-body-model",
        lambda w: w.run_args(None, None, None, "--body-model", w.tmp / "SMPL_NEUTAL.pkl"),
        2,
        ("SMPL_NEUTAL.pkl",),
        nothing_written=True,
    ),
    Case(
        "12-mistyped-estimator",
        lambda w: w.run_args(None, None, None, "--estimator", w.tmp / "weigths.pt"),
        2,
        ("weigths.pt",),
        nothing_written=True,
    ),
    Case(
        "12-malicious-body-model",
        _malicious_body_model,
        2,
        ("SMPL_EVIL.pkl",),
        lambda w, o, e: not (w.tmp / "pwned").exists() or pytest.fail("ran"),
        nothing_written=True,
    ),
    # 13: a damaged smpl.npz is redone, with a note
    Case("13-damaged-smpl-npz", _damaged_result, 0, ("smpl.npz is damaged",), _check_damaged, slow=True),
    # 14: render over videos that are not the run's
    Case("14-render-swapped-videos", _swapped_videos, 2, ("cam01", "not the video the run was made from", "--force")),
    # 15: an interrupted recording (MP4 index at the end, missing)
    Case("15-mp4-without-index", _moov_at_end_truncated, 2, ("cam01.mp4", "looks truncated")),
    # minor ones
    Case(
        "m-missing-keypoint-folder",
        _missing_keypoint_folder,
        2,
        ("unmatched cameras: cam04", "keypoint entries"),
        nothing_written=True,
    ),
    Case(
        "m-video-not-found",
        lambda w: ["run", *w.videos()[0][:3], w.tmp / "videos" / "cam9.mp4", "--calib", w.tmp / "circle.yaml"],
        2,
        ("not found", "cam9.mp4"),
    ),
    Case("m-eval-given-a-video", lambda w: ["eval", *w.videos(2)[0]], 2, ("is a video", "cam01.mp4")),
    Case("m-eval-unrelated-captures", _unrelated_captures, 0, ("probably different captures",), slow=True),
    Case(
        "m-json-error-object",
        lambda w: [*w.run_args(w.tmp / "nope.yaml"), "--json"],
        2,
        ("nope.yaml",),
        lambda w, o, e: json.loads(o)["ok"] is False and "nope.yaml" in json.loads(o)["error"] or pytest.fail(o),
    ),
    Case(
        "m-fps-0-with-keypoints",
        lambda w: [*w.run_args(), "--fps", "0"],
        2,
        ("--fps 0", "positive"),
        nothing_written=True,
    ),
    Case(
        "m-fps-0-with-videos",
        lambda w: ["run", *w.videos()[0], "--calib", w.tmp / "circle.yaml", "--fps", "0", "-o", w.out],
        2,
        ("--fps 0", "positive"),
        nothing_written=True,
    ),
]


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=[pytest.mark.slow] if c.slow else []) for c in CASES])
def test_bad_input(case: Case, shared, tmp_path):
    w = W(tmp_path, shared)
    try:
        args = case.args(w)
        code, out, err = call(args)
    finally:
        getattr(w, "cleanup", lambda: None)()
    text = " ".join(err.split())  # rich wraps long lines
    assert code == case.code, err
    assert "Traceback" not in err and "internal error" not in err, err
    for words in case.says:
        assert words in text, f"{words!r} not in: {err}"
    if case.code == 2:
        for folder, digest in w.guarded:
            assert tree_digest(folder) == digest, f"{folder} was changed by a refused run"
    if case.nothing_written:
        assert not w.out.exists()
    if case.check is not None:
        case.check(w, out, err)


@pytest.mark.slow
def test_ctrl_c_says_so(tmp_path):
    """A real SIGINT during a command: one line saying it was interrupted, exit 130.

    The test waits for events, not for a time: SIGINT once the training loop has logged two steps, then the
    child's exit. The caps are safety nets only (a hung child fails the test instead of hanging the suite), and
    the child's whole process group is killed in ``finally`` whatever happens (issue 26: a child left running)."""
    import signal

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("train:\n  steps: 100000\n  batch_size: 1\n  val_size: 1\n  threads: 1\n  log_every: 1\n")
    log = tmp_path / "stderr.txt"
    metrics = tmp_path / "t" / "metrics.jsonl"
    with open(log, "w") as fh:  # a file, not a pipe: a child that logs every step never blocks on a full pipe
        proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from mvcap.cli.main import entry; entry()",
                "train",
                str(cfg),
                "-o",
                str(tmp_path / "t"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=fh,
            text=True,
            start_new_session=True,  # its own process group, killed below
        )
        try:
            wait_until(
                lambda: proc.poll() is not None or (metrics.exists() and len(metrics.read_text().splitlines()) >= 2),
                "the training loop to log two steps",
            )
            assert proc.poll() is None, f"mvcap train ended before it was interrupted: {log.read_text()}"
            proc.send_signal(signal.SIGINT)
            wait_until(lambda: proc.poll() is not None, "mvcap train to stop after SIGINT")
        finally:
            kill_group(proc)
    err = log.read_text()
    assert proc.returncode == 130 and "interrupted" in err, err


#: the longest a test waits for an event from a child process: a safety net against a hung child, far above what
#: any machine needs (the events come in seconds), never a measure of speed
EVENT_CAP_S = 1800.0


def wait_until(event: Callable[[], bool], what: str, cap_s: float = EVENT_CAP_S) -> None:
    """Poll ``event()`` (every 0.2 s) until it is true; fail saying ``what`` after ``cap_s`` seconds."""
    import time

    t0 = time.monotonic()
    while not event():
        if time.monotonic() - t0 > cap_s:
            raise AssertionError(f"no sign of {what} after {cap_s:.0f} s")
        time.sleep(0.2)


def kill_group(proc: subprocess.Popen) -> None:
    """Kill ``proc``'s process group (started with ``start_new_session=True``) if anything of it is left, and reap it."""
    import os
    import signal

    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass  # the group is gone: the child and anything it started have exited
    proc.wait()
