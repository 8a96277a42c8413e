"""``mvcap opensim``: the OpenSim lab workflow (scale + inverse kinematics) on a finished run."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json, settings_command
from mvcap.opensim import MAX_GAP_S


@dataclass(frozen=True)
class OpensimOptions:
    """``mvcap opensim``'s argument and options (each field's default is its typer declaration); the fields named as
    :class:`OpensimSettings`'s are its settings."""

    run: Path = typer.Argument(
        ...,
        help="A finished run directory (from 'mvcap run'), or a smpl.npz by itself (e.g. 'mvcap synth''s gt_smpl.npz).",
    )
    mass_kg: float = typer.Option(
        70.0, "--mass", help="The subject's mass in kg (distributed over the model's segments)."
    )
    markers: str = typer.Option(
        "anatomical",
        "--markers",
        help="Marker set for scaling and IK: anatomical (points on the fitted body's surface, OpenCap's names, placed on "
        "the scaled model) or keypoints (the run's keypoint set).",
    )
    source: str = typer.Option(
        "model",
        "--source",
        help="With --markers keypoints: model (the fitted body's keypoints) or triangulated.",
    )
    up_axis: str = typer.Option(
        None, "--up", help="The capture world's up axis (+x..-z), overriding the run's recorded one."
    )
    marker_filter: str = typer.Option(
        "butterworth",
        "--marker-filter",
        help="Low-pass the IK markers first: butterworth (zero-phase, 4th order) or none.",
    )
    cutoff_hz: float = typer.Option(6.0, "--cutoff", help="Butterworth cutoff in Hz.")
    max_gap_s: float = typer.Option(
        MAX_GAP_S,
        "--max-gap",
        help="Interpolate gaps (frames without markers) up to this many seconds; longer ones are left out of IK.",
    )
    trc_file: Path = typer.Option(
        None, "--trc", help="Run IK on this TRC file as it is (e.g. RUN/keypoints.trc) instead of writing one."
    )
    out: Path = opt.out(
        None,
        "Output folder (default RUN/opensim): a new or empty one, or an earlier output of this command, which is replaced.",
    )
    body_model: Path = opt.body_model(
        use=": with a smpl.npz given by itself, the model that poses it (a run records its own)"
    )
    as_json: bool = opt.as_json()


@settings_command(OpensimOptions)
def opensim(given: OpensimOptions) -> None:
    """Scale OpenSim's full-body model to the fitted subject and run inverse kinematics over the trial.

    Markers: the fitted body's anatomical markers by default (OpenCap's names, placed on the scaled model from the
    fitted body), or --markers keypoints (--source model|triangulated).
    RUN may also be a smpl.npz by itself (e.g. mvcap synth's gt_smpl.npz; default -o: FOLDER/STEM_opensim).
    Writes RUN/opensim/: model_scaled.osim (and model_generic.osim), joint_angles.mot (degrees), marker_errors.sto,
    markers.trc, the setups used (paths relative to them) and summary.json; adds the joint-angle plots to RUN/report.html.
    Gaps up to --max-gap are interpolated, longer ones left out (IK per stretch). An existing -o folder is replaced
    only if it is an earlier output of this command; anything else is refused.
    Needs: pip install 'mvcap[opensim]'.
    """
    from mvcap.report.html import add_opensim_to_report
    from mvcap.io.rundir import RunDir
    from mvcap.opensim.workflow import OpensimSettings, run_opensim

    run, out = given.run, given.out
    if (
        run / "run.json"
    ).is_file():  # one subject (their mass, their model): a --person all run's root is refused, naming its people
        RunDir.open(run).require_one_person("mvcap opensim")

    settings = OpensimSettings(**{f.name: getattr(given, f.name) for f in fields(OpensimSettings)})
    summary = run_opensim(run, settings, out_dir=out, log=log, body_model=given.body_model)
    for w in summary["warnings"]:
        log(f"warning: {w}")
    rms, worst = summary["marker_error_rms_m"], summary["marker_error_max_m"]
    log(
        f"opensim: {summary['frames']} frames; IK marker error per frame (the report's curves): RMS median {1000 * rms['median']:.1f} mm, "
        f"max median {1000 * worst['median']:.1f} mm, largest {1000 * worst['max']:.1f} mm; wrote {Path(summary['folder']) / summary['files']['mot']}"
    )
    if out is None and run.is_dir():
        summary["report"] = add_opensim_to_report(run)
    if given.as_json:
        print_json(summary)
