"""``ducct-run``: the Hydra entry point (one episode, or a sweep with ``-m``).

Bad input gets one line on stderr and exit code 2 before anything runs: an unknown
config-group option, a wrong type or an out-of-range value (checked by composing the
config once per swept value and building the typed objects), so a sweep never starts
half-valid.
"""

from __future__ import annotations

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

from sim.harness import runfolder
from sim.harness.jobconfig import config_hash, register_resolvers
from sim.harness.runfolder import RUN_FILES  # noqa: F401  (the run folder's files: sim/harness/runfolder.py)

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"

# Light on purpose: a sweep's launcher workers import this module to run a job, and a job that
# finished in an earlier, interrupted sweep is skipped before torch or the ducct components
# are imported (sim/harness/jobconfig.py). The typed schema (sim/harness/schema.py) is
# registered where a config is composed: main(), validate_overrides, sweep_size.
register_resolvers()


def register_configs() -> None:
    """Register the typed schema with Hydra (imports the components; once is enough)."""
    from sim.harness.schema import register_configs as register

    register()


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


# (summary key, label with its unit, format): the single run's table; the paper's metrics take
# the report's labels and never-round-to-zero formats (sim/harness/report/aggregate.py METRICS)
SUMMARY_ROWS = (("outcome", "outcome", "{}"), ("td_s", "td", None), ("av_mps", "av", None), ("cr_pct", "cr", None),
                ("sf", "sf", None), ("apr", "apr", None), ("brier", "brier", None), ("log_loss", "ll", None),
                ("nees_loc_mean", "NEES loc, mean [1]", "{:.3g}"), ("nees_pred_mean", "NEES pred, mean [1]", "{:.3g}"),
                ("cycle_ms_median", "cycle, median [ms]", "{:.3g}"))


def summary_lines(summary: dict, out_dir: Path) -> list[str]:
    """The single run's metrics as plain lines: the run folder on a line of its own (never
    wrapped, so it can be copied), then one ``label [unit]   value`` line per metric in
    :data:`SUMMARY_ROWS` that the summary has (APR is a percentage: "APR [%]")."""
    from sim.harness.report.aggregate import METRICS

    rows = []
    for key, name, fmt in SUMMARY_ROWS:
        if key not in summary or summary[key] is None:
            continue
        metric = METRICS.get(name) if fmt is None else None
        label = metric.label.rstrip(" ↑↓") if metric else name
        val = summary[key]
        if isinstance(val, float):
            text = "—" if val != val else (metric.fmt if metric else fmt).format(val)
        else:
            text = str(val)
        rows.append((label, text))
    w = max(len(lab) for lab, _ in rows) if rows else 0
    v = max(len(t) for _, t in rows) if rows else 0
    return [f"run: {out_dir}"] + [f"  {lab.ljust(w)}  {t.rjust(v)}" for lab, t in rows]


def print_summary(summary: dict, out_dir: Path) -> None:
    print("\n".join(summary_lines(summary, out_dir)), flush=True)


def job_line(summary: dict | None, outcome: str, overrides: list[str], out_dir: Path) -> str:
    """One sweep job's result on one line: outcome, the job's overrides, TD / CR / APR with
    their units, and its folder."""
    parts = [outcome, " ".join(overrides) or "(no overrides)"]
    if summary:
        from sim.harness.report.aggregate import METRICS

        for key, name, unit in (("td_s", "td", "s"), ("cr_pct", "cr", "%"), ("apr", "apr", "%")):
            val = summary.get(key)
            if isinstance(val, (int, float)) and val == val:
                parts.append(f"{name.upper()} {METRICS[name].fmt.format(val)} {unit}")
    return "  ".join(parts + [f"-> {out_dir}"])


def verbose() -> bool:
    """``ducct-run -v``: a sweep prints each job's full table too (DUCCT_VERBOSE, set by main)."""
    return os.environ.get("DUCCT_VERBOSE", "") == "1"


def completed_summary(out_dir: Path, job_hash: str | None = None) -> dict | None:
    """The episode.json of a finished (success / timeout / aborted: Nav2's FollowPath
    abort, a navigation outcome like the others) run in out_dir whose stored
    ``config_hash`` equals job_hash, else None (a run of another setup, one written before
    hashes, or a crashed one is never taken as complete)."""
    summary = runfolder.completed_episode(out_dir)
    if summary is None:
        return None
    return summary if job_hash is not None and summary.get("config_hash") == job_hash else None


