"""The report's figures (PNG), drawn with matplotlib's Agg canvas — no pyplot, no
global backend switch, so importing this module never touches an interactive session.

- :func:`baseline_boxplots` — paper fig:baseline_boxplots: TD, AV, CR, SF per
  controller and scenario (successful runs).
- :func:`nees_figure` — paper fig:L2_verification: pooled NEES densities per
  calibration setup against the χ²(2) pdf, localization and prediction panels (and the
  mean prediction NEES per horizon step when the samples carry h).
- :func:`reliability_figure` — P̂ against the observed frequency of C_t per bin,
  log–log, Wilson 95 % bars, counts per bin underneath.
- :func:`apr_vs_cr_figure`, :func:`horizon_figure` — the issue-7 comparison.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import stats

from sim.harness.report.nees import NeesPool
from sim.harness.report.tables import CONTROLLER_NAMES, sort_groups

BOX_METRICS = (("td_s", "TD [s]"), ("av_mps", "AV [m/s]"), ("cr_pct", "CR [%]"), ("sf", "SF [m/s²]"))


def _new(w: float, h: float, nrows=1, ncols=1, **kw):
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    return path


def _colors(n: int):
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def baseline_boxplots(runs: pd.DataFrame, path: Path, hue: str = "controller") -> Path | None:
    """One panel per metric; scenarios along x, one box per ``hue`` value (controller,
    or controller + variant). Successful runs only (like the tables)."""
    ok = runs[runs["status"] == "success"]
    if ok.empty or "scenario" not in ok or hue not in ok:
        return None
    scen = sort_groups(ok[["scenario"]].drop_duplicates(), ["scenario"])["scenario"].tolist()
    hues = sort_groups(ok[[hue]].drop_duplicates(), [hue])[hue].tolist() if hue == "controller" \
        else sorted(ok[hue].astype(str).unique())
    colors = _colors(len(hues))
    fig, axes = _new(4.2 * len(BOX_METRICS), 3.8, 1, len(BOX_METRICS))
    width = 0.8 / max(len(hues), 1)
    for ax, (col, label) in zip(axes[0], BOX_METRICS):
        if col not in ok:
            ax.set_visible(False)
            continue
        for j, hv in enumerate(hues):
            data, pos = [], []
            for i, s in enumerate(scen):
                v = pd.to_numeric(ok.loc[(ok["scenario"] == s) & (ok[hue].astype(str) == str(hv)), col],
                                  errors="coerce").dropna().to_numpy()
                if len(v):
                    data.append(v)
                    pos.append(i - 0.4 + width * (j + 0.5))
            if data:
                bp = ax.boxplot(data, positions=pos, widths=width * 0.85, patch_artist=True, showfliers=True,
                                flierprops={"markersize": 3})
                for b in bp["boxes"]:
                    b.set_facecolor(colors[j])
                    b.set_alpha(0.75)
                for med in bp["medians"]:
                    med.set_color("black")
        ax.set_xticks(range(len(scen)), scen)
        ax.set_xlim(-0.6, len(scen) - 0.4)
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    handles = [axes[0][0].add_patch(_patch(colors[j])) for j in range(len(hues))]
    fig.legend(handles, [CONTROLLER_NAMES.get(str(h), str(h)) for h in hues], loc="outside lower center",
               ncols=min(len(hues), 6), frameon=False)
    return _save(fig, path)


def _patch(color):
    from matplotlib.patches import Rectangle

    return Rectangle((0, 0), 0, 0, facecolor=color, alpha=0.75, edgecolor="black")


def nees_figure(pool: NeesPool, path: Path, x_max: float = 15.0, bin_w: float = 0.25) -> Path | None:
    """χ²(2) pdf and the pooled NEES histogram density per setup (step lines on
    [0, x_max], bins of ``bin_w``); the legend gives the mean NEES, the L2 divergence of
    the full sample and the share beyond x_max."""
    if not pool.hists:
        return None
    horizon = pool.horizon_frame()
    ncols = 3 if len(horizon) else 2
    fig, axes = _new(5.0 * ncols, 3.8, 1, ncols)
    edges = np.arange(0.0, x_max + 1e-9, bin_w)
    xs = np.linspace(0.0, x_max, 400)
    summary = pool.summary()
    for ax, kind, title in ((axes[0][0], "loc", "Localization NEES (position)"),
                            (axes[0][1], "pred", "Prediction NEES (all horizon steps)")):
        ax.plot(xs, stats.chi2.pdf(xs, 2), color="black", lw=2, label=r"$\chi^2_2$ pdf")
        rows = summary[summary["kind"] == kind]
        colors = _colors(len(rows))
        for c, (_, r) in zip(colors, rows.iterrows()):
            h = pool.hists[(kind, r["setup"])]
            dens = h.density(edges)
            ax.stairs(dens, edges, color=c, lw=1.5,
                      label=f"{r['setup']}: mean {r['nees_mean']:.3g}, D={r['l2']:.3g}, "
                            f"{100 * h.share_above(x_max):.0f}% > {x_max:g} (n={h.n})")
        ax.set_xlim(0, x_max)
        ax.set_xlabel("NEES")
        ax.set_ylabel("density")
        ax.set_title(title if len(rows) else title + " — no samples")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    if ncols == 3:
        ax = axes[0][2]
        for c, (setup, g) in zip(_colors(horizon["setup"].nunique()), horizon.groupby("setup")):
            ax.plot(g["h"], g["nees_mean"], marker=".", color=c, label=str(setup))
        ax.axhline(2.0, color="black", lw=1, ls="--", label="E[χ²₂] = 2")
        ax.set_yscale("log")
        ax.set_xlabel("horizon step h")
        ax.set_ylabel("mean prediction NEES")
        ax.set_title("Prediction NEES per horizon step")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


MAX_FACETS = 12


def _facet_layout(n: int, max_cols: int = 3) -> tuple[int, int]:
    ncols = min(max_cols, max(n, 1))
    return int(np.ceil(max(n, 1) / ncols)), ncols


def _color_map(labels) -> dict:
    labels = list(dict.fromkeys(labels))
    return dict(zip(labels, _colors(len(labels))))


def _legend_below(fig: Figure, handles, labels) -> None:
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 3), fontsize=7,
                   frameon=False)


def _sparse_log_ticks(ax, *which) -> None:
    """Few major ticks and no minor ones on log axes (a 1e-9..1 range otherwise costs
    seconds of tick layout per panel)."""
    from matplotlib.ticker import LogLocator, NullLocator

    for w in which:
        axis = ax.xaxis if w == "x" else ax.yaxis
        axis.set_major_locator(LogLocator(base=10, numticks=6))
        axis.set_minor_locator(NullLocator())


def reliability_figure(panels: dict, path: Path, title: str) -> Path | None:
    """``panels``: facet label -> {curve label -> :func:`calibration.reliability_table`}
    (a flat {curve -> table} is one unnamed facet). Per facet, top: observed frequency
    against mean P̂ per non-empty bin (log–log; bins without a collision drawn as open
    markers at the bottom edge), Wilson 95 % bars, the diagonal; bottom: steps per bin.
    At most ``MAX_FACETS`` facets are drawn (the title says so)."""
    if panels and all(isinstance(v, pd.DataFrame) for v in panels.values()):
        panels = {"": panels}
    panels = {f: {k: t for k, t in cur.items() if t is not None and int(t["n"].sum()) > 0}
              for f, cur in panels.items()}
    panels = {f: cur for f, cur in panels.items() if cur}
    if not panels:
        return None
    names = list(panels)[:MAX_FACETS]
    if len(panels) > MAX_FACETS:
        title += f" (first {MAX_FACETS} of {len(panels)} panels)"
    colors = _color_map(k for f in names for k in panels[f])
    pm = pd.concat([t.loc[t["n"] > 0, "p_mean"] for f in names for t in panels[f].values()])
    pm = pm[pm > 0]
    floor = max(min(pm.min() if len(pm) else 1e-6, 1e-6) / 2, 1e-9)
    nrows, ncols = _facet_layout(len(names))
    fig = Figure(figsize=(5.2 * ncols, 5.2 * nrows + 0.3 * len(colors) / 3 + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2 * nrows, ncols, height_ratios=[3, 1] * nrows)
    handles = {}
    for i, facet in enumerate(names):
        r, cidx = divmod(i, ncols)
        ax = fig.add_subplot(gs[2 * r, cidx])
        axc = fig.add_subplot(gs[2 * r + 1, cidx], sharex=ax)
        for a in (ax, axc):
            a.set_xscale("log")
            a.set_yscale("log")
            a.grid(alpha=0.3)
        ax.plot([floor, 1], [floor, 1], color="black", lw=1, ls="--")
        n_max = 1
        for label, t in panels[facet].items():
            c = colors[label]
            t = t[t["n"] > 0]
            x = np.maximum(t["p_mean"].to_numpy(float), floor)
            y = t["obs_freq"].to_numpy(float)
            ylo, yhi = t["obs_lo"].to_numpy(float), t["obs_hi"].to_numpy(float)
            hit = y > 0
            yerr = np.vstack([np.clip(y - ylo, 0, None), np.clip(yhi - y, 0, None)])
            h = ax.errorbar(x[hit], y[hit], yerr=yerr[:, hit], color=c, marker="o", ms=4, lw=1.2, capsize=2)
            handles.setdefault(label, h)
            ax.scatter(x[~hit], np.full(int((~hit).sum()), floor * 1.5), facecolors="none", edgecolors=c, s=25)
            n = t["n"].to_numpy(float)
            n_max = max(n_max, float(n.max()))
            axc.step(x, n, where="mid", color=c)
            axc.scatter(x, n, color=c, s=8)
        _sparse_log_ticks(ax, "x", "y")
        _sparse_log_ticks(axc, "x", "y")
        ax.set_ylim(floor, 1.5)
        ax.set_xlim(floor, 1.5)
        axc.set_ylim(0.7, n_max * 2.0)
        ax.set_ylabel("observed frequency of C_t")
        ax.set_title(facet or "all runs", fontsize=9)
        axc.set_xlabel("mean predicted risk P̂ in bin")
        axc.set_ylabel("steps per bin")
    import textwrap

    fig.suptitle("\n".join(textwrap.wrap(title + " — dashed: perfect calibration; open circles: bins "
                                          "without a collision", 140)), fontsize=9)
    _legend_below(fig, list(handles.values()), list(handles))
    return _save(fig, path)


def apr_vs_cr_figure(runs: pd.DataFrame, curve: str, path: Path, facet_cols=("scenario", "pred_setup")) -> Path | None:
    """APR [%] against CR [%] per run (dots) and per ``curve`` group mean (diamonds), one
    panel per facet; the diagonal is calibration-in-the-large (mean P̂ = collision
    frequency: C_t and CR share the 0.8 m threshold)."""
    ok = runs[runs["status"].isin(("success", "timeout", "aborted"))]
    if ok.empty or "apr" not in ok or "cr_pct" not in ok:
        return None
    ok = ok[np.isfinite(pd.to_numeric(ok["apr"], errors="coerce").to_numpy(float))].copy()
    if ok.empty:
        return None
    fcols = [c for c in facet_cols if c in ok and ok[c].notna().any()]
    ok["_facet"] = ok[fcols].astype(str).agg(" / ".join, axis=1) if fcols else ""
    facets = sorted(ok["_facet"].unique())[:MAX_FACETS]
    colors = _color_map(sorted(ok[curve].astype(str).unique()))
    nrows, ncols = _facet_layout(len(facets))
    fig, axes = _new(4.8 * ncols, 4.2 * nrows + 0.6, nrows, ncols)
    handles = {}
    for ax, facet in zip(axes.ravel(), facets):
        sub = ok[ok["_facet"] == facet]
        hi = 0.0
        for lab, c in colors.items():
            g = sub[sub[curve].astype(str) == lab]
            if g.empty:
                continue
            x, y = g["apr"].astype(float), g["cr_pct"].astype(float)
            ax.scatter(x, y, color=c, s=10, alpha=0.5)
            handles[lab] = ax.scatter([x.mean()], [y.mean()], color=c, s=70, marker="D", edgecolors="black")
            hi = max(hi, float(x.max()), float(y.max()))
        hi = hi * 1.05 if hi > 0 else 1.0
        ax.plot([0, hi], [0, hi], color="black", ls="--", lw=1)
        ax.set_xlabel("APR [%] (mean executed-step risk)")
        ax.set_ylabel("CR [%] (steps in collision)")
        ax.set_title(facet or "all runs", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(facets):]:
        ax.set_visible(False)
    fig.suptitle("Predicted against realised collision rate (dots: runs; diamonds: means; dashed: APR = CR)",
                 fontsize=9)
    _legend_below(fig, list(handles.values()), list(handles))
    return _save(fig, path)


def horizon_figure(frame: pd.DataFrame, path: Path) -> Path | None:
    """Per-horizon calibration (``frame``: facet, curve, h, brier, apr, base_rate): per
    facet, the Brier score and APR (solid) / observed frequency (dashed) against h, one
    colour per curve."""
    if frame is None or frame.empty:
        return None
    frame = frame.copy()
    if "facet" not in frame:
        frame["facet"] = ""
    if "curve" not in frame:
        frame["curve"] = frame.get("group", "all")
    facets = list(dict.fromkeys(frame["facet"]))[:MAX_FACETS]
    colors = _color_map(frame["curve"])
    fig, axes = _new(10, 3.0 * len(facets) + 0.6, len(facets), 2)
    handles = {}
    for row, facet in zip(axes, facets):
        for lab, g in frame[frame["facet"] == facet].groupby("curve", sort=False):
            g = g.sort_values("h")
            c = colors[lab]
            (handles[lab],) = row[0].plot(g["h"], g["brier"], marker=".", color=c)
            row[1].plot(g["h"], g["apr"], marker=".", color=c)
            row[1].plot(g["h"], g["base_rate"], ls="--", color=c)
        row[0].set_ylabel("Brier score")
        row[1].set_ylabel("APR (solid) / observed (dashed) [%]", fontsize=8)
        for a in row:
            a.set_title(facet or "all runs", fontsize=9)
            a.grid(alpha=0.3)
        row[0].set_xlabel("horizon step h")
        row[1].set_xlabel("horizon step h")
    _legend_below(fig, list(handles.values()), list(handles))
    return _save(fig, path)
