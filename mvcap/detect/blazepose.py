"""BlazePose (MediaPipe Pose, "full" model) on ai-edge-litert, with our own
pre- and post-processing.

Pipeline per image, following MediaPipe's pose graphs (parameters checked
against pose_detection_cpu.pbtxt, pose_detection_to_roi.pbtxt,
pose_landmarks_to_roi.pbtxt and tensors_to_pose_landmarks_and_segmentation.pbtxt):

1. Person detector, 224x224 letterboxed input in [-1, 1]. SSD anchors: 5 layers,
   strides 8, 16, 32, 32, 32, anchor offset 0.5, aspect ratio 1 plus one
   interpolated anchor per layer, fixed anchor size -> 2254 anchors. Each anchor
   regresses 12 values (box centre x, y, w, h and 4 keypoints, in 224-pixel
   units, x before y); the score is a sigmoid of the clipped logit (|x| <= 100).
   Weighted non-maximum suppression at IoU 0.3.
2. Region of interest from the detection's keypoints 0 (hip centre) and 1 (a
   point encoding body size and rotation): a square of side 2 |k1 - k0|, rotated
   so that k0 -> k1 points up in the crop (target angle 90 degrees), scaled by
   1.25.
3. Landmark model on the 256x256 rotated crop (cv2.warpAffine), input in [0, 1].
   Outputs 39 x 5 values (x, y, z in crop pixels, visibility and presence
   logits), a pose-presence score, and 64x64x39 heatmaps used to refine x, y
   (7x7 window, weighted mean where the heatmap peak >= 0.5). Landmarks 33 and
   34 are the auxiliary alignment points that place the next frame's crop
   (tracking); the detector runs again only when the presence score falls below
   the threshold.

Coordinates: internally continuous image coordinates (pixel edges at integers,
as MediaPipe's normalised coordinates times the size); outputs are in OpenCV's
convention (pixel centres at integers), i.e. continuous minus 0.5.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from mvcap.errors import MvcapInputError
from mvcap.io.planar import Yuv420Frame, warp_rgb

DETECTOR_SIZE = 224
LANDMARK_SIZE = 256
HEATMAP_SIZE = 64
N_LANDMARKS = 39  # 33 pose landmarks + 6 auxiliary (33, 34: alignment centre, scale point)
N_KEYPOINTS = 33
ROI_SCALE = 1.25
NMS_IOU = 0.3
SCORE_CLIP = 100.0
HEATMAP_KERNEL = 7
HEATMAP_MIN_CONF = 0.5


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -80, 80)))


# --------------------------------------------------------------------------- detector post-processing


def ssd_anchors(input_size: int = DETECTOR_SIZE, strides=(8, 16, 32, 32, 32), offset: float = 0.5) -> np.ndarray:
    """(A, 2) anchor centres (x, y) normalised to [0, 1], in the model's output order.

    Consecutive layers with the same stride share one feature map; each layer
    contributes two anchors per cell (aspect ratio 1 and the interpolated one),
    all of fixed size 1. For 224 and (8, 16, 32, 32, 32): 28²·2 + 14²·2 + 7²·6 = 2254.
    """
    out = []
    i = 0
    while i < len(strides):
        j = i
        while j < len(strides) and strides[j] == strides[i]:
            j += 1
        per_cell = 2 * (j - i)
        fm = int(np.ceil(input_size / strides[i]))
        ys, xs = np.meshgrid((np.arange(fm) + offset) / fm, (np.arange(fm) + offset) / fm, indexing="ij")
        centres = np.stack([xs.ravel(), ys.ravel()], -1)
        out.append(np.repeat(centres, per_cell, axis=0))
        i = j
    return np.concatenate(out).astype(np.float64)


_ANCHORS = ssd_anchors()


def decode_detections(
    raw: np.ndarray, logits: np.ndarray, anchors: np.ndarray = _ANCHORS, input_size: int = DETECTOR_SIZE
):
    """Raw detector outputs -> boxes, keypoints, scores (all anchors).

    raw: (A, 12); logits: (A,) or (A, 1). Returns boxes (A, 4) as x0, y0, x1, y1,
    keypoints (A, 4, 2) and scores (A,), normalised to the letterboxed input.
    """
    raw = np.asarray(raw, np.float64).reshape(len(anchors), -1)
    scores = _sigmoid(np.clip(np.asarray(logits, np.float64).reshape(-1), -SCORE_CLIP, SCORE_CLIP))
    c = raw[:, 0:2] / input_size + anchors
    wh = raw[:, 2:4] / input_size
    boxes = np.concatenate([c - wh / 2, c + wh / 2], -1)
    kps = raw[:, 4:12].reshape(-1, 4, 2) / input_size + anchors[:, None, :]
    return boxes, kps, scores


def box_iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Intersection over union of one x0, y0, x1, y1 box (4,) with each of boxes (N, 4)."""
    x0 = np.maximum(box[0], boxes[:, 0])
    y0 = np.maximum(box[1], boxes[:, 1])
    x1 = np.minimum(box[2], boxes[:, 2])
    y1 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda b: np.clip(b[..., 2] - b[..., 0], 0, None) * np.clip(b[..., 3] - b[..., 1], 0, None)  # noqa: E731
    union = area(box) + area(boxes) - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def weighted_nms(boxes, kps, scores, min_score: float, iou_threshold: float = NMS_IOU, max_out: int = 5):
    """Weighted NMS: each cluster (IoU >= threshold with the best remaining box)
    is replaced by the score-weighted mean of its boxes and keypoints, keeping
    the best score. Returns a list of (score, box (4,), keypoints (4, 2)), best first."""
    keep = np.flatnonzero(scores >= min_score)
    order = keep[np.argsort(-scores[keep])]
    out = []
    while len(order) and len(out) < max_out:
        best = order[0]
        ious = box_iou(boxes[best], boxes[order])
        cluster = order[ious >= iou_threshold]
        wts = scores[cluster]
        wsum = wts.sum()
        out.append(
            (
                float(scores[best]),
                (boxes[cluster] * wts[:, None]).sum(0) / wsum,
                (kps[cluster] * wts[:, None, None]).sum(0) / wsum,
            )
        )
        order = order[ious < iou_threshold]
    return out


