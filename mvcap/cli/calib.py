"""``mvcap calib show|convert|intrinsics|extrinsics|refine|from-person``: inspect, convert and make calibrations."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from mvcap.calib.boards import BOARD_SPEC_HELP
from mvcap.calib.formats import FORMAT_NAMES
from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, progress, settings_command
from mvcap.errors import MvcapInputError

app = typer.Typer(
    help="Inspect camera calibrations, convert between formats ("
    + ", ".join(FORMAT_NAMES)
    + ") and make them: from a board, from the person, refined on the person.",
    no_args_is_help=True,
    rich_markup_mode=None,
)

_FORMAT_HELP = "Calibration format: " + ", ".join(FORMAT_NAMES) + " (default: recognised from the content)."
_UNITS_OVERRIDING = "the format's convention (and a rig.yaml's 'units')"
_CHECKS = "an implausible calibration (wrong units, focal lengths, cameras facing away from each other)"
_INTR_CHECKS = (
    "intrinsics whose focal length cannot belong to its image size (R and t are ignored, so no other check applies)"
)


def _settings_command(name: str, settings_type: type):
    """Register ``run(settings)`` as the group's command ``name`` whose options are ``settings_type``'s fields
    (:func:`mvcap.cli.common.settings_command`, with the command class that builds the settings)."""

    def register(run):
        command = settings_command(settings_type)(run)
        app.command(name, cls=command.command_class)(command)
        return command

    return register


def rig_summary(rig) -> dict:
    """The JSON form of ``calib show``: cameras, distances (m), warnings, notes."""
    cams = []
    for c in rig:
        cams.append(
            {
                "name": c.name,
                "size": list(c.size),
                "fx": float(c.K[0, 0]),
                "fy": float(c.K[1, 1]),
                "cx": float(c.K[0, 2]),
                "cy": float(c.K[1, 2]),
                "skew": float(c.K[0, 1]),
                "model": "fisheye" if c.fisheye else "pinhole",
                "dist": c.dist.tolist(),
                "center_m": c.center.tolist(),
                "view_direction": c.view_direction.tolist(),
                "time_offset_s": c.time_offset,
                "video": c.video,
                "K": c.K.tolist(),
                "R": c.R.tolist(),
                "t_m": c.t.tolist(),
            }
        )
    return {
        "file": rig.source,
        "format": rig.format,
        "cameras": cams,
        "camera_names": rig.names,
        "distances_m": rig.distances().tolist(),
        "warnings": rig.warnings(),
        "notes": list(rig.notes),
    }


def _vec(v, fmt: str = "{:+.3f}") -> str:
    return "(" + ", ".join(fmt.format(x) for x in v) + ")"


@app.command("show")
def show(
    file: Path = typer.Argument(..., help="Calibration file (or EasyMocap folder)."),
    format: Optional[str] = typer.Option(None, "--format", "-f", help=_FORMAT_HELP),
    units: Optional[str] = opt.units(_UNITS_OVERRIDING),
    calib_checks: bool = opt.calib_checks(_CHECKS),
    json_: bool = opt.as_json("one JSON object (not tables)"),
) -> None:
    """Show the cameras of a calibration, their distances and any implausible values.

    An implausible calibration is shown, then refused (exit 2) as every command
    that uses it would refuse it, unless --no-calib-checks."""
    import numpy as np

    from mvcap.calib.io import format_module, load_rig
    from mvcap.calib.sanity import calibration_problems, check_rig

    rig = load_rig(file, format=format, units=units, checks=False)
    # a file of intrinsics only is shown as such (it is what 'calib extrinsics --intrinsics' takes), not refused
    extrinsics = rig.has_extrinsics
    problems = calibration_problems(rig, extrinsics)
    if json_:
        check_rig(rig, calib_checks, extrinsics)  # refused: the error object (with the problems) is the one JSON object
        print_json({**rig_summary(rig), "intrinsics_only": not extrinsics, "problems": problems})
        return
    out = Console(highlight=False)
    title = Text(
        f"{file}  ({format_module(rig.format).TITLE}, {len(rig)} cameras{', intrinsics only' if not extrinsics else ''})"
    )
    table = Table(title=title, title_justify="left")
    for col in ("camera", "size", "fx / fy", "principal point", "distortion", "centre (m)", "viewing direction"):
        table.add_column(col)
    for c in rig:
        dist = "none" if not np.any(c.dist) else " ".join(f"{d:.3g}" for d in c.dist)
        if c.fisheye:
            dist = "fisheye " + dist
        table.add_row(
            Text(c.name),
            f"{c.width}x{c.height}",
            f"{c.K[0, 0]:.1f} / {c.K[1, 1]:.1f}",
            f"({c.K[0, 2]:.1f}, {c.K[1, 2]:.1f})",
            dist,
            _vec(c.center, "{:+.3f}"),
            _vec(c.view_direction, "{:+.2f}"),
        )
    out.print(table)
    if len(rig) > 1 and extrinsics:
        d = rig.distances()
        dt = Table(title="distances between camera centres (m)", title_justify="left")
        dt.add_column("")
        for n in rig.names:
            dt.add_column(Text(n), justify="right")
        for i, n in enumerate(rig.names):
            dt.add_row(Text(n), *("" if i == j else f"{d[i, j]:.3f}" for j in range(len(rig))))
        out.print(dt)
    for note in rig.notes:
        out.print(f"note: {note}", markup=False)
    if not extrinsics:
        out.print(
            "note: intrinsics only (no camera positions): pass it as --intrinsics to 'mvcap calib extrinsics' or "
            "'mvcap calib from-person'; it cannot be a run's --calib",
            markup=False,
            soft_wrap=True,
        )
    warnings = rig.warnings()
    for w in warnings:
        out.print(f"[yellow]warning:[/] {escape(w)}", soft_wrap=True)
    for p in problems:
        out.print(f"[red]implausible:[/] {escape(p)}", soft_wrap=True)
    if not warnings and not problems:
        out.print("no warnings")
    check_rig(rig, calib_checks, extrinsics)


@app.command("convert")
def convert(
    src: Path = typer.Argument(..., metavar="IN", help="Calibration to read (file or EasyMocap folder)."),
    dst: Path = typer.Argument(
        ..., metavar="OUT", help="Where to write; the extension picks the format unless --format is given."
    ),
    format: Optional[str] = typer.Option(
        None,
        "--format",
        "-f",
        help="Output format: "
        + ", ".join(FORMAT_NAMES)
        + " (default: from OUT: .yaml rig, .toml, .json panoptic, .qca.txt, folder or intri.yml easymocap).",
    ),
    from_: Optional[str] = typer.Option(None, "--from", help="Input format (default: recognised from the content)."),
    units: Optional[str] = opt.units(_UNITS_OVERRIDING),
    calib_checks: bool = opt.calib_checks(_CHECKS),
    json_: bool = opt.as_json("one JSON object"),
) -> None:
    """Convert a calibration to another format (written atomically, in metres)."""
    from mvcap.calib.io import format_module, load_rig, output_format_for, save_rig

    from mvcap.calib.sanity import check_rig

    rig = load_rig(src, format=from_, units=units, checks=False)
    check_rig(rig, calib_checks, rig.has_extrinsics)  # a file of intrinsics only converts as such
    fmt = format_module(format).NAME if format else output_format_for(dst)
    notes = save_rig(rig, dst, format=fmt)
    for n in [*rig.notes, *notes]:
        log(f"note: {n}")
    for w in rig.warnings():
        log(f"warning: {w}")
    log(f"wrote {len(rig)} cameras to {dst} ({format_module(fmt).TITLE})")
    if json_:
        print_json(
            {
                "input": str(src),
                "input_format": rig.format,
                "output": str(dst),
                "output_format": fmt,
                "cameras": rig.names,
                "notes": [*rig.notes, *notes],
            }
        )


# --------------------------------------------------------------------------- making a calibration

_BOARD_HELP = "Board: " + BOARD_SPEC_HELP + "; lengths need a unit: mm, cm or m."


def _camera_name(path: Path) -> str:
    """int_cam01_img -> cam01; cam01.mp4 -> cam01."""
    stem = path.stem if path.is_file() else path.name
    for pre in ("int_", "intrinsics_", "ext_"):
        if stem.lower().startswith(pre):
            stem = stem[len(pre) :]
    for suf in ("_img", "_images", "_int", "_ext"):
        if stem.lower().endswith(suf):
            stem = stem[: -len(suf)]
    return stem or path.name


def _intrinsics_groups(inputs: list[Path], name: Optional[str]) -> list[tuple[str, list[Path]]]:
    """Each folder or video is one camera; loose images together are one camera."""
    from mvcap.calib.intrinsics import VIDEO_SUFFIXES, expand_inputs

    if name is not None and (not name.strip() or any(ch in name for ch in "/\\")):
        raise MvcapInputError(
            f"--name {name[:60]!r}: expected a camera name without '/' or '\\' (it names the coverage picture too)"
        )
    groups: list[tuple[str, list[Path]]] = []
    loose: list[Path] = []
    for p in inputs:
        if p.is_dir() or p.suffix.lower() in VIDEO_SUFFIXES:
            groups.append((_camera_name(p), expand_inputs([p])))
        else:
            loose.extend(expand_inputs([p]))
    if loose:
        groups.append((name or _camera_name(loose[0].parent), loose))
    if name and len(groups) == 1:
        groups = [(name, groups[0][1])]
    elif name and len(groups) > 1:
        raise MvcapInputError(
            f"--name {name}: given, but the inputs make {len(groups)} cameras ({', '.join(g for g, _ in groups)}); drop --name"
        )
    seen = set()
    for g, _ in groups:
        if g in seen:
            raise MvcapInputError(f"two inputs give the camera name '{g}'; put each camera's images in its own folder")
        seen.add(g)
    return groups


@dataclass(frozen=True)
class IntrinsicsOptions:
    """``mvcap calib intrinsics``'s arguments and options (each field's default is its declaration)."""

    inputs: list[Path] = typer.Argument(
        ...,
        metavar="IMAGES_OR_VIDEO...",
        help="Images, folders of images or videos of the board. Each folder or video is one camera (named after it); loose images are one camera.",
    )
    board: str = typer.Option(..., "--board", help=_BOARD_HELP)
    out: Path = opt.out(
        ...,
        "Calibration to write (rig.yaml by default; any writable format); R = I, t = 0, marked intrinsics_only: the --intrinsics of 'calib extrinsics' and 'calib from-person'.",
    )
    model: str = typer.Option(
        "opencv5", "--model", help="Distortion model: opencv5 (k1 k2 p1 p2 k3), opencv8 (rational) or fisheye."
    )
    name: Optional[str] = typer.Option(
        None, "--name", help="Camera name (default: the folder or video name, without int_/_img)."
    )
    max_frames: int = typer.Option(
        40, "--max-frames", min=3, help="Views kept from a video: well spread over the image, sharp."
    )
    fix_aspect: bool = typer.Option(False, "--fix-aspect", help="Hold fx/fy at 1 (square pixels).")
    coverage: Optional[Path] = typer.Option(
        None,
        "--coverage",
        help="Folder for the coverage pictures (default: next to OUT, as OUT_STEM.CAM.coverage.png).",
    )
    as_json: bool = opt.as_json("one JSON object")


@_settings_command("intrinsics", IntrinsicsOptions)
def intrinsics_cmd(o: IntrinsicsOptions) -> None:
    """Intrinsics (K and distortion) of each camera from images or a video of a checkerboard or ChArUco board."""
    from mvcap.calib.camera import Rig
    from mvcap.calib.io import save_rig

    import cv2

    from mvcap.calib.boards import Board
    from mvcap.calib.intrinsics import MODELS, board_views, calibrate_intrinsics, coverage_image

    b = Board.parse(o.board)
    if o.model not in MODELS:  # before the search for the board, which takes a while
        raise MvcapInputError(f"--model {o.model[:40]!r}: expected one of {', '.join(MODELS)}")
    groups = _intrinsics_groups(o.inputs, o.name)
    out = o.out
    cams, results = [], []
    out_table = Console(stderr=True, highlight=False)
    for cam_name, files in groups:
        with progress(f"{cam_name}: looking for the board", None, "images") as bar:
            views = board_views(b, files, o.max_frames, bar.advance)
        res = calibrate_intrinsics(b, views, cam_name, model=o.model, fix_aspect=o.fix_aspect)
        cams.append(res.camera)
        results.append(res)
        table = Table(
            title=Text(
                f"{cam_name}: {len(res.per_image)} views, RMS {res.rms_px:.3f} px, fx {res.camera.K[0, 0]:.1f}, fy {res.camera.K[1, 1]:.1f}, coverage {100 * res.coverage:.0f} %"
            ),
            title_justify="left",
        )
        for col in ("image", "corners", "RMS px"):
            table.add_column(col)
        for label, n, e in res.per_image:
            table.add_row(Text(label), str(n), f"{e:.3f}")
        out_table.print(table)
        if res.missed:
            log(
                f"{cam_name}: board not found in {len(res.missed)} image(s): {', '.join(res.missed[:20])}{' ...' if len(res.missed) > 20 else ''}"
            )
        if res.rejected:
            log(f"{cam_name}: left out for a large error: {', '.join(res.rejected)}")
        if res.coverage < 0.4:
            log(
                f"warning: {cam_name}: the corners cover {100 * res.coverage:.0f} % of the image; show the board near the edges and corners too, or the distortion is guessed there"
            )
        cdir = o.coverage or out.parent
        cdir.mkdir(parents=True, exist_ok=True)
        cpath = cdir / f"{out.name.split('.')[0]}.{cam_name}.coverage.png"
        cv2.imwrite(
            str(cpath),
            cv2.cvtColor(
                coverage_image(
                    res.camera.size, [v for v in views if v.detection is not None and v.label not in res.rejected]
                ),
                cv2.COLOR_RGB2BGR,
            ),
        )
        log(f"{cam_name}: coverage picture {cpath}")
    rig = Rig(
        tuple(cams),
        source=str(out),
        format="rig",
        notes=(f"intrinsics from {b.spec} by 'mvcap calib intrinsics'; no extrinsics (R = I, t = 0)",),
        intrinsics_only=True,
    )
    notes = save_rig(rig, out)
    for n in notes:
        log(f"note: {n}")
    log(f"wrote {len(cams)} camera(s) to {out}")
    if o.as_json:
        print_json({"output": str(out), "board": b.spec, "cameras": [r.summary() for r in results]})


def _match_to(names: list[str], paths: list[Path], what: str) -> list[tuple[str, Path]]:
    from mvcap.calib.matching import normalise_name

    by = {normalise_name(n): n for n in names}
    out = []
    for p in paths:
        stem = _camera_name(p)
        n = stem if stem in names else by.get(normalise_name(stem))
        if n is None:
            raise MvcapInputError(
                f"{p}: no camera named like '{stem}' in {what} (cameras: {', '.join(names)}); rename the file after its camera"
            )
        out.append((n, p))
    return out


def _per_camera_table(title: str, rows: dict, cols: list[tuple[str, str]]) -> None:
    t = Table(title=title, title_justify="left")
    t.add_column("camera")
    for c, _ in cols:
        t.add_column(c, justify="right")
    for n, r in rows.items():
        t.add_row(
            Text(n),
            *("-" if r.get(k) is None else (f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k])) for _, k in cols),
        )
    Console(stderr=True, highlight=False).print(t)


@app.command("extrinsics")
def extrinsics_cmd(
    videos: list[Path] = typer.Argument(
        ..., help="One synchronised video (or folder of images in frame order) per camera, named after the camera."
    ),
    board: str = typer.Option(..., "--board", help=_BOARD_HELP),
    intrinsics: Path = opt.intrinsics(),
    out: Path = opt.out(..., "Calibration to write (rig.yaml by default)."),
    origin: str = typer.Option(
        "board",
        "--origin",
        help="World frame: board (the board in the frame most cameras saw), frame:N (the board in frame N) or a camera name.",
    ),
    step: int = typer.Option(1, "--step", min=1, help="Use every N-th frame."),
    calib_checks: bool = opt.calib_checks(_INTR_CHECKS),
    as_json: bool = opt.as_json("one JSON object"),
) -> None:
    """Extrinsics of a rig from a board seen by several cameras at once: pairwise poses chained over the view graph, then a bundle adjustment."""
    from mvcap.calib.io import load_intrinsics, save_rig

    from mvcap.calib.boards import Board
    from mvcap.calib.extrinsics import calibrate_extrinsics, detect_in_videos

    b = Board.parse(board)
    intr = load_intrinsics(intrinsics, calib_checks)
    if len(videos) < 2:
        raise MvcapInputError(
            f"extrinsics need at least 2 cameras (got {len(videos)} video); pass one synchronised video per camera"
        )
    for v in videos:
        if not v.exists():
            raise MvcapInputError(
                f"{v}: file or folder not found (expected one synchronised video, or folder of images, per camera)"
            )
    pairs = _match_to(intr.names, videos, str(intrinsics))
    if origin != "board" and not origin.startswith("frame:") and origin not in [n for n, _ in pairs]:
        raise MvcapInputError(
            f"--origin {origin[:60]!r}: expected board, frame:N or one of the cameras given ({', '.join(n for n, _ in pairs)})"
        )
    if origin.startswith("frame:") and not origin[6:].strip().isdecimal():
        raise MvcapInputError(f"--origin {origin[:60]!r}: expected frame:N with N a frame index (0, 1, ...)")
    with progress("looking for the board", None, "frames") as bar:
        dets = detect_in_videos(b, {n: str(p) for n, p in pairs}, step, bar.advance)
    for n, d in dets.items():
        log(f"{n}: board in {len(d)} frames")
    if not any(dets.values()):
        raise MvcapInputError(
            f"the board ({b.spec}) was not found in any frame of any video; check --board: the size, the square count ({'inner corners' if b.kind == 'checker' else 'squares'}) and the dictionary"
        )
    res = calibrate_extrinsics(b, [intr[n] for n, _ in pairs], dets, origin=origin)
    _per_camera_table(
        f"reprojection error per camera (world: {res.world}, metres)",
        res.per_camera,
        [("frames", "frames"), ("corners", "corners"), ("median px", "median_px"), ("RMS px", "rms_px")],
    )
    if res.dropped:
        log(
            f"left out {len(res.dropped)} view(s) with a gross error: "
            + ", ".join(f"{c}#{f}" for c, f in res.dropped[:20])
        )
    if res.relabelled:
        log(
            f"{res.relabelled} view(s) of the symmetric board had their corners numbered from the other end (or turned); relabelled to agree"
        )
    for w in res.warnings:
        log(f"warning: {w}")
    notes = save_rig(res.rig.__class__(res.rig.cameras, source=str(out), notes=res.rig.notes), out)
    for n in notes:
        log(f"note: {n}")
    log(f"wrote {len(res.rig)} cameras to {out}")
    if as_json:
        print_json({"output": str(out), "board": b.spec, **res.summary()})


def _min_motion(default: float, where: str = ""):
    """``--min-motion METRES``: the least pelvis motion (``where``: over which frames) 'calib refine' and 'calib
    from-person' accept."""
    return typer.Option(default, "--min-motion", help=f"Refuse when the pelvis moves less than this (metres){where}.")


