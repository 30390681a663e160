"""The before/after table of README.md from JSON_DIR/campref_{ref,new}_{1..N}.json:

    python docs/results/throughput-navigator-2026-12-25/table.py [JSON_DIR [AFTER_COMMIT]]

(default: this folder's json/, after = 1ee9c88)
"""

import json
import statistics as st
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
JSON_DIR = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "json"
AFTER = sys.argv[2] if len(sys.argv) > 2 else "1ee9c88"
rows: dict = {}
for f in sorted(JSON_DIR.glob("campref_*_*.json")):
    side = f.stem.split("_")[1]
    for line in f.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            rows.setdefault((r["controller"], side), []).append(r)
print(f"| controller (c9p9, 20 s sim, one core) | before: ms_step per round (726deb8) | after: ms_step per round ({AFTER}) "
      "| median after / before | within 15 % | median of the per-step medians [ms], before → after: controller, risk stage |")
print("|---|---|---|---|---|---|")
for c in ("vanilla", "dra", "ducct"):
    b, a = rows[(c, "ref")], rows[(c, "new")]
    mb, ma = st.median(r["ms_step"] for r in b), st.median(r["ms_step"] for r in a)
    med = lambda rs, k: st.median(r[k] for r in rs) if all(k in r for r in rs) else float("nan")
    stages = f"{med(b, 'controller_ms'):.2f} → {med(a, 'controller_ms'):.2f}, {med(b, 'ctrl.risk_ms'):.2f} → {med(a, 'ctrl.risk_ms'):.2f}"
    print(f"| {c} | {', '.join('%.2f' % r['ms_step'] for r in b)} | {', '.join('%.2f' % r['ms_step'] for r in a)} "
          f"| {ma / mb:.2f} | {'yes' if ma / mb <= 1.15 else '**no**'} | {stages} |")
