"""``ducct-report DIR... [--out OUT]``: tables and figures of one or more Hydra
multirun folders (docs/design.md §8). See :mod:`sim.harness.report` for what is written.
``ducct-report RUN`` (one run folder): the one-run report of :mod:`.run`;
``ducct-report A B --by sweep``: the sweeps side by side.

Exit status: 0 when a report was written (corrupt files are reported, not fatal),
1 when no run folder was found below any DIR, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sim.harness.report.calibration import BIN_SCHEMES


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ducct-report",
        description="Tables (Markdown + LaTeX) and figures (PNG) of ducct-run sweeps: the paper's baseline and "
                    "confidence-ablation tables (the paper's values beside runs of the paper's setup only), "
                    "boxplots, NEES vs chi2(2), reliability diagrams of the executed-step risk, and the risk-model "
                    "variants. Given one run folder: its P-hat / min_dist / C_t time series, reliability and "
                    "re-scoring. Every unreadable file is named.")
    p.add_argument("dirs", nargs="+", metavar="DIR", help="Hydra multirun folder(s) (searched recursively for "
                                                          "run folders holding .hydra/config.yaml), or one run folder")
    p.add_argument("--out", help="output folder (default: the first DIR's report/)")
    p.add_argument("--bins", choices=BIN_SCHEMES, default="log",
                   help="reliability / Brier-decomposition binning (default: log)")
    p.add_argument("--n-bins", type=int, default=12, help="number of bins (log: between 1e-6 and 1; default 12)")
    p.add_argument("--compare", choices=("auto", "yes", "no"), default="auto",
                   help="risk-model variant comparison: auto = when a controller.risk.* setting varies among the "
                        "runs of one controller (default)")
    p.add_argument("--over", choices=("success", "all"), default="success",
                   help="runs the metric means are over: success = successful runs only (the paper's, default), "
                        "all = every finished run (success + timeout + aborted); SR is always over those")
    p.add_argument("--by", choices=("sweep",), default=None,
                   help="sweep: one table with a column group per DIR and the differences to the first DIR "
                        "(instead of pooling the DIRs)")
    p.add_argument("--pool", action="store_true",
                   help="average runs whose configs differ in keys other than the seed (default: they are split "
                        "into variants named by the differing keys)")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="print every table and note (default: a short summary pointing at the files)")
    p.add_argument("--record-every", type=int, default=None, metavar="N",
                   help="one run folder: re-score every N-th control cycle of record.npz (a multiple of the "
                        "run's log.record_every; default: every recorded cycle)")
    p.add_argument("--nees-scenario", help="pool NEES only over this scenario (the paper used c9p9)")
    p.add_argument("--only", action="append", default=[], metavar="KEY=VALUE",
                   help="only the runs whose Hydra overrides set KEY to VALUE (repeatable: all must hold), "
                        "e.g. --only risk_variant=paper_square")
    p.add_argument("--no-paper", action="store_true", help="leave out the paper's values")
    p.add_argument("--no-figures", action="store_true", help="tables and CSVs only")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the counts and the output folder")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.n_bins < 1:
        parser().error("--n-bins must be >= 1")
    bad = [o for o in args.only if "=" not in o or not o.partition("=")[0].strip("+~")]
    if bad:
        print(f"ducct-report: error: --only needs KEY=VALUE, got {bad[0]!r}", file=sys.stderr)
        return 2
    only = [tuple(o.split("=", 1)) for o in args.only]
    missing = [d for d in args.dirs if not Path(d).is_dir()]
    if missing:
        print(f"ducct-report: error: not a folder: {missing[0]}", file=sys.stderr)
        return 2
    from rich.console import Console

    from sim.harness.report.build import build_report
    from sim.harness.report.run import is_run_dir

    if len(args.dirs) == 1 and is_run_dir(Path(args.dirs[0])) and args.by is None:
        return _run_main(args)

    with _progress() as step:
        rep = build_report(args.dirs, args.out, bins=args.bins, n_bins=args.n_bins, paper=not args.no_paper,
                           make_figures=not args.no_figures, compare=args.compare, nees_scenario=args.nees_scenario,
                           over=args.over, by=args.by, only=only, pool=args.pool, progress=step)
    con = Console(highlight=False)
    # wide tables are printed whole (wider than the terminal if need be), never truncated
    need = max([len(line) for t in rep.tables.values() for line in t.to_markdown().splitlines()] or [0])
    if need > con.width:
        con = Console(highlight=False, width=min(need, 400))
    c = rep.collection.counts()
    if c["found"] == 0:
        print(f"ducct-report: error: no run folders (with .hydra/config.yaml) below {', '.join(args.dirs)}"
              + (f" with {' '.join(args.only)}" if args.only else ""), file=sys.stderr)
        return 1
    if args.by == "sweep" and "sweeps" not in rep.tables:
        print("ducct-report: error: --by sweep needs two or more DIRs with complete runs "
              f"(found runs below {len({str(r) for r in rep.collection.summary.get('sweep_dir', [])})})",
              file=sys.stderr)
        return 2
    if rep.differences and not args.quiet:
        con.print("[bold]runs differ in[/bold] (the seed aside):")
        for d in rep.differences:
            con.print(f"  {_esc(d)}")
    if args.verbose:
        for t in rep.tables.values():
            for line in t.preface:
                con.print(_esc(line))
            con.print(t.to_rich())
            for n in t.notes:
                con.print(f"  [dim]{_esc(n)}[/dim]")
            con.print()
        for n in rep.notes:
            con.print(f"[dim]{_esc(n)}[/dim]")
        for k, why in rep.skipped.items():
            con.print(f"[dim]not produced: {k} ({_esc(why)})[/dim]")
    elif not args.quiet:
        _short_summary(con, rep)
    for w in rep.warnings:
        con.print(f"[bold red]WARNING:[/bold red] {_esc(w)}")
    con.print(f"runs: {c['found']} found, {c['used']} used (success {c['success']}, timeout {c['timeout']}"
              + (f", aborted {c['aborted']}" if c["aborted"] else "")
              + (f", false arrival {c['false_arrival']}" if c["false_arrival"] else "") + "), "
              f"{c['incomplete']} incomplete/skipped, {c['failed']} failed, {c['corrupt']} corrupt; "
              f"{len(rep.corrupt)} unreadable file{'' if len(rep.corrupt) == 1 else 's'}"
              + (" (named below)" if rep.corrupt else ""))
    for f, why in rep.corrupt:
        con.print(f"unreadable: {f} ({why})", markup=False)
    con.print(f"report: {rep.out} ({len(rep.files)} files)", markup=False)
    return 0


def _run_main(args) -> int:
    """``ducct-report RUN``: the one-run report (:mod:`.run`)."""
    from sim.harness.report.run import run_report

    try:
        with _progress() as step:
            rep = run_report(args.dirs[0], args.out, bins=args.bins, n_bins=args.n_bins,
                             make_figures=not args.no_figures, record_every=args.record_every, progress=step)
    except ValueError as exc:
        print(f"ducct-report: error: {exc}", file=sys.stderr)
        return 2
    if args.verbose:
        print((rep.out / "run.md").read_text())
    elif not args.quiet:
        from sim.harness.report.run import EPISODE_UNITS

        ep = rep.episode
        shown = [f"{label or key} {ep[key]:.4g}" if isinstance(ep[key], float) else f"{label or key} {ep[key]}"
                 for key, label in EPISODE_UNITS[:8] if key in ep]
        print("  " + ", ".join(shown))
        for n in rep.notes:
            print(f"  {n}")
        figs = [f.name for f in rep.files if f.suffix == ".png"]
        if figs:
            print(f"  figures: {', '.join(figs)}")
        print(f"  everything: {rep.out / 'run.md'} (or ducct-report RUN -v)")
    for f, why in rep.corrupt:
        print(f"unreadable: {f} ({why})")
    print(f"report: {rep.out} ({len(rep.files)} files)")
    return 0


def _short_summary(con, rep) -> None:
    """What was written, one line per table (its rows) and the figures, pointing at report.md."""
    for name, t in rep.tables.items():
        path = rep.out / f"{name.removesuffix('_paper')}.md"
        what = "the paper's values" if name.endswith("_paper") else t.title
        con.print(f"  {_esc(what)}: {len(t.rows)} rows -> {path}", markup=True, soft_wrap=True)
    figs = [f.name for f in rep.files if f.suffix == ".png"]
    if figs:
        con.print(f"  figures: {', '.join(figs)}", soft_wrap=True)
    if rep.skipped:
        con.print(f"  not produced: {', '.join(rep.skipped)} (why: report.md)", soft_wrap=True)
    con.print(f"  every table with its notes: {rep.out / 'report.md'} (or ducct-report ... -v)", soft_wrap=True)


class _progress:
    """A rich progress line on stderr over build_report's stages (silent when not a terminal)."""

    def __enter__(self):
        from rich.console import Console
        from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

        self._p = Progress(SpinnerColumn(), TextColumn("ducct-report: {task.description}"), TimeElapsedColumn(),
                           console=Console(stderr=True), transient=True)
        self._p.__enter__()
        self._task = self._p.add_task("starting", total=None)
        return lambda what: self._p.update(self._task, description=what)

    def __exit__(self, *exc):
        return self._p.__exit__(*exc)


def _esc(s: str) -> str:
    return s.replace("[", "\\[")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
