"""The prediction-NEES matching of ConsistencyAccumulator gives the rows of its numpy
definition (the compiled pass changes no number and no order)."""

import numpy as np
import torch

from ducct.estimation.consistency import ConsistencyAccumulator, nees
from ducct.messages import PredictionTube


def _rows_reference(acc: ConsistencyAccumulator, t: float, ids: np.ndarray, pos: np.ndarray) -> np.ndarray | None:
    """add_truth's former numpy form: the rows it appends for truth (ids, pos) at t."""
    ring = acc._tubes
    if ids.size == 0 or ring.t0 is None:
        return None
    hf = (t - ring.t0) / acc.dt
    hf = np.where(np.isfinite(hf), hf, -1.0)
    h = np.rint(hf).astype(int)
    live = (h >= 1) & (h <= min(acc.T, ring.T_tube)) & (np.abs(hf - h) <= 0.25)
    if not live.any():
        return None
    s = np.flatnonzero(live)
    hs = h[s]
    tids = ring.ids[s]
    sid = np.argsort(ids, kind="stable")
    ids_sorted = ids[sid]
    k = np.minimum(np.searchsorted(ids_sorted, tids), ids_sorted.size - 1)
    ok = (ids_sorted[k] == tids) & (tids >= 0)
    if not ok.any():
        return None
    si, ni = np.nonzero(ok)
    hh = hs[si] - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        v = nees(ring.mean[s[si], ni, hh] - pos[sid[k[si, ni]]], ring.cov[s[si], ni, hh])
    order = np.lexsort((ni, ring.t0[s[si]]))
    return np.column_stack([ring.t0[s[si]], hs[si], tids[si, ni], v])[order]


def test_prediction_nees_rows_equal_the_numpy_definition():
    rng = np.random.default_rng(11)
    T, dt = 8, 0.05
    acc = ConsistencyAccumulator(T=T, dt=dt)
    for step in range(60):
        t = step * dt
        n_truth = int(rng.integers(0, 7))
        ids = rng.permutation(10)[:n_truth]  # pedestrians come and go, in any order
        pos = rng.normal(size=(n_truth, 2))
        want = _rows_reference(acc, t, ids, pos)
        before = len(acc._pred)
        acc.add_truth(t, ids, pos)
        if want is None:
            assert len(acc._pred) == before
        else:
            np.testing.assert_array_equal(acc._pred[-1], want)
        n_tube = int(rng.integers(0, 6))
        A = rng.normal(size=(n_tube, T, 2, 2))
        cov = A @ np.swapaxes(A, -1, -2) + 0.01 * np.eye(2)
        if n_tube and step % 9 == 0:
            cov[0, 3, 0, 0] = np.nan  # a non-finite sample is kept (counted later)
        if n_tube > 1 and step % 5 == 0:
            cov[1, 2] = 0.0  # singular: x / 0 gives inf / nan, as numpy does (no exception)
        tube = PredictionTube(ids=rng.permutation(10)[:n_tube], current=torch.zeros(n_tube, 2),
                              mean=torch.as_tensor(rng.normal(size=(n_tube, T, 2))), cov=torch.as_tensor(cov))
        acc.add_tube(t, tube)
    assert sum(r.shape[0] for r in acc._pred) > 200  # the comparison covered many matched samples
