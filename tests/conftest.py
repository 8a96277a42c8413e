"""Shared fixtures: a synthetic 4-camera rig and tiny videos written with PyAV."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from mvcap.calib.camera import Rig
from mvcap.synth.rigs import RingLens, ring_rig
from mvcap.cli.main import entry
from mvcap.io.openpose import frame_name, write_frame
from mvcap.io.video import write_video


# Model files and other caches go to a test folder, never the user's own cache.
os.environ.setdefault(
    "MVCAP_HOME", os.environ.get("MVCAP_TEST_HOME", str(Path(tempfile.gettempdir()) / "mvcap-test-home"))
)


def circle_rig(n: int = 4, radius: float = 3.0, height: float = 1.5, size=(64, 48), f: float = 60.0) -> Rig:
    """n cameras on a circle of ``radius`` m at ``height`` m (+z up), facing a point 1 m up."""
    lens = RingLens(distortion=(0.01, -0.005, 0.001, 0.0005, 0.0), off_centre=False)
    return dataclasses.replace(
        ring_rig(n, radius, height, size, f, lens, phase=0.0, stagger=0.0), source="<circle_rig>"
    )


def counter_frames(n: int, size=(64, 48), start: int = 0) -> list[np.ndarray]:
    """Frames whose mean grey level encodes the frame number (for checking sync)."""
    w, h = size
    return [np.full((h, w, 3), (8 * (start + i)) % 256, np.uint8) for i in range(n)]


def frame_number(image: np.ndarray, start: int = 0) -> int:
    return int(round(float(image.mean()) / 8.0)) - start


@pytest.fixture
def rig() -> Rig:
    return circle_rig()


@pytest.fixture
def write_rig_yaml(tmp_path: Path):
    """Write a Rig as rig.yaml (via the calibration writer) and return the path."""

    def _write(r: Rig, name: str = "rig.yaml") -> Path:
        from mvcap.calib.io import save_rig

        path = tmp_path / name
        save_rig(r, path)
        return path

    return _write


@pytest.fixture
def capture(tmp_path: Path, rig: Rig, write_rig_yaml):
    """Four 20-frame 25 fps videos (64x48) named after the cameras, and rig.yaml."""
    paths = []
    for cam in rig:
        p = tmp_path / "videos" / f"{cam.name}.mp4"
        p.parent.mkdir(exist_ok=True)
        write_video(p, counter_frames(20), fps=25)
        paths.append(p)
    return {"videos": paths, "calib": write_rig_yaml(rig), "rig": rig, "dir": tmp_path}


@pytest.fixture(scope="session")
def body_model():
    """The default body model (``BodyModel.load()``: $MVCAP_BODY_MODEL or the embedded one), float32 on the CPU,
    read once per session. Shared: do not move or cast it in place (``.to``), make your own for that."""
    from mvcap.body import BodyModel

    return BodyModel.load()


def run_cli(args, capsys) -> tuple[int, str, str]:
    """Run ``args`` through mvcap's real entry point (MvcapInputError -> exit 2): (exit code, stdout, stderr)."""
    from mvcap.cli.main import entry

    with pytest.raises(SystemExit) as exc:
        entry([str(a) for a in args])
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def write_keypoint_capture(root: Path, folder: str = "npz", seed: int = 3):
    """A synthetic body's 2D keypoints in 4 views (``make_capture``: 8 frames, 1 px noise), written as a
    ``--keypoints`` folder ``root/folder/CAM.npz`` beside ``root/rig.yaml``; returns the capture (truth included)."""
    from mvcap.body import BodyModel
    from mvcap.calib.io import save_rig
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.synth.rigs import ring_rig

    rig = ring_rig()
    cap = make_capture(BodyModel.load(), rig, T=8, noise=DetectorNoise(px=1.0), seed=seed)
    for name, det in cap.detections.items():
        det.save(root / folder / f"{name}.npz")
    save_rig(rig, root / "rig.yaml")
    return cap


