"""Format-2 files: candidate metadata through load -> write, and the refusals of road users
and candidates that never move and have no heading (API and CLI)."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons.cli import main
from jaxreasons.io import save_scenario, scenario_from_dict, scenario_to_dict

COST = {"cost": {"jerk": 0.4, "distance_to_reference": 1.2}, "sampler": ["lattice", 3]}


def _scene(**changes):
    t = 6
    scene = {
        "format": 2,
        "dt": 0.5,
        "road": {"lines": [{"kind": "no_passing", "points": [[-20.0, 0.0], [200.0, 0.0]]}]},
        "candidates": {
            "keep": {"x": [5.0 * i for i in range(t)], "y": [-1.75] * t, "metadata": COST},
            "pass": {"x": [6.0 * i for i in range(t)], "y": [-1.75 + 0.5 * i for i in range(t)]},
        },
        "entities": {
            "bike": {
                "type": "cyclist",
                "length": 1.8,
                "width": 0.6,
                "x": [20.0 + 2.0 * i for i in range(t)],
                "y": [-2.5] * t,
            }
        },
    }
    scene.update(changes)
    return scene


def test_candidate_metadata_is_kept_from_load_to_write(tmp_path):
    s = scenario_from_dict(_scene())
    assert dict(s.candidate_metadata) == {"keep": COST}
    assert "pass" not in s.candidate_metadata
    with pytest.raises(TypeError):
        s.candidate_metadata["keep"]["cost"] = 0  # read-only
    out = save_scenario(s, tmp_path / "scene.json")
    written = json.loads(out.read_text())
    assert written["format"] == 2
    assert written["candidates"]["keep"]["metadata"] == COST
    assert "metadata" not in written["candidates"]["pass"]
    again = jr.load_scenario(out)
    assert dict(again.candidate_metadata) == {"keep": COST}
    with pytest.raises(jr.InputError):
        scenario_to_dict(s, format=1)  # format 1 cannot hold candidate metadata


def test_candidate_metadata_never_keys_the_jit_cache():
    from jaxreasons.engine import _kernels

    a = scenario_from_dict(_scene())
    other = _scene()
    other["candidates"]["keep"]["metadata"] = {"cost": 99.0}
    b = scenario_from_dict(other)
    jr.agent_scores(a)
    size = _kernels.agent_scores_jit._cache_size()
    np.testing.assert_array_equal(np.asarray(jr.agent_scores(b)), np.asarray(jr.agent_scores(a)))
    assert _kernels.agent_scores_jit._cache_size() == size
    assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
    assert b.candidate_metadata["keep"]["cost"] == 99.0


def test_candidate_metadata_must_be_an_object():
    scene = _scene()
    scene["candidates"]["keep"]["metadata"] = [1, 2]
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(scene)
    assert err.value.field == "candidates.keep.metadata"


def _stopped_entity(heading=None):
    scene = _scene()
    bike = scene["entities"]["bike"]
    bike.update({"type": "pedestrian", "x": [30.0] * 6, "y": [-4.0] * 6})
    if heading is not None:
        bike["heading"] = heading
    return scene


def test_never_moving_road_user_without_heading_is_refused():
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(_stopped_entity())
    assert err.value.field == "entities.bike.heading"
    assert "stopped pedestrian" in str(err.value)
    s = scenario_from_dict(_stopped_entity(heading=[1.0] * 6))
    np.testing.assert_array_equal(np.asarray(s.entities.heading[0], float), np.ones(6))


@pytest.mark.parametrize(
    "scene, field",
    [
        (_stopped_entity(), "entities.bike.heading"),
        (
            _scene(candidates={"still": {"x": [1.0] * 6, "y": [-1.75] * 6}}),
            "candidates.still.heading",
        ),
    ],
    ids=["entity", "candidate"],
)
def test_never_moving_without_heading_cli_exits_2_in_one_line(scene, field, tmp_path, capsys):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    assert main(["evaluate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert field in err
