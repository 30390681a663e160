"""Hand-written fake Hydra multirun folders for the ducct-report tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

LOC_ALPHA = {"standard": 0.2, "under": 0.4, "over": 1e-3}
PRED = {"standard": (0.01, 1.0), "under": (0.05, 1.2), "over": (1e-4, 1.0)}


def episode(outcome="success", td=40.0, av=0.9, cr=1.0, sf=30.0, apr=0.5, brier=0.01, ll=0.05, **extra) -> dict:
    ep = {"outcome": outcome, "success": outcome == "success", "td_s": td, "av_mps": av, "cr_pct": cr, "sf": sf,
          "apr": apr, "brier": brier, "log_loss": ll, "nees_loc_mean": 2.0, "l2_loc": 0.1,
          "nees_pred_mean": 2.0, "l2_pred": 0.1, "n_steps": 100, "cycle_ms_median": 20.0,
          "cycle_ms_p95": 30.0, "package_version": "0.1.0", "git_commit": "abc"}
    ep.update(extra)
    return ep


def _merge(dst: dict, src: dict) -> None:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = v


def failed_episode(error="RuntimeError: boom") -> dict:
    return {"outcome": "failed", "success": False, "error": error, "package_version": "0.1.0", "git_commit": "abc"}


def make_run(root: Path, num: int, controller="ducct", scenario="c3p3", seed=0, loc="standard", pred="standard",
             ep: dict | str | None = None, steps: pd.DataFrame | None = None, nees: pd.DataFrame | None = None,
             risk: dict | None = None, overrides: list[str] | None = None, choices: bool = True,
             config: dict | None = None, online: str | None = None, alpha: float = 0.05) -> Path:
    """One run folder root/num with .hydra/{config,overrides,hydra}.yaml and the files
    given (``ep`` a dict is written as JSON, a str verbatim, None: no episode.json);
    ``config`` is merged into the stored config (nested dicts merged key by key);
    ``online``: the ``calibration/online`` choice (none | aci | aci_cdt) as a swept
    override with its ``alpha``; None: a config without calibration.online."""
    run = Path(root) / str(num)
    (run / ".hydra").mkdir(parents=True, exist_ok=True)
    rk = {"estimator": "grid", "model": "paper", "region": "box", "footprint": "paper", "normalisation": "paper",
          "kernel": "erf" if controller == "ducct" else "disk"}
    rk.update(risk or {})
    s_init, kappa = PRED[pred]
    cfg = {"seed": seed, "device": "cpu", "torch_threads": 1,
           "controller": {"name": controller, "use_risk": controller != "vanilla", "risk": rk},
           "calibration": {"localization": {"alpha": [LOC_ALPHA[loc]] * 5},
                           "prediction": {"sigma_init": s_init, "kappa_pred": kappa}},
           "scenario": {"name": scenario}, "localization": {"kind": "amcl"}}
    if online is not None:
        cfg["calibration"]["online"] = {"mode": online, "alpha": alpha}
    _merge(cfg, config or {})
    ovs = [f"controller={controller}", f"scenario={scenario}", f"seed={seed}",
           f"calibration/localization={loc}", f"calibration/prediction={pred}",
           *([f"calibration/online={online}"] if online is not None else []), *(overrides or [])]
    chosen = {"controller": controller, "scenario": scenario, "calibration/localization": loc,
              "calibration/prediction": pred, "localization": "amcl",
              **({"calibration/online": online} if online is not None else {})}
    hyd = {"hydra": {"job": {"num": num}, "runtime": {"choices": chosen if choices else {}}}}
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(ovs))
    (run / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump(hyd))
    if isinstance(ep, dict):
        (run / "episode.json").write_text(json.dumps(ep))
    elif isinstance(ep, str):
        (run / "episode.json").write_text(ep)
    if steps is not None:
        steps.to_parquet(run / "steps.parquet", index=False)
    if nees is not None:
        nees.to_parquet(run / "nees.parquet", index=False)
    return run


def fake_steps(rng: np.random.Generator, n=200, scale=0.02, vanilla=False, horizons=0) -> pd.DataFrame:
    p = rng.beta(0.3, 30.0, n) * scale / 0.01
    p = np.clip(p, 0, 1)
    c = rng.random(n) < p
    df = pd.DataFrame({"t": np.arange(n) * 0.05, "p_hat": np.full(n, np.nan) if vanilla else p, "c_t": c,
                       "min_dist": rng.uniform(0.5, 5, n)})
    for h in range(1, horizons + 1):
        ph = np.clip(p * (1 + 0.1 * h), 0, 1)
        df[f"p_hat_h{h}"] = ph
        df[f"c_t_h{h}"] = rng.random(n) < ph
    return df


def fake_nees(rng: np.random.Generator, scale_loc=1.0, scale_pred=1.0, n=300, T=4) -> pd.DataFrame:
    loc = pd.DataFrame({"kind": "loc", "h": np.nan, "value": rng.chisquare(2, n) * scale_loc})
    pred = pd.DataFrame({"kind": "pred", "h": np.repeat(np.arange(1, T + 1), n // T).astype(float),
                         "value": rng.chisquare(2, (n // T) * T) * scale_pred})
    return pd.concat([loc, pred], ignore_index=True)


def table_cell(table, row_keys, col_label, nth=0):
    """The Cell of the row whose key cells read row_keys, in the nth column labelled col_label.
    ``col_label="paper"``: the paper's value of the nth metric, from the companion table
    (``table.companion``, the paper's values in the same layout); KeyError when the paper
    has no such row."""
    if col_label == "paper":
        if table.companion is None:
            raise KeyError(row_keys)
        return table_cell(table.companion, row_keys, table.companion.columns[table.companion.n_keys + nth][0])
    cols = [i for i, c in enumerate(table.columns) if c[0] == col_label]
    for row in table.rows:
        if [c.text for c in row[:len(row_keys)]] == list(row_keys):
            return row[cols[nth]]
    raise KeyError(row_keys)
