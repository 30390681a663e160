"""Find the run folders of one or more Hydra multirun folders and collect them into one
pandas frame (``summary.csv``).

A run folder is any folder below DIR (DIR itself included) that holds
``.hydra/config.yaml``. Its ``status``:

- ``success`` / ``timeout`` / ``aborted``: a complete run (``episode.json`` parsed, outcome one
  of these; ``aborted``: the controller failed longer than ``controller.failure_tolerance_s``);
- ``failed``: ``episode.json`` says ``outcome: failed`` (the run crashed; an ``error``
  string, no metrics). Not a navigation failure: excluded from SR and from every mean;
- ``incomplete``: no ``episode.json`` (still running, killed, never started);
- ``corrupt``: ``episode.json`` (or ``.hydra/config.yaml``) exists but cannot be parsed,
  is not a mapping, or has no valid ``outcome``. Reported by file name and skipped.

Every other file of a run that the report reads (``.hydra/hydra.yaml``,
``.hydra/overrides.yaml``, ``steps.parquet``, ``nees*.parquet``, ``record.npz``) is
checked too (the parquet footer, the zip directory): an unreadable one is named in
``Collection.corrupt`` (the run keeps its status; what needs the file is left out).

``setup``: "paper" or the short form of ``paper_diff`` (a table splits its rows by it
when runs of different setups are pooled). ``paper_diff``: the setup keys of :data:`sim.harness.reference.PAPER_SETUP` in which the
run's stored config differs from the paper's, as ``key=value (paper: value)`` joined by
"; " (empty: the paper's setup; keys missing from the stored config are not compared).

Column names of the frame: the config columns of :data:`CONFIG_COLUMNS` (setup labels
from ``hydra.runtime.choices``, falling back to the overrides, then to the numbers of
paper tab:calib_setups; ``online_setup`` — none | aci | aci_cdt — to
``calibration.online.mode``, and "none" for a config from before that key),
``overrides`` (the run's overrides joined by a space), one ``ov:<key>`` column per
override key (so any swept key is visible), every scalar key of ``episode.json`` under
its own name, and ``run_dir``, ``sweep_dir``, ``job_num``, ``status``, ``error``.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from sim.harness import runfolder
from sim.harness.reference import PAPER_SETUP
from sim.harness.runfolder import COMPLETE, OUTCOMES  # noqa: F401  (COMPLETE: the statuses that count for SR)
COUNTED = (*COMPLETE, "failed")  # statuses a table looks at (failed: counted as crashed, nowhere else)

# summary column -> dotted key in .hydra/config.yaml
CONFIG_KEYS = {
    "seed": "seed",
    "device": "device",
    "torch_threads": "torch_threads",
    "alpha": "calibration.localization.alpha",
    "sigma_init": "calibration.prediction.sigma_init",
    "kappa_pred": "calibration.prediction.kappa_pred",
    "localization_kind": "localization.kind",
    "risk.estimator": "controller.risk.estimator",
    "risk.model": "controller.risk.model",
    "risk.region": "controller.risk.region",
    "risk.footprint": "controller.risk.footprint",
    "risk.normalisation": "controller.risk.normalisation",
    "risk.kernel": "controller.risk.kernel",
    "use_risk": "controller.use_risk",
    "online_alpha": "calibration.online.alpha",
}
RISK_COLUMNS = ("risk.estimator", "risk.model", "risk.region", "risk.footprint", "risk.normalisation")
# label columns from Hydra's group choices: column -> (choice group, config fallback key)
CHOICE_COLUMNS = {
    "controller": ("controller", "controller.name"),
    "scenario": ("scenario", "scenario.name"),
    "loc_setup": ("calibration/localization", None),
    "pred_setup": ("calibration/prediction", None),
    "online_setup": ("calibration/online", "calibration.online.mode"),
    "experiment": ("experiment", None),
}
CONFIG_COLUMNS = tuple(CHOICE_COLUMNS) + tuple(CONFIG_KEYS)

# paper tab:calib_setups, to label runs whose Hydra choices are not recorded
_LOC_SETUPS = {0.2: "standard", 0.4: "under", 1e-3: "over"}
_PRED_SETUPS = {(0.01, 1.0): "standard", (0.05, 1.2): "under", (1e-4, 1.0): "over"}


@dataclass
class Collection:
    """What :func:`collect_runs` found. ``summary`` has one row per run folder (every
    status); ``corrupt`` lists (file, reason) of the unparsable files."""

    summary: pd.DataFrame
    corrupt: list[tuple[str, str]] = field(default_factory=list)
    roots: list[Path] = field(default_factory=list)
    configs: dict[str, dict] = field(default_factory=dict)  # run_dir -> resolved config (report/variants.py)

    def counts(self) -> dict[str, int]:
        s = self.summary["status"] if len(self.summary) else pd.Series([], dtype=str)
        return {
            "unreadable_files": len(self.corrupt),
            "found": int(len(s)),
            "used": int(s.isin(COMPLETE).sum()),
            "success": int((s == "success").sum()),
            "timeout": int((s == "timeout").sum()),
            "aborted": int((s == "aborted").sum()),
            "false_arrival": int((s == "false_arrival").sum()),
            "failed": int((s == "failed").sum()),
            "incomplete": int((s == "incomplete").sum()),
            "corrupt": int((s == "corrupt").sum()),
        }

    def only(self, pairs: list[tuple[str, str]]) -> "Collection":
        """The runs whose Hydra overrides set every KEY to VALUE (``pairs``; the prefixes
        + / ~ / ++ do not matter), e.g. [("risk_variant", "paper_square")]."""
        keep = pd.Series(True, index=self.summary.index)
        for key, value in pairs:
            col = f"ov:{key.lstrip('+~')}"
            keep &= self.summary[col].astype(str) == str(value) if col in self.summary else False
        return Collection(self.summary[keep].reset_index(drop=True), self.corrupt, self.roots, self.configs)

    @property
    def complete(self) -> pd.DataFrame:
        """Runs that count (outcome success or timeout)."""
        return self.summary[self.summary["status"].isin(COMPLETE)].copy()


def find_run_dirs(roots: Iterable[str | os.PathLike]) -> list[Path]:
    """Every folder at or below each root holding ``.hydra/config.yaml``, sorted
    naturally (``2`` before ``10``), without duplicates; ``report/`` folders skipped."""
    found: dict[Path, None] = {}
    for root in roots:
        root = Path(root)
        if runfolder.is_run_dir(root):
            found[root.resolve()] = None
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d not in ("report", "__pycache__") and not d.startswith(".")
                                 or d == ".hydra")
            if ".hydra" in dirnames:
                dirnames.remove(".hydra")
                if runfolder.is_run_dir(Path(dirpath)):
                    found[Path(dirpath).resolve()] = None
    return sorted(found, key=_natural_key)


def _natural_key(p: Path):
    return [(0, int(part), "") if part.isdigit() else (1, 0, part) for part in p.parts]


def get_dotted(cfg: Any, key: str, default=None):
    cur = cfg
    for part in key.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return default
        cur = cur[part]
    return cur


def _scalar(v):
    """Config value -> a frame cell: scalars as they are, equal-valued lists as their
    value (alpha = [0.2]*5 -> 0.2), other lists/dicts as compact JSON."""
    if isinstance(v, (list, tuple)):
        flat = list(v)
        if flat and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in flat) \
                and len(set(flat)) == 1:
            return flat[0]
        return json.dumps(v, separators=(",", ":"))
    if isinstance(v, dict):
        return json.dumps(v, separators=(",", ":"), sort_keys=True)
    return v


def _close(a, b) -> bool:
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-12)
    except (TypeError, ValueError):
        return False


def infer_loc_setup(alpha) -> str | None:
    for val, name in _LOC_SETUPS.items():
        if _close(alpha, val):
            return name
    return None


def infer_pred_setup(sigma_init, kappa) -> str | None:
    for (s, k), name in _PRED_SETUPS.items():
        if _close(sigma_init, s) and _close(kappa, k):
            return name
    return None


def parse_overrides(overrides) -> dict[str, str]:
    """["controller=dra", "+a.b=1"] -> {"controller": "dra", "a.b": "1"} (prefix +/~/++ dropped)."""
    out = {}
    for ov in overrides or []:
        key, sep, value = str(ov).partition("=")
        if sep:
            out[key.lstrip("+~")] = value
    return out


def _same(a, b) -> bool:
    if isinstance(b, (list, tuple)):
        return isinstance(a, (list, tuple)) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(b, str):
        return str(a) == b
    return _close(a, b)


def setup_diff(cfg: dict, reference: dict = PAPER_SETUP) -> str:
    """"key=value (paper: value)" for each reference key the stored config sets to
    something else, joined by "; "; "" when it matches (missing keys not compared). With the
    paper's reference the scenario counts too: a paper scenario's name and its shipped
    layout (:func:`sim.harness.reference.scenario_diff`), and so does every ``_target_``
    naming a class of the user's (``controller._target_=StraightToGoal (paper: ours)``)."""
    out = []
    if reference is PAPER_SETUP and "scenario" in cfg:
        from sim.harness.reference import scenario_diff

        out += [d for d in (scenario_diff(cfg["scenario"]),) if d]
    if reference is PAPER_SETUP:  # a component of the user's (docs/extending.md) is not the paper's setup either
        out += [f"{key}={runfolder.class_name(t)} (paper: ours)" for key, t in runfolder.user_targets(cfg).items()]
    for key, ref in reference.items():
        v = get_dotted(cfg, key, _MISSING)
        if v is _MISSING or _same(v, ref):
            continue
        out.append(f"{key}={_short(v)} (paper: {_short(ref)})")
    return "; ".join(out)


