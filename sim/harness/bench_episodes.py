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

from sim.harness.process import keep_freed_memory

# pipeline order within one step: the localizer, the tracker, (the online calibrator), the
# predictor and the NEES bookkeeping on the current frame, the controller's cycle, then the
# world's step (physics, then the next frame's sensors), then the episode's own bookkeeping
STAGES = ("localization", "tracking", "online", "prediction", "consistency", "controller", "physics", "sensors",
          "other")
WIDTH = 120  # columns of the printed tables
CTRL_ORDER = {"tube": 0, "rollout": 1, "weights": 3}  # the controller's stages in its order (critics: 2)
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
    from sim.harness.episode import Episode
    from sim.harness.schema import compose_config

    cfg = compose_config([f"controller={controller}", f"scenario={scenario}", f"seed={seed}", "log.cycles=false",
                          f"episode.time_limit_s={sim_s}", *overrides])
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
    row.update({f"{k}_mean_ms": float(np.mean(v)) for k, v in per_stage.items()})
    row.update({f"ctrl.{k}_ms": float(np.median(v)) for k, v in ctrl_stages.items()})
    row.update({f"ctrl.{k}_mean_ms": float(np.mean(v)) for k, v in ctrl_stages.items()})
    return row


def unaccounted_ms(row: dict) -> float | None:
    """``ms_step`` minus the stages' mean ms per step: the loop's time outside every stage
    (the timer's own bookkeeping between steps). The stage means add up to the mean step
    (``other`` is the step's remainder), so this is small; medians would not add up."""
    means = [row[f"{k}_mean_ms"] for k in STAGES if f"{k}_mean_ms" in row]
    return row["ms_step"] - sum(means) if means and "ms_step" in row else None


def fixed_width(heads: list[str], body: list[list[str]], keys: int = 1, width: int = WIDTH) -> str:
    """Right-aligned columns, two spaces apart; when the table is wider than ``width`` its
    columns are split into blocks (one under the other), each repeating the first ``keys``
    columns, so no line is longer than ``width`` (unless one block's keys and a column are)."""
    w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(heads)]
    blocks, cur = [], []
    for i in range(keys, len(heads)):
        used = sum(w[j] + 2 for j in [*range(keys), *cur, i]) - 2
        if cur and used > width:
            blocks.append(cur)
            cur = []
        cur.append(i)
    blocks.append(cur)
    out = []
    for block in blocks:
        cols = [*range(keys), *block]
        line = lambda xs: "  ".join(xs[j].ljust(w[j]) if j < keys else xs[j].rjust(w[j]) for j in cols)  # noqa: E731
        out += ([""] if out else []) + [line(heads), line(["-" * n for n in w])] + [line(b) for b in body]
    return "\n".join(out)


def format_rows(rows: list[dict]) -> str:
    """Two tables, each at most :data:`WIDTH` columns: per row (``controller/scenario``) the
    throughput, then the stages in pipeline order, mean ms per step, and ``unaccounted`` =
    ms_step minus their sum; then the controller's own stages, mean ms per cycle (medians of
    every stage: ``--json``). A row without a stage (``online``) leaves its cell empty."""
    def cell(v, f="{:.2f}"):
        return "" if v is None else f.format(v)

    def mean(r, k):
        return r.get(f"{k}_mean_ms", r.get(f"{k}_ms"))  # rows of older runs: medians only

    names = [f"{r['controller']}/{r['scenario']}" for r in rows]
    thr = [("sim_s", "{:.0f}"), ("rtf", "{:.2f}"), ("ms_step", "{:.2f}"), ("core_Msteps", "{:.2f}"),
           ("warmup_s", "{:.1f}"), ("K", "{}"), ("T", "{}")]
    thr = [(c, f) for c, f in thr if any(c in r for r in rows)]
    out = [fixed_width(["run", *(c for c, _ in thr)],
                       [[n, *(cell(r.get(c), f) for c, f in thr)] for n, r in zip(names, rows)])]
    stages = [k for k in STAGES if k not in OPTIONAL or any(mean(r, k) is not None for r in rows)]
    body = [[n, *(cell(mean(r, k)) for k in stages), cell(unaccounted_ms(r))] for n, r in zip(names, rows)]
    out += ["", "stages in pipeline order, mean ms per step; other = the rest of the step (navigator, metrics, log row);",
            "unaccounted = ms_step - their sum (the loop between steps):",
            fixed_width(["run", *stages, "unaccounted"], body)]
    ctrl = sorted({k.removeprefix("ctrl.").removesuffix("_mean_ms").removesuffix("_ms")
                   for r in rows for k in r if k.startswith("ctrl.")},
                  key=lambda k: (CTRL_ORDER.get(k, 2), k))
    if ctrl:
        body = [[n, *(cell(r.get(f"ctrl.{k}_mean_ms", r.get(f"ctrl.{k}_ms"))) for k in ctrl), cell(mean(r, "controller"))]
                for n, r in zip(names, rows)]
        out += ["", "the controller's own stages, mean ms per cycle, as it reports them (controller = the whole cycle):",
                fixed_width(["run", *ctrl, "controller"], body)]
    return "\n".join(out)


def header() -> list[str]:
    """The lines above the tables (each under :data:`WIDTH` columns)."""
    return [f"ducct-bench --episodes: closed-loop throughput, torch {torch.__version__}, threads {torch.get_num_threads()}",
            "rtf = simulated s / wall s; ms_step = wall ms per 20 Hz step;",
            "core_Msteps = K*T / median(rollout + weights) [M rollout-steps/s]; warmup_s = the unmeasured warm-up [s]"]
