"""Class 7: values outside their range are refused up front, naming the field."""

from __future__ import annotations

import pytest
from _hostile import refused

import jaxreasons as jr
from jaxreasons.io._scores import read_scores
from jaxreasons.io._sweep_def import parse_sweep_definition, resolve_options

WEIGHTS = 'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n[weights]\n'


def _params(example_path, extra="", axis='name = "d_th"\nvalues = [4.0, 8.0]'):
    return (
        f'kind = "parameters"\n[scores]\nscenario = "{example_path}"\n{extra}\n'
        f"[parameters]\n[[parameters.axis]]\n{axis}\n"
    )


@pytest.mark.parametrize(
    "extra,field",
    [
        ("divisions = 0", "weights.divisions"),
        ("samples = 0", "weights.samples"),
        ("samples = -5", "weights.samples"),
        ("divisions = 4\nseed = -1", "weights.seed"),
        ("divisions = 4\nseed = 18446744073709551615", "weights.seed"),
        ("divisions = 4\nchunk_size = 0", "weights.chunk_size"),
        ("divisions = 4\nacceptability_samples = -1", "weights.acceptability_samples"),
        ("divisions = 4\ntie_tol = -1e-9", "weights.tie_tol"),
        ("divisions = 4\ntie_tol = 1.5", "weights.tie_tol"),
        ("divisions = 4\ntie_tol = nan", "weights.tie_tol"),
        ('divisions = 4\nbalance_variant = "other"', "weights.balance_variant"),
        ("divisions = 4\n[output]\ndpi = 5", "output.dpi"),
        ("divisions = 4\n[output]\ndpi = 100000", "output.dpi"),
    ],
)
def test_weights_ranges(tmp_path, capsys, extra, field):
    text = WEIGHTS + extra + "\n"
    with pytest.raises(jr.InputError) as info:
        parse_sweep_definition(text)
    assert info.value.field == field
    toml = tmp_path / "s.toml"
    toml.write_text(text, encoding="utf-8")
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")


@pytest.mark.parametrize(
    "w_star,field",
    [
        ("[0.5, 0.6]", "weights.w_star"),
        ("[1.0, 0.0]", "weights.w_star[1]"),
        ("[1.5, -0.5]", "weights.w_star[1]"),
        ("[0.2, 0.3, 0.5]", "weights.w_star"),
    ],
)
def test_w_star_is_a_point_inside_the_simplex(tmp_path, capsys, w_star, field):
    text = WEIGHTS + f"divisions = 4\nw_star = {w_star}\n"
    defn = parse_sweep_definition(text)
    with pytest.raises(jr.InputError) as info:
        resolve_options(defn, 2)
    assert info.value.field == field
    toml = tmp_path / "s.toml"
    toml.write_text(text, encoding="utf-8")
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")


def test_w_star_within_the_simplex_tolerance_accepted():
    from jaxreasons import _checks as check

    w = check.w_star([0.5, 0.5 + 0.5 * check.SIMPLEX_TOLERANCE], 2)
    assert w.shape == (2,)
    with pytest.raises(jr.InputError):
        check.w_star([0.5, 0.5 + 2 * check.SIMPLEX_TOLERANCE], 2)


@pytest.mark.parametrize(
    "w_star,field",
    [
        ([0.3, 0.3, 0.3], "w_star"),  # positive but not summing to 1
        ([0.5, 0.5, 0.0], "w_star[2]"),
        ([0.6, 0.6, -0.2], "w_star[2]"),
        ([0.5, 0.5], "w_star"),
    ],
)
def test_w_star_one_rule_in_every_entry(example_path, w_star, field):
    """evaluate, sweep and parameter_map accept and refuse the same w_star, naming the field."""
    scenario = jr.io.load_scenario(example_path)
    n = len(scenario.agent_names)
    assert n == 3
    S = [[0.1, 0.9, 0.5], [0.8, 0.2, 0.4]]
    calls = [
        lambda w: jr.evaluate(scenario, w_star=w),
        lambda w: jr.sweep(S, [[0.2, 0.3, 0.5]], w_star=w),
        lambda w: jr.parameter_map(scenario, {"d_th": [4.0, 8.0]}, w_star=w, regions=False),
    ]
    for call in calls:
        with pytest.raises(jr.InputError) as info:
            call(w_star)
        assert info.value.field == field
        call([0.2, 0.3, 0.5])  # inside the simplex: accepted by every entry


@pytest.mark.parametrize(
    "extra,axis,field",
    [
        ("", 'name = "d_th"\nvalues = [4.0, -1.0]', "parameters.axis[0].values[1]"),
        ("", 'name = "d_th"\nstart = -1.0\nstop = 2.0\nnum = 3', "parameters.axis[0].start"),
        ("", 'name = "d_th"\nstart = 1.0\nstop = 2.0\nnum = 0', "parameters.axis[0].num"),
        ("", 'name = "speed"\nvalues = [1.0]', "parameters.axis[0].name"),
        ("discount = 0.0", 'name = "d_th"\nvalues = [4.0]', "scores.discount"),
        ("discount = 1.5", 'name = "d_th"\nvalues = [4.0]', "scores.discount"),
        ('phi = "median"', 'name = "d_th"\nvalues = [4.0]', "scores.phi"),
    ],
)
def test_parameter_ranges(tmp_path, capsys, example_path, extra, axis, field):
    text = _params(example_path, extra, axis)
    with pytest.raises(jr.InputError) as info:
        parse_sweep_definition(text)
    assert info.value.field == field
    toml = tmp_path / "p.toml"
    toml.write_text(text, encoding="utf-8")
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")


