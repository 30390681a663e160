"""Issue 13 §3: NEES bookkeeping in bounded memory; non-finite samples counted, not
averaged; the logs are written even when the summary fails."""

import numpy as np
import pytest
import torch
from scipy import stats

from ducct.estimation.consistency import ConsistencyAccumulator, l2_divergence
from ducct.messages import PredictionTube
from sim.harness import runfolder


def l2_reference(x, dof=2, bin_width=0.25, grid_step=0.01):
    """docs/design.md §10 as first written: the dense grid up to max(NEES) (brute force)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    xmax = max(float(x.max()), float(stats.chi2.ppf(0.9999, dof)))
    grid = np.arange(0.0, xmax + grid_step, grid_step)
    edges = np.arange(0.0, grid[-1] + bin_width + 1e-12, bin_width)
    hist, edges = np.histogram(x, bins=edges, density=True)
    idx = np.clip(np.searchsorted(edges, grid, side="right") - 1, 0, hist.size - 1)
    diff = stats.chi2.pdf(grid, dof) - hist[idx]
    return float(np.sqrt(np.trapezoid(diff * diff, grid)))


@pytest.mark.parametrize("scale", [0.5, 1.0, 3.0])
def test_l2_unchanged_for_normal_values(scale):
    x = scale * np.random.default_rng(1).chisquare(2, 3000)
    assert l2_divergence(x) == pytest.approx(l2_reference(x), rel=1e-12)


@pytest.mark.parametrize("outliers", [[150.0], [400.0, 731.3], [999.0, 120.0, 120.1]])
def test_sparse_tail_matches_the_dense_grid(outliers):
    """With the cap lowered below the outliers, head grid + counted tail = dense grid."""
    x = np.concatenate([np.random.default_rng(2).chisquare(2, 2000), outliers])
    assert l2_divergence(x, x_cap=100.0) == pytest.approx(l2_reference(x), rel=1e-9)


def test_huge_outlier_is_bounded():
    """The issue's 682 TiB case: one NEES of ~1e17 (was a grid of 1e19 points)."""
    x = np.concatenate([np.random.default_rng(3).chisquare(2, 500), [6.8e17, 1e26, np.inf, np.nan]])
    d = l2_divergence(x)
    assert np.isfinite(d) and d == pytest.approx(l2_divergence(x[:502], x_cap=100.0), rel=1e-9)  # int64 would overflow at 1e26


def test_nonfinite_nees_are_counted_not_averaged(tmp_path):
    acc = ConsistencyAccumulator(T=2, dt=0.1)
    mean = torch.tensor([[[1.0, 0.0], [2.0, 0.0]], [[5.0, 5.0], [5.0, 5.0]]])
    cov = torch.stack([0.04 * torch.eye(2).expand(2, 2, 2), torch.zeros(2, 2, 2)])  # ped 8: singular
    acc.add_tube(0.0, PredictionTube(np.array([7, 8]), mean[:, 0], mean, cov))
    acc.add_truth(0.1, np.array([7, 8]), np.array([[1.2, 0.0], [5.5, 5.0]]))
    s = acc.summary()
    assert s["n_nonfinite_nees_pred"] == 1
    assert s["nees_pred_mean"] == pytest.approx(0.2**2 / 0.04)  # ped 7 only: e^T S^-1 e = 1
    runfolder.write_nees(tmp_path, acc.samples())
    import pandas as pd

    assert np.isfinite(pd.read_parquet(tmp_path / "nees.parquet")["value"]).all()


def test_nees_file_is_written_atomically(tmp_path, monkeypatch):
    """A write that dies half-way leaves the previous nees.parquet whole and no *.parquet
    that a reader (ducct-report checks every parquet footer) would find broken."""
    import pandas as pd

    acc = ConsistencyAccumulator(T=2, dt=0.1)
    acc.add_tube(0.0, PredictionTube(np.array([7]), torch.zeros(1, 2), torch.zeros(1, 2, 2),
                                     0.04 * torch.eye(2).expand(1, 2, 2, 2).clone()))
    acc.add_truth(0.1, np.array([7]), np.array([[0.1, 0.0]]))
    runfolder.write_nees(tmp_path, acc.samples())
    before = (tmp_path / "nees.parquet").read_bytes()

    def half_written(self, path, *a, **kw):
        open(path, "wb").write(b"PAR1 half a file")
        raise OSError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", half_written)
    with pytest.raises(OSError, match="disk full"):
        runfolder.write_nees(tmp_path, acc.samples())
    assert (tmp_path / "nees.parquet").read_bytes() == before
    assert [p.name for p in tmp_path.glob("*.parquet")] == ["nees.parquet"]


def test_logs_survive_a_failing_summary(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    from sim.harness.app import CONF_DIR
    from sim.harness.episode import Episode
    from sim.harness.schema import register_configs, to_config

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=[
            "controller=vanilla", "controller.mppi.K=16", "episode.time_limit_s=0.2", "log.cycles=false"]))
    ep = Episode(cfg, tmp_path)
    while not ep.done:
        ep.step()
    monkeypatch.setattr(ep, "summary", lambda: (_ for _ in ()).throw(MemoryError("summary")))
    with pytest.raises(MemoryError):
        ep.save()
    assert (tmp_path / "steps.parquet").exists() and (tmp_path / "nees.parquet").exists()
    assert not (tmp_path / "episode.json").exists()  # not marked complete
