"""``ducct-bench --episodes``: closed-loop throughput, stage by stage.

Runs short episodes (default 20 s of simulated time, no viewer record) for each
controller x scenario in this process, one torch thread, and reports per row

* ``rtf``: the real-time factor, simulated seconds / wall seconds of the loop;
* ``ms_step``: wall milliseconds per 20 Hz step (= 50 / rtf);
* the median milliseconds per step of every stage of the loop: ``physics`` (pymunk
  sub-steps and the social force), ``sensors`` (odometry, lidar, detections),
  ``localization``, ``tracking``, ``online`` (only with online calibration, e.g.
  ``--override calibration/online=aci``: the calibrator's per-cycle cost, the
  episode's own ``online_ms`` of steps.parquet), ``prediction``, ``consistency`` (NEES
  bookkeeping), ``controller`` (the whole cycle), and ``other`` (the episode's own
  bookkeeping: metrics, the logged row), plus the controller's own stages as it reports them
  (``tube``, ``rollout`` = sampling + clamping + rollout, each critic, ``weights``);
* ``core_Msteps``: the MPPI core's throughput in million rollout-steps per second,
  K * T / (median of rollout + weights), i.e. sampling, clamping, the rollout, the
  softmin and the average, without the critics;
* ``warmup_s``: the wall seconds of the unmeasured warm-up, the same episode run first in
  the same process, so that ``rtf`` is a sweep worker's steady state (a worker pays its
  one-off costs in its first episode and runs hundreds). Eager, the warm-up is the
  episode's first ``EAGER_WARMUP_S`` = 2 simulated seconds: the process's first step loads
  numba's cache of the compiled CPU passes (~0.5 s, once per process), which a 20-s row
  would otherwise carry and the next rows of the same invocation would not. With
  ``--override controller.compile=true`` it is the whole episode: every kernel shape the
  timed episode meets (e.g. a bucket of more than 8 detections) compiles there, once per
  worker; the compiles' cost is ``warmup_s`` minus the episode's own wall time.

The process's heap policy follows the config's ``keep_freed_memory`` (a worker's, see
sim/harness/process.py); ``--override keep_freed_memory=false`` times glibc's defaults,
but only in a fresh process: once set, the policy stays for the process's life.

Stages are timed by wrapping the episode's components (``world.step`` /
``world._sense``, ``localizer.update``, ``tracker.update``, ``predictor.predict``,
``consistency.add``, ``controller.step``), so the same script times any version of
the loop that has those components: that is how the before/after tables in
docs/throughput.md were made, back to back on one machine.
"""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np
import torch
from hydra import compose, initialize_config_dir

from sim.harness.process import keep_freed_memory

STAGES = ("physics", "sensors", "localization", "tracking", "online", "prediction", "consistency", "controller",
          "other")
EAGER_WARMUP_S = 2.0  # simulated seconds of the unmeasured warm-up of an eager row
OPTIONAL = ("online",)  # stages only some configurations have (a row without them leaves the cell empty)


