"""The exact model's error against a float64 brute force (issue 30): the old default
(4 x 4 Gauss-Hermite over the robot position, commit 726deb8) against the new
error-controlled rule (risk.exact_tolerance 0.002), on the issue's scene family and on
the hypothesis class of tests/planning/test_risk_exact_class.py.

    PYTHONPATH=$PWD python docs/results/risk-exact-error/run.py --scenes 200 --samples 1000000 \\
        --base /work/base > docs/results/risk-exact-error/README.md

--base: a checkout of the old code (git worktree add /work/base 726deb8); its model is
evaluated in a subprocess with PYTHONPATH=BASE. Brute force: tests/planning/exact_scenes.py
(one shared robot draw per sample). The truth is cached in --truth (gzipped JSON, committed) and reused.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2] / "tests" / "planning"))

import exact_scenes as es  # noqa: E402

FAMILIES = {"issue": (es.issue_scene, 30), "class": (es.class_scene, 31)}
NEW = {"independent (no conditioning)": {"exact_tolerance": 1.0}, "new rule, tol 0.002 (default)": {}}
OLD = {"old default, 4 x 4 GH": {}, "old, 16 x 16 GH": {"exact_robot_nodes": 16}}


def truth(n_scenes: int, n_samples: int) -> list[dict]:
    rows = []
    for fam, (gen, seed) in FAMILIES.items():
        rng = np.random.default_rng(seed)
        for i in range(n_scenes):
            rc, mus, covs = gen(rng)
            for region in ("disk", "square"):
                q, se = es.brute(rc, mus, covs, region, n_samples, np.random.default_rng([seed, i, len(rows)]))
                rows.append(dict(family=fam, region=region, rc=rc.tolist(), mus=mus.tolist(), covs=covs.tolist(), q=q, se=se, n=n_samples))
    rc, mus, covs = es.WORST
    q, se = es.brute(rc, mus, covs, "disk", n_samples, np.random.default_rng(7))
    rows.append(dict(family="issue's worst", region="disk", rc=rc.tolist(), mus=mus.tolist(), covs=covs.tolist(), q=q, se=se, n=n_samples))
    return rows


def evaluate(rows: list[dict], kw: dict) -> tuple[list[float], float]:
    """The model on every row with RiskConfig(**kw) of whatever ducct is imported. -> (values, seconds)."""
    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    vals = [es.model(np.array(r["rc"]), np.array(r["mus"]), np.array(r["covs"]), r["region"], **kw) for r in rows]
    return vals, time.perf_counter() - t0


def describe(r: dict, v: float) -> str:
    rs = np.sqrt(np.clip(np.linalg.eigvalsh(np.array(r["rc"])), 0, None))
    ps = np.sqrt(np.clip(np.linalg.eigvalsh(np.array(r["covs"])), 0, None))  # (n, 2)
    return (f"{len(r['mus'])} peds (stds {ps[:, 0].min():.3f}-{ps[:, 1].max():.3f} m), robot stds ({rs[0]:.2f}, {rs[1]:.2f}) m: "
            f"true {r['q']:.3f}, model {v:.3f}")


def table(rows: list[dict], results: dict[str, tuple[list[float], float]]) -> list[str]:
    out = ["| family | region | scenes | model | max abs err | mean abs err | max excess over 3 se | worst scene | ms per scene |",
           "|---|---|---|---|---|---|---|---|---|"]
    for fam in (*FAMILIES, "issue's worst"):
        for region in ("disk", "square"):
            idx = [i for i, r in enumerate(rows) if r["family"] == fam and r["region"] == region]
            if not idx:
                continue
            for name, (vals, secs) in results.items():
                err = np.array([vals[i] - rows[i]["q"] for i in idx])
                se = np.array([rows[i]["se"] for i in idx])
                w = int(np.argmax(np.abs(err)))
                excess = float(np.clip(np.abs(err) - 3 * se, 0, None).max())
                bold = "**" if np.abs(err).max() > 0.005 + 3 * se[w] else ""
                out.append(f"| {fam} | {region} | {len(idx)} | {name} | {bold}{np.abs(err).max():.4f}{bold} | {np.abs(err).mean():.4f} | "
                           f"{excess:.4f} | {describe(rows[idx[w]], vals[idx[w]])} | {1e3 * secs / len(rows):.1f} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=200, help="scenes per family (each with both regions)")
    ap.add_argument("--samples", type=int, default=1_000_000, help="brute-force samples per scene and region")
    ap.add_argument("--base", default="/work/base", help="checkout of the old code (726deb8)")
    ap.add_argument("--truth", default=str(HERE / "truth.json.gz"), help="brute-force cache (gzipped JSON)")
    ap.add_argument("--eval", nargs=2, metavar=("KW_JSON", "OUT"), help=argparse.SUPPRESS)  # subprocess mode
    a = ap.parse_args()
    if a.eval:
        rows = json.load(gzip.open(a.truth, "rt"))
        vals, secs = evaluate(rows, json.loads(a.eval[0]))
        json.dump(dict(vals=vals, secs=secs), open(a.eval[1], "w"))
        return
    t0 = time.perf_counter()
    tp = Path(a.truth)
    if tp.exists():
        rows = json.load(gzip.open(tp, "rt"))
    else:
        rows = truth(a.scenes, a.samples)
        json.dump(rows, gzip.open(tp, "wt"))
    t_truth = time.perf_counter() - t0
    results = {}
    for name, kw in OLD.items():
        tmp = Path(f"/tmp/risk_exact_error_old_{os.getpid()}.json")
        env = dict(os.environ, PYTHONPATH=a.base, OMP_NUM_THREADS="1")
        subprocess.run([sys.executable, __file__, "--truth", str(tp), "--eval", json.dumps(kw), str(tmp)], env=env, check=True)
        got = json.load(open(tmp))
        results[name] = (got["vals"], got["secs"])
        tmp.unlink()
    for name, kw in NEW.items():
        results[name] = evaluate(rows, kw)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    base = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=a.base).stdout.strip()
    n_s = rows[0]["n"]
    print("# The exact model's error against a float64 brute force: old default vs the new rule\n")
    print("\n".join(table(rows, results)))
    print(f"""
