"""paired_table.py JSON_DIR: the session start (side ref = 6dfe9e9) against this round's code
(side new) from campaign_ref.sh's JSON records: per controller, the medians over the rounds of
rtf, ms per step and the stage medians, and the per-round ratio new / start of ms per step."""
import collections, glob, json, statistics as st, sys

runs = collections.defaultdict(dict)  # (ctrl, side) -> {round: row}
for f in glob.glob(f"{sys.argv[1]}/campref_*_*.json"):
    side, rnd = f.rsplit("/", 1)[1].removesuffix(".json").split("_")[1:]
    for line in open(f):
        if line.strip():
            r = json.loads(line)
            runs[(r["controller"], side)][int(rnd)] = r
keys = ["rtf", "ms_step", "core_Msteps", "physics_ms", "sensors_ms", "tracking_ms", "prediction_ms", "consistency_ms",
        "controller_ms", "other_ms"]
print("| controller | quantity | start (6dfe9e9) | this round | ratio per round: median (min–max) |")
print("|---|---|---|---|---|")
for c in ("vanilla", "dra", "ducct"):
    a, b = runs[(c, "ref")], runs[(c, "new")]
    rounds = sorted(set(a) & set(b))
    for k in keys:
        ra = [a[i][k] for i in rounds]
        rb = [b[i][k] for i in rounds]
        rat = [y / x for x, y in zip(ra, rb)]
        print(f"| {c} | {k.removesuffix('_ms')} | {st.median(ra):.3f} | {st.median(rb):.3f} | "
              f"{st.median(rat):.3f} ({min(rat):.3f}–{max(rat):.3f}) |")
print(f"\n{len(rounds)} rounds")
