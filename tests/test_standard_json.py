"""Every JSON the project writes is standard JSON: a NaN or infinity in a report is written as
``null``, never as the ``NaN``/``Infinity`` literals that strict parsers refuse."""

from __future__ import annotations

import json
import math

import numpy as np

from jaxreasons.cli import main
from jaxreasons.inverse._region import ConsistentRegion


def _strict_loads(text):
    def refuse(name):
        raise AssertionError(f"non-standard JSON literal {name}")

    return json.loads(text, parse_constant=refuse)


def _with_non_finite(monkeypatch):
    original = ConsistentRegion.to_dict

    def to_dict(self, *args, **kwargs):
        d = original(self, *args, **kwargs)
        d["probe"] = [math.nan, math.inf, -math.inf, np.float32("nan"), 0.5]
        return d

    monkeypatch.setattr(ConsistentRegion, "to_dict", to_dict)


def test_inverse_report_with_nan_is_strict_json(tmp_path, capsys, monkeypatch):
    _with_non_finite(monkeypatch)
    csv = tmp_path / "scores.csv"
    csv.write_text(
        "candidate,policymaker,driver,cyclist\n"
        "A,0.9,0.2,0.5\nB,0.3,0.9,0.4\nC,0.5,0.5,0.9\nD,0.2,0.2,0.2\n"
    )
    out = tmp_path / "inv"
    args = ["inverse", "--scores", str(csv), "--observed", "B", "--resolution", "20"]
    rc = main([*args, "--no-figure", "--json", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    written = (out / "inverse.json").read_text(encoding="utf-8")
    for text in (printed, written):
        data = _strict_loads(text)
        assert data["region"]["probe"] == [None, None, None, None, 0.5]
        assert data["region"]["agent_names"] == ["policymaker", "driver", "cyclist"]


def test_inverse_report_api_with_nan_is_strict_json(tmp_path, monkeypatch):
    import jaxreasons as jr

    _with_non_finite(monkeypatch)
    S = np.array([[0.9, 0.2, 0.5], [0.3, 0.9, 0.4], [0.5, 0.5, 0.9]])
    report = jr.inverse.inverse_report(S, 1, out_dir=tmp_path / "o", resolution=20, figure=False)
    data = _strict_loads(report.paths["json"].read_text(encoding="utf-8"))
    assert data["region"]["probe"] == [None, None, None, None, 0.5]
