"""``ducct-view RUN_DIR [--port P] [--t S] [--follow] [--export FILE.html | --screenshot FILE.png]``: replay a finished run.

Bad input (a folder that is not a run, a truncated log) prints one line naming what
is missing and exits 2. A busy port moves to the next free one; the printed URL says
which port was taken.
"""

from __future__ import annotations

import argparse
import math
import sys

from viewer.data import RunFolderError, load_run
from viewer.scene import LAYERS, ROLLOUT_COLOURINGS, ViewOptions


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="ducct-view", description="Replay a DUCCT run folder in the browser (viser).")
    p.add_argument("run_dir", help="a run folder (episode.json, steps.parquet, record.npz, .hydra/)")
    p.add_argument("--port", type=int, default=8080, help="HTTP/websocket port (next free one if busy; default 8080)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1: this machine only; 0.0.0.0 exposes the page)")
    p.add_argument("--export", metavar="FILE.html", help="write a self-contained HTML replay instead of serving")
    p.add_argument("--horizon", type=int, default=1, help="prediction step shown by the field/tubes (1..T; default 1)")
    p.add_argument("--max-frames", type=int, default=150,
                   help="export: at most this many frames (default 150: under 5 MB)")
    p.add_argument("--stride", type=int, default=None, help="export: every k-th recorded cycle (default: fit max-frames)")
    p.add_argument("--speed", type=float, default=1.0, help="export: playback speed factor (default 1)")
    p.add_argument("--t", type=float, default=0.0, metavar="S",
                   help="start time [s] of the replay, the export or the screenshot (default 0)")
    p.add_argument("--follow", action="store_true",
                   help="camera on the robot (replay: follows it; export/screenshot: opens on it at --t)")
    p.add_argument("--screenshot", metavar="FILE.png",
                   help="write a PNG of the replay page at --t (headless Chromium) instead of serving")
    p.add_argument("--size", default="1400x900", help="screenshot: page size WxH in pixels (default 1400x900)")
    p.add_argument("--rollouts-by", choices=ROLLOUT_COLOURINGS, default="weight",
                   help="colour the rollouts by log-weight or by their peak per-step risk (default weight)")
    p.add_argument("--n-sigma", type=float, default=1.0, help="scale of the covariance ellipses (default 1)")
    p.add_argument("--hide", default="", help=f"comma-separated layers to hide ({', '.join(LAYERS)})")
    return p.parse_args(argv)


def _options(args: argparse.Namespace) -> ViewOptions:
    if not (math.isfinite(args.n_sigma) and args.n_sigma > 0):
        raise RunFolderError(f"--n-sigma must be a positive number, got {args.n_sigma}")
    opts = ViewOptions(horizon=max(1, args.horizon), n_sigma=args.n_sigma, rollout_colour=args.rollouts_by)
    for name in filter(None, (s.strip() for s in args.hide.split(","))):
        if name not in LAYERS:
            raise RunFolderError(f"--hide: unknown layer {name!r} (choose from {', '.join(LAYERS)})")
        opts.layers[name] = False
    return opts


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        run = load_run(args.run_dir)
        opts = _options(args)
    except RunFolderError as exc:
        print(f"ducct-view: error: {exc}", file=sys.stderr)
        sys.exit(2)
    if not 1 <= args.port <= 65535:
        print(f"ducct-view: error: --port {args.port} is outside 1-65535", file=sys.stderr)
        sys.exit(2)
    if args.speed <= 0 or args.max_frames < 1 or (args.stride is not None and args.stride < 1):
        print("ducct-view: error: --speed, --max-frames and --stride must be positive", file=sys.stderr)
        sys.exit(2)

    if not 0.0 <= args.t <= float(run.t[-1]) + 1e-9:
        print(f"ducct-view: error: --t {args.t} is outside the run (0-{run.t[-1]:.2f} s)", file=sys.stderr)
        sys.exit(2)
    if (args.screenshot or args.export) and run.record is None:
        print(f"ducct-view: error: {args.run_dir}: no record.npz (a run with log.cycles=false): "
              f"--{'screenshot' if args.screenshot else 'export'} needs its recorded pedestrians and plans",
              file=sys.stderr)
        sys.exit(2)
    if args.screenshot:
        return _screenshot(run, args, opts)
    if args.export:
        from viewer.app import export_html

        out = export_html(run, args.export, opts, max_frames=args.max_frames, stride=args.stride, speed=args.speed,
                          t_start=args.t, follow=args.follow)
        print(f"ducct-view: wrote {out['path']} ({out['frames']} frames, {out['duration_s']:.1f} s, "
              f"{out['bytes'] / 1e6:.1f} MB); open it in a browser, no Python needed")
        return 0

    from viewer.app import ReplayApp

    try:
        app = ReplayApp(run, port=args.port, host=args.host, opts=opts, t_start=args.t, follow=args.follow)
    except OSError as exc:
        print(f"ducct-view: error: cannot serve on {args.host}:{args.port} ({exc})", file=sys.stderr)
        sys.exit(2)
    note = f" (port {args.port} was busy, using {app.port})" if app.port != args.port else ""
    print(f"ducct-view: replaying {run.run_dir} ({run.n_steps} steps, {run.n_cycles} recorded cycles) "
          f"at {app.url}{note}   Ctrl-C to stop", flush=True)
    app.serve_forever()
    return 0


def _screenshot(run, args, opts) -> int:
    from viewer.app import screenshot_run
    from viewer.browser import find_chromium

    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        w = h = 0
    if w < 200 or h < 200:
        print(f"ducct-view: error: --size {args.size!r} is not WxH (at least 200x200)", file=sys.stderr)
        sys.exit(2)
    if find_chromium() is None:
        print("ducct-view: error: --screenshot needs Chromium (apt-get install -y chromium, or DUCCT_CHROMIUM=/path)",
              file=sys.stderr)
        sys.exit(2)
    res = screenshot_run(run, args.screenshot, opts, t=args.t, follow=args.follow, size=(w, h))
    drawn = "" if res["ready"] else " (the scene had not finished drawing when the wait ran out)"
    print(f"ducct-view: wrote {res['path']} (t = {res['t']:.2f} s, step {res['step']}){drawn}")
    return 0 if res["ready"] else 1


if __name__ == "__main__":
    sys.exit(main())
