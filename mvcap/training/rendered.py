"""The "rendered set" of the estimator's rgb mode: each synthetic sample's true body drawn into person crops.

Training-time only (it needs :mod:`mvcap.render`, which the estimator itself never imports).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from mvcap.calib.camera import Camera
from mvcap.estimator.heatmaps import person_boxes
from mvcap.estimator.batch import SyntheticBatch
from mvcap.render.overlay import ColoredMesh, render_mesh
from mvcap.geometry.mesh import vertex_normals


def render_crops(
    body: torch.nn.Module, batch: SyntheticBatch, size: int, rng: np.random.Generator, scale: float = 1.25
) -> SyntheticBatch:
    """Render each sample's true body into a person crop per view: the "rendered set" of the rgb mode.

    body: the mvcap BodyModel that posed the batch. The mesh is z-buffered and
    headlight-shaded in a random clothing colour over a random flat background,
    distortion included (mvcap.render). Views where the person was not detected
    stay black. Returns the batch with ``images`` (B, V, 3, size, size) and
    ``image_cameras`` (the crops' cameras) set.
    """
    boxes, present = person_boxes(batch.keypoints2d, batch.image_size, scale)
    crop_cams = batch.cameras.cropped(boxes, (size, size))
    with torch.no_grad():
        verts = body(batch.global_orient, batch.body_pose, batch.betas, batch.transl).vertices.double().numpy()
    faces = body.faces.cpu().numpy()
    B, V = boxes.shape[:2]
    out = np.zeros((B, V, size, size, 3), np.uint8)
    K, R, t, dist = (x.double().numpy() for x in (crop_cams.K, crop_cams.R, crop_cams.t, crop_cams.dist))
    for b in range(B):
        normals = vertex_normals(verts[b], faces)
        colour = np.broadcast_to(rng.uniform(0.2, 1.0, 3), verts[b].shape)
        for v in range(V):
            if not (present[b, v] and batch.view_valid[b, v]):
                continue
            background = np.broadcast_to(rng.integers(0, 256, 3).astype(np.uint8), (size, size, 3)).copy()
            fisheye = batch.cameras.fisheye[v]
            cam = Camera(
                f"v{v}",
                (size, size),
                K[b, v],
                dist[b, v][:4] if fisheye else dist[b, v],
                R[b, v],
                t[b, v],
                fisheye=fisheye,
            )
            out[b, v] = render_mesh(background, cam, ColoredMesh(verts[b], faces, normals, colour), alpha=1.0)
    images = torch.from_numpy(out).permute(0, 1, 4, 2, 3).float() / 255.0
    return replace(batch, images=images, image_cameras=crop_cams)