# --------------------------------------------------------------------------- regions of interest


@dataclass(frozen=True)
class Roi:
    """A square, rotated crop region in continuous image pixels.

    cx, cy: centre; size: side length; rotation: radians, the angle that turns
    the crop's up direction onto the body's (clockwise on screen, y down).
    """

    cx: float
    cy: float
    size: float
    rotation: float

    def corners(self) -> np.ndarray:
        """(4, 2) corners in continuous pixels (top-left, top-right, bottom-right, bottom-left of the crop)."""
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        R = np.array([[c, -s], [s, c]])
        n = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * self.size
        return n @ R.T + [self.cx, self.cy]


def roi_from_alignment(center, scale_point, scale: float = ROI_SCALE) -> Roi:
    """ROI from an alignment pair in continuous pixels: centre and a point whose
    offset gives half the size and the body's up direction."""
    x0, y0 = float(center[0]), float(center[1])
    x1, y1 = float(scale_point[0]), float(scale_point[1])
    rot = np.pi / 2 - np.arctan2(-(y1 - y0), x1 - x0)
    rot = (rot + np.pi) % (2 * np.pi) - np.pi
    side = 2.0 * np.hypot(x1 - x0, y1 - y0) * scale
    return Roi(x0, y0, side, float(rot))


def crop_matrix(roi: Roi, out_size: int = LANDMARK_SIZE) -> np.ndarray:
    """(2, 3) affine map from crop pixel centres to OpenCV source pixels (for
    ``cv2.warpAffine(..., flags=WARP_INVERSE_MAP)``)."""
    c, s = np.cos(roi.rotation), np.sin(roi.rotation)
    A = roi.size / out_size * np.array([[c, -s], [s, c]])
    # crop pixel centre (u, v) -> normalised (u + 0.5) / n - 0.5 -> continuous src -> OpenCV src (- 0.5)
    b = np.array([roi.cx, roi.cy]) - 0.5 + A @ np.array([0.5 - out_size / 2, 0.5 - out_size / 2])
    return np.hstack([A, b[:, None]])


