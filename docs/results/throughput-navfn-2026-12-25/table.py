"""The README's tables from this folder's campaign_{ref,new,new02}_ROUND.json and workload.jsonl:

    python docs/results/throughput-navfn-2026-12-25/table.py [JSON_DIR (default run2/)]
"""

import json
import statistics as st
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
JSON_DIR = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "run2"
SIDES = ("ref", "new", "new02")
rows: dict = {}
for f in sorted(JSON_DIR.glob("campaign_*_*.json")):
    _, side, rnd = f.stem.split("_")
    for line in f.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            rows.setdefault((r["controller"], side), {})[int(rnd)] = r
print("| controller (c9p9, 20 s sim, one core) | before (726deb8): ms_step per round | after: ms_step per round "
      "| after / before: median over rounds (per-round median) | within 15 % | after with vx_std 0.2 / before: "
      "median over rounds (per-round median) | within 15 % |")
print("|---|---|---|---|---|---|---|")
for c in ("vanilla", "dra", "ducct"):
    ms = {s: rows[(c, s)] for s in SIDES}
    rounds = sorted(set.intersection(*(set(m) for m in ms.values())))
    med = {s: st.median(ms[s][i]["ms_step"] for i in rounds) for s in SIDES}
    per = {s: st.median(ms[s][i]["ms_step"] / ms["ref"][i]["ms_step"] for i in rounds) for s in ("new", "new02")}
    fmt = lambda s: ", ".join(f"{ms[s][i]['ms_step']:.2f}" for i in rounds)  # noqa: E731
    ok = lambda x: "yes" if x <= 1.15 else "**no**"  # noqa: E731
    a, b = med["new"] / med["ref"], med["new02"] / med["ref"]
    print(f"| {c} | {fmt('ref')} | {fmt('new')} | {a:.2f} ({per['new']:.2f}) | {ok(max(a, per['new']))} "
          f"| {b:.2f} ({per['new02']:.2f}) | {ok(max(b, per['new02']))} |")
wl = HERE / "workload.jsonl"  # counted once, not per campaign
if wl.exists():
    print()
    print("| controller | side | grid cells per cycle | rollout steps with a relevant pedestrian per cycle | pedestrians |")
    print("|---|---|---|---|---|")
    for line in wl.read_text().splitlines():
        r = json.loads(line)
        print(f"| {r['controller']} | {r['side']} | {r['cells_per_cycle']:,.0f} | {r['steps_per_cycle']:.1f} "
              f"| {r['peds_per_cycle']:.1f} |")
