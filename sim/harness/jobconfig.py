"""The light half of the config schema: what a sweep job needs before it knows whether it
has to run at all. Its folder name (the ``ducct_dirname`` resolver), our classes'
``_target_`` values and the job's config hash, which a resume compares with a finished
run's episode.json (sim/harness/app.py ``completed_summary``).

Nothing here imports torch or the ducct components, so a resumed sweep's workers skip
finished jobs without loading the platform (issue 31 §4). The typed schema is
sim/harness/schema.py; its composition schema, which Hydra ships to every job (the
ConfigStore's state goes to the launcher's workers), is where our default targets are read.
"""

from __future__ import annotations

import copy
import hashlib
import json

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

BASE_CONFIG = "base_config"  # the composition schema's name in Hydra's ConfigStore (conf/config.yaml's defaults)

# our localizers by kind: their _target_ must match localization.kind (the label reports use)
LOCALIZERS = {"amcl": "ducct.estimation.localization.AmclLocalizer",
              "ground_truth": "sim.harness.stack.GroundTruthLocalizer"}


def run_dirname(override_dirname: str) -> str:
    """A sweep job's folder name from its overrides: ``controller=dra,seed=3``.
    Group paths' slashes become dots so one job is one folder level; the name depends
    only on the job's overrides, which is what lets an interrupted sweep resume."""
    return override_dirname.replace("/", ".") or "default"


def register_resolvers() -> None:
    """The resolvers the composed config uses (``hydra.sweep.subdir``: ``ducct_dirname``)."""
    if not OmegaConf.has_resolver("ducct_dirname"):
        OmegaConf.register_new_resolver("ducct_dirname", run_dirname)


def _composition_node() -> DictConfig:
    """The registered composition schema (sim/harness/schema.py registers it, once per
    process; a launcher's worker gets it with Hydra's state)."""
    store = ConfigStore.instance()
    if f"{BASE_CONFIG}.yaml" not in store.repo:
        from sim.harness.schema import register_configs  # heavy: only where nothing registered it

        register_configs()
    return store.load(f"{BASE_CONFIG}.yaml").node


def default_targets() -> dict[str, str]:
    """Dotted path of every ``_target_`` key of the schema -> its default (what the
    composition schema holds: our dataclasses' defaults)."""
    out: dict[str, str] = {}

    def walk(node, prefix):
        for key, val in node.items():
            if key == "_target_":
                out[prefix + key] = val
            elif isinstance(val, dict):
                walk(val, f"{prefix}{key}.")

    walk(OmegaConf.to_container(_composition_node(), resolve=False), "")
    return out


def builtin_targets() -> dict[str, set[str]]:
    """Dotted path of every ``_target_`` key -> the classes of ours it may name (the
    default; for localization, the one of each kind, which kind pins)."""
    out = {k: {v} for k, v in default_targets().items()}
    out["localization._target_"] |= set(LOCALIZERS.values())
    return out


def strip_default_targets(cont: dict) -> dict:
    """A config container without the ``_target_`` keys that name our classes."""
    cont = copy.deepcopy(cont)
    for key, ours in builtin_targets().items():
        *parents, leaf = key.split(".")
        node = cont
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and node.get(leaf) in ours:
            del node[leaf]
    return cont


def config_hash(dcfg: DictConfig) -> str:
    """sha256 of the resolved job config (without hydra's own node, and without the
    ``_target_`` keys that name our default classes, so runs from before targets resume):
    what a run's episode.json must carry for a resume to count it as this job's."""
    cont = OmegaConf.to_container(dcfg, resolve=True)
    cont.pop("hydra", None)
    cont = strip_default_targets(cont)
    return hashlib.sha256(json.dumps(cont, sort_keys=True, default=str).encode()).hexdigest()
