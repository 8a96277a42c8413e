"""The body fit on real captures (issue 11): CMU Panoptic real 3D and Pose2Sim's real demo clip.

Panoptic (``../shared/data/panoptic``, research use only, read in place): body 2 of 160906_band1 (the
cleanest ground truth), its 19 joints projected into the real HD cameras 00_03, 00_06, 00_12, 00_13 and
00_23 with 2 px Gaussian noise, written as OpenPose BODY_25B JSON (confidence 0.9; 0 where the joint is
unreconstructed or outside the image), run through ``mvcap run --keypoints``. Scored: the fitted body's
limb keypoints (``model_keypoints``: shoulders, elbows, wrists, hips, knees, ankles) against the ground
truth, over joints with confidence > 0.1; baseline in the same run: mvcap's plain triangulation of the
same 2D. Also the frames lost (invalid) among those where at least 2 views see the body.

Pose2Sim (``python scripts/fetch_pose2sim_demo.py``; skipped when absent): ``Demo_SinglePerson``, 4 real
portrait phones at 60 fps, with mvcap's own detector. ``mvcap run`` with the default settings, then:
jitter (mean acceleration of the limb keypoints, m/s²; Pose2Sim's own 6 Hz Butterworth output of the clip
gives 8.7), limb bone-length std (mm), the up axis; and leave one camera out: fit from the 3 others
(``--keypoints`` with their detections), project the fitted keypoints into the 4th and compare with the
detector's 2D there (median px over the keypoints with confidence ≥ 0.5, the left/right labels of the held-out camera
repaired as the 4-camera triangulation found them, alike for both methods), against a plain weighted DLT
of the same 3 cameras' detections as they are.

With ``--panoptic-estimator`` (issue 13): the same Panoptic 2D in 5 and in two pairs of 2 cameras, the default
(the estimator's start and anchor) against ``--estimator none``.

Usage: python bench/bench_real_fit.py [--panoptic] [--pose2sim] [--panoptic-estimator] [--repeats 3] [--out bench/RESULTS.md]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mvcap.io.openpose import frame_name, write_frame

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
PANOPTIC = REPO.parent / "shared" / "data" / "panoptic" / "160906_band1"
PANOPTIC_CAMERAS = ("00_03", "00_06", "00_12", "00_13", "00_23")
# joints19 index -> BODY_25B name (COCO-17 part; Neck and BodyCenter have no BODY_25B twin)
PANOPTIC_TO_BODY25B = {
    1: "nose",
    15: "left_eye",
    16: "left_ear",
    17: "right_eye",
    18: "right_ear",
    3: "left_shoulder",
    4: "left_elbow",
    5: "left_wrist",
    6: "left_hip",
    7: "left_knee",
    8: "left_ankle",
    9: "right_shoulder",
    10: "right_elbow",
    11: "right_wrist",
    12: "right_hip",
    13: "right_knee",
    14: "right_ankle",
}
LIMB_WORDS = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")


def mvcap(*args: str) -> dict:
    """Run the mvcap CLI with --json; returns its summary."""
    out = subprocess.run([sys.executable, "-m", "mvcap.cli.main", *args, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"mvcap {' '.join(args)} failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout)


def run_panoptic(rig_path: Path, kp_dir: Path, fps: float, out: Path, *extra: str) -> dict:
    """``mvcap run`` on a Panoptic capture made by :func:`panoptic_capture` (its BODY_25B JSON, rig and frame rate)
    into ``out``, smpl.npz only, with ``extra`` arguments; returns the run's --json summary."""
    return mvcap(
        "run", "--keypoints", str(kp_dir), "--keypoint-set", "body25b", "--fps", str(fps), "--calib", str(rig_path),
        "-o", str(out), "--export", "npz", *extra,
    )  # fmt: skip


def limb_indices(names) -> list[int]:
    return [i for i, n in enumerate(names) if any(n.endswith(w) for w in LIMB_WORDS)]


def jitter(points: np.ndarray, fps: float) -> float:
    """Mean acceleration magnitude, m/s², of (T, K, 3) points (NaN frames skipped)."""
    acc = np.linalg.norm(points[2:] - 2 * points[1:-1] + points[:-2], axis=-1) * fps * fps
    return float(np.nanmean(acc))


