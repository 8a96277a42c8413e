"""``mvcap body``: inspect the body model."""

from __future__ import annotations

from pathlib import Path

import typer

from mvcap.cli import options as opt
from mvcap.cli.common import log, print_json

app = typer.Typer(
    help="Inspect the body model (SMPL-format): sizes, stature range, a T-pose mesh.",
    no_args_is_help=True,
    rich_markup_mode=None,
)


@app.command("show")
def show(
    body_model: Path = opt.body_model(),
    out: Path = opt.out(None, "Write the mean-shape T-pose mesh to this OBJ file."),
    json_out: bool = opt.as_json("one JSON object"),
) -> None:
    """Print the model's vertex and joint counts and its stature over beta_1 in [-2, 2]; optionally write a T-pose OBJ."""
    import torch

    from mvcap.body.loading import load_body_model
    from mvcap.body.model import BodyModel
    from mvcap.io.atomic import atomic_write_text

    data = load_body_model(body_model)
    model = BodyModel(data, dtype=torch.float64)
    betas = torch.zeros(5, min(1, model.num_betas), dtype=torch.float64)
    b1 = torch.linspace(-2.0, 2.0, 5, dtype=torch.float64)
    if model.num_betas:
        betas[:, 0] = b1
    stature = model.stature(betas).tolist()
    summary = {
        "body_model": data.name,
        "path": data.source,
        "sha256": data.sha256,
        "gender": data.gender,
        "vertices": data.num_vertices,
        "faces": int(data.faces.shape[0]),
        "joints": data.num_joints,
        "betas": data.num_betas,
        "pose_blend_shapes": data.posedirs is not None,
        "stature_m": {f"{float(b):+.0f}": round(s, 4) for b, s in zip(b1, stature)},
    }
    if out is not None:
        v = model.rest_vertices(torch.zeros(1, 0, dtype=torch.float64))[0].numpy()
        lines = [f"# {data.name} T-pose, mean shape, metres (+y up, facing +z)"]
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in data.faces]
        atomic_write_text(out, "\n".join(lines) + "\n")
        summary["obj"] = str(out)
    if json_out:
        print_json(summary)
        return
    log(f"body model: {data.name} ({data.gender}) from {data.source}")
    log(f"  sha256 {data.sha256}")
    log(
        f"  {data.num_vertices} vertices, {summary['faces']} faces, {data.num_joints} joints, {data.num_betas} shape coefficients, pose blend shapes: {'yes' if data.posedirs is not None else 'no'}"
    )
    log("  stature over beta_1 = -2..+2: " + ", ".join(f"{k}: {v:.3f} m" for k, v in summary["stature_m"].items()))
    if out is not None:
        log(f"  wrote T-pose mesh {out}")
