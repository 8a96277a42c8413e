#!/usr/bin/env python
"""Benchmark the overlay renderer at 1080p on the CPU, encoding included.

A synthetic 1920x1080 camera (with lens distortion) looks at the default body
(13,492 vertices, 26,972 faces) walking in place; a textured background slides
sideways. Per frame: pose the body (chunks of 32), vertex normals, project
(Camera.project, distortion included), rasterise, shade, alpha-blend, and
encode with h264 (PyAV, libx264 veryfast, crf 20) on a background thread: the
same code path as ``mvcap render``. Decoding the input video is not included.

Baselines in the same run:
- encode only: the same frames encoded without the overlay;
- naive painter: per-triangle cv2.fillPoly after sorting by depth (a few frames, no encoding).

Also, end to end: ``render_run`` on a synthetic run folder of several 1080p
views (decoding included), with and without the mosaic.

Usage: python bench/bench_render.py [--frames 60] [--repeats 3] [--cli-views 4] [--cli-frames 30] [--markdown FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from mvcap.body import BodyModel, load_body_model  # noqa: E402
from mvcap.synth.rigs import ring_rig  # noqa: E402
from mvcap.render.overlay import ColoredMesh, render_mesh  # noqa: E402
from mvcap.render.overlays import iter_vertices  # noqa: E402
from mvcap.geometry.mesh import vertex_normals
from mvcap.render.shading import headlight, uniform_colors  # noqa: E402
from mvcap.render.sink import VideoSink  # noqa: E402


def motion(T: int) -> SimpleNamespace:
    """A body walking in place (legs and arms swinging), +z up, 1 m in front of the ring's centre."""
    t = np.arange(T) / 25.0
    body_pose = np.zeros((T, 23, 3))
    swing = 0.5 * np.sin(2 * np.pi * t)
    body_pose[:, 0, 0], body_pose[:, 1, 0] = swing, -swing  # hips
    body_pose[:, 3, 0], body_pose[:, 4, 0] = np.maximum(-swing, 0) * 1.2, np.maximum(swing, 0) * 1.2  # knees
    body_pose[:, 15, 2], body_pose[:, 16, 2] = -1.2, 1.2  # shoulders down
    glob = np.tile([np.pi / 2, 0.0, 0.0], (T, 1))  # model +y up -> world +z up
    glob[:, 1] = 0.3 * t
    return SimpleNamespace(
        n_frames=T,
        betas=np.zeros(10),
        global_orient=glob,
        body_pose=body_pose.reshape(T, 69),
        transl=np.tile([0.0, 0.0, 1.0], (T, 1)),
        valid=np.ones(T, bool),
    )


