"""The configuration reference (docs/config.md), generated from the schema so it cannot drift.

    python -m sim.harness.configdoc > docs/config.md

Every key of :class:`sim.harness.schema.Config` (dataclasses walked recursively; the
free-form ``controller.critics`` mapping expanded from conf/), with:

- **type** and **schema default** — from the dataclass fields;
- **ducct-run default** — the value of the composed conf/config.yaml (controller=ducct,
  the shipped groups), and the other controllers' values where they differ;
- **allowed** — every ``"... must be ..."`` message of the owning class's
  ``__post_init__``, read from its source (loops over literal key tuples are unrolled,
  so ``for key in ("K", "T"): ... f"{key} must be > 0"`` documents both);
- **meaning** and **unit** — the field's inline comment in the class source, else the
  ``name: text`` entry of the class docstring, else the key's comment in conf/; the unit
  is the first ``[...]`` of that text.

tests/harness/test_configdoc.py checks that the committed docs/config.md equals this
output: after a schema or conf/ change, regenerate it. Keys that nothing documents are
listed at the end of the file (document them at their field, or in ``MEANINGS``).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import sys
import textwrap
import typing
from pathlib import Path
from typing import Any

CONTROLLERS = ("vanilla", "dra", "ducct")
_DOC_ENTRY = re.compile(r"(?:^|\n|;\s+|\.\s+)\s*((?:``)?[a-z_][\w]*(?:``)?(?:,\s*(?:``)?[a-z_][\w]*(?:``)?)*):\s+")
_UNIT = re.compile(r"(?:^|[\s(])\[([A-Za-z%][\w^/·*%-]{0,12})\]")
# meanings of the keys whose dataclass and conf/ file say nothing (a stale key here fails
# tests/harness/test_configdoc.py; better: document the field at its definition)
MEANINGS = {
    "seed": "seed of every random generator of the run (world, sensors, MPPI sampling); same config + seed: "
            "identical logs",
    "device": "torch device of the planner: cpu, cuda or cuda:N",
    "torch_threads": "torch intra-op threads; bitwise-identical reruns hold for the same count",
    "keep_freed_memory": "glibc malloc keeps freed blocks for reuse (no trimming, fixed mmap threshold): no page faults on the per-cycle buffers; results unchanged, a worker keeps its peak heap",
    "controller.name": "vanilla | dra | ducct (chosen by the controller group)",
    "controller.mppi.K": "sampled control sequences (rollouts) per cycle",
    "controller.mppi.T": "horizon steps of each rollout (T · dt = 2 s)",
    "controller.mppi.dt": "rollout step [s] (the control period)",
    "controller.mppi.temperature": "MPPI inverse-temperature beta of the weights exp(-cost / beta)",
    "controller.mppi.v_min": "lowest forward speed command [m/s]",
    "controller.mppi.v_max": "highest forward speed command [m/s]",
    "controller.mppi.w_max": "largest yaw-rate command magnitude [rad/s]",
    "controller.mppi.a_max": "largest forward acceleration between steps [m/s^2]",
    "controller.mppi.alpha_max": "largest yaw acceleration between steps [rad/s^2]",
    "controller.mppi.fallback_keep": "rollouts kept (least risk) when every rollout is rejected",
    "controller.critics": "critic name -> its parameters (weight + the critic's own keys), rows below",
    "controller.use_risk": "run the risk critic (chance constraint + risk penalty)",
    "controller.robot_uncertainty": "none: deterministic robot position (Vanilla, DRA); tube: one-tube UT of "
                                    "the localization belief (DUCCT)",
    "controller.risk.l_robot": "robot half-size in the collision geometry [m]",
    "controller.risk.l_person": "pedestrian half-size in the collision geometry [m]",
    "controller.risk.grid_h_min": "smallest grid cell [m]",
    "controller.risk.grid_h_max": "largest grid cell [m]",
    "controller.risk.grid_max_cells": "most grid cells per horizon step",
    "controller.risk.grid_upsample": "output lattice refinement of grid_eval=interp",
    "localization.amcl.z_rand": "likelihood-field weight of the random-measurement term",
    "localization.amcl.initial_cov": "initial particle spread (x, y, yaw variances) [m^2, m^2, rad^2]",
    "localization.amcl.alpha_scale": "per-alpha unit scale of the motion model (alpha_i · alpha_scale_i)",
    "localization.amcl.force_first_update": "update on the first scan even before update_min_d / _a",
    "scenario.pedestrians": "pedestrian specs: kind (passing | crossing), start [x, y], waypoints (walked "
                            "cyclically), speed (> 0, in m/s), phase_s (>= 0); every start and waypoint inside the "
                            "corridor, one world.ped_radius off each wall",
    "world.goal": "robot goal (x, y) [m]",
    "world.solver_iterations": "pymunk solver iterations per sub-step",
    "world.lidar.beams": "beams per scan over 360°",
    "world.social_force.gamma": "Moussaïd gamma (B = gamma |D|)",
    "world.social_force.n": "Moussaïd n (angular decay of the turning force)",
    "world.social_force.n_prime": "Moussaïd n' (angular decay of the slowing force)",
    "episode.time_limit_s": "episode ends as a timeout after this long [s]",
    "episode.goal_radius": "success when the robot centre is this close to the goal [m]",
    "episode.sf_sample_hz": "rate of the 1 Hz-style social-force sum kept beside SF (HuNavSim's timer) [Hz]",
    "log.record_every": "record.npz keeps every N-th control cycle (the viewer and the re-scorer read it)",
    "log.n_rollouts": "rollouts of K stored per recorded cycle",
    "controller._target_": "the class built: ours or a Controller of yours (docs/extending.md)",
    "tracking._target_": "the class built: ours or a Tracker of yours (docs/extending.md)",
    "prediction._target_": "the class built: ours or a Predictor of yours (docs/extending.md)",
    "calibration.online._target_": "the class built: ours or an OnlineCalibrator of yours (docs/extending.md)",
    "viewer.live": "serve the live viewer while the episode runs",
    "viewer.port": "port of the live viewer",
    "controller.critics.goal.weight": "goal critic weight (Nav2 GoalCritic)",
    "controller.critics.goal.threshold": "goal critic active within this distance of the goal [m]",
    "controller.critics.path_follow.weight": "path-follow critic weight (Nav2 PathFollowCritic)",
    "controller.critics.path_follow.lookahead": "distance along the path to the followed point [m]",
    "controller.critics.path_align.weight": "path-align critic weight (Nav2 PathAlignCritic)",
    "controller.critics.prefer_forward.weight": "prefer-forward critic weight (Nav2)",
    "controller.critics.constraint.weight": "constraint critic weight (Nav2 ConstraintCritic)",
    "controller.critics.constraint.v_max": "speed limit the constraint critic penalises above [m/s]",
    "controller.critics.constraint.v_min": "speed limit the constraint critic penalises below [m/s]",
    "controller.critics.costmap.weight": "costmap critic weight (Nav2 CostCritic)",
    "controller.critics.costmap.include_pedestrians": "current detections in the costmap (Vanilla) or walls only",
    "controller.critics.costmap.inflation_radius": "inflation radius of the costmap [m] (Nav2 0.7)",
    "controller.critics.costmap.cost_scaling": "exponential decay of the inflation cost [1/m] (Nav2 3.0)",
    "controller.critics.costmap.inscribed_radius": "robot inscribed radius of the costmap (bringup robot_radius) [m]",
    "controller.critics.costmap.obstacle_radius": "pedestrian body radius marked in the costmap [m]",
    "controller.critics.costmap.obstacle_max_range": "bodies farther than this from the robot are not marked [m]",
    "controller.critics.costmap.collision_cost": "CostCritic cost of a colliding rollout (before weight / 254 / points)",
    "controller.critics.costmap.critical_cost": "CostCritic cost of a point at or above near_collision_cost",
    "controller.critics.costmap.near_collision_cost": "cell cost from which a point adds critical_cost (Nav2 253)",
    "controller.critics.costmap.near_goal_distance": "no inflation cost within this distance of the goal [m]",
    "controller.critics.costmap.trajectory_point_step": "CostCritic checks every N-th rollout point (Nav2)",
    "controller.critics.costmap.window_size": "side of the local costmap's rolling window around the robot [m]",
    "controller.critics.costmap.track_unknown_space": "false: a rollout point outside the window collides (Nav2)",
    "controller.critics.goal_angle.weight": "goal-angle critic weight (Nav2 GoalAngleCritic)",
    "controller.critics.goal_angle.threshold_to_consider": "GoalAngle on within this distance of the goal [m]",
    "controller.critics.prefer_forward.threshold_to_consider": "PreferForward off within this distance of the goal [m]",
    # Nav2 path critics' parameters (kept here for the typed critic parameters; unused keys are ignored)
    "controller.critics.goal.threshold_to_consider": "goal critic active within this distance of the goal [m]",
    "controller.critics.path_follow.offset_from_furthest": "PathFollow's target: this many path points beyond "
                                                           "the furthest one a rollout reached (Nav2)",
    "controller.critics.path_follow.threshold_to_consider": "PathFollow off within this distance of the goal [m]",
    "controller.critics.path_align.offset_from_furthest": "PathAlign on only when the furthest reached path point "
                                                          "is at least this many points ahead (Nav2)",
    "controller.critics.path_align.trajectory_point_step": "PathAlign scores every N-th rollout point (Nav2)",
    "controller.critics.path_align.threshold_to_consider": "PathAlign off within this distance of the goal [m]",
    "controller.critics.path_align.occupancy_check_min_distance": "path length over which "
                                                                  "max_path_occupancy_ratio is measured [m]",
    "controller.critics.path_angle.weight": "path-angle critic weight (Nav2 PathAngleCritic)",
    "controller.critics.path_angle.offset_from_furthest": "PathAngle's target: this many path points beyond the "
                                                          "furthest one a rollout reached (Nav2)",
    "controller.critics.path_angle.threshold_to_consider": "PathAngle off within this distance of the goal [m]",
    "controller.critics.path_angle.max_angle_to_furthest": "PathAngle penalises a heading further than this from "
                                                           "the target point [rad]",
}


# ----------------------------------------------------------------------------- source reading

def field_comments(cls) -> dict[str, str]:
    """name -> the inline ``# comment`` of its line in the class body (or a base class')."""
    out: dict[str, str] = {}
    for c in (k for k in cls.__mro__ if dataclasses.is_dataclass(k)):
        try:
            src = inspect.getsource(c)
        except (OSError, TypeError):
            continue
        for line in src.splitlines():
            m = re.match(r"^\s{4}(\w+)\s*:[^#]*#\s*(.+)$", line)
            if m and m.group(1) not in out:
                out[m.group(1)] = m.group(2).strip()
    return out


