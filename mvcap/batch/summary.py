"""A study's summary: ``OUT/study.csv``, ``OUT/study.json`` and ``OUT/index.html``, one row per trial
(one per person for a ``--person all`` trial, whose people have run folders of their own, ``TRIAL/people/ID/``).

The figures come from each finished run folder (its quality.json, run.json and smpl.npz), so a
trial skipped because it was finished earlier is summarised like one made in this batch.
"""

from __future__ import annotations

import base64
import csv
import io
import json
from datetime import datetime, timezone
from html import escape
from pathlib import Path

import numpy as np

from mvcap import __version__
from mvcap.io.atomic import atomic_write_json, atomic_write_text
from mvcap.io.rundir import MANIFEST, config_value, people_record
from mvcap.io.spreadsheet import csv_cell

#: the files a batch writes into its output folder beside the run folders (no trial may be named so)
SUMMARY_FILES = ("study.csv", "study.json", "index.html")
#: the CSV's columns before the per-camera reprojection errors (``reproj_px_CAM``) and after them
LEADING = (
    "trial",
    "person",
    "status",
    "seconds",
    "frames",
    "valid_frames",
    "median_reproj_error_px",
    "jitter_m_s2",
    "stature_m",
)
TRAILING = ("error", "run", "report")


def _stature(betas: np.ndarray, body_model: str | None, cache: dict) -> float | None:
    """The body's standing height in the rest pose (m), with the run's body model."""
    from mvcap.body import BodyModel

    if body_model not in cache:
        cache[body_model] = BodyModel.load(body_model)
    return float(cache[body_model].stature(betas[None].astype(np.float32))[0])


def trial_figures(run: Path, models: dict) -> dict:
    """frames, valid_frames, median_reproj_error_px (overall and per camera, px), jitter_m_s2, stature_m and the
    seconds its stages took, from a finished run folder. ``models``: a cache of body models by path."""
    q = json.loads((run / "quality.json").read_text(encoding="utf-8"))
    manifest = json.loads((run / "run.json").read_text(encoding="utf-8"))
    with np.load(run / "smpl.npz", allow_pickle=False) as npz:
        betas = np.asarray(npz["betas"], np.float64)
    return {
        "person": (manifest["stages"].get("detect", {}).get("person") or {}).get("chosen"),
        "frames": q["frames"],
        "valid_frames": q["valid_frames"],
        "median_reproj_error_px": q["median_reproj_error_px"],
        "reproj_px": {cam: c["median_reproj_error_px"] for cam, c in q["cameras"].items()},
        "jitter_m_s2": q["jitter_m_s2"],
        "stature_m": _stature(betas, config_value(manifest, "fit", "body_model"), models),
        "stage_seconds": round(sum(s.get("seconds") or 0.0 for s in manifest["stages"].values()), 3),
    }


def _people_of(run: Path) -> dict | None:
    """The ``people`` record of the run folder ``run`` when it is a ``--person all`` run (:func:`people_record`)."""
    try:
        return people_record(json.loads((run / MANIFEST).read_text(encoding="utf-8")))
    except (OSError, ValueError):
        return None


def summary_rows(out: Path, results: list[dict]) -> list[dict]:
    """One row per trial (in the order given), one per person of a ``--person all`` trial: the task's status and
    the figures of the run folder. A person a ``--person all`` trial could not reconstruct is a failed row."""
    models: dict = {}
    rows = []
    for r in results:
        row = {"trial": r["trial"], "status": r["status"], "seconds": r.get("seconds"), "error": r.get("error")}
        row.update(
            {k: r[k] for k in ("host", "pid", "threads", "started", "finished", "slurm_job_id", "slurm_node") if k in r}
        )  # where and when it ran (study.json)
        run = out / r["trial"]
        people = _people_of(run) if r["status"] in ("done", "skipped") else None
        if people is not None:
            for pid in people.get("written", []):
                rel = f"{r['trial']}/people/{pid}"
                figures = trial_figures(out / rel, models)
                rows.append(
                    {
                        **row,
                        **figures,
                        "person": pid,
                        "seconds": row["seconds"] if r["status"] == "done" else figures["stage_seconds"],
                        "run": f"{rel}/",
                        "report": f"{rel}/report.html",
                    }
                )
            for pid, error in people.get("failed", {}).items():
                rows.append({**row, "person": int(pid), "status": "failed", "error": f"person {pid}: {error}"})
            continue
        if r["status"] in ("done", "skipped") and (run / "quality.json").is_file():
            figures = trial_figures(run, models)
            if r["status"] == "skipped":  # the time it took when it was made
                row["seconds"] = figures["stage_seconds"]
            row.update(figures, run=f"{r['trial']}/", report=f"{r['trial']}/report.html")
        elif r.get("partial"):
            row["partial"] = (
                str(Path(r["partial"]).relative_to(out)) if Path(r["partial"]).is_relative_to(out) else r["partial"]
            )
        rows.append(row)
    return rows


