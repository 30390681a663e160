"""Motion and failure counts per ablation cell from a report's summary.csv (markdown):

    python docs/results/ablation-navigator-s0-9/motion.py REPORT_DIR
"""

import sys

import pandas as pd

from sim.harness.report.agreement import frame_markdown

s = pd.read_csv(f"{sys.argv[1]}/summary.csv")
g = s.groupby(["scenario", "pred_setup", "loc_setup"])
t = g.agg(runs=("outcome", "size"), timeouts=("outcome", lambda x: int((x == "timeout").sum())),
          aborted=("outcome", lambda x: int((x == "aborted").sum())),
          false_arrivals=("outcome", lambda x: int((x == "false_arrival").sum())),
          wall_contact_runs=("wall_contact", "sum"), wall_contact_s_max=("wall_contact_s", "max"),
          reverse_s_median=("reverse_s", "median"), stopped_s_median=("stopped_s", "median")).round(2).reset_index()
print(frame_markdown(t))