def bone_length_std_mm(points: np.ndarray, names) -> float:
    """Mean over the 8 limb bones (upper arm, forearm, thigh, shank; both sides) of the length's std, mm."""
    names = list(names)
    stds = []
    for side in ("left", "right"):
        for a, b in (("shoulder", "elbow"), ("elbow", "wrist"), ("hip", "knee"), ("knee", "ankle")):
            L = np.linalg.norm(points[:, names.index(f"{side}_{a}")] - points[:, names.index(f"{side}_{b}")], axis=-1)
            stds.append(np.nanstd(L))
    return 1000 * float(np.mean(stds))


# --------------------------------------------------------------------------- Panoptic


def panoptic_capture(
    work: Path, seed: int = 0, cameras: tuple[str, ...] = PANOPTIC_CAMERAS
) -> tuple[Path, Path, np.ndarray, np.ndarray, float]:
    """Write rig.yaml and BODY_25B JSON folders for body 2, seen by ``cameras``, into ``work``.

    Returns (rig path, keypoints folder, ground truth (T, 17, 3) metres, its confidence (T, 17), fps).
    """
    from mvcap.calib.io import load_rig, save_rig
    from mvcap.skeletons import BODY25B

    rig = load_rig(PANOPTIC / "calibration_160906_band1.json").subset(list(cameras))
    rig_path = work / "rig.yaml"
    save_rig(rig, rig_path)
    files = sorted((PANOPTIC / "hdPose3d_stage1_coco19").glob("body3DScene_*.json"))
    gt, conf = [], []
    for f in files:
        body = next(b for b in json.loads(f.read_text())["bodies"] if b["id"] == 2)
        j = np.asarray(body["joints19"], np.float64).reshape(19, 4)
        gt.append(j[:, :3] / 100.0)
        conf.append(j[:, 3])
    gt, conf = np.stack(gt), np.stack(conf)
    idx = [BODY25B.index(n) for n in PANOPTIC_TO_BODY25B.values()]
    rng = np.random.default_rng(seed)
    kp_dir = work / "keypoints"
    for cam in rig:
        folder = kp_dir / cam.name
        folder.mkdir(parents=True)
        for t in range(len(files)):
            P = gt[t, list(PANOPTIC_TO_BODY25B)]
            uv = cam.project(P) + rng.normal(0, 2.0, (len(P), 2))
            w, h = cam.size
            ok = (
                (conf[t, list(PANOPTIC_TO_BODY25B)] > 0.1)
                & (uv[:, 0] >= 0)
                & (uv[:, 0] < w)
                & (uv[:, 1] >= 0)
                & (uv[:, 1] < h)
            )
            kp = np.zeros((len(BODY25B), 3))
            kp[idx, :2] = uv
            kp[idx, 2] = np.where(ok, 0.9, 0.0)
            kp[idx, :2] *= ok[:, None]
            write_frame(folder / frame_name(cam.name, t), [kp], decimals=3)
    keep = list(PANOPTIC_TO_BODY25B)
    return rig_path, kp_dir, gt[:, keep], conf[:, keep], 29.97


def score_panoptic(run: Path, gt: np.ndarray, conf: np.ndarray) -> dict:
    """The fitted (and triangulated) limb keypoints of the run folder ``run`` against Panoptic's 3D.

    Returns fit and tri (MPJPE over the limb joints with confidence > 0.1, mm), lost (invalid frames), frames and
    per_joint (fit MPJPE per limb joint, mm).
    """
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.geometry.triangulation import Triangulation
    from mvcap.skeletons import BODY25B

    names = list(PANOPTIC_TO_BODY25B.values())
    limbs = limb_indices(names)
    res = load_smpl_npz(run / "smpl.npz")
    tri = Triangulation.load(run / "triangulation.npz")
    sel = [BODY25B.index(n) for n in names]
    fit, tri3 = res.model_keypoints[:, sel], tri.keypoints3d[:, sel, :3]
    vis = conf > 0.1
    e_fit = np.linalg.norm(fit - gt, axis=-1)
    e_tri = np.linalg.norm(tri3 - gt, axis=-1)
    per_joint = {
        n: 1000 * float(np.nanmean(np.where(vis[:, i], e_fit[:, i], np.nan))) for i, n in enumerate(names) if i in limbs
    }
    return dict(
        fit=1000 * float(np.nanmean(e_fit[:, limbs][vis[:, limbs]])),
        tri=1000 * float(np.nanmean(e_tri[:, limbs][vis[:, limbs]])),
        lost=int((~res.valid).sum()),
        frames=len(gt),
        per_joint=per_joint,  # every frame: 5 cameras see 15-17 of 17 joints
    )


