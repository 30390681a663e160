"""NEES samples of the run folders, pooled per calibration setup, against χ²(2)
(paper fig:L2_verification; docs/design.md §6 and §10).

The reader is tolerant of the file's layout, because it is written by
``ducct.estimation.consistency``: ``nees.parquet`` in long format (a ``kind`` column —
``loc``/``localization`` or ``pred``/``prediction`` — a ``value`` or ``nees`` column and,
for prediction, the horizon step ``h``), or wide (columns ``nees_loc`` / ``nees_pred``
or ``loc`` / ``pred``), or two files ``nees_loc.parquet`` / ``nees_pred.parquet``. A run
without any of these is skipped (the figure notes how many).

Samples are pooled as sparse histograms of width ``BIN_W`` = 0.25 (counts per bin
index), so thousands of runs with millions of samples each stay cheap. The L2
divergence of Tsuei et al. is the one of ``ducct.estimation.consistency``: histogram
density on bins of 0.25 from 0, evaluated on the grid x = 0, 0.01, … up to
max(NEES_max, χ²₂.ppf(0.9999)), D = sqrt(trapezoid((χ²₂.pdf − p̂)²)) — computed from the
pooled counts (exact, see :func:`l2_divergence`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ducct.estimation.consistency import l2_from_bin_counts
from sim.harness import runfolder

BIN_W = 0.25  # histogram bin width, as ducct.estimation.consistency.l2_divergence
GRID_STEP = 0.01
KIND_ALIASES = {"loc": "loc", "localization": "loc", "localisation": "loc",
                "pred": "pred", "prediction": "pred"}


def _norm_kind(v) -> str | None:
    return KIND_ALIASES.get(str(v).strip().lower())


def read_nees(run_dir: Path, corrupt: list | None = None) -> pd.DataFrame | None:
    """The run's NEES samples as a long frame [kind ∈ {loc, pred}, h (NaN for loc), value,
    t (the time the sample was scored; NaN when the file has no t)],
    or None if the run has none or they are unreadable (then (file, reason) is appended
    to ``corrupt``)."""
    run_dir = Path(run_dir)
    files = [(run_dir / runfolder.NEES, None)] if (run_dir / runfolder.NEES).is_file() else \
        [(run_dir / f"nees_{k}.parquet", k) for k in ("loc", "pred") if (run_dir / f"nees_{k}.parquet").is_file()]
    parts = []
    for path, kind in files:
        try:
            parts.append(_normalise(runfolder.read_parquet(path), kind))
        except Exception as exc:  # unreadable parquet: leave it out, and name it
            if corrupt is not None:
                corrupt.append((str(path), " ".join(f"{type(exc).__name__}: {exc}".split())[:200]))
    parts = [p for p in parts if p is not None]
    return pd.concat(parts, ignore_index=True) if parts else None


def _normalise(df: pd.DataFrame, kind: str | None) -> pd.DataFrame | None:
    cols = {c.lower(): c for c in df.columns}
    hcol = next((cols[c] for c in ("h", "horizon", "step_h", "k") if c in cols), None)
    vcol = next((cols[c] for c in ("value", "nees") if c in cols), None)
    kcol = next((cols[c] for c in ("kind", "source", "module", "type") if c in cols), None)
    if vcol is not None and (kcol is not None or kind is not None):
        out = pd.DataFrame({
            "kind": df[kcol].map(_norm_kind) if kcol is not None else kind,
            "h": pd.to_numeric(df[hcol], errors="coerce") if hcol is not None else np.nan,
            "value": pd.to_numeric(df[vcol], errors="coerce"),
            "t": pd.to_numeric(df[cols["t"]], errors="coerce") if "t" in cols else np.nan,
        })
    else:  # wide: one column per kind
        parts = []
        for name, col in cols.items():
            k = _norm_kind(name.removeprefix("nees_"))
            if k is not None:
                parts.append(pd.DataFrame({"kind": k,
                                           "h": pd.to_numeric(df[hcol], errors="coerce") if hcol else np.nan,
                                           "value": pd.to_numeric(df[col], errors="coerce"),
                                           "t": pd.to_numeric(df[cols["t"]], errors="coerce") if "t" in cols else np.nan}))
        if not parts:
            return None
        out = pd.concat(parts, ignore_index=True)
    out = out[out["kind"].notna() & np.isfinite(out["value"].to_numpy(dtype=float))]
    out.loc[out["kind"] == "loc", "h"] = np.nan
    return out.reset_index(drop=True) if len(out) else None


@dataclass
class SparseHistogram:
    """Counts of samples per bin index ⌊x / width⌋ (x ≥ 0), plus exact sum and max."""

    width: float = BIN_W
    counts: pd.Series = field(default_factory=lambda: pd.Series(dtype="int64"))
    n: int = 0
    total: float = 0.0
    vmax: float = 0.0

    def add(self, values) -> None:
        v = np.asarray(values, float)
        v = v[np.isfinite(v) & (v >= 0)]
        if not len(v):
            return
        idx = np.floor(v / self.width)  # float: a 1e26 outlier would overflow int64
        vc = pd.Series(idx).value_counts()
        self.counts = vc if self.counts.empty else self.counts.add(vc, fill_value=0).astype("int64")
        self.n += len(v)
        self.total += float(v.sum())
        self.vmax = max(self.vmax, float(v.max()))

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else float("nan")

    def density(self, edges: np.ndarray) -> np.ndarray:
        """Histogram density on coarser ``edges`` (multiples of the width); the mass
        beyond the last edge is left out (but counted in the normalisation)."""
        if not self.n:
            return np.zeros(len(edges) - 1)
        x = self.counts.index.to_numpy() * self.width + self.width / 2
        c = self.counts.to_numpy(float)
        h, _ = np.histogram(x, bins=edges, weights=c)
        return h / (self.n * np.diff(edges))

    def share_above(self, x: float) -> float:
        if not self.n:
            return float("nan")
        return float(self.counts[self.counts.index.to_numpy() * self.width >= x].sum() / self.n)


def l2_divergence(hist: SparseHistogram, dof: int = 2, grid_step: float = GRID_STEP) -> float:
    """Tsuei et al.'s L2 divergence of the pooled counts: the episode's definition
    (``ducct.estimation.consistency.l2_from_bin_counts``), so outliers of 10^6 cost nothing."""
    if not hist.n:
        return float("nan")
    return l2_from_bin_counts(hist.counts.index.to_numpy(float), hist.counts.to_numpy(float), hist.vmax, dof,
                              hist.width, grid_step)


@dataclass
class NeesPool:
    """Pooled NEES per (kind, setup): histograms, and prediction means per horizon step."""

    hists: dict[tuple[str, str], SparseHistogram] = field(default_factory=dict)
    horizon: dict[tuple[str, int], list[float]] = field(default_factory=dict)  # (setup, h) -> [sum, n]
    runs_with: int = 0
    runs_without: int = 0

    def add(self, nees: pd.DataFrame | None, loc_setup: str, pred_setup: str) -> None:
        if nees is None or nees.empty:
            self.runs_without += 1
            return
        self.runs_with += 1
        for kind, setup in (("loc", loc_setup), ("pred", pred_setup)):
            vals = nees.loc[nees["kind"] == kind]
            if vals.empty:
                continue
            self.hists.setdefault((kind, str(setup)), SparseHistogram()).add(vals["value"].to_numpy())
            if kind == "pred" and vals["h"].notna().any():
                g = vals.dropna(subset=["h"]).groupby("h")["value"].agg(["sum", "count"])
                for h, (s, c) in g.iterrows():
                    acc = self.horizon.setdefault((str(setup), int(h)), [0.0, 0])
                    acc[0] += float(s)
                    acc[1] += int(c)

    def summary(self) -> pd.DataFrame:
        rows = [{"kind": k, "setup": s, "n": h.n, "nees_mean": h.mean, "l2": l2_divergence(h),
                 "share_above_chi2_p99": h.share_above(float(stats.chi2.ppf(0.99, 2)))}
                for (k, s), h in sorted(self.hists.items())]
        return pd.DataFrame(rows, columns=["kind", "setup", "n", "nees_mean", "l2", "share_above_chi2_p99"])

    def horizon_frame(self) -> pd.DataFrame:
        rows = [{"setup": s, "h": h, "n": n, "nees_mean": tot / n if n else np.nan}
                for (s, h), (tot, n) in sorted(self.horizon.items())]
        return pd.DataFrame(rows, columns=["setup", "h", "n", "nees_mean"])
