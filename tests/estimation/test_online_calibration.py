"""Online calibration (issue 14): per-horizon ACI of the tube scale, CDT of the threshold.

Synthetic streams with a known answer: a tube whose covariance is c times too small
(c > 1, over-confident) or too large (c < 1, under-confident), outcomes observed through
a track with a known posterior covariance P. With the score covariance s_h Sigma_h + P
the calibrated scale is exactly s_h = c, and the ACI identity
eta (misses - alpha n) = log s_end - log s_start holds to rounding.
"""

import ast
import inspect
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ducct.estimation.online_calibration import OnlineCalibration, OnlineCalibrationConfig, TubeAci
from ducct.estimation.prediction import GoalDirectedPredictor, PredictorConfig
from ducct.estimation.calibration import PredictionCalibration
from ducct.estimation.tracking import PedestrianTracker
from ducct.messages import Detections, PoseBelief, PredictionTube
from ducct.planning.risk.cdt import ThresholdCdt, near_collision

DT = 0.05
ROOT = Path(__file__).resolve().parents[2]


def _tube(ids, mean, cov):
    f = torch.float64
    return PredictionTube(ids=np.asarray(ids), current=torch.as_tensor(mean[:, 0], dtype=f),
                          mean=torch.as_tensor(mean, dtype=f), cov=torch.as_tensor(np.array(cov), dtype=f))


def _run_stream(c, T=10, N=3, steps=3000, eta=0.05, alpha=0.05, p_std=0.05, seed=100, c_after=None, shift_at=None):
    """Stream of steps; returns the ACI, its log-scale trajectory (steps, T) and the
    per-step (scores, misses) arrays (steps, T). With c_after the mis-scale jumps from c
    to c_after at step shift_at."""
    rng = np.random.default_rng(seed)
    aci = TubeAci(T, DT, alpha=alpha, step_size=eta)
    X = np.cumsum(rng.normal(0.0, 0.05, (steps + T + 1, N, 2)), axis=0)  # true positions
    base = (0.02 * np.arange(1, T + 1))[:, None, None] * np.eye(2)  # the predictor's Sigma_h (T, 2, 2)
    P = p_std ** 2 * np.eye(2)
    ids = np.arange(N)
    hist, ns, ms = [], [], []
    for k in range(steps):
        # outcome at step k: the track of the true position, with posterior cov P
        pos = X[k] + rng.normal(0.0, p_std, (N, 2))
        n_h, m_h = aci.observe(k * DT, ids, pos, np.broadcast_to(P, (N, 2, 2)))
        ns.append(n_h), ms.append(m_h)
        # prediction at step k: mean off the truth by N(0, c Sigma_h), cov as the planner gets it
        ck = c_after if shift_at is not None and k >= shift_at else c
        L = np.linalg.cholesky(ck * base)
        e = np.einsum("tij,ntj->nti", L, rng.normal(size=(N, T, 2)))
        mean = np.stack([X[k + 1:k + T + 1, i] for i in range(N)]) + e
        cov = np.broadcast_to(aci.scales[:, None, None] * base, (N, T, 2, 2))
        aci.record(k * DT, _tube(ids, mean, cov))
        hist.append(aci.log_s.copy())
    return aci, np.array(hist), np.array(ns), np.array(ms)


@pytest.mark.parametrize("c", [10.0, 0.1], ids=["overconfident_start", "underconfident_start"])
def test_aci_converges_to_target_coverage_from_both_sides(c):
    T, eta, alpha = 10, 0.05, 0.05
    aci, hist, ns, ms = _run_stream(c, T=T, eta=eta, alpha=alpha)
    # without ACI the fixed tube's coverage is 1 - alpha^(1/c)-ish: far off on both sides
    assert aci.clip_low.sum() == 0 and aci.clip_high.sum() == 0
    # the guarantee as an identity: eta (misses - alpha n) = log s_end - log s_start (= 0)
    np.testing.assert_allclose(eta * (aci.n_miss - alpha * aci.n_obs), aci.log_s, atol=1e-9)
    # hence |coverage_h - (1 - alpha)| = |log s_end| / (eta n_h) ~ log(10) / (0.05 * 9000) = 0.005
    assert np.all(np.abs(aci.coverage() - (1 - alpha)) <= 0.01)
    # after convergence (second half) the coverage is on target, for the tubes as planned too
    half = ns.shape[0] // 2
    cov2 = 1.0 - ms[half:].sum(0) / ns[half:].sum(0)
    assert np.all(np.abs(cov2 - (1 - alpha)) <= 0.015), cov2
    assert np.all(np.abs(aci.coverage(planned=True) - (1 - alpha)) <= 0.015)
    # and the scale found is the known mis-scale c (within ACI's step-to-step jitter)
    s_med = np.exp(np.median(hist[half:], axis=0))
    assert np.all((s_med > 0.75 * c) & (s_med < 1.33 * c)), s_med


