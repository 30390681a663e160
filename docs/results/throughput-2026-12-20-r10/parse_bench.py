import sys, collections, statistics as st
rows = []
for line in open(sys.argv[1]):
    p = line.split()
    if len(p) < 10: continue
    t, tree, ctrl, comp = p[0], p[1], p[2], p[3]
    v = p[4:]
    d = dict(tree=tree, ctrl=ctrl, comp=comp.split("=")[1], rtf=float(v[3]), ms=float(v[4]), core=float(v[5]), physics=float(v[7]),
             sensors=float(v[8]), tracking=float(v[10]), prediction=float(v[11]), consistency=float(v[12]), controller=float(v[13]), other=float(v[14]))
    rows.append(d)
g = collections.defaultdict(list)
for r in rows: g[(r["ctrl"], r["comp"], r["tree"])].append(r)
print(f"{'ctrl':8s} {'mode':4s} {'tree':4s} {'rtf':>18s} {'ms/step':>18s} {'ctrl ms':>18s} {'physics':>16s} {'ctrl/phys':>16s} {'ms/phys':>16s}")
for k in sorted(g):
    rs = g[k]
    f = lambda key: " ".join(f"{r[key]:.2f}" for r in rs)
    cp = " ".join(f"{r['controller']/r['physics']:.2f}" for r in rs)
    mp = " ".join(f"{r['ms']/r['physics']:.1f}" for r in rs)
    print(f"{k[0]:8s} {k[1]:4s} {k[2]:4s} {f('rtf'):>18s} {f('ms'):>18s} {f('controller'):>18s} {f('physics'):>16s} {cp:>16s} {mp:>16s}")
print()
for k in sorted(g):
    rs = g[k]
    print(k, "core_Msteps", " ".join(f"{r['core']:.2f}" for r in rs), "| other", " ".join(f"{r['other']:.2f}" for r in rs), "| tracking", " ".join(f"{r['tracking']:.2f}" for r in rs))
