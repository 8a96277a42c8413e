"""The estimator's rgb mode: crops, the Human3.6M-style loader, and training on a tiny rendered set."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from mvcap.calib.io import save_rig
from mvcap.synth.rigs import ring_rig
from mvcap.errors import MvcapInputError
from mvcap.calib.camera_batch import CameraBatch
from mvcap.estimator.rgb import MultiViewDataset, crop_images

Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def write_dataset(root, body, frames=4, views=2, size=(160, 120), seed=0):
    """One sequence of a body turning in place, rendered by mvcap.render into ``views`` ring cameras."""
    import cv2

    from mvcap.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np
    from mvcap.render.overlay import ColoredMesh, render_mesh
    from mvcap.geometry.mesh import vertex_normals

    rng = np.random.default_rng(seed)
    rig = ring_rig(views, radius=3.0, height=1.2, size=size, f=0.9 * size[0])
    seq = root / "seq01"
    seq.mkdir(parents=True)
    save_rig(rig, seq / "rig.yaml")
    betas = rng.normal(0, 0.5, 10)
    poses = np.zeros((frames, 72))
    go = [Y_UP_TO_Z_UP @ axis_angle_to_matrix_np(np.array([0.0, 2 * np.pi * f / frames, 0.0])) for f in range(frames)]
    poses[:, :3] = matrix_to_axis_angle_np(np.stack(go))
    poses[:, 3:] = rng.normal(0, 0.15, (frames, 69))
    pelvis0 = body.rest_joints(torch.tensor(betas[None], dtype=torch.float32))[0, 0].double().numpy()
    trans = np.array([0.0, 0.0, 0.95]) - pelvis0 + rng.normal(0, 0.05, (frames, 3))
    np.savez(seq / "smpl.npz", poses=poses, trans=trans, betas=betas)
    t = lambda a: torch.tensor(a, dtype=torch.float32)  # noqa: E731
    verts = body(t(poses[:, :3]), t(poses[:, 3:]), t(np.tile(betas, (frames, 1))), t(trans)).vertices.double().numpy()
    faces = body.faces.numpy()
    for cam in rig:
        (seq / "images" / cam.name).mkdir(parents=True)
        for f in range(frames):
            mesh = ColoredMesh(verts[f], faces, vertex_normals(verts[f], faces), np.full(verts[f].shape, 0.8))
            img = render_mesh(np.full((size[1], size[0], 3), 90, np.uint8), cam, mesh, alpha=1.0)
            cv2.imwrite(str(seq / "images" / cam.name / f"{f:06d}.png"), img[:, :, ::-1])
    return rig, seq


def test_crops_follow_their_cameras():
    """A bright pixel at a projected point lands where the crop camera projects the point."""
    rig = ring_rig(2, size=(320, 240), f=300.0)
    cams = CameraBatch.from_cameras(list(rig), 1, dtype=torch.float64)
    point = torch.tensor([[[0.1, -0.2, 1.1]]], dtype=torch.float64)
    uv, _ = cams.project(point)
    images = []
    for v in range(2):
        img = np.zeros((240, 320, 3), np.uint8)
        u, w = (int(round(x)) for x in uv[0, v, 0].tolist())
        img[w - 1 : w + 2, u - 1 : u + 2] = 255
        images.append(img)
    boxes = torch.tensor(
        [
            [
                [uv[0, v, 0, 0] - 40.3, uv[0, v, 0, 1] - 25.0, uv[0, v, 0, 0] + 19.7, uv[0, v, 0, 1] + 35.0]
                for v in range(2)
            ]
        ]
    )
    crops = crop_images([images], boxes, 48)
    crop_uv, _ = cams.cropped(boxes, (48, 48)).project(point)
    for v in range(2):
        heat = crops[0, v, 0].numpy()
        peak = np.array(np.unravel_index(heat.argmax(), heat.shape))[::-1]
        assert np.abs(peak - crop_uv[0, v, 0].numpy()).max() <= 1.0


def test_dataset_batches_match_the_labels(tmp_path, body_model):
    rig, seq = write_dataset(tmp_path, body_model, frames=3)
    ds = MultiViewDataset(tmp_path, body_model, "blazepose33", size=64, centre_noise_m=0.0)
    assert len(ds) == 3
    b = ds.batch([0, 2])
    assert b.images.shape == (2, 2, 3, 64, 64) and b.view_valid.all()
    labels = np.load(seq / "smpl.npz")
    pelvis0 = body_model.rest_joints(torch.tensor(labels["betas"][None], dtype=torch.float32))[0, 0].numpy()
    np.testing.assert_allclose(b.joints3d[1, 0].numpy(), labels["trans"][2] + pelvis0, atol=1e-5)
    assert b.up_axis == ["+z", "+z"]
    # the person is in the crops: the rendered body is brighter than the 90-grey background at the crop centre
    assert float(b.images[:, :, :, 28:36, 28:36].mean()) > 90 / 255 + 0.05


def test_dataset_errors_name_the_file(tmp_path, body_model):
    _, seq = write_dataset(tmp_path, body_model, frames=2)
    missing = seq / "images" / "cam02" / "000001.png"
    missing.unlink()
    with pytest.raises(MvcapInputError, match=r"cam02.*frame 000001 is missing"):
        MultiViewDataset(tmp_path, body_model)
    with pytest.raises(MvcapInputError, match="no such dataset folder"):
        MultiViewDataset(tmp_path / "nope", body_model)


@pytest.mark.slow
def test_rgb_mode_trains_on_a_tiny_rendered_set(tmp_path, body_model):
    """`mvcap train` in rgb mode (ResNet-50 e2D) on a rendered Human3.6M-style folder: the loss falls."""
    from mvcap.cli.main import entry

    write_dataset(tmp_path / "data", body_model, frames=4)
    out = tmp_path / "run"
    args = [
        "train",
        "-",
        "estimator.mode=rgb",
        "estimator.rgb_size=64",
        "estimator.regressor_hidden=256",
        f"train.dataset={tmp_path / 'data'}",
        "train.batch_size=4",
        "train.lr=1e-3",
        "train.log_every=1",
        "train.checkpoint_every=24",
        "train.val_size=4",
        "--steps",
        "24",
        "--threads",
        "2",
        "-o",
        str(out),
    ]
    with pytest.raises(SystemExit) as e:
        entry(args)
    assert e.value.code == 0
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    totals = [r["total"] for r in records]
    assert len(totals) == 24
    assert np.mean(totals[-6:]) < 0.5 * np.mean(totals[:6]), totals
    from mvcap.estimator.weights import load_estimator

    net, config = load_estimator(out / "last.pt", mode="rgb")
    assert config.mode == "rgb" and config.rgb_size == 64