def test_aci_follows_a_sudden_shift_without_lag_overshoot():
    """The tube turns 100x too small mid-stream (T = 40, 6 pedestrians, eta = 0.2 as in the
    loop). Misses are judged with the current scale, so s_h climbs to ~100 and stops.
    Judged with the scale each tube was planned with, the T tubes made before the rise keep
    pushing it (measured: s_10, s_40 ran into the 1e4 clip, coverage at h = 40 0.86)."""
    aci, hist, ns, ms = _run_stream(1.0, T=40, N=6, eta=0.2, steps=1500, c_after=100.0, shift_at=500)
    assert np.all(np.exp(hist[500:]).max(axis=0) < 400.0)
    s_med = np.exp(np.median(hist[1000:], axis=0))
    assert np.all((s_med > 75.0) & (s_med < 133.0)), s_med
    cov3 = 1.0 - ms[1000:].sum(0) / ns[1000:].sum(0)
    assert np.all(np.abs(cov3 - 0.95) <= 0.02), cov3


def test_uncalibrated_tube_misses_target_by_far():
    """The same stream with eta tiny: the scale stays ~1 and the coverage is the closed
    form P(chi2_2 <= q (Sigma + P) / (c Sigma + P)) ~ 1 - alpha^(1/c) (no P): far off."""
    for c in (10.0, 0.1):
        aci, *_ = _run_stream(c, steps=400, eta=1e-9)
        cov = np.nanmean(aci.coverage())
        assert abs(cov - (1 - 0.05)) > 0.3 if c > 1 else cov > 0.999


def test_score_only_once_its_outcome_is_observed():
    T = 5
    aci = TubeAci(T, DT, alpha=0.05, step_size=0.1)
    P = np.eye(2)[None] * 1e-4
    mean = np.zeros((1, T, 2))
    cov = np.broadcast_to(np.eye(2), (1, T, 2, 2))
    k0 = 7
    n, _ = aci.observe(k0 * DT, np.array([3]), np.zeros((1, 2)), P)  # nothing stored yet
    assert n.sum() == 0
    aci.record(k0 * DT, _tube([3], mean, cov))
    n, _ = aci.observe(k0 * DT, np.array([3]), np.zeros((1, 2)), P)  # h = 0: not a horizon step
    assert n.sum() == 0
    n, _ = aci.observe((k0 + 1) * DT, np.array([9]), np.zeros((1, 2)), P)  # an id never predicted
    assert n.sum() == 0
    n, _ = aci.observe((k0 + 1) * DT, np.array([3]), np.zeros((1, 2)), P)
    assert n.tolist() == [1, 0, 0, 0, 0]
    n, _ = aci.observe((k0 + 3) * DT, np.array([3]), np.zeros((1, 2)), P)  # step k0+2 unobserved: h = 3 only
    assert n.tolist() == [0, 0, 1, 0, 0]
    aci.record((k0 + 3) * DT, _tube([3], mean, cov))
    n, _ = aci.observe((k0 + 5) * DT, np.array([3]), np.zeros((1, 2)), P)  # h = 5 of k0, h = 2 of k0+3
    assert n.tolist() == [0, 1, 0, 0, 1]
    n, _ = aci.observe((k0 + 6) * DT, np.array([3]), np.zeros((1, 2)), P)  # k0 is beyond T now
    assert n.tolist() == [0, 0, 1, 0, 0]
    assert aci.n_obs.tolist() == [1, 1, 2, 0, 1]
    # a miss moves s_h up by eta (1 - alpha), a hit down by eta alpha (log scale)
    aci2 = TubeAci(T, DT, alpha=0.05, step_size=0.1)
    aci2.record(0.0, _tube([1], mean, cov))
    aci2.observe(DT, np.array([1]), np.array([[10.0, 0.0]]), P)  # d2 = 100 > q = 5.99: miss at h = 1
    assert aci2.log_s[0] == pytest.approx(0.1 * 0.95) and np.all(aci2.log_s[1:] == 0)
    aci2.record(DT, _tube([1], mean, cov))
    aci2.observe(2 * DT, np.array([1]), np.array([[0.1, 0.0]]), P)  # hits at h = 1, 2
    assert aci2.log_s[0] == pytest.approx(0.1 * 0.95 - 0.1 * 0.05)
    assert aci2.log_s[1] == pytest.approx(-0.1 * 0.05)