def trial_counts(rows: list[dict]) -> dict[str, int]:
    """{"done", "skipped", "failed": trials}; a trial is failed when any of its rows is (a person it lost)."""
    status: dict[str, str] = {}
    for r in rows:
        status[r["trial"]] = "failed" if r["status"] == "failed" or status.get(r["trial"]) == "failed" else r["status"]
    return {s: sum(v == s for v in status.values()) for s in ("done", "skipped", "failed")}


def write_summary(out: Path, study: str, rows: list[dict], extra: dict) -> list[Path]:
    """Write study.csv, study.json and index.html into ``out`` (atomically); returns their paths."""
    cams = sorted({c for r in rows for c in r.get("reproj_px", {})})
    columns = [*LEADING, *(f"reproj_px_{c}" for c in cams), *TRAILING]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        flat = {k: r.get(k) for k in (*LEADING, *TRAILING)}
        flat.update({f"reproj_px_{c}": r.get("reproj_px", {}).get(c) for c in cams})
        writer.writerow({k: csv_cell(v, ".4g") for k, v in flat.items()})
    counts = trial_counts(rows)
    record = {
        "study": study,
        "out": str(out),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "mvcap_version": __version__,
        "counts": counts,
        **extra,
        "trials": rows,
    }
    paths = [out / name for name in SUMMARY_FILES]
    atomic_write_text(paths[0], buf.getvalue())
    atomic_write_json(paths[1], record)
    atomic_write_text(paths[2], index_html(out, study, rows, counts))
    return paths


def thumbnail(run: Path, width: int = 240) -> str | None:
    """A JPEG data URI of the middle frame of the run's overlay video (mosaic.mp4, else the first CAM.mp4), or None."""
    import cv2

    overlays = run / "overlays"
    videos = [overlays / "mosaic.mp4"] if (overlays / "mosaic.mp4").is_file() else sorted(overlays.glob("*.mp4"))
    if not videos:
        return None
    cap = cv2.VideoCapture(str(videos[0]))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        cap.set(cv2.CAP_PROP_POS_FRAMES, max(n // 2, 0))
        ok, frame = cap.read()
    finally:
        cap.release()
    if not ok:
        return None
    h, w = frame.shape[:2]
    small = cv2.resize(frame, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
    ok, jpg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return "data:image/jpeg;base64," + base64.b64encode(jpg.tobytes()).decode() if ok else None


def index_html(out: Path, study: str, rows: list[dict], counts: dict) -> str:
    """One self-contained page: a row per trial linking its report.html, with a thumbnail when overlays were rendered."""

    def fmt(v, spec=".2f"):
        return "" if v is None else escape(format(v, spec) if isinstance(v, float) else str(v))

    body = []
    for r in rows:
        ok = r["status"] in ("done", "skipped")
        label = r["trial"] + (f" / person {r['person']}" if "/people/" in r.get("run", "") else "")
        name = f'<a href="{escape(r["report"])}">{escape(label)}</a>' if ok and r.get("report") else escape(label)
        thumb = thumbnail(out / r["trial"]) if ok else None
        img = f'<a href="{escape(r["report"])}"><img src="{thumb}" alt="{escape(r["trial"])}"></a>' if thumb else ""
        body.append(
            f'<tr class="{escape(r["status"])}"><td>{name}</td><td>{escape(r["status"])}</td><td>{fmt(r.get("frames"))}</td>'
            f"<td>{fmt(r.get('valid_frames'))}</td><td>{fmt(r.get('median_reproj_error_px'))}</td><td>{fmt(r.get('jitter_m_s2'))}</td>"
            f"<td>{fmt(r.get('stature_m'), '.3f')}</td><td>{fmt(r.get('seconds'), '.1f')}</td><td>{img}</td><td>{escape(r.get('error') or '')}</td></tr>"
        )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>mvcap study: {escape(study)}</title>
<style>body{{font-family:sans-serif;margin:1.5em}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:4px 8px;vertical-align:top}}
tr.failed td{{background:#fdd}}img{{display:block}}</style></head><body>
<h1>Study {escape(study)}</h1>
<p>mvcap {escape(__version__)}: {counts["done"]} trial(s) made, {counts["skipped"]} finished earlier, {counts["failed"]} failed.
Figures per trial: frames, valid (fitted) frames, median reprojection error (px), jitter (m/s²), stature (m), seconds.</p>
<table><tr><th>trial</th><th>status</th><th>frames</th><th>valid</th><th>reproj. px</th><th>jitter m/s²</th><th>stature m</th><th>s</th><th>overlay</th><th>error</th></tr>
{chr(10).join(body)}
</table></body></html>
"""