def write_openpose(folder: Path, dets, skip: dict | None = None, empty: dict | None = None) -> Path:
    """One OpenPose JSON file per frame and camera; ``skip``: {camera: frames without a file}; ``empty``: {camera: frames whose person is {}}."""
    for name, d in dets.items():
        f = folder / name
        f.mkdir(parents=True, exist_ok=True)
        for t in range(d.n_frames):
            if t in (skip or {}).get(name, ()):
                continue
            write_frame(f / frame_name(name, t), [None if t in (empty or {}).get(name, ()) else d.keypoints[t]])
    return folder


def call(args) -> tuple[int, str, str]:
    """Run ``mvcap ARGS`` through the real entry point: (exit code, stdout, stderr)."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()  # mvcap's console writes to whatever sys.stderr is at the time
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), pytest.raises(SystemExit) as exc:
        entry([str(a) for a in args])
    return exc.value.code, out.getvalue(), err.getvalue()


def views_of(rig, people: np.ndarray, noise_px: float, hide: dict, seed: int = 0):
    """Per view and frame, the visible people's skeletons in a random order; returns (candidates, truth)
    with truth[v][t][p] the person of skeleton p. hide: {(view, person): frames} not seen there."""
    rng = np.random.default_rng(seed)
    n, T = people.shape[:2]
    cands, truth = [], []
    for v, cam in enumerate(rig):
        cv, tv = [], []
        for t in range(T):
            who = [p for p in range(n) if t not in hide.get((v, p), ())]
            rng.shuffle(who)
            sk = []
            for p in who:
                uv = cam.project(people[p, t]) + rng.normal(0, noise_px, (people.shape[2], 2))
                sk.append(np.concatenate([uv, np.full((len(uv), 1), 0.9)], -1))
            cv.append(np.array(sk).reshape(len(who), people.shape[2], 3))
            tv.append(who)
        cands.append(cv)
        truth.append(tv)
    return cands, truth


@pytest.fixture(scope="module")
def keypoint_capture(tmp_path_factory):
    """A synthetic body's true 2D keypoints in 4 views, as a --keypoints folder of CAM.npz files."""
    root = tmp_path_factory.mktemp("kpcap")
    cap = write_keypoint_capture(root, "keypoints")
    return {"calib": root / "rig.yaml", "keypoints": root / "keypoints", "joints": cap.joints, "dir": root}


@pytest.fixture
def slurm():
    """The local SLURM cluster (``bash scripts/slurm_local.sh start``) for a test marked ``slurm``: a
    :class:`slurm_fixtures.Slurm`; skipped, saying why, without one. The jobs that appeared while the test ran
    are cancelled afterwards."""
    from slurm_fixtures import Slurm, not_up

    reason = not_up()
    if reason:
        pytest.skip(reason)
    s = Slurm()
    try:
        yield s
    finally:
        s.cancel_all()


def tiny_training(steps: int, checkpoint_every: int) -> list[str]:
    """``mvcap train`` overrides of a tiny estimator (8³ voxels, widths 4-8) trained for ``steps`` steps of 2
    synthetic samples with 2-3 views, on 1 thread, logging every step and checkpointing every ``checkpoint_every``."""
    return [
        "estimator.encoder2d_widths=[4, 8]",
        "estimator.feature_channels=4",
        "estimator.volume_size=8",
        "estimator.encoder3d_widths=[4, 8]",
        "estimator.regressor_hidden=16",
        "estimator.regressor_iterations=2",
        "estimator.regressor_dropout=0.0",
        "synthetic.min_views=2",
        "synthetic.max_views=3",
        f"train.steps={steps}",
        "train.batch_size=2",
        "train.log_every=1",
        f"train.checkpoint_every={checkpoint_every}",
        "train.val_size=2",
        "train.threads=1",
    ]