def test_cdt_keeps_rate_below_epsilon_on_adversarial_stream():
    """Adversary: an event at every step it is allowed one (90 %) -- allowed whenever the
    threshold was above the safe level at any of the last d + 1 steps (the CDT assumption
    with lag d). Bound: rate <= eps + (theta_1 - theta_safe + eta (d + 1)) / (eta n)."""
    eps, eta, d = 0.01, 0.2, 5
    thr_safe = 1e-3
    cdt = ThresholdCdt(0.05, eps, eta, threshold_min=1e-12, threshold_max=0.5)
    rng = np.random.default_rng(101)
    recent = [cdt.threshold] * (d + 1)
    slack_num = math.log(0.05) - math.log(thr_safe) + eta * (d + 1)
    for n in range(1, 20001):
        allowed = max(recent[-(d + 1):]) > thr_safe
        cdt.update(allowed and rng.random() < 0.9)
        recent.append(cdt.threshold)
        assert cdt.rate <= eps + slack_num / (eta * n) + 1e-12
        assert cdt.rate <= cdt.bound() + 1e-12  # the realised identity bound
    assert cdt.floor_hits == 0 and cdt.n_events > 100
    assert cdt.rate <= eps + 0.0015  # 20000 steps: slack = 5.1 / 4000


def test_cdt_floor_is_flagged_when_the_assumption_fails():
    cdt = ThresholdCdt(0.05, 0.01, 0.2, threshold_min=1e-9, threshold_max=0.5)
    for _ in range(300):
        cdt.update(True)  # events no matter how low the threshold: no safe level exists
    assert cdt.threshold == pytest.approx(1e-9) and cdt.floor_hits > 0
    cdt2 = ThresholdCdt(0.05, 0.01, 0.2, threshold_min=1e-9, threshold_max=0.5)
    for _ in range(5000):
        cdt2.update(False)  # no events: it relaxes up to the ceiling
    assert cdt2.threshold == pytest.approx(0.5)


def test_near_collision_uses_detections_and_the_estimated_pose():
    belief = PoseBelief(np.array([5.0, 3.0, 0.0]), np.eye(3) * 0.01)
    det = lambda x: Detections(0.0, np.array([1]), np.array([[x, 3.0]]), 0.05)  # noqa: E731
    assert near_collision(det(5.79), belief, 0.8) and not near_collision(det(5.81), belief, 0.8)
    assert not near_collision(Detections(0.0, np.zeros(0, int), np.zeros((0, 2)), 0.05), belief, 0.8)


def test_predictor_applies_the_scales_per_horizon_step():
    T = 8
    pred = GoalDirectedPredictor(PredictorConfig(T=T), PredictionCalibration(), [])
    x = np.array([[1.0, 2.0, 0.5, 0.0]])
    P = np.eye(4)[None] * 0.01
    _, cov0 = pred.predict_arrays(np.array([0]), x, P)
    s = np.linspace(0.5, 4.0, T)
    pred.set_cov_scale(s)
    _, cov1 = pred.predict_arrays(np.array([0]), x, P)
    np.testing.assert_allclose(cov1, cov0 * s[None, :, None, None])


def test_calibrators_get_messages_only():
    """The public inputs are the tracker (built from Detections), Detections, PoseBelief and
    PredictionTube; no ducct module imports sim or viewer; the module never names truth."""
    sig = inspect.signature(OnlineCalibration.before_prediction)
    assert [p.annotation for p in list(sig.parameters.values())[1:]] == ["PedestrianTracker", "Detections",
                                                                          "PoseBelief"]
    assert inspect.signature(OnlineCalibration.after_prediction).parameters["tube"].annotation == "PredictionTube"
    for path in (ROOT / "ducct").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(m.split(".")[0] in ("sim", "viewer") for m in mods), (path, mods)
    for mod in ("ducct/estimation/online_calibration.py", "ducct/planning/risk/cdt.py"):
        names = {n.id for n in ast.walk(ast.parse((ROOT / mod).read_text())) if isinstance(n, ast.Name)} | \
            {n.attr for n in ast.walk(ast.parse((ROOT / mod).read_text())) if isinstance(n, ast.Attribute)} | \
            {n.arg for n in ast.walk(ast.parse((ROOT / mod).read_text())) if isinstance(n, ast.arg)}
        assert not any("truth" in n.lower() or n.startswith("true_") for n in names), mod