@dataclass(frozen=True)
class RefineOptions:
    """``mvcap calib refine``'s arguments and options (each field's default is its declaration)."""

    run: Path = typer.Argument(
        ..., help="A finished run (mvcap run or mvcap detect): RUN/run.json and RUN/detections/*.npz."
    )
    out: Optional[Path] = opt.out(None, "Refined calibration to write (default: RUN/calib_refined.yaml).")
    refine_intrinsics: str = typer.Option(
        "none",
        "--refine-intrinsics",
        help="Also refine intrinsics: none, focal (fx, fy) or all (fx, fy, cx, cy, k1, k2).",
    )
    holdout: float = typer.Option(
        0.5, "--holdout", help="Share of the frames, at the end, kept out of the adjustment to measure it."
    )
    joints: str = typer.Option(
        "body",
        "--joints",
        help="Keypoints to adjust on: body (shoulders, elbows, wrists, hips, knees, ankles, heels, feet), all, or comma-separated names.",
    )
    min_motion: float = _min_motion(0.25, " in the fit frames")
    min_confidence: float = typer.Option(
        0.5, "--min-confidence", help="2D keypoints below this confidence are not used."
    )
    max_move: float = typer.Option(
        0.05,
        "--max-move",
        min=0.0,
        help="Refuse (write nothing) when a camera's centre would move more than this (metres).",
    )
    max_turn: float = typer.Option(
        2.0, "--max-turn", min=0.0, help="Refuse (write nothing) when a camera would turn more than this (degrees)."
    )
    as_json: bool = opt.as_json("one JSON object")


