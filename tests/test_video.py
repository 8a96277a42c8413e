"""Video decoding: timestamps, streaming frames, VFR/dropped frames, damaged files."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import counter_frames, frame_number
from mvcap.errors import MvcapInputError
from mvcap.io.video import VideoReader, packet_timestamps, probe, write_video


def test_probe_and_frames_round_trip(tmp_path):
    p = tmp_path / "a.mp4"
    write_video(p, counter_frames(12), fps=30)
    info = probe(p)
    assert (info.width, info.height, info.n_frames, info.codec) == (64, 48, 12, "h264")
    assert info.fps == pytest.approx(30.0)
    frames = list(VideoReader(p))
    assert [f.index for f in frames] == list(range(12))
    np.testing.assert_allclose([f.time for f in frames], np.arange(12) / 30, atol=1e-6)
    np.testing.assert_allclose(packet_timestamps(p), np.arange(12) / 30, atol=1e-6)
    assert [frame_number(f.image) for f in frames] == list(range(12))
    assert frames[0].image.dtype == np.uint8 and frames[0].image.shape == (48, 64, 3)


def test_dropped_frame_keeps_true_timestamps(tmp_path):
    p = tmp_path / "vfr.mp4"
    times = np.delete(np.arange(10) / 25.0, 4)
    imgs = [im for i, im in enumerate(counter_frames(10)) if i != 4]
    write_video(p, imgs, fps=25, timestamps=times)
    np.testing.assert_allclose(packet_timestamps(p), times, atol=1e-4)
    frames = list(VideoReader(p))
    assert [frame_number(f.image) for f in frames] == [0, 1, 2, 3, 5, 6, 7, 8, 9]


@pytest.mark.parametrize("ext,codec", [("mp4", "libx264"), ("mkv", "libx264"), ("mp4", "mpeg4")])
def test_truncated_file_yields_good_frames_and_reports_fault(tmp_path, ext, codec):
    p = tmp_path / f"cut.{ext}"
    rng = np.random.default_rng(0)
    write_video(p, [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(30)], fps=25, codec=codec)
    data = p.read_bytes()
    bad = tmp_path / f"bad.{ext}"
    bad.write_bytes(data[: int(len(data) * 0.6)])
    reader = VideoReader(bad)
    frames = list(reader)
    assert 0 < len(frames) < 30
    assert reader.fault is not None and f"bad.{ext}" in reader.fault and f"after frame {len(frames) - 1}" in reader.fault


def test_not_a_video_is_a_clean_error(tmp_path):
    p = tmp_path / "x.mp4"
    p.write_bytes(b"this is not a video")
    with pytest.raises(MvcapInputError, match="x.mp4"):
        probe(p)
    with pytest.raises(MvcapInputError, match="not found"):
        probe(tmp_path / "missing.mp4")
