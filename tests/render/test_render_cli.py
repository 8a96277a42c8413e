"""`mvcap render` end to end on a tiny hand-made run folder, through mvcap.cli.main.entry."""

from __future__ import annotations

import json

import numpy as np

from conftest import run_cli
from run_fixtures import INVALID, SIZE, T, make_run
from mvcap.io.video import VideoReader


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