def crop_to_image(points_crop: np.ndarray, roi: Roi, out_size: int = LANDMARK_SIZE) -> np.ndarray:
    """(..., 2) continuous crop coordinates (0..out_size) -> continuous image coordinates."""
    c, s = np.cos(roi.rotation), np.sin(roi.rotation)
    n = np.asarray(points_crop, np.float64) / out_size - 0.5
    x = roi.cx + roi.size * (c * n[..., 0] - s * n[..., 1])
    y = roi.cy + roi.size * (s * n[..., 0] + c * n[..., 1])
    return np.stack([x, y], -1)


def letterbox_matrix(width: int, height: int, out_size: int = DETECTOR_SIZE):
    """(2, 3) forward affine (OpenCV src -> dst pixels) fitting the image into a
    square, centred, plus (scale, pad_x, pad_y) in continuous pixels."""
    scale = out_size / max(width, height)
    pad_x = (out_size - width * scale) / 2
    pad_y = (out_size - height * scale) / 2
    # continuous: dst = src * scale + pad; OpenCV centres: (x + 0.5) * scale + pad - 0.5
    M = np.array([[scale, 0, 0.5 * scale + pad_x - 0.5], [0, scale, 0.5 * scale + pad_y - 0.5]])
    return M, (scale, pad_x, pad_y)


def refine_from_heatmap(
    xy_norm: np.ndarray, heatmap: np.ndarray, kernel: int = HEATMAP_KERNEL, min_conf: float = HEATMAP_MIN_CONF
) -> np.ndarray:
    """Refine (L, 2) normalised crop coordinates with (h, w, L) heatmap logits:
    the sigmoid-weighted mean position in a kernel x kernel window around each
    landmark, used where the window's peak reaches ``min_conf``."""
    h, w, L = heatmap.shape
    off = kernel // 2
    cols = np.clip((xy_norm[:, 0] * w).astype(int), 0, w - 1)
    rows = np.clip((xy_norm[:, 1] * h).astype(int), 0, h - 1)
    d = np.arange(-off, off + 1)
    rr = rows[:, None, None] + d[None, :, None]  # (L, k, 1)
    cc = cols[:, None, None] + d[None, None, :]  # (L, 1, k)
    inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    rr_c, cc_c = np.clip(rr, 0, h - 1), np.clip(cc, 0, w - 1)
    vals = _sigmoid(heatmap[rr_c, cc_c, np.arange(L)[:, None, None]].astype(np.float64)) * inside
    total = vals.sum((1, 2))
    peak = vals.max((1, 2))
    ok = (peak >= min_conf) & (total > 0)
    safe = np.where(ok, total, 1.0)
    mx = (vals * cc).sum((1, 2)) / safe / w
    my = (vals * rr).sum((1, 2)) / safe / h
    out = xy_norm.copy()
    out[ok, 0] = mx[ok]
    out[ok, 1] = my[ok]
    return out


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class PoseResult:
    """One image's result.

    keypoints: (33, 3) float32 u, v (OpenCV pixels of the input image) and a
      confidence (visibility x presence, both sigmoids); zeros when absent.
    box: (4,) x0, y0, x1, y1 around the landmarks (NaN when absent).
    present: the landmark model's pose-presence score passed the threshold.
    score: that score (0 when nobody was searched for / found).
    roi: the crop used (None when absent). detected: the person detector ran.
    """

    keypoints: np.ndarray
    box: np.ndarray
    present: bool
    score: float
    roi: Roi | None
    detected: bool
    next_roi: Roi | None = None


def _absent(detected: bool) -> PoseResult:
    return PoseResult(
        np.zeros((N_KEYPOINTS, 3), np.float32), np.full(4, np.nan, np.float32), False, 0.0, None, detected, None
    )


# --------------------------------------------------------------------------- runtime


