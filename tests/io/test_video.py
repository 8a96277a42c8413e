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
    assert (
        reader.fault is not None and f"bad.{ext}" in reader.fault and f"after frame {len(frames) - 1}" in reader.fault
    )


def test_not_a_video_is_a_clean_error(tmp_path):
    p = tmp_path / "x.mp4"
    p.write_bytes(b"this is not a video")
    with pytest.raises(MvcapInputError, match="x.mp4"):
        probe(p)
    with pytest.raises(MvcapInputError, match="not found"):
        probe(tmp_path / "missing.mp4")


def _video_with_longer_audio(
    path, n_frames: int = 10, fps: int = 25, audio_s: float = 1.0, vcodec: str = "libx264"
) -> None:
    """A video stream of n_frames beside an AAC track that lasts longer (the container's duration is the audio's)."""
    import av

    rng = np.random.default_rng(0)
    with av.open(str(path), "w") as out:
        v = out.add_stream(vcodec, rate=fps)
        v.width, v.height, v.pix_fmt = 64, 48, "yuv420p"
        a = out.add_stream("aac", rate=44100)
        a.layout = "mono"
        for _ in range(n_frames):
            for p in v.encode(
                av.VideoFrame.from_ndarray(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), format="rgb24")
            ):
                out.mux(p)
        for p in v.encode():
            out.mux(p)
        samples = int(audio_s * 44100)
        for s in range(0, samples, 1024):
            frame = av.AudioFrame.from_ndarray(
                np.zeros((1, min(1024, samples - s)), np.float32), format="fltp", layout="mono"
            )
            frame.sample_rate, frame.pts = 44100, s
            for p in a.encode(frame):
                out.mux(p)
        for p in a.encode():
            out.mux(p)


def test_frame_count_comes_from_the_video_stream_not_a_longer_audio_track(tmp_path):
    """Issue 11: a video stream beside a longer audio track is complete, not 'truncated'."""
    import av

    from mvcap.io.video import declared_frames

    p = tmp_path / "with_audio.mp4"
    _video_with_longer_audio(p)
    with av.open(str(p)) as c:  # the file is what the test needs: the container outlasts the video
        assert c.duration / 1e6 > 0.9 and len(c.streams.audio) == 1
    reader = VideoReader(p)
    assert [f.index for f in reader] == list(range(10))
    assert reader.fault is None and declared_frames(p) == 10 and probe(p).n_frames == 10


def test_corruption_in_the_middle_skips_the_bad_frames_and_names_them(tmp_path):
    p = tmp_path / "a.mp4"
    rng = np.random.default_rng(0)
    write_video(p, [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(60)], fps=25)
    data = bytearray(p.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 3000] = b"\xff" * 3000
    p.write_bytes(bytes(data))
    reader = VideoReader(p)
    got = [f.index for f in reader]
    assert got[-1] == 59 and 40 < len(got) < 60  # decoding went on after the damage
    lost = sorted(set(range(60)) - set(got))
    assert reader.fault is not None and "could not be decoded" in reader.fault and f"frames {lost[0]}" in reader.fault


def test_mp4_whose_index_is_missing_says_it_looks_truncated(tmp_path):
    import av

    p = tmp_path / "rec.mp4"
    rng = np.random.default_rng(0)
    with av.open(str(p), "w") as out:  # no faststart: the 'moov' index is written last
        v = out.add_stream("libx264", rate=25)
        v.width, v.height, v.pix_fmt = 64, 48, "yuv420p"
        for _ in range(20):
            for pk in v.encode(
                av.VideoFrame.from_ndarray(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), format="rgb24")
            ):
                out.mux(pk)
        for pk in v.encode():
            out.mux(pk)
    assert probe(p).n_frames == 20
    p.write_bytes(p.read_bytes()[:-200])  # the recording stopped before the index was written
    with pytest.raises(MvcapInputError, match="rec.mp4: the file looks truncated"):
        probe(p)


@pytest.mark.slow
def test_pose2sim_demo_cam02_vp9_beside_aac_is_not_reported_truncated():
    from realdata import pose2sim_demo

    p = pose2sim_demo() / "videos" / "cam02.mp4"
    reader = VideoReader(p)
    assert sum(1 for _ in reader) == 100 and reader.fault is None
