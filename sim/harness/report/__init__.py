"""``ducct-report``: the paper's tables and figures from ducct-run sweeps.

Usage::

    ducct-report multirun/baseline multirun/ablation --out report/   # or python -m sim.harness.report
        [--over success|all] [--by sweep] [--bins log|quantile|unique] [--n-bins 12]
        [--compare auto|yes|no] [--nees-scenario c9p9] [--no-paper] [--no-figures] [-q]
    ducct-report RUN_DIR [--record-every N]        # one run folder: see :mod:`.run`

Each DIR is searched recursively for run folders (``.hydra/config.yaml``); the output
goes to the first DIR's ``report/`` unless ``--out``. The file list is in :mod:`.build`.

Modules (each usable on its own):

- :mod:`.collect` — find run folders, read ``.hydra/*`` and ``episode.json`` into the
  summary frame (``collect_runs``), statuses success / timeout / failed / incomplete / corrupt;
- :mod:`.aggregate` — the pure aggregation (``aggregate``: means/stds over successful
  runs with ddof = 1, or over every finished run with ``over="all"``; SR over success +
  timeout) and the metric specs (``METRICS``, every label with its unit);
- :mod:`.tables` — ``baseline_table``, ``ablation_table``, ``sweep_table`` → ``TableData``
  (Markdown, LaTeX booktabs, rich), best per scenario in bold (never SR 0 or an empty
  cell), the paper's values beside rows of the paper's setup only, warnings;
- :mod:`.calibration` — binning, reliability table, Brier score with Murphy decomposition;
- :mod:`.nees` — tolerant NEES reader, pooled sparse histograms, L2 divergence;
- :mod:`.compare` — pooled calibration per group and the risk-model variant comparison;
- :mod:`.online` — ``online_section``: online calibration (none beside aci / aci_cdt) and its coverage profiles;
- :mod:`.figures` — the PNGs; :mod:`.build` — ``build_report`` writes it all;
  :mod:`.run` — ``run_report``, the one-run report; :mod:`.rescore` — offline re-scoring;
  :mod:`.cli` — ``main`` (the console script).
"""

from sim.harness.report.aggregate import METRICS, aggregate
from sim.harness.report.build import Report, build_report
from sim.harness.report.calibration import brier_decomposition, make_edges, reliability_table
from sim.harness.report.collect import Collection, collect_runs, find_run_dirs, read_run
from sim.harness.report.tables import TableData, ablation_table, baseline_table

__all__ = ["METRICS", "Collection", "Report", "TableData", "ablation_table", "aggregate", "baseline_table",
           "brier_decomposition", "build_report", "collect_runs", "find_run_dirs", "main", "make_edges",
           "read_run", "reliability_table"]


def main(argv: list[str] | None = None) -> int:
    """The console script (see :mod:`.cli`)."""
    from sim.harness.report.cli import main as _main

    return _main(argv)