Absolute error |model - brute force| per scene; brute force with {n_s:,} samples per scene
and region (standard error <= {max(r['se'] for r in rows):.4f}); "max excess over 3 se" subtracts three
standard errors of the brute force from each error first (the part that is the model's for
sure). Bold: a max above 0.005 + 3 se. Families: `issue` = the issue's scenes (1-4 pedestrians
within 1.2 m, stds 0.01-0.4 m, half isotropic, robot eigen-stds 0.02-0.28 m,
`exact_scenes.issue_scene`); `class` = the issue-30 class, each parameter uniform on the
hypothesis strategy's range (1-8 pedestrians within 2 m, major std log-uniform 0.005-0.5 m,
elongation log-uniform 1-50, any orientation, robot stds 0-0.5 m, `exact_scenes.class_scene`);
`issue's worst` = `exact_scenes.WORST`. Disk r = 0.8 m, square side 0.8 m in Sigma_p's axes.
ms per scene: the model's wall time per scene and region (float64, one entry, one thread),
averaged over all rows.

- command: `PYTHONPATH=$PWD OMP_NUM_THREADS=1 python docs/results/risk-exact-error/run.py --scenes {a.scenes} --samples {a.samples} --base {a.base}`
- commit: {commit} (new rule; the old model from {base}, run with PYTHONPATH={a.base})
- machine: {platform.node()}, {os.cpu_count()} CPU cores shared with other jobs, Python {platform.python_version()}
- wall time: {time.perf_counter() - t0:.0f} s ({f"{t_truth:.0f} s of it the brute force" if t_truth > 5 else "the brute force read from " + tp.name + ", written by an earlier run of this script (about 500 s)"})""")


if __name__ == "__main__":
    main()
