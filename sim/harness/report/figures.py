"""The report's figures (PNG), drawn with matplotlib's Agg canvas — no pyplot, no
global backend switch, so importing this module never touches an interactive session.

- :func:`baseline_boxplots` — paper fig:baseline_boxplots: TD, AV, CR, SF per
  controller and scenario (successful runs).
- :func:`nees_figure` — paper fig:L2_verification: pooled NEES densities per
  calibration setup against the χ²(2) pdf, localization and prediction panels (and the
  mean prediction NEES per horizon step when the samples carry h).
- :func:`reliability_figure` — P̂ against the observed frequency of C_t per bin,
  log–log, Wilson 95 % bars, counts per bin underneath.
- :func:`apr_vs_cr_figure`, :func:`horizon_figure` — the risk-model variants.
- :func:`online_profile_figure` — online calibration: truth coverage (and the
  calibrator's own) against the horizon step or the time since the start.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
from scipy import stats

from sim.harness.report.collect import COMPLETE
from sim.harness.report.nees import NeesPool
from sim.harness.report.tables import CONTROLLER_NAMES, sort_groups

BOX_METRICS = (("td_s", "TD [s]"), ("av_mps", "AV [m/s]"), ("cr_pct", "CR [%]"), ("sf", "SF [per-sample sum]"))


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


def baseline_boxplots(runs: pd.DataFrame, path: Path, hue: str = "controller", expected: pd.DataFrame | None = None,
                      hue_order: list | None = None) -> Path | None:
    """One panel per metric; scenarios along x, one box per ``hue`` value (controller,
    or controller + variant) in ``hue_order`` (default: the tables' order for controllers,
    else as first seen). Successful runs only (like the tables); ``expected``: the complete
    runs of the same cells (with ``hue``) — a cell whose runs all failed to succeed is
    written on the panel ("no successful run, 2/2 timeout") instead of left blank."""
    ok = runs[runs["status"] == "success"]
    if ok.empty or "scenario" not in ok or hue not in ok:
        return None
    every = expected[expected["status"].isin(COMPLETE)] if expected is not None and hue in expected else ok
    scen = sort_groups(every[["scenario"]].drop_duplicates(), ["scenario"])["scenario"].tolist()
    if hue_order is None:
        hue_order = sort_groups(every[[hue]].drop_duplicates(), [hue])[hue].tolist() if hue == "controller" \
            else list(dict.fromkeys(every[hue].astype(str)))
    hues = [h for h in hue_order if str(h) in set(every[hue].astype(str))]
    colors = list(_color_map(hues).values())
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
                x = i - 0.4 + width * (j + 0.5)
                if len(v):
                    data.append(v)
                    pos.append(x)
                    continue
                cell = every[(every["scenario"] == s) & (every[hue].astype(str) == str(hv))]
                if len(cell):
                    st = cell["status"].value_counts()
                    why = ", ".join(f"{int(n)}/{len(cell)} {k}" for k, n in st.items())
                    ax.text(x, 0.5, f"no successful run ({why})", transform=ax.get_xaxis_transform(),
                            rotation=90, ha="center", va="center", fontsize=7, color=colors[j])
            if data:
                bp = ax.boxplot(data, positions=pos, widths=width * 0.85, patch_artist=True, showfliers=True,
                                flierprops={"markersize": 3})
                for b in bp["boxes"]:
                    b.set_facecolor(colors[j])
                    b.set_alpha(0.75)
                for med, v in zip(bp["medians"], data):
                    if np.ptp(v) > 0:  # on the box: white on a dark box (online=none is black), else black
                        med.set_color("white" if _luminance(colors[j]) < 0.4 else "black")
                    else:  # a box of equal values (one run) is only its median line: in the hue's colour, thick
                        med.set_color(colors[j])
                        med.set_linewidth(3.0)
        ax.set_xticks(range(len(scen)), scen)
        ax.set_xlim(-0.6, len(scen) - 0.4)
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    handles = [axes[0][0].add_patch(_patch(colors[j])) for j in range(len(hues))]
    fig.legend(handles, [CONTROLLER_NAMES.get(str(h), str(h)) for h in hues], loc="outside lower center",
               ncols=min(len(hues), 6), frameon=False)
    return _save(fig, path)


def _luminance(color) -> float:
    """Relative luminance (0 black .. 1 white) of a matplotlib colour."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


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
    summary = pool.summary()
    n_curves = int(summary.groupby("kind").size().max())
    below = n_curves > 3  # many setups: legends under the panels, where they hide no curve

    def legend(ax):
        if below:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=1, frameon=False)
        else:
            ax.legend(fontsize=7)

    fig, axes = _new(5.0 * ncols, 3.8 + (0.3 * (2 * n_curves + 1) if below else 0.0), 1, ncols)
    edges = np.arange(0.0, x_max + 1e-9, bin_w)
    xs = np.linspace(0.0, x_max, 400)
    styles = _nees_styles([*summary["setup"], *horizon["setup"]])
    for ax, kind, title in ((axes[0][0], "loc", "Localization NEES (position)"),
                            (axes[0][1], "pred", "Prediction NEES (all horizon steps)")):
        ax.plot(xs, stats.chi2.pdf(xs, 2), color=REFERENCE_GREY, lw=2.5, label=r"$\chi^2_2$ pdf")
        rows = summary[summary["kind"] == kind]
        for _, r in rows.iterrows():
            h = pool.hists[(kind, r["setup"])]
            dens = h.density(edges)
            ax.stairs(dens, edges, **styles[str(r["setup"])], lw=1.5,
                      label=f"{r['setup']}: mean NEES {r['nees_mean']:.3g}, L2 divergence D = {r['l2']:.3g}\n"
                            f"{100 * h.share_above(x_max):.0f}% of samples > {x_max:g} (n = {h.n})")
        ax.set_xlim(0, x_max)
        ax.set_xlabel("NEES [1]")
        ax.set_ylabel("density [1/NEES]")
        ax.set_title(title if len(rows) else title + " — no samples")
        legend(ax)
        ax.grid(alpha=0.3)
    if ncols == 3:
        ax = axes[0][2]
        for setup, g in horizon.groupby("setup"):
            ax.plot(g["h"], g["nees_mean"], marker=".", **styles[str(setup)], label=str(setup))
        ax.axhline(2.0, color=REFERENCE_GREY, lw=1.5, ls=":", label="E[χ²₂] = 2")
        v = horizon["nees_mean"].to_numpy(float)
        v = v[np.isfinite(v) & (v > 0)]
        if len(v) and max(v.max(), 2.0) / min(v.min(), 2.0) > 10:  # log only where it spans a decade
            ax.set_yscale("log")
            # plain numbers with as many digits as the decade needs (a fixed format printed 1e-3 as "0.00")
            ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:.{max(0, -int(np.floor(np.log10(y))))}f}"
                                                       if y > 0 else "0"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("horizon step h")
        ax.set_ylabel("mean prediction NEES")
        ax.set_title("Prediction NEES per horizon step")
        legend(ax)
        ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


