"""Build samples/walk4: a tiny 4-camera capture for the README's quick start.

A stick figure walks a circle inside a floor grid; each camera sees it through
its own calibrated, distorted lens. The cameras started recording at different
times (their offsets are in rig.yaml), and cam03 dropped one frame, so the
sync stage has real work to do.

Usage: python scripts/make_sample.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from mvcap.calib.camera import Camera, Rig
from mvcap.calib.io import save_rig
from mvcap.calib.synthetic import look_at
from mvcap.io.video import write_video

FPS = 25.0
SECONDS = 3.0
SIZE = (480, 272)
OFFSETS = (0.0, 0.12, -0.08, 0.2)  # seconds each camera's clock lags the common clock


def make_rig() -> Rig:
    cams = []
    for i in range(4):
        a = np.pi / 4 + i * np.pi / 2
        c = np.array([4.0 * np.cos(a), 4.0 * np.sin(a), 1.8])
        R, t = look_at(c, [0.0, 0.0, 0.9])
        f = 330.0 + 15 * i
        K = np.array([[f, 0, SIZE[0] / 2 - 0.5 + 3 * i], [0, f, SIZE[1] / 2 - 0.5 - 2 * i], [0, 0, 1]])
        dist = np.array([-0.12 + 0.02 * i, 0.03, 0.0005, -0.0003, 0.0])
        cams.append(Camera(f"cam{i + 1:02d}", SIZE, K, dist, R, t, time_offset=OFFSETS[i], video=f"cam{i + 1:02d}.mp4"))
    return Rig(tuple(cams), source="samples/walk4/rig.yaml")


def skeleton(t: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """World points (metres, +z up) of a walking stick figure at time t (s)."""
    phase = 2 * np.pi * t / SECONDS
    centre = np.array([1.2 * np.cos(phase), 1.2 * np.sin(phase), 0.0])
    fwd = np.array([-np.sin(phase), np.cos(phase), 0.0])
    left = np.cross([0.0, 0.0, 1.0], fwd)
    swing = 0.35 * np.sin(2 * np.pi * 1.8 * t)
    pelvis = centre + [0, 0, 0.95]
    pts = {
        "pelvis": pelvis,
        "neck": pelvis + [0, 0, 0.55],
        "head": pelvis + [0, 0, 0.75],
        "lhip": pelvis + 0.1 * left, "rhip": pelvis - 0.1 * left,
        "lfoot": centre + 0.1 * left + swing * fwd, "rfoot": centre - 0.1 * left - swing * fwd,
        "lhand": pelvis + [0, 0, 0.05] + 0.25 * left - 0.6 * swing * fwd,
        "rhand": pelvis + [0, 0, 0.05] - 0.25 * left + 0.6 * swing * fwd,
    }
    pts["lknee"] = 0.5 * (pts["lhip"] + pts["lfoot"]) + 0.08 * fwd
    pts["rknee"] = 0.5 * (pts["rhip"] + pts["rfoot"]) + 0.08 * fwd
    names = list(pts)
    bones = [("pelvis", "neck"), ("neck", "head"), ("lhip", "rhip"), ("lhip", "lknee"), ("lknee", "lfoot"),
             ("rhip", "rknee"), ("rknee", "rfoot"), ("neck", "lhand"), ("neck", "rhand")]
    return np.stack([pts[n] for n in names]), [(names.index(a), names.index(b)) for a, b in bones]


def render(cam: Camera, t: float, grid: np.ndarray) -> np.ndarray:
    w, h = cam.size
    img = np.empty((h, w, 3), np.uint8)
    img[:] = np.linspace(90, 160, h, dtype=np.uint8)[:, None, None]
    g = cam.project(grid.reshape(-1, 3)).reshape(grid.shape[0], grid.shape[1], 2)
    for line in g:
        cv2.polylines(img, [np.round(line).astype(np.int32)], False, (200, 200, 200), 1, cv2.LINE_AA)
    pts, bones = skeleton(t)
    uv = cam.project(pts)
    for a, b in bones:
        cv2.line(img, tuple(np.round(uv[a]).astype(int)), tuple(np.round(uv[b]).astype(int)), (220, 60, 40), 4, cv2.LINE_AA)
    cv2.circle(img, tuple(np.round(uv[2]).astype(int)), 9, (240, 200, 160), -1, cv2.LINE_AA)
    return img


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rig = make_rig()
    s = np.linspace(-2, 2, 9)
    dense = np.linspace(-2, 2, 41)
    grid = np.concatenate([
        np.stack([np.broadcast_to(x, dense.shape), dense, np.zeros_like(dense)], -1)[None] for x in s
    ] + [np.stack([dense, np.broadcast_to(y, dense.shape), np.zeros_like(dense)], -1)[None] for y in s])
    n = int(SECONDS * FPS)
    for i, cam in enumerate(rig):
        local = np.arange(n) / FPS
        if cam.name == "cam03":
            local = np.delete(local, 30)  # one dropped frame
        frames = (render(cam, tl + cam.time_offset, grid) for tl in local)
        write_video(out / f"{cam.name}.mp4", frames, FPS, crf=28, timestamps=local)
    save_rig(rig, out / "rig.yaml")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "samples" / "walk4")