def bench_panoptic(repeats: int) -> str:
    rows, secs = [], []
    for seed in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            rig_path, kp_dir, gt, conf, fps = panoptic_capture(work, seed)
            t0 = time.perf_counter()
            run_panoptic(rig_path, kp_dir, fps, work / "run")
            secs.append(time.perf_counter() - t0)
            rows.append(score_panoptic(work / "run", gt, conf))
    med = lambda k: float(np.median([r[k] for r in rows]))  # noqa: E731
    pj = {n: float(np.median([r["per_joint"][n] for r in rows])) for n in rows[0]["per_joint"]}
    return (
        header(
            "Real 3D: CMU Panoptic body 2, 5 real HD cameras, 2 px noise (issue 11)",
            f"python bench/bench_real_fit.py --panoptic --repeats {repeats}",
        )
        + f"- 20 frames, BODY_25B JSON through `mvcap run --keypoints` (default settings); median over {repeats} noise seeds; "
        + f"{np.median(secs):.1f} s per run (whole command)\n\n"
        + "| measure | today (before issue 11) | now | target |\n|---|---|---|---|\n"
        + f"| fitted limb keypoints vs real 3D, MPJPE | 17.2 mm | **{med('fit'):.1f} mm** | ≤ 8 mm |\n"
        + f"| plain triangulation of the same 2D (baseline, same run) | 3.7 mm | {med('tri'):.1f} mm | |\n"
        + f"| frames lost where ≥ 2 views see the body | 3 of 20 | **{int(med('lost'))} of {rows[0]['frames']}** | 0 |\n\n"
        + "Per limb keypoint (fit, mm): "
        + ", ".join(f"{n} {v:.1f}" for n, v in pj.items())
        + "\n"
    )


# camera sets for the estimator comparison: every camera, and two pairs about 85 and 70 degrees apart about the body
ESTIMATOR_CAMERA_SETS = (PANOPTIC_CAMERAS, ("00_12", "00_13"), ("00_03", "00_23"))


def bench_panoptic_estimator(repeats: int) -> str:
    """Issue 13's real-3D check: the default (the estimator's start and anchor) against ``--estimator none``."""
    lines = []
    for cameras in ESTIMATOR_CAMERA_SETS:
        scores = {"none": [], "default": []}
        notes = set()
        for seed in range(repeats):
            with tempfile.TemporaryDirectory() as tmp:
                work = Path(tmp)
                rig_path, kp_dir, gt, conf, fps = panoptic_capture(work, seed, cameras)
                for estimator in scores:
                    out = work / f"run-{estimator}"
                    run_panoptic(rig_path, kp_dir, fps, out, "--estimator", estimator)
                    fit = json.loads((out / "run.json").read_text())["stages"]["fit"]
                    if fit.get("estimator_skipped"):
                        notes.add(fit["estimator_skipped"])
                    elif estimator == "default" and fit["init"] != "estimator":
                        notes.add(f"the fit started from {fit['init']}")
                    scores[estimator].append(score_panoptic(out, gt, conf)["fit"])
        none, default = float(np.median(scores["none"])), float(np.median(scores["default"]))
        change = 100 * (default - none) / none
        target = "no worse" if len(cameras) > 2 else "better"
        met = default <= none + 0.05 if len(cameras) > 2 else default < none
        lines.append(
            f"| {len(cameras)}: {', '.join(cameras)} | {none:.1f} | **{default:.1f}** | {change:+.0f} % | {target}: "
            f"{'met' if met else '**missed**'} |" + (f" ({'; '.join(sorted(notes))})" if notes else "")
        )
    return (
        header(
            "Real 3D: CMU Panoptic body 2, the estimator against `--estimator none` (issue 13)",
            f"python bench/bench_real_fit.py --panoptic-estimator --repeats {repeats}",
        )
        + "- 20 frames, body 2's real 3D projected into the real HD cameras with 2 px noise, BODY_25B JSON through "
        + f"`mvcap run --keypoints` (default settings otherwise); fitted limb keypoints vs the real 3D, MPJPE mm, median over {repeats} noise seeds\n\n"
        + "| cameras | `--estimator none` | default (estimator) | change | target |\n|---|---|---|---|---|\n"
        + "\n".join(lines)
        + "\n"
    )


