"""`lpalfd fit` on large babbling sets, through the CLI (issue 15: 10^6 samples).

Run on demand (not a test)::

    python bench/bench_cli_scale.py                        # N = 10^5 and 10^6
    python bench/bench_cli_scale.py --sizes 1000000 --refuse 4

For every N: copy ``examples/lanky`` (a 4-DoF arm and the shipped human model) to a
temporary folder, ``lpalfd simulate-babbling -n N`` (that arm's URDF, the robot.toml
home and spread), then ``lpalfd fit`` under ``/usr/bin/time -v`` (progress bars on, as a
user runs it).  Reports the exit code, wall time, peak RSS, the samples the teacher
reached, K, the held-out error the command printed, and how many initEM / EM progress
bars its stderr showed.  ``--refuse GB``: the same fit with ``[lpa] algorithm =
"dense"`` and ``memory_limit_gb = GB`` must refuse in one line with exit code 2 and
write no model.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "lanky"


def _fit(folder: Path, n: int, extra_toml: str = "") -> dict:
    cfg = folder / "robot.toml"
    if extra_toml:
        text = cfg.read_text()
        cfg.write_text(text.replace("[lpa]\n", "[lpa]\n" + extra_toml, 1))
    bab = folder / f"bab{n}.npz"
    if not bab.exists():
        subprocess.run(
            ["lpalfd", "simulate-babbling", "--urdf", "arm.urdf", "--base", "base", "--tip",
             "tool", "--config", "robot.toml", "-n", str(n), "--seed", "1", "-o", bab.name],
            cwd=folder, check=True, capture_output=True,
        )  # fmt: skip
    model = folder / f"model{n}.npz"
    model.unlink(missing_ok=True)
    cmd = ["/usr/bin/time", "-v", "lpalfd", "fit", "--robot-data", bab.name, "--config",
           "robot.toml", "--demos", "demo1.csv", "-o", model.name]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    err = proc.stderr
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", err)
    status = re.search(r"Exit status: (\d+)", err)
    bars = err.replace("\r", "\n")
    # the command's own lines (after tqdm's cursor codes on the same line)
    own = re.findall(r"lpalfd fit: [^\r\n]*", err)
    return {
        "n": n,
        "exit": int(status.group(1)) if status else proc.returncode,
        "wall_s": wall,
        "rss_gb": int(rss.group(1)) * 1024 / 1e9 if rss else float("nan"),
        "used": (re.search(r"(\d+) used", proc.stdout) or [None, "-"])[1],
        "k": (re.search(r"clusters: (\d+)", proc.stdout) or [None, "-"])[1],
        "held_out": (re.search(r"task-space RMS ([\d.]+ mm)", proc.stdout) or [None, "-"])[1],
        "initem_bars": len(set(re.findall(r"initEM \d/\d", bars))),
        "em_bars": bars.count("EM (K=") > 0,
        "model": model.exists(),
        "message": own[-1] if own else "",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--refuse", type=float, metavar="GB", default=None)
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="lpalfd-cli-scale-"))
    try:
        folder = root / "lanky"
        shutil.copytree(EXAMPLE, folder)
        print(f"{'N':>9} {'exit':>4} {'wall s':>7} {'peak RSS GB':>11} {'used':>8} {'K':>5} "
              f"{'held-out RMS':>12} {'initEM bars':>11} {'EM bar':>6} {'model':>5}")  # fmt: skip
        for n in args.sizes:
            r = _fit(folder, n)
            print(f"{r['n']:>9} {r['exit']:>4} {r['wall_s']:>7.1f} {r['rss_gb']:>11.2f} "
                  f"{r['used']:>8} {r['k']:>5} {r['held_out']:>12} {r['initem_bars']:>11} "
                  f"{r['em_bars']!s:>6} {r['model']!s:>5}", flush=True)  # fmt: skip
        if args.refuse is not None:
            n = args.sizes[-1]
            dense = root / "dense"
            shutil.copytree(folder, dense)
            extra = f'algorithm = "dense"\nmemory_limit_gb = {args.refuse}\n'
            r = _fit(dense, n, extra)
            print(
                f"refuse: N={n} dense EM, memory_limit_gb={args.refuse}: exit {r['exit']}, "
                f"{r['wall_s']:.1f} s, model written: {r['model']}\n  {r['message']}"
            )
    finally:
        if args.keep:
            print(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
