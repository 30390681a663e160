"""What the side panel shows besides the controls: the risk chart, the colour bars, the
legend, the status and the metrics, made without a browser.

The risk chart (P̂_t over time on a log axis, the per-horizon executed risks, C_t events,
ε) is rendered by matplotlib at twice the panel's CSS width (:data:`CHART_CSS_PX`, sharp
on high-DPI screens) and shown as a GUI image; the time cursor is drawn into a copy of
that image (:meth:`RiskPlot.with_cursor`), so moving it costs no re-rendering. Colour
bars and the legend are HTML (CSS gradients and text), so the browser draws their labels
at its own resolution: readable at any zoom of the scene, which never scales them.

The same pieces make the side panel of the HTML export (:func:`export_panel_html`),
where viser's recording carries no GUI.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from dataclasses import dataclass

import numpy as np

METRIC_KEYS = (
    ("outcome", "outcome", "{}"), ("td_s", "TD [s]", "{:.2f}"), ("av_mps", "AV [m/s]", "{:.3f}"),
    ("cr_pct", "CR [%]", "{:.2f}"), ("sf", "SF", "{:.2f}"), ("apr", "APR [%]", "{:.3g}"),
    ("brier", "Brier", "{:.3g}"), ("log_loss", "log loss", "{:.3g}"),
    ("nees_loc_mean", "NEES loc", "{:.2f}"), ("nees_pred_mean", "NEES pred", "{:.2f}"),
    ("cycle_ms_median", "cycle [ms]", "{:.1f}"), ("n_all_rejected", "all-rejected cycles", "{}"),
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


def metrics_html(episode: dict) -> str:
    rows = metrics_rows(episode)
    if not rows:
        return "<i>no metrics</i>"
    body = "".join(f"<tr><td>{html.escape(a)}</td><td style='text-align:right'>{html.escape(b)}</td></tr>"
                   for a, b in rows)
    return f"<table class='ducct-metrics'>{body}</table>"


# ============================================================================ risk chart

CHART_CSS_PX = (280, 220)  # about the width of an image in viser's side panel [CSS px]; rendered at CHART_SCALE x
CHART_SCALE = 2
CHART_FONT_PT = 11.0  # tick labels; 1 pt is 1 CSS px at panel width (dpi = 72 x CHART_SCALE)


@dataclass
class RiskPlot:
    """The chart image and how to place a time cursor on it.

    rgba (H, W, 4) uint8, row 0 at the top (as a GUI image shows it); t0, t1: the time
    axis limits; ax_x0, ax_x1, ax_y0, ax_y1: the axes box in image fractions (x from the
    left, y from the bottom); font_px: the tick labels' height in image pixels.
    """

    rgba: np.ndarray
    t0: float
    t1: float
    ax_x0: float
    ax_x1: float
    ax_y0: float
    ax_y1: float
    font_px: float = 0.0

    def cursor_fraction(self, t: float) -> float:
        """Image x fraction of time t."""
        f = (t - self.t0) / max(self.t1 - self.t0, 1e-9)
        return self.ax_x0 + float(np.clip(f, 0.0, 1.0)) * (self.ax_x1 - self.ax_x0)

    def cursor_column(self, t: float) -> int:
        return int(round(self.cursor_fraction(t) * (self.rgba.shape[1] - 1)))

    def with_cursor(self, t: float, rgb=(20, 20, 20), width_px: int = 3) -> np.ndarray:
        """A copy of the chart with a vertical line at time t across the axes box."""
        img = self.rgba.copy()
        H, W = img.shape[:2]
        c = self.cursor_column(t)
        r0, r1 = int(round((1.0 - self.ax_y1) * H)), int(round((1.0 - self.ax_y0) * H))
        lo, hi = max(0, c - width_px // 2), min(W, c - width_px // 2 + width_px)
        img[r0:r1, lo:hi, :3] = rgb
        img[r0:r1, lo:hi, 3] = 255
        return img


P_FLOOR = 1e-6  # the log axis's floor: smaller values (and exact zeros) are drawn on it


def risk_plot(t: np.ndarray, p_hat: np.ndarray, c_t: np.ndarray, t_end: float | None = None,
              css_px: tuple[int, int] = CHART_CSS_PX, scale: int = CHART_SCALE, title: str = "",
              horizons: dict[int, np.ndarray] | None = None, eps: float = 0.05) -> RiskPlot:
    """P̂_t on a log axis (values below P_FLOOR drawn on the floor), the per-horizon
    executed risks ``horizons`` {h: (S,)} (the p_hat_h{h} columns) as thin lines, C_t = 1
    steps as red marks along the top and the chance-constraint level ``eps`` dashed;
    the legend below the axes. The image is ``css_px`` x ``scale`` pixels."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = np.asarray(t, dtype=float)
    p = np.asarray(p_hat, dtype=float)
    c = np.asarray(c_t, dtype=bool)
    t0 = float(t[0]) if len(t) else 0.0
    t1 = float(t_end if t_end is not None else (t[-1] if len(t) else 1.0))
    if t1 <= t0:
        t1 = t0 + 1.0
    dpi = 72 * scale  # 1 pt = 1 CSS px at the panel width
    fig = Figure(figsize=(css_px[0] / 72.0, css_px[1] / 72.0), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.patch.set_facecolor("white")
    ax = fig.add_axes((0.19, 0.45, 0.77, 0.47))
    finite = np.isfinite(p)
    series = [p] + [np.asarray(v, dtype=float) for v in (horizons or {}).values()]
    peak = max((float(np.nanmax(v)) for v in series if np.isfinite(v).any()), default=eps)
    top = max(2.0 * eps, 2.0 * peak)
    hs = sorted(horizons or {})
    cmap = matplotlib.colormaps["plasma"]
    for k, h in enumerate(hs):  # near horizon steps dark, far ones light; one legend entry for all
        v = np.asarray(horizons[h], dtype=float)
        ok = np.isfinite(v)
        if ok.any():
            ax.plot(t[ok], np.clip(v[ok], P_FLOOR, None), color=cmap(0.1 + 0.75 * k / max(len(hs) - 1, 1)), lw=0.8,
                    alpha=0.8, label=f"step h = {hs[0]}…{hs[-1]} (dark→light)" if k == 0 else None)
    if finite.any():
        ax.plot(t[finite], np.clip(p[finite], P_FLOOR, None), color="#1f5eea", lw=1.5, label="P̂_t, executed step")
    else:
        ax.text(0.5, 0.5, "no risk estimate\n(controller without risk)", transform=ax.transAxes,
                ha="center", va="center", color="0.35", fontsize=CHART_FONT_PT)
    if c.any():
        ax.vlines(t[c], P_FLOOR, top, color="#e02020", alpha=0.25, lw=0.8)
        ax.plot(t[c], np.full(int(c.sum()), top * 0.8), "|", color="#e02020", ms=7, mew=1.5,
                label=f"C_t = 1: {int(c.sum())} steps")
    ax.axhline(eps, color="0.45", lw=0.8, ls="--", label=f"ε = {eps:g}")
    ax.set_yscale("log")
    ax.set_xlim(t0, t1)
    ax.set_ylim(P_FLOOR, top)
    ax.set_xlabel("t [s]", fontsize=CHART_FONT_PT, labelpad=1)
    ax.set_ylabel("P̂ (log)", fontsize=CHART_FONT_PT, labelpad=1)
    ax.tick_params(labelsize=CHART_FONT_PT, pad=2)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(-0.22, -0.24), fontsize=CHART_FONT_PT - 1, ncol=1,
              frameon=False, handlelength=1.6, labelspacing=0.2, borderaxespad=0.0)
    fig.text(0.01, 0.99, f"values < {P_FLOOR:g} on the floor" + (f" · {title}" if title else ""),
             fontsize=CHART_FONT_PT - 1, va="top", color="0.3")
    fig.canvas.draw()
    rgba = np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba()))
    pos = ax.get_position()
    return RiskPlot(rgba, t0, t1, pos.x0, pos.x1, pos.y0, pos.y1, font_px=CHART_FONT_PT * scale)


