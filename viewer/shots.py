"""The docs screenshots: two frames of a replay, taken by headless Chromium from the real viewer.

    python -m viewer.shots RUN_DIR OUT_DIR [--horizon 10] [--port 8090]

writes ``OUT_DIR/viewer-open.png`` (open space: the recorded step, at least ``--t-min``
seconds in, whose nearest pedestrian is farthest away) and ``OUT_DIR/viewer-close.png``
(the step closest to a pedestrian), both from the run's ``min_dist`` column, with the
camera on the robot (16 and 12 m across). Each frame is served by
:class:`viewer.app.ReplayApp` and captured once the WebGL scene shows.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from viewer.data import RunData, RunFolderError, load_run

SPAN = {"open": 16.0, "close": 12.0}  # metres across the page


def pick_frames(run: RunData, t_min: float = 3.0) -> dict[str, int]:
    """{"open": step, "close": step} from the min-distance column, on recorded cycles
    (so the rollouts and tubes of that very step are shown)."""
    steps = run.cycle_step if run.n_cycles else np.arange(run.n_steps)
    d = np.where(np.isfinite(run.min_dist), run.min_dist, np.inf)[steps]
    if not np.isfinite(d).any():
        raise RunFolderError(f"{run.run_dir}: no pedestrians in this run (min_dist is inf throughout)")
    late = run.t[steps] >= t_min
    d_open = np.where(late & np.isfinite(d), d, -np.inf)
    return {"open": int(steps[int(np.argmax(d_open))]), "close": int(steps[int(np.argmin(d))])}


def take(run: RunData, out_dir: Path, horizon: int = 10, port: int = 8090, size=(1600, 900),
         wait_s: float = 120.0) -> dict[str, dict]:
    from viewer.app import ReplayApp, follow_camera
    from viewer.browser import colour_share, screenshot
    from viewer.scene import COLORS, ViewOptions

    def drawn(png: bytes) -> bool:
        return colour_share(png, COLORS["peds"], tol=45) > 1e-4  # the rings are lines: drawn a little off colour

    out_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, step in pick_frames(run).items():
        app = ReplayApp(run, port=port, host="127.0.0.1", opts=ViewOptions(horizon=horizon), play_thread=False)
        try:
            app.show(step)
            x, y = run.robot_pose[step, :2]
            pos, look = follow_camera(float(x), float(y), span=SPAN[name])
            app.server.initial_camera.position, app.server.initial_camera.look_at = pos, look
            res = screenshot(app.url, out_dir / f"viewer-{name}.png", size, wait_s=wait_s, until=drawn)
        finally:
            app.close()
        res.update(step=step, t=float(run.t[step]), min_dist=float(run.min_dist[step]))
        results[name] = res
    return results


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m viewer.shots", description=__doc__.splitlines()[0])
    p.add_argument("run_dir")
    p.add_argument("out_dir")
    p.add_argument("--horizon", type=int, default=10)
    p.add_argument("--port", type=int, default=8090)
    a = p.parse_args(argv)
    try:
        run = load_run(a.run_dir)
        res = take(run, Path(a.out_dir), a.horizon, a.port)
    except (RunFolderError, FileNotFoundError, RuntimeError) as exc:
        print(f"viewer.shots: error: {exc}", file=sys.stderr)
        return 2
    for name, r in res.items():
        print(f"{r['path']}: step {r['step']} (t = {r['t']:.2f} s, min dist {r['min_dist']:.2f} m), "
              f"scene drawn: {r['ready']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
