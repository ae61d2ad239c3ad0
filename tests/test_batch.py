"""Batch evaluation and the pooled inverse over collections (jaxreasons.batch, `jaxreasons batch`).

References: per-scene :func:`jaxreasons.evaluate` and :func:`jaxreasons.stability_radius`
(unpadded, one call per scene), :func:`jaxreasons.temporal_aggregate` on the unpadded steps,
and :func:`jaxreasons.inverse.consistent_region` over the full score matrices in one call.
The scenes come in two shape buckets, so the module compiles a handful of kernels.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import batch
from jaxreasons.batch._buckets import padded_size
from jaxreasons.batch._tasks import reduce_block
from jaxreasons.cli import main
from tests._helpers import assert_close

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

#: (K, T) of the generated scenes: buckets (8, 16) and (12, 16).
SHAPES = [(5, 12), (8, 16), (11, 14), (5, 12), (8, 16), (11, 14), (5, 12), (8, 16)]
W_TRUE = (0.3, 0.4, 0.3)
FAR = [(0.9, 0.05, 0.05), (0.05, 0.9, 0.05), (0.05, 0.05, 0.9)]
WEIGHTS = (0.2, 0.5, 0.3)


def scene_dict(rng: np.random.Generator, k: int, t: int, dt: float = 0.25) -> dict:
    """A format-1 scene: ``k`` overtaking-like candidates of ``t`` steps behind a cyclist."""
    time_s = np.arange(t) * dt
    speed = rng.uniform(4.0, 9.0, (k, 1))
    swerve = rng.uniform(0.0, 4.0, (k, 1))
    onset = rng.uniform(0.2, 0.5 * t * dt, (k, 1))
    duration = rng.uniform(1.0, 2.5, (k, 1))
    rise = 1.0 / (1.0 + np.exp(-(time_s - onset) * 6.0 / duration))
    fall = 1.0 / (1.0 + np.exp((time_s - onset - duration) * 6.0 / duration))
    x, y = speed * time_s, -1.75 + swerve * rise * fall
    return {
        "format": 1,
        "dt": dt,
        "road": {"divider": [[-50.0, 0.0], [500.0, 0.0]], "lane_width": 3.5},
        "candidates": {f"c{j}": {"x": x[j].tolist(), "y": y[j].tolist()} for j in range(k)},
        "entities": {"cyclist": {"x": (6.0 + 1.39 * time_s).tolist(), "y": [-2.5] * t}},
        "initial": {"t_elapsed": float(rng.uniform(0, 8)), "t_follow": float(rng.uniform(0, 5))},
    }


def winner_at(scores: np.ndarray, w) -> int:
    return int(np.argmax(np.asarray(scores, np.float64) @ np.asarray(w)))


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    """A folder of 10 scenes (two of them a planted conflict) and one malformed file.

    Each scene's observed choice is its winner at ``W_TRUE``, except that ``s09`` is ``s08``
    again with another candidate chosen (one that wins elsewhere): no weight explains the two
    together.
    """
    folder = tmp_path_factory.mktemp("scenes")
    rng = np.random.default_rng(7)
    dicts = [scene_dict(rng, k, t) for k, t in SHAPES]
    observed = []
    for d in dicts:
        s = jr.io.scenario_from_dict(d, dtype=np.float32)
        observed.append(f"c{winner_at(jr.evaluate(s, W_TRUE).agent_scores, W_TRUE)}")
    while True:  # a scene with two candidates that win at far-apart weights
        twin = scene_dict(rng, 5, 12)
        s = jr.evaluate(jr.io.scenario_from_dict(twin, dtype=np.float32), W_TRUE).agent_scores
        a = winner_at(s, W_TRUE)
        b = next((winner_at(s, w) for w in FAR if winner_at(s, w) != a), None)
        if b is not None:
            break
    dicts += [twin, twin]
    observed += [f"c{a}", f"c{b}"]
    for i, (d, o) in enumerate(zip(dicts, observed, strict=True)):
        d = dict(d, metadata={"name": f"s{i:02d}", "time": 0.5 * i, "observed": o})
        (folder / f"s{i:02d}.json").write_text(json.dumps(d))
    (folder / "s99_broken.json").write_text(json.dumps({"format": 1, "dt": 0.25}))
    return folder


def _scenarios(folder: Path, dtype) -> list:
    files = sorted(p for p in folder.glob("s0*.json"))
    return [jr.load_scenario(p, dtype=dtype) for p in files]


# ------------------------------------------------------------------------------ pieces


def test_padded_sizes_follow_the_ladder():
    expected = {
        1: 8,
        8: 8,
        9: 12,
        12: 12,
        13: 16,
        17: 24,
        24: 24,
        25: 32,
        31: 32,
        33: 48,
        100: 128,
        200: 256,
        300: 384,
        800: 1024,
    }
    assert {n: padded_size(n) for n in expected} == expected


@pytest.mark.parametrize("phi", ["mean", "min", "discounted", "trapezoid"])
def test_padded_aggregate_equals_phi_of_the_real_steps(phi, dtype):
    rng = np.random.default_rng(3)
    f = rng.uniform(0, 1, (4, 16, 3)).astype(dtype)
    for axis in (1, -1):
        g = f if axis == 1 else np.swapaxes(f, 1, 2)
        kernel = jax.jit(
            lambda g, t, axis=axis: jr.temporal_aggregate(
                g, phi, np.asarray(0.9, dtype), axis=axis, num_steps=t
            )
        )
        for steps in (1, 2, 9, 16):
            real = g[:, :steps] if axis == 1 else g[..., :steps]
            expected = jr.temporal_aggregate(real, phi, np.asarray(0.9, dtype), axis=axis)
            assert_close(kernel(g, np.int32(steps)), expected, dtype)


@pytest.mark.parametrize("phi", ["min", "discounted", "trapezoid"])
def test_batch_aggregations_equal_evaluate(collection, phi):
    # padded in candidates and in time (buckets (8, 12), (8, 16), (12, 16)), every temporal
    # aggregation leaves the padded steps out: evaluate's values to rounding, its choice
    scenes = _scenarios(collection, np.float32)
    settings = batch.Settings(weights=WEIGHTS, phi=phi, radius=False)
    for s, r in zip(scenes, batch.evaluate_scenarios(scenes, settings), strict=True):
        ref = jr.evaluate(s, list(WEIGHTS), phi=phi)
        assert_close(r.agent_scores, ref.agent_scores, np.float32)
        assert_close(r.scores, ref.scores, np.float32)
        assert (r.selected, r.tie) == (ref.selected, bool(ref.tie))


# ------------------------------------------------------------------------------ evaluation


def _check_against_evaluate(scenes, results, settings, dtype):
    for s, r in zip(scenes, results, strict=True):
        ref = jr.evaluate(
            s,
            None if settings.weights is None else list(settings.weights),
            phi=settings.phi,
            balance_variant=settings.balance_variant,
        )
        assert_close(r.agent_scores, ref.agent_scores, dtype)
        assert_close(r.weighted, ref.weighted, dtype)
        assert_close(r.scores, ref.scores, dtype)
        assert_close(r.balance, ref.balance, dtype)
        assert r.selected == ref.selected
        ordered = np.sort(np.asarray(ref.scores, np.float64))[::-1]
        assert_close(r.margin, ordered[0] - ordered[1], dtype)
        if settings.radius:
            full = jr.stability_radius(np.asarray(r.agent_scores, np.float64), r.weights)
            # The batch computes the radius on the winnable rows only: another set of facets
            # for the polytope routines, whose vertices carry their geometric tolerance 1e-9
            # (amplified by the conditioning of near-parallel facets), not float64 round-off.
            assert_close(r.radius, full.radius, np.float64, rtol=1e-7)
            assert r.across == int(full.across)


def test_batch_equals_per_scene_evaluate(collection, dtype):
    scenes = _scenarios(collection, dtype)
    if dtype == np.float32:
        settings = batch.Settings(weights=WEIGHTS)
    else:  # each scene's own weights, the other balance variant; one bucket
        settings = batch.Settings(balance_variant="reported")
        scenes = [s for s in scenes if s.candidates.x.shape[0] <= 8]
    _check_against_evaluate(scenes, batch.evaluate_scenarios(scenes, settings), settings, dtype)


def test_collection_reads_names_times_observed_and_names_the_broken_file(collection, tmp_path):
    records = list(batch.Collection(collection))
    assert [r.name for r in records] == [f"s{i:02d}" for i in range(10)] + ["s99_broken"]
    assert [r.time for r in records[:3]] == [0.0, 0.5, 1.0]
    assert all(r.error is None for r in records[:10])
    lines = [
        json.dumps(
            {
                "name": "first",
                "time": 1.5,
                "observed": "c1",
                "scene": json.loads((collection / "s00.json").read_text()),
            }
        ),
        "",
        "{not json",
        json.dumps(json.loads((collection / "s01.json").read_text())),
    ]
    jsonl = tmp_path / "drive.jsonl"
    jsonl.write_text("\n".join(lines) + "\n")
    got = list(batch.Collection(jsonl))
    assert [(r.name, r.time, r.observed) for r in got[::2]] == [
        ("first", 1.5, "c1"),
        ("s01", 0.5, got[2].observed),
    ]
    assert got[1].error is not None and got[1].name == "drive:3" and "JSON" in got[1].error
    assert len(batch.Collection(jsonl)) == 3


@pytest.fixture(scope="module")
def table_uninterrupted(collection, tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "results.parquet"
    errors = []
    summary = batch.evaluate_collection(
        collection,
        out,
        settings=batch.Settings(WEIGHTS),
        dtype="float32",
        block_size=3,
        on_error=lambda n, m: errors.append((n, m)),
    )
    return out, summary, errors


def test_table_rows_match_evaluate_and_skip_the_broken_scene(collection, table_uninterrupted):
    out, summary, errors = table_uninterrupted
    assert [n for n, _ in errors] == ["s99_broken"] and "road" in errors[0][1]
    assert (summary.total, summary.evaluated, summary.rows) == (11, 10, 10)
    assert not out.with_name(out.name + ".parts").exists()
    table = pq.read_table(out)
    rows = table.to_pylist()
    assert [r["scene"] for r in rows] == [f"s{i:02d}" for i in range(10)]
    meta = json.loads(table.schema.metadata[b"jaxreasons.batch"])
    assert meta["weights"] == list(WEIGHTS) and meta["dtype"] == "float32"
    for row, s in zip(rows, _scenarios(collection, np.float32), strict=True):
        ref = jr.evaluate(s, list(WEIGHTS))
        assert row["candidate_names"] == list(s.candidate_names)
        assert_close(np.asarray(row["agent_scores"]), ref.agent_scores, np.float32)
        assert row["selected_name"] == ref.selected_name
        truth = s.candidate_names[winner_at(ref.agent_scores, WEIGHTS)]
        assert row["observed_selected"] == (row["observed"] == truth)


def test_resume_refuses_other_options(collection, table_uninterrupted, tmp_path, capsys):
    out, _, _ = table_uninterrupted
    code = main(
        ["batch", "evaluate", str(collection), "--out", str(out), "--weights", "0.4,0.3,0.3"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "same options" in err[0]


def test_strict_stops_at_the_first_bad_scene(tmp_path, collection, capsys):
    folder = tmp_path / "scenes"
    folder.mkdir()
    (folder / "a_bad.json").write_text("[1, 2]")
    (folder / "b.json").write_text((collection / "s00.json").read_text())
    code = main(
        [
            "batch",
            "evaluate",
            str(folder),
            "--out",
            str(tmp_path / "r.parquet"),
            "--strict",
            "--block-size",
            "1",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("jaxreasons batch: error: scene a_bad")
    assert not (tmp_path / "r.parquet").exists()


def test_missing_cluster_extra_is_one_line(collection, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    code = main(
        [
            "batch",
            "evaluate",
            str(collection),
            "--out",
            str(tmp_path / "r.parquet"),
            "--workers",
            "2",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "jaxreasons[cluster]" in err[0]


# ------------------------------------------------------------------------------ pooled inverse

SEARCH = {"num_starts": 32, "lattice": 4, "steps": 100, "resolution": 40}


def test_pooled_region_equals_the_single_call_region(collection):
    records = list(batch.Collection(collection))
    result = reduce_block(records, batch.Settings(), "float32")
    assert [f[1] for f in result.failed] == ["s99_broken"]
    rows = result.rows
    assert [r["scene"] for r in rows] == [f"s{i:02d}" for i in range(10)]
    scenes = _scenarios(collection, np.float32)
    full = [np.asarray(jr.evaluate(s, W_TRUE).agent_scores, np.float64) for s in scenes]
    names = [tuple(s.candidate_names) for s in scenes]
    observed = [r["observed"] for r in rows]
    # each scene's hull constraints cut out the same polytope as all its candidates' rows
    for r, S, o, cands in zip(rows, full, observed, names, strict=True):
        kept = np.asarray(r["kept_scores"])
        assert kept.shape[0] <= S.shape[0] and r["kept_names"][r["observed_kept"]] == o
        assert_close(kept, S[[cands.index(k) for k in r["kept_names"]]], np.float32)
        a = jr.simplex_polytope(kept[r["observed_kept"]] - kept, np.zeros(len(kept)))
        b = jr.simplex_polytope(S[cands.index(o)] - S, np.zeros(len(S)))
        assert_close(a.area, b.area, np.float32)
    # the observations but the second of the planted pair: consistent, one exact region
    keep = list(range(9))
    pooled, _, _, pooled_names = batch.pool(
        [rows[i] for i in keep], dtype="float32", search=SEARCH, points=False
    )
    assert pooled_names == tuple(f"s{i:02d}" for i in keep)
    single = jr.inverse.consistent_region(
        scenes=[jr.inverse.Scene(full[i], observed[i], names[i]) for i in keep],
        dtype="float32",
        **SEARCH,
    )
    assert single.consistent and pooled.consistent and single.exact_area > 0
    assert_close(pooled.exact_area, single.exact_area, np.float32)
    assert_close(
        np.sort(pooled.exact_vertices, axis=0), np.sort(single.exact_vertices, axis=0), np.float32
    )
    for i in keep:  # the weight the choices were made at satisfies every pooled constraint
        kept = np.asarray(rows[i]["kept_scores"])
        assert np.all((kept[rows[i]["observed_kept"]] - kept) @ np.asarray(W_TRUE) >= 0)


# ------------------------------------------------------------------------------ fast paths


def _same_scenario(a, b) -> None:
    """Bit-for-bit equal leaves, one structure, the same static fields."""
    leaves_a, tree_a = jax.tree_util.tree_flatten(a)
    leaves_b, tree_b = jax.tree_util.tree_flatten(b)
    assert tree_a == tree_b
    assert (a.observed, a.origin, a.road.window) == (b.observed, b.origin, b.road.window)
    for x, y in zip(leaves_a, leaves_b, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


def _real_scene(example_path) -> dict:
    return json.loads((example_path.parent / "real_scene.json").read_text())


def test_fast_build_equals_scenario_from_dict(collection, example_path, dtype):
    from jaxreasons.batch._build import _fast, build

    rng = np.random.default_rng(11)
    with_heading = scene_dict(rng, 7, 9)
    for c in with_heading["candidates"].values():
        c["heading"] = np.linspace(0.0, 0.2, 9).tolist()
    still = scene_dict(rng, 4, 9)  # one candidate that never moves: an error either way
    still["candidates"]["c2"] = {"x": [1.0] * 9, "y": [-1.75] * 9}
    flagged = scene_dict(rng, 4, 9)  # a bool where a number belongs
    flagged["candidates"]["c1"]["x"][3] = True
    far = scene_dict(rng, 4, 9)  # fits float64, not float32
    far["candidates"]["c3"]["y"][2] = 1e39
    real = _real_scene(example_path)
    plain_real = {k: v for k, v in real.items() if k not in ("agents", "weights")}
    for c in plain_real["candidates"].values():
        c.pop("metadata", None)
    files = sorted(collection.glob("s0*.json"))[:3]
    scenes = [json.loads(f.read_text()) for f in files]
    for data in [*scenes, with_heading, still, flagged, far, real, plain_real]:
        try:
            expected = jr.io.scenario_from_dict(data, source="src", dtype=dtype)
        except jr.InputError as err:
            with pytest.raises(jr.InputError) as got:
                build(data, "src", dtype)
            assert str(got.value) == str(err)
            continue
        _same_scenario(build(data, "src", dtype), expected)
    for data in [*scenes, with_heading, plain_real]:  # the fast way was taken, not the full
        assert _fast(data, np.dtype(dtype)) is not None


def test_parse_scene_reads_what_parse_json_reads():
    from jaxreasons.batch._collection import parse_scene
    from jaxreasons.io._json import parse_json

    deep = "[" * 70 + "]" * 70
    texts = [
        '{"a": [1, 2.5, -3e2], "b": {"c": [[1, 2], [3, 4]]}, "d": [true, null, "x"]}',
        '{"a": [1, 2, 1e400]}',
        '{"a": -1e999}',
        '{"a": [[1, 2], [3, {"b": 1' + "0" * 400 + ".0}]]}",
        '{"a": 1, "a": 2}',
        '{"a": NaN}',
        '{"a": [1e308, 1e308]}',  # finite entries whose sum overflows: still read
        deep,
        '{"a": [1, 2',
        "[1, 2]",
    ]
    for text in texts:
        try:
            expected = parse_json(text, "src")
        except jr.InputError as err:
            with pytest.raises(jr.InputError) as got:
                parse_scene(text, "src")
            assert str(got.value) == str(err)
            continue
        assert parse_scene(text, "src") == expected


def _cut_steps(data: dict, steps: int) -> dict:
    """``data`` (format 2) with every trajectory cut to its first ``steps`` steps."""
    out = json.loads(json.dumps(data))
    for group in ("candidates", "entities"):
        for item in out[group].values():
            for key, value in item.items():
                if isinstance(value, list):
                    item[key] = value[:steps]
    return out


def test_format2_buckets_pad_steps_and_ignore_road_user_names(example_path):
    """Format 2's default agents are causal: scenes of other T and other road-user names
    share one bucket, padded in K and T, and equal per-scene ``evaluate``."""
    from jaxreasons.batch._buckets import bucket_of

    real = _real_scene(example_path)
    base = {k: v for k, v in real.items() if k not in ("agents", "weights")}
    steps = len(next(iter(base["candidates"].values()))["x"])
    renamed = _cut_steps(base, steps - 5)
    rename = {name: f"road_user_{i}" for i, name in enumerate(renamed["entities"])}
    renamed["entities"] = {rename[n]: e for n, e in renamed["entities"].items()}
    follow = renamed["initial"]["t_follow"]
    renamed["initial"]["t_follow"] = {rename[n]: v for n, v in follow.items()}
    del renamed["candidates"][next(n for n in renamed["candidates"] if n != base["observed"])]
    scenes = [jr.io.scenario_from_dict(d) for d in (base, renamed)]
    # the search window is sized on each scene's own candidates (fewer and shorter here); any
    # window gives the exhaustive margins, so the renamed scene takes the base's
    road = dataclasses.replace(scenes[1].road, window=scenes[0].road.window)
    scenes[1] = dataclasses.replace(scenes[1], road=road)
    assert scenes[0].entities.names != scenes[1].entities.names
    buckets = [bucket_of(s)[0] for s in scenes]
    assert buckets[0] == buckets[1]
    assert buckets[0].num_steps == padded_size(steps) > steps
    settings = batch.Settings(radius=False)
    _check_against_evaluate(
        scenes, batch.evaluate_scenarios(scenes, settings), settings, np.float32
    )
    # a reason that reads the speed's derivatives keeps T exact
    assert bucket_of(jr.io.scenario_from_dict(real))[0].num_steps == steps
