"""The reliability figure as a reader sees it: the title inside the figure, bins without
a collision on a row labelled 0, steps per bin as bars (one per non-empty bin and curve)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from sim.harness.report.calibration import make_edges, reliability_table
from sim.harness.report.figures import _wrap_title, reliability_fig


def _inside(fig, text) -> bool:
    r = fig.canvas.get_renderer()
    bb = text.get_window_extent(r)
    return bb.x0 >= 0 and bb.x1 <= fig.bbox.width


def test_long_title_wrapped_inside_a_narrow_figure():
    fig = Figure(figsize=(5.2, 4))
    FigureCanvasAgg(fig)
    _wrap_title(fig, "Reliability of P̂_t per controller / risk.model; bins log-spaced: [0, 1e-06) plus 12 "
                     "log-spaced bins from 1e-06 to 1 (2 per decade) — dashed: perfect calibration")
    fig.canvas.draw()
    assert _inside(fig, fig._suptitle) and fig._suptitle.get_text().count("\n") >= 1


def test_single_panel_reliability_figure():
    rng = np.random.default_rng(0)
    p = np.r_[np.zeros(50), rng.uniform(1e-4, 0.5, 400)]
    y = rng.random(len(p)) < p
    tabs = {"A": reliability_table(p, y, make_edges(p, "log", 12)),
            "B": reliability_table(p[::2], y[::2], make_edges(p, "log", 12))}
    fig = reliability_fig({"": tabs}, "Reliability of P̂_t per controller; bins log-spaced: [0, 1e-06) plus 12 "
                                      "log-spaced bins from 1e-06 to 1 (2 per decade)")
    fig.canvas.draw()
    assert _inside(fig, fig._suptitle)
    ax, axc = fig.axes[0], fig.axes[1]
    assert ax.get_yticklabels()[0].get_text() == "0"  # the row of bins without a collision
    n_bins = sum(int((t["n"] > 0).sum()) for t in tabs.values())
    bars = [a for a in axc.patches if isinstance(a, Rectangle)]
    assert len(bars) == n_bins and not axc.lines[1:]  # bars, no step line


def test_a_controller_has_one_colour_in_every_figure():
    """Boxplots use controller keys, reliability curves display names: same colour."""
    from sim.harness.report.figures import _color_map

    box = _color_map(["vanilla", "dra", "ducct"])
    rel = _color_map(["DRA-MPPI", "DUCCT-MPPI"])
    assert rel["DRA-MPPI"] == box["dra"] and rel["DUCCT-MPPI"] == box["ducct"]
    assert len(set(box.values())) == 3
    other = _color_map(["DUCCT-MPPI / K=800", "DUCCT-MPPI / K=1600", "x"])  # variants: distinct colours
    assert len(set(other.values())) == 3 and other["DUCCT-MPPI / K=800"] == box["ducct"]


def test_nees_curves_of_an_online_report_read_as_mode_colour_times_setup_style():
    """nees_verification.png of an online report: "setup, online=mode" curves take the
    mode's colour and the setup's line style (9 curves = 3 colours x 3 styles); plain setup
    labels keep their setup colours, solid; the chi^2 references are grey, not online=none's black."""
    from sim.harness.report.figures import ONLINE_COLORS, REFERENCE_GREY, SETUP_LINESTYLES, _nees_styles, _setup_colors

    labels = [f"{s}, online={m}" for s in ("standard", "under", "over") for m in ("none", "aci", "aci_cdt")]
    st = _nees_styles(["over", "standard", *labels])
    assert st["under, online=aci"] == {"color": ONLINE_COLORS["aci"], "ls": SETUP_LINESTYLES["under"]}
    assert st["over, online=none"] == {"color": "black", "ls": "-."}
    assert len({(v["color"], v["ls"]) for k, v in st.items() if "online" in k}) == 9
    assert st["over"] == {"color": _setup_colors(["over"])["over"], "ls": "-"}
    assert REFERENCE_GREY not in ONLINE_COLORS.values()


def test_an_online_mode_has_one_colour_in_every_figure():
    """The reliability curves ("online=aci") and the coverage profiles ("aci") of a mode share
    its colour: none black, aci blue, aci_cdt red."""
    from sim.harness.report.figures import ONLINE_COLORS, _color_map

    rel = _color_map(["online=aci", "online=aci_cdt", "online=none"])
    assert rel == {"online=aci": ONLINE_COLORS["aci"], "online=aci_cdt": ONLINE_COLORS["aci_cdt"],
                   "online=none": ONLINE_COLORS["none"]}
    assert len(set(ONLINE_COLORS.values())) == 3
    from sim.harness.report.figures import _luminance
    assert _luminance("black") == 0.0 and _luminance("white") == 1.0 and _luminance("tab:blue") > 0.4
    box = _color_map(["ducct [calibration/online=aci]", "ducct [calibration/online=none]"])  # the boxplots' hues
    assert list(box.values()) == [ONLINE_COLORS["aci"], ONLINE_COLORS["none"]]
    mixed = _color_map(["ducct [calibration/online=aci]", "ducct [calibration/online=aci, K=800]"])  # not the mode alone
    assert len(set(mixed.values())) == 2