def backgrounds(T: int, size=(1920, 1080)) -> list[np.ndarray]:
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.stack([(xx // 6) % 256, (yy // 3) % 256, ((xx + yy) // 10) % 256], -1).astype(np.uint8)
    return [np.roll(base, 6 * i, axis=1) for i in range(T)]


def run_overlay(cam, model, faces, colors, motion_, frames, out: Path) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process, all threads) to render and encode ``frames``."""
    c0, t0 = time.process_time(), time.perf_counter()
    sink = VideoSink(out, 25.0)
    for img, verts in zip(frames, iter_vertices(model, motion_)):
        normals = vertex_normals(verts, faces)
        sink.put(render_mesh(img, cam, ColoredMesh(verts, faces, normals, colors)))
    sink.close()
    return time.perf_counter() - t0, time.process_time() - c0


def run_encode_only(frames, out: Path) -> tuple[float, float]:
    """(wall seconds, CPU seconds) to encode ``frames`` as they are."""
    c0, t0 = time.process_time(), time.perf_counter()
    sink = VideoSink(out, 25.0)
    for img in frames:
        sink.put(img.copy())
    sink.close()
    return time.perf_counter() - t0, time.process_time() - c0


def painter(image, cam, verts, faces, colors) -> np.ndarray:
    """Naive reference: sort triangles far to near, fill each with cv2.fillPoly (flat shade, opaque, then blend)."""
    import cv2

    uv = cam.project(verts)
    z = cam.depth(verts)
    order = np.argsort(-z[faces].mean(axis=1))
    normals = vertex_normals(verts, faces)
    shade = headlight(verts, normals, cam.center)
    layer = image.copy()
    mask = np.zeros(image.shape[:2], np.uint8)
    q = np.round(uv * 16).astype(np.int32)
    for f in order:
        tri = q[faces[f]]
        c = tuple(float(x) for x in (colors[faces[f]].mean(0) * shade[faces[f]].mean() * 255))
        cv2.fillPoly(layer, [tri], c, cv2.LINE_8, 4)
        cv2.fillPoly(mask, [tri], 1, cv2.LINE_8, 4)
    out = image.copy()
    m = mask.astype(bool)
    out[m] = (0.4 * image[m] + 0.6 * layer[m] + 0.5).astype(np.uint8)
    return out


def make_run(folder: Path, views: int, T: int, model, data) -> Path:
    """A finished run folder (run.json, sync.npz, smpl.npz) over ``views`` synthetic 1080p videos of the walking body."""
    from mvcap.skeletons import get_keypoint_set
    from mvcap.fit.result import SmplResult
    from mvcap.export.smpl_npz import save_smpl_npz
    from mvcap.io.rundir import RunDir
    from mvcap.io.timeline import build_sync_table
    from mvcap.io.video import packet_timestamps, write_video

    rig = ring_rig(views, size=(1920, 1080), f=1400.0)
    run = RunDir.open(folder / "run")
    frames = backgrounds(T)
    for cam in rig:
        p = folder / f"{cam.name}.mp4"
        write_video(p, frames, fps=25)
        run.fingerprint(f"video:{cam.name}", p)
    table = build_sync_table([packet_timestamps(folder / f"{c.name}.mp4") for c in rig], rig.names)
    table.save(run.file("sync.npz"))
    run.record_calibration(rig.to_record())
    run.record_config({"fit": {"body_model": None}})
    run.save()
    m = motion(table.n_frames)
    T = table.n_frames
    with torch.no_grad():
        joints = (
            model(
                torch.tensor(m.global_orient, dtype=torch.float32),
                torch.tensor(m.body_pose, dtype=torch.float32),
                None,
                torch.tensor(m.transl, dtype=torch.float32),
            )
            .joints.numpy()
            .astype(np.float64)
        )
    ks = get_keypoint_set("coco17")
    kp = joints[:, : len(ks)]
    result = SmplResult(
        poses=np.concatenate([m.global_orient, m.body_pose], 1),
        trans=m.transl,
        betas=m.betas,
        joints=joints,
        model_keypoints=kp,
        keypoints3d=np.concatenate([kp, np.ones((T, len(ks), 1))], -1),
        keypoint_set=ks.name,
        keypoint_names=np.array(ks.names),
        camera_names=np.array(rig.names),
        frame_times=table.times,
        valid=m.valid,
        reproj_error_px=np.ones((T, views)),
        mocap_framerate=25.0,
        body_model=data.name,
        body_model_sha256=data.sha256,
    )
    save_smpl_npz(run.file("smpl.npz"), result)
    with run.running("fit", "bench", ["smpl.npz"]):
        pass
    return run.path


def run_cli(run: Path, with_mosaic: bool) -> float:
    """Wall time of render_run on a run folder (decoding, rendering, encoding every view)."""
    from mvcap.render.overlays import RenderSettings, render_run

    t0 = time.perf_counter()
    render_run(run, run / "overlays", RenderSettings(with_mosaic=with_mosaic))
    return time.perf_counter() - t0


LOAD_START = float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--painter-frames", type=int, default=3)
    ap.add_argument("--cli-views", type=int, default=4, help="views of the end-to-end render_run figure (0: skip it)")
    ap.add_argument("--cli-frames", type=int, default=30)
    ap.add_argument("--markdown", default=None, help="append the result section to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)  # as mvcap render does while it poses the body
    global LOAD_START
    import os

    LOAD_START = os.getloadavg()[0]

    data = load_body_model(None)
    model = BodyModel(data)
    faces = np.ascontiguousarray(data.faces, dtype=np.int32)
    colors = uniform_colors(data.num_vertices)
    cam = ring_rig(1, size=(1920, 1080), f=1400.0)[0]
    m = motion(args.frames)
    frames = backgrounds(args.frames)
    with tempfile.TemporaryDirectory(prefix="render_bench_") as tmp:
        tmp = Path(tmp)
        # warm-up: numba kernels compiled/loaded, x264 started once
        run_overlay(cam, model, faces, colors, motion(4), frames[:4], tmp / "warm.mp4")
        over, enc, over_cpu, enc_cpu = [], [], [], []
        for _ in range(args.repeats):
            wall, cpu = run_encode_only(frames, tmp / "enc.mp4")
            enc.append(wall)
            enc_cpu.append(cpu)
            wall, cpu = run_overlay(cam, model, faces, colors, m, frames, tmp / "over.mp4")
            over.append(wall)
            over_cpu.append(cpu)
        verts = next(iter_vertices(model, m))
        # render only (no encoding), for the breakdown
        normals = vertex_normals(verts, faces)
        ts = []
        for img in frames[: min(20, len(frames))]:
            t0 = time.perf_counter()
            render_mesh(img, cam, ColoredMesh(verts, faces, normals, colors))
            ts.append(time.perf_counter() - t0)
        render_ms = 1000 * statistics.median(ts)
        pt = []
        for img in frames[: args.painter_frames]:
            t0 = time.perf_counter()
            painter(img, cam, verts, faces, colors)
            pt.append(time.perf_counter() - t0)
        painter_ms = 1000 * statistics.median(pt)
        cli = None
        if args.cli_views:
            run = make_run(tmp, args.cli_views, args.cli_frames, model, data)
            n_cli = args.cli_views * args.cli_frames
            cli = (statistics.median(run_cli(run, False) for _ in range(args.repeats)), run_cli(run, True))
    T = args.frames
    mo, me = statistics.median(over), statistics.median(enc)
    co, ce = 1000 * statistics.median(over_cpu) / T, 1000 * statistics.median(enc_cpu) / T
    fps_over, fps_enc = T / mo, T / me
    import os

    load = os.getloadavg()[0]
    load_start = LOAD_START
    text = common.header(
        "Overlay rendering at 1080p, encoding included (issue 7)",
        f"python bench/bench_render.py --frames {T} --repeats {args.repeats}",
    ) + (
        f"- default body (13,492 vertices, 26,972 faces), one 1920x1080 camera with distortion (f = 1400 px, 4 m away), "
        f"{T} frames, h264 libx264 veryfast crf 20 via PyAV on a background thread; load average (1 min) {load_start:.2f} at the start, {load:.2f} at the end (the machine is shared)\n"
        f"- overlay (pose + normals + project + rasterise + shade + blend + encode): median {mo:.2f} s = **{fps_over:.1f} view-frames/s** "
        f"(runs: {', '.join(f'{x:.2f}' for x in over)})\n"
        f"- baseline, the same frames encoded without the overlay: median {me:.2f} s = {fps_enc:.1f} frames/s "
        f"(runs: {', '.join(f'{x:.2f}' for x in enc)}); overlay / encode-only throughput: {fps_over / fps_enc:.2f}\n"
        f"- CPU time of this process (all threads) per frame, median: overlay {co:.1f} ms, encode only {ce:.1f} ms; "
        f"the overlay's own CPU cost is {co - ce:.1f} ms/frame (load-independent; 2 cores give at most {2000 / co:.0f} view-frames/s)\n"
        f"- render alone (project + rasterise + shade + blend, one view, no encoding): median {render_ms:.1f} ms/frame\n"
        f"- baseline, naive painter's algorithm (per-triangle cv2.fillPoly, depth-sorted): median {painter_ms:.0f} ms/frame "
        f"({args.painter_frames} frames) = {painter_ms / render_ms:.0f}x slower than the rasteriser\n"
        f"- target: at least 20 view-frames/s, encoding included: **{'met' if fps_over >= 20 else 'not met'}**\n"
    )
    if cli is not None:
        text += (
            f"- end to end, `render_run` (what `mvcap render` runs) on a synthetic run of {args.cli_views} 1080p views x "
            f"{args.cli_frames} frames, decoding + posing + rendering + encoding all views: median {cli[0]:.2f} s = "
            f"**{n_cli / cli[0]:.1f} view-frames/s**; with `--mosaic` too (one run): {cli[1]:.2f} s = {n_cli / cli[1]:.1f} view-frames/s\n"
        )
    common.emit(text, args.markdown)


if __name__ == "__main__":
    main()