def png_bytes(rgba: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgba).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


# ============================================================================ colour bars, legend

@dataclass(frozen=True)
class ColourBar:
    """One colour ramp as the scene draws it: ``colours`` (N, 3) uint8 from left to right,
    ``ticks`` [(fraction along the bar, label)], ``swatches`` [(rgb, label)]: colours outside
    the ramp (rejected, no value), and ``key``: what it is the scale of."""

    key: str
    title: str
    colours: tuple
    ticks: tuple
    swatches: tuple = ()


def _swatch(rgb, label: str, shape: str = "box") -> str:
    col = "rgb({},{},{})".format(*map(int, rgb))
    style = {"box": f"width:14px;height:10px;background:{col}",
             "line": f"width:16px;height:0;border-top:3px solid {col}",
             "ring": f"width:9px;height:9px;border:2px solid {col};border-radius:50%",
             "dash": f"width:16px;height:0;border-top:2px dashed {col}"}[shape]
    return (f"<span style='display:inline-flex;align-items:center;gap:4px;margin-right:8px;white-space:nowrap'>"
            f"<span style='display:inline-block;{style}'></span>{html.escape(label)}</span>")


def colour_bar_html(bar: ColourBar) -> str:
    """A gradient bar with its tick labels under it, as HTML (text drawn by the browser)."""
    cols = np.asarray(bar.colours, dtype=int)
    stops = ", ".join(f"rgb({r},{g},{b}) {100.0 * k / max(len(cols) - 1, 1):.1f}%" for k, (r, g, b) in enumerate(cols))
    ticks = "".join(
        f"<span style='position:absolute;left:{100.0 * f:.2f}%;top:0;transform:translateX(-{100.0 * f:.0f}%);"
        f"white-space:nowrap'>{html.escape(lab)}</span>" for f, lab in bar.ticks)
    marks = "".join(f"<span style='position:absolute;left:{100.0 * f:.2f}%;top:0;width:1px;height:4px;"
                    f"background:#333'></span>" for f, _ in bar.ticks)
    sw = "".join(_swatch(rgb, lab) for rgb, lab in bar.swatches)
    return (f"<div class='ducct-bar' data-key='{bar.key}' style='font-size:12px;line-height:1.25;margin:2px 0 8px 0'>"
            f"<div style='font-weight:600'>{html.escape(bar.title)}</div>"
            f"<div style='height:12px;border:1px solid #999;background:linear-gradient(to right, {stops})'></div>"
            f"<div style='position:relative;height:4px;margin:0 1px'>{marks}</div>"
            f"<div style='position:relative;height:15px;margin:0 1px'>{ticks}</div>"
            + (f"<div style='margin-top:2px'>{sw}</div>" if sw else "") + "</div>")


