"""`mvcap render` end to end on a tiny hand-made run folder, through mvcap.cli.main.entry."""

from __future__ import annotations

import json

import numpy as np
import torch

from conftest import circle_rig, run_cli
from mvcap.body import BodyModel, load_body_model
from mvcap.skeletons import get_keypoint_set
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import save_smpl_npz
from mvcap.io.rundir import RunDir
from mvcap.io.timeline import build_sync_table
from mvcap.io.video import VideoReader, packet_timestamps, write_video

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

        table = SyncTable(tuple(rig.names), np.arange(T) / 25.0, np.repeat(np.arange(T)[:, None], 2, 1), np.zeros((T, 2)), 25.0, np.zeros(2), np.full(2, 25.0))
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
            out = BodyModel(data)(torch.tensor(glob, dtype=torch.float32), torch.zeros(T, 69), None, torch.tensor(transl, dtype=torch.float32))
        joints = out.joints.numpy().astype(np.float64)
        valid = np.ones(T, bool)
        valid[INVALID] = False
        result = SmplResult(
            poses=np.concatenate([glob, np.zeros((T, 69))], 1), trans=transl, betas=np.zeros(10), joints=joints,
            model_keypoints=joints[:, : len(ks)], keypoints3d=np.concatenate([joints[:, : len(ks)], np.ones((T, len(ks), 1))], -1),
            keypoint_set="coco17", keypoint_names=np.array(ks.names), camera_names=np.array(rig.names),
            frame_times=np.arange(T) / 25.0, valid=valid, reproj_error_px=np.ones((T, 2)), mocap_framerate=25.0,
            body_model=data.name, body_model_sha256=data.sha256, up_axis="+z",
        )
        save_smpl_npz(run.file("smpl.npz"), result)
        with run.running("fit", "k", ["smpl.npz"]):
            pass
    return run.path, rig


def test_render_writes_overlays_and_mosaic(tmp_path, capsys):
    path, rig = make_run(tmp_path)
    code, out, err = run_cli(["render", path, "--mosaic", "--skeleton", "--parts", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert set(summary["videos"]) == {"cam01", "cam02", "mosaic"}
    for cam in rig:
        video = path / "overlays" / f"{cam.name}.mp4"
        frames = [f.image for f in VideoReader(video)]
        assert len(frames) == T and frames[0].shape == (SIZE[1], SIZE[0], 3)
        diff = np.abs(np.stack(frames).astype(int) - 60).max(axis=-1)  # (T, H, W)
        assert (diff[0] > 40).sum() > 100  # the body is drawn
        assert diff[INVALID].max() < 12  # no valid fit: only the video (plus coding noise)
    grid = [f.image for f in VideoReader(path / "overlays" / "mosaic.mp4")]
    assert len(grid) == T and grid[0].shape == (SIZE[1], 2 * SIZE[0], 3)


def test_render_named_views_to_another_folder(tmp_path, capsys):
    path, _ = make_run(tmp_path)
    code, _, err = run_cli(["render", path, "--views", "cam02", "-o", tmp_path / "ov"], capsys)
    assert code == 0, err
    assert [p.name for p in (tmp_path / "ov").iterdir()] == ["cam02.mp4"]
    code, _, err = run_cli(["render", path, "--views", "cam07"], capsys)
    assert code == 2 and "cam07" in err and "cam01" in err
    code, _, err = run_cli(["render", path, "--alpha", "1.5"], capsys)
    assert code == 2 and "--alpha" in err


def test_run_from_imported_keypoints_exits_2_naming_the_camera(tmp_path, capsys):
    path, _ = make_run(tmp_path, with_videos=False)
    code, _, err = run_cli(["render", path], capsys)
    assert code == 2 and "camera 'cam01'" in err and "imported keypoints" in err and "Traceback" not in err


def test_unreadable_video_exits_2_naming_the_camera(tmp_path, capsys):
    path, _ = make_run(tmp_path)
    (tmp_path / "videos" / "cam02.mp4").write_bytes(b"not a video")
    code, _, err = run_cli(["render", path], capsys)
    assert code == 2 and "camera 'cam02'" in err and "Traceback" not in err
    (tmp_path / "videos" / "cam02.mp4").unlink()
    code, _, err = run_cli(["render", path], capsys)
    assert code == 2 and "camera 'cam02'" in err and "not found" in err


def test_unfinished_run_names_the_missing_stage(tmp_path, capsys):
    path, _ = make_run(tmp_path, with_fit=False)
    code, _, err = run_cli(["render", path], capsys)
    assert code == 2 and "'fit'" in err and "Traceback" not in err
    code, _, err = run_cli(["render", tmp_path / "nowhere"], capsys)
    assert code == 2 and "not an mvcap run folder" in err
