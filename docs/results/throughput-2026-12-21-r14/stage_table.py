"""campref_stages.py DIR...: stage medians [ms per step] over the rounds, reference code against HEAD (bench JSON lines)."""
import sys, json, glob, statistics as st, collections
runs = collections.defaultdict(list)  # (side, ctrl) -> rows
for d in sys.argv[1:]:
    for f in glob.glob(f"{d}/campref_*_*.json"):
        side = f.rsplit("/", 1)[1].split("_")[1]
        for line in open(f):
            if line.strip():
                r = json.loads(line)
                runs[(side, r["controller"])].append(r)
stages = ["rtf", "ms_step", "core_Msteps", "physics_ms", "sensors_ms", "localization_ms", "tracking_ms", "prediction_ms",
          "consistency_ms", "controller_ms", "other_ms", "ctrl.rollout_ms", "ctrl.costmap_ms", "ctrl.risk_ms", "ctrl.weights_ms"]
print("Medians over the rounds of each run's value (stage columns: the run's median ms per step).\n")
print("| quantity | " + " | ".join(f"{c} before | {c} after" for c in ("vanilla", "dra", "ducct")) + " |")
print("|---|" + "---|---|" * 3)
for s in stages:
    cells = []
    for c in ("vanilla", "dra", "ducct"):
        for side in ("ref", "new"):
            v = [r[s] for r in runs[(side, c)] if s in r and r[s] is not None]
            cells.append(f"{st.median(v):.2f}" if v else "–")
    print(f"| {s.removesuffix('_ms')} | " + " | ".join(cells) + " |")
print("\nruns per cell:", {f"{k[0]} {k[1]}": len(v) for k, v in sorted(runs.items())})