def legend_html(entries) -> str:
    """The scene's glyphs: ``entries`` [(rgb, label, shape)] with shape box / line / ring / dash."""
    items = "".join(f"<div>{_swatch(rgb, label, shape)}</div>" for rgb, label, shape in entries)
    return f"<div class='ducct-legend' style='font-size:12px;line-height:1.45'>{items}</div>"


# ============================================================================ the export's panel

PANEL_CSS = """
#ducct-panel { position: fixed; top: 8px; right: 8px; width: %(w)dpx; max-height: calc(100%% - 70px);
  overflow-y: auto; z-index: 3; background: rgba(255,255,255,0.96); border: 1px solid #ccc;
  border-radius: 4px; padding: 8px 10px; font: 12px/1.35 system-ui, sans-serif; color: #222; }
#ducct-panel h4 { margin: 8px 0 3px 0; font-size: 13px; }
#ducct-panel .ducct-chart { position: relative; width: %(chart)dpx; }
#ducct-panel .ducct-chart img { width: %(chart)dpx; display: block; }
#ducct-panel .ducct-cursor { position: absolute; width: 1.5px; background: #141414; }
#ducct-panel table.ducct-metrics td { padding: 0 6px 0 0; }
#ducct-status { font-family: ui-monospace, monospace; font-size: 12px; white-space: pre-line; }
"""

