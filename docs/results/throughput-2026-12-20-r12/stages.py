"""Median per-stage ms of the paired runs, before and after, and the median paired difference:
python stages.py bench_eager.txt. A row is TIME round=i swap=s before|after <ducct-bench --episodes row>;
its controller-stage columns follow the bench's (alphabetical; DRA and DUCCT add ctrl.risk)."""
import statistics as st
import sys

BASE = ["controller", "scenario", "sim_s", "rtf", "ms_step", "core_Msteps", "warmup_s", "physics", "sensors",
        "localization", "tracking", "prediction", "consistency", "controller_ms", "other"]
runs: dict = {}
for line in open(sys.argv[1]):
    f = line.split()
    c = f[4]
    ctrl = ["constraint", "costmap", "goal", "path_align", "path_angle", "path_follow", "prefer_forward"] \
        + (["risk"] if c != "vanilla" else []) + ["rollout", "tube", "weights"]
    runs.setdefault((c, f[3]), []).append(dict(zip(BASE + ctrl, f[4:])))
print("| controller | stage | before [ms] | after [ms] | median paired difference [ms] |")
print("|---|---|---|---|---|")
for c in ("vanilla", "dra", "ducct"):
    for k in ("tube", "path_follow", "path_align", "path_angle", "controller_ms", "ms_step"):
        b = [float(r[k]) for r in runs[(c, "before")]]
        a = [float(r[k]) for r in runs[(c, "after")]]
        print(f"| {c} | {k} | {st.median(b):.3f} | {st.median(a):.3f} | {st.median([y - x for x, y in zip(b, a)]):+.3f} |")
