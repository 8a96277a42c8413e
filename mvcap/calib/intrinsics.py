"""Intrinsic calibration of one camera from views of a board (images or a video).

:func:`board_views` finds the board in images or video frames (from a video it
keeps well-spread, sharp views, :func:`select_views`); :func:`calibrate_intrinsics`
runs OpenCV's calibration (5 or 8 OpenCV coefficients, or fisheye) and reports
the RMS, the error of every image and how much of the image the corners covered
(:func:`coverage_image` draws it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import cv2
import numpy as np

from mvcap.calib.boards import Board, BoardDetection
from mvcap.calib.camera import Camera
from mvcap.errors import MvcapInputError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v")
MODELS = ("opencv5", "opencv8", "fisheye")


@dataclass(frozen=True)
class BoardView:
    """One image in which the board was looked for.

    label: file name (or ``video.mp4#frame``); detection: None where the board was not found;
    sharpness: variance of the Laplacian inside the board's box (0 when not found).
    """

    label: str
    size: tuple[int, int]
    detection: BoardDetection | None
    sharpness: float = 0.0


@dataclass(frozen=True)
class IntrinsicsResult:
    """camera: the calibrated camera (R = I, t = 0); rms_px: OpenCV's overall RMS reprojection error;
    per_image: [(label, corners, rms px)] of the views used; missed: labels where the board was not found;
    coverage: share of a 8x8 grid of image cells that held a corner."""

    camera: Camera
    rms_px: float
    per_image: list[tuple[str, int, float]]
    missed: list[str]
    coverage: float
    model: str
    board: str
    rejected: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        c = self.camera
        return {
            "camera": c.name,
            "size": list(c.size),
            "model": self.model,
            "board": self.board,
            "fx": float(c.K[0, 0]),
            "fy": float(c.K[1, 1]),
            "cx": float(c.K[0, 2]),
            "cy": float(c.K[1, 2]),
            "dist": c.dist.tolist(),
            "rms_px": self.rms_px,
            "coverage": self.coverage,
            "images_used": len(self.per_image),
            "images_missed": self.missed,
            "images_rejected": self.rejected,
            "per_image": [{"image": a, "corners": n, "rms_px": e} for a, n, e in self.per_image],
        }


def _sharpness(gray: np.ndarray, det: BoardDetection) -> float:
    x0, y0 = np.floor(det.corners.min(0)).astype(int)
    x1, y1 = np.ceil(det.corners.max(0)).astype(int)
    h, w = gray.shape
    crop = gray[max(0, y0) : min(h, y1 + 1), max(0, x0) : min(w, x1 + 1)]
    if crop.size < 16:
        return 0.0
    return float(cv2.Laplacian(crop, cv2.CV_64F).var())


def detect_view(board: Board, label: str, image: np.ndarray) -> BoardView:
    """Look for the board in one RGB (or grey) image."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    det = board.detect(gray)
    h, w = gray.shape
    return BoardView(label, (w, h), det, _sharpness(gray, det) if det is not None else 0.0)


def read_image(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise MvcapInputError(f"{path}: cannot read this image (expected {', '.join(IMAGE_SUFFIXES)})")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def expand_inputs(paths: Iterable[str | Path]) -> list[Path]:
    """Image files, folders of images and videos -> a flat list of image and video files."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES + VIDEO_SUFFIXES)
            if not files:
                raise MvcapInputError(
                    f"{p}: a folder without images or videos (expected {', '.join(IMAGE_SUFFIXES)} files)"
                )
            out.extend(files)
        elif p.is_file():
            if p.suffix.lower() not in IMAGE_SUFFIXES + VIDEO_SUFFIXES:
                raise MvcapInputError(
                    f"{p}: not an image or a video (expected {', '.join(IMAGE_SUFFIXES + VIDEO_SUFFIXES)})"
                )
            out.append(p)
        else:
            raise MvcapInputError(f"{p}: file or folder not found")
    return out


def video_views(
    board: Board, path: Path, max_candidates: int = 300, on_frame: Callable[[int], None] | None = None
) -> list[BoardView]:
    """Look for the board in up to ``max_candidates`` evenly spaced frames of a video."""
    from mvcap.io.video import VideoReader, probe

    info = probe(path)
    step = max(1, int(np.ceil(info.n_frames / max_candidates)))
    views = []
    reader = VideoReader(path)
    for fr in reader:
        if fr.index % step:
            continue
        views.append(detect_view(board, f"{path.name}#{fr.index}", fr.image))
        if on_frame is not None:
            on_frame(1)
    if reader.fault and not views:
        raise MvcapInputError(reader.fault)
    return views


def board_views(
    board: Board, files: list[Path], max_video_frames: int = 40, on_frame: Callable[[int], None] | None = None
) -> list[BoardView]:
    """Detect the board in every image and in a spread of frames of every video (see :func:`select_views`)."""
    views: list[BoardView] = []
    for f in files:
        if f.suffix.lower() in VIDEO_SUFFIXES:
            vv = video_views(board, f, on_frame=on_frame)
            found = select_views([v for v in vv if v.detection is not None], max_video_frames)
            views.extend(found)
            views.extend(v for v in vv if v.detection is None)
        else:
            views.append(detect_view(board, f.name, read_image(f)))
            if on_frame is not None:
                on_frame(1)
    sizes = {v.size for v in views}
    if len(sizes) > 1:
        raise MvcapInputError(
            "the images have different sizes ("
            + ", ".join(f"{w}x{h}" for w, h in sorted(sizes))
            + "); one calibration needs one camera's images at one size"
        )
    return views


def select_views(views: list[BoardView], n: int) -> list[BoardView]:
    """Up to ``n`` views with the board spread over the image, its scale and its tilt; among close
    ones the sharpest. Blurred views (sharpness under a third of the median) are dropped first."""
    if len(views) <= n:
        return list(views)
    sharp = np.array([v.sharpness for v in views])
    keep = [v for v, s in zip(views, sharp) if s >= np.median(sharp) / 3]
    if len(keep) <= n:
        return keep
    feats = []
    for v in keep:
        c = v.detection.corners
        w, h = v.size
        lo, hi = c.min(0), c.max(0)
        centre = (lo + hi) / 2 / np.array([w, h])
        span = np.sqrt(np.prod(np.maximum(hi - lo, 1.0)) / (w * h))
        aspect = np.log((hi[0] - lo[0] + 1) / (hi[1] - lo[1] + 1))
        feats.append([centre[0], centre[1], span, 0.3 * aspect])
    F = np.array(feats)
    s = np.array([v.sharpness for v in keep])
    chosen = [int(np.argmax(s))]
    d = np.linalg.norm(F - F[chosen[0]], axis=1)
    while len(chosen) < n:
        # farthest point first, ties broken towards sharpness
        score = d * (0.8 + 0.2 * s / s.max())
        i = int(np.argmax(score))
        if d[i] <= 0:
            break
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(F - F[i], axis=1))
    return [keep[i] for i in sorted(chosen)]


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def calibrate_intrinsics(
    board: Board,
    views: list[BoardView],
    name: str,
    model: str = "opencv5",
    fix_aspect: bool = False,
    zero_tangent: bool = False,
    max_image_rms: float | None = 3.0,
) -> IntrinsicsResult:
    """Calibrate one camera from the views where the board was found.

    model: "opencv5" (k1 k2 p1 p2 k3), "opencv8" (rational, k1..k6) or "fisheye" (Kannala-Brandt k1..k4).
    max_image_rms: views whose own RMS after a first pass exceeds this and 3x the median are
      dropped and the calibration redone (listed as rejected); None keeps all.
    Raises MvcapInputError when fewer than 3 views hold the board.
    """
    if model not in MODELS:
        raise MvcapInputError(f"--model {str(model)[:40]!r}: expected one of {', '.join(MODELS)}")
    found = [v for v in views if v.detection is not None]
    missed = [v.label for v in views if v.detection is None]
    if not views:
        raise MvcapInputError("no images given (expected image files, folders of images or a video)")
    if len(found) < 3:
        hint = (
            f"the board was found in {len(found)} of {len(views)} images (expected at least 3); check --board {board.spec}: "
            + (
                "COLSxROWS counts the inner corners, where four squares meet"
                if board.kind == "checker"
                else "COLSxROWS counts the squares; the dictionary must match the printed markers"
            )
        )
        raise MvcapInputError(hint)
    size = found[0].size
    obj_all = board.object_points()
    rejected: list[str] = []
    used = found
    for attempt in range(2):
        K, dist, rms, rvecs, tvecs = _calibrate(board, obj_all, used, size, model, fix_aspect, zero_tangent)
        per = []
        for v, rv, tv in zip(used, rvecs, tvecs):
            obj = obj_all[v.detection.ids]
            proj = _project(obj, rv, tv, K, dist, model)
            per.append((v.label, len(v.detection), _rms(proj, v.detection.corners)))
        if attempt or max_image_rms is None or len(used) <= 4:
            break
        errs = np.array([p[2] for p in per])
        bad = (errs > max_image_rms) & (errs > 3 * np.median(errs))
        if not bad.any() or (~bad).sum() < 3:
            break
        rejected = [v.label for v, b in zip(used, bad) if b]
        used = [v for v, b in zip(used, bad) if not b]
    cam = Camera(name, size, K, dist, np.eye(3), np.zeros(3), fisheye=model == "fisheye")
    return IntrinsicsResult(cam, float(rms), per, missed, coverage_fraction(size, used), model, board.spec, rejected)


def _calibrate(board, obj_all, views, size, model, fix_aspect, zero_tangent):
    objs = [obj_all[v.detection.ids].astype(np.float32) for v in views]
    imgs = [v.detection.corners.astype(np.float32) for v in views]
    w, h = size
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10)
    if model == "fisheye":
        K0 = np.array([[max(w, h) * 0.6, 0, (w - 1) / 2], [0, max(w, h) * 0.6, (h - 1) / 2], [0, 0, 1]])
        flags = (
            cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS
        )
        try:
            rms, K, dist, rvecs, tvecs = cv2.fisheye.calibrate(
                [o.reshape(-1, 1, 3).astype(np.float64) for o in objs],
                [i.reshape(-1, 1, 2).astype(np.float64) for i in imgs],
                size,
                K0,
                np.zeros(4),
                flags=flags,
                criteria=crit,
            )
        except cv2.error as e:
            raise MvcapInputError(
                f"the fisheye calibration failed ({str(e).strip().splitlines()[-1]}); use more, better spread views or --model opencv5"
            ) from None
        return K, dist.ravel(), rms, [r.ravel() for r in rvecs], [t.ravel() for t in tvecs]
    flags = 0
    if model == "opencv8":
        flags |= cv2.CALIB_RATIONAL_MODEL
    if fix_aspect:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    if zero_tangent:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if board.kind == "charuco" or fix_aspect:
        # partial views of a planar board: start from a plausible guess, not from homographies
        f0 = max(w, h)
        K0 = np.array([[f0, 0, (w - 1) / 2], [0, f0, (h - 1) / 2], [0, 0, 1]], np.float64)
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    else:
        K0 = None
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(objs, imgs, size, K0, None, flags=flags, criteria=crit)
    n = 8 if model == "opencv8" else 5
    return K, dist.ravel()[:n], rms, [r.ravel() for r in rvecs], [t.ravel() for t in tvecs]


def _project(obj, rvec, tvec, K, dist, model):
    if model == "fisheye":
        p, _ = cv2.fisheye.projectPoints(
            obj.reshape(-1, 1, 3).astype(np.float64),
            np.asarray(rvec, np.float64),
            np.asarray(tvec, np.float64),
            K,
            dist,
        )
    else:
        p, _ = cv2.projectPoints(
            obj.astype(np.float64), np.asarray(rvec, np.float64), np.asarray(tvec, np.float64), K, dist
        )
    return p.reshape(-1, 2)


def coverage_fraction(size: tuple[int, int], views: list[BoardView], grid: int = 8) -> float:
    """Share of a grid x grid partition of the image that holds at least one detected corner."""
    w, h = size
    hit = np.zeros((grid, grid), bool)
    for v in views:
        if v.detection is None:
            continue
        c = v.detection.corners
        i = np.clip((c[:, 0] / w * grid).astype(int), 0, grid - 1)
        j = np.clip((c[:, 1] / h * grid).astype(int), 0, grid - 1)
        hit[j, i] = True
    return float(hit.mean())


def coverage_image(size: tuple[int, int], views: list[BoardView], max_side: int = 960) -> np.ndarray:
    """(H, W, 3) uint8 RGB picture: each view's board outline and corners in its own colour on grey,
    with the 8x8 coverage grid (cells without a corner shaded red)."""
    w, h = size
    s = min(1.0, max_side / max(w, h))
    W, H = max(1, int(round(w * s))), max(1, int(round(h * s)))
    img = np.full((H, W, 3), 40, np.uint8)
    grid = 8
    hit = np.zeros((grid, grid), bool)
    for v in views:
        if v.detection is None:
            continue
        c = v.detection.corners
        hit[
            np.clip((c[:, 1] / h * grid).astype(int), 0, grid - 1),
            np.clip((c[:, 0] / w * grid).astype(int), 0, grid - 1),
        ] = True
    for j in range(grid):
        for i in range(grid):
            if not hit[j, i]:
                x0, y0 = int(i * W / grid), int(j * H / grid)
                img[y0 : int((j + 1) * H / grid), x0 : int((i + 1) * W / grid)] = (90, 30, 30)
    for k in range(1, grid):
        cv2.line(img, (int(k * W / grid), 0), (int(k * W / grid), H - 1), (70, 70, 70), 1)
        cv2.line(img, (0, int(k * H / grid)), (W - 1, int(k * H / grid)), (70, 70, 70), 1)
    n = max(1, sum(v.detection is not None for v in views))
    k = 0
    for v in views:
        if v.detection is None:
            continue
        hue = int(180 * k / n)
        k += 1
        colour = cv2.cvtColor(np.uint8([[[hue, 220, 255]]]), cv2.COLOR_HSV2RGB)[0, 0].tolist()
        pts = (v.detection.corners * s).astype(np.float32)
        hull = cv2.convexHull(pts).astype(np.int32)
        cv2.polylines(img, [hull], True, colour, 1, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 2, colour, -1, cv2.LINE_AA)
    return img
