"""Frames kept in the decoder's planar YUV 4:2:0, converted to RGB only where a model looks (issue 29).

A 1080p H.264 stream decodes to YUV 4:2:0; turning every frame into full-frame RGB costs more than a third of the
decode, yet the detector sees only a 224×224 letterbox of the frame and the landmark model 256×256 crops. A
:class:`Yuv420Frame` holds the three planes as the decoder gave them, and :meth:`Yuv420Frame.warp` resamples
each plane straight to the output's size with the same affine map (the half-resolution chroma planes through it
between their own pixel centres) and converts the small result to RGB.
It reads as limited-range BT.601, which is what FFmpeg's own conversion to RGB24 assumes for the untagged streams
that cameras write; :func:`mvcap.io.video.planar_image` keeps every other pixel format (full-range "yuvj420p",
4:2:2, 10-bit, tagged BT.709, odd sizes) as full RGB, so the answer never depends on a guess.
"""

from __future__ import annotations

import cv2
import numpy as np

#: limited-range YUV of black: what a constant border is filled with, so that it converts to RGB (0, 0, 0)
_BLACK_YUV = (16, 128, 128)


class Yuv420Frame:
    """One decoded frame as planar YUV 4:2:0: ``data`` (H·3/2, W) uint8 in I420 layout (Y, then U, then V), H and
    W even. ``shape`` is the RGB image's (H, W, 3), as for the ndarray frames it stands in for."""

    def __init__(self, data: np.ndarray) -> None:
        data = np.ascontiguousarray(data, np.uint8)
        rows, width = data.shape
        if rows % 3 or (rows // 3 * 2) % 2 or width % 2:
            raise ValueError(f"Yuv420Frame: an I420 buffer has H·3/2 rows and an even width, got {data.shape}")
        self.data = data
        self.shape = (rows // 3 * 2, width, 3)

    def planes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Y (H, W), U (H/2, W/2), V (H/2, W/2)) views of :attr:`data`."""
        h, w = self.shape[:2]
        flat = self.data.reshape(-1)
        c = (h // 2) * (w // 2)
        return (
            flat[: h * w].reshape(h, w),
            flat[h * w : h * w + c].reshape(h // 2, w // 2),
            flat[h * w + c :].reshape(h // 2, w // 2),
        )

    def rgb(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB of the whole frame."""
        return cv2.cvtColor(self.data, cv2.COLOR_YUV2RGB_I420)

    def warp(self, matrix: np.ndarray, size: tuple[int, int], flags: int, border: int) -> np.ndarray:
        """``cv2.warpAffine(self.rgb(), matrix, size, flags=flags, borderMode=border)`` (a constant border black),
        computed on the planes: (h, w, 3) uint8 RGB for ``size`` = (w, h). ``matrix`` (2, 3) maps this frame's
        pixels to the output's (or, with ``cv2.WARP_INVERSE_MAP`` in ``flags``, the output's to this frame's).
        Each plane is resampled straight to the output's size (the chroma planes through the same map between
        their half-resolution pixel centres, so chroma is interpolated as smoothly as luma), then converted."""
        M = np.asarray(matrix, np.float64)
        A, t = M[:, :2], M[:, 2]
        # a chroma pixel c covers luma pixels 2c and 2c + 1: luma = 2 c + 0.5
        if flags & cv2.WARP_INVERSE_MAP:  # output luma -> frame luma -> frame chroma
            Mc = np.hstack([A / 2, ((t - 0.5) / 2)[:, None]])
        else:  # frame chroma -> frame luma -> output luma
            Mc = np.hstack([2 * A, (A @ [0.5, 0.5] + t)[:, None]])
        yuv = cv2.merge(
            [
                cv2.warpAffine(plane, m, size, flags=flags, borderMode=border, borderValue=fill)
                for plane, m, fill in zip(self.planes(), (M, Mc, Mc), _BLACK_YUV)
            ]
        )
        return cv2.transform(yuv, _YUV_TO_RGB)  # rounded and saturated to uint8


def _yuv_to_rgb() -> np.ndarray:
    """(3, 4) the affine map from limited-range BT.601 YUV (Y' in 16..235, Cb, Cr in 16..240: what FFmpeg assumes
    for untagged streams) to RGB, for ``cv2.transform``."""
    y, c = 255 / 219, 255 / 224
    m = np.array([[y, 0, 1.402 * c], [y, -0.344136 * c, -0.714136 * c], [y, 1.772 * c, 0]])
    return np.hstack([m, (-m @ [16, 128, 128])[:, None]])


_YUV_TO_RGB = _yuv_to_rgb()


def warp_rgb(
    image: np.ndarray | Yuv420Frame, matrix: np.ndarray, size: tuple[int, int], flags: int, border: int
) -> np.ndarray:
    """The (h, w, 3) uint8 RGB of ``image`` (an (H, W, 3) RGB array or a :class:`Yuv420Frame`) warped by the (2, 3)
    ``matrix`` to ``size`` = (w, h), as ``cv2.warpAffine`` with ``flags`` and ``border`` (a constant border black)."""
    if isinstance(image, Yuv420Frame):
        return image.warp(matrix, size, flags, border)
    return cv2.warpAffine(image, matrix, size, flags=flags, borderMode=border, borderValue=0)
