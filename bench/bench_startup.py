"""Start-up of the ``mvcap`` command: ``mvcap --version`` and ``mvcap COMMAND --help``, wall time and
peak memory of a fresh process, against the code of a baseline commit measured in the same run.

The baseline is the commit's tree (``git archive``) in a temporary folder, put first on PYTHONPATH; the
same interpreter runs both. Each figure is the median of ``--repeats`` runs, the two versions alternating.
The target (issue 16) is 0.5 s.

Usage: python bench/bench_startup.py [--baseline COMMIT] [--repeats 7] [--out bench/RESULTS.md]
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import emit, header  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 0.5
COMMANDS = (
    ["--version"],
    ["run", "--help"],
    ["calib", "show", "--help"],
    ["render", "--help"],
    ["validate", "--help"],
    ["export", "--help"],
)
# the process: mvcap's console-script entry point, with the mvcap found first on sys.path
CODE = "import sys, mvcap; from mvcap.cli.main import entry; sys.argv = ['mvcap'] + sys.argv[1:]; entry()"


def run_once(args: list[str], pythonpath: str | None) -> tuple[float, float]:
    """(wall seconds, peak resident memory MB) of one fresh ``mvcap ARGS`` process, run in ``pythonpath``
    (``python -c`` puts the working folder first on sys.path, so that copy of mvcap is the one imported)."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-c", CODE, *args], env=env, cwd=pythonpath, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if proc.returncode != 0:
        raise SystemExit(f"mvcap {' '.join(args)} exited {proc.returncode}: {err}")
    return wall, usage.ru_maxrss / 1024.0


def which_mvcap(pythonpath: str | None) -> str:
    env = dict(os.environ, **({"PYTHONPATH": pythonpath} if pythonpath else {}))
    code = "import mvcap; print(mvcap.__file__)"
    return subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=pythonpath, capture_output=True, text=True, check=True
    ).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--baseline", default="4c21fd0", help="commit whose code is the baseline (default: main before issue 16)"
    )
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", default=None, help="append the result section to this markdown file")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        tar = subprocess.run(
            ["git", "-C", str(ROOT), "archive", args.baseline, "mvcap"], capture_output=True, check=True
        ).stdout
        tarfile.open(fileobj=io.BytesIO(tar)).extractall(tmp)
        versions = {"baseline": tmp, "this tree": str(ROOT)}
        for name, path in versions.items():
            where = which_mvcap(path)
            if not where.startswith(path):
                raise SystemExit(f"{name}: 'import mvcap' found {where}, not the copy in {path}")
        rows = []
        for cmd in COMMANDS:
            runs: dict[str, list[tuple[float, float]]] = {n: [] for n in versions}
            for n, path in versions.items():  # warm the file cache
                run_once(cmd, path)
            for _ in range(args.repeats):
                for n, path in versions.items():
                    runs[n].append(run_once(cmd, path))
            med = {n: (statistics.median(w for w, _ in r), statistics.median(m for _, m in r)) for n, r in runs.items()}
            rows.append((cmd, med))
            print(
                f"mvcap {' '.join(cmd)}: " + ", ".join(f"{n} {w:.3f} s {m:.0f} MB" for n, (w, m) in med.items()),
                file=sys.stderr,
            )

    load = os.getloadavg()
    lines = [
        header(
            "Start-up: `mvcap --version` and `mvcap COMMAND --help`",
            f"python bench/bench_startup.py --baseline {args.baseline} --repeats {args.repeats}",
        ),
        f"- load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (1, 5, 15 min)",
        f"- baseline: commit {args.baseline}'s mvcap/ (git archive), same interpreter; median of {args.repeats} fresh processes each, alternating",
        f"- target: ≤ {TARGET_S} s",
        "",
        "| command | baseline s | baseline MB | this tree s | this tree MB | ratio (time) | target |",
        "|---|---|---|---|---|---|---|",
    ]
    for cmd, med in rows:
        (bw, bm), (nw, nm) = med["baseline"], med["this tree"]
        met = "met" if nw <= TARGET_S else f"missed by {nw - TARGET_S:.2f} s"
        lines.append(
            f"| `mvcap {' '.join(cmd)}` | {bw:.3f} | {bm:.0f} | {nw:.3f} | {nm:.0f} | {bw / nw:.1f}× faster | {met} |"
        )
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