def default_threads() -> int:
    """Inference threads: every core on small machines (on an idle 2-core machine,
    2 threads gave 18.5-20.3 four-view frames/s against 13.8 with 1, see
    bench/RESULTS.md); on larger ones leave two cores to the video decoders."""
    n = os.cpu_count() or 1
    return n if n <= 4 else n - 2


_FD2_LOCK = threading.Lock()  # one redirection of fd 2 at a time: two threads' would restore each other's file


@contextlib.contextmanager
def _without_litert_info() -> Iterator[None]:
    """Keep LiteRT's own ``INFO: ...`` lines (``Created TensorFlow Lite XNNPACK delegate for CPU``, written to
    file descriptor 2 by its C++ runtime when the first interpreter allocates its tensors) out of mvcap's stderr,
    where they broke the progress bar. Its environment variables (TF_CPP_MIN_LOG_LEVEL, TFLITE_LOG_LEVEL) do not
    silence it (ai-edge-litert 2.4), so fd 2 goes to a temporary file for the block; any other line it wrote
    (a warning, an error) is written to stderr afterwards. Without a usable fd 2 the block runs as it is."""
    with _FD2_LOCK:
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):
            yield
            return
        with _fd2_to_a_file(saved):
            yield


@contextlib.contextmanager
def _fd2_to_a_file(saved: int) -> Iterator[None]:
    """fd 2 to a temporary file for the block, then back to ``saved`` (closed after); the lines caught that are
    not ``INFO: ...`` go to stderr."""
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            other = [
                line for line in caught.read().decode("utf-8", "replace").splitlines() if not line.startswith("INFO: ")
            ]
            if other:
                sys.stderr.write("\n".join(other) + "\n")
                sys.stderr.flush()


class _Model:
    """A litert model with an interpreter for batch 1 and one for ``max_batch`` (made when first needed).

    A batch runs in chunks of ``max_batch`` and the rest one image at a time: each interpreter holds
    its activations for its batch size (the landmark model about 50 MB per image), so one interpreter
    per batch size met (1 to 8 for a varying number of people) came to 0.6 GB over a long clip.
    """

    def __init__(self, path: Path, num_threads: int, max_batch: int) -> None:
        try:
            from ai_edge_litert.interpreter import Interpreter
        except ImportError:  # pragma: no cover - depends on the install
            raise MvcapInputError(
                "the bundled detector needs ai-edge-litert: pip install 'mvcap[detect]' (or pip install ai-edge-litert)"
            ) from None
        self._Interpreter = Interpreter
        self.path = str(path)
        self.num_threads = num_threads
        self.max_batch = max_batch
        self._by_batch: dict[int, object] = {}

    def _interp(self, b: int):
        it = self._by_batch.get(b)
        if it is None:
            with _without_litert_info():
                it = self._Interpreter(model_path=self.path, num_threads=self.num_threads)
                inp = it.get_input_details()[0]
                if b != 1:
                    it.resize_tensor_input(inp["index"], [b, *inp["shape"][1:]])
                it.allocate_tensors()
            self._by_batch[b] = it
        return it

    def run(self, x: np.ndarray, outputs: list[int]) -> list[np.ndarray]:
        """x (B, H, W, 3) float32 -> the requested outputs, each (B, ...)."""
        res: list[list[np.ndarray]] = [[] for _ in outputs]
        full = len(x) - len(x) % self.max_batch  # whole chunks of max_batch, then the rest one image at a time
        starts = list(range(0, full, self.max_batch)) + list(range(full, len(x)))
        for s in starts:
            xb = np.ascontiguousarray(x[s : s + (self.max_batch if s < full else 1)])
            it = self._interp(len(xb))
            it.set_tensor(it.get_input_details()[0]["index"], xb)
            it.invoke()
            det = it.get_output_details()
            for k, o in enumerate(outputs):
                res[k].append(it.get_tensor(det[o]["index"]).reshape(len(xb), -1))
        return [np.concatenate(r) for r in res]


