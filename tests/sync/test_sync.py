"""The common timeline: offsets, dropped frames, different rates, synced decoding."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import counter_frames, frame_number
from mvcap.errors import MvcapInputError
from mvcap.io.timeline import SyncTable, build_sync_table, iter_synced_frames
from mvcap.io.video import write_video


def test_offsets_and_dropped_frame():
    fps = 25.0
    starts = [0, 3, 1, 5]  # global frame number at which each camera started
    stamps = [np.arange(30) / fps for _ in starts]
    stamps[2] = np.delete(stamps[2], 10)  # camera 3 dropped its 11th frame (global 11)
    table = build_sync_table(stamps, ["a", "b", "c", "d"], offsets=[s / fps for s in starts])
    # common interval: global frames 5 .. 29 (camera a ends at 29)
    assert table.n_frames == 25
    np.testing.assert_allclose(table.times, np.arange(5, 30) / fps)
    for v, s in enumerate(starts):
        idx = table.source_index[:, v]
        expected = np.arange(5, 30) - s
        if v == 2:
            expected = np.where(expected < 10, expected, expected - 1)
            expected[np.arange(5, 30) == 11] = -1
        np.testing.assert_array_equal(idx, expected)
    assert np.isnan(table.dt[6, 2]) and np.nanmax(table.dt) < 1e-9


def test_different_rates_use_slowest_and_record_dt():
    a = np.arange(60) / 60.0  # 60 fps
    b = np.arange(30) / 30.0  # 30 fps
    table = build_sync_table([a, b], ["fast", "slow"])
    assert table.fps == pytest.approx(30.0)
    np.testing.assert_array_equal(table.source_index[:, 0], np.arange(0, 59, 2)[: table.n_frames])
    np.testing.assert_array_equal(table.source_index[:, 1], np.arange(table.n_frames))
    # a sub-frame offset is recorded as |dt|
    t2 = build_sync_table([a, b], ["fast", "slow"], offsets=[0.004, 0.0])
    assert np.nanmax(t2.dt[:, 0]) < 1e-9  # the timeline starts on the later camera
    assert np.nanmax(t2.dt[:, 1]) == pytest.approx(0.004, abs=1e-9)


def test_no_overlap_is_an_error():
    with pytest.raises(MvcapInputError, match="do not overlap"):
        build_sync_table([np.arange(10) / 25, np.arange(10) / 25], ["a", "b"], offsets=[0, 5.0])


def test_save_load_round_trip(tmp_path):
    t = build_sync_table([np.arange(10) / 25, np.arange(12) / 25], ["a", "b"], offsets=[0, 0.04])
    t.save(tmp_path / "s.npz")
    u = SyncTable.load(tmp_path / "s.npz")
    assert u.camera_names == ("a", "b")
    np.testing.assert_array_equal(u.source_index, t.source_index)
    np.testing.assert_array_equal(u.dt, t.dt)
    assert not list(tmp_path.glob("*.part"))


def test_iter_synced_frames_delivers_matching_images(tmp_path):
    fps = 25.0
    starts = [0, 2]
    paths = []
    for v, s in enumerate(starts):
        p = tmp_path / f"c{v}.mp4"
        imgs = counter_frames(15, start=s)
        times = np.arange(15) / fps
        if v == 1:
            imgs, times = imgs[:5] + imgs[6:], np.delete(times, 5)
        write_video(p, imgs, fps=fps, timestamps=times)
        paths.append(p)
    from mvcap.io.video import packet_timestamps

    table = build_sync_table([packet_timestamps(p) for p in paths], ["c0", "c1"], offsets=[s / fps for s in starts])
    seen = 0
    for t, images in iter_synced_frames(paths, table):
        g = int(round(table.times[t] * fps))  # global frame number
        for v, im in enumerate(images):
            if table.source_index[t, v] < 0:
                assert im is None
            else:
                assert frame_number(im) == g
                seen += 1
    assert seen == 2 * table.n_frames - 1  # exactly one dropped frame


def test_synced_frames_say_what_decoding_lost(tmp_path):
    """The synced frames' own record of what decoding lost (issue 27: a result object, not lists passed in to be
    filled): ``faults`` names the damaged file, ``undecoded`` the output frames of that camera whose image is None
    although the table has a source frame; the undamaged camera loses none."""
    from mvcap.io.video import packet_timestamps

    rng = np.random.default_rng(0)
    paths = []
    for name in ("good", "bad"):
        p = tmp_path / f"{name}.mp4"
        write_video(p, [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(60)], fps=25)
        paths.append(p)
    data = bytearray(paths[1].read_bytes())
    data[len(data) // 2 : len(data) // 2 + 3000] = b"\xff" * 3000
    paths[1].write_bytes(bytes(data))
    table = build_sync_table([packet_timestamps(p) for p in paths], ["good", "bad"])
    frames = iter_synced_frames(paths, table)
    missing = [t for t, images in frames if images[1] is None and table.source_index[t, 1] >= 0]
    assert missing and frames.undecoded == {"good": [], "bad": missing}
    assert len(frames.faults) == 1 and "bad.mp4" in frames.faults[0] and "could not be decoded" in frames.faults[0]