class _Timer:
    """Accumulates wall time per stage within the current step."""

    def __init__(self) -> None:
        self.now: dict[str, float] = defaultdict(float)

    def wrap(self, obj, attr: str, stage: str) -> None:
        fn = getattr(obj, attr)

        def timed(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                self.now[stage] += time.perf_counter() - t0

        setattr(obj, attr, timed)


def episode_row(controller: str, scenario: str, sim_s: float, seed: int, overrides: list[str]) -> dict:
    """Run one episode for ``sim_s`` simulated seconds and time its stages."""
    from sim.harness.app import CONF_DIR
    from sim.harness.episode import Episode
    from sim.harness.schema import to_config

    ovs = [f"controller={controller}", f"scenario={scenario}", f"seed={seed}", "log.cycles=false",
           f"episode.time_limit_s={sim_s}", *overrides]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=ovs))
    if cfg.keep_freed_memory:  # as a ducct-run worker (the threads are --threads)
        keep_freed_memory()
    # the same episode first, unmeasured (a sweep worker's steady state): compiled, all of it,
    # so that every kernel shape compiles there; eager, its first EAGER_WARMUP_S, which load
    # the process's numba cache (~0.5 s in the first step) and torch's lazy state
    t0 = time.perf_counter()
    warm = Episode(cfg, None)
    warm_s = sim_s if cfg.controller.compile else min(sim_s, EAGER_WARMUP_S)
    while not warm.done and warm.step_index * cfg.world.dt < warm_s - 1e-9:
        warm.step()
    warmup = time.perf_counter() - t0
    ep = Episode(cfg, None)
    timer = _Timer()
    timer.wrap(ep.world, "_sense", "sensors")
    timer.wrap(ep.world, "step", "world")  # includes sensors; physics = world - sensors
    if ep.localizer is not None:
        timer.wrap(ep.localizer, "update", "localization")
    timer.wrap(ep.tracker, "update", "tracking")
    timer.wrap(ep.predictor, "predict", "prediction")
    timer.wrap(ep.consistency, "add", "consistency")
    timer.wrap(ep.controller, "step", "controller")
    per_stage: dict[str, list[float]] = defaultdict(list)
    ctrl_stages: dict[str, list[float]] = defaultdict(list)
    stages = [k for k in STAGES if k not in OPTIONAL]
    t_start = time.perf_counter()
    while not ep.done:
        timer.now.clear()
        t0 = time.perf_counter()
        logged = ep.step()
        total = time.perf_counter() - t0
        s = dict(timer.now)
        s["physics"] = s.pop("world", 0.0) - s.get("sensors", 0.0)
        if "online_ms" in logged:  # online calibration: the episode times it itself (steps.parquet online_ms)
            s["online"] = logged["online_ms"] * 1e-3
            if "online" not in stages:
                stages.insert(stages.index("prediction"), "online")
        s["other"] = total - sum(s.values())
        for k in stages:
            per_stage[k].append(s.get(k, 0.0) * 1e3)
        for k, v in ep.last_record.timings_ms.items():
            if k != "cycle_ms":
                ctrl_stages[k.removesuffix("_ms")].append(v)
    wall = time.perf_counter() - t_start
    sim = ep.step_index * cfg.world.dt
    K, T = cfg.controller.mppi.K, cfg.controller.mppi.T
    core = np.median(np.add(ctrl_stages["rollout"], ctrl_stages["weights"]))
    row = {"controller": controller, "scenario": scenario, "seed": seed, "sim_s": round(sim, 3),
           "wall_s": wall, "rtf": sim / wall, "ms_step": wall / ep.step_index * 1e3,
           "core_Msteps": K * T / (core * 1e-3) / 1e6, "K": K, "T": T, "warmup_s": warmup}
    row.update({f"{k}_ms": float(np.median(v)) for k, v in per_stage.items()})
    row.update({f"ctrl.{k}_ms": float(np.median(v)) for k, v in ctrl_stages.items()})
    return row


def format_rows(rows: list[dict]) -> str:
    """Fixed-width table: throughput, then the stage medians [ms per step] (headers
    without the ``_ms`` suffix of the row keys)."""
    ctrl_keys = sorted({k for r in rows for k in r if k.startswith("ctrl.")})
    cols = [("controller", "{}"), ("scenario", "{}"), ("sim_s", "{:.0f}"), ("rtf", "{:.2f}"), ("ms_step", "{:.2f}"),
            ("core_Msteps", "{:.2f}"), ("warmup_s", "{:.1f}")] + [(f"{k}_ms", "{:.2f}") for k in STAGES] + [(k, "{:.2f}") for k in ctrl_keys]
    cols = [(c, f) for c, f in cols if c.removesuffix("_ms") not in OPTIONAL or any(c in r for r in rows)]
    body = [["" if r.get(c) is None else f.format(r[c]) for c, f in cols] for r in rows]
    heads = [c.removesuffix("_ms") for c, _ in cols]
    w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(heads)]
    line = lambda xs: "  ".join(x.rjust(w[i]) for i, x in enumerate(xs))  # noqa: E731
    return "\n".join([line(heads), line(["-" * n for n in w])] + [line(b) for b in body])


def header() -> str:
    return (f"ducct-bench --episodes: closed-loop throughput, torch {torch.__version__}, "
            f"threads {torch.get_num_threads()}; rtf = simulated s / wall s; stage columns = median ms per "
            "20 Hz step; core_Msteps = K*T / (rollout + weights) in M rollout-steps/s")