@pytest.mark.parametrize(
    "weights,field",
    [
        ("[0.2, 0.6, 0.3]", "parameters.weights"),
        ("[-0.2, 0.6, 0.6]", "parameters.weights.policymaker"),
        ("[0.5, 0.5]", "parameters.weights"),
    ],
)
def test_parameter_weights(tmp_path, capsys, example_path, weights, field):
    text = _params(example_path).replace("[parameters]\n", f"[parameters]\nweights = {weights}\n")
    toml = tmp_path / "p.toml"
    toml.write_text(text, encoding="utf-8")
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")


@pytest.mark.parametrize(
    "body,where",
    [
        ("c,a,b\nX,0.1,1.5\n", "line 2 column 3"),
        ("c,a,b\nX,-0.1,0.5\n", "line 2 column 2"),
        ("c,a,b\nX,1e39,0.5\n", "line 2 column 2"),
        ("c,a,b\nX,inf,0.5\n", "line 2 column 2"),
    ],
)
def test_scores_lie_in_the_unit_interval(tmp_path, capsys, body, where):
    file = tmp_path / "s.csv"
    file.write_text(body, encoding="utf-8")
    with pytest.raises(jr.InputError, match=where):
        read_scores(file)
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nfile = "s.csv"\n[weights]\ndivisions = 4\n', encoding="utf-8"
    )
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], where, tmp_path / "o")
    matrix = WEIGHTS.replace("0.9]", "1.5]") + "divisions = 4\n"
    with pytest.raises(jr.InputError, match=r"scores.matrix\[0\]\[1\]"):
        parse_sweep_definition(matrix)


@pytest.mark.parametrize(
    "argv,field",
    [
        (["reproduce", "--divisions", "1"], "--divisions"),
        (["reproduce", "--divisions", "-3"], "--divisions"),
        (["reproduce", "--dpi", "5"], "--dpi"),
        (["reproduce", "--dpi", "100000"], "--dpi"),
    ],
)
def test_reproduce_ranges(tmp_path, capsys, argv, field):
    refused(capsys, [*argv, "--out", tmp_path / "o"], field, tmp_path / "o")


@pytest.mark.parametrize(
    "weights",
    ["0.2,0.6,0.3", "0.2,0.6", "nan,0.5,0.5", "1e400,0,0", "driver=0.5,policymaker=0.5", "0x1,0,0"],
)
def test_evaluate_weights(tmp_path, capsys, example_path, weights):
    refused(
        capsys,
        ["evaluate", example_path, "--weights", weights, "--out", tmp_path / "r.json"],
        "--weights",
        tmp_path / "r.json",
    )


@pytest.mark.parametrize("name", ["a_accel_max", "a_brake_max", "a_lat_max", "jerk_max"])
def test_comfort_bounds_must_be_positive_everywhere(tmp_path, capsys, name):
    import json
    from importlib import resources

    from jaxreasons.io import scenario_from_dict

    data = json.loads((resources.files("jaxreasons") / "data" / "real_scene.json").read_text())
    data["parameters"] = {name: 0.0}
    with pytest.raises(jr.InputError, match=rf"^parameters\.{name}: expected a number > 0"):
        scenario_from_dict(data)
    with pytest.raises(jr.InputError, match=rf"{name}: expected a number > 0"):
        jr.make_reason("comfort", parameters={name: 0.0})
    with pytest.raises(jr.InputError, match=r"finite values > 0"):
        jr.parameter_map(
            scenario_from_dict(json.loads(json.dumps({**data, "parameters": {}}))),
            {name: [0.0, 1.0]},
        )
    definition = tmp_path / "p.toml"
    definition.write_text(
        'kind = "parameters"\n[scores]\nscenario = "builtin:real_scene"\n[parameters]\n'
        f'[[parameters.axis]]\nname = "{name}"\nvalues = [1.0, 0.0]\n'
    )
    refused(
        capsys,
        ["sweep", definition, "--out", tmp_path / "out"],
        "parameters.axis[0].values[1]",
        tmp_path / "out",
    )
    definition.write_text(
        'kind = "parameters"\n[scores]\nscenario = "builtin:real_scene"\n[parameters]\n'
        f'[[parameters.axis]]\nname = "{name}"\nstart = 0.0\nstop = 2.0\nnum = 3\n'
    )
    refused(
        capsys,
        ["sweep", definition, "--out", tmp_path / "out"],
        "parameters.axis[0].start",
        tmp_path / "out",
    )