def docstring_entries(cls) -> dict[str, str]:
    """name -> text of ``name: text`` entries of the class docstring (``a, b: text``
    documents both; base classes' entries where the class has none)."""
    out: dict[str, str] = {}
    for base in cls.__mro__[1:]:
        if dataclasses.is_dataclass(base):
            for k, v in _own_docstring_entries(base).items():
                out.setdefault(k, v)
    return {**out, **_own_docstring_entries(cls)}


def _own_docstring_entries(cls) -> dict[str, str]:
    doc = cls.__doc__ or ""
    if not doc or doc.startswith(cls.__name__ + "("):  # dataclass' generated signature
        return {}
    doc = inspect.cleandoc(doc)
    text = " ".join(doc.split("\n\n")[0:]).replace("\n", "\n")
    ms = list(_DOC_ENTRY.finditer(text))
    out = {}
    for i, m in enumerate(ms):
        end = ms[i + 1].start() if i + 1 < len(ms) else len(text)
        body = " ".join(text[m.end():end].split()).rstrip(";. ")
        for name in m.group(1).split(","):
            out.setdefault(name.strip().strip("`"), body)
    return out


def _render(node: ast.AST, env: dict) -> str | None:
    """A raise's message (a str or f-string) with its expressions evaluated in ``env``;
    expressions that need ``self`` or the bad value become "…"."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if not isinstance(node, ast.JoinedStr):
        return None
    parts = []
    for v in node.values:
        if isinstance(v, ast.Constant):
            parts.append(str(v.value))
        else:
            try:
                val = eval(compile(ast.Expression(v.value), "<configdoc>", "eval"), dict(env))  # noqa: S307
                parts.append(format(val, "") if v.conversion == -1 else repr(val))
            except Exception:  # noqa: BLE001 - depends on self / the checked value
                parts.append("…")
    return "".join(parts)


def _bindings(loop: ast.For, env: dict) -> list[dict]:
    """One env per iteration of a for-loop over a literal (or module-constant) iterable."""
    try:
        items = list(eval(compile(ast.Expression(loop.iter), "<configdoc>", "eval"), dict(env)))  # noqa: S307
    except Exception:  # noqa: BLE001
        return [env]
    out = []
    for it in items:
        e = dict(env)
        if isinstance(loop.target, ast.Name):
            e[loop.target.id] = it
        elif isinstance(loop.target, ast.Tuple) and isinstance(it, (tuple, list)):
            for t, v in zip(loop.target.elts, it):
                if isinstance(t, ast.Name):
                    e[t.id] = v
        out.append(e)
    return out


def _raises(body: list[ast.stmt], env: dict):
    for node in body:
        if isinstance(node, ast.For):
            for e in _bindings(node, env):
                yield from _raises(node.body, e)
        elif isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) and node.exc.args:
            msg = _render(node.exc.args[0], env)
            if msg:
                yield msg
        else:
            for name in ("body", "orelse", "handlers", "finalbody"):
                sub = getattr(node, name, None)
                if isinstance(sub, list) and sub and isinstance(sub[0], (ast.stmt, ast.excepthandler)):
                    yield from _raises(sub if name != "handlers" else [s for h in sub for s in h.body], env)


def ranges(cls) -> dict[str, list[str]]:
    """field name -> the "must be ..." phrases of ``cls.__post_init__``."""
    fn = cls.__dict__.get("__post_init__")
    if fn is None:
        return {}
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return {}
    env = vars(sys.modules[cls.__module__])
    names = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, list[str]] = {}
    for msg in _raises(tree.body[0].body, env):
        m = re.match(r"^(.*?)(?:\s+must\s+(?:be|have)\s+|;\s*expected\s+)(.*)$", msg)
        if not m:
            continue
        phrase = re.split(r",\s*got\b|;\s*got\b", m.group(2))[0]
        phrase = re.sub(r"\s*\(…\)", "", phrase).strip().rstrip(".")
        subjects = re.sub(r"\[[^\]]*\]|\([^)]*\)", "", re.split(r"\s*=\s*", m.group(1))[0])
        for subj in re.split(r",\s*|\s+and\s+", subjects):
            key = subj.strip().split(".")[-1].strip("`'\"")
            if key in names and phrase not in out.get(key, []):
                out.setdefault(key, []).append(phrase)
    return out


def yaml_comments(conf_dir: Path) -> dict[str, str]:
    """dotted key -> trailing comment in the conf/ group files (group folder = key prefix;
    the first file of a group that sets the key wins, files in name order)."""
    out: dict[str, str] = {}
    for f in sorted(conf_dir.rglob("*.yaml")):
        rel = f.relative_to(conf_dir)
        if rel.parts[0] in ("experiment", "risk_variant") or rel.name == "config.yaml":
            continue
        prefix = ".".join(rel.parts[:-1]).replace("/", ".")
        stack: list[tuple[int, str]] = []
        for line in f.read_text().splitlines():
            m = re.match(r"^(\s*)([A-Za-z_]\w*):(.*)$", line)
            if not m or line.lstrip().startswith("#") or line.lstrip().startswith("-"):
                continue
            ind, key, rest = len(m.group(1)), m.group(2), m.group(3)
            while stack and stack[-1][0] >= ind:
                stack.pop()
            stack.append((ind, key))
            if "#" in rest and not rest.strip().startswith(("'", '"')):
                comment = rest.split("#", 1)[1].strip()
                dotted = ".".join([prefix] + [k for _, k in stack]) if prefix else ".".join(k for _, k in stack)
                if comment and key not in ("defaults", "package"):
                    out.setdefault(dotted, comment)
    return out


# ----------------------------------------------------------------------------- the rows

@dataclasses.dataclass
class Row:
    key: str
    type: str
    schema_default: str
    default: str
    allowed: str
    unit: str
    meaning: str


def _type_name(tp) -> str:
    import types

    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " | ".join("None" if a is type(None) else _type_name(a) for a in typing.get_args(tp))
    if origin is not None:
        args = ", ".join(_type_name(a) for a in typing.get_args(tp))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    return getattr(tp, "__name__", str(tp)).replace("typing.", "")


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        if len(v) > 6 or any(isinstance(x, (dict, list)) for x in v):
            return f"list of {len(v)}"
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items()) + "}"
    if v is None:
        return "null"
    return str(v)


def _default_of(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def _get(d: Any, key: str):
    cur = d
    for part in key.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return dataclasses.MISSING
        cur = cur[part]
    return cur


def composed_defaults(conf_dir: Path) -> dict[str, dict]:
    """controller name -> the composed ducct-run config (plain containers, resolved)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from sim.harness.schema import register_configs

    register_configs()
    out = {}
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        for ctl in CONTROLLERS:
            cfg = compose(config_name="config", overrides=[f"controller={ctl}"])
            out[ctl] = OmegaConf.to_container(cfg, resolve=True)
    GlobalHydra.instance().clear()
    return out


