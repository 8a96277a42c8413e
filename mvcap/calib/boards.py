"""Calibration boards: the spec string, the board's 3D corners, detection in an image, rendering.

A board is given on the command line as one string (``--board SPEC``):

* ``checker:COLSxROWS:SQUARE`` - a checkerboard with COLS x ROWS *inner* corners
  (e.g. ``checker:4x7:60mm``);
* ``charuco:COLSxROWS:SQUARE:MARKER[:DICT]`` - a ChArUco board of COLS x ROWS
  *squares*, square and marker side lengths, and an OpenCV ArUco dictionary
  (default ``DICT_4X4_50``; e.g. ``charuco:7x5:40mm:30mm:DICT_5X5_100``).

Lengths need a unit suffix (``mm``, ``cm``, ``m``): a bare number is refused, since boards are
measured in mm as often as in m and a wrong guess scales the whole rig by 1000.

Board frame (OpenCV's): origin at the outer corner of the printed pattern (one
square before the first detectable corner), +x along the columns, +y along the
rows, +z into the board (away from the viewer); z = 0 on the board, metres. Corner ids run row by row (checkerboard: all COLS*ROWS corners;
ChArUco: the (COLS-1)*(ROWS-1) inner chessboard corners).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mvcap.errors import MvcapInputError

if TYPE_CHECKING:  # numpy is imported where used: start-up stays light
    import numpy as np

BOARD_SPEC_HELP = (
    "checker:COLSxROWS:SQUARE (inner corners, e.g. checker:4x7:60mm) or "
    "charuco:COLSxROWS:SQUARE:MARKER[:DICT] (squares, e.g. charuco:7x5:40mm:30mm:DICT_4X4_50)"
)
_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def _length(text: str, what: str, spec: str) -> float:
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[-+]?[0-9]+)?)\s*(mm|cm|m|)\s*", text.lower())
    if not m:
        raise MvcapInputError(
            f"--board {spec[:60]!r}: {what} {text[:30]!r} is not a length (expected a number with mm, cm or m, e.g. 60mm)"
        )
    if not m.group(2):
        n = m.group(1)
        raise MvcapInputError(
            f"--board {spec[:60]!r}: the {what} {n} has no unit; write it with mm, cm or m "
            f"(e.g. {n}mm if you measured {n} millimetres): a bare number could be any of them, and a wrong guess scales the rig by 1000"
        )
    value = float(m.group(1)) * _UNITS[m.group(2)]
    if value <= 0:
        raise MvcapInputError(f"--board {spec[:60]!r}: {what} must be positive")
    return value


@dataclass(frozen=True)
class BoardDetection:
    """Corners of one board found in one image.

    ids: (N,) int corner ids (rows of :meth:`Board.object_points`).
    corners: (N, 2) float64 pixels (u, v) in the image as given (distorted).
    """

    ids: np.ndarray
    corners: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class Board:
    """A planar calibration target (see the module docstring for the spec and the frame).

    kind: "checker" or "charuco"; cols, rows: inner corners (checker) or squares (charuco);
    square, marker: side lengths in metres (marker only for ChArUco); dictionary: ArUco dictionary name.
    """

    kind: str
    cols: int
    rows: int
    square: float
    marker: float = 0.0
    dictionary: str = "DICT_4X4_50"

    # ------------------------------------------------------------------ spec
    @classmethod
    def parse(cls, spec: str) -> "Board":
        """A board from its spec string; MvcapInputError with the expected syntax otherwise."""
        import cv2

        spec = str(spec)
        parts = [p.strip() for p in spec.split(":")]
        kind = parts[0].lower()
        if kind in ("checkerboard", "chessboard", "checker"):
            kind = "checker"
        if kind not in ("checker", "charuco"):
            raise MvcapInputError(
                f"--board {spec[:60]!r}: unknown board type {parts[0][:30]!r} (expected {BOARD_SPEC_HELP})"
            )
        want = 3 if kind == "checker" else (4, 5)
        if (kind == "checker" and len(parts) != 3) or (kind == "charuco" and len(parts) not in (4, 5)):
            raise MvcapInputError(f"--board {spec[:60]!r}: expected {BOARD_SPEC_HELP} ({want} fields separated by ':')")
        m = re.fullmatch(r"(\d+)\s*[xX×]\s*(\d+)", parts[1])
        if not m:
            raise MvcapInputError(f"--board {spec[:60]!r}: size {parts[1][:30]!r} should be COLSxROWS, e.g. 4x7")
        cols, rows = int(m.group(1)), int(m.group(2))
        square = _length(parts[2], "square size", spec)
        if kind == "checker":
            if cols < 2 or rows < 2:
                raise MvcapInputError(
                    f"--board {spec[:60]!r}: a checkerboard needs at least 2x2 inner corners (count the corners where four squares meet)"
                )
            return cls("checker", cols, rows, square)
        if cols < 3 or rows < 3:
            raise MvcapInputError(f"--board {spec[:60]!r}: a ChArUco board needs at least 3x3 squares")
        marker = _length(parts[3], "marker size", spec)
        if marker >= square:
            raise MvcapInputError(
                f"--board {spec[:60]!r}: the marker ({marker * 1000:g} mm) must be smaller than the square ({square * 1000:g} mm)"
            )
        dictionary = parts[4].upper() if len(parts) == 5 else "DICT_4X4_50"
        if not dictionary.startswith("DICT_"):
            dictionary = "DICT_" + dictionary
        if not hasattr(cv2.aruco, dictionary):
            names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
            raise MvcapInputError(
                f"--board {spec[:60]!r}: unknown ArUco dictionary {dictionary[:40]!r} (expected one of {', '.join(names)})"
            )
        board = cls("charuco", cols, rows, square, marker, dictionary)
        n_markers = (cols * rows) // 2
        dict_size = board._dictionary().bytesList.shape[0]
        if n_markers > dict_size:
            raise MvcapInputError(
                f"--board {spec[:60]!r}: {n_markers} markers do not fit dictionary {dictionary} ({dict_size} markers); choose a larger one"
            )
        return board

    @property
    def spec(self) -> str:
        mm = lambda v: f"{v * 1000:g}mm"  # noqa: E731
        if self.kind == "checker":
            return f"checker:{self.cols}x{self.rows}:{mm(self.square)}"
        return f"charuco:{self.cols}x{self.rows}:{mm(self.square)}:{mm(self.marker)}:{self.dictionary}"

    @property
    def corner_grid(self) -> tuple[int, int]:
        """(columns, rows) of detectable corners."""
        return (self.cols, self.rows) if self.kind == "checker" else (self.cols - 1, self.rows - 1)

    @property
    def n_corners(self) -> int:
        c, r = self.corner_grid
        return c * r

    @property
    def min_corners(self) -> int:
        """Corners a detection needs to be used (all of them for a checkerboard)."""
        return self.n_corners if self.kind == "checker" else max(6, min(12, self.n_corners // 3))

    def object_points(self) -> np.ndarray:
        """(N, 3) float64 corner positions in the board frame, metres (z = 0), in id order."""
        import numpy as np

        c, r = self.corner_grid
        ii, jj = np.meshgrid(np.arange(c), np.arange(r))
        off = self.square  # the first detectable corner is one square in from the pattern's edge
        return np.stack([ii.ravel() * self.square + off, jj.ravel() * self.square + off, np.zeros(c * r)], -1)

    @property
    def extent(self) -> tuple[float, float]:
        """(width, height) of the printed area in metres (ChArUco: all squares; checker: one square beyond the corners)."""
        if self.kind == "charuco":
            return (self.cols * self.square, self.rows * self.square)
        return ((self.cols + 1) * self.square, (self.rows + 1) * self.square)

    # ------------------------------------------------------------------ OpenCV objects
    def _dictionary(self):
        import cv2

        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    def _charuco(self):
        import cv2

        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, self.marker, self._dictionary())

    # ------------------------------------------------------------------ detection
    def detect(self, image: np.ndarray) -> BoardDetection | None:
        """Find the board in an (H, W) or (H, W, 3) RGB uint8 image; None when not found
        (or, for ChArUco, fewer than :attr:`min_corners` corners)."""
        import cv2

        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        if self.kind == "checker":
            return self._detect_checker(gray)
        return self._detect_charuco(gray)

    def _detect_checker(self, gray: np.ndarray) -> BoardDetection | None:
        import cv2
        import numpy as np

        size = (self.cols, self.rows)
        # OpenCV's sector-based detector (its own sub-pixel estimate, ~0.1 px on sharp photos) on a
        # copy of at most 1280 px; the classic detector with cornerSubPix is the fallback.
        scale = min(1.0, 1280.0 / max(gray.shape))
        small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1 else gray
        ok, corners = cv2.findChessboardCornersSB(small, size, flags=cv2.CALIB_CB_ACCURACY)
        if not ok:
            ok, corners = cv2.findChessboardCornersSB(
                small, size, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
            )
        if ok:
            corners = (corners.reshape(-1, 2).astype(np.float64) + 0.5) / scale - 0.5
            return BoardDetection(np.arange(self.n_corners), corners)
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCorners(small, size, flags=flags)
        if not ok:
            return None
        corners = ((corners.reshape(-1, 1, 2) + 0.5) / scale - 0.5).astype(np.float32)
        spacing = float(np.median(np.linalg.norm(np.diff(corners.reshape(self.rows, self.cols, 2), axis=1), axis=-1)))
        win = int(np.clip(spacing / 6, 2, 5))
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
        corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), crit)
        return BoardDetection(np.arange(self.n_corners), corners.reshape(-1, 2).astype(np.float64))

    def _detect_charuco(self, gray: np.ndarray) -> BoardDetection | None:
        import cv2
        import numpy as np

        params = cv2.aruco.CharucoParameters()
        dparams = cv2.aruco.DetectorParameters()
        dparams.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        detector = cv2.aruco.CharucoDetector(self._charuco(), params, dparams)
        corners, ids, _, _ = detector.detectBoard(gray)
        if ids is None or len(ids) < self.min_corners:
            return None
        ids = ids.ravel().astype(np.int64)
        order = np.argsort(ids)
        return BoardDetection(ids[order], corners.reshape(-1, 2)[order].astype(np.float64))

    # ------------------------------------------------------------------ rendering
    def image(self, px_per_square: int = 40) -> tuple[np.ndarray, float]:
        """(H, W) uint8 picture of the printed area and its scale (pixels per metre).

        Board point (x, y) metres is at pixel ((x * scale) - 0.5, (y * scale) - 0.5)
        (OpenCV pixel centres). A checkerboard gets half a square of white margin around it."""
        import numpy as np

        scale = px_per_square / self.square
        if self.kind == "charuco":
            w, h = self.cols * px_per_square, self.rows * px_per_square
            return self._charuco().generateImage((w, h), marginSize=0, borderBits=1), scale
        n_c, n_r = self.cols + 1, self.rows + 1
        jj, ii = np.mgrid[0 : n_r * px_per_square, 0 : n_c * px_per_square] // px_per_square
        img = np.where((ii + jj) % 2 == 0, 0, 255).astype(np.uint8)
        return img, scale