def report_sweep_progress(sweep_dir: Path, outcome: str, line: str = "") -> None:
    """One line after each job of a sweep: ``[done/total] <line>``, then the elapsed time and,
    once a job has really run, an ETA (skipped jobs say so and carry no ETA).

    ``main`` counts the sweep's jobs and exports DUCCT_SWEEP_TOTAL / DUCCT_SWEEP_START;
    launcher workers inherit the environment. Each job appends its outcome (success,
    timeout, failed, or skipped when it was complete already) to a ledger in the sweep
    folder named by the start time, so the count is this invocation's jobs only and works
    the same for joblib, submitit_local and Slurm. The ETA uses the jobs that really ran.
    """
    total = int(os.environ.get("DUCCT_SWEEP_TOTAL", "0") or 0)
    start = os.environ.get("DUCCT_SWEEP_START", "")
    if total <= 0 or not start:
        if line:
            print(line, flush=True)
        return
    ledger = sweep_dir / f".progress-{start}"
    with open(ledger, "a") as fh:  # one short O_APPEND write per job: safe across processes
        fh.write(outcome + "\n")
    outcomes = ledger.read_text().split()
    done, skipped = len(outcomes), outcomes.count("skipped")
    elapsed = time.time() - float(start)
    ran = done - skipped
    timing = f"{elapsed / 60:.1f} min"
    if ran and total > done:
        timing += f", ETA {elapsed / ran * (total - done) / 60:.1f} min"
    print(f"[{done}/{total}] {line or outcome}  ({timing})", flush=True)


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def _task(dcfg: DictConfig) -> bool:
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    single = hc.mode is None or hc.mode.name == "RUN"
    job_hash = config_hash(dcfg)
    done = completed_summary(out_dir, job_hash)
    overrides = list(hc.overrides.task)
    if done is not None:  # resume: this run finished in an earlier, interrupted sweep
        if single:
            print(f"skip (complete): {out_dir}")
        else:
            report_sweep_progress(Path(hc.sweep.dir), "skipped",
                                  job_line(None, "skip (complete)", overrides, out_dir))
        return bool(done["success"])
    if (out_dir / runfolder.EPISODE).exists():  # never leave the old run's files next to the new ones
        print(f"rerun (stored run is failed or of another config): {out_dir}")
        runfolder.clear(out_dir)
    # the job runs: only now the platform (torch, the components)
    from sim.harness.episode import run_episode
    from sim.harness.process import configure_worker
    from sim.harness.schema import to_config
    from sim.harness.stack import build_live_hook

    cfg = to_config(dcfg)
    configure_worker(cfg.torch_threads, cfg.keep_freed_memory)
    extra = {**provenance(), "torch_threads": cfg.torch_threads, "seed": cfg.seed, "config_hash": job_hash}
    on_step = build_live_hook(cfg)  # the live viewer, an episode hook (None unless viewer.live)
    try:
        progress = ("bar" if sys.stderr.isatty() else "lines") if single else False
        summary = run_episode(cfg, out_dir, on_step=on_step, progress=progress, extra=extra)
    except BaseException as exc:  # a crash is a recorded failure, never a silent navigation failure
        if on_step is not None:
            on_step.close()
        if not isinstance(exc, Exception):
            raise
        runfolder.write_failure(out_dir, traceback.format_exc(), {"error": f"{type(exc).__name__}: {exc}", **extra})
        print(f"ducct-run: run failed: {type(exc).__name__}: {exc} (traceback in {out_dir / runfolder.ERROR})",
              file=sys.stderr)
        if single:
            sys.exit(1)
        report_sweep_progress(Path(hc.sweep.dir), "failed",
                              job_line(None, f"failed ({type(exc).__name__}: {(str(exc).splitlines() or [''])[0]})", overrides, out_dir))
        return False
    if single or verbose():
        print_summary(summary, out_dir)
    if on_step is not None:  # the live viewer: keep serving if asked (viewer.keep_serving), then a clean stop
        on_step.finish(cfg.viewer.keep_serving)
    if not single:
        report_sweep_progress(Path(hc.sweep.dir), summary["outcome"],
                              job_line(summary, summary["outcome"], overrides, out_dir))
    return bool(summary["success"])


# ----------------------------------------------------------------------------- validation