def _default_cell(key: str, composed: dict[str, dict]) -> str:
    vals = {c: _get(composed[c], key) for c in CONTROLLERS}
    main = vals["ducct"]
    text = "—" if main is dataclasses.MISSING else _fmt(main)
    other = [f"{c}: {'—' if v is dataclasses.MISSING else _fmt(v)}" for c, v in vals.items()
             if c != "ducct" and _fmt(v) != _fmt(main)]
    return text + (f" ({'; '.join(other)})" if other else "")


def rows(conf_dir: Path | None = None) -> list[Row]:
    """Every key of the schema, in declaration order."""
    from sim.harness.app import CONF_DIR
    from sim.harness.schema import Config

    conf_dir = Path(conf_dir or CONF_DIR)
    composed = composed_defaults(conf_dir)
    ycom = yaml_comments(conf_dir)
    out: list[Row] = []

    def walk(cls, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        com, doc, rng = field_comments(cls), docstring_entries(cls), ranges(cls)
        for f in dataclasses.fields(cls):
            key = f"{prefix}{f.name}"
            tp = hints.get(f.name, f.type)
            if dataclasses.is_dataclass(tp):
                walk(tp, key + ".")
                continue
            meaning = _clean(com.get(f.name) or doc.get(f.name) or ycom.get(key, "") or MEANINGS.get(key, ""))
            unit = m.group(1) if (m := _UNIT.search(meaning)) else ""
            default = "the rows below" if key == "controller.critics" else _default_cell(key, composed)
            out.append(Row(key, _type_name(tp), _fmt(_default_of(f)), default,
                           "; ".join(rng.get(f.name, [])), unit, meaning))
            if key == "controller.critics":  # a mapping: expand what conf/ sets, typed by the critic's Params
                for sub in _leaves(_get(composed["vanilla"], key), key):
                    out.append(_critic_row(sub, composed, ycom))

    walk(Config, "")
    return [r for r in out if "." not in r.key] + [r for r in out if "." in r.key]  # top-level keys together


def _clean(text: str) -> str:
    """No internal bookkeeping in the reference ("(issue 7: ..." -> "(...")."""
    return re.sub(r"\bissue \d+:\s*", "", text)


def _critic_row(key: str, composed: dict, ycom: dict) -> Row:
    """Row of ``controller.critics.<critic>.<param>``: type, default, range and meaning
    from the critic's ``Params`` dataclass when it declares one, else from conf/."""
    from ducct.planning.critics import CRITICS

    _, _, critic, param = key.split(".", 3)
    params = getattr(CRITICS.get(critic), "Params", None)
    f = {x.name: x for x in dataclasses.fields(params)}.get(param) if dataclasses.is_dataclass(params) else None
    if f is not None:
        tp = _type_name(typing.get_type_hints(params).get(param, f.type))
        meaning = (field_comments(params).get(param) or docstring_entries(params).get(param) or ycom.get(key)
                   or MEANINGS.get(key, ""))
        schema, allowed = _fmt(_default_of(f)), "; ".join(ranges(params).get(param, []))
    else:
        tp, meaning, schema, allowed = type(_get(composed["vanilla"], key)).__name__, \
            ycom.get(key) or MEANINGS.get(key, ""), "—", ""
    meaning = _clean(meaning)
    unit = m.group(1) if (m := _UNIT.search(meaning)) else ""
    return Row(key, tp, schema, _default_cell(key, composed), allowed, unit, meaning)


def _leaves(d, prefix: str):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, f"{prefix}.{k}")
    else:
        yield prefix


