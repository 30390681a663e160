"""The exact model's cycle against the grid model's (issue 30), before and after the
error-controlled rule, interleaved so both codes see the same load:

    PYTHONPATH=$PWD python docs/results/risk-exact-bench/run.py --rounds 6 --base /work/base \\
        > docs/results/risk-exact-bench/README.md

Each round runs ``ducct-bench --controllers ducct --models paper,exact --estimators grid
--K 400 --peds 18 --threads 1`` once with the old code (PYTHONPATH=BASE) and once with this
checkout, alternating which goes first; the bound is on the ratio exact / grid within one
invocation.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
BENCH = ["--controllers", "ducct", "--models", "paper,exact", "--estimators", "grid",
         "--K", "400", "--peds", "18", "--threads", "1"]


# ducct-bench's cycle rows take no overrides: the disk rows add controller.risk.region=disk to
# its Hydra compose (the same patch for both codes); the square rows are the plain command
# (square is RiskConfig's default region).
WRAP = """import sys, hydra, sim.harness.bench as b
extra = sys.argv.pop(1).split(",")
b.compose = lambda config_name, overrides: hydra.compose(config_name=config_name, overrides=overrides + extra)
sys.exit(b.main(sys.argv[1:]))"""


def bench(code: str, region: str) -> dict[str, dict]:
    """One invocation with PYTHONPATH=code -> {model: row}."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "rows.jsonl"
        env = dict(os.environ, PYTHONPATH=code, OMP_NUM_THREADS="1")
        cmd = [sys.executable, "-m", "sim.harness.bench"] if region == "square" else \
            [sys.executable, "-c", WRAP, f"controller.risk.region={region}"]
        subprocess.run([*cmd, *BENCH, "--json", str(out)], env=env, cwd=code, check=True, capture_output=True)
        rows = [json.loads(line) for line in out.read_text().splitlines() if line]
    return {r["model"]: r for r in rows}


def rev(path: str) -> str:
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=path).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--base", default="/work/base", help="checkout of the old code (726deb8)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    codes = {"before (4 x 4 GH)": a.base, "after (tol 0.002)": str(ROOT)}
    regions = ("square", "disk")
    got = {(c, r): [] for r in regions for c in codes}
    load = []
    for i in range(a.rounds):
        for region in regions:
            for name in (list(codes) if i % 2 == 0 else list(codes)[::-1]):
                got[name, region].append(bench(codes[name], region))
        load.append(os.getloadavg()[0])
    print("# The exact model's cycle against the grid model's, before and after the error-controlled rule\n")
    print("| region | code | rounds | grid cycle median [ms] | exact cycle median [ms] | exact / grid, same invocation: min / median / max | "
          "exact risk stage [ms] | grid risk stage [ms] | invocations with exact / grid <= 3 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (name, region), rs in got.items():
        g = np.array([r["paper"]["median_ms"] for r in rs])
        e = np.array([r["exact"]["median_ms"] for r in rs])
        ratio = e / g
        print(f"| {region} | {name} | {len(rs)} | {np.median(g):.1f} | {np.median(e):.1f} | {ratio.min():.2f} / **{np.median(ratio):.2f}** / {ratio.max():.2f} | "
              f"{np.median([r['exact']['risk_median_ms'] for r in rs]):.1f} | {np.median([r['paper']['risk_median_ms'] for r in rs]):.1f} | "
              f"{int((ratio <= 3).sum())} of {len(rs)} |")
    print("\nPer round (cycle medians in ms over 20 cycles: grid / exact / ratio):\n")
    keys = list(got)
    print("| round | load (1 min) | " + " | ".join(f"{r}, {n}" for n, r in keys) + " |")
    print("|---|---|" + "---|" * len(keys))
    for i in range(a.rounds):
        cells = [f"{got[k][i]['paper']['median_ms']:.1f} / {got[k][i]['exact']['median_ms']:.1f} / "
                 f"{got[k][i]['exact']['median_ms'] / got[k][i]['paper']['median_ms']:.2f}" for k in keys]
        print(f"| {i + 1} | {load[i]:.1f} | " + " | ".join(cells) + " |")
    print(f"""
The bench scene (`sim/harness/bench.py`): DUCCT, K = 400, T = 40, 18 pedestrians of the
synthetic corridor scene, one torch thread, 3 warm-up and 20
measured cycles per row; "cycle" is the whole controller step, "risk stage" its risk
critic. Region square: the plain command (RiskConfig's default region); disk: the same
with `controller.risk.region=disk` added to its Hydra compose (WRAP in run.py), the issue's
own setting. The issue's bound: exact <= 3 x grid in the same invocation.

- command: `PYTHONPATH=$PWD python docs/results/risk-exact-bench/run.py --rounds {a.rounds} --base {a.base}`
  (each round and region: `python -m sim.harness.bench {' '.join(BENCH)}` per code)
- commit: {rev(str(ROOT))} (after); {rev(a.base)} (before, run with PYTHONPATH={a.base})
- machine: {platform.node()}, {os.cpu_count()} CPU cores shared with other jobs (load above), Python {platform.python_version()}
- wall time: {time.perf_counter() - t0:.0f} s""")


if __name__ == "__main__":
    main()
