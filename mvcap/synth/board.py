"""``mvcap synth --board-capture``: a calibration board moved through the volume, seen by the synthetic rig.

Each pixel of each camera is traced exactly: its distorted pixel is undistorted
to a ray, the ray meets the board's plane, and the board's picture is sampled
there (bilinear). The board is opaque, printed on one face: a camera behind it
sees a blank back (a picture seen through the board would number the corners
mirrored, which no real board does). So the board's corners sit where the true camera model puts
them, distortion included, and every calibration path has an exact answer:
rig.yaml holds the true cameras and board.json the true board poses.

World: metres, +z up, floor at z = 0 (the same rig as ``mvcap synth``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from mvcap.calib.boards import Board
from mvcap.calib.camera import Camera, Rig
from mvcap.calib.io import save_rig
from mvcap.errors import MvcapInputError
from mvcap.io.atomic import atomic_write_json
from mvcap.io.video import write_video
from mvcap.rotations import axis_angle_to_matrix_np

DEFAULT_BOARD = "charuco:7x5:120mm:90mm:DICT_4X4_50"
#: grey level of the board's unprinted back (0-255)
BACK_GREY = 200.0


@dataclass(frozen=True)
class BoardSynthConfig:
    """cameras, size, fps, seconds: the capture; board: spec; seed: rig and motion; crf: video quality (lower is better)."""

    cameras: int = 4
    seconds: float = 8.0
    fps: float = 10.0
    size: tuple[int, int] = (1280, 720)
    board: str = DEFAULT_BOARD
    seed: int = 0
    crf: int = 10


def board_motion(T: int, fps: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3, 3) board->world rotations and (T, 3) positions of the board's centre, metres.

    The board wanders within 0.8 m of the middle of the room at 0.7-1.7 m height and turns
    its printed face once around the vertical over the capture, tilting up to ~35°."""
    rng = np.random.default_rng(seed + 7)
    t = np.arange(T) / fps
    dur = max(T / fps, 1e-6)
    ph = rng.uniform(0, 2 * np.pi, 4)
    centre = np.stack(
        [
            0.6 * np.sin(2 * np.pi * t / dur * 1.3 + ph[0]),
            0.6 * np.sin(2 * np.pi * t / dur * 0.9 + ph[1]),
            1.2 + 0.4 * np.sin(2 * np.pi * t / dur * 1.7 + ph[2]),
        ],
        -1,
    )
    yaw = 2 * np.pi * t / dur + ph[3]
    tilt = np.radians(25) * np.sin(2 * np.pi * t / dur * 2.3)
    roll = np.radians(20) * np.sin(2 * np.pi * t / dur * 3.1 + 1.0)
    Rs = []
    for a, b, c in zip(yaw, tilt, roll):
        # board frame: x along the columns, y along the rows (down the printed face), z into the board.
        # Start upright facing -x_world... then yaw about world z, tilt about the board's x, roll about its z.
        face = np.array([np.cos(a), np.sin(a), 0.0])  # where the printed face looks
        z = -face
        y = np.array([0.0, 0.0, -1.0])
        x = np.cross(y, z)
        R0 = np.stack([x, y, z], 1)  # board -> world
        R = R0 @ axis_angle_to_matrix_np(np.array([b, 0.0, 0.0])) @ axis_angle_to_matrix_np(np.array([0.0, 0.0, c]))
        Rs.append(R)
    return np.stack(Rs), centre


