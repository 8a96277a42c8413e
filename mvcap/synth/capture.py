"""``mvcap synth``: a synthetic multi-camera capture with known ground truth.

A body from the body model (random adult shape) performs everyday motions in a
room (checkered floor, striped walls) seen by a ring of calibrated, distorted
cameras that started recording at different times. The body is "clothed" by
colouring its vertices by body part (skin, shirt, trousers, shoes) with a
procedural texture, shaded by a light at each camera. Written: one mp4 per
camera, rig.yaml (with the time offsets) and gt_smpl.npz, the ground truth in
smpl.npz form (joints, BlazePose-33 model keypoints, the true poses).

World: metres, +z up, floor at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from mvcap.body import BodyModel
from mvcap.rotations import axis_angle_to_matrix_np, matrix_to_axis_angle_np
from mvcap.synth.keypoints import DetectorNoise, project_detections
from mvcap.synth.motions import SEQUENCES, gait
from mvcap.synth.walk import CADENCE_STEPS_MIN, SPEED_M_S, save_gait_truth, walk
from mvcap.body.feet import contact_points
from mvcap.calib.camera import Rig
from mvcap.calib.io import save_rig
from mvcap.synth.rigs import room_rig
from mvcap.skeletons import BLAZEPOSE33, BODY25, SMPL24
from mvcap.errors import MvcapInputError
from mvcap.fit.result import SmplResult
from mvcap.export.smpl_npz import save_smpl_npz
from mvcap.synth.bodies import place_motion
from mvcap.io.openpose import frame_name, write_frame
from mvcap.io.video import write_video
from mvcap.render.overlay import ColoredMesh, field_of_view, render_mesh
from mvcap.geometry.mesh import vertex_normals

SKIN, SHIRT, TROUSERS, SHOES, HAIR = (
    (0.85, 0.66, 0.55),
    (0.20, 0.35, 0.70),
    (0.18, 0.18, 0.22),
    (0.45, 0.28, 0.15),
    (0.20, 0.13, 0.08),
)
_PART_OF_JOINT = {  # SMPL joint -> clothing
    "pelvis": TROUSERS,
    "left_hip": TROUSERS,
    "right_hip": TROUSERS,
    "left_knee": TROUSERS,
    "right_knee": TROUSERS,
    "left_ankle": SHOES,
    "right_ankle": SHOES,
    "left_foot": SHOES,
    "right_foot": SHOES,
    "spine1": SHIRT,
    "spine2": SHIRT,
    "spine3": SHIRT,
    "left_collar": SHIRT,
    "right_collar": SHIRT,
    "left_shoulder": SHIRT,
    "right_shoulder": SHIRT,
    "left_elbow": SKIN,
    "right_elbow": SKIN,
    "neck": SKIN,
    "head": SKIN,
    "left_wrist": SKIN,
    "right_wrist": SKIN,
    "left_hand": SKIN,
    "right_hand": SKIN,
}


@dataclass(frozen=True)
class SynthConfig:
    """cameras: count on a 3.6 m circle; seconds, fps: length; size: (width, height) px;
    motion: a name of :data:`mvcap.synth.motions.SEQUENCES` or "mix" (gait, then squat, then arm raise);
    offsets: whether the cameras start at different times; seed: shape, rig jitter and texture;
    people: how many people (more than one: walkers crossing paths, :func:`crossing_walks`);
    walk_speed (m/s), cadence (steps/min): the straight walk of ``motion`` "walk" (:mod:`mvcap.synth.walk`)."""

    cameras: int = 4
    seconds: float = 4.0
    fps: float = 25.0
    size: tuple[int, int] = (640, 360)
    motion: str = "mix"
    offsets: bool = True
    seed: int = 0
    crf: int = 26
    people: int = 1
    walk_speed: float = SPEED_M_S
    cadence: float = CADENCE_STEPS_MIN


def make_rig(config: SynthConfig) -> Rig:
    """The ring of cameras of this capture (:func:`mvcap.synth.rigs.room_rig`)."""
    return room_rig(config.cameras, config.size, config.fps, config.seed, config.offsets)


def motion(config: SynthConfig, T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(global_orient (T, 3), body_pose (T, 23, 3), root (T, 3)) in the model frame."""
    if config.motion != "mix":
        if config.motion not in SEQUENCES:
            raise MvcapInputError(f"--motion {config.motion}: expected one of mix, walk, {', '.join(SEQUENCES)}")
        fn = SEQUENCES[config.motion]
        return fn(T, config.fps, **({"radius": 1.0} if config.motion == "gait" else {}))
    parts = [T // 2, T // 4, T - T // 2 - T // 4]
    g = SEQUENCES["gait"](parts[0], config.fps, radius=1.0)
    end = g[2][-1]
    rest = []
    for name, n in (("squat", parts[1]), ("arm_raise", parts[2])):
        go, bp, root = SEQUENCES[name](n, config.fps)
        root = root + [end[0], 0.0, end[2]]
        go = np.tile(g[0][-1], (n, 1))  # keep facing where the walk ended
        rest.append((go, bp, root))
    return tuple(np.concatenate([g[k]] + [r[k] for r in rest]) for k in range(3))  # type: ignore[return-value]


def clothing_colors(
    model: BodyModel, rng: np.random.Generator, shirt: tuple[float, float, float] = SHIRT
) -> np.ndarray:
    """(N, 3) float32 RGB per vertex: clothing by skinning part (the shirt in ``shirt``), with a procedural texture."""
    w = model.lbs_weights.cpu().numpy()
    part = np.argmax(w, axis=1)
    base = np.array([_PART_OF_JOINT[SMPL24.names[j]] for j in part], dtype=np.float32)
    is_shirt = (base == np.array(SHIRT, np.float32)).all(1)
    base[is_shirt] = shirt
    v = model.v_template.cpu().numpy()
    head = part == SMPL24.index("head")
    if head.any():
        y, z = v[:, 1], v[:, 2]
        hair = (y > np.percentile(y[head], 78)) | ((y > np.percentile(y[head], 40)) & (z < np.median(z[head]) - 0.02))
        base[head & hair] = HAIR
    stripes = 0.5 + 0.5 * np.sin(v[:, 1] * 60.0)  # horizontal stripes on the shirt
    base[is_shirt] *= (0.75 + 0.25 * stripes[is_shirt])[:, None]
    noise = rng.normal(0, 0.03, (len(v), 1)).astype(np.float32)  # fabric and skin variation
    return np.clip(base + noise, 0, 1)


def room(extent: float = 4.5, tiles: int = 18) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A checkered floor and four striped walls: (vertices (N, 3), faces (F, 3), colours (N, 3))."""
    verts, faces, cols = [], [], []

    def quad(p0, du, dv, colour):
        base = sum(len(x) for x in verts)
        verts.append(np.array([p0, p0 + du, p0 + du + dv, p0 + dv]))
        faces.append(np.array([[base, base + 1, base + 2], [base, base + 2, base + 3]]))
        cols.append(np.tile(colour, (4, 1)))

    step = 2 * extent / tiles
    for i in range(tiles):
        for j in range(tiles):
            c = (0.62, 0.60, 0.55) if (i + j) % 2 else (0.35, 0.33, 0.30)
            quad(
                np.array([-extent + i * step, -extent + j * step, 0.0]),
                np.array([step, 0, 0]),
                np.array([0, step, 0]),
                c,
            )
    height, bands = 3.0, 6
    walls = [
        (np.array([-extent, extent, 0.0]), np.array([2 * extent, 0, 0])),
        (np.array([extent, extent, 0.0]), np.array([0, -2 * extent, 0])),
        (np.array([extent, -extent, 0.0]), np.array([-2 * extent, 0, 0])),
        (np.array([-extent, -extent, 0.0]), np.array([0, 2 * extent, 0])),
    ]
    for k, (p0, along) in enumerate(walls):
        for b in range(bands):
            for s in range(tiles):
                shade = 0.55 + 0.08 * ((b + k) % 2) + 0.04 * ((s // 3) % 2)
                c = (shade, shade * 0.95, shade * 0.88)
                quad(
                    p0 + along * s / tiles + np.array([0, 0, height * b / bands]),
                    along / tiles,
                    np.array([0, 0, height / bands]),
                    c,
                )
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(cols).astype(np.float32)


#: a progress callback: called with the number of view-frames written since its last call
Advance = Callable[[int], None]
#: shirts of the people after the first (``--people``), so that they look different
SHIRTS = ((0.70, 0.20, 0.20), (0.20, 0.60, 0.30), (0.75, 0.65, 0.20), (0.55, 0.30, 0.65))
#: seconds between two walkers' passes through the room's centre (``--people``): they cross there, apart in time
PASS_GAP_S = 0.8


def crossing_walks(
    n: int, T: int, fps: float, seconds: float
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """n people walking straight across the room, person i towards the world direction at angle pi i / n
    from +x, each passing the room's centre at the middle of the ``seconds`` recorded plus (i - (n - 1) / 2)
    x :data:`PASS_GAP_S`: their paths cross at the centre. Walking speed is at most 1 m/s and keeps the
    walk within 1.2 m of the centre. Returns per person (global_orient (T, 3), body_pose (T, 23, 3),
    root (T, 3)) in the model frame and the world origin (3,) of :func:`mvcap.synth.bodies.place_motion`."""
    speed = min(1.0, 2.4 / seconds)
    out = []
    for i in range(n):
        go, bp, root = gait(T, fps, speed=speed)
        theta = np.pi * i / n
        d = np.array([np.cos(theta), np.sin(theta), 0.0])  # walking direction, world
        yaw = axis_angle_to_matrix_np(np.array([0.0, np.arctan2(d[0], -d[1]), 0.0]))  # model forward +z -> d
        go = matrix_to_axis_angle_np(yaw @ axis_angle_to_matrix_np(go))
        root = root @ yaw.T
        t_pass = T / 2 / fps + (i - (n - 1) / 2) * PASS_GAP_S
        out.append((go, bp, root, -d * speed * t_pass))
    return out


def _recorded_frames(config: SynthConfig, offsets: np.ndarray) -> tuple[int, int]:
    """(T_world, margin): the frames each camera records (``config.seconds`` x ``config.fps``, at least 4) and
    the world frames added before and after them, so that the T_world + 2 margin world frames cover every
    camera's recording whatever its start (offsets: (V,) seconds, :attr:`mvcap.calib.camera.Camera.time_offset`)."""
    T_world = int(round(config.seconds * config.fps))
    if T_world < 4:
        raise MvcapInputError(f"--seconds {config.seconds}: expected at least 4 frames at {config.fps:g} fps")
    return T_world, int(np.ceil(np.abs(offsets).max() * config.fps)) + 1


@dataclass(frozen=True, eq=False)
class _Scene:
    """What every camera draws, one coloured mesh per world frame: people_verts (T, P x V, 3) float world
    metres, the P people's posed meshes of V vertices each; room_verts (R, 3) world metres, fixed; faces
    (P x F + the room's, 3) int64 indices into [people_verts[t], room_verts]; rgb (P x V + R, 3) colours in [0, 1]."""

    people_verts: np.ndarray
    room_verts: np.ndarray
    faces: np.ndarray
    rgb: np.ndarray

    def mesh(self, t: int) -> ColoredMesh:
        """World frame ``t``'s mesh, with its vertex normals."""
        V = np.concatenate([self.people_verts[t], self.room_verts])
        return ColoredMesh(V, self.faces, vertex_normals(V, self.faces), self.rgb)


def _posed_people(model: BodyModel, config: SynthConfig, rng: np.random.Generator, T: int) -> tuple[list, _Scene]:
    """The ``config.people`` people over T world frames, each a random adult shape (betas from ``rng``) doing
    :func:`motion` (one person) or walking across the room (:func:`crossing_walks`), dressed by
    :func:`clothing_colors` (person 0 in :data:`SHIRT`, the others in :data:`SHIRTS`), in :func:`room`.
    Returns per person (BodyParams, joints (T, J, 3), BlazePose-33 keypoints (T, 33, 3)) in world metres, and
    the scene the cameras draw."""
    walks = crossing_walks(config.people, T, config.fps, T / config.fps) if config.people > 1 else None
    faces = model.faces.cpu().numpy().astype(np.int64)
    people, verts, all_faces, all_rgb = [], [], [], []
    for p in range(config.people):
        betas = rng.normal(0, 1, 10)
        if config.motion == "walk":  # moved by its feet, so the body's shape is needed
            go, bp, root = walk(model, betas, T, config.fps, config.walk_speed, config.cadence)
            origin = np.array([0.0, config.walk_speed * T / config.fps / 2, 0.0])  # centred: from +y to -y
        elif walks is None:
            go, bp, root = motion(config, T)
            origin = np.array([-0.5, 0.0, 0.0]) if config.motion in ("mix", "gait") else np.zeros(3)
        else:
            go, bp, root, origin = walks[p]
        params = place_motion(model, go, bp, root, betas, origin)
        v, joints, keypoints = model.posed(params.global_orient, bp, betas, params.transl, BLAZEPOSE33)
        people.append((params, joints, keypoints))
        all_faces.append(faces + p * v.shape[1])
        all_rgb.append(clothing_colors(model, rng, SHIRT if p == 0 else SHIRTS[(p - 1) % len(SHIRTS)]))
        verts.append(v)
    verts = np.concatenate(verts, 1)  # (T, people x V, 3)
    rv, rf, rc = room()
    all_faces = np.concatenate([*all_faces, rf + verts.shape[1]])
    all_rgb = np.concatenate([*all_rgb, rc])
    return people, _Scene(verts, rv, all_faces, all_rgb)


def _film(
    out: Path,
    rig: Rig,
    scene: _Scene,
    config: SynthConfig,
    frames: tuple[int, int],
    progress: Advance | None,
) -> None:
    """Write ``out/CAM.mp4`` per camera: T_world frames (``frames`` = (T_world, margin) of
    :func:`_recorded_frames`) at ``config.fps`` on the camera's own clock (timestamps from 0 s), frame i showing
    the world frame at its time plus the camera's offset (s), drawn over a sky gradient. progress: called with
    1 per view-frame."""
    T_world, margin = frames
    w, h = config.size
    sky = np.linspace(200, 150, h, dtype=np.float32)[:, None, None] * np.array([0.9, 0.95, 1.0], np.float32)
    background = np.broadcast_to(sky, (h, w, 3)).astype(np.uint8)
    for cam in rig:
        fov = field_of_view(cam)
        local = np.arange(T_world) / config.fps  # this camera's own clock
        idx = np.rint((local + cam.time_offset) * config.fps).astype(int) + margin  # world frame it sees

        def images(cam=cam, fov=fov, idx=idx):
            for t in idx:
                yield render_mesh(background, cam, scene.mesh(t), alpha=1.0, ambient=0.45, fov=fov)
                if progress is not None:
                    progress(1)

        write_video(out / f"{cam.name}.mp4", images(), config.fps, crf=config.crf, timestamps=local)


def synthesize(
    out: str | Path, model: BodyModel, config: SynthConfig = SynthConfig(), progress: Advance | None = None
) -> dict:
    """Write the capture into ``out``; returns a summary (paths, frames, offsets).

    With ``config.people`` > 1 the people walk crossing paths (:func:`crossing_walks`); gt_smpl.npz is
    person 0's, ``people/P/gt_smpl.npz`` each person's, and ``keypoints/CAM/`` holds everyone's 2D
    (:func:`write_openpose`)."""
    out = Path(out)
    if config.people < 1:
        raise MvcapInputError(f"--people {config.people}: expected at least 1")
    if config.people > 1 and config.motion not in ("mix", "gait"):
        raise MvcapInputError(
            f"--people {config.people} --motion {config.motion}: several people walk (leave --motion out, or give gait)"
        )
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(config.seed)
    rig = make_rig(config)
    offsets = np.array([c.time_offset for c in rig])
    T_world, margin = _recorded_frames(config, offsets)
    T = T_world + 2 * margin  # world frames covering every camera's recording
    world_times = (np.arange(T) - margin) / config.fps
    people, scene = _posed_people(model, config, rng, T)
    _film(out, rig, scene, config, (T_world, margin), progress)
    save_rig(rig, out / "rig.yaml")
    gt_idx = np.arange(margin, margin + T_world)  # the common timeline of the first camera's clock (offset 0)
    save_truth(out, model, rig, people, gt_idx, world_times[gt_idx], config.fps)
    summary = {
        "out": str(out),
        "cameras": rig.names,
        "frames": T_world,
        "fps": config.fps,
        "offsets_s": offsets.tolist(),
        "betas": people[0][0].betas.tolist(),
    }
    if config.motion == "walk":
        pp = people[0][0]
        points = contact_points(model, pp.global_orient[gt_idx], pp.body_pose[gt_idx], pp.betas, pp.transl[gt_idx])
        walk_settings = {"speed": config.walk_speed, "cadence": config.cadence}
        summary["gait_truth"] = save_gait_truth(out, points, world_times[gt_idx], walk_settings)
    if config.people > 1:
        posed = [
            model.posed(pp.global_orient[gt_idx], pp.body_pose[gt_idx], pp.betas, pp.transl[gt_idx], BODY25)[2]
            for pp, _, _ in people
        ]
        write_openpose(out / "keypoints", rig, np.stack(posed), config.fps, np.random.default_rng(config.seed + 1))
        summary.update(people=config.people, keypoints=str(out / "keypoints"))
    return summary


def save_truth(
    out: Path, model: BodyModel, rig: Rig, people: list, frames: np.ndarray, times: np.ndarray, fps: float
) -> None:
    """The ground truth in smpl.npz form: person 0's as ``out/gt_smpl.npz``, with several people each one's as
    ``out/people/P/gt_smpl.npz``. people: per person (BodyParams, joints (T', J, 3), BlazePose-33 keypoints
    (T', 33, 3)) in world metres over all rendered frames; frames: (T,) the indices kept; times: (T,) seconds."""
    T = len(frames)
    for p, (params, joints, keypoints) in enumerate(people):
        kp = keypoints[frames]
        gt = SmplResult(
            poses=params.poses[frames],
            trans=params.transl[frames],
            betas=params.betas,
            joints=joints[frames],
            model_keypoints=kp,
            keypoints3d=np.concatenate([kp, np.ones((*kp.shape[:2], 1))], -1),
            keypoint_set=BLAZEPOSE33.name,
            keypoint_names=np.array(BLAZEPOSE33.names),
            camera_names=np.array(rig.names),
            frame_times=times,
            valid=np.ones(T, bool),
            reproj_error_px=np.zeros((T, len(rig))),
            mocap_framerate=fps,
            body_model=model.data.name,
            body_model_sha256=model.data.sha256,
            gender=model.data.gender,
            up_axis="+z",
        )
        if p == 0:
            save_smpl_npz(out / "gt_smpl.npz", gt)
        if len(people) > 1:
            (out / "people" / str(p)).mkdir(parents=True, exist_ok=True)
            save_smpl_npz(out / "people" / str(p) / "gt_smpl.npz", gt)


def write_openpose(
    folder: Path, rig: Rig, people: np.ndarray, fps: float, rng: np.random.Generator, noise_px: float = 1.0
) -> None:
    """Everyone's 2D as OpenPose BODY_25 JSON, one folder per camera (``folder/CAM/CAM_NNNNNNNNNNNN_keypoints.json``,
    as ``mvcap run --keypoints`` reads them): people (P, T, 25, 3) world metres projected with
    :func:`mvcap.synth.keypoints.project_detections` (``noise_px`` pixel noise, confidence 0.9 where seen),
    each file listing the people the view sees in a random order (no identities: association must find them)."""
    views = [project_detections(rig, points, BODY25.name, DetectorNoise(px=noise_px), fps, rng) for points in people]
    T = people.shape[1]
    for cam in rig.names:
        for t in range(T):
            seen = [p for p in range(len(people)) if views[p][cam].present[t]]
            rng.shuffle(seen)
            write_frame(folder / cam / frame_name(cam, t), [views[p][cam].keypoints[t] for p in seen])
