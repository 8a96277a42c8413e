"""Inputs of the "rgb" mode: person crops from images and the loader of Human3.6M-style multi-view datasets.

In "rgb" mode e2D (ResNet-50) reads square RGB crops around the person, one
per view; the crop's camera is the image camera with K updated for the crop
and resize (:meth:`CameraBatch.cropped`), so back-projection stays exact,
distortion included. mvcap ships no rgb weights: users train them on real
multi-view data with ``mvcap train CONFIG estimator.mode=rgb train.dataset=DIR``.

Dataset layout (:class:`MultiViewDataset`), one folder per sequence::

    DIR/
      SEQUENCE/
        rig.yaml            the cameras (any calibration file mvcap reads, named rig.*)
        smpl.npz            SMPL labels: poses (T, 72) axis-angle (global orientation first,
                            world frame), trans (T, 3) metres, betas (n,) or (T, n)
                            (the keys of mvcap's own smpl.npz, so a fitted run can serve)
        images/CAMERA/000000.jpg ... one image per frame (.jpg or .png), CAMERA as named in the rig

This is how Human3.6M is usually prepared for SMPL work (frames extracted per
camera, the official calibration, SMPL fits of each frame, e.g. NeuralAnnot's):
convert those to this layout once. The 3D joints and keypoints are the body
model's, posed with the labels; the 2D keypoints (crop boxes, the reprojection
loss) are their projections.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mvcap.skeletons import get_keypoint_set
from mvcap.errors import MvcapInputError
from mvcap.calib.camera_batch import CameraBatch, crop_affine
from mvcap.estimator.canonical import estimate_canonical_frame
from mvcap.estimator.heatmaps import person_boxes
from mvcap.estimator.batch import SyntheticBatch
from mvcap.rotations import axis_angle_to_matrix

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


def crop_images(images: list[list[np.ndarray]], boxes: torch.Tensor, size: int) -> torch.Tensor:
    """Square person crops, resized: images[b][v] (H, W, 3) uint8 RGB, boxes (B, V, 4)
    (u0, v0, u1, v1) edges in image pixels -> (B, V, 3, size, size) float32 in [0, 1]
    (outside the image: black). The map is :func:`crop_affine`'s, as the crop cameras'."""
    import cv2

    B, V = boxes.shape[:2]
    A = crop_affine(boxes.double(), (size, size)).numpy()
    out = np.zeros((B, V, size, size, 3), np.uint8)
    for b in range(B):
        for v in range(V):
            out[b, v] = cv2.warpAffine(
                images[b][v], A[b, v, :2], (size, size), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0)
            )
    return torch.from_numpy(out).permute(0, 1, 4, 2, 3).float() / 255.0


def _load_labels(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: np.asarray(z[k], np.float64) for k in ("poses", "trans", "betas") if k in z}
    except (OSError, ValueError) as e:
        raise MvcapInputError(f"{path}: cannot read the SMPL labels ({e})") from None
    for key in ("poses", "trans", "betas"):
        if key not in data:
            raise MvcapInputError(
                f"{path}: no '{key}' array (expected poses (T, 72), trans (T, 3), betas (n,) or (T, n))"
            )
    T = data["poses"].shape[0]
    if data["poses"].shape != (T, 72):
        raise MvcapInputError(f"{path}: 'poses' has shape {data['poses'].shape} (expected (T, 72) axis-angle)")
    if data["trans"].shape != (T, 3):
        raise MvcapInputError(f"{path}: 'trans' has shape {data['trans'].shape} (expected ({T}, 3) metres)")
    betas = data["betas"]
    if betas.ndim == 1:
        betas = np.broadcast_to(betas, (T, betas.size))
    if betas.ndim != 2 or betas.shape[0] != T:
        raise MvcapInputError(f"{path}: 'betas' has shape {data['betas'].shape} (expected (n,) or ({T}, n))")
    data["betas"] = betas
    return data


class MultiViewDataset:
    """A Human3.6M-style multi-view dataset (layout in the module docstring) as training batches.

    root: the dataset folder (one sub-folder per sequence).
    body: the mvcap BodyModel that poses the labels.
    keypoint_set: the keypoint set of the 2D/3D keypoints in the batches.
    num_betas: betas kept (missing ones are zero).
    size: crop side in pixels (the estimator's ``rgb_size``); scale: crop side / 2D box side.
    centre_noise_m: std of the Gaussian error added to the true pelvis as the cuboid
        centre (the pipeline triangulates it).
    """

    def __init__(
        self,
        root: str | Path,
        body: torch.nn.Module,
        keypoint_set: str = "blazepose33",
        num_betas: int = 10,
        size: int = 224,
        scale: float = 1.25,
        centre_noise_m: float = 0.03,
        seed: int = 0,
    ):
        from mvcap.calib.io import load_rig

        self.root = Path(root)
        if not self.root.is_dir():
            raise MvcapInputError(
                f"{self.root}: no such dataset folder (expected SEQUENCE/rig.yaml, smpl.npz, images/CAMERA/)"
            )
        self.body, self.kset, self.num_betas = body, get_keypoint_set(keypoint_set), int(num_betas)
        self.size, self.scale, self.centre_noise_m = int(size), float(scale), float(centre_noise_m)
        self.rng = np.random.default_rng(seed)
        self._order: list[int] = []
        self.sequences = []
        self.index: list[tuple[int, int]] = []
        for seq in sorted(p for p in self.root.iterdir() if p.is_dir()):
            rigs = sorted(seq.glob("rig.*"))
            if not rigs:
                raise MvcapInputError(f"{seq}: no rig.* calibration file (expected e.g. {seq / 'rig.yaml'})")
            rig = load_rig(rigs[0])
            labels = _load_labels(seq / "smpl.npz")
            frames = []
            for cam in rig:
                folder = seq / "images" / cam.name
                files = (
                    {p.stem: p for p in folder.glob("*") if p.suffix.lower() in IMAGE_SUFFIXES}
                    if folder.is_dir()
                    else {}
                )
                if not files:
                    raise MvcapInputError(
                        f"{folder}: no images for camera '{cam.name}' (expected 000000.jpg, 000001.jpg, ...)"
                    )
                frames.append(files)
            T = labels["poses"].shape[0]
            for f in range(T):
                for cam, files in zip(rig, frames):
                    if f"{f:06d}" not in files:
                        raise MvcapInputError(
                            f"{seq / 'images' / cam.name}: frame {f:06d} is missing ({T} frames are labelled in smpl.npz)"
                        )
            frame = estimate_canonical_frame(list(rig))
            self.sequences.append(
                {
                    "path": seq,
                    "rig": rig,
                    "labels": labels,
                    "frames": frames,
                    "w2c": frame.world_to_canonical,
                    "up": frame.up_axis,
                }
            )
            self.index += [(len(self.sequences) - 1, f) for f in range(T)]
        if not self.index:
            raise MvcapInputError(f"{self.root}: no sequences (expected SEQUENCE/rig.yaml, smpl.npz, images/CAMERA/)")
        if len({len(s["rig"]) for s in self.sequences}) != 1:
            raise MvcapInputError(
                f"{self.root}: the sequences have different numbers of cameras (a batch needs the same V)"
            )

    def __len__(self) -> int:
        return len(self.index)

    def sample(self, batch_size: int) -> SyntheticBatch:
        """The next ``batch_size`` samples of a shuffled pass over the dataset (a new shuffle each epoch)."""
        picked: list[int] = []
        while len(picked) < batch_size:
            if not self._order:
                self._order = list(self.rng.permutation(len(self.index)))
            picked.append(int(self._order.pop()))
        return self.batch(picked)

    def batch(self, indices) -> SyntheticBatch:
        """The samples ``indices`` (into the flat (sequence, frame) index) with their crops."""
        import cv2

        items = [self.index[int(i)] for i in indices]
        B, n = len(items), self.num_betas
        poses = np.stack([self.sequences[s]["labels"]["poses"][f] for s, f in items])
        trans = np.stack([self.sequences[s]["labels"]["trans"][f] for s, f in items])
        betas = np.zeros((B, n))
        for i, (s, f) in enumerate(items):
            b = self.sequences[s]["labels"]["betas"][f][:n]
            betas[i, : b.size] = b
        dt = torch.float32
        rot = axis_angle_to_matrix(torch.tensor(poses.reshape(B, 24, 3), dtype=dt))
        betas_t, trans_t = torch.tensor(betas, dtype=dt), torch.tensor(trans, dtype=dt)
        with torch.no_grad():
            posed = self.body(rot[:, 0], rot[:, 1:], betas_t, trans_t, keypoint_set=self.kset)
        cams = CameraBatch.stack(
            [CameraBatch.from_cameras(list(self.sequences[s]["rig"]), 1, dtype=dt) for s, _ in items]
        )
        uv, infront = cams.project(posed.keypoints)
        conf = infront.to(dt)
        kp2 = torch.cat([torch.where(infront[..., None], uv, torch.nan), conf[..., None]], -1)
        size = torch.tensor([[c.size for c in self.sequences[s]["rig"]] for s, _ in items], dtype=dt)
        images = []
        for s, f in items:
            views = []
            for cam, files in zip(self.sequences[s]["rig"], self.sequences[s]["frames"]):
                img = cv2.imread(str(files[f"{f:06d}"]), cv2.IMREAD_COLOR)
                if img is None:
                    raise MvcapInputError(
                        f"{files[f'{f:06d}']}: cannot read the image (camera '{cam.name}', frame {f})"
                    )
                if (img.shape[1], img.shape[0]) != tuple(cam.size):
                    raise MvcapInputError(
                        f"{files[f'{f:06d}']}: image is {img.shape[1]}x{img.shape[0]}, camera '{cam.name}' is calibrated for "
                        f"{cam.size[0]}x{cam.size[1]}"
                    )
                views.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
            images.append(views)
        boxes, present = person_boxes(kp2, size, self.scale)
        crops = crop_images(images, boxes, self.size)
        rest = self.body.rest_joints(betas_t)[:, 0]
        centre = posed.joints[:, 0] + torch.tensor(self.rng.normal(0, self.centre_noise_m, (B, 3)), dtype=dt)
        return SyntheticBatch(
            keypoints2d=kp2,
            cameras=cams,
            image_size=size,
            view_valid=present,
            center=centre,
            world_to_canonical=torch.tensor(np.stack([self.sequences[s]["w2c"] for s, _ in items]), dtype=dt),
            up_axis=[self.sequences[s]["up"] for s, _ in items],
            global_orient=rot[:, 0],
            body_pose=rot[:, 1:],
            betas=betas_t,
            transl=posed.joints[:, 0] - rest,
            joints3d=posed.joints,
            keypoints3d=posed.keypoints,
            motion=[self.sequences[s]["path"].name for s, _ in items],
            scene_to_world=torch.eye(3).expand(B, 3, 3),
            images=crops,
            image_cameras=cams.cropped(boxes, (self.size, self.size)),
        )