class BlazePose:
    """The bundled detector: person detector + full landmark model, batched.

    model_paths: {file name: path} from :func:`mvcap.detect.models.ensure_models`
      (default: the installed models; raises if missing).
    num_threads: litert threads (default :func:`default_threads`).
    detection_threshold: person-detector score to accept a person.
    presence_threshold: landmark pose-presence score under which tracking is lost.
    refine: refine landmarks with the heatmaps (as MediaPipe does).
    max_batch: images per interpreter call (a batch's remainder runs one image at a time).
    """

    def __init__(
        self,
        model_paths: dict[str, Path] | None = None,
        num_threads: int | None = None,
        detection_threshold: float = 0.5,
        presence_threshold: float = 0.5,
        refine: bool = True,
        max_batch: int = 4,
    ) -> None:
        if model_paths is None:
            from mvcap.detect.models import installed_paths, model_dir

            model_paths = installed_paths()
            if model_paths is None:
                raise MvcapInputError(
                    f"BlazePose models are not installed in {model_dir()}; run 'mvcap models fetch' (or 'mvcap models import FILE' offline)"
                )
        threads = num_threads or default_threads()
        # The detector graph reshapes its outputs to batch 1 internally, so it
        # cannot be batched (checked: batched outputs differ); the landmark model can.
        self.detector = _Model(Path(model_paths["pose_detection.tflite"]), threads, 1)
        self.landmarker = _Model(Path(model_paths["pose_landmark_full.tflite"]), threads, max_batch)
        self.detection_threshold = float(detection_threshold)
        self.presence_threshold = float(presence_threshold)
        self.refine = bool(refine)

    # -- stage 1: person detector
    def find_people(self, images: list[np.ndarray | Yuv420Frame]) -> list[list[tuple[float, np.ndarray, np.ndarray]]]:
        """Run the person detector on each (H, W, 3) uint8 RGB image (or :class:`mvcap.io.planar.Yuv420Frame`).

        Returns per image a list of (score, box (4,), keypoints (4, 2)) in
        continuous image pixels, best first.
        """
        if not images:
            return []
        batch = np.empty((len(images), DETECTOR_SIZE, DETECTOR_SIZE, 3), np.float32)
        geo = []
        for i, img in enumerate(images):
            h, w = img.shape[:2]
            M, g = letterbox_matrix(w, h)
            lb = warp_rgb(img, M, (DETECTOR_SIZE, DETECTOR_SIZE), cv2.INTER_LINEAR, cv2.BORDER_CONSTANT)
            np.multiply(lb, 2.0 / 255.0, out=batch[i], casting="unsafe")
            batch[i] -= 1.0
            geo.append(g)
        raw, logits = self.detector.run(batch, [0, 1])
        out = []
        for i, (scale, px, py) in enumerate(geo):
            boxes, kps, scores = decode_detections(raw[i], logits[i])
            found = weighted_nms(boxes, kps, scores, self.detection_threshold)
            conv = lambda p: (p * DETECTOR_SIZE - [px, py]) / scale  # noqa: E731  letterbox -> continuous image px
            out.append([(s, np.concatenate([conv(b[:2]), conv(b[2:])]), conv(k)) for s, b, k in found])
        return out

    def detect_rois(self, images: list[np.ndarray | Yuv420Frame]) -> list[Roi | None]:
        """Person detector -> the best person's ROI per image (None if nobody)."""
        return [roi_from_alignment(p[0][2][0], p[0][2][1]) if p else None for p in self.find_people(images)]

    # -- stage 2: landmarks
    def landmarks(self, images: list[np.ndarray | Yuv420Frame], rois: list[Roi]) -> list[tuple[np.ndarray, float]]:
        """Run the landmark model on each image's ROI crop.

        Returns per image (lm (39, 5) with x, y in continuous image pixels, z,
        visibility and presence probabilities; pose-presence score).
        """
        if not images:
            return []
        batch = np.empty((len(images), LANDMARK_SIZE, LANDMARK_SIZE, 3), np.float32)
        for i, (img, roi) in enumerate(zip(images, rois)):
            crop = warp_rgb(
                img,
                crop_matrix(roi),
                (LANDMARK_SIZE, LANDMARK_SIZE),
                cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                cv2.BORDER_REPLICATE,
            )
            np.multiply(crop, 1.0 / 255.0, out=batch[i], casting="unsafe")
        outs = self.landmarker.run(batch, [0, 1, 3] if self.refine else [0, 1])
        raw, flag = outs[0], outs[1]
        res = []
        for i, roi in enumerate(rois):
            lm = raw[i].reshape(N_LANDMARKS, 5).astype(np.float64)
            xy = lm[:, :2] / LANDMARK_SIZE
            if self.refine:
                xy = refine_from_heatmap(xy, outs[2][i].reshape(HEATMAP_SIZE, HEATMAP_SIZE, N_LANDMARKS))
            img_xy = crop_to_image(xy * LANDMARK_SIZE, roi)
            z = lm[:, 2:3] * roi.size / LANDMARK_SIZE
            res.append((np.concatenate([img_xy, z, _sigmoid(lm[:, 3:5])], -1), float(flag[i, 0])))
        return res

    def pose_result(self, lm: np.ndarray, score: float, roi: Roi, detected: bool, size: tuple[int, int]) -> PoseResult:
        """A landmark-model output (from :meth:`landmarks`) as a PoseResult; absent under the presence threshold.
        size: the image (width, height) in pixels."""
        if score < self.presence_threshold:
            return _absent(detected)
        kp = np.empty((N_KEYPOINTS, 3), np.float32)
        kp[:, :2] = lm[:N_KEYPOINTS, :2] - 0.5
        kp[:, 2] = lm[:N_KEYPOINTS, 3] * lm[:N_KEYPOINTS, 4]
        w, h = size
        xs = np.clip(kp[:, 0], -0.5, w - 0.5)
        ys = np.clip(kp[:, 1], -0.5, h - 0.5)
        box = np.array([xs.min(), ys.min(), xs.max(), ys.max()], np.float32)
        nxt = roi_from_alignment(lm[33, :2], lm[34, :2])
        return PoseResult(kp, box, True, score, roi, detected, nxt if nxt.size > 8 else None)

    # -- both, with tracking
    def process(
        self, images: list[np.ndarray | Yuv420Frame | None], rois: list[Roi | None] | None = None
    ) -> list[PoseResult]:
        """One frame of V views. ``rois`` are the crops tracked from the previous
        frame (None: run the person detector). A tracked crop whose presence
        score falls below the threshold is re-detected in the same frame.
        Use each result's ``next_roi`` as the next frame's ``rois``.
        """
        V = len(images)
        rois = list(rois) if rois is not None else [None] * V
        if len(rois) != V:
            raise ValueError(f"process: {V} images but {len(rois)} rois")
        results: list[PoseResult | None] = [None] * V
        detected = [False] * V
        todo = [v for v in range(V) if images[v] is not None and rois[v] is None]
        for v, r in zip(todo, self.detect_rois([images[v] for v in todo])):
            rois[v], detected[v] = r, True
        for v in range(V):
            if images[v] is None or rois[v] is None:
                results[v] = _absent(detected[v])
        run = [v for v in range(V) if results[v] is None]
        lost = []
        for v, (lm, score) in zip(run, self.landmarks([images[v] for v in run], [rois[v] for v in run])):
            res = self.pose_result(lm, score, rois[v], detected[v], images[v].shape[1::-1])
            if not res.present and not detected[v]:
                lost.append(v)
            results[v] = res
        if lost:  # tracking lost: detect again in this frame
            fresh = self.detect_rois([images[v] for v in lost])
            again = [(v, r) for v, r in zip(lost, fresh) if r is not None]
            for v in lost:
                results[v] = _absent(True)
            if again:
                outs = self.landmarks([images[v] for v, _ in again], [r for _, r in again])
                for (v, r), (lm, score) in zip(again, outs):
                    results[v] = self.pose_result(lm, score, r, True, images[v].shape[1::-1])
        return results  # type: ignore[return-value]

    def __call__(self, image: np.ndarray) -> PoseResult:
        """Single image, no tracking."""
        return self.process([image])[0]
