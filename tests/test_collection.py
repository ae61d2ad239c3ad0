"""Packed scene collections (jaxreasons.batch.pack_collection, `jaxreasons batch pack`, the
`.parquet` collections that `batch evaluate` reads).

References: the scene objects as parsed from their JSON files (the round trip must give them
back exactly, and the scenarios built from both must be equal bit for bit); `batch evaluate`
of the same scenes as a folder (the same rows); an uninterrupted run (a resumed one must
write the same table). Scenes: every shipped scene and seeded random format-2 steps, two
shape buckets.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

import jaxreasons as jr
from benchmarks.workloads._planner_step import planner_step_dict
from jaxreasons.batch import Collection, evaluate_collection, pack_collection
from jaxreasons.batch._build import build
from jaxreasons.cli import main

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

SHIPPED = sorted((Path(jr.__file__).parent / "data").glob("*.json"))


def _random_scenes(rng: np.random.Generator) -> dict[str, dict]:
    out = {}
    for i in range(6):
        k = int(rng.integers(5, 12))
        scene = planner_step_dict(seed=int(rng.integers(1 << 30)), K=k, T=12, Q=3, vertices=30)
        scene["observed"] = sorted(scene["candidates"])[i % k]
        scene["metadata"] = {"decision_time": 0.1 * i}
        drop = [(), ("heading",), ("v", "a"), ("heading", "v", "a"), (), ("a", "v")][i]
        for c in scene["candidates"].values():
            for key in drop:
                del c[key]
        out[f"random_{i}"] = scene
    odd = planner_step_dict(seed=5, K=6, T=12, Q=2, vertices=30)
    odd["candidates"]["s0001"]["metadata"] = {"cost": 1.5}  # kept whole in the JSON column
    out["with_metadata"] = odd
    ints = planner_step_dict(seed=6, K=6, T=12, Q=2, vertices=30)
    ints["candidates"]["s0002"]["x"] = [int(round(v)) for v in ints["candidates"]["s0002"]["x"]]
    out["integer_values"] = ints
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("scenes") / "scenes"
    root.mkdir()
    for path in SHIPPED:
        shutil.copy(path, root / path.name)
    for name, scene in _random_scenes(np.random.default_rng(7)).items():
        (root / f"{name}.json").write_text(json.dumps(scene))
    return root


@pytest.fixture(scope="module")
def packed(folder) -> Path:
    out = folder.parent / "scenes.parquet"
    assert pack_collection(folder, out, rows_per_group=4) == len(list(folder.glob("*.json")))
    return out


def _same_scenario(a, b) -> None:
    leaves_a, tree_a = jax.tree_util.tree_flatten(a)
    leaves_b, tree_b = jax.tree_util.tree_flatten(b)
    assert tree_a == tree_b
    assert (a.observed, a.origin, a.road.window) == (b.observed, b.origin, b.road.window)
    for x, y in zip(leaves_a, leaves_b, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


def test_round_trip_is_exact(folder, packed):
    original = list(Collection(folder))
    back = list(Collection(packed))
    assert len(Collection(packed)) == len(original) == len(back)
    for a, b in zip(original, back, strict=True):
        assert (a.index, a.name, a.time, a.observed) == (b.index, b.name, b.time, b.observed)
        assert b.error is None
        assert b.data == a.data and a.data == b.data
        if "candidates" in b.data:
            plain = dict(b.data, candidates=dict(b.data["candidates"].items()))
            assert json.dumps(plain) == json.dumps(a.data)  # the same text, key order too
        _same_scenario(jr.io.scenario_from_dict(b.data), jr.io.scenario_from_dict(a.data))
        _same_scenario(build(b.data, b.source, np.float32), build(a.data, a.source, np.float32))
    kinds = {r.name: type(r.data["candidates"]).__name__ for r in back}
    assert all(kinds[f"random_{i}"] == "CandidateColumns" for i in range(6))
    assert kinds["example"] == "CandidateColumns"
    with_metadata = next(r for r in back if r.name == "with_metadata")
    assert type(with_metadata.data["candidates"]) is dict
    integers = next(r for r in back if r.name == "integer_values")
    assert type(integers.data["candidates"]) is dict
    again = packed.parent / "again.parquet"  # packed -> packed: the same table
    pack_collection(packed, again, rows_per_group=4)
    assert pq.read_table(again).equals(pq.read_table(packed))


def test_jsonl_envelopes_pack_like_the_folder(folder, packed, tmp_path):
    lines = tmp_path / "scenes.jsonl"
    with open(lines, "w") as handle:
        for record in Collection(folder):
            envelope = {"name": record.name, "scene": record.data}
            if record.time is not None:
                envelope["time"] = record.time
            if record.observed is not None:
                envelope["observed"] = record.observed
            handle.write(json.dumps(envelope) + "\n")
    out = tmp_path / "lines.parquet"
    assert main(["batch", "pack", str(lines), "--out", str(out)]) == 0
    for a, b in zip(Collection(out), Collection(packed), strict=True):
        assert (a.name, a.time, a.observed) == (b.name, b.time, b.observed)
        assert a.data == b.data


def _tampered(packed: Path, tmp_path: Path, edit) -> Path:
    table = pq.read_table(packed)
    columns = {name: table.column(name).to_pylist() for name in table.column_names}
    edit(columns)
    out = tmp_path / "bad.parquet"
    pq.write_table(pa.table(columns, schema=table.schema), out)
    return out


def _row(columns, name: str) -> int:
    return columns["name"].index(name)


def _nan(columns):
    j = _row(columns, "random_1")
    columns["x"][j][13] = float("nan")


def _short(columns):
    j = _row(columns, "random_2")
    columns["y"][j] = columns["y"][j][:-3]


def _no_x(columns):
    columns["x"][_row(columns, "random_3")] = None


def _bad_json(columns):
    j = _row(columns, "random_4")
    columns["scene"][j] = columns["scene"][j][:-2]


def _bool_dt(columns):
    j = _row(columns, "random_5")
    scene = json.loads(columns["scene"][j])
    scene["dt"] = -0.1
    columns["scene"][j] = json.dumps(scene)


def _far(columns):
    j = _row(columns, "random_0")
    columns["x"][j][20] = 1e30


@pytest.mark.parametrize(
    "edit, scene, field",
    [
        (_nan, "random_1", "candidates.s0001.x: expected finite numbers"),
        (_short, "random_2", "candidates.y: expected "),
        (_no_x, "random_3", "candidates.x: expected "),
        (_bad_json, "random_4", "scene: expected valid JSON"),
        (_bool_dt, "random_5", "dt: expected a number > 0"),
        (_far, "random_0", "candidates.s0001"),
    ],
)
def test_bad_rows_are_named_by_scene_and_field(packed, tmp_path, edit, scene, field):
    bad = _tampered(packed, tmp_path, edit)
    records = {r.name: r for r in Collection(bad)}
    record = records[scene]
    message = record.error
    if message is None:
        with pytest.raises(jr.InputError) as err:
            build(record.data, record.source, np.float32)
        message = str(err.value)
    assert f"bad.parquet[{scene}]: " in message and field in message, message
    assert "\n" not in message
    assert all(r.error is None for n, r in records.items() if n != scene)


def test_packed_window_is_the_one_the_builder_sizes_and_older_files_size_it(
    folder, packed, tmp_path
):
    # Packing stores each scene's road search window; reading uses it. A file packed before
    # the column existed (no column) or a null entry has it sized when the scene is built.
    table = pq.read_table(packed)
    windows = dict(zip(table.column("name").to_pylist(), table.column("search_window").to_pylist()))
    columnar = [n for n, c in zip(windows, table.column("candidate_names").to_pylist()) if c]
    assert {"random_0", "random_3", "example"} <= set(columnar)
    for name in windows:
        data = json.loads((folder / f"{name}.json").read_text())
        want = build(data, "", np.float64).road.window if name in columnar else None
        assert windows[name] == want, name
    assert any(windows.values())
    older = tmp_path / "older.parquet"
    pq.write_table(table.drop(["search_window"]), older)
    for a, b in zip(Collection(older), Collection(packed), strict=True):
        assert a.error is None and a.data == b.data
        if type(b.data["candidates"]).__name__ == "CandidateColumns":
            assert a.data["candidates"].window is None
        _same_scenario(build(a.data, a.source, np.float32), build(b.data, b.source, np.float32))
    bad = _tampered(packed, tmp_path, lambda c: c["search_window"].__setitem__(0, -1))
    first = next(iter(Collection(bad)))
    assert "search_window: expected an integer >= 0" in first.error


def test_a_stale_packed_window_changes_no_answer(small, evaluated, tmp_path):
    # The window only places the kernel's search, which proves each answer and searches every
    # segment where one is not: a packed window too wide, or too narrow to prove, gives the
    # same table.
    packed = small[1]
    table = pq.read_table(packed)
    stale = [
        None if w is None else (8 if w == 1 else 1)
        for w in table.column("search_window").to_pylist()
    ]
    assert stale != table.column("search_window").to_pylist()
    edited = table.set_column(
        table.column_names.index("search_window"), "search_window", pa.array(stale, pa.int32())
    )
    path = tmp_path / "stale.parquet"
    pq.write_table(edited, path)
    out = tmp_path / "stale-out.parquet"
    assert evaluate_collection(path, out, block_size=5).failed == []
    got, want = pq.read_table(out), pq.read_table(evaluated[1])
    for name in want.column_names:
        if name != "source":
            assert got.column(name).equals(want.column(name)), name


def test_a_table_that_is_not_a_collection_is_refused(tmp_path):
    other = tmp_path / "results.parquet"
    pq.write_table(pa.table({"index": [1]}), other)
    with pytest.raises(jr.InputError, match="packed scene collection"):
        list(Collection(other))


@pytest.fixture(scope="module")
def small(folder) -> tuple[Path, Path]:
    """The seeded scenes only (four shape buckets): a folder and its packed collection."""
    root = folder.parent / "small"
    root.mkdir()
    for path in folder.glob("*.json"):
        if path.stem not in ("example", "real_scene"):
            shutil.copy(path, root / path.name)
    out = folder.parent / "small.parquet"
    pack_collection(root, out)
    return root, out


@pytest.fixture(scope="module")
def evaluated(small):
    root, packed = small
    out_folder = root.parent / "from_folder.parquet"
    out_packed = root.parent / "from_packed.parquet"
    evaluate_collection(root, out_folder, block_size=5)
    summary = evaluate_collection(packed, out_packed, block_size=5)
    return pq.read_table(out_folder), out_packed, summary


def test_batch_from_packed_equals_from_folder(evaluated):
    from_folder, out_packed, summary = evaluated
    from_packed = pq.read_table(out_packed)
    assert summary.failed == [] and from_packed.num_rows == from_folder.num_rows
    for name in from_folder.column_names:
        if name != "source":
            assert from_packed.column(name).equals(from_folder.column(name)), name


def test_batch_rows_match_evaluate(folder, evaluated):
    rows = {r["scene"]: r for r in evaluated[0].to_pylist()}
    for name in ("random_0", "random_3"):  # 29-segment lines: the bucketed road search
        scenario = jr.io.scenario_from_dict(json.loads((folder / f"{name}.json").read_text()))
        result = jr.evaluate(scenario)
        np.testing.assert_allclose(
            rows[name]["agent_scores"], np.asarray(result.agent_scores, np.float64), rtol=2e-6
        )
        assert rows[name]["selected"] == result.selected


def test_resumed_batch_equals_uninterrupted(small, evaluated, tmp_path):
    packed = small[1]
    out = tmp_path / "resumed.parquet"

    class Stop(Exception):
        pass

    def stop_after_first(done, total):
        if done >= 5:
            raise Stop

    with pytest.raises(Stop):
        evaluate_collection(packed, out, block_size=5, progress=stop_after_first)
    assert not out.exists() and list((tmp_path / "resumed.parquet.parts").iterdir())
    summary = evaluate_collection(packed, out, block_size=5)
    assert summary.already == 5
    assert pq.read_table(out).equals(pq.read_table(evaluated[1]))


def test_convert_planner_log_into_a_collection(tmp_path, capsys):
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from test_adapter_commonroad import write
    from test_adapter_planner_log import DATA, road_scenario

    sc, _ = road_scenario()
    xml = write(sc, tmp_path / "road.xml")
    base = ["convert", "commonroad", str(xml), "--planner-log", str(DATA / "trajectories.csv")]
    assert main([*base, "--out", str(tmp_path / "steps")]) == 0
    assert main([*base, "--out", str(tmp_path / "steps.parquet")]) == 0
    assert "2 scenes packed" in capsys.readouterr().out
    folder = list(Collection(tmp_path / "steps"))
    packed = list(Collection(tmp_path / "steps.parquet"))
    assert [r.name for r in packed] == ["step_0000", "step_0001"]
    for a, b in zip(folder, packed, strict=True):
        assert (a.name, a.time, a.observed, b.error) == (b.name, b.time, b.observed, None)
        assert a.data == b.data


def test_batch_inverse_from_packed_equals_from_folder(small, tmp_path):
    from jaxreasons.batch import inverse_collection

    root, packed = small
    inverse_collection(root, tmp_path / "folder")
    inverse_collection(packed, tmp_path / "packed")
    a = json.loads((tmp_path / "folder" / "inverse.json").read_text())
    b = json.loads((tmp_path / "packed" / "inverse.json").read_text())
    assert {k: v for k, v in a.items() if k != "collection"} == {
        k: v for k, v in b.items() if k != "collection"
    }
    constraints = [
        pq.read_table(tmp_path / folder / "constraints.parquet") for folder in ("folder", "packed")
    ]
    for name in constraints[0].column_names:
        if name != "source":
            assert constraints[0].column(name).equals(constraints[1].column(name)), name
