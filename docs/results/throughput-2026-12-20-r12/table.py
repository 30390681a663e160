"""Summarise the paired runs: python table.py bench_eager.txt [bench_compiled.txt ...]
Each line: TIME round=i swap=s before|after <the ducct-bench --episodes row>."""
import statistics as st
import sys

COLS = ["controller", "scenario", "sim_s", "rtf", "ms_step", "core_Msteps", "warmup_s", "physics", "sensors",
        "localization", "tracking", "prediction", "consistency", "controller_ms", "other"]
for path in sys.argv[1:]:
    runs: dict = {}
    for line in open(path):
        f = line.split()
        if len(f) < 4 + len(COLS):
            continue
        side, row = f[3], dict(zip(COLS, f[4:]))
        runs.setdefault((row["controller"], f[1], f[2]), {})[side] = row
    print(f"## {path}")
    print("| controller | rtf before | rtf after | after / before per pair (median) | MPPI core after [M/s] | physics ms before / after |")
    print("|---|---|---|---|---|---|")
    for c in ("vanilla", "dra", "ducct"):
        pairs = [v for k, v in sorted(runs.items()) if k[0] == c and len(v) == 2]
        b = [float(p["before"]["rtf"]) for p in pairs]
        a = [float(p["after"]["rtf"]) for p in pairs]
        ratio = [x / y for x, y in zip(a, b)]
        core = [float(p["after"]["core_Msteps"]) for p in pairs]
        phys_b = [float(p["before"]["physics"]) for p in pairs]
        phys_a = [float(p["after"]["physics"]) for p in pairs]
        print(f"| {c} | {', '.join(f'{x:.2f}' for x in b)} | {', '.join(f'{x:.2f}' for x in a)} | "
              f"{', '.join(f'{x:.2f}' for x in ratio)} (**{st.median(ratio):.2f}**) | "
              f"{', '.join(f'{x:.1f}' for x in core)} | {st.median(phys_b):.2f} / {st.median(phys_a):.2f} |")
