"""Overlay videos of a finished run: every view's video with the fitted mesh drawn over it.

Reads RUN/run.json (calibration as loaded, the videos), RUN/sync.npz (which
source frame each output frame uses) and RUN/smpl.npz (the fit; for a
``--person all`` run every person's RUN/people/ID/smpl.npz, each drawn in its
own colour, :data:`mvcap.render.shading.PERSON_PALETTE`), and writes
one h264 video per view (CAM.mp4) and optionally a grid of all views
(mosaic.mp4), T frames each at the sync table's frame rate. Frames where the
fit is not valid show the video without a mesh; a view with no source frame
at some time shows black.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

import numpy as np
import torch

from mvcap.body import load_body_model
from mvcap.calib.camera import Camera, Rig
from mvcap.errors import MvcapInputError
from mvcap.export.smpl_npz import load_smpl_npz
from mvcap.io.rundir import RunDir
from mvcap.io.timeline import SyncTable
from mvcap.render.overlay import ColoredMesh, draw_keypoints, field_of_view, mosaic, mosaic_tile_size, render_mesh
from mvcap.geometry.mesh import vertex_normals
from mvcap.render.shading import part_colors, person_rgb, uniform_colors
from mvcap.render.sink import VideoSink
from mvcap.skeletons import get_keypoint_set

if TYPE_CHECKING:
    from mvcap.body.model import BodyModelData
    from mvcap.fit.result import SmplResult
    from mvcap.io.video import VideoInfo

OVERLAYS_DIR = "overlays"
MOSAIC_FILE = "mosaic.mp4"


@dataclass(frozen=True)
class RenderSummary:
    """What :func:`render_run` wrote. videos: view name (or "mosaic") -> path; frames: T per video;
    faults: decoder messages (frames missing at the end of a damaged video)."""

    out_dir: Path
    videos: dict[str, Path]
    frames: int
    fps: float
    faults: tuple[str, ...]


def view_videos(manifest: dict, names: list[str], where: str, force: bool = False) -> list[VideoInfo]:
    """The video of each named camera, from run.json ``inputs`` (``video:CAM``), probed:
    a list of :class:`mvcap.io.video.VideoInfo`. A camera without a readable video is an error naming it,
    and so is a video whose sha256 is not the one run.json recorded (swapped or edited since; unless ``force``)."""
    from mvcap.io.rundir import sha256_file
    from mvcap.io.video import probe

    inputs = manifest.get("inputs", {})
    out = []
    for n in names:
        rec = inputs.get(f"video:{n}")
        if not rec or not rec.get("path"):
            made_from = " (it was made from imported keypoints)" if "keypoints" in inputs else ""
            raise MvcapInputError(
                f"{where}: camera '{n}' has no video recorded in run.json{made_from}; 'mvcap render' draws over the videos, "
                "so re-run 'mvcap run' with the videos"
            )
        try:
            out.append(probe(rec["path"]))
        except MvcapInputError as e:
            raise MvcapInputError(f"camera '{n}': cannot read its video: {e}") from None
        if force or not rec.get("sha256"):
            continue
        st = Path(rec["path"]).stat()
        if st.st_size == rec.get("size") and st.st_mtime_ns == rec.get("mtime_ns"):
            continue  # unchanged since the run hashed it
        if sha256_file(rec["path"]) != rec["sha256"]:
            raise MvcapInputError(
                f"camera '{n}': {rec['path']} is not the video the run was made from (its sha256 differs from the one in "
                f"{where}/run.json: the file was replaced, edited or swapped with another camera's); drawing the fit over it "
                "would mislead. Put the original back, or pass --force to draw over it anyway"
            )
    return out


def iter_vertices(model, result, chunk: int = 32) -> Iterator[np.ndarray | None]:
    """Yield per frame the posed mesh, (N, 3) float32 world metres, or None where ``result.valid`` is False.

    model: :class:`mvcap.body.BodyModel`; result: :class:`mvcap.fit.result.SmplResult`.
    The body is posed ``chunk`` frames at a time.
    """
    T = result.n_frames
    for s in range(0, T, chunk):
        e = min(s + chunk, T)
        n = e - s
        verts = model.posed_vertices(
            result.global_orient[s:e], result.body_pose[s:e], result.betas, result.transl[s:e]
        ).astype(np.float32)
        for i in range(n):
            yield verts[i] if result.valid[s + i] else None


@dataclass(frozen=True, eq=False)
class RenderJob:
    """A checked render of one run, ready for :func:`render_job`.

    names: the views, in order; cameras: their :class:`Camera`; videos: their
    :class:`mvcap.io.video.VideoInfo`. table: the sync table restricted to these
    views (T output frames). result: the fit (SmplResult); body: BodyModelData.
    results: the fits drawn (SmplResult, T frames each; one, or a ``--person all`` run's every person);
    people: their person ids (None: a run of one person), which pick their colours; body: BodyModelData.
    targets: output name (view or "mosaic") -> path. keypoint_edges: (E, 2) int or
    None (no keypoints drawn). parts, alpha, crf: see :func:`prepare_render`.
    """

    run_path: Path
    names: tuple[str, ...]
    cameras: tuple[Camera, ...]
    videos: tuple[VideoInfo, ...]
    table: SyncTable
    results: tuple[SmplResult, ...]
    people: tuple[int, ...] | None
    body: BodyModelData
    targets: dict[str, Path]
    keypoint_edges: np.ndarray | None
    parts: bool
    alpha: float
    crf: int

    @property
    def n_frames(self) -> int:
        return int(self.table.n_frames)


@dataclass(frozen=True)
class RenderSettings:
    """What ``mvcap render`` draws. views: camera names (None: all, in calibration order). with_mosaic: also
    write mosaic.mp4. keypoints: draw the model keypoints' reprojection with the set's edges. parts: colour the
    mesh by body part (argmax skinning joint). alpha: mesh opacity in [0, 1]. crf: x264 quality (lower is
    better). force: draw over videos whose sha256 differs from the one run.json recorded."""

    views: tuple[str, ...] | None = None
    with_mosaic: bool = False
    keypoints: bool = False
    parts: bool = False
    alpha: float = 0.6
    crf: int = 20
    force: bool = False


def _chosen_views(rd: RunDir, views: tuple[str, ...] | None) -> tuple[dict[str, Camera], list[str]]:
    """The run's cameras by name (run.json ``calibration``, in calibration order) and the names of the views to
    draw: ``views`` (``--views``), None: every camera. A name that is no camera of the run is an error."""
    where = str(rd.path)
    by_name = {c.name: c for c in Rig.from_record(rd.manifest.get("calibration"), where)}
    names = list(views) if views else list(by_name)
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise MvcapInputError(f"--views {','.join(unknown)}: no such camera in {where} (cameras: {', '.join(by_name)})")
    return by_name, names


def _view_table(rd: RunDir, names: list[str]) -> SyncTable:
    """The run's sync table (sync.npz: T output frames) restricted to the views ``names``, in that order: its
    (T, V) source frames and |Δt| (s), (V,) offsets (s) and camera rates (fps) of those columns only.
    A view without a column in sync.npz is an error (re-run)."""
    table = SyncTable.load(rd.file("sync.npz"))
    missing = [n for n in names if n not in table.camera_names]
    if missing:
        raise MvcapInputError(
            f"{rd.file('sync.npz')}: has no column for camera(s) {', '.join(missing)}; re-run 'mvcap run --force'"
        )
    cols = [table.camera_names.index(n) for n in names]
    return replace(
        table,
        camera_names=tuple(names),
        source_index=table.source_index[:, cols],
        dt=table.dt[:, cols],
        offsets=table.offsets[cols],
        camera_fps=table.camera_fps[cols],
    )


def _fit_paths(rd: RunDir, folders: dict[int, Path] | None) -> dict[int | None, Path]:
    """{person id: its smpl.npz} to draw: ``{None: RUN/smpl.npz}`` for a run of one person (``folders`` None),
    else every person a ``--person all`` run wrote (``folders``: :meth:`RunDir.people_folders`), in run.json's
    order. A ``--person all`` run that wrote nobody is an error (nothing to draw)."""
    fits = {None: rd.file("smpl.npz")} if folders is None else {pid: f / "smpl.npz" for pid, f in folders.items()}
    if not fits:
        raise MvcapInputError(
            f"{rd.path}: this 'mvcap run --person all' run wrote nobody (run.json 'people'); nothing to draw"
        )
    return fits


def _load_fits(paths: list[Path], body: BodyModelData, n_frames: int) -> tuple[SmplResult, ...]:
    """The fits at ``paths`` (smpl.npz files), in that order, each checked: present, ``n_frames`` frames (the
    sync table's T) and fitted with ``body`` (the same body model sha256, when the file records one)."""
    results = []
    for path in paths:
        if not path.is_file():
            raise MvcapInputError(f"{path}: missing (run.json lists this person's result); re-run 'mvcap run'")
        result = load_smpl_npz(path)
        if result.n_frames != n_frames:
            raise MvcapInputError(
                f"{path}: has {result.n_frames} frames but sync.npz {n_frames}; re-run 'mvcap run --force'"
            )
        if result.body_model_sha256 and body.sha256 != result.body_model_sha256:
            raise MvcapInputError(
                f"{path}: was fitted with body model '{result.body_model}' but {body.source or 'the model found now'} "
                "has another sha256; set MVCAP_BODY_MODEL to the original model"
            )
        results.append(result)
    return tuple(results)


def prepare_render(
    run_path: str | Path, out_dir: str | Path | None = None, settings: RenderSettings = RenderSettings()
) -> RenderJob:
    """Check a finished run and what to render from it (``settings``); nothing is written.

    run_path: the run folder. out_dir: default RUN/overlays. A ``--person all`` run draws
    every person it wrote (run.json ``people``), each in its own colour.
    Raises MvcapInputError for an unfinished run, unknown views, or videos that
    are not recorded (runs from imported keypoints), cannot be read or were replaced.
    """
    run_path = Path(run_path)
    rd = RunDir.open_finished(run_path)
    rd.require("fit" if rd.people_folders() is None else "detect")
    alpha = settings.alpha
    if not 0.0 <= alpha <= 1.0:
        raise MvcapInputError(f"--alpha {alpha}: expected a value in [0, 1]")
    by_name, names = _chosen_views(rd, settings.views)
    videos = view_videos(rd.manifest, names, str(run_path), settings.force)
    sub = _view_table(rd, names)
    folders = rd.people_folders()
    fits = _fit_paths(rd, folders)
    body = load_body_model(rd.body_model_path())
    results = _load_fits(list(fits.values()), body, sub.n_frames)
    out = Path(out_dir) if out_dir is not None else run_path / OVERLAYS_DIR
    targets = {n: out / f"{n}.mp4" for n in names}
    if settings.with_mosaic:
        targets["mosaic"] = out / MOSAIC_FILE
    edges = get_keypoint_set(results[0].keypoint_set).edges if settings.keypoints else None
    people = None if folders is None else tuple(fits)
    return RenderJob(
        run_path,
        tuple(names),
        tuple(by_name[n] for n in names),
        tuple(videos),
        sub,
        results,
        people,
        body,
        targets,
        edges,
        settings.parts,
        alpha,
        settings.crf,
    )


def render_job(
    job: RenderJob, torch_threads: int | None = 1, advance: Callable[[int], None] | None = None
) -> RenderSummary:
    """Decode the views in sync, draw the fitted body over each frame and encode the videos.

    torch_threads: torch CPU threads while posing the body (restored afterwards;
    None leaves them; 1 is fastest beside the decoder and encoder threads).
    advance: called with 1 per output frame (progress).
    """
    from mvcap.body import BodyModel
    from mvcap.io.timeline import iter_synced_frames

    data, sub = job.body, job.table
    faces = np.ascontiguousarray(data.faces, dtype=np.int32)
    ids = job.people if job.people is not None else (None,) * len(job.results)
    colors = [part_colors(data.weights) if job.parts else uniform_colors(data.num_vertices, person_rgb(i)) for i in ids]
    line_rgb = [None if i is None else tuple(int(255 * c) for c in person_rgb(i)) for i in ids]
    sizes = [v.size for v in job.videos]
    tile = mosaic_tile_size(sizes)
    fovs = [field_of_view(c) for c in job.cameras]
    with_mosaic = "mosaic" in job.targets
    old_threads = torch.get_num_threads()
    if torch_threads:
        torch.set_num_threads(torch_threads)
    sinks = {k: VideoSink(p, sub.fps, job.crf) for k, p in job.targets.items()}
    try:
        model = BodyModel(data)
        frames = iter_synced_frames([v.path for v in job.videos], sub)
        for (t, images), *people in zip(frames, *(iter_vertices(model, r) for r in job.results)):
            shown = [p for p, verts in enumerate(people) if verts is not None]
            if shown:  # everyone seen at t as one mesh, so that the nearer body hides the farther one
                verts, mesh_faces, mesh_colors = _one_mesh(
                    [people[p] for p in shown], faces, [colors[p] for p in shown]
                )
                normals = vertex_normals(verts, mesh_faces)
            drawn = []
            for v, (name, cam, img) in enumerate(zip(job.names, job.cameras, images)):
                if img is None:
                    w, h = sizes[v]
                    img = np.zeros((h, w, 3), dtype=np.uint8)
                elif shown:
                    img = render_mesh(
                        img, cam, ColoredMesh(verts, mesh_faces, normals, mesh_colors), job.alpha, fov=fovs[v]
                    )
                    if job.keypoint_edges is not None:
                        for p in shown:
                            img = draw_keypoints(
                                img, cam, job.results[p].model_keypoints[t], job.keypoint_edges, line_rgb=line_rgb[p]
                            )
                sinks[name].put(_even(img))
                drawn.append(img)
            if with_mosaic:
                sinks["mosaic"].put(mosaic(drawn, tile))  # tile sizes are even
            if advance is not None:
                advance(1)
        for s in sinks.values():
            s.close()
    except BaseException:
        for s in sinks.values():
            s.abort()
        raise
    finally:
        torch.set_num_threads(old_threads)
    out_dir = next(iter(job.targets.values())).parent
    return RenderSummary(out_dir, dict(job.targets), sub.n_frames, float(sub.fps), tuple(frames.faults))


def render_run(
    run_path: str | Path,
    out_dir: str | Path | None = None,
    settings: RenderSettings = RenderSettings(),
    advance: Callable[[int], None] | None = None,
) -> RenderSummary:
    """:func:`prepare_render` then :func:`render_job` (``advance``: called with 1 per output frame)."""
    return render_job(prepare_render(run_path, out_dir, settings), advance=advance)


def _one_mesh(
    vertices: list[np.ndarray], faces: np.ndarray, colors: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Several posed bodies as one mesh: (sum N_i, 3) vertices, (sum F_i, 3) int32 faces (offset per body),
    (sum N_i, 3) colours. vertices: per body (N, 3) world metres; faces: (F, 3) of one body."""
    if len(vertices) == 1:
        return vertices[0], faces, colors[0]
    n = len(vertices[0])
    all_faces = np.concatenate([faces + i * n for i in range(len(vertices))]).astype(np.int32)
    return np.concatenate(vertices), np.ascontiguousarray(all_faces), np.concatenate(colors)


def _even(image: np.ndarray) -> np.ndarray:
    """Pad an odd width or height by one edge pixel (h264 yuv420p needs even sizes)."""
    h, w = image.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return image
    return np.pad(image, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