@_settings_command("refine", RefineOptions)
def refine_cmd(o: RefineOptions) -> None:
    """Bundle adjustment of a run's calibration on the person's 2D keypoints; keeps the original world frame and scale.

    A nearly right rig is corrected; a correction beyond --max-move / --max-turn is refused."""
    from mvcap.calib.camera import Rig
    from mvcap.calib.io import save_rig

    from mvcap.detect.store import load_detections
    from mvcap.selfcal.refine import BODY_KEYPOINTS, RefineSettings, refine_rig, rig_from_run

    run, joints = o.run, o.joints
    rig = rig_from_run(run)
    dets = load_detections(run, [n for n in rig.names if (run / "detections" / f"{n}.npz").exists()])
    kp = (
        BODY_KEYPOINTS
        if joints == "body"
        else (None if joints == "all" else tuple(k.strip() for k in joints.split(",") if k.strip()))
    )
    settings = RefineSettings(
        intrinsics=o.refine_intrinsics,
        holdout=o.holdout,
        keypoints=kp,
        min_motion_m=o.min_motion,
        min_confidence=o.min_confidence,
        max_move_m=o.max_move,
        max_turn_deg=o.max_turn,
    )
    res = refine_rig(rig, dets, settings)
    rows = {
        n: {
            "before": res.before[n],
            "after": res.after[n],
            "moved_mm": 1000 * res.moves[n][0],
            "turned_deg": res.moves[n][1],
        }
        for n in res.rig.names
    }
    a, b = res.held_frames
    _per_camera_table(
        f"median reprojection error on held-out frames {a}-{b - 1} (px)",
        rows,
        [("before", "before"), ("after", "after"), ("centre moved mm", "moved_mm"), ("turned °", "turned_deg")],
    )
    drop = 1 - res.median_after / res.median_before if res.median_before > 0 else 0.0
    log(
        f"held-out median: {res.median_before:.2f} -> {res.median_after:.2f} px ({100 * drop:.0f} % lower); fit frames 0-{res.fit_frames[1] - 1}: {res.fit_before_px:.2f} -> {res.fit_after_px:.2f} px"
    )
    if res.median_after > res.median_before:
        log("warning: the refined rig explains the held-out frames worse than the original; keep the original")
    dst = o.out or (run / "calib_refined.yaml")
    save_rig(Rig(res.rig.cameras, source=str(dst), notes=res.rig.notes), dst)
    log(f"wrote {dst}")
    if o.as_json:
        print_json({"output": str(dst), **res.summary()})


