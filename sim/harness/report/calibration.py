"""Calibration of the executed-step risk P̂_t against the labels C_t (paper §V-C-1).

Binning (``make_edges``), the reliability table (per bin: count, mean P̂, observed
frequency of C_t with a 95 % Wilson interval) and the Murphy decomposition of the Brier
score over the same bins::

    BS = REL - RES + UNC + WBV - 2 WBC

    REL = 1/N Σ_k n_k (f̄_k - ō_k)²          reliability (lower is better)
    RES = 1/N Σ_k n_k (ō_k - ō)²            resolution (higher is better)
    UNC = ō (1 - ō)                          uncertainty of the labels
    WBV = 1/N Σ_k Σ_{i∈k} (f_i - f̄_k)²      within-bin variance of the forecasts
    WBC = 1/N Σ_k Σ_{i∈k} (f_i - f̄_k)(o_i - ō_k)   within-bin covariance

The classical three-term form REL − RES + UNC equals BS up to the within-bin terms
(Stephenson et al. 2008); both are reported, and with ``unique`` binning (one bin per
distinct forecast value) the within-bin terms vanish and the identity is exact.

Bins, because P̂ is mostly tiny: ``log`` (default) — one bin [0, p_min) for the
near-zero forecasts, then ``n_bins`` log-spaced bins from p_min = 1e-6 to 1 (the last
closed at 1); ``quantile`` — edges at the forecast quantiles (ties merged, so there may
be fewer bins); ``unique`` — one bin per distinct value. Steps with NaN P̂ (Vanilla)
are dropped.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from sim.harness import runfolder

P_MIN = 1e-6
BIN_SCHEMES = ("log", "quantile", "unique")
_H_COL = re.compile(r"^p_hat_h(\d+)$")


def make_edges(p: np.ndarray, scheme: str = "log", n_bins: int = 12, p_min: float = P_MIN) -> np.ndarray:
    """Bin edges (ascending, first 0 and last 1 for ``log``) for forecasts ``p``."""
    p = np.asarray(p, float)
    p = p[np.isfinite(p)]
    if scheme == "log":
        return np.concatenate([[0.0], np.logspace(np.log10(p_min), 0.0, n_bins + 1)])
    if scheme == "quantile":
        if len(p) == 0:
            return np.array([0.0, 1.0])
        q = np.quantile(p, np.linspace(0.0, 1.0, n_bins + 1))
        q[0], q[-1] = min(q[0], 0.0), max(q[-1], 1.0)
        return np.unique(q)
    if scheme == "unique":
        u = np.unique(p)
        if len(u) == 0:
            return np.array([0.0, 1.0])
        # one bin per value: edges halfway between neighbours
        mids = (u[:-1] + u[1:]) / 2.0
        return np.concatenate([[min(0.0, u[0])], mids, [max(1.0, u[-1]) + 1e-12]])
    raise ValueError(f"unknown binning {scheme!r} (choose from: {', '.join(BIN_SCHEMES)})")


def assign_bins(p: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin index of each forecast: bins are [e_i, e_{i+1}), the last one closed."""
    idx = np.searchsorted(edges, np.asarray(p, float), side="right") - 1
    return np.clip(idx, 0, len(edges) - 2)


def _clean(p, y) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(p, float)
    y = np.asarray(y, float)
    ok = np.isfinite(p) & np.isfinite(y)
    return p[ok], y[ok]