MAX_FACETS = 12
SETUP_ORDER = ("standard", "under", "over")


def _setup_colors(setups) -> dict:
    """One colour per calibration setup, the same in every panel and figure
    (standard, under, over first; others after)."""
    rest = sorted({str(s) for s in setups} - set(SETUP_ORDER))
    names = [*SETUP_ORDER, *rest]
    return dict(zip(names, _colors(len(names))))


def _facet_layout(n: int, max_cols: int = 3) -> tuple[int, int]:
    """(rows, cols) for n panels: the fewest rows of at most ``max_cols``, then as few
    columns as fill them (4 -> 2 x 2, not 2 x 3 with two blank slots; 5 -> 2 x 3)."""
    n = max(n, 1)
    rows = -(-n // max_cols)
    return rows, -(-n // rows)


CONTROLLER_COLOR_INDEX = {"vanilla": 0, "dra": 1, "ducct": 2, "dra_official": 3}  # tab10, in every figure
ONLINE_COLORS = {"none": "black", "aci": "tab:blue", "aci_cdt": "tab:red"}  # the online modes, in every figure


SETUP_LINESTYLES = {"standard": "-", "under": "--", "over": "-."}
REFERENCE_GREY = "0.55"  # the chi^2 references: not black, which is online=none


def _nees_styles(labels) -> dict:
    """{label: dict(color=, ls=)} for the NEES curves. A label "setup, online=mode" (an
    online-calibration report) gets its online mode's colour (ONLINE_COLORS, as in every
    online figure) and its setup's line style, so nine curves read as 3 x 3; any other
    label its setup's colour (``_setup_colors``), solid."""
    labels = list(dict.fromkeys(str(lab) for lab in labels))
    parsed = {lab: re.fullmatch(r"(.+), online=(\w+)", lab) for lab in labels}
    colors = _setup_colors([lab for lab, m in parsed.items() if not (m and m.group(2) in ONLINE_COLORS)])
    out = {}
    for lab, m in parsed.items():
        if m and m.group(2) in ONLINE_COLORS:
            out[lab] = dict(color=ONLINE_COLORS[m.group(2)], ls=SETUP_LINESTYLES.get(m.group(1), ":"))
        else:
            out[lab] = dict(color=colors[lab], ls="-")
    return out


def _color_map(labels) -> dict:
    """One colour per label. A label that is a controller (key or display name, alone
    or first in "name / variant") gets that controller's colour in every figure; labels
    that each name a different online mode ("online=aci", "ducct [calibration/online=aci]")
    get the online modes' colours; the others take the palette's remaining colours in order."""
    labels = list(dict.fromkeys(labels))
    modes = [re.search(r"online=(\w+)", str(lab)) for lab in labels]
    modes = [m.group(1) if m else None for m in modes]
    if len(labels) > 1 and all(m in ONLINE_COLORS for m in modes) and len(set(modes)) == len(labels):
        return {lab: ONLINE_COLORS[m] for lab, m in zip(labels, modes)}  # curves that differ only in the online mode
    palette = _colors(10)
    names = {**{k: k for k in CONTROLLER_COLOR_INDEX}, **{v: k for k, v in CONTROLLER_NAMES.items()}}
    out, free = {}, [i for i in range(10) if i not in CONTROLLER_COLOR_INDEX.values()]
    counts: dict = {}
    for lab in labels:
        ctrl = names.get(str(lab).split(" / ")[0].strip())
        mode = re.fullmatch(r"online=(\w+)", str(lab).strip())
        if ctrl is not None and counts.get(ctrl, 0) == 0:  # the first curve of a controller
            out[lab] = palette[CONTROLLER_COLOR_INDEX[ctrl]]
            counts[ctrl] = 1
        elif mode is not None and mode.group(1) in ONLINE_COLORS:  # an online mode alone: its colour everywhere
            out[lab] = ONLINE_COLORS[mode.group(1)]
        else:
            out[lab] = palette[free.pop(0) if free else len(out) % 10]
    return out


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


def _wrap_title(fig: Figure, text: str, fontsize: float = 9) -> None:
    """A suptitle wrapped to the figure's width (about 0.55 em per character), so a
    single narrow panel's title is never clipped on either side."""
    import textwrap

    width = max(int(fig.get_figwidth() * 72 / (0.55 * fontsize)) - 4, 30)
    fig.suptitle("\n".join(textwrap.wrap(text, width)), fontsize=fontsize)


def _log_ticks_with_zero(axis, floor: float, zero_at: float, hi_exp: int = 0, max_ticks: int = 5) -> None:
    """Decade ticks from above ``floor`` to 10^hi_exp plus a tick "0" at ``zero_at``
    (where the values that are exactly 0 are drawn), no minor ticks."""
    from matplotlib.ticker import FixedLocator, NullLocator

    lo_exp = int(np.ceil(np.log10(zero_at * 3.0)))
    step = max(1, int(np.ceil((hi_exp - lo_exp + 1) / max_ticks)))
    exps = list(range(hi_exp, lo_exp - 1, -step))[::-1]
    axis.set_major_locator(FixedLocator([zero_at] + [10.0 ** e for e in exps]))
    axis.set_ticklabels(["0"] + [f"$10^{{{e}}}$" for e in exps])
    axis.set_minor_locator(NullLocator())


def reliability_figure(panels: dict, path: Path, title: str) -> Path | None:
    """``panels``: facet label -> {curve label -> :func:`calibration.reliability_table`}
    (a flat {curve -> table} is one unnamed facet). Per facet, top: observed frequency
    of C_t against mean P̂ per non-empty bin (log–log), Wilson 95 % bars, the diagonal;
    bins without a collision are open markers on the row labelled "0" under the dotted
    line; bottom: steps per bin as bars over the bin's extent (side by side per curve;
    the bin [0, p_min) starts at the axis' "0"). At most ``MAX_FACETS`` facets are
    drawn (the title says so)."""
    fig = reliability_fig(panels, title)
    return None if fig is None else _save(fig, path)


def reliability_fig(panels: dict, title: str) -> Figure | None:
    """The figure of :func:`reliability_figure` (None without a non-empty bin)."""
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
    pos_obs = pd.concat([t.loc[t["n_pos"] > 0, "obs_lo"] for f in names for t in panels[f].values()])
    pos_obs = pos_obs[pos_obs > 0]
    low = min([1e-6] + ([float(pm.min())] if len(pm) else []) + ([float(pos_obs.min())] if len(pos_obs) else []))
    floor = max(low / 10, 1e-12)
    zero_at = floor * 1.8  # where "no collision in this bin" / "P̂ = 0" is drawn
    sep = floor * 5.0  # dotted line between the zero row and the log scale
    nrows, ncols = _facet_layout(len(names))
    fig = Figure(figsize=(max(5.2 * ncols, 6.0), 5.4 * nrows + 0.3 * len(colors) / 3 + 0.9), layout="constrained")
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
        ax.plot([sep, 1], [sep, 1], color="black", lw=1, ls="--")
        ax.axhline(sep, color="grey", lw=0.8, ls=":")
        ax.axvline(sep, color="grey", lw=0.8, ls=":")
        axc.axvline(sep, color="grey", lw=0.8, ls=":")
        curves = list(panels[facet].items())
        n_max = 1
        for j, (label, t) in enumerate(curves):
            c = colors[label]
            t = t[t["n"] > 0]
            x = t["p_mean"].to_numpy(float)
            x = np.where(x > 0, np.maximum(x, sep), zero_at)
            y = t["obs_freq"].to_numpy(float)
            ylo, yhi = t["obs_lo"].to_numpy(float), t["obs_hi"].to_numpy(float)
            hit = y > 0
            yerr = np.vstack([np.clip(y - ylo, 0, None), np.clip(yhi - y, 0, None)])
            h = ax.errorbar(x[hit], y[hit], yerr=yerr[:, hit], color=c, marker="o", ms=4, lw=1.2, capsize=2)
            handles.setdefault(label, h)
            ax.scatter(x[~hit], np.full(int((~hit).sum()), zero_at), facecolors="none", edgecolors=c, s=28)
            # count bars: the bin's log extent split among the curves
            lo = np.log10(np.maximum(t["lo"].to_numpy(float), floor * 1.2))
            hi = np.log10(np.minimum(np.maximum(t["hi"].to_numpy(float), floor * 1.5), 1.0))
            w = (hi - lo) / len(curves)
            left = 10.0 ** (lo + j * w)
            right = 10.0 ** (lo + (j + 1) * w)
            n = t["n"].to_numpy(float)
            n_max = max(n_max, float(n.max()))
            axc.bar(left, n, width=right - left, align="edge", color=c, alpha=0.8, edgecolor="white", lw=0.3)
        _log_ticks_with_zero(ax.yaxis, floor, zero_at)
        _log_ticks_with_zero(ax.xaxis, floor, zero_at)
        axc.yaxis.set_major_locator(LogLocator(numticks=4))
        ax.set_ylim(floor, 1.5)
        ax.set_xlim(floor, 1.5)
        axc.set_ylim(0.7, n_max * 2.0)
        ax.set_ylabel("observed frequency of C_t")
        ax.set_title(facet or "all runs", fontsize=9)
        ax.tick_params(labelbottom=False)
        axc.set_xlabel("mean predicted risk P̂_t in bin")
        axc.set_ylabel("steps per bin")
    _wrap_title(fig, title + " — dashed: perfect calibration; open circles on the row \"0\": bins without a "
                     "collision; bars: steps per bin")
    _legend_below(fig, list(handles.values()), list(handles))
    return fig


def apr_vs_cr_figure(runs: pd.DataFrame, curve: str, path: Path, facet_cols=("scenario", "pred_setup")) -> Path | None:
    """APR [%] against CR [%] per run (dots) and per ``curve`` group mean (diamonds), one
    panel per facet, on symmetric-log axes (linear below the smallest non-zero value,
    logarithmic above, so APR near 1e-3 % and CR of several % are both readable and 0
    stays visible); the diagonal is calibration-in-the-large (mean P̂ = collision
    frequency: C_t and CR share the 0.8 m threshold)."""
    apr = "apr_pct" if "apr_pct" in runs else "apr"
    ok = runs[runs["status"].isin(COMPLETE)]
    if ok.empty or apr not in ok or "cr_pct" not in ok:
        return None
    ok = ok[np.isfinite(pd.to_numeric(ok[apr], errors="coerce").to_numpy(float))].copy()
    if ok.empty:
        return None
    fcols = [c for c in facet_cols if c in ok and ok[c].notna().any()]
    ok["_facet"] = ok[fcols].astype(str).agg(" / ".join, axis=1) if fcols else ""
    facets = sorted(ok["_facet"].unique())[:MAX_FACETS]
    colors = _color_map(sorted(ok[curve].astype(str).unique()))
    vals = np.concatenate([ok[apr].to_numpy(float), pd.to_numeric(ok["cr_pct"], errors="coerce").to_numpy(float)])
    pos = vals[np.isfinite(vals) & (vals > 0)]
    lin = float(10.0 ** np.floor(np.log10(pos.min()))) if len(pos) else 1e-3
    nrows, ncols = _facet_layout(len(facets))
    fig, axes = _new(max(4.8 * ncols, 5.5), 4.4 * nrows + 0.8, nrows, ncols)
    handles = {}
    for ax, facet in zip(axes.ravel(), facets):
        sub = ok[ok["_facet"] == facet]
        hi = 0.0
        for lab, c in colors.items():
            g = sub[sub[curve].astype(str) == lab]
            if g.empty:
                continue
            x, y = g[apr].astype(float), g["cr_pct"].astype(float)
            ax.scatter(x, y, color=c, s=12, alpha=0.5)
            handles[lab] = ax.scatter([x.mean()], [y.mean()], color=c, s=70, marker="D", edgecolors="black")
            hi = max(hi, float(x.max()), float(y.max()))
        hi = hi * 2 if hi > 0 else 1.0
        ax.set_xscale("symlog", linthresh=lin)
        ax.set_yscale("symlog", linthresh=lin)
        ax.plot([0, hi], [0, hi], color="black", ls="--", lw=1)
        ax.set_xlim(0, hi)
        ax.set_ylim(0, hi)
        ax.set_xlabel(f"APR [%] (mean executed-step risk; linear below {lin:g})", fontsize=8)
        ax.set_ylabel("CR [%] (steps closer than 0.8 m)", fontsize=8)
        ax.set_title(facet or "all runs", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(facets):]:
        ax.set_visible(False)
    _wrap_title(fig, "Predicted against realised collision rate (dots: runs; diamonds: means; dashed: APR = CR); "
                     "symmetric-log axes")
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


def online_profile_figure(frame: pd.DataFrame | None, x: str, path: Path, facet_keys: list[str],
                          curve: str = "online_setup") -> Path | None:
    """One panel per facet (the row keys of the online table but the mode), one colour per
    online mode: the truth coverage against ``x`` (``h`` or ``t_start_s``), solid, and for
    ``x == "h"`` the calibrator's own coverage of its re-detections, dashed; the target
    1 − α as a grey line. Frames: :func:`sim.harness.report.online.online_section`."""
    if frame is None or frame.empty or x not in frame or "truth_coverage" not in frame:
        return None
    frame = frame.copy()
    fk = [k for k in facet_keys if k in frame and k != curve]
    names = {"pred_setup": "C_pred ", "loc_setup": "C_loc "}  # say which setup is which
    frame["_facet"] = (frame[fk].astype(str).apply(lambda r: " · ".join(names.get(k, "") + r[k] for k in fk), axis=1)
                       if fk else "")
    facets = list(dict.fromkeys(frame["_facet"]))[: 2 * MAX_FACETS]
    modes = sorted(frame[curve].astype(str).unique())
    colors = dict(zip(modes, _color_map([f"online={m}" for m in modes]).values()))  # as in every online figure
    nrows, ncols = _facet_layout(len(facets), max_cols=5)
    fig, axes = _new(3.3 * ncols + 0.4, 2.7 * nrows + 0.9, nrows, ncols, sharey=True)
    handles = {}
    for ax, facet in zip(axes.ravel(), facets):
        sub = frame[frame["_facet"] == facet]
        for lab, g in sub.groupby(sub[curve].astype(str), sort=True):
            g = g.sort_values(x)
            (handles[f"{lab}: truth"],) = ax.plot(g[x], g["truth_coverage"], color=colors[lab], lw=1.4)
            if x == "h" and "online_coverage" in g and g["online_coverage"].notna().any():
                (handles[f"{lab}: calibrator"],) = ax.plot(g[x], g["online_coverage"], color=colors[lab], lw=1.0,
                                                            ls="--")
        if "target" in sub and sub["target"].notna().any():
            ax.axhline(float(sub["target"].mean()), color="grey", lw=0.8, ls=":")
        ax.set_title(facet or "all runs", fontsize=8)
        ax.set_xlabel("horizon step h" if x == "h" else "time the sample was scored [s] (bin start)", fontsize=8)
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("coverage [1]", fontsize=8)
    for ax in axes.ravel()[len(facets):]:
        ax.set_visible(False)
    what = "per horizon step" if x == "h" else "over the episode"
    _wrap_title(fig, f"Prediction coverage {what}: share of pedestrian positions inside the tube's "
                     "1 − α ellipse (truth, solid)" + (", the calibrator's count of its re-detections (dashed)"
                                                       if x == "h" else "") + "; dotted: target 1 − α")
    _legend_below(fig, list(handles.values()), list(handles))
    return _save(fig, path)