@dataclass(frozen=True)
class FromPersonOptions:
    """``mvcap calib from-person``'s arguments and options (each field's default is its declaration)."""

    videos: list[Path] = typer.Argument(
        None, help="One synchronised video per camera (named after the camera); or give --run."
    )
    intrinsics: Path = opt.intrinsics()
    out: Path = opt.out(..., "Calibration to write (rig.yaml by default).")
    run: Optional[Path] = typer.Option(
        None, "--run", help="Use the detections of a finished run or 'mvcap detect' folder instead of videos."
    )
    height: Optional[float] = typer.Option(
        None,
        "--height",
        help="The person's stature in metres (sets the scale; default: the body model's mean stature).",
    )
    body_model: Optional[Path] = opt.body_model(use=": the one whose mean shape gives the default proportions")
    min_motion: float = _min_motion(0.5)
    work: Optional[Path] = typer.Option(
        None, "--work", help="Folder for the detections of the videos (default: OUT_STEM.detect next to OUT)."
    )
    calib_checks: bool = opt.calib_checks(_INTR_CHECKS)
    as_json: bool = opt.as_json("one JSON object")


@_settings_command("from-person", FromPersonOptions)
def from_person_cmd(o: FromPersonOptions) -> None:
    """Extrinsics from a person walking through the volume: essential matrices on the keypoints, then a bundle adjustment; scale from the body, up from the person."""
    from mvcap.calib.camera import Rig
    from mvcap.calib.io import load_intrinsics, save_rig

    from mvcap.detect.store import load_detections
    from mvcap.selfcal.from_person import FromPersonSettings, calibrate_from_person

    videos, intrinsics, out, run = o.videos, o.intrinsics, o.out, o.run
    intr = load_intrinsics(intrinsics, o.calib_checks)
    if run is None:
        if not videos:
            raise MvcapInputError("give one video per camera, or --run DIR with detections")
        if len(videos) < 2:
            raise MvcapInputError(
                f"from-person needs at least 2 cameras (got {len(videos)} video); pass one synchronised video per camera"
            )
        import tempfile

        from mvcap.run.pipeline import run_pipeline
        from mvcap.run.config import RunConfig

        run = o.work or out.parent / f"{out.name.split('.')[0]}.detect"
        used = [n for n, _ in _match_to(intr.names, list(videos), str(intrinsics))]
        with tempfile.TemporaryDirectory() as tmp:
            calib = intrinsics
            if len(used) < len(intr):  # some of the file's cameras: the detect stage wants a video per camera
                calib = Path(tmp) / "intrinsics.yaml"
                save_rig(intr.subset(used), calib)
            # the detect stage needs the cameras' names, sizes and time offsets, not their positions: the intrinsics
            # were checked above, and a file of intrinsics only would be refused as a rig
            run_pipeline(
                RunConfig(calib=calib, out=run, videos=tuple(videos), until="detect", calib_checks=False), log, progress
            )
    names = [n for n in intr.names if (run / "detections" / f"{n}.npz").exists()]
    if not names:
        raise MvcapInputError(
            f"{run}: no detections for the cameras of {intrinsics} ({', '.join(intr.names[:12])}); expected {run}/detections/CAM.npz "
            "named after those cameras (from 'mvcap run' or 'mvcap detect'), or pass the videos instead of --run"
        )
    dets = load_detections(run, names)
    res = calibrate_from_person(
        [intr[n] for n in names],
        dets,
        FromPersonSettings(height_m=o.height, body_model=o.body_model, min_motion_m=o.min_motion),
    )
    _per_camera_table(
        "median reprojection error per camera (px)",
        {n: {"median px": e} for n, e in res.per_camera.items()},
        [("median px", "median px")],
    )
    log(
        f"scale from {res.scale_source}; the person moved over {res.motion_m:.2f} m; world +z up, floor at z = 0, metres"
    )
    save_rig(Rig(res.rig.cameras, source=str(out), notes=res.rig.notes), out)
    log(f"wrote {len(res.rig)} cameras to {out}")
    if o.as_json:
        print_json({"output": str(out), **res.summary()})
