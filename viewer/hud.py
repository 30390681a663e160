"""The risk plot and the metrics text, drawn without a browser.

The risk plot (P̂_t over time with C_t events) is rendered by matplotlib to an RGBA
array, which the viewer lays into the scene below the corridor (so the HTML export,
which records the scene but not the GUI panel, keeps it) with a moving time cursor.
The GUI panel shows the same series as a uPlot chart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

METRIC_KEYS = (
    ("outcome", "outcome", "{}"), ("td_s", "TD [s]", "{:.2f}"), ("av_mps", "AV [m/s]", "{:.3f}"),
    ("cr_pct", "CR [%]", "{:.2f}"), ("sf", "SF", "{:.2f}"), ("apr", "APR", "{:.4f}"),
    ("brier", "Brier", "{:.4f}"), ("log_loss", "log loss", "{:.4f}"),
    ("nees_loc_mean", "NEES loc", "{:.2f}"), ("nees_pred_mean", "NEES pred", "{:.2f}"),
    ("cycle_ms_median", "cycle [ms]", "{:.1f}"), ("n_all_rejected", "all-rejected", "{}"),
)


def _fmt(fmt: str, val) -> str:
    if val is None:
        return "–"
    if isinstance(val, float) and not math.isfinite(val):
        return "–"
    try:
        return fmt.format(val)
    except (ValueError, TypeError):
        return str(val)


def metrics_rows(episode: dict) -> list[tuple[str, str]]:
    return [(label, _fmt(fmt, episode[key])) for key, label, fmt in METRIC_KEYS if key in episode]


def metrics_markdown(episode: dict) -> str:
    rows = metrics_rows(episode)
    if not rows:
        return "_no metrics_"
    return "| metric | value |\n|---|---:|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)


def metrics_line(episode: dict, title: str = "") -> str:
    parts = [f"{a} {b}" for a, b in metrics_rows(episode)]
    return (title + " | " if title else "") + "  ".join(parts)


@dataclass
class RiskPlot:
    """The plot image and how to place a time cursor on it.

    rgba (H, W, 4) uint8, rows bottom-up (row 0 = the bottom of the plot, as viser lays
    row 0 at the image's local -y edge); t0, t1: the time axis limits; ax_x0, ax_x1, ax_y0, ax_y1:
    the axes box in image fractions (x from the left, y from the bottom).
    """

    rgba: np.ndarray
    t0: float
    t1: float
    ax_x0: float
    ax_x1: float
    ax_y0: float
    ax_y1: float

    def cursor_fraction(self, t: float) -> float:
        """Image x fraction of time t."""
        f = (t - self.t0) / max(self.t1 - self.t0, 1e-9)
        return self.ax_x0 + float(np.clip(f, 0.0, 1.0)) * (self.ax_x1 - self.ax_x0)


P_FLOOR = 1e-6  # the log axis's floor: smaller values (and exact zeros) are drawn on it


def risk_plot(t: np.ndarray, p_hat: np.ndarray, c_t: np.ndarray, t_end: float | None = None,
              width_px: int = 1600, height_px: int = 240, title: str = "",
              horizons: dict[int, np.ndarray] | None = None, eps: float = 0.05) -> RiskPlot:
    """P̂_t on a log axis (values below P_FLOOR drawn on the floor), the per-horizon
    executed risks ``horizons`` {h: (S,)} (the p_hat_h{h} columns) as thin lines, C_t = 1
    steps as red marks along the top and the chance-constraint level ``eps`` dashed."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    t = np.asarray(t, dtype=float)
    p = np.asarray(p_hat, dtype=float)
    c = np.asarray(c_t, dtype=bool)
    t0 = float(t[0]) if len(t) else 0.0
    t1 = float(t_end if t_end is not None else (t[-1] if len(t) else 1.0))
    if t1 <= t0:
        t1 = t0 + 1.0
    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_alpha(0.9)
    fig.patch.set_facecolor("white")
    ax = fig.add_axes((0.05, 0.2, 0.93, 0.62))
    finite = np.isfinite(p)
    series = [p] + [np.asarray(v, dtype=float) for v in (horizons or {}).values()]
    peak = max((float(np.nanmax(v)) for v in series if np.isfinite(v).any()), default=eps)
    top = max(2.0 * eps, 2.0 * peak)
    hs = sorted(horizons or {})
    cmap = matplotlib.colormaps["plasma"]
    for k, h in enumerate(hs):  # near horizon steps dark, far ones light
        v = np.asarray(horizons[h], dtype=float)
        ok = np.isfinite(v)
        if ok.any():
            ax.plot(t[ok], np.clip(v[ok], P_FLOOR, None), color=cmap(0.1 + 0.75 * k / max(len(hs) - 1, 1)), lw=0.9,
                    alpha=0.8, label=f"h = {h}")
    if finite.any():
        ax.plot(t[finite], np.clip(p[finite], P_FLOOR, None), color="#1f5eea", lw=1.8, label="P̂_t (executed step)")
    else:
        ax.text(0.5, 0.5, "no risk estimate (controller without risk)", transform=ax.transAxes,
                ha="center", va="center", color="0.4", fontsize=14)
    if c.any():
        ax.vlines(t[c], P_FLOOR, top, color="#e02020", alpha=0.25, lw=1.0)
        ax.plot(t[c], np.full(int(c.sum()), top * 0.8), "|", color="#e02020", ms=10, mew=2,
                label=f"C_t = 1 ({int(c.sum())} steps)")
    ax.axhline(eps, color="0.5", lw=0.8, ls="--", label=f"ε = {eps:g}")
    ax.set_yscale("log")
    ax.set_xlim(t0, t1)
    ax.set_ylim(P_FLOOR, top)
    ax.set_xlabel("t [s]", fontsize=11)
    ax.set_ylabel(f"P̂ (log; < {P_FLOOR:g} on the floor)", fontsize=9)
    ax.tick_params(labelsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=9, ncol=10, framealpha=0.8)
    if title:
        ax.set_title(title, fontsize=12, loc="left")
    fig.canvas.draw()
    rgba = np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[::-1])
    pos = ax.get_position()
    return RiskPlot(rgba, t0, t1, pos.x0, pos.x1, pos.y0, pos.y1)


def colour_bars(width_px: int = 1200, height_px: int = 110) -> np.ndarray:
    """The heat maps' colour scales as one RGBA image (rows bottom-up, as viser lays them):
    P_joint of the pedestrians and the robot footprint's P_occ, each in the on-screen
    colours (alpha composited over the floor, as the cells are drawn); cells under 0.01
    are not drawn."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from viewer import geometry as g
    from viewer.scene import Image

    v = np.linspace(0.0, 1.0, 256)[None, :]
    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_facecolor("white")
    fig.patch.set_alpha(0.9)
    for k, (stops, label) in enumerate(((g.HEAT_STOPS, "P_joint (pedestrians, clipped density)"),
                                        (g.ROBOT_STOPS, "P_occ (robot footprint)"))):
        ax = fig.add_axes((0.03 + 0.5 * k, 0.42, 0.44, 0.25))
        _, cols, _ = Image(g.field_rgba(np.maximum(v, 0.0105), stops, 0.85 if k == 0 else 0.55), 0, 1, 0, 1, 0).cells()
        ax.imshow(cols.reshape(1, -1, 3), aspect="auto", extent=(0, 1, 0, 1))
        ax.set_yticks([])
        ax.set_xticks([0.01, 0.25, 0.5, 0.75, 1.0])
        ax.tick_params(labelsize=9)
        ax.set_title(label, fontsize=10, loc="left")
    fig.canvas.draw()
    return np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[::-1])