def test_a_one_run_box_shows_its_median_in_its_colour(tmp_path):
    """A cell with one successful run is a box of zero height: only its median line shows,
    so it is drawn in the hue's colour (a white median on a dark hue vanished on the page)."""
    import pandas as pd
    from matplotlib.colors import to_rgb
    from PIL import Image

    from sim.harness.report.figures import BOX_METRICS, _color_map, baseline_boxplots

    hues = ["ducct", "vanilla"]
    runs = pd.DataFrame([{"status": "success", "scenario": "smoke", "controller": h,
                          **{col: 10.0 + i for col, _ in BOX_METRICS}} for i, h in enumerate(hues)])
    path = baseline_boxplots(runs, tmp_path / "box.png")
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    for h, col in _color_map(hues).items():
        want = np.round(np.asarray(to_rgb(col)) * 255).astype(int)
        share = float((np.abs(img - want).max(axis=-1) <= 8).mean())
        assert share > 2e-4, (h, share)  # four panels of a thick line in that colour (the legend's patch is 75 % alpha)


def test_reliability_has_a_panel_per_scenario_c9p9_first_and_a_curve_per_setup(tmp_path):
    """Ablation-like runs (DUCCT, c3p3 and c9p9, two C_pred setups): one panel per scenario,
    c9p9 first (the paper's calibration scene), curves per setup in the table's order (over
    before standard), never a single "all" curve pooling the scenarios."""
    import pandas as pd  # noqa: F401
    from report_fakes import episode, fake_steps, make_run

    from sim.harness.report import compare as cmp
    from sim.harness.report.collect import collect_runs

    rng = np.random.default_rng(3)
    n = 0
    for scen in ("c3p3", "c9p9"):
        for pred in ("standard", "over"):
            make_run(tmp_path / "s", n, "ducct", scen, n, pred=pred, ep=episode(apr=0.2), steps=fake_steps(rng, 80))
            n += 1
    summary = collect_runs([tmp_path / "s"]).summary
    groups = cmp.calibration_groups(summary)
    assert groups == ["scenario", "pred_setup"]
    cal = cmp.pooled_calibration(summary, groups, cmp.StepCache(), facet_cols=("scenario",))
    assert list(cal.panels) == ["c9p9", "c3p3"]
    assert list(cal.panels["c9p9"]) == ["C_pred=over", "C_pred=standard"]


def test_four_panels_are_two_by_two():
    from sim.harness.report.figures import _facet_layout

    assert [_facet_layout(n) for n in (1, 3, 4, 5, 6, 7)] == [(1, 1), (1, 3), (2, 2), (2, 3), (2, 3), (3, 3)]


def test_ablation_boxplot_legend_names_c_pred_before_c_loc_in_the_tables_order(tmp_path, monkeypatch):
    """The ablation's boxes are labelled "DUCCT-MPPI [C_pred=…, C_loc=…]" (C_pred first, as the
    table's columns) and ordered as the table's rows: C_pred, then C_loc."""
    from report_fakes import episode, make_run

    from sim.harness.report import build, figures

    seen = {}
    real = figures.baseline_boxplots

    def spy(runs, path, hue="controller", expected=None, hue_order=None):
        seen.update(hue=hue, order=list(hue_order or []))
        return real(runs, path, hue=hue, expected=expected, hue_order=hue_order)

    monkeypatch.setattr(figures, "baseline_boxplots", spy)
    n = 0
    for pred in ("under", "over"):  # written in the opposite order on purpose
        for loc in ("under", "over"):
            make_run(tmp_path / "abl", n, "ducct", "c9p9", n, loc=loc, pred=pred, ep=episode(td=50.0 + n))
            n += 1
    build.build_report([tmp_path / "abl"], tmp_path / "out", make_figures=True)
    assert seen["hue"] == "box_group"
    assert seen["order"] == ["DUCCT-MPPI [C_pred=over, C_loc=over]", "DUCCT-MPPI [C_pred=over, C_loc=under]",
                             "DUCCT-MPPI [C_pred=under, C_loc=over]", "DUCCT-MPPI [C_pred=under, C_loc=under]"], seen