def _group_dirs(extra_dirs: tuple[str, ...] = ()) -> dict[str, list[str]]:
    """Config groups under conf/ (``calibration/prediction``, ...) and their options, plus
    the options a user's config folders (``--config-dir``, ``hydra.searchpath``) add."""
    groups: dict[str, set[str]] = {}
    for root in (CONF_DIR, *map(Path, extra_dirs)):
        for d in root.rglob("*"):
            if d.is_dir() and "hydra" not in d.relative_to(root).parts:
                opts = {p.stem for p in d.glob("*.yaml")}
                if opts:
                    groups.setdefault(str(d.relative_to(root)), set()).update(opts)
    return {g: sorted(o) for g, o in groups.items()}


def _search_dirs(parsed: list[tuple[str, list[str]]], config_dirs: tuple[str, ...]) -> tuple[str, ...]:
    """The user's config folders: ``--config-dir`` ones and ``file://`` entries of a
    ``hydra.searchpath=[...]`` override."""
    dirs = list(config_dirs)
    for key, vals in parsed:
        if key.lstrip("+~") == "hydra.searchpath":
            dirs += [e.strip().removeprefix("file://") for e in vals[0].strip("[]").split(",")
                     if e.strip().startswith("file://")]
    return tuple(str(Path(d).resolve()) for d in dirs)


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


def validate_overrides(overrides: list[str], config_dirs: tuple[str, ...] = ()) -> str | None:
    """Return a one-line error for the first bad override, or None.

    Every value of every swept key is composed once (with the other keys at their
    first value) and turned into the typed objects, so value checks run too (a component's
    ``_target_`` included: importable, of its role). ``config_dirs``: a user's config
    folders (``--config-dir``), searched after conf/ as Hydra does.
    """
    from hydra import compose, initialize_config_dir

    from sim.harness.schema import to_config

    register_configs()
    try:
        parsed = expand_overrides(overrides)
    except Exception as exc:
        return _one_line(exc)
    dirs = _search_dirs(parsed, config_dirs)
    groups = _group_dirs(dirs)
    for key, vals in parsed:
        group = key.lstrip("+~")
        if group in groups:
            for v in vals:
                if v not in groups[group]:
                    return f"unknown {group} {v!r} (choose from: {', '.join(groups[group])})"
    plain = [(k, v) for k, v in parsed if not k.lstrip("+~").startswith("hydra")]
    search = [f"hydra.searchpath=[{','.join('file://' + d for d in dirs)}]"] if dirs else []
    firsts = [f"{k}={v[0]}" for k, v in plain]
    base = search + firsts
    variants = [base] + [search + firsts[:i] + [f"{k}={alt}"] + firsts[i + 1:]
                         for i, (k, v) in enumerate(plain) for alt in v[1:]]
    hydra_ovs = [f"{k}={v[0]}" for k, v in parsed if k.lstrip("+~").startswith("hydra")
                 and k.lstrip("+~") != "hydra.searchpath"]
    launcher = any(k.lstrip("+~").startswith(("hydra.launcher", "hydra/launcher")) for k, _ in parsed)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for ovs in variants:
            try:
                dcfg = compose(config_name="config", overrides=ovs)
                err = _appended_key_error([k for k, _ in plain if k.startswith("+") and k[1:] not in groups], dcfg)
                if err:
                    return err
                to_config(dcfg)
            except Exception as exc:  # Hydra/OmegaConf/ValueError: condense to one line
                return _with_suggestion(_one_line(exc), [k.lstrip("+~") for k, _ in plain], dcfg=None)
        if launcher:
            try:
                hcfg = compose(config_name="config", overrides=base + hydra_ovs, return_hydra_config=True)
            except Exception as exc:
                return _one_line(exc)
            n_jobs = hcfg.hydra.launcher.get("n_jobs", 1)
            if n_jobs is not None and n_jobs == 0:
                return "hydra.launcher.n_jobs must be a non-zero integer (>= 1, or -1 for all cores), got 0"
    return None


def _schema_paths() -> list[str]:
    """Dotted paths of every key of the default composed config (for "did you mean")."""
    from hydra import compose
    from omegaconf import OmegaConf

    out = []

    def walk(node, prefix):
        for k, v in node.items():
            out.append(prefix + str(k))
            if isinstance(v, dict):
                walk(v, f"{prefix}{k}.")

    walk(OmegaConf.to_container(compose(config_name="config"), resolve=False), "")
    return out


