"""docs/config.md is generated from the schema: the committed file must equal the
generator's output (regenerate: python -m sim.harness.configdoc > docs/config.md)."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import pytest

from sim.harness import configdoc
from sim.harness.schema import Config, EpisodeConfig, LogConfig

DOC = Path(__file__).resolve().parents[2] / "docs" / "config.md"


@pytest.fixture(scope="module")
def rows():
    return {r.key: r for r in configdoc.rows()}


def _leaf_keys(cls, prefix=""):
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            yield from _leaf_keys(tp, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}"


def test_committed_reference_is_the_generated_one(rows):
    assert DOC.read_text() == configdoc.render(), \
        "docs/config.md is stale: python -m sim.harness.configdoc > docs/config.md"


def test_every_schema_key_has_a_row_with_a_meaning(rows):
    keys = list(_leaf_keys(Config))
    assert len(keys) > 100 and set(keys) <= set(rows)
    assert [k for k, r in rows.items() if not r.meaning] == []


def test_rows_hand_checked(rows):
    k = rows["controller.mppi.K"]
    assert (k.type, k.default, k.schema_default, k.allowed) == ("int", "400", "400", "a positive integer")
    assert rows["episode.time_limit_s"].allowed == "> 0" and rows["episode.time_limit_s"].unit == "s"
    assert rows["controller.risk.sigma"].allowed == "in (0, 1)"
    assert rows["controller.risk.estimator"].allowed == "one of grid|mc"
    assert rows["controller.risk.weight"].default == "100.0 (vanilla: 1.0)"  # dra and ducct: 100
    assert rows["world.dt"].unit == "s" and rows["world.corridor_length"].unit == "m"
    assert rows["controller.critics.costmap.include_pedestrians"].default == "False (vanilla: True)"
    assert "issue" not in configdoc.render().lower()


def test_ranges_unroll_loops_over_key_tuples():
    assert configdoc.ranges(EpisodeConfig) == {"time_limit_s": ["> 0"], "goal_radius": ["> 0"],
                                               "sf_sample_hz": ["> 0"]}
    assert configdoc.ranges(LogConfig) == {"record_every": [">= 1"], "n_rollouts": [">= 1"]}
