"""``ducct-run``: the Hydra entry point (one episode, or a sweep with ``-m``).

Bad input gets one line on stderr and exit code 2 before anything runs: an unknown
config-group option, a wrong type or an out-of-range value (checked by composing the
config once per swept value and building the typed objects), so a sweep never starts
half-valid.
"""

from __future__ import annotations

import re
import subprocess
import sys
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


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def _task(dcfg: DictConfig) -> bool:
    import torch

    from sim.harness.episode import run_episode

    cfg = to_config(dcfg)
    torch.set_num_threads(cfg.torch_threads)
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    single = hc.mode is None or hc.mode.name == "RUN"
    summary = run_episode(cfg, out_dir, progress=single and sys.stderr.isatty(),
                          extra={**provenance(), "torch_threads": cfg.torch_threads})
    print_summary(summary, out_dir)
    return bool(summary["success"])


# ----------------------------------------------------------------------------- validation

_SWEEP_FN = re.compile(r"^\w+\(.*\)$")  # range(...), choice(...), glob(...): left to Hydra


def _group_dirs() -> dict[str, list[str]]:
    groups = {}
    for d in CONF_DIR.rglob("*"):
        if d.is_dir() and d.name != "hydra" and "hydra" not in d.relative_to(CONF_DIR).parts:
            opts = sorted(p.stem for p in d.glob("*.yaml"))
            if opts:
                groups[str(d.relative_to(CONF_DIR))] = opts
    return groups


def validate_overrides(overrides: list[str]) -> str | None:
    """Return a one-line error for the first bad override, or None."""
    from hydra import compose, initialize_config_dir

    groups = _group_dirs()
    swept: list[tuple[int, list[str]]] = []
    base = []
    for i, ov in enumerate(overrides):
        key, sep, value = ov.partition("=")
        if not sep:
            return f"override {ov!r} is not of the form key=value"
        key = key.lstrip("+~")
        values = [value] if _SWEEP_FN.match(value) or value.startswith("[") else value.split(",")
        if key in groups:
            for v in values:
                if v not in groups[key]:
                    return f"unknown {key} {v!r} (choose from: {', '.join(groups[key])})"
        if key.startswith("hydra"):
            continue
        base.append(f"{key}{sep}{values[0]}" if not _SWEEP_FN.match(value) else None)
        if len(values) > 1:
            swept.append((len(base) - 1, [f"{key}={v}" for v in values]))
    base_ok = [b for b in base if b is not None]
    variants = [base_ok] + [[*(b for j, b in enumerate(base) if j != idx and b is not None), alt]
                            for idx, alts in swept for alt in alts[1:]]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for ovs in variants:
            try:
                to_config(compose(config_name="config", overrides=ovs))
            except Exception as exc:  # Hydra/OmegaConf/ValueError: condense to one line
                return _one_line(exc)
    return None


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
    _task()


if __name__ == "__main__":
    main()
