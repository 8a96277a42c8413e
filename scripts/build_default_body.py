#!/usr/bin/env python
"""Build mvcap's embedded default body model from the free Anny model (pip install 'mvcap[dev]').

Anny (NAVER, Apache-2.0 code, CC0 MakeHuman assets) is a phenotype-driven body
model with a 104-bone MakeHuman rig in an A-pose (bent elbows), Z-up, facing -y.
This script turns it into a SMPL-format model (same keys as SMPL's files):

1. Sample adults from Anny's own calibrated phenotype distribution
   (anny.shape_distribution.SimpleShapeDistribution, fitted to WHO height/weight
   data), morphological age uniform in [20, 60] years, gender uniform in [0, 1].
2. Re-pose every sample to a T-pose with Anny's skinning weights: upper arms,
   forearms and hands rotated (minimal rotations) onto the horizontal +-x axis.
3. Change axes to SMPL's (+y up, facing +z, left at +x) and put the mean pelvis
   joint at the origin.
4. PCA over the T-posed meshes: ``v_template`` is the mean, ``shapedirs`` the
   first components scaled by their standard deviation (beta ~ N(0, I)
   reproduces the sampled population's spread).
5. SMPL's 24 joints are placed on Anny's bones (list below); their positions are
   fitted as a linear model of beta, and a sparse vertex regressor (nearest
   vertices around each joint) is solved to reproduce it. LBS weights are Anny's
   bone weights summed onto the 24 joints. posedirs are zero (Anny has none).
6. Keypoint landmarks: Anny's COCO regressor (COCO-17 + feet), eye and mouth
   corners from Anny's face segmentation, finger knuckles from its bones, the
   head top from the mesh. Stored in the .npz as landmark_* keys.

Run:  python scripts/build_default_body.py [-o mvcap/body/assets/anny_smpl_neutral.npz]
(about 2-3 minutes on 2 cores, mostly Anny building its data cache.)
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mvcap.body.loading import DEFAULT_MODEL_FILE, landmark_arrays  # noqa: E402
from mvcap.body.regressors import LandmarkTable  # noqa: E402
from mvcap.skeletons import SMPL24, SMPL24_PARENTS  # noqa: E402
from mvcap.io.atomic import atomic_savez  # noqa: E402

# Anny (Z up, facing -y, left +x) -> SMPL (Y up, facing +z, left +x).
ANNY_TO_SMPL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# SMPL joint -> (Anny bones whose heads define its position, Anny bones skinned to it).
_SIDE = {"left": "L", "right": "R"}


def joint_map() -> dict[str, tuple[list[str], list[str]]]:
    m: dict[str, tuple[list[str], list[str]]] = {
        "pelvis": (["root"], ["root", "pelvis.L", "pelvis.R", "spine05"]),
        "spine1": (["spine04"], ["spine04", "spine03"]),
        "spine2": (["spine02"], ["spine02"]),
        "spine3": (["spine01"], ["spine01"]),
        "neck": (["neck01"], ["neck01", "neck02", "neck03"]),
        "head": (["head"], ["head", "eye.L", "eye.R"]),
    }
    for side, s in _SIDE.items():
        toes = [f"toe{i}-{k}.{s}" for i in range(1, 6) for k in (1, 2, 3) if not (i == 1 and k == 3)]
        fingers = [f"finger{i}-{k}.{s}" for i in range(2, 6) for k in (1, 2, 3)]
        m[f"{side}_hip"] = ([f"upperleg01.{s}"], [f"upperleg01.{s}", f"upperleg02.{s}"])
        m[f"{side}_knee"] = ([f"lowerleg01.{s}"], [f"lowerleg01.{s}", f"lowerleg02.{s}"])
        m[f"{side}_ankle"] = ([f"foot.{s}"], [f"foot.{s}"])
        m[f"{side}_foot"] = ([f"toe{i}-1.{s}" for i in range(1, 6)], toes)
        m[f"{side}_collar"] = ([f"clavicle.{s}"], [f"clavicle.{s}", f"shoulder01.{s}"])
        m[f"{side}_shoulder"] = ([f"upperarm01.{s}"], [f"upperarm01.{s}", f"upperarm02.{s}"])
        m[f"{side}_elbow"] = ([f"lowerarm01.{s}"], [f"lowerarm01.{s}", f"lowerarm02.{s}"])
        m[f"{side}_wrist"] = (
            [f"wrist.{s}"],
            [f"wrist.{s}"] + [f"metacarpal{i}.{s}" for i in range(1, 5)] + [f"finger1-{k}.{s}" for k in (1, 2, 3)],
        )
        m[f"{side}_hand"] = ([f"finger{i}-1.{s}" for i in range(2, 6)], fingers)
    return m


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3x3 rotation taking direction a onto direction b by the smallest angle."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    s = np.linalg.norm(v)
    if s < 1e-12:
        return np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = np.arctan2(s, c)
    return np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * (K @ K)


def t_pose(
    verts: np.ndarray, heads: np.ndarray, W: np.ndarray, labels: list[str], parents: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """Re-pose one Anny rest mesh (Anny frame) to a T-pose. Returns (vertices (V, 3), bone heads (104, 3))."""
    idx = {n: i for i, n in enumerate(labels)}
    nb = len(labels)
    R = np.zeros((nb, 3, 3))
    t = np.zeros((nb, 3))
    for b in range(nb):  # Anny lists parents before children
        p = parents[b]
        Rp, tp = (np.eye(3), np.zeros(3)) if p < 0 else (R[p], t[p])
        D = np.eye(3)
        name = labels[b]
        for part, child in (("upperarm01", "lowerarm01"), ("lowerarm01", "wrist"), ("wrist", "finger3-1")):
            for s, sign in (("L", 1.0), ("R", -1.0)):
                if name == f"{part}.{s}":
                    d = heads[idx[f"{child}.{s}"]] - heads[b]
                    D = minimal_rotation(d, Rp.T @ np.array([sign, 0.0, 0.0]))
        # x -> Rp (D (x - h) + h) + tp
        R[b] = Rp @ D
        t[b] = Rp @ (heads[b] - D @ heads[b]) + tp
    posed_heads = np.einsum("bij,bj->bi", R, heads) + t
    T = np.einsum("vb,bij->vij", W, R)
    out = np.einsum("vij,vj->vi", T, verts) + W @ t
    return out, posed_heads


def fit_regressor(samples: np.ndarray, target: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Convex weights over ``support`` vertices that best regress a point from the mesh.

    samples: (S, V, 3) meshes; target: (S, 3) the point on each. Non-negative
    least squares with the sum-to-one constraint as a heavily weighted row, so
    the point is a convex combination of nearby surface vertices (like SMPL's
    own J_regressor) and stays inside the body under any pose.
    """
    from scipy.optimize import nnls

    A = samples[:, support].transpose(0, 2, 1).reshape(-1, len(support))  # (S*3, k)
    b = target.reshape(-1)
    big = 1e3
    A = np.concatenate([A, np.full((1, len(support)), big)])
    b = np.concatenate([b, [big]])
    w, _ = nnls(A, b, maxiter=5000)
    return w / w.sum()


