"""Which runs may be averaged together (issue 31 §1).

Two runs belong to one setup only when their resolved configs (``.hydra/config.yaml``,
interpolations resolved) are equal in every key but :data:`POOLABLE` (the seed). Every key
in which some runs differ becomes a ``cfg:<dotted key>`` column of the summary frame; a
table splits a group of its keys (scenario × controller, ...) into **variants** wherever one
of these columns takes several values inside the group, and names each variant by the
differing keys (``risk.weight=10``). ``--pool`` turns the split off: the differing keys are
then only listed.

Values are compared as they are stored, after flattening: nested mappings become dotted
keys, lists one value (compact JSON), so a scenario layout (``scenario.pedestrians``) is one
key whose long value is named by a short digest in labels (``scenario.pedestrians#3fa2c1``).

Functions: :func:`flatten`, :func:`differing_keys`, :func:`add_config_columns`,
:func:`describe_differences` (the lines ``report.md`` and ``--by sweep`` print first),
:func:`value_label`.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any, Iterable, Mapping

import pandas as pd

from sim.harness import runfolder

POOLABLE = ("seed",)  # the only key in which runs of one setup may differ
PREFIX = "cfg:"
_LONG = 32  # lists / mappings longer than this (a layout) are named by a digest in labels


def flatten(cfg: Mapping, prefix: str = "") -> dict[str, Any]:
    """{"a": {"b": 1, "c": [1, 2]}} -> {"a.b": 1, "a.c": "[1,2]"} (lists as compact JSON)."""
    out: dict[str, Any] = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, key + "."))
        elif isinstance(v, (list, tuple, Mapping)):
            out[key] = json.dumps(v, separators=(",", ":"), sort_keys=True, default=str)
        else:
            out[key] = v
    return out


def _norm(v) -> str:
    """One comparable text per value (1 == 1.0; a missing key is its own value)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "<unset>"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        return repr(float(v))
    return str(v)


def differing_keys(configs: Iterable[Mapping[str, Any]]) -> list[str]:
    """Sorted flattened keys (not :data:`POOLABLE`) whose value is not the same in every
    flattened config; a key present in some configs only differs."""
    configs = list(configs)
    keys = sorted({k for c in configs for k in c})
    return [k for k in keys if k not in POOLABLE and len({_norm(c.get(k)) for c in configs}) > 1]


def add_config_columns(summary: pd.DataFrame, configs: Mapping[str, Mapping],
                       among: Iterable[str] | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The summary with one ``cfg:<key>`` column per key in which the configs of the runs
    ``among`` (run_dirs; default all) differ — every run's value (runs without a readable
    config: None) — and those keys. ``configs``: run_dir -> resolved config
    (:attr:`Collection.configs`)."""
    if not len(summary) or not configs:
        return summary, []
    flat = {d: flatten(c) for d, c in configs.items() if isinstance(c, Mapping)}
    among = set(flat) if among is None else set(among) & set(flat)
    keys = differing_keys(flat[d] for d in among)
    if not keys:
        return summary, []
    summary = summary.copy()
    rows = [flat.get(str(d), {}) for d in summary["run_dir"]]
    for k in keys:
        summary[PREFIX + k] = pd.Series([r.get(k) for r in rows], index=summary.index, dtype=object)
    return summary, keys


def value_label(v) -> str:
    """A value as a label shows it: short values as they are, long lists (a layout) as a digest."""
    s = "default" if v is None or (isinstance(v, float) and math.isnan(v)) else (
        f"{v:g}" if isinstance(v, float) else str(v))
    if len(s) > _LONG and s[:1] in "[{":
        return "#" + hashlib.sha1(s.encode()).hexdigest()[:6]
    return s


def short_key(col: str) -> str:
    """Column -> the name a label uses: ``cfg:controller.risk.weight`` -> ``risk.weight``."""
    c = col.removeprefix(PREFIX).removeprefix("ov:").removeprefix("controller.")
    return {"loc_setup": "C_loc", "pred_setup": "C_pred"}.get(c, c)


def item_label(col: str, v) -> str:
    """``risk.weight=10``; a ``_target_`` key names its class by its last part
    (``prediction=ConstantVelocityPredictor``, ``critics.centre_line=CentreLine``); where
    the value is missing: ``default`` for an override not given, ``none`` for a component
    absent from the config."""
    key = short_key(col)
    if key == "_target_" or key.endswith("._target_"):
        group = key.removesuffix("_target_").removesuffix(".") or "controller"
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return f"{group}={'default' if col.startswith('ov:') else 'none'}"
        return f"{group}={runfolder.class_name(v)}"
    lab = value_label(v)
    return f"{key}{lab}" if lab.startswith("#") else f"{key}={lab}"


def describe_differences(summary: pd.DataFrame, keys: list[str], by: str | None = None,
                         max_values: int = 6) -> list[str]:
    """One line per differing key: ``controller.risk.weight: 100 (A), 10 (B)`` with ``by``
    (a column such as the sweep tag) naming where each value occurs, else the values and
    their run counts."""
    lines = []
    for k in keys:
        col = summary[PREFIX + k]
        if col.map(_norm).nunique() < 2:
            continue
        if by is not None and by in summary:
            per = {}
            for tag, v in zip(summary[by].astype(str), col):
                per.setdefault(value_label(v), []).append(tag)
            vals = [f"{v} ({', '.join(dict.fromkeys(t))})" for v, t in per.items()]
        else:
            counts = col.map(value_label).value_counts(sort=False)
            vals = [f"{v} ({n} run{'s' if n != 1 else ''})" for v, n in counts.items()]
        more = f", … {len(vals) - max_values} more" if len(vals) > max_values else ""
        lines.append(f"{k}: " + ", ".join(vals[:max_values]) + more)
    return lines


def _text(runs: pd.DataFrame, col: str) -> pd.Series:
    return runs[col].map(_norm)


def varies_within(runs: pd.DataFrame, groups: list[str], col: str) -> bool:
    """Whether ``col`` takes more than one value inside some group of ``groups``."""
    if runs.empty:
        return False
    vals = _text(runs, col)
    if not groups:
        return vals.nunique() > 1
    return int(vals.groupby([_text(runs, g) for g in groups]).nunique().max()) > 1


def split_columns(runs: pd.DataFrame, keys: list[str], names: list[str]) -> list[str]:
    """The columns that name the variants of each ``keys`` group: the groups are split
    by every ``cfg:*`` column that varies inside one; ``names`` (readable columns such as
    C_loc or an override) are tried first and kept when they take part in the split and are
    a function of the config, then the ``cfg:*`` columns still needed. [] when every group
    is one setup."""
    inside = [c for c in runs.columns if c.startswith(PREFIX) and varies_within(runs, keys, c)]
    if not inside:
        return []
    kept: list[str] = []
    for c in [*names, *inside]:
        if c in kept or c not in runs.columns or not varies_within(runs, keys + kept, c):
            continue
        if c not in inside and varies_within(runs, keys + inside, c):
            continue  # differs where the configs do not (an override restating a default): not a variant
        kept.append(c)
        if not any(varies_within(runs, keys + kept, x) for x in inside):
            break
    return kept