class BoardRenderer:
    """Renders one board into one camera (pixel rays computed once)."""

    def __init__(self, board: Board, cam: Camera, px_per_square: int = 64, supersample: int = 3) -> None:
        self.board, self.cam = board, cam
        img, self.scale = board.image(px_per_square)
        m = px_per_square // 2  # white margin around the printed pattern
        self.margin = m
        self.texture = cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255).astype(np.float32)
        self.back = np.full_like(self.texture, BACK_GREY)  # the unprinted back face
        w, h = cam.size
        ss = self.ss = int(supersample)
        sub = (np.arange(ss) + 0.5) / ss - 0.5  # sub-pixel sample offsets (box filter over the pixel)
        uu, vv = np.meshgrid(
            np.arange(w * ss, dtype=np.float64) / ss + sub[0], np.arange(h * ss, dtype=np.float64) / ss + sub[0]
        )
        xy = cam.undistort_points(np.stack([uu, vv], -1).reshape(-1, 2), normalized=True)
        self.rays = np.concatenate([xy, np.ones((len(xy), 1))], 1).reshape(
            h * ss, w * ss, 3
        )  # camera-frame rays per sub-pixel

    def render(self, R_wb: np.ndarray, centre_w: np.ndarray, background: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 RGB: the board (board->world R_wb, its centre at centre_w, metres) over background;
        its printed face (toward the board's -z) where the camera is in front, its blank back otherwise."""
        cam, board = self.cam, self.board
        ex, ey = board.extent
        t_wb = centre_w - R_wb @ np.array([ex / 2, ey / 2, 0.0])  # board origin in the world
        R = cam.R @ R_wb
        t = cam.R @ t_wb + cam.t
        out = background.copy()
        # only the rays inside the board's box in the image (its outline, margin included, sampled densely)
        mg = self.margin / self.scale
        s_ = np.linspace(0, 1, 25)
        edge = np.concatenate(
            [np.stack([s_ * (ex + 2 * mg) - mg, np.full_like(s_, v)], 1) for v in (-mg, ey + mg)]
            + [np.stack([np.full_like(s_, u), s_ * (ey + 2 * mg) - mg], 1) for u in (-mg, ex + mg)]
        )
        edge_c = np.concatenate([edge, np.zeros((len(edge), 1))], 1) @ R.T + t
        if (edge_c[:, 2] <= 0.05).any():
            return out  # the board crosses the camera plane: not drawn
        uv = cam.project(np.concatenate([edge, np.zeros((len(edge), 1))], 1) @ R_wb.T + t_wb)
        h, w, ss = cam.height, cam.width, self.ss
        x0, y0 = np.floor(uv.min(0)).astype(int) - 2
        x1, y1 = np.ceil(uv.max(0)).astype(int) + 2
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if x1 <= x0 or y1 <= y0:
            return out
        rays = self.rays[y0 * ss : y1 * ss, x0 * ss : x1 * ss].reshape(-1, 3)
        n = R[:, 2]
        texture = (
            self.texture if float(n @ t) > 0 else self.back
        )  # the camera (at 0) on the printed side: -z of the board
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (n @ t) / (rays @ n)
            b = (rays * s[:, None] - t) @ R  # board coordinates, metres
        ok = (s > 0) & np.isfinite(s)
        mx = np.where(ok, b[:, 0] * self.scale - 0.5 + self.margin, -1e6).astype(np.float32)
        my = np.where(ok, b[:, 1] * self.scale - 0.5 + self.margin, -1e6).astype(np.float32)
        H, W = (y1 - y0), (x1 - x0)
        val = cv2.remap(
            texture,
            mx.reshape(H * ss, W * ss),
            my.reshape(H * ss, W * ss),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=-1.0,
        )
        inside = (val >= 0).astype(np.float32).reshape(H, ss, W, ss).mean((1, 3))
        val = np.maximum(val, 0).reshape(H, ss, W, ss).mean((1, 3))
        tint = np.array([0.97, 0.97, 0.95], np.float32)
        patch = out[y0:y1, x0:x1].astype(np.float32) * (1 - inside[..., None]) + val[..., None] * tint
        out[y0:y1, x0:x1] = np.clip(np.rint(patch), 0, 255).astype(np.uint8)
        return out


def synthesize_board(
    out: str | Path,
    rig: Rig,
    config: BoardSynthConfig = BoardSynthConfig(),
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Write OUT/CAM.mp4 (the board moving), OUT/rig.yaml (true cameras) and OUT/board.json
    (spec, fps, true board->world poses per frame); returns a summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    board = Board.parse(config.board)
    T = int(round(config.seconds * config.fps))
    if T < 3:
        raise MvcapInputError(f"--seconds {config.seconds}: expected at least 3 frames at {config.fps:g} fps")
    Rs, centres = board_motion(T, config.fps, config.seed)
    rng = np.random.default_rng(config.seed + 11)
    seen = {}
    for cam in rig:
        w, h = cam.size
        grad = np.linspace(150, 110, h, dtype=np.float32)[:, None, None] * np.array([1.0, 0.98, 0.95], np.float32)
        background = np.clip(np.broadcast_to(grad, (h, w, 3)) + rng.normal(0, 3, (h, w, 1)), 0, 255).astype(np.uint8)
        r = BoardRenderer(board, cam)
        facing = []

        def frames(r=r, background=background, cam=cam, facing=facing):
            for k in range(T):
                facing.append(bool((cam.center - centres[k]) @ (-Rs[k][:, 2]) > 0))
                yield r.render(Rs[k], centres[k], background)
                if progress is not None:
                    progress(1)

        write_video(out / f"{cam.name}.mp4", frames(), config.fps, crf=config.crf)
        seen[cam.name] = int(sum(facing))
    save_rig(
        rig.__class__(
            tuple(c.with_(time_offset=0.0, video=f"{c.name}.mp4") for c in rig), source="<synth --board-capture>"
        ),
        out / "rig.yaml",
    )
    ex, ey = board.extent
    origins = centres - np.einsum("tij,j->ti", Rs, np.array([ex / 2, ey / 2, 0.0]))
    atomic_write_json(
        out / "board.json",
        {
            "board": board.spec,
            "fps": config.fps,
            "frames": T,
            "frame": "board -> world: X_world = R @ X_board + t (metres)",
            "R": Rs.tolist(),
            "t": origins.tolist(),
        },
    )
    return {
        "out": str(out),
        "cameras": rig.names,
        "frames": T,
        "fps": config.fps,
        "board": board.spec,
        "frames_facing": seen,
    }


def load_board_truth(path: str | Path) -> tuple[str, np.ndarray, np.ndarray]:
    """board.json -> (spec, R (T, 3, 3), t (T, 3))."""
    d = json.loads(Path(path).read_text())
    return d["board"], np.array(d["R"]), np.array(d["t"])
