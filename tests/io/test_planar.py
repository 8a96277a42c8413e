"""Issue 29: frames kept in the decoder's YUV 4:2:0 and converted to RGB only where a model looks."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest

from mvcap.io.planar import Yuv420Frame, warp_rgb
from mvcap.io.video import VideoReader, planar_image, write_video


def _scene(h: int = 96, w: int = 128) -> np.ndarray:
    """(h, w, 3) uint8: smooth colour ramps and a few sharp-edged blocks (a chroma edge test)."""
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([x * 255 // w, y * 255 // h, (x + y) * 255 // (h + w)], -1).astype(np.uint8)
    img[20:50, 30:70] = (200, 30, 40)
    img[60:80, 80:120] = (20, 180, 230)
    return img


def _frame(rgb: np.ndarray) -> av.VideoFrame:
    """An untagged limited-range YUV 4:2:0 frame of ``rgb``, as an H.264 camera stream decodes."""
    return av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format="yuv420p")


@pytest.mark.parametrize(
    "matrix, flags, border",
    [
        (np.array([[0.5, 0.1, 3.0], [-0.1, 0.5, 10.0]]), cv2.INTER_LINEAR, cv2.BORDER_CONSTANT),  # a letterbox
        (
            np.array([[0.4, 0.2, 20.0], [-0.2, 0.4, 30.0]]),
            cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            cv2.BORDER_REPLICATE,
        ),
    ],
)
def test_the_warp_of_the_planes_is_the_warp_of_the_rgb_frame(matrix, flags, border):
    frame = _frame(_scene())
    rgb = frame.to_ndarray(format="rgb24")  # FFmpeg's own conversion: today's path
    planar = planar_image(frame)
    assert isinstance(planar, Yuv420Frame) and planar.shape == rgb.shape
    want = cv2.warpAffine(rgb, matrix, (64, 48), flags=flags, borderMode=border, borderValue=0)
    got = warp_rgb(planar, matrix, (64, 48), flags, border)
    assert got.shape == want.shape == (48, 64, 3) and got.dtype == np.uint8
    diff = np.abs(got.astype(int) - want.astype(int))
    # within a few levels: the chroma planes are interpolated bilinearly here, by FFmpeg's scaler there (measured on
    # this scene's sharp colour blocks, the worst case: mean 0.5 / 2.1, p95 3 / 7; on the models' landmarks in the
    # real demos 0.37 px median from the same crop, bench/RESULTS.md)
    assert diff.mean() < 2.5 and np.percentile(diff, 95) <= 8, (diff.mean(), np.percentile(diff, 95))
    # the whole frame, as OpenCV converts it, is FFmpeg's RGB to within rounding and chroma upsampling
    assert np.abs(planar.rgb().astype(int) - rgb.astype(int)).mean() < 2.0
    # an ndarray goes through cv2.warpAffine unchanged
    np.testing.assert_array_equal(warp_rgb(rgb, matrix, (64, 48), flags, border), want)


def test_a_constant_border_is_black():
    planar = planar_image(_frame(np.full((32, 32, 3), 200, np.uint8)))
    out = warp_rgb(planar, np.array([[1.0, 0, 40.0], [0, 1.0, 0]]), (16, 16), cv2.INTER_LINEAR, cv2.BORDER_CONSTANT)
    assert out.max() <= 1  # every output pixel falls outside the frame


def test_streams_the_planes_cannot_stand_for_stay_rgb():
    rgb = _scene()
    full_range = _frame(rgb).reformat(format="yuvj420p")  # full-range JPEG YUV: read otherwise than limited range
    assert isinstance(planar_image(full_range), np.ndarray)
    tagged = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format="yuv420p", dst_colorspace="ITU709")
    tagged.colorspace = 1  # BT.709
    assert isinstance(planar_image(tagged), np.ndarray)
    assert isinstance(planar_image(av.VideoFrame.from_ndarray(rgb, format="rgb24")), np.ndarray)  # not YUV
    with pytest.raises(ValueError, match="I420 buffer"):
        Yuv420Frame(np.zeros((10, 7), np.uint8))


def test_a_planar_reader_yields_the_planes_of_an_h264_file(tmp_path):
    path = tmp_path / "clip.mp4"
    write_video(path, [_scene()] * 3, fps=25)
    rgb = [f.image for f in VideoReader(path)]
    planes = [f.image for f in VideoReader(path, planar=True)]
    assert len(planes) == 3 and all(isinstance(p, Yuv420Frame) and p.shape == (96, 128, 3) for p in planes)
    assert all(np.abs(p.rgb().astype(int) - r.astype(int)).mean() < 2.0 for p, r in zip(planes, rgb))