_MISSING = object()
CONFIG_FIELD = "_config"  # read_run hands the resolved config to collect_runs under this row key


def setup_label(diff: str) -> str:
    """Short name of a setup from :func:`setup_diff`: "paper", or the differing keys
    (without a leading ``controller.``) with their values ("world.goal=[7, 3],
    episode.time_limit_s=8")."""
    if not diff:
        return "paper"
    return ", ".join(_target_label(d.split(" (paper:")[0]).removeprefix("controller.") for d in diff.split("; "))


def _target_label(item: str) -> str:
    """``controller._target_=StraightToGoal`` -> ``controller=StraightToGoal`` (other items as they are)."""
    key, sep, value = item.partition("=")
    return f"{key.removesuffix('._target_')}={value}" if sep and key.endswith("._target_") else item


def _short(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def check_files(run_dir: Path) -> list[tuple[str, str]]:
    """(file, reason) for each data file of the run that exists but cannot be read
    (:func:`sim.harness.runfolder.unreadable_files`)."""
    return runfolder.unreadable_files(run_dir)


def read_run(run_dir: Path, root: Path | None = None) -> tuple[dict, list[tuple[str, str]]]:
    """One run folder -> (row of the summary, [(corrupt file, reason)])."""
    run_dir = Path(run_dir)
    corrupt: list[tuple[str, str]] = []
    row: dict[str, Any] = {"run_dir": str(run_dir), "sweep_dir": str(root) if root is not None else "",
                           "status": "incomplete", "error": ""}
    hyd = (run_dir / runfolder.HYDRA_CONFIG).parent  # for the names of broken files
    try:
        cfg = runfolder.read_config(run_dir)
        if cfg is None:
            raise runfolder.RunFolderError("no such file")
    except runfolder.RunFolderError as exc:
        corrupt.append((str(run_dir / runfolder.HYDRA_CONFIG), _reason(exc)))
        row["status"] = "corrupt"
        return row, corrupt
    row[CONFIG_FIELD] = cfg
    row["paper_diff"] = setup_diff(cfg)
    row["setup"] = setup_label(row["paper_diff"])
    choices: dict = {}
    job_num = None
    try:
        hcfg = runfolder.read_hydra(run_dir, "hydra.yaml") or {}
        choices = get_dotted(hcfg, "hydra.runtime.choices", {}) or {}
        job_num = get_dotted(hcfg, "hydra.job.num")
    except Exception as exc:  # a broken hydra.yaml only costs the labels; fall back below, and say so
        choices = {}
        corrupt.append((str(hyd / "hydra.yaml"), _reason(exc)))
    overrides: dict[str, str] = {}
    try:
        ov_list = runfolder.read_hydra(run_dir, "overrides.yaml") or []
        overrides = parse_overrides(ov_list if isinstance(ov_list, list) else [])
    except Exception as exc:
        overrides = {}
        corrupt.append((str(hyd / "overrides.yaml"), _reason(exc)))
    for col, key in CONFIG_KEYS.items():
        row[col] = _scalar(get_dotted(cfg, key))
    for col, (group, fallback) in CHOICE_COLUMNS.items():
        val = choices.get(group) if isinstance(choices, dict) else None
        if val is None:
            val = overrides.get(group)
        if val is None and fallback is not None:
            val = get_dotted(cfg, fallback)
        row[col] = None if val is None else str(val)
    row["controller"] = runfolder.controller_name(cfg, row["controller"])  # a user's _target_: its class
    name = get_dotted(cfg, "scenario.name")
    if name is not None and str(name) != row["scenario"]:  # a scene named in the config (experiment=smoke's
        row["scenario"] = str(name)  # "smoke" over the c3p3 group, a user's own layout): its own name
    if row["loc_setup"] is None:
        row["loc_setup"] = infer_loc_setup(row["alpha"]) or ("custom" if row["alpha"] is not None else None)
    if row["pred_setup"] is None:
        row["pred_setup"] = (infer_pred_setup(row["sigma_init"], row["kappa_pred"])
                             or ("custom" if row["sigma_init"] is not None else None))
    if row["online_setup"] is None:  # a config without calibration.online predates it: no online calibration
        row["online_setup"] = "none"
    row["job_num"] = job_num if job_num is not None else _job_num_from_name(run_dir)
    row["overrides"] = " ".join(f"{k}={v}" for k, v in overrides.items())
    for k, v in overrides.items():
        row[f"ov:{k}"] = v

    corrupt.extend(check_files(run_dir))
    ep_path = run_dir / runfolder.EPISODE
    if not ep_path.exists():
        return row, corrupt
    try:
        ep = runfolder.read_episode(run_dir)
        outcome = ep.get("outcome")
        if outcome not in OUTCOMES:
            raise ValueError(f"outcome {outcome!r} not one of {', '.join(OUTCOMES)}")
    except ValueError as exc:  # RunFolderError (unreadable, not an object) or a bad outcome
        corrupt.append((str(ep_path), _reason(exc)))
        row["status"] = "corrupt"
        return row, corrupt
    for k, v in ep.items():
        if k in row and k not in ("error",):
            k = f"episode.{k}"
        if isinstance(v, (list, dict)):
            continue
        row[k] = v
    if "apr" in row and "apr_pct" not in row:  # episode.json's apr is in percent; name it so
        row["apr_pct"] = row["apr"]
    row["status"] = outcome
    row["error"] = str(ep.get("error", "") or "")
    return row, corrupt


def _job_num_from_name(run_dir: Path):
    return int(run_dir.name) if run_dir.name.isdigit() else None


def _reason(exc: Exception) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}"[:200]


def collect_runs(roots: Iterable[str | os.PathLike]) -> Collection:
    """Read every run folder below ``roots`` into one frame (see the module docstring)."""
    roots = [Path(r) for r in roots]
    rows, corrupt, configs = [], [], {}
    for run_dir in find_run_dirs(roots):
        root = next((r for r in roots if _is_below(run_dir, r)), None)
        row, bad = read_run(run_dir, root)
        configs[row["run_dir"]] = row.pop(CONFIG_FIELD, None)
        rows.append(row)
        corrupt.extend(bad)
    frame = pd.DataFrame(rows)
    if len(frame):
        lead = [c for c in ("status", *CONFIG_COLUMNS, "outcome", "success") if c in frame.columns]
        tail = [c for c in ("overrides", "run_dir", "sweep_dir", "job_num", "error") if c in frame.columns]
        mid = [c for c in frame.columns if c not in lead and c not in tail]
        frame = frame[lead + mid + tail]
    else:
        frame = pd.DataFrame(columns=["status", *CONFIG_COLUMNS, "run_dir", "sweep_dir", "job_num", "error"])
    return Collection(frame, corrupt, roots, {d: c for d, c in configs.items() if c is not None})


def _is_below(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
        return True
    except ValueError:
        return False
