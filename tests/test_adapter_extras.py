"""The optional extras: missing ones are named in one line (exit 2), never imported eagerly."""

import subprocess
import sys

import pytest

from jaxreasons import InputError
from jaxreasons.adapters._extras import require
from jaxreasons.cli import main


@pytest.mark.parametrize(
    "extra, package", [("commonroad", "commonroad-io"), ("frenetix", "frenetix")]
)
def test_missing_extra_names_the_install(monkeypatch, extra, package):
    monkeypatch.setitem(sys.modules, extra, None)  # makes `import extra` fail
    with pytest.raises(InputError) as err:
        require(extra)
    assert err.value.field == package
    assert f'pip install "jaxreasons[{extra}]"' in str(err.value)


def test_cli_without_commonroad(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "commonroad", None)
    scenario = tmp_path / "s.xml"
    scenario.write_text("<commonRoad/>")
    out = tmp_path / "scene.json"
    rc = main(
        ["convert", "commonroad", str(scenario), "--ego", "1", "--at", "0", "--out", str(out)]
    )
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists() and err.count("\n") == 1
    assert err == (
        'jaxreasons convert: error: commonroad-io: expected the "commonroad" extra: '
        'pip install "jaxreasons[commonroad]", got not installed\n'
    )


def test_importing_jaxreasons_loads_no_extra():
    code = (
        "import sys, jaxreasons, jaxreasons.adapters, jaxreasons.adapters.commonroad, "
        "jaxreasons.adapters.planner_log, jaxreasons.adapters.lattice, jaxreasons.cli; "
        "jaxreasons.cli.build_parser() if hasattr(jaxreasons.cli, 'build_parser') else None; "
        "print(*(sys.modules.get(m) is not None for m in ('commonroad', 'frenetix')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["False", "False"]
