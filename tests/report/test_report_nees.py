"""The tolerant NEES reader, the pooled histograms and the L2 divergence."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sim.harness.report.nees import NeesPool, SparseHistogram, l2_divergence, read_nees


def dense_l2(x, bin_width=0.25, step=0.01, dof=2):
    """docs/design.md §10 / consistency.py's definition, written out densely."""
    xmax = max(x.max(), stats.chi2.ppf(0.9999, dof))
    grid = np.arange(0.0, xmax + step, step)
    edges = np.arange(0.0, grid[-1] + bin_width + 1e-12, bin_width)
    hist, edges = np.histogram(x, bins=edges, density=True)
    p = hist[np.clip(np.searchsorted(edges, grid, side="right") - 1, 0, hist.size - 1)]
    return np.sqrt(np.trapezoid((stats.chi2.pdf(grid, dof) - p) ** 2, grid))


@pytest.mark.parametrize("scale,outliers", [(1.0, []), (0.3, []), (6.0, []), (1.0, [1499.99, 1500.3, 20003.1])])
def test_l2_matches_dense_definition(scale, outliers):
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.chisquare(2, 3000) * scale, outliers])
    h = SparseHistogram()
    h.add(x[:1000])
    h.add(x[1000:])  # pooled in two parts
    assert h.n == len(x) and h.mean == pytest.approx(x.mean())
    assert l2_divergence(h) == pytest.approx(dense_l2(x), rel=1e-9)
    from ducct.estimation.consistency import l2_divergence as episode_l2

    assert l2_divergence(h) == pytest.approx(episode_l2(x), rel=1e-12)  # one implementation, pooled or not


def test_read_long_wide_and_split(tmp_path):
    long = pd.DataFrame({"kind": ["loc", "pred", "pred", "other"], "t": 0.0, "h": [0, 1, 2, 0], "id": -1,
                         "value": [1.0, 2.0, np.nan, 4.0]})
    (tmp_path / "a").mkdir()
    long.to_parquet(tmp_path / "a" / "nees.parquet")
    a = read_nees(tmp_path / "a")
    assert a["kind"].tolist() == ["loc", "pred"] and np.isnan(a["h"].iloc[0]) and a["h"].iloc[1] == 1
    (tmp_path / "b").mkdir()
    pd.DataFrame({"h": [1, 2], "nees_loc": [1.0, 3.0], "nees_pred": [2.0, 5.0]}).to_parquet(tmp_path / "b" / "nees.parquet")
    b = read_nees(tmp_path / "b")
    assert sorted(b.loc[b["kind"] == "pred", "value"]) == [2.0, 5.0]
    (tmp_path / "c").mkdir()
    pd.DataFrame({"nees": [1.5]}).to_parquet(tmp_path / "c" / "nees_loc.parquet")
    c = read_nees(tmp_path / "c")
    assert c["kind"].tolist() == ["loc"] and c["value"].tolist() == [1.5]
    (tmp_path / "d").mkdir()
    assert read_nees(tmp_path / "d") is None
    (tmp_path / "d" / "nees.parquet").write_bytes(b"garbage")
    assert read_nees(tmp_path / "d") is None


def test_pool_per_setup_and_horizon():
    pool = NeesPool()
    df = pd.DataFrame({"kind": ["loc", "loc", "pred", "pred", "pred"], "h": [np.nan, np.nan, 1, 1, 2],
                       "value": [1.0, 3.0, 2.0, 4.0, 10.0]})
    pool.add(df, "over", "under")
    pool.add(df, "over", "standard")
    pool.add(None, "over", "under")
    assert (pool.runs_with, pool.runs_without) == (2, 1)
    s = pool.summary().set_index(["kind", "setup"])
    assert s.loc[("loc", "over"), "n"] == 4 and s.loc[("loc", "over"), "nees_mean"] == 2.0
    assert s.loc[("pred", "under"), "nees_mean"] == pytest.approx(16 / 3)
    hz = pool.horizon_frame().set_index(["setup", "h"])
    assert hz.loc[("under", 1), "nees_mean"] == 3.0 and hz.loc[("under", 2), "nees_mean"] == 10.0