def wilson(k: np.ndarray, n: np.ndarray, z: float = 1.96) -> tuple[np.ndarray, np.ndarray]:
    """95 % Wilson score interval of k successes in n trials (NaN where n = 0)."""
    k, n = np.asarray(k, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        ph = k / n
        den = 1.0 + z * z / n
        centre = (ph + z * z / (2 * n)) / den
        half = z * np.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / den
    return centre - half, centre + half


def reliability_table(p, y, edges: np.ndarray) -> pd.DataFrame:
    """Per bin: lo, hi, n, n_pos, p_mean (mean forecast), obs_freq (mean label),
    obs_lo/obs_hi (Wilson 95 %). Empty bins are kept (n = 0, means NaN)."""
    p, y = _clean(p, y)
    nb = len(edges) - 1
    b = assign_bins(p, edges)
    n = np.bincount(b, minlength=nb).astype(float)
    sp = np.bincount(b, weights=p, minlength=nb)
    sy = np.bincount(b, weights=y, minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        pm, om = sp / n, sy / n
    lo, hi = wilson(sy, n)
    return pd.DataFrame({"bin": np.arange(nb), "lo": edges[:-1], "hi": edges[1:], "n": n.astype(int),
                         "n_pos": sy.astype(int), "p_mean": pm, "obs_freq": om, "obs_lo": lo, "obs_hi": hi})


def brier_decomposition(p, y, edges: np.ndarray | None = None, scheme: str = "log",
                        n_bins: int = 12) -> dict:
    """Brier score and its binned Murphy decomposition (module docstring); ``edges``
    overrides ``scheme``/``n_bins``. Also ``apr`` [%] = 100 mean P̂, ``base_rate`` ō
    [%], ``log_loss`` (P̂ clipped to [1e-6, 1 − 1e-6]), ``n`` steps, ``n_bins`` used,
    ``residual`` = BS − (REL − RES + UNC) (= WBV − 2 WBC up to rounding)."""
    p, y = _clean(p, y)
    nan = float("nan")
    if len(p) == 0:
        return {k: nan for k in ("brier", "reliability", "resolution", "uncertainty", "wbv", "wbc", "residual",
                                 "apr", "base_rate", "log_loss")} | {"n": 0, "n_bins": 0}
    if edges is None and scheme == "unique":
        _, b = np.unique(p, return_inverse=True)  # exact: one bin per distinct value
        nb = int(b.max()) + 1
    else:
        if edges is None:
            edges = make_edges(p, scheme, n_bins)
        b = assign_bins(p, edges)
        nb = len(edges) - 1
    N = float(len(p))
    n = np.bincount(b, minlength=nb).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        fbar = np.bincount(b, weights=p, minlength=nb) / n
        obar = np.bincount(b, weights=y, minlength=nb) / n
    used = n > 0
    o = y.mean()
    rel = float(np.sum(n[used] * (fbar[used] - obar[used]) ** 2) / N)
    res = float(np.sum(n[used] * (obar[used] - o) ** 2) / N)
    unc = float(o * (1.0 - o))
    df = p - fbar[b]
    wbv = float(np.sum(df ** 2) / N)
    wbc = float(np.sum(df * (y - obar[b])) / N)
    brier = float(np.mean((p - y) ** 2))
    pc = np.clip(p, P_MIN, 1.0 - P_MIN)
    ll = float(-np.mean(y * np.log(pc) + (1.0 - y) * np.log(1.0 - pc)))
    return {"brier": brier, "reliability": rel, "resolution": res, "uncertainty": unc, "wbv": wbv, "wbc": wbc,
            "residual": brier - (rel - res + unc), "apr": float(100.0 * p.mean()), "base_rate": float(100.0 * o),
            "log_loss": ll, "n": int(N), "n_bins": int(used.sum())}


def describe_bins(scheme: str, n_bins: int, p_min: float = P_MIN) -> str:
    if scheme == "log":
        return (f"log-spaced: [0, {p_min:g}) plus {n_bins} log-spaced bins from {p_min:g} to 1 "
                f"({n_bins / -np.log10(p_min):.3g} per decade)")
    if scheme == "quantile":
        return f"quantile: {n_bins} bins at the forecast quantiles (tied edges merged)"
    return "unique: one bin per distinct forecast value (decomposition exact)"


# ----------------------------------------------------------------------------- steps.parquet

def horizon_steps(columns: Iterable[str]) -> list[int]:
    """Horizon steps h with both ``p_hat_h{h}`` and ``c_t_h{h}`` among ``columns``."""
    cols = set(columns)
    return sorted(int(m.group(1)) for c in cols if (m := _H_COL.match(c)) and f"c_t_h{m.group(1)}" in cols)


def read_step_predictions(run_dir: Path, corrupt: list | None = None
                          ) -> tuple[pd.DataFrame | None, pd.DataFrame | None, str | None]:
    """(executed-step frame [p_hat, c_t], per-horizon frame [h, p_hat, c_t] or None, note).

    Only the needed columns are read. Rows with NaN P̂ are dropped; ``None`` with a note
    when the file is missing, unreadable, or has no P̂ column. An unreadable file is
    also appended to ``corrupt`` as (path, reason)."""
    path = Path(run_dir) / runfolder.STEPS
    if not path.is_file():
        return None, None, "no steps.parquet"
    try:
        names = runfolder.step_columns(run_dir)
        hs = horizon_steps(names)
        want = [c for c in ("p_hat", "c_t") if c in names]
        want += [c for h in hs for c in (f"p_hat_h{h}", f"c_t_h{h}")]
        if "p_hat" not in names or "c_t" not in names:
            return None, None, "steps.parquet has no p_hat/c_t columns"
        tab = runfolder.read_steps(run_dir, columns=want)
    except Exception as exc:  # corrupt parquet: skip this run's steps, and name the file
        if corrupt is not None:
            corrupt.append((str(path), " ".join(f"{type(exc).__name__}: {exc}".split())[:200]))
        return None, None, f"unreadable steps.parquet ({type(exc).__name__})"
    ex = pd.DataFrame({"p_hat": pd.to_numeric(tab["p_hat"], errors="coerce").astype("float64"),
                       "c_t": tab["c_t"].astype(float)})
    ex = ex[np.isfinite(ex["p_hat"].to_numpy())]
    hor = None
    if hs:
        parts = []
        for h in hs:
            ph = pd.to_numeric(tab[f"p_hat_h{h}"], errors="coerce").astype("float64")
            part = pd.DataFrame({"h": h, "p_hat": ph, "c_t": tab[f"c_t_h{h}"].astype(float)})
            parts.append(part[np.isfinite(part["p_hat"].to_numpy()) & np.isfinite(part["c_t"].to_numpy())])
        hor = pd.concat(parts, ignore_index=True)
    return ex, hor, None
