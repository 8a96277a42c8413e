"""``mvcap synth``: render a synthetic multi-camera capture with known ground truth."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress, settings_command
from mvcap.errors import MvcapInputError


@dataclass(frozen=True)
class SynthOptions:
    """``mvcap synth``'s argument and options (each field's default is its typer declaration)."""

    out: Path = typer.Argument(..., help="Folder to write: CAM.mp4 per camera, rig.yaml, gt_smpl.npz.")
    cameras: int = typer.Option(4, "--cameras", min=2, help="Number of cameras on the ring.")
    seconds: float = typer.Option(4.0, "--seconds", help="Length of the capture.")
    fps: float = opt.fps("25", "Frame rate of every camera", 25.0)
    size: str = typer.Option("640x360", "--size", help="Image size WIDTHxHEIGHT.")
    motion: str = typer.Option(
        "mix",
        "--motion",
        help="mix (walk, squat, arm raise), walk (a straight walk with its true contacts and gait events: "
        "gt_gait.npz, gt_events.csv, for mvcap gait and mvcap eval), gait (in a circle), squat or arm_raise.",
    )
    walk_speed: float = typer.Option(1.0, "--walk-speed", min=0.3, max=2.0, help="--motion walk: speed, m/s.")
    cadence: float = typer.Option(
        105.0, "--cadence", min=60.0, max=150.0, help="--motion walk: cadence, steps per minute."
    )
    offsets: bool = typer.Option(
        True, "--offsets/--no-offsets", help="Cameras start recording at different times (recorded in rig.yaml)."
    )
    seed: int = typer.Option(0, "--seed", help="Random seed (body shape, rig, texture).")
    people: int = typer.Option(
        1,
        "--people",
        min=1,
        help="People in view: more than one walk crossing paths; writes each one's ground truth (people/P/gt_smpl.npz) and everyone's 2D as OpenPose JSON (keypoints/CAM/), for mvcap run --keypoints.",
    )
    body_model: Path = opt.body_model()
    board_capture: bool = typer.Option(
        False,
        "--board-capture",
        help="Render a calibration board moving through the volume instead of a body: CAM.mp4, rig.yaml (the true cameras) and board.json (the true board poses).",
    )
    board_spec: str = typer.Option(
        "charuco:7x5:120mm:90mm:DICT_4X4_50",
        "--board-spec",
        help="The board --board-capture renders (see 'mvcap calib intrinsics --help').",
    )
    gt_angles: bool = typer.Option(
        True,
        "--gt-angles/--no-gt-angles",
        help="Also write the true joint angles in OpenSim's coordinates: the true body's anatomical markers through "
        "mvcap opensim's scaling and IK (gt_opensim/, gt_joint_angles.mot; needs OpenSim, else a note).",
    )
    as_json: bool = opt.as_json()


@settings_command(SynthOptions)
def synth(given: SynthOptions) -> None:
    """A body doing everyday motions in a room, seen by calibrated cameras, with its ground truth (or, with --board-capture, a calibration board)."""
    from mvcap.body import BodyModel
    from mvcap.synth.capture import SynthConfig, make_rig, synthesize

    out, cameras, seconds, fps, size = given.out, given.cameras, given.seconds, given.fps, given.size
    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise MvcapInputError(f"--size {size!r}: expected WIDTHxHEIGHT, e.g. 640x360") from None
    if w < 64 or h < 64 or w % 2 or h % 2:
        raise MvcapInputError(f"--size {size}: expected even width and height of at least 64 px")
    config = SynthConfig(
        cameras=cameras,
        seconds=seconds,
        fps=fps,
        size=(w, h),
        motion=given.motion,
        offsets=given.offsets,
        seed=given.seed,
        people=given.people,
        walk_speed=given.walk_speed,
        cadence=given.cadence,
    )
    if given.motion == "walk" and seconds * given.cadence / 60 < 6:
        log(f"note: {seconds:g} s at {given.cadence:g} steps/min is fewer than 6 steps (a gait trial has at least 6)")
    if given.board_capture:
        from mvcap.synth.board import BoardSynthConfig, synthesize_board

        bconf = BoardSynthConfig(
            cameras=cameras, seconds=seconds, fps=fps, size=(w, h), board=given.board_spec, seed=given.seed
        )
        n = int(round(seconds * fps)) * cameras
        with progress("rendering the board", n, "view-frames") as bar:
            summary = synthesize_board(out, make_rig(config), bconf, bar.advance)
        log(f"wrote {summary['frames']} frames x {cameras} cameras of {summary['board']} to {out}")
        if given.as_json:
            print_json(summary)
        return
    model = BodyModel.load(given.body_model)
    frames = int(round(seconds * fps)) * cameras
    with progress("rendering", frames, "view-frames") as bar:
        summary = synthesize(out, model, config, bar.advance)
    who = f" of {given.people} people (their 2D in {summary['keypoints']})" if given.people > 1 else ""
    log(f"wrote {summary['frames']} frames x {cameras} cameras{who} to {out}")
    if "gait_truth" in summary:
        log(f"wrote the true contacts and {summary['gait_truth']['events']} gait events: gt_gait.npz, gt_events.csv")
    if given.gt_angles:
        summary["gt_angles"] = _true_angles(out, given.body_model)
    if given.as_json:
        print_json(summary)


def _true_angles(out: Path, body_model: Path | None) -> str | None:
    """Write OUT/gt_opensim/ and OUT/gt_joint_angles.mot (:mod:`mvcap.synth.truth`); None, with a note, without OpenSim."""
    from mvcap.opensim import GT_ANGLES
    from mvcap.synth.truth import opensim_missing, write_true_angles

    why = opensim_missing()
    if why is not None:
        log(f"note: {GT_ANGLES} not written: {why}")
        return None
    log("opensim: the true joint angles (the true body's anatomical markers through mvcap opensim's scaling and IK)")
    written = write_true_angles(out, body_model, log)
    log(f"wrote {written['gt_angles']} ({written['frames']} frames) and {written['gt_opensim']}/")
    return written["gt_angles"]
