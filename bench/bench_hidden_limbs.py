"""Hidden limbs and the estimator's anchor (issue 32): the default (the estimator's start and anchor) against
``--estimator none`` where a limb has no 2D at all for a while.

Real (``--real``): Pose2Sim's single-person demo (the balancing trial, 4 portrait phones at 60 fps) from its
tracked OpenPose BODY_25B JSON, with the left knee, ankle, big toe, small toe and heel set to confidence 0 in
all 4 views for frames 20-79, through ``mvcap run --keypoints ... --keypoint-set body_25b --fps 60``. The
JSON left the Pose2Sim wheel after v0.9; it is in the history of github.com/perfanalytics/pose2sim (commit
7b11028, ``Pose2Sim/Demo/S00_Demo_Session/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/pose/``, the
same videos byte for byte): ``--from-git CLONE`` copies it out of a local clone into ``--openpose``
(default ``$MVCAP_DATA/pose2sim-openpose-7b11028``, outside the repository). Reference: a confidence-weighted
DLT (confidence >= 0.3) of the untouched 2D from all 4 cameras. Scored: the median distance of the fitted
hidden knee and ankle (``model_keypoints``) from the reference over frames 20-79, mm.

Synthetic (``--synthetic``): :func:`mvcap.synth.bodies.make_capture` ground truth (the default body model
walking (legs) or raising its arms (arm), 4-camera 1080p ring, 3 px noise, 5 % of joints missed, BODY_25B),
a leg, an arm or both legs hidden in every view for 0.5, 1 and 2 s, seen for 0.5 s before and after, at 30 fps;
the pipeline after detection as ``mvcap run`` runs it. Scored: MPJPE of the hidden limbs' SMPL joints
(knee, ankle, foot; elbow, wrist, hand) over the hidden frames, mm, median over seeds.

Usage: python bench/bench_hidden_limbs.py [--real] [--synthetic] [--seeds 3] [--limbs "left leg,left arm,both legs"]
       [--durations 0.5,1,2] [--threads 2] [--out bench/RESULTS.md]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mvcap.io.openpose import frame_number, read_frame, write_frame

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
GIT_COMMIT = "7b11028"
GIT_POSE = "Pose2Sim/Demo/S00_Demo_Session/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/pose"
HIDDEN_LEG = ("left_knee", "left_ankle", "left_big_toe", "left_small_toe", "left_heel")
WINDOW = (20, 80)


def data_root() -> Path:
    return Path(os.environ.get("MVCAP_DATA", Path.home() / ".cache" / "mvcap-data"))


def copy_from_git(clone: Path, dest: Path) -> None:
    """The demo's BODY_25B JSON (100 frames x 4 cameras) from a clone of perfanalytics/pose2sim into ``dest``/camNN_json/."""
    names = subprocess.run(
        ["git", "-C", str(clone), "ls-tree", "-r", "--name-only", GIT_COMMIT, GIT_POSE + "/"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for name in names:
        out = dest / Path(name).parent.name / Path(name).name
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(
            subprocess.run(
                ["git", "-C", str(clone), "show", f"{GIT_COMMIT}:{name}"], capture_output=True, check=True
            ).stdout
        )


def mvcap(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "mvcap.cli.main", *args, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"mvcap {' '.join(args)} failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout)


def blank(src: Path, dest: Path, hidden: list[int], frames: tuple[int, int]) -> None:
    """Copy OpenPose JSON folders, keypoints ``hidden`` set to 0 (u, v, confidence) in frames [a, b) of every file
    (rewritten by :mod:`mvcap.io.openpose`: the body keypoints as mvcap reads them, person entries in their order)."""
    for folder in sorted(p for p in src.iterdir() if p.is_dir()):
        (dest / folder.name).mkdir(parents=True)
        for f in sorted(folder.glob("*.json")):
            persons = read_frame(f)
            if frames[0] <= frame_number(f) < frames[1]:
                for kp in persons:
                    if kp is not None:
                        kp[hidden] = 0.0
            write_frame(dest / folder.name / f.name, persons)


def bench_real(openpose: Path, calib: Path, threads: int) -> str:
    from mvcap.calib.io import load_rig
    from mvcap.detect.store import load_detections
    from mvcap.export.smpl_npz import load_smpl_npz
    from mvcap.fit.stage import stack_keypoints
    from mvcap.geometry.triangulation import dlt
    from mvcap.skeletons import get_keypoint_set

    kset = get_keypoint_set("body_25b")
    hidden = [kset.index(n) for n in HIDDEN_LEG]
    common = ["--keypoint-set", "body_25b", "--fps", "60", "--calib", str(calib), "--threads", str(threads)]
    rows, times = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        mvcap("run", "--keypoints", str(openpose), *common, "-o", str(work / "ref"), "--until", "triangulate")
        rig = load_rig(calib)
        obs = stack_keypoints(rig, load_detections(work / "ref", rig.names))  # (T, V, K, 3), the untouched 2D
        xy = np.stack(
            [
                rig[n].undistort_points(np.nan_to_num(obs[:, i, :, :2]), normalized=True)
                for i, n in enumerate(rig.names)
            ],
            2,
        )
        w = np.where(obs[..., 2] >= 0.3, obs[..., 2], 0.0).transpose(0, 2, 1)
        Rt = np.stack([np.hstack([rig[n].R, rig[n].t[:, None]]) for n in rig.names])
        T, K = w.shape[:2]
        ref = dlt(Rt, xy.reshape(T * K, len(rig.names), 2), w.reshape(T * K, -1)).reshape(T, K, 3)
        blank(openpose, work / "kp", hidden, WINDOW)
        s = slice(*WINDOW)
        for est in ("none", "default"):
            t0 = time.perf_counter()
            summary = mvcap(
                "run",
                "--keypoints",
                str(work / "kp"),
                *common,
                "-o",
                str(work / est),
                "--export",
                "npz",
                "--estimator",
                est,
            )
            times[est] = time.perf_counter() - t0
            res = load_smpl_npz(work / est / "smpl.npz")
            err = 1000 * np.linalg.norm(res.model_keypoints - ref, axis=-1)
            fit = json.loads((work / est / "run.json").read_text())["stages"]["fit"]
            rows[est] = (
                float(np.median(err[s, kset.index("left_knee")])),
                float(np.median(err[s, kset.index("left_ankle")])),
                float(np.median(err[s, kset.index("right_knee")])),
                float(np.median(err[s, kset.index("right_ankle")])),
                summary.get("status"),
                fit.get("estimator_gate"),
            )
    gate = rows["default"][5] or {}
    lines = [
        header("Hidden limbs and the anchor, real clip (issue 32)", "python bench/bench_hidden_limbs.py --real"),
        "- Pose2Sim Demo_SinglePerson, OpenPose BODY_25B JSON (100 frames, 4 views, 60 fps); left knee, ankle, big toe, "
        "small toe and heel at confidence 0 in all 4 views for frames 20-79; reference: weighted DLT of the untouched 2D; "
        f"median over frames 20-79, mm; {times['default']:.0f} s per default run",
        "",
        "| run | hidden left knee | hidden left ankle | right knee (seen) | right ankle (seen) | status |",
        "|---|---|---|---|---|---|",
    ]
    for est, (lk, la, rk, ra, status, _) in rows.items():
        lines.append(
            f"| {'`--estimator none`' if est == 'none' else 'default (estimator start + gated anchor)'} | {lk:.0f} | {la:.0f} | "
            f"{rk:.0f} | {ra:.0f} | {status} |"
        )
    lines.append("")
    lines.append(f"Gate (run.json `stages.fit.estimator_gate`): {json.dumps(gate)}")
    return "\n".join(lines) + "\n"


LIMBS = {
    "left leg": (
        ("left_knee", "left_ankle", "left_big_toe", "left_small_toe", "left_heel"),
        ("left_knee", "left_ankle", "left_foot"),
        "gait",
    ),
    "left arm": (("left_elbow", "left_wrist"), ("left_elbow", "left_wrist", "left_hand"), "arm_raise"),
    "both legs": (
        (
            "left_knee",
            "left_ankle",
            "left_big_toe",
            "left_small_toe",
            "left_heel",
            "right_knee",
            "right_ankle",
            "right_big_toe",
            "right_small_toe",
            "right_heel",
        ),
        ("left_knee", "left_ankle", "left_foot", "right_knee", "right_ankle", "right_foot"),
        "gait",
    ),
}
DURATIONS = (0.5, 1.0, 2.0)


def bench_synthetic(
    seeds: int, margin_s: float = 0.5, fps: float = 30.0, limbs=tuple(LIMBS), durations=DURATIONS
) -> str:
    from mvcap.body import BodyModel
    from mvcap.body.priors import load_pose_prior
    from mvcap.estimator.inference import load_estimator
    from mvcap.fit.refine import RefineConfig
    from mvcap.fit.stage import SequenceFitSettings, body_joints
    from mvcap.skeletons import SMPL24, get_keypoint_set
    from mvcap.synth.bodies import make_capture
    from mvcap.synth.keypoints import DetectorNoise
    from mvcap.synth.keypoints import hide_keypoints
    from mvcap.synth.rigs import ring_rig

    from bench_estimator_hard import fit_none_and_default

    model = BodyModel.load()
    prior = load_pose_prior()
    estimator = load_estimator("default")
    kset = get_keypoint_set("body25b")
    rows, t0 = [], time.perf_counter()
    for limb in limbs:
        keypoints, joints, motion = LIMBS[limb]
        hide = [kset.index(n) for n in keypoints]
        jsel = [SMPL24.index(n) for n in joints]
        for dur in durations:
            n = int(round(dur * fps))
            T = n + 2 * int(round(margin_s * fps))
            span = slice((T - n) // 2, (T - n) // 2 + n)
            scores = {"none": [], "default": [], "estimate": []}
            gated = []
            for seed in range(seeds):
                rig = ring_rig(4, size=(1920, 1080), f=1400.0)
                cap = make_capture(
                    model, rig, T, fps, motion, "body25b", noise=DetectorNoise(px=3.0, miss_rate=0.05), seed=seed
                )
                dets = hide_keypoints(cap.detections, span, hide)
                a, b, est = fit_none_and_default(
                    model, prior, estimator, rig, dets, SequenceFitSettings(RefineConfig(), fps=fps)
                )
                truth = cap.joints[span][:, jsel]
                for key, params in (("none", a.params), ("default", b.params), ("estimate", est.params)):
                    scores[key].append(
                        1000 * float(np.linalg.norm(body_joints(model, params)[span][:, jsel] - truth, axis=-1).mean())
                    )
                gated.append(b.estimator_gate["joint_frames_gated"] / max(b.estimator_gate["joint_frames_weak"], 1))
                print(
                    f"  seed {seed}: none {scores['none'][-1]:.1f}, default {scores['default'][-1]:.1f}, estimate {scores['estimate'][-1]:.1f}; "
                    f"gate {b.estimator_gate}",
                    file=sys.stderr,
                    flush=True,
                )
            med = {k: float(np.median(v)) for k, v in scores.items()}
            worse = sum(d > n_ + 0.05 for d, n_ in zip(scores["default"], scores["none"]))
            rows.append((limb, dur, med["none"], med["default"], med["estimate"], float(np.median(gated)), worse))
            print(
                f"{limb} {dur:g} s: none {med['none']:.1f}, default {med['default']:.1f}, estimate alone {med['estimate']:.1f} mm; "
                f"gated {100 * np.median(gated):.0f} %; seeds worse {worse}/{seeds}",
                file=sys.stderr,
                flush=True,
            )
    lines = [
        header(
            "Hidden limbs and the anchor, synthetic ground truth (issue 32)",
            f"python bench/bench_hidden_limbs.py --synthetic --seeds {seeds}",
        ),
        f"- make_capture ground truth at {fps:g} fps, 4-camera 1080p ring, 3 px noise, 5 % missed, BODY_25B; the limb's "
        f"keypoints at confidence 0 in every view for 0.5 / 1 / 2 s, with {margin_s:g} s seen before and after; MPJPE of the limb's SMPL joints over those frames, mm, "
        f"median over seeds 0-{seeds - 1}; {time.perf_counter() - t0:.0f} s in all",
        "",
        "| hidden | for | `--estimator none` | default | change | estimator alone | weak joint-frames gated | seeds where default > none |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {limb} | {dur:g} s | {n:.1f} | **{d:.1f}** | {100 * (d / n - 1):+.0f} % | {e:.1f} | {100 * g:.0f} % | {w}/{seeds} |"
        for limb, dur, n, d, e, g, w in rows
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--real", action="store_true")
    ap.add_argument("--synthetic", action="store_true")
    ap.add_argument("--openpose", type=Path, default=data_root() / "pose2sim-openpose-7b11028")
    ap.add_argument(
        "--from-git", type=Path, default=None, help="a clone of perfanalytics/pose2sim to copy the demo's JSON from"
    )
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--limbs", default=",".join(LIMBS))
    ap.add_argument("--durations", default=",".join(f"{d:g}" for d in DURATIONS))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    if not (args.real or args.synthetic):
        args.real = args.synthetic = True
    if args.real:
        if args.from_git is not None and not args.openpose.is_dir():
            copy_from_git(args.from_git, args.openpose)
        spec = __import__("importlib.util").util.spec_from_file_location(
            "fetch", REPO / "scripts" / "fetch_pose2sim_demo.py"
        )
        fetch = __import__("importlib.util").util.module_from_spec(spec)
        spec.loader.exec_module(fetch)
        root = fetch.demo_root()
        if root is None or not args.openpose.is_dir():
            print(
                f"skipped the real clip: need Pose2Sim's demo (scripts/fetch_pose2sim_demo.py) and its BODY_25B JSON in {args.openpose} (--from-git)"
            )
        else:
            emit(
                bench_real(args.openpose, root / "Demo_SinglePerson" / "calibration" / "Calib.qca.txt", args.threads),
                args.out,
            )
    if args.synthetic:
        emit(
            bench_synthetic(
                args.seeds, limbs=args.limbs.split(","), durations=[float(d) for d in args.durations.split(",")]
            ),
            args.out,
        )


if __name__ == "__main__":
    main()
