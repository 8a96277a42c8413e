"""Rigs for the calibration tests: a plausible 4-camera rig (the one calib/examples/ holds)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mvcap.calib.camera import Camera, Rig
from mvcap.synth.rigs import look_at

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "calib" / "examples"
#: example file (or folder) per format
EXAMPLE_FILES = {
    "rig": EXAMPLES / "rig.yaml",
    "easymocap": EXAMPLES / "easymocap",
    "toml": EXAMPLES / "calibration.toml",
    "qualisys": EXAMPLES / "calibration.qca.txt",
    "panoptic": EXAMPLES / "calibration_panoptic.json",
    "shelf": EXAMPLES / "calibration_shelf.json",
}


def example_rig(time_offsets: bool = True) -> Rig:
    """4 cameras on a 3.5 m circle at 1.6-2.4 m height, 1920x1080, mild distortion."""
    cams = []
    specs = [
        (0.0, 1.8, 1452.3, 1450.9, 961.2, 538.7, [-0.112, 0.0871, 0.00031, -0.00042, -0.0213]),
        (92.0, 2.1, 1498.7, 1497.2, 955.8, 544.1, [-0.098, 0.0712, -0.00018, 0.00027, -0.0154]),
        (181.0, 1.6, 1475.1, 1476.0, 963.9, 541.3, [-0.121, 0.0934, 0.00052, 0.00011, -0.0257]),
        (268.0, 2.4, 1461.8, 1460.4, 958.4, 536.2, [-0.105, 0.0803, -0.00036, -0.00021, -0.0188]),
    ]
    for i, (deg, height, fx, fy, cx, cy, dist) in enumerate(specs):
        a = np.deg2rad(deg)
        R, t = look_at([3.5 * np.cos(a), 3.5 * np.sin(a), height], [0.0, 0.0, 1.0])
        cams.append(
            Camera(
                name=f"cam{i + 1:02d}",
                size=(1920, 1080),
                K=[[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
                dist=dist,
                R=R,
                t=t,
                time_offset=(0.0, 0.0125, -0.0083, 0.0217)[i] if time_offsets else 0.0,
                video=f"cam{i + 1:02d}.mp4" if time_offsets else None,
            )
        )
    return Rig(tuple(cams), source="example", format="rig")


def without_extras(cam: Camera) -> Camera:
    """The fields every format carries (no time offset, no video name)."""
    return cam.with_(time_offset=0.0, video=None)


def board_pictures(
    board, cam: Camera, n: int, seed: int = 0, distance: float = 1.2, spread: float = 1.0
) -> list[np.ndarray]:
    """n (H, W, 3) uint8 pictures of ``board`` at varied poses in front of ``cam`` (its intrinsics only)."""
    import cv2

    from mvcap.synth.board import BoardRenderer

    rng = np.random.default_rng(seed)
    r = BoardRenderer(board, cam.with_(R=np.eye(3), t=np.zeros(3)), px_per_square=32, supersample=2)
    bg = np.full((cam.height, cam.width, 3), 120, np.uint8)
    ex, ey = board.extent
    out = []
    for _ in range(n):
        Rb = cv2.Rodrigues(rng.uniform(-0.5, 0.5, 3))[0]
        off = spread * np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.18, 0.18), 0.0]) * (ex + ey)
        out.append(r.render(Rb, np.array([0, 0, distance * (ex + ey)]) + off, bg))
    return out


def write_board_pictures(folder: Path, board, cam: Camera, n: int, seed: int = 0) -> Path:
    """``folder`` holding n PNG pictures of the board seen by ``cam`` (see :func:`board_pictures`)."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    for k, img in enumerate(board_pictures(board, cam, n, seed)):
        cv2.imwrite(str(folder / f"v{k:02d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return folder


# ``mvcap`` argument lists (as run_cli takes them) of the calibration commands the tests run again and again


def intrinsics_args(inputs: list, board: str, out: Path, *extra) -> list:
    """``mvcap calib intrinsics``: a folder of pictures or a video per camera, the board spec, the output file."""
    return ["calib", "intrinsics", *inputs, "--board", board, "-o", out, *extra]


def extrinsics_args(videos: list, board: str, intrinsics: Path, out: Path, *extra) -> list:
    """``mvcap calib extrinsics``: a video (or folder) per camera, the board spec, the intrinsics, the output rig."""
    return ["calib", "extrinsics", *videos, "--board", board, "--intrinsics", intrinsics, "-o", out, *extra]


def from_person_args(inputs: list, intrinsics: Path, out: Path, *extra) -> list:
    """``mvcap calib from-person``: ``["--run", DIR]`` or the videos, the intrinsics file, the output rig."""
    return ["calib", "from-person", *inputs, "--intrinsics", intrinsics, "-o", out, *extra]


def board_capture_args(folder: Path, spec: str, *extra) -> list:
    """``mvcap synth --board-capture`` of the board ``spec``: 3 cameras, 3 s at 4 fps (12 frames), 640x360."""
    size = ["--cameras", "3", "--seconds", "3", "--fps", "4", "--size", "640x360"]
    return ["synth", folder, "--board-capture", "--board-spec", spec, *size, *extra]
