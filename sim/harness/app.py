"""``ducct-run``: the Hydra entry point (one episode, or a sweep with ``-m``).

Bad input gets one line on stderr and exit code 2 before anything runs: an unknown
config-group option, a wrong type or an out-of-range value (checked by composing the
config once per swept value and building the typed objects), so a sweep never starts
half-valid.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import traceback
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from sim.harness.schema import register_configs, to_config

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
SUMMARY_KEYS = ("outcome", "td_s", "av_mps", "cr_pct", "sf", "apr", "brier", "log_loss",
                "nees_loc_mean", "nees_pred_mean", "cycle_ms_median")

register_configs()


def provenance() -> dict:
    """Package version and git commit of the code that ran."""
    try:
        ver = version("ducct")
    except PackageNotFoundError:
        ver = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=CONF_DIR.parent, capture_output=True,
                                text=True, timeout=5).stdout.strip() or "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=CONF_DIR.parent,
                               capture_output=True, text=True, timeout=5).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "unknown", False
    return {"package_version": ver, "git_commit": commit, "git_dirty": dirty}


def print_summary(summary: dict, out_dir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"episode metrics ({out_dir})", show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in SUMMARY_KEYS:
        if key in summary:
            val = summary[key]
            table.add_row(key, f"{val:.4g}" if isinstance(val, float) else str(val))
    Console().print(table)


def completed_summary(out_dir: Path) -> dict | None:
    """The episode.json of a finished (success/timeout) run in out_dir, else None."""
    path = out_dir / "episode.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return summary if summary.get("outcome") in ("success", "timeout") else None


def report_sweep_progress(sweep_dir: Path, outcome: str) -> None:
    """One line after each job of a sweep: jobs done / total and an ETA.

    ``main`` counts the sweep's jobs and exports DUCCT_SWEEP_TOTAL / DUCCT_SWEEP_START;
    launcher workers inherit the environment. Each job appends its outcome (success,
    timeout, failed, or skipped when it was complete already) to a ledger in the sweep
    folder named by the start time, so the count is this invocation's jobs only and works
    the same for joblib, submitit_local and Slurm. The ETA uses the jobs that really ran.
    """
    total = int(os.environ.get("DUCCT_SWEEP_TOTAL", "0") or 0)
    start = os.environ.get("DUCCT_SWEEP_START", "")
    if total <= 0 or not start:
        return
    ledger = sweep_dir / f".progress-{start}"
    with open(ledger, "a") as fh:  # one short O_APPEND write per job: safe across processes
        fh.write(outcome + "\n")
    outcomes = ledger.read_text().split()
    done, failed, skipped = len(outcomes), outcomes.count("failed"), outcomes.count("skipped")
    elapsed = time.time() - float(start)
    ran = done - skipped
    eta = elapsed / max(ran, 1) * max(total - done, 0)
    print(f"sweep: {done}/{total} runs done ({skipped} skipped as complete, {failed} failed), "
          f"elapsed {elapsed / 60:.1f} min, ETA {eta / 60:.1f} min", flush=True)


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def _task(dcfg: DictConfig) -> bool:
    import torch

    from sim.harness.episode import run_episode
    from sim.harness.log import write_json

    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    single = hc.mode is None or hc.mode.name == "RUN"
    done = completed_summary(out_dir)
    if done is not None:  # resume: this run finished in an earlier, interrupted sweep
        print(f"skip (complete): {out_dir}")
        if not single:
            report_sweep_progress(Path(hc.sweep.dir), "skipped")
        return bool(done["success"])
    cfg = to_config(dcfg)
    torch.set_num_threads(cfg.torch_threads)
    extra = {**provenance(), "torch_threads": cfg.torch_threads, "seed": cfg.seed}
    on_step = None
    if cfg.viewer.live:
        from viewer.live import make_live_callback

        on_step = make_live_callback(cfg)
    try:
        summary = run_episode(cfg, out_dir, on_step=on_step, progress=single and sys.stderr.isatty(), extra=extra)
    except BaseException as exc:  # a crash is a recorded failure, never a silent navigation failure
        if on_step is not None:
            on_step.close()
        if not isinstance(exc, Exception):
            raise
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "error.txt").write_text(traceback.format_exc())
        write_json(out_dir / "episode.json", {"outcome": "failed", "success": False,
                                              "error": f"{type(exc).__name__}: {exc}", **extra})
        print(f"ducct-run: run failed: {type(exc).__name__}: {exc} (traceback in {out_dir / 'error.txt'})",
              file=sys.stderr)
        if single:
            sys.exit(1)
        report_sweep_progress(Path(hc.sweep.dir), "failed")
        return False
    print_summary(summary, out_dir)
    if on_step is not None:  # the live viewer: keep serving if asked (viewer.keep_serving), then a clean stop
        on_step.finish(cfg.viewer.keep_serving)
    if not single:
        report_sweep_progress(Path(hc.sweep.dir), summary["outcome"])
    return bool(summary["success"])


# ----------------------------------------------------------------------------- validation


def _group_dirs() -> dict[str, list[str]]:
    """Config groups under conf/ (``calibration/prediction``, ...) and their options."""
    groups = {}
    for d in CONF_DIR.rglob("*"):
        if d.is_dir() and "hydra" not in d.relative_to(CONF_DIR).parts:
            opts = sorted(p.stem for p in d.glob("*.yaml"))
            if opts:
                groups[str(d.relative_to(CONF_DIR))] = opts
    return groups


def expand_overrides(overrides: list[str]) -> list[tuple[str, list[str]]]:
    """Parse command-line overrides with Hydra's own parser: (key, values) each,
    several values for a sweep (``a,b``, ``range(0,10)``, ``choice(...)``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    out = []
    for ov in OverridesParser.create().parse_overrides(overrides):
        key = ov.get_key_element()
        vals = list(ov.sweep_string_iterator()) if ov.is_sweep_override() else [ov.get_value_element_as_str()]
        out.append((key, vals))
    return out


def validate_overrides(overrides: list[str]) -> str | None:
    """Return a one-line error for the first bad override, or None.

    Every value of every swept key is composed once (with the other keys at their
    first value) and turned into the typed objects, so value checks run too.
    """
    from hydra import compose, initialize_config_dir

    try:
        parsed = expand_overrides(overrides)
    except Exception as exc:
        return _one_line(exc)
    groups = _group_dirs()
    for key, vals in parsed:
        group = key.lstrip("+~")
        if group in groups:
            for v in vals:
                if v not in groups[group]:
                    return f"unknown {group} {v!r} (choose from: {', '.join(groups[group])})"
    plain = [(k, v) for k, v in parsed if not k.lstrip("+~").startswith("hydra")]
    base = [f"{k}={v[0]}" for k, v in plain]
    variants = [base] + [base[:i] + [f"{k}={alt}"] + base[i + 1:]
                         for i, (k, v) in enumerate(plain) for alt in v[1:]]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for ovs in variants:
            try:
                to_config(compose(config_name="config", overrides=ovs))
            except Exception as exc:  # Hydra/OmegaConf/ValueError: condense to one line
                return _one_line(exc)
    return None


def sweep_size(overrides: list[str]) -> int:
    """Number of jobs a ``-m`` sweep will launch: the experiment preset's
    ``hydra.sweeper.params`` combined with the command line (which wins per key)."""
    from hydra import compose, initialize_config_dir

    cli = dict(expand_overrides(overrides))
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        hcfg = compose(config_name="config", overrides=[o for o in overrides if "," not in o
                                                         and "(" not in o], return_hydra_config=True)
    params = {str(k): str(v) for k, v in (hcfg.hydra.sweeper.get("params") or {}).items()}
    sizes = {k: len(v) for k, v in expand_overrides([f"{k}={v}" for k, v in params.items()])}
    sizes.update({k: len(v) for k, v in cli.items()})
    n = 1
    for s in sizes.values():
        n *= s
    return n


def _one_line(exc: Exception) -> str:
    msg = str(exc).strip()
    lines = [ln.strip() for ln in msg.splitlines() if ln.strip()]
    key = next((ln for ln in lines if ln.startswith("full_key:")), "")
    first = lines[0] if lines else type(exc).__name__
    return f"{first} ({key})" if key and key not in first else first


def main() -> None:
    args = sys.argv[1:]
    hydra_flags = [a for a in args if a.startswith("-")]
    overrides = [a for a in args if not a.startswith("-")]
    # Only plain runs and -m sweeps are pre-validated; --help, --cfg, ... go straight to Hydra.
    if all(f in ("-m", "--multirun") for f in hydra_flags):
        err = validate_overrides(overrides)
        if err:
            print(f"ducct-run: error: {err}", file=sys.stderr)
            sys.exit(2)
        if hydra_flags:
            os.environ["DUCCT_SWEEP_TOTAL"] = str(sweep_size(overrides))
            os.environ["DUCCT_SWEEP_START"] = str(time.time())
    _task()


if __name__ == "__main__":
    main()