def _with_suggestion(msg: str, keys: list[str], dcfg=None) -> str:
    """Append "did you mean ..." when the error is about a key that does not exist."""
    import difflib

    if "Could not override" not in msg and "not in" not in msg and "Key '" not in msg:
        return msg
    paths = _schema_paths()
    for key in keys:
        if key in msg and key not in paths:
            close = difflib.get_close_matches(key, paths, n=3, cutoff=0.6)
            if close:
                return f"{msg} (did you mean {' or '.join(close)}?)"
            parent = key.rsplit(".", 1)[0] if "." in key else ""
            valid = [p.rsplit(".", 1)[-1] for p in paths if (p.rsplit(".", 1)[0] if "." in p else "") == parent]
            return f"{msg} (valid keys{' of ' + parent if parent else ''}: {', '.join(valid)})"
    return msg


def _appended_key_error(keys: list[str], dcfg) -> str | None:
    """A ``+key`` appended where the schema declares its fields is a typo unless it is a
    field (of a user's component ``Config``, typed by its ``_target_``): an error with the
    closest field. Under a free-form dict (a critic's parameters) the typed critic
    parameters (``ducct/planning/critics/base.py``) refuse unknown keys when the config is
    built, with the critic's valid keys."""
    import difflib

    from omegaconf import OmegaConf

    from sim.harness.schema import typed_schema

    schema = typed_schema(dcfg)  # each component group typed by its _target_'s Config
    for key in keys:
        key = key.lstrip("+")
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(schema, parent) if parent else schema
        if node is None or not OmegaConf.is_config(node) or OmegaConf.get_type(node) in (dict, None):
            continue
        names = list(node.keys())
        if leaf in names:  # a key of a user's component Config that our defaults lack: appended, as it must be
            continue
        close = difflib.get_close_matches(leaf, names, n=1, cutoff=0.0)
        hint = f"did you mean {close[0]}?" if close else f"valid: {', '.join(names)}"
        return f"unknown key +{key} ({hint})"
    return None


def sweep_size(overrides: list[str]) -> int:
    """Number of jobs a ``-m`` sweep will launch: the experiment preset's
    ``hydra.sweeper.params`` combined with the command line (which wins per key)."""
    from hydra import compose, initialize_config_dir

    register_configs()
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
    if exc.__cause__ is not None and msg.startswith("Error merging override"):  # say why
        cause = str(exc.__cause__).strip().splitlines()
        msg = f"{msg}: {cause[0]}" if cause else msg
    lines = [ln.strip() for ln in msg.splitlines() if ln.strip()]
    key = next((ln for ln in lines if ln.startswith("full_key:")), "")
    first = lines[0] if lines else type(exc).__name__
    return f"{first} ({key})" if key and key not in first else first


def _split_config_dirs(args: list[str]) -> tuple[list[str], tuple[str, ...]]:
    """(the arguments without ``--config-dir DIR`` / ``-cd DIR`` / ``--config-dir=DIR``, the DIRs)."""
    rest, dirs, i = [], [], 0
    while i < len(args):
        a = args[i]
        if a in ("--config-dir", "-cd") and i + 1 < len(args):
            dirs.append(args[i + 1])
            i += 2
            continue
        if a.startswith("--config-dir="):
            dirs.append(a.split("=", 1)[1])
        else:
            rest.append(a)
        i += 1
    return rest, tuple(dirs)


def main() -> None:
    args, config_dirs = _split_config_dirs(sys.argv[1:])
    if any(a in ("-v", "--verbose") for a in args):  # ours, not Hydra's: each sweep job's table too
        os.environ["DUCCT_VERBOSE"] = "1"
        args = [a for a in args if a not in ("-v", "--verbose")]
        sys.argv = [sys.argv[0], *(a for a in sys.argv[1:] if a not in ("-v", "--verbose"))]
    hydra_flags = [a for a in args if a.startswith("-")]
    overrides = [a for a in args if not a.startswith("-")]
    # Only plain runs and -m sweeps (with a user's --config-dir) are pre-validated; --help, --cfg, ... go
    # straight to Hydra.
    if all(f in ("-m", "--multirun") for f in hydra_flags):
        err = validate_overrides(overrides, config_dirs)
        if err:
            print(f"ducct-run: error: {err}", file=sys.stderr)
            sys.exit(2)
        if hydra_flags:
            os.environ["DUCCT_SWEEP_TOTAL"] = str(sweep_size(overrides))
            os.environ["DUCCT_SWEEP_START"] = str(time.time())
    register_configs()  # Hydra composes over the typed schema (--help, --cfg too)
    _task()


if __name__ == "__main__":
    main()
