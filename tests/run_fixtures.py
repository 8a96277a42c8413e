"""A finished run folder made by hand (run.json, sync.npz, smpl.npz), as `mvcap run` leaves it: for the render and bad-input tests;
the `mvcap run` arguments on a `mvcap synth --people` capture's 2D keypoints and on conftest's keypoint_capture; and
where a camera sees a run's fitted torso, for the tests of the overlays' colours."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from conftest import circle_rig
from mvcap.body import BodyModel, load_body_model
from mvcap.skeletons import get_keypoint_set
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import load_smpl_npz, save_smpl_npz
from mvcap.io.rundir import RunDir
from mvcap.io.timeline import build_sync_table
from mvcap.io.video import packet_timestamps, write_video


T = 6


SIZE = (96, 72)


INVALID = 2  # this frame has no valid fit: the video shows through


def make_run(tmp_path, with_videos=True, with_fit=True):
    """A run folder as 'mvcap run' leaves it: run.json, sync.npz, smpl.npz (the default body standing at the origin)."""
    rig = circle_rig(n=2, radius=3.0, size=SIZE, f=45.0)
    run = RunDir.open(tmp_path / "run")
    if with_videos:
        for cam in rig:
            p = tmp_path / "videos" / f"{cam.name}.mp4"
            write_video(p, [np.full((SIZE[1], SIZE[0], 3), 60, np.uint8)] * T, fps=25)
            run.fingerprint(f"video:{cam.name}", p)
        table = build_sync_table([packet_timestamps(tmp_path / "videos" / f"{c.name}.mp4") for c in rig], rig.names)
    else:
        run.manifest["inputs"]["keypoints"] = {"path": str(tmp_path / "kp"), "sha256": "0" * 64}
        from mvcap.io.timeline import SyncTable

        table = SyncTable(
            tuple(rig.names),
            np.arange(T) / 25.0,
            np.repeat(np.arange(T)[:, None], 2, 1),
            np.zeros((T, 2)),
            25.0,
            np.zeros(2),
            np.full(2, 25.0),
        )
    table.save(run.file("sync.npz"))
    run.record_calibration(rig.to_record())
    run.record_config({"fit": {"body_model": None}})
    run.save()
    with run.running("inputs", "k", []):
        pass
    if with_fit:
        data = load_body_model(None)
        ks = get_keypoint_set("coco17")
        glob = np.tile([np.pi / 2, 0.0, 0.0], (T, 1))  # model +y up -> world +z up
        transl = np.tile([0.0, 0.0, 1.0], (T, 1))
        with torch.no_grad():
            out = BodyModel(data)(
                torch.tensor(glob, dtype=torch.float32),
                torch.zeros(T, 69),
                None,
                torch.tensor(transl, dtype=torch.float32),
            )
        joints = out.joints.numpy().astype(np.float64)
        valid = np.ones(T, bool)
        valid[INVALID] = False
        result = SmplResult(
            poses=np.concatenate([glob, np.zeros((T, 69))], 1),
            trans=transl,
            betas=np.zeros(10),
            joints=joints,
            model_keypoints=joints[:, : len(ks)],
            keypoints3d=np.concatenate([joints[:, : len(ks)], np.ones((T, len(ks), 1))], -1),
            keypoint_set="coco17",
            keypoint_names=np.array(ks.names),
            camera_names=np.array(rig.names),
            frame_times=np.arange(T) / 25.0,
            valid=valid,
            reproj_error_px=np.ones((T, 2)),
            mocap_framerate=25.0,
            body_model=data.name,
            body_model_sha256=data.sha256,
            up_axis="+z",
        )
        save_smpl_npz(run.file("smpl.npz"), result)
        with run.running("fit", "k", ["smpl.npz"]):
            pass
    return run.path, rig


def synth_keypoints_run_args(cap: Path, fps: str, *extra) -> list:
    """``mvcap run`` arguments (as run_cli takes them) on the OpenPose BODY_25 JSON that ``mvcap synth CAP --people N
    --fps FPS`` writes (CAP/keypoints, its rig CAP/rig.yaml), then ``extra``."""
    keypoints = ["--keypoints", cap / "keypoints", "--keypoint-set", "body25"]
    return ["run", "--calib", cap / "rig.yaml", *keypoints, "--fps", fps, *extra]


def keypoint_run_args(cap: dict, out, *extra) -> list[str]:
    """``mvcap run`` of conftest's ``keypoint_capture`` (its rig.yaml and --keypoints folder, at 30 fps) into ``out``,
    then ``extra``: the argument list, as strings, for ``run_cli`` or ``entry``."""
    args = ["run", "--calib", cap["calib"], "--keypoints", cap["keypoints"], "--fps", "30", "-o", out, *extra]
    return [str(a) for a in args]


TORSO = ("left_hip", "right_hip", "left_shoulder", "right_shoulder")


def torso_pixel(smpl_path, cam) -> tuple[int, int]:
    """(u, v), whole pixels: where ``cam`` (a Camera) sees the torso (the mean of the hips and shoulders) of the body
    fitted in the first frame of the smpl.npz at ``smpl_path``."""
    res = load_smpl_npz(smpl_path)
    names = list(res.keypoint_names)
    torso = res.model_keypoints[0, [names.index(n) for n in TORSO]].mean(0)
    u, v = np.round(cam.project(torso[None])[0]).astype(int)
    return u, v
