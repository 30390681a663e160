"""ratio_table.py RAW...: the reference-normalised table of campaign_ref.sh output (its probe lines, then
the bench rows prefixed with round and side). The needed ratios: the issue's targets over the rtf at
which the issue measured the reference code on its idle machine (Vanilla 3.0x, DUCCT 2.0x; DRA,
which the issue did not give, 1.81/1.99 of DUCCT's, the ratio of the third round's idle run)."""
import sys, re, statistics as st
rows = {}  # (round, side, ctrl) -> (rtf, ms, core)
probes = {}
for f in sys.argv[1:]:
    tag = f
    for line in open(f):
        m = re.match(r"\S+ round=(\d+) side=(\w+) probe py_loop_s=([\d.]+)", line)
        if m: probes[(tag, int(m[1]), m[2])] = float(m[3]); continue
        m = re.match(r"round=(\d+) side=(\w+)\s+(\w+)\s+(\w+)\s+\S+\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)", line)
        if m: rows[(tag, int(m[1]), m[2], m[3])] = (float(m[5]), float(m[6]), float(m[7]))
rounds = sorted({(t, r) for t, r, _, _ in rows})
target = {"vanilla": (10.0, 3.0), "dra": (4.0, 1.81 / 1.99 * 2.0), "ducct": (4.0, 2.0)}
print(f"{len(rounds)} rounds\n")
print("| controller | rtf ref min / median / max | rtf HEAD min / median / max | HEAD / ref per round: min / median / max | needed ratio = target / issue's ref rtf | rounds at or above it | HEAD rtf at the issue's speed (its ref rtf × median ratio) | HEAD MPPI core [M rollout-steps/s] min / median / max |")
print("|---|---|---|---|---|---|---|---|")
for c in ("vanilla", "dra", "ducct"):
    ref = [rows[(t, r, "ref", c)][0] for t, r in rounds if (t, r, "ref", c) in rows]
    new = [rows[(t, r, "new", c)][0] for t, r in rounds if (t, r, "new", c) in rows]
    rat = [rows[(t, r, "new", c)][0] / rows[(t, r, "ref", c)][0] for t, r in rounds
           if (t, r, "new", c) in rows and (t, r, "ref", c) in rows]
    tg, base = target[c]
    f = lambda v: f"{min(v):.2f} / {st.median(v):.2f} / {max(v):.2f}"
    core = [rows[(t, r, "new", c)][2] for t, r in rounds if (t, r, "new", c) in rows]
    ok = sum(x >= tg / base for x in rat)
    print(f"| {c} | {f(ref)} | {f(new)} | {f(rat)} | {tg:g} / {base:.2f} = {tg / base:.2f} | {ok} of {len(rat)} | {base * st.median(rat):.1f} | {f(core)} |")
print("\nper round (rtf ref, rtf HEAD, ratio; probe py_loop s ref / HEAD):")
for t, r in rounds:
    parts = []
    for c in ("vanilla", "dra", "ducct"):
        a, b = rows.get((t, r, "ref", c)), rows.get((t, r, "new", c))
        if a and b: parts.append(f"{c} {a[0]:.2f} {b[0]:.2f} {b[0]/a[0]:.2f}")
    print(f"{t.rsplit('/', 1)[-1].removesuffix('.txt')} round {r}: " + "; ".join(parts) + f"; probe {probes.get((t, r, 'ref'), float('nan')):.3f} / {probes.get((t, r, 'new'), float('nan')):.3f}")
