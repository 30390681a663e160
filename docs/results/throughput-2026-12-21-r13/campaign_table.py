"""Summarise a bench campaign (campaign.sh: one checkout; campaign2.sh: two, alternating within
each round): per checkout and controller x scenario the rtf over the rounds and how many rounds
meet issue 10's targets; per round the speed probe and whether the three c9p9 targets held in
that one invocation; with two checkouts, the new/old rtf ratio of each round.
usage: python campaign_table.py OUT.txt"""
import re, sys, statistics as st
TARGET = {("vanilla", "c9p9"): 10.0, ("dra", "c9p9"): 4.0, ("ducct", "c9p9"): 4.0}
ORDER = ["vanilla", "dra", "ducct"]
rows, probes = {}, {}  # (side, round) -> {(ctrl, scen): (rtf, ms_step, core)}; (side, round) -> (start, py, mm)
for line in open(sys.argv[1]):
    m = re.match(r"(\S+) round=(\d+) (?:side=(\w+) )?probe py_loop_s=(\S+) matmul_s=(\S+)", line)
    if m:
        probes[(m[3] or "-", int(m[2]))] = (m[1], float(m[4]), float(m[5]))
        continue
    m = re.match(r"round=(\d+) (?:side=(\w+) )?\s*(\w+)\s+(\w+)\s+\S+\s+(\S+)\s+(\S+)\s+(\S+)", line)
    if m:
        rows.setdefault((m[2] or "-", int(m[1])), {})[(m[3], m[4])] = (float(m[5]), float(m[6]), float(m[7]))
sides = sorted({s for s, _ in rows}, key=lambda s: {"old": 0, "new": 1}.get(s, 2))
keys = sorted({k for r in rows.values() for k in r}, key=lambda k: (k[1], ORDER.index(k[0])))
print("| checkout | controller | scenario | rtf min | median | max | rounds meeting the target | MPPI core min–max [M/s] |")
print("|---|---|---|---|---|---|---|---|")
for s in sides:
    for k in keys:
        v = [r[k][0] for (side, _), r in rows.items() if side == s and k in r]
        core = [r[k][2] for (side, _), r in rows.items() if side == s and k in r]
        tgt = TARGET.get(k)
        met = f"{sum(x >= tgt for x in v)} of {len(v)} (≥ {tgt:g}×)" if tgt else "—"
        print(f"| {s} | {k[0]} | {k[1]} | {min(v):.2f} | {st.median(v):.2f} | {max(v):.2f} | {met} | "
              f"{min(core):.1f}–{max(core):.1f} |")
print()
print("| checkout | round | start (UTC) | probe: Python loop [s] | probe: matmul [s] | vanilla c9p9 | dra c9p9 | "
      "ducct c9p9 | all three c9p9 targets |")
print("|---|---|---|---|---|---|---|---|---|")
for (s, i) in sorted(rows, key=lambda x: (x[1], probes.get(x, ("",))[0])):
    r, p = rows[(s, i)], probes.get((s, i), ("?", float("nan"), float("nan")))
    ok = all(r[k][0] >= t for k, t in TARGET.items() if k in r)
    print(f"| {s} | {i} | {p[0]} | {p[1]:.3f} | {p[2]:.3f} | " + " | ".join(f"{r[k][0]:.2f}" for k in TARGET)
          + f" | {'yes' if ok else 'no'} |")
if {"old", "new"} <= set(sides):
    print()
    print("| controller | scenario | new/old rtf per round | median |")
    print("|---|---|---|---|")
    for k in keys:
        q = [rows[("new", i)][k][0] / rows[("old", i)][k][0] for (s, i) in sorted(rows) if s == "old"
             and ("new", i) in rows and k in rows[("new", i)] and k in rows[("old", i)]]
        print(f"| {k[0]} | {k[1]} | {', '.join(f'{x:.2f}' for x in q)} | {st.median(q):.2f} |")