def test_calibrator_in_the_loop_sees_messages_only(monkeypatch):
    """Spy on a short closed-loop episode: every argument is a message type, never sim's truth."""
    from hydra import compose, initialize_config_dir

    from sim.harness.app import CONF_DIR
    from sim.harness.episode import Episode
    from sim.harness.schema import register_configs, to_config

    register_configs()
    seen = []
    orig_b, orig_a = OnlineCalibration.before_prediction, OnlineCalibration.after_prediction

    def spy_b(self, *args):
        seen.extend(type(a) for a in args)
        return orig_b(self, *args)

    def spy_a(self, *args):
        seen.extend(type(a) for a in args)
        return orig_a(self, *args)

    monkeypatch.setattr(OnlineCalibration, "before_prediction", spy_b)
    monkeypatch.setattr(OnlineCalibration, "after_prediction", spy_a)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=[
            "calibration/online=aci_cdt", "episode.time_limit_s=1.0", "log.cycles=false", "seed=100"]))
    ep = Episode(cfg)
    while not ep.done:
        row = ep.step()
    assert set(seen) <= {PedestrianTracker, Detections, PoseBelief, PredictionTube, float}
    assert {PedestrianTracker, Detections, PoseBelief, PredictionTube} <= set(seen)
    assert {"online_scale_h1", "online_cov_h10", "online_scale_h40", "online_threshold", "online_ms"} <= set(row)
    s = ep.summary()
    assert len(s["online_coverage_by_h"]) == cfg.prediction.T and s["online_mode"] == "aci_cdt"
    # the hooks reached the stack: the planner's threshold and tube scale are the calibrator's
    risk = next(c for c in ep.controller.critics if c.name == "risk")
    assert risk.threshold == ep.online.threshold != cfg.controller.risk.threshold
    np.testing.assert_array_equal(ep.predictor.cov_scale, ep.online.scales)
    # same config and seed: identical online logs (nothing random in the calibrators)
    ep2 = Episode(cfg)
    while not ep2.done:
        ep2.step()
    cols = [k for k in ep.rows[0] if k.startswith("online_") and k != "online_ms"]
    np.testing.assert_array_equal(np.array([[r[k] for k in cols] for r in ep.rows], dtype=float),
                                  np.array([[r[k] for k in cols] for r in ep2.rows], dtype=float))  # NaN == NaN


@pytest.mark.parametrize("kw,needle", [
    (dict(alpha=1.5), "alpha"), (dict(alpha=0.0), "alpha"), (dict(step_size=0.0), "step_size"),
    (dict(step_size=-1.0), "step_size"), (dict(cdt_step_size=0.0), "cdt_step_size"),
    (dict(epsilon=1.0), "epsilon"), (dict(mode="conformal"), "mode"), (dict(outcome="truth"), "outcome"),
])
def test_bad_values_are_one_line_errors(kw, needle):
    with pytest.raises(ValueError, match=needle) as exc:
        OnlineCalibrationConfig(**kw)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("arg", ["calibration.online.alpha=1.5", "calibration.online.step_size=0"])
def test_cli_bad_value_exits_2(arg, tmp_path):
    exe = Path(sys.executable).with_name("ducct-run")
    res = subprocess.run([str(exe), "calibration/online=aci", arg, f"hydra.run.dir={tmp_path}/run"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ducct-run: error: calibration.online.")


def test_observed_tracks_are_the_ones_updated_now():
    """outcome=track scores only tracks a detection updated this step (not coasting ones)."""
    from ducct.estimation.online_calibration import observed_tracks

    tr = PedestrianTracker()
    tr.update(Detections(0.0, np.array([1, 2]), np.array([[1.0, 1.0], [2.0, 2.0]]), 0.05))
    tr.update(Detections(DT, np.array([2]), np.array([[2.0, 2.0]]), 0.05))  # 1 coasts
    ids, pos, P = observed_tracks(tr)
    assert ids.tolist() == [2] and pos.shape == (1, 2) and P.shape == (1, 2, 2)
    np.testing.assert_allclose(P[0], tr.tracks()[2].P[:2, :2])