def joint_axis(J: np.ndarray, j: int) -> np.ndarray:
    """Unit direction of the bone leaving joint j (to its first child), else arriving at it."""
    children = [c for c, p in enumerate(SMPL24_PARENTS) if p == j]
    a = J[children[0]] - J[j] if children else J[j] - J[SMPL24_PARENTS[j]]
    return a / np.linalg.norm(a)


def slab_support(
    points: np.ndarray,
    cand: np.ndarray,
    centre: np.ndarray,
    axis: np.ndarray,
    min_count: int = 48,
    max_count: int = 160,
) -> np.ndarray:
    """Candidate vertices in a thin slab through ``centre`` across ``axis``: a ring around the limb or trunk."""
    off = points[cand] - centre
    along = np.abs(off @ axis)
    dist = np.linalg.norm(off, axis=1)
    for half in (0.01, 0.015, 0.02, 0.03, 0.05, 0.08):
        sel = cand[(along < half) & (dist < 0.25)]
        if len(sel) >= min_count:
            break
    return sel[np.argsort(np.linalg.norm(points[sel] - centre, axis=1))[:max_count]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", default=str(DEFAULT_MODEL_FILE))
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--betas", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    import anny
    from anny.face_segmentation import get_face_segmentation_mask
    from anny.paths import get_anny_root_dir
    from anny.shape_distribution import SimpleShapeDistribution

    torch.manual_seed(args.seed)
    model = anny.Anny(topology="anny-notongue")
    labels = list(model.bone_labels)
    parents = [int(p) for p in model.bone_parents]
    V = model.template_vertices.shape[0]
    nb = len(labels)
    W = np.zeros((V, nb))
    np.add.at(
        W,
        (np.repeat(np.arange(V), model.vertex_bone_weights.shape[1]), model.vertex_bone_indices.numpy().reshape(-1)),
        model.vertex_bone_weights.numpy().reshape(-1),
    )
    W /= W.sum(1, keepdims=True)

    dist = SimpleShapeDistribution(
        model,
        morphological_age_distribution=torch.distributions.Uniform(
            torch.tensor(20.0, dtype=torch.float64), torch.tensor(60.0, dtype=torch.float64)
        ),
    )
    _, phen = dist.sample(args.samples)
    X = np.zeros((args.samples, V, 3))
    Jb = np.zeros((args.samples, nb, 3))
    bs = 100
    for i in range(0, args.samples, bs):
        with torch.no_grad():
            out = model(phenotype_kwargs={k: v[i : i + bs] for k, v in phen.items()})
        rv = out["rest_vertices"].numpy()
        rh = out["rest_bone_heads"].numpy()
        for j in range(rv.shape[0]):
            X[i + j], Jb[i + j] = t_pose(rv[j], rh[j], W, labels, parents)
        print(f"posed {min(i + bs, args.samples)}/{args.samples}", file=sys.stderr)

    X = X @ ANNY_TO_SMPL.T
    Jb = Jb @ ANNY_TO_SMPL.T
    jm = joint_map()
    lab = {n: i for i, n in enumerate(labels)}
    J = np.stack([Jb[:, [lab[b] for b in jm[name][0]]].mean(1) for name in SMPL24.names], axis=1)  # (N, 24, 3)
    origin = J[:, 0].mean(0)
    X -= origin
    J -= origin
    Jb -= origin

    # PCA of the shapes.
    N = args.samples
    mean = X.mean(0)
    U, S, Vt = np.linalg.svd((X - mean).reshape(N, -1), full_matrices=False)
    n = args.betas
    std = S / np.sqrt(N - 1)
    shapedirs = (Vt[:n] * std[:n, None]).T.reshape(V, 3, n)
    explained = np.cumsum(S**2) / np.sum(S**2)
    print(f"PCA: {n} components explain {explained[n - 1] * 100:.3f}% of the shape variance", file=sys.stderr)

    # Skinning weights onto the 24 joints.
    weights = np.zeros((V, 24))
    for j, name in enumerate(SMPL24.names):
        for b in jm[name][1]:
            weights[:, j] += W[:, lab[b]]
    unassigned = set(labels) - {b for v in jm.values() for b in v[1]}
    if unassigned or not np.allclose(weights.sum(1), 1.0):
        raise SystemExit(f"bones not mapped to SMPL joints: {sorted(unassigned)}")

    fit = np.arange(0, N, max(1, N // 400))  # samples used to fit regressors
    # Joint regressor: per joint, the nearest vertices skinned to it or its parent.
    J_regressor = np.zeros((24, V))
    for j in range(24):
        near = set(np.flatnonzero(weights[:, j] > 0.05))
        if SMPL24_PARENTS[j] >= 0:
            near |= set(np.flatnonzero(weights[:, SMPL24_PARENTS[j]] > 0.05))
        cand = np.array(sorted(near))
        support = slab_support(mean, cand, J[:, j].mean(0), joint_axis(J.mean(0), j))
        J_regressor[j, support] = fit_regressor(X[fit], J[fit, j], support)
    J_err = np.linalg.norm(np.einsum("jv,svc->sjc", J_regressor, X[fit]) - J[fit], axis=-1)
    print(
        f"joint regressor: error vs Anny's bones median {np.median(J_err) * 1000:.1f} mm, max {J_err.max() * 1000:.1f} mm ({(J_regressor > 0).sum()} non-zero weights)",
        file=sys.stderr,
    )
    print(
        "  per joint max (mm): " + ", ".join(f"{nm} {e * 1000:.1f}" for nm, e in zip(SMPL24.names, J_err.max(0))),
        file=sys.stderr,
    )

    # Landmarks.
    landmarks: dict[str, tuple[dict[int, float], dict[int, float]]] = {}
    base_idx = model.base_mesh_vertex_indices.numpy()
    kp = torch.load(get_anny_root_dir() / "data" / "keypoints" / "coco.pth", weights_only=True)
    for name, wts in kp.items():
        w = wts.numpy()[base_idx].astype(np.float64)
        if abs(w.sum() - 1.0) > 1e-3:
            raise SystemExit(f"Anny COCO keypoint {name}: weights sum to {w.sum()} on this topology")
        # Anny's weights spread over hundreds of vertices; refit a sparse convex regressor
        # (<= 64 vertices of the original support) that reproduces it on the T-posed samples.
        nz = np.flatnonzero(w)
        target = X[fit][:, nz].transpose(0, 2, 1) @ w[nz]  # (S, 3)
        support = nz[np.argsort(np.linalg.norm(mean[nz] - target.mean(0), axis=1))[:64]]
        ws = fit_regressor(X[fit], target, support)
        kp_err = np.linalg.norm(np.einsum("k,skc->sc", ws, X[fit][:, support]) - target, axis=1).max()
        print(
            f"  keypoint {name}: {len(nz)} -> {(ws > 0).sum()} vertices, max error {kp_err * 1000:.1f} mm",
            file=sys.stderr,
        )
        landmarks[name] = ({int(v): float(x) for v, x in zip(support, ws) if x > 0}, {})

    faces = model.faces.numpy()
    V_mean = mean

    def boundary_extremes(label: str, side_sign: float) -> tuple[int, int]:
        """Vertices shared by a segment's faces and the skin, most medial and most lateral on that side."""
        mask = get_face_segmentation_mask(model, [label])
        inside = set(np.unique(faces[mask]).tolist())
        outside = set(np.unique(faces[~mask]).tolist())
        ring = np.array(sorted(inside & outside))
        ring = ring[side_sign * V_mean[ring, 0] >= -1e-4] if side_sign else ring
        x = V_mean[ring, 0] * (side_sign or 1.0)
        return int(ring[np.argmin(x)]), int(ring[np.argmax(x)])

    for side, s, sign in (("left", "L", 1.0), ("right", "R", -1.0)):
        inner, outer = boundary_extremes(f"eye_cavity.{s}", sign)
        landmarks[f"{side}_eye_inner"] = ({inner: 1.0}, {})
        landmarks[f"{side}_eye_outer"] = ({outer: 1.0}, {})
    m_right, m_left = boundary_extremes("mouth_cavity", 0.0)  # min x = body's right
    landmarks["mouth_left"] = ({m_left: 1.0}, {})
    landmarks["mouth_right"] = ({m_right: 1.0}, {})

    top = np.flatnonzero((V_mean[:, 1] > V_mean[:, 1].max() - 0.004) & (np.abs(V_mean[:, 0]) < 0.03))
    landmarks["head_top"] = ({int(v): 1.0 / len(top) for v in top}, {})

    def bone_landmark(bones: list[str], k: int) -> dict[int, float]:
        P = Jb[:, [lab[b] for b in bones]].mean(1)  # (N, 3)
        support = np.argsort(np.linalg.norm(V_mean - P.mean(0), axis=1))[:k]
        w = fit_regressor(X[fit], P[fit], support)
        return {int(v): float(x) for v, x in zip(support, w) if x > 0}

    for side, s in (("left", "L"), ("right", "R")):
        landmarks[f"{side}_pinky"] = (bone_landmark([f"finger5-1.{s}"], 16), {})
        landmarks[f"{side}_index"] = (bone_landmark([f"finger2-1.{s}"], 16), {})
        landmarks[f"{side}_thumb"] = (bone_landmark([f"finger1-3.{s}"], 16), {})
    landmarks["upper_neck"] = (bone_landmark(["neck03"], 64), {})
    table = LandmarkTable.from_dict(landmarks, 24)

    kintree = np.stack(
        [np.array([4294967295] + list(SMPL24_PARENTS[1:]), dtype=np.int64), np.arange(24, dtype=np.int64)]
    )
    stature = lambda b1: float(np.ptp((mean + b1 * shapedirs[..., 0])[:, 1]))  # noqa: E731
    info = {
        "source": f"anny {anny.__version__} (PyPI), topology 'anny-notongue', rig 'anny'",
        "licence": "Anny code Apache-2.0 (NAVER); MakeHuman assets CC0 1.0",
        "built": datetime.date.today().isoformat(),
        "samples": N,
        "seed": args.seed,
        "phenotypes": "SimpleShapeDistribution, morphological age U(20, 60) years, gender U(0, 1)",
        "betas": n,
        "explained_variance": [round(float(e), 6) for e in explained[:n]],
        "vertices": int(V),
        "faces": int(len(faces)),
        "stature_m": {"beta1=-2": stature(-2), "beta1=0": stature(0), "beta1=+2": stature(2)},
        "posedirs": "zero (Anny has no pose blend shapes)",
    }
    print(json.dumps(info, indent=1), file=sys.stderr)
    arrays = dict(
        v_template=mean.astype(np.float32),
        shapedirs=shapedirs.astype(np.float32),
        posedirs=np.zeros((V, 3, 207), np.float32),
        J_regressor=J_regressor.astype(np.float32),
        weights=weights.astype(np.float32),
        kintree_table=kintree,
        f=faces.astype(np.int32),
        gender=np.asarray("neutral"),
        model_name=np.asarray("mvcap default (Anny)"),
        provenance=np.asarray(json.dumps(info)),
        **landmark_arrays(table),
    )
    atomic_savez(args.output, compressed=True, **arrays)
    print(f"wrote {args.output} ({Path(args.output).stat().st_size / 1e6:.2f} MB)", file=sys.stderr)


if __name__ == "__main__":
    main()
