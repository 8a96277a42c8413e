"""The estimator's one configuration object.

:class:`EstimatorConfig` is frozen; :class:`~mvcap.estimator.network.VolumetricEstimator` is built from it, and
hands its parts (the encoders, the regressor) plain arguments. Building one from a mapping names a misspelt
option (an error, not a silent default).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from mvcap.errors import MvcapInputError
from mvcap.skeletons import CANONICAL25, get_keypoint_set

MODES = ("heatmaps", "rgb")
AGGREGATIONS = ("softmax", "mean", "confidence")


@dataclass(frozen=True)
class EstimatorConfig:
    """Architecture settings of the volumetric estimator.

    mode: "heatmaps" (the default: e2D reads keypoint heatmaps rendered from the
        detector's 2D keypoints) or "rgb" (ResNet-50 on RGB person crops).
    keypoint_set: name of the 2D keypoint set the heatmaps are rendered from
        (see :mod:`mvcap.skeletons`); fixes the heatmap channel count. "canonical25"
        (:data:`mvcap.skeletons.CANONICAL25`): every set in ``sources`` is read through the
        canonical joints, and the heatmaps carry one constant plane per canonical joint
        (1 where the source has it) and one per source (1 for the source at hand).
    sources: the detectors' keypoint sets the weights read, with keypoint_set "canonical25"
        (empty otherwise: the weights read ``keypoint_set`` alone).
    heatmap_size: side of the square heatmap crop, pixels.
    heatmap_sigma_px: Gaussian sigma in heatmap pixels.
    crop_scale: the square crop side is this times the larger side of the 2D
        keypoints' bounding box.
    min_crop_px: smallest crop side in image pixels.
    min_confidence: keypoints below this confidence do not shape the crop.
    rgb_size: side of the square RGB crop for mode "rgb", pixels.
    encoder2d_widths: channel widths of the heatmap encoder's stages (the first
        is the stem; each later stage halves the resolution).
    feature_channels: K, the channels of g's 1x1 output that are back-projected.
    volume_size: L = D, voxels per cuboid side (a power of two >= 4).
    cuboid_side_m: cuboid side in metres.
    align_yaw: rotate the cuboid about "up" to the body's heading (from the
        triangulated hips) instead of keeping it aligned with the canonical axes.
    aggregation: "softmax" (the paper), "mean" or "confidence" (weights = per-view
        detection confidence).
    encoder3d_widths: channel widths of the residual 3D stages; the volume is
        max-pooled by 2 after each stage until it is 2x2x2.
    regressor_hidden: width of the regressor's two fully connected layers.
    regressor_iterations: HMR-style refinement steps (3 in the reference code).
    regressor_dropout: dropout between the regressor's layers (training only).
    num_betas: shape coefficients regressed.
    up_axis_tolerance_deg: an estimated "up" within this angle of a world axis is
        named after it (and snapped to it when ``snap_up`` is set).
    snap_up: use the exact world axis as "up" when one is within tolerance.
    """

    mode: str = "heatmaps"
    keypoint_set: str = "blazepose33"
    sources: tuple[str, ...] = ()
    heatmap_size: int = 64
    heatmap_sigma_px: float = 2.0
    crop_scale: float = 1.25
    min_crop_px: float = 32.0
    min_confidence: float = 0.1
    rgb_size: int = 224
    encoder2d_widths: tuple[int, ...] = (16, 32)
    feature_channels: int = 16
    volume_size: int = 16
    cuboid_side_m: float = 2.5
    align_yaw: bool = False
    aggregation: str = "softmax"
    encoder3d_widths: tuple[int, ...] = (16, 32, 64, 128)
    regressor_hidden: int = 1024
    regressor_iterations: int = 3
    regressor_dropout: float = 0.1
    num_betas: int = 10
    up_axis_tolerance_deg: float = 10.0
    snap_up: bool = True

    def __post_init__(self) -> None:
        for name in ("encoder2d_widths", "encoder3d_widths"):
            value = getattr(self, name)
            object.__setattr__(self, name, tuple(int(v) for v in value))
        object.__setattr__(self, "sources", tuple(str(v) for v in self.sources))
        if (self.keypoint_set == CANONICAL25.name) != bool(self.sources):
            raise MvcapInputError(
                f"estimator config: keypoint_set '{self.keypoint_set}' with sources {list(self.sources)} (the sources are "
                f"given exactly when the keypoint set is '{CANONICAL25.name}')"
            )
        for name in self.sources:
            if name != get_keypoint_set(name).name or name == CANONICAL25.name:
                raise MvcapInputError(
                    f"estimator config: source '{name}' (expected keypoint set names such as body25, coco17)"
                )
        if self.mode not in MODES:
            raise MvcapInputError(f"estimator config: mode '{self.mode}' (expected one of {', '.join(MODES)})")
        if self.aggregation not in AGGREGATIONS:
            raise MvcapInputError(
                f"estimator config: aggregation '{self.aggregation}' (expected one of {', '.join(AGGREGATIONS)})"
            )
        d = self.volume_size
        if d < 4 or d & (d - 1):
            raise MvcapInputError(f"estimator config: volume_size {d} (expected a power of two >= 4)")
        pools = d.bit_length() - 2  # 16 -> 3 poolings to reach 2
        if len(self.encoder3d_widths) < pools:
            raise MvcapInputError(
                f"estimator config: encoder3d_widths has {len(self.encoder3d_widths)} stages; volume_size {d} needs "
                f"at least {pools} to pool down to 2x2x2"
            )
        if not self.encoder2d_widths:
            raise MvcapInputError("estimator config: encoder2d_widths is empty (expected at least one width)")
        for name in (
            "heatmap_size",
            "rgb_size",
            "feature_channels",
            "regressor_hidden",
            "regressor_iterations",
            "num_betas",
        ):
            if int(getattr(self, name)) < 1:
                raise MvcapInputError(f"estimator config: {name} = {getattr(self, name)} (expected >= 1)")
        if self.cuboid_side_m <= 0:
            raise MvcapInputError(f"estimator config: cuboid_side_m = {self.cuboid_side_m} (expected > 0 metres)")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "estimator config") -> "EstimatorConfig":
        """Build from a mapping (e.g. parsed YAML); an unknown key is an error that names it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise MvcapInputError(
                f"{source}: unknown key(s) {', '.join(unknown)} (expected some of: {', '.join(sorted(known))})"
            )
        return cls(**{k: data[k] for k in data})

    @property
    def canonical(self) -> bool:
        """The weights read several keypoint sets through the canonical joints."""
        return bool(self.sources)

    def reads(self, keypoint_set: str) -> bool:
        """Whether these weights take 2D keypoints of ``keypoint_set``."""
        return keypoint_set in self.sources if self.canonical else keypoint_set == self.keypoint_set

    @property
    def accepted(self) -> tuple[str, ...]:
        """The keypoint sets these weights take."""
        return self.sources if self.canonical else (self.keypoint_set,)

    @property
    def input_channels(self) -> int:
        """Channels of the heatmap input: one per keypoint, plus the mask and source planes of canonical weights."""
        if self.canonical:
            return 2 * len(CANONICAL25) + len(self.sources)
        return len(get_keypoint_set(self.keypoint_set))

    @property
    def plane_channels(self) -> int:
        """The constant planes among :attr:`input_channels` (the canonical joints' mask and the sources)."""
        return len(CANONICAL25) + len(self.sources) if self.canonical else 0

    def to_dict(self) -> dict[str, Any]:
        """Plain types (tuples as lists), for saving with outputs and checkpoints."""
        out = asdict(self)
        for k, v in out.items():
            if isinstance(v, tuple):
                out[k] = list(v)
        return out