def _cell(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def render(conf_dir: Path | None = None) -> str:
    rs = rows(conf_dir)
    lines = ["# Configuration reference", "",
             "Generated by `python -m sim.harness.configdoc > docs/config.md` from the schema "
             "(`sim/harness/schema.py::Config` and the dataclasses it holds) and conf/; "
             "`tests/harness/test_configdoc.py` fails when this file and the schema drift apart. "
             "Do not edit by hand.", "",
             "- **ducct-run default**: the composed conf/config.yaml with controller=ducct; "
             "the other controllers' values in parentheses where they differ. "
             "**schema default**: the dataclass default (what a key not set in conf/ gets).",
             "- **allowed**: the checks of the owning dataclass' `__post_init__` (a bad value stops the run "
             "before it starts with a one-line error); empty: only the type is checked.",
             "- Set any key on the command line: `ducct-run controller.mppi.K=800 episode.time_limit_s=60`.",
             "- **Free-form values** (any string is accepted, nothing is looked up by it): `scenario.name` "
             "(a label; the layout is `scenario.pedestrians`).", ""]
    group = None
    for r in rs:
        top = r.key.split(".")[0] if "." in r.key else "(top level)"
        if top != group:
            group = top
            lines += ["", f"## `{top}`" if top != "(top level)" else "## Top level", "",
                      "| key | type | ducct-run default | schema default | allowed | unit | meaning |",
                      "|:--|:--|:--|:--|:--|:--|:--|"]
        lines.append("| " + " | ".join(_cell(x) for x in (f"`{r.key}`", r.type, r.default, r.schema_default,
                                                         r.allowed, r.unit, r.meaning)) + " |")
    bare = [r.key for r in rs if not r.meaning]
    lines += ["", "## Keys without a description", "",
              ", ".join(f"`{k}`" for k in bare) if bare else "None."]
    return "\n".join(lines) + "\n"


def main() -> int:
    sys.stdout.write(render())
    return 0


if __name__ == "__main__":
    sys.exit(main())
