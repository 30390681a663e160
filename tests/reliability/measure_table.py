"""Measure docs/reliability.md's table: ``python tests/reliability/measure_table.py config``
(every BAD_OVERRIDES case through validate_overrides) or ``... faults CONTROLLER`` (every
fault of faults.CASES in a 1.5 s episode). One line per case. Run it with PYTHONPATH set to
another checkout to measure that code (the fault wrapper works with main's Episode too)."""

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

SHORT = ["controller.mppi.K=64", "episode.time_limit_s=1.5", "localization.amcl.n_particles=200",
         "world.robot_start=[6.0,3.0,0.0]", "world.goal=[14.0,3.0]", "log.cycles=false"]


def config_cases() -> None:
    from reliability_cases import BAD_OVERRIDES

    from sim.harness.app import validate_overrides

    for ovs, _ in BAD_OVERRIDES:
        ovs = [o for o in ovs if o != "-m"]
        try:
            err = validate_overrides(ovs)
            res = "refused" if err else "accepted"
        except Exception as exc:  # noqa: BLE001 - a traceback is a result here
            err, res = f"{type(exc).__name__}: {exc}", "raised"
        print(json.dumps({"overrides": ovs, "result": res, "message": str(err)[:200]}), flush=True)


def fault_cases(controller: str) -> None:
    import numpy as np
    import pandas as pd
    import torch
    from faults import CASES, inject
    from hydra import compose, initialize_config_dir

    from sim.harness.app import CONF_DIR
    from sim.harness.episode import Episode
    from sim.harness.schema import register_configs, to_config

    torch.set_num_threads(1)
    register_configs()
    for ch, kinds in CASES.items():
        for kind in kinds:
            with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
                cfg = to_config(compose(config_name="config", overrides=[f"controller={controller}", *SHORT]))
            out = {"controller": controller, "channel": ch, "kind": kind}
            try:
                ep = Episode(cfg, tempfile.mkdtemp())
                inject(ep, ch, kind, range(6, 16))
                while not ep.done:
                    ep.step()
                ep.save()
                df = pd.DataFrame(ep.rows)
                n_bad = int((~np.isfinite(df[["v_cmd", "w_cmd"]].to_numpy())).any(axis=1).sum())
                out.update(result="silent-wrong" if n_bad else "finite", nonfinite_cmds=n_bad, steps=len(df),
                           flagged=int(df["n_nonfinite_inputs"].sum()) if "n_nonfinite_inputs" in df else None)
            except Exception as exc:  # noqa: BLE001
                out.update(result="crash", error=f"{type(exc).__name__}: {str(exc)[:120]}")
            print(json.dumps(out), flush=True)


if __name__ == "__main__":
    config_cases() if sys.argv[1] == "config" else fault_cases(sys.argv[2])