PANEL_JS = """
(() => {
  const D = window.__DUCCT_PANEL__;
  const status = document.getElementById('ducct-status');
  const cursor = document.querySelector('#ducct-panel .ducct-cursor');
  let last = -1;
  function playbackTime() {
    // viser's player: the timeline slider (aria-valuenow, full precision), else its time box
    const s = document.querySelector('[role="slider"][aria-valuenow]');
    if (s) return parseFloat(s.getAttribute('aria-valuenow'));
    const box = document.querySelector('input.mantine-NumberInput-input');
    return box ? parseFloat(box.value) : 0.0;
  }
  function unit() {  // the player's time box counts seconds of playback: say so
    const box = document.querySelector('input.mantine-NumberInput-input');
    if (!box || document.getElementById('ducct-time-unit')) return;
    const wrap = box.closest('.mantine-NumberInput-root') || box.parentElement;
    const u = document.createElement('span');
    u.id = 'ducct-time-unit'; u.textContent = 's';
    u.title = 'playback time [s] since the export start (t = ' + D.t_start.toFixed(2) + ' s of the run), at ' + D.speed + 'x';
    u.style.cssText = 'font: 12px ui-monospace, monospace; margin-left: -2px; color: #444;';
    wrap.insertAdjacentElement('afterend', u);
  }
  function tick() {
    unit();
    const pt = playbackTime();
    let k = 0;
    while (k + 1 < D.times.length && D.times[k + 1] <= pt + 1e-6) k++;
    if (k !== last) {
      last = k;
      status.textContent = D.status[k];
      cursor.style.left = (100 * D.cursor[k]).toFixed(2) + '%';
    }
  }
  cursor.style.top = (100 * (1 - D.ax_y1)).toFixed(2) + '%';
  cursor.style.height = (100 * (D.ax_y1 - D.ax_y0)).toFixed(2) + '%';
  tick();
  setInterval(tick, 100);
})();
"""


def export_panel_html(plot: RiskPlot, times: list[float], statuses: list[str], run_t: list[float],
                      bars: list[str], legend: str, metrics: str, title: str, t_start: float, speed: float) -> str:
    """The export's side panel: a fixed HTML block with the chart (PNG, cursor moved by a
    script that reads the player's timeline), the status of the frame shown, the colour
    bars, the legend and the metrics. ``times`` [s of playback] of each frame, its status
    text and run time ``run_t`` [s]."""
    data = {"times": [round(float(x), 4) for x in times], "status": statuses,
            "cursor": [round(plot.cursor_fraction(float(x)), 5) for x in run_t],
            "ax_y0": plot.ax_y0, "ax_y1": plot.ax_y1, "t_start": float(t_start), "speed": float(speed)}
    b64 = base64.b64encode(png_bytes(plot.rgba)).decode("ascii")
    css = PANEL_CSS % {"w": CHART_CSS_PX[0] + 20, "chart": CHART_CSS_PX[0]}
    return ("<style>" + css + "</style>"
            "<div id='ducct-panel'>"
            f"<div style='font-weight:600;font-size:13px'>{html.escape(title)}</div>"
            "<div id='ducct-status'></div>"
            "<h4>Risk</h4><div class='ducct-chart'>"
            f"<img alt='risk chart' src='data:image/png;base64,{b64}'/><div class='ducct-cursor'></div></div>"
            "<h4>Colour scales</h4>" + "".join(bars) +
            "<h4>Legend</h4>" + legend +
            "<h4>Metrics</h4>" + metrics + "</div>"
            "<script>window.__DUCCT_PANEL__ = " + json.dumps(data).replace("</", "<\\/") + ";</script>"
            "<script>" + PANEL_JS + "</script>")