def pose2sim_demo() -> Path | None:
    spec = __import__("importlib.util").util.spec_from_file_location(
        "fetch", REPO / "scripts" / "fetch_pose2sim_demo.py"
    )
    mod = __import__("importlib.util").util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    root = mod.demo_root()
    return None if root is None else root / "Demo_SinglePerson"


def held_out_errors(rig, cam: str, points: np.ndarray, observed: np.ndarray, min_conf: float = 0.5) -> float:
    """Median px distance in camera ``cam`` between (T, K, 3) world points and (T, K, 3) observed u, v, confidence."""
    uv = rig[cam].project(np.nan_to_num(points))
    ok = np.isfinite(points).all(-1) & (observed[..., 2] >= min_conf)
    return float(np.median(np.linalg.norm(uv - observed[..., :2], axis=-1)[ok]))


def bench_pose2sim(repeats: int) -> str:
    from mvcap.calib.io import load_rig, save_rig
    from mvcap.detect.store import load_detections
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.fit.stage import stack_keypoints
    from mvcap.geometry.triangulation import Triangulation, dlt

    demo = pose2sim_demo()
    if demo is None:
        return "Pose2Sim demo skipped: run `python scripts/fetch_pose2sim_demo.py` first\n"
    calib = demo / "calibration" / "Calib.qca.txt"
    videos = sorted(str(p) for p in (demo / "videos").glob("*.mp4"))
    work = Path(os.environ.get("MVCAP_BENCH_WORK", Path(tempfile.gettempdir()) / "mvcap-bench-real"))
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    secs = []
    for r in range(repeats):  # the whole command, detector included; the result is deterministic
        t0 = time.perf_counter()
        summary = mvcap("run", *videos, "--calib", str(calib), "-o", str(work / f"run{r}"), "--export", "npz,trc")
        secs.append(time.perf_counter() - t0)
    run = work / "run0"
    res = load_smpl_npz(run / "smpl.npz")
    tri = Triangulation.load(run / "triangulation.npz")
    fps = res.mocap_framerate
    limbs = limb_indices(res.keypoint_names)
    raw_tri = tri.keypoints3d[..., :3]
    from mvcap.fit.filters import butterworth

    # leave one camera out
    rig = load_rig(calib)
    dets = load_detections(run, rig.names)
    repaired = stack_keypoints(rig, dets, tri)  # (T, V, K, 3), labels as the 4-camera triangulation repaired them
    raw = stack_keypoints(rig, dets)  # as detected
    loo = []
    for v, cam in enumerate(rig.names):
        others = [n for n in rig.names if n != cam]
        sub = work / f"loo_{cam}"
        (sub / "kp").mkdir(parents=True)
        for n in others:
            shutil.copy(run / "detections" / f"{n}.npz", sub / "kp" / f"{n}.npz")
        save_rig(rig.subset(others), sub / "rig.yaml")
        mvcap(
            "run",
            "--keypoints",
            str(sub / "kp"),
            "--calib",
            str(sub / "rig.yaml"),
            "-o",
            str(sub / "run"),
            "--export",
            "npz",
        )
        fit = load_smpl_npz(sub / "run" / "smpl.npz").model_keypoints
        idx = [rig.names.index(n) for n in others]
        obs = raw[:, idx]  # (T, 3, K, 3): the baseline sees the 3 cameras' detections as they are
        xy = np.stack(
            [rig[n].undistort_points(np.nan_to_num(obs[:, i, :, :2]), normalized=True) for i, n in enumerate(others)], 2
        )
        w = np.where(obs[..., 2] >= 0.3, obs[..., 2], 0.0).transpose(0, 2, 1)  # (T, K, 3)
        Rt = np.stack([np.hstack([rig[n].R, rig[n].t[:, None]]) for n in others])
        T, K = w.shape[:2]
        plain = dlt(Rt, xy.transpose(0, 1, 2, 3).reshape(T * K, 3, 2), w.reshape(T * K, 3)).reshape(T, K, 3)
        loo.append(
            (cam, held_out_errors(rig, cam, fit, repaired[:, v]), held_out_errors(rig, cam, plain, repaired[:, v]))
        )
    rows = "\n".join(f"| {c} | {a:.1f} | {b:.1f} | **{a / b:.2f}** |" for c, a, b in loo)
    up = json.loads((run / "run.json").read_text())["stages"]["fit"].get("up", {})
    return (
        header(
            "Real video: Pose2Sim's Demo_SinglePerson with mvcap's detector (issue 11)",
            f"python bench/bench_real_fit.py --pose2sim --repeats {repeats}",
        )
        + f"- 4 portrait phones 1080×1920 at 60 fps, {res.n_frames} frames, Qualisys calibration (Z-up); `mvcap run` with the default settings: "
        + f"median {np.median(secs):.1f} s for the whole command (detection included) over {repeats} runs\n\n"
        + "| measure | today (before issue 11) | now | target |\n|---|---|---|---|\n"
        + f"| jitter, limb keypoints (m/s²) | 140 | **{jitter(res.model_keypoints[:, limbs], fps):.1f}** | ≤ 10 (Pose2Sim's 6 Hz Butterworth: 8.7) |\n"
        + f"| same, plain triangulation / its 6 Hz Butterworth (same run) | 134.5 / 8.8 | {jitter(raw_tri[:, limbs], fps):.1f} / {jitter(butterworth(raw_tri[:, limbs], fps), fps):.1f} | |\n"
        + f"| limb bone-length std (mm) | 2.5 | **{bone_length_std_mm(res.model_keypoints, res.keypoint_names):.1f}** | ≤ 5 |\n"
        + f"| up axis | unknown | **{res.up_axis}** ({up.get('evidence', '')}) | +z |\n"
        + f"| left/right swaps repaired (view-frames, legs / upper body) | 32 whole-body | {summary['triangulation'].get('swaps_fixed_by_group')} | |\n"
        + f"| median reprojection error per camera (px) | 14.1 / 12.2 / 15.2 / 16.1 | {' / '.join(f'{x:.1f}' for x in np.nanmedian(res.reproj_error_px, 0))} | |\n\n"
        + "Leave one camera out: fit from the other 3 (`--keypoints` with their detections), project into the held-out camera, "
        + "median px from the detector's 2D there (confidence ≥ 0.5; that camera's labels repaired as the 4-camera run found them, alike for both); "
        + "baseline: a plain confidence-weighted DLT (confidence ≥ 0.3) of the same 3 cameras' detections as they are.\n\n"
        + "| held-out camera | fitted body px | plain DLT px | ratio (target ≤ 0.85) |\n|---|---|---|---|\n"
        + rows
        + "\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--panoptic", action="store_true")
    ap.add_argument("--pose2sim", action="store_true")
    ap.add_argument(
        "--panoptic-estimator",
        action="store_true",
        help="the estimator against --estimator none on Panoptic (issue 13)",
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    if not (args.panoptic or args.pose2sim or args.panoptic_estimator):
        args.panoptic = args.pose2sim = True
    if args.panoptic_estimator:
        if not PANOPTIC.is_dir():
            print(f"skipped Panoptic: {PANOPTIC} not found")
        else:
            emit(bench_panoptic_estimator(args.repeats), args.out)
    if args.panoptic:
        if not PANOPTIC.is_dir():
            print(f"skipped Panoptic: {PANOPTIC} not found")
        else:
            emit(bench_panoptic(args.repeats), args.out)
    if args.pose2sim:
        emit(bench_pose2sim(args.repeats), args.out)


if __name__ == "__main__":
    main()
