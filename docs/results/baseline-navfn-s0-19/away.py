"""Distance each run drives away from the goal (the sum of its steps towards -x) and where its
timeouts end, per scenario x controller, for each sweep folder given:

    python away.py SWEEP_DIR [SWEEP_DIR ...]
"""
import pandas as pd, numpy as np, json, glob, sys
rows=[]
for sweep in sys.argv[1:]:
    for d in sorted(glob.glob(f"{sweep}/controller=*")):
        ep=json.load(open(d+"/episode.json"))
        s=pd.read_parquet(d+"/steps.parquet", columns=["t","x","v"])
        dx=np.diff(s.x.values)
        rows.append({"sweep":sweep.rstrip("/").split("/")[-1],"controller":ep.get("controller", d.split("controller=")[1].split(",")[0]),"scenario":d.split("scenario=")[1].split(",")[0],
                     "outcome":ep["outcome"],"away_m":-dx[dx<0].sum(),"end_x":s.x.values[-1]})
df=pd.DataFrame(rows)
print(df.groupby(["scenario","controller","sweep"]).agg(away_med=("away_m","median"),away_mean=("away_m","mean")).unstack().round(1).to_string())
print(df[(df.outcome=="timeout")].groupby(["sweep","scenario","controller"]).agg(n=("end_x","size"),end_x=("end_x","median"),away=("away_m","median")).round(1).to_string())
