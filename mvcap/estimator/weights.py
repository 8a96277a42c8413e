"""Estimator weights files: what they record, saving and loading them.

A weights file is a ``torch.save`` dictionary with a header
(:func:`weights_header`): ``format`` ("mvcap-estimator"), ``format_version``,
``mode``, ``keypoint_set`` and ``estimator`` (the
:class:`~mvcap.estimator.config.EstimatorConfig` as plain types), and
``model``, the network's state dict (the rest pelvis of the body model it was
trained with included). Training checkpoints (``last.pt``, ``step_*.pt``) are
weights files with the optimiser and random states added; :func:`export_weights`
strips those for shipping.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from mvcap.errors import MvcapInputError
from mvcap.estimator.config import EstimatorConfig
from mvcap.io.atomic import atomic_path

FORMAT = "mvcap-estimator"
FORMAT_VERSION = 1
# weights shipped with mvcap (recipe: configs/heatmaps_multi_cpu.yaml, stage 2 of heatmaps_cpu.yaml), reached as "default"
DEFAULT_WEIGHTS = Path(__file__).parent / "data" / "heatmaps_multi.pt"


def resolve_weights(path: str | Path) -> Path:
    """ "default" -> the shipped weights file; anything else is a path, returned as given."""
    if str(path) == "default":
        if not DEFAULT_WEIGHTS.is_file():
            raise MvcapInputError(
                "estimator weights 'default': this mvcap ships no trained weights (train some with mvcap train)"
            )
        return DEFAULT_WEIGHTS
    return Path(path)


def weights_header(config: EstimatorConfig) -> dict[str, Any]:
    """The keys every weights file and checkpoint carries besides ``model``."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mode": config.mode,
        "keypoint_set": config.keypoint_set,
        "estimator": config.to_dict(),
    }


def save_estimator(path: str | Path, network: torch.nn.Module, config: EstimatorConfig, **extra: Any) -> Path:
    """Write ``network``'s weights with the header (atomically); ``extra`` keys (e.g. ``step``) are stored too."""
    path = Path(path)
    state = {k: v.detach().cpu() for k, v in network.state_dict().items()}
    with atomic_path(path) as tmp:
        torch.save({**extra, **weights_header(config), "model": state}, tmp)
    return path


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise MvcapInputError(f"{path}: no such estimator weights file")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - truncated, corrupted or foreign files all end here
        raise MvcapInputError(
            f"{path}: cannot read estimator weights ({type(e).__name__}); the file is damaged or not an mvcap estimator file"
        ) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise MvcapInputError(f"{path}: not an mvcap estimator weights file (no '{FORMAT}' header)")
    version = data.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION or version < 1:
        raise MvcapInputError(
            f"{path}: estimator weights format version {version!r}; this mvcap reads versions 1 to {FORMAT_VERSION} (upgrade mvcap)"
        )
    for key in ("mode", "keypoint_set", "estimator", "model"):
        if key not in data:
            raise MvcapInputError(
                f"{path}: estimator weights file lacks '{key}' (damaged or written by something else)"
            )
    return data


def load_estimator(
    path: str | Path, keypoint_set: str | None = None, mode: str | None = None, device: str | torch.device = "cpu"
):
    """Load a weights file or training checkpoint ("default": the shipped weights) -> (network in eval mode, EstimatorConfig).

    keypoint_set, mode: when given, the weights must have been trained for them
    (else MvcapInputError naming both). A missing, damaged or foreign file, or
    one whose config does not build the network it holds, is an MvcapInputError.
    """
    from mvcap.estimator.network import VolumetricEstimator

    path = resolve_weights(path)
    data = _read(path)
    estimator = dict(data["estimator"])
    estimator = {k: tuple(v) if isinstance(v, list) else v for k, v in estimator.items()}
    config = EstimatorConfig.from_dict(estimator, f"{path}, section 'estimator'")
    if data["mode"] != config.mode or data["keypoint_set"] != config.keypoint_set:
        raise MvcapInputError(
            f"{path}: the header's mode/keypoint set disagree with its estimator config (damaged file)"
        )
    if mode is not None and config.mode != mode:
        raise MvcapInputError(f"{path}: these estimator weights are for mode '{config.mode}', not '{mode}'")
    if keypoint_set is not None:
        check_keypoint_set(path, config, keypoint_set)
    net = VolumetricEstimator(config)
    state = dict(data["model"])
    if not any(k.startswith(_SIGMA) for k in state):  # weights from before the confidence head: a constant one
        state.update(
            {
                f"{_SIGMA}weight": torch.zeros_like(net.regressor.sigma.weight),
                f"{_SIGMA}bias": torch.zeros_like(net.regressor.sigma.bias),
            }
        )
    try:
        net.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise MvcapInputError(f"{path}: the weights do not fit the network their config describes ({first})") from None
    return net.to(device).eval(), config


def check_keypoint_set(path: str | Path, config: EstimatorConfig, keypoint_set: str) -> None:
    """Refuse weights (file ``path``, its ``config``) that were not trained to read ``keypoint_set``'s 2D
    (MvcapInputError naming both)."""
    if not config.reads(keypoint_set):
        raise MvcapInputError(
            f"{path}: these estimator weights were trained on keypoint set(s) {', '.join(config.accepted)}, but the "
            f"detections are '{keypoint_set}' (use weights trained for '{keypoint_set}' or detect with '{config.accepted[0]}')"
        )


_SIGMA = "regressor.sigma."
_STEM = "e2d.stem.0.weight"


def canonical_state(
    state: dict[str, torch.Tensor], source: EstimatorConfig, target: EstimatorConfig
) -> dict[str, torch.Tensor]:
    """The state dict of weights for one keypoint set (``source``) made to fit canonical weights (``target``,
    the same network otherwise): the first convolution's filter of each keypoint goes to the canonical joint of
    its name (:func:`mvcap.skeletons.canonical_index`); the canonical joints the set lacks start at zero, and
    the source planes' offsets are left to the target network (zero at its start), so it starts out reading
    that set exactly as before."""
    from mvcap.skeletons import CANONICAL25, canonical_index, get_keypoint_set

    out = {k: v for k, v in state.items() if not k.startswith(_SIGMA)}
    old = state[_STEM]  # (C_out, K, 3, 3)
    new = torch.zeros(old.shape[0], target.input_channels - target.plane_channels, *old.shape[2:], dtype=old.dtype)
    index = canonical_index(get_keypoint_set(source.keypoint_set))
    for i in range(len(CANONICAL25)):
        if index[i] >= 0:
            new[:, i] = old[:, index[i]]
    out[_STEM] = new
    return out


def export_weights(checkpoint: str | Path, out: str | Path) -> Path:
    """A training checkpoint -> a weights file without optimiser or random states (for shipping)."""
    data = _read(Path(checkpoint))
    keep = {k: data[k] for k in ("format", "format_version", "mode", "keypoint_set", "estimator", "model")}
    if "step" in data:
        keep["step"] = int(data["step"])
    out = Path(out)
    with atomic_path(out) as tmp:
        torch.save(keep, tmp)
    return out
