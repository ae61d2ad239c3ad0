"""Sweep definitions (TOML, docs/sweep-format.md): parsing and checking, apart from running.

:func:`read_sweep_definition` turns a file into a :class:`SweepDefinition` whose every field
has its exact type and range; nothing is computed and nothing large is allocated (a parameter
axis keeps ``start``, ``stop``, ``num`` until :meth:`AxisSpec.values` is asked for, so a size
can be refused before it is built). :func:`load_scores` then reads the ``[scores]`` source and
:func:`resolve_options` checks what depends on the number of agents. The size preflight
(memory and time estimates) is :mod:`jaxreasons.io._sweep_plan`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.io._json import decode_utf8, parse_toml, read_input_bytes

TOP_KEYS = {"title", "kind", "scores", "weights", "parameters", "output"}
SCORES_KEYS = {"scenario", "matrix", "file", "candidates", "agents", "phi", "discount"}
WEIGHTS_KEYS = {
    "divisions",
    "samples",
    "seed",
    "balance_variant",
    "w_star",
    "tie_tol",
    "chunk_size",
    "acceptability_samples",
    "regions",
}
PARAMETERS_KEYS = {"axis", "weights", "balance_variant", "w_star", "tie_tol", "regions"}
AXIS_KEYS = {"name", "start", "stop", "num", "values"}
OUTPUT_KEYS = {"figures", "points_csv", "dpi"}
KINDS = ("weights", "parameters")
PHI_NAMES = ("mean", "min", "discounted", "trapezoid")
#: Largest seed (jax.random keys take 32-bit seeds without loss on every backend).
MAX_SEED = 2**32 - 1
#: Largest figure resolution (a 6.4 x 4.8 in figure at 1200 dpi is 44 megapixels).
MAX_DPI = 1200


@dataclass(frozen=True)
class AxisSpec:
    """One parameter axis: ``values`` given, or ``num`` points from ``start`` to ``stop``."""

    name: str
    given: tuple[float, ...] | None
    start: float | None
    stop: float | None
    num: int

    def values(self) -> np.ndarray:
        """The axis values (float64), built only when asked for."""
        if self.given is not None:
            return np.array(self.given)
        return np.linspace(float(self.start or 0.0), float(self.stop or 0.0), self.num)


@dataclass(frozen=True)
class WeightsSpec:
    """The ``[weights]`` table (kind = "weights")."""

    divisions: int | None
    samples: int | None
    seed: int
    balance_variant: str
    w_star: Any
    tie_tol: float | None
    chunk_size: int
    acceptability_samples: int
    regions: bool


@dataclass(frozen=True)
class ParametersSpec:
    """The ``[parameters]`` table (kind = "parameters")."""

    axes: tuple[AxisSpec, ...]
    weights: Any
    balance_variant: str
    w_star: Any
    tie_tol: float | None
    regions: bool

    @property
    def grid_points(self) -> int:
        size = 1
        for axis in self.axes:
            size *= axis.num
        return size


@dataclass(frozen=True)
class ScoresSpec:
    """The ``[scores]`` table: exactly one of ``scenario``, ``matrix``, ``file``."""

    source: str
    scenario: str | None
    matrix: np.ndarray | None
    file: str | None
    candidates: tuple[str, ...] | None
    agents: tuple[str, ...] | None
    phi: str | None
    discount: float | None


@dataclass(frozen=True)
class OutputSpec:
    figures: bool
    points_csv: bool
    dpi: int


@dataclass(frozen=True)
class SweepDefinition:
    """A checked sweep definition; ``base`` is the folder relative paths start from."""

    source: str
    base: Path
    title: str | None
    kind: str
    scores: ScoresSpec
    weights: WeightsSpec | None
    parameters: ParametersSpec | None
    output: OutputSpec


@dataclass(frozen=True)
class LoadedScores:
    """The ``(K, n)`` scores of a sweep and their names; ``scenario`` for a scenario source."""

    scores: np.ndarray
    candidates: tuple[str, ...]
    agents: tuple[str, ...]
    scenario: Any
    score_kwargs: dict[str, Any]


def weights_section(defn: SweepDefinition) -> WeightsSpec:
    """The ``[weights]`` table of a weight map; ``InputError`` naming ``kind`` otherwise."""
    if defn.weights is None:
        raise InputError("kind", '"weights" for a weight map', repr(defn.kind))
    return defn.weights


def parameters_section(defn: SweepDefinition) -> ParametersSpec:
    """The ``[parameters]`` table of a parameter map; ``InputError`` naming ``kind`` otherwise."""
    if defn.parameters is None:
        raise InputError("kind", '"parameters" for a parameter map', repr(defn.kind))
    return defn.parameters


def _table(data: Any, field: str, allowed: set[str]) -> dict:
    if not isinstance(data, dict):
        raise InputError(field or "FILE", "a table", check._kind(data))
    check.keys(data, field, allowed)
    return data


def _variant(section: dict, field: str) -> str:
    return check.balance_variant(
        section.get("balance_variant", "formula"), f"{field}.balance_variant"
    )


def _tie_tol(section: dict, field: str) -> float | None:
    if "tie_tol" not in section:
        return None
    return check.number(section["tie_tol"], f"{field}.tie_tol", minimum=0.0, maximum=1.0)


def _w_star(section: dict, field: str) -> Any:
    if "w_star" not in section:
        return None
    return tuple(check.array(section["w_star"], f"{field}.w_star", ndim=1))


def _scores_spec(data: Any) -> ScoresSpec:
    spec = _table(data, "scores", SCORES_KEYS)
    sources = [k for k in ("scenario", "matrix", "file") if k in spec]
    if len(sources) != 1:
        raise InputError(
            "scores", "exactly one of scenario, matrix, file", ", ".join(sources) or "none"
        )
    source = sources[0]
    scenario = matrix = file = None
    phi = discount = None
    if source == "scenario":
        for key in ("candidates", "agents"):
            if key in spec:
                raise InputError(f"scores.{key}", "no names with a scenario (it names its own)")
        scenario = check.string(spec["scenario"], "scores.scenario")
        if "phi" in spec:
            phi = check.string(spec["phi"], "scores.phi", choices=PHI_NAMES)
        if "discount" in spec:
            discount = check.number(spec["discount"], "scores.discount", minimum=0.0, maximum=1.0)
            if discount == 0.0:
                raise InputError("scores.discount", "a number in (0, 1]", "0.0")
    else:
        for key in ("phi", "discount"):
            if key in spec:
                raise InputError(f"scores.{key}", "phi/discount only with a scenario source")
        if source == "matrix":
            matrix = check.score_matrix(spec["matrix"], "scores.matrix")
        else:
            file = check.string(spec["file"], "scores.file")
    cands = agents = None
    if "candidates" in spec:
        cands = check.names(
            spec["candidates"], "scores.candidates", None if matrix is None else matrix.shape[0]
        )
    if "agents" in spec:
        agents = check.names(
            spec["agents"], "scores.agents", None if matrix is None else matrix.shape[1]
        )
    return ScoresSpec(source, scenario, matrix, file, cands, agents, phi, discount)


def _weights_spec(data: Any) -> WeightsSpec:
    section = _table(data, "weights", WEIGHTS_KEYS)
    if ("divisions" in section) == ("samples" in section):
        raise InputError("weights", "exactly one of divisions (lattice) or samples (Dirichlet)")
    divisions = samples = None
    if "divisions" in section:
        divisions = check.integer(section["divisions"], "weights.divisions", 1)
    else:
        samples = check.integer(section["samples"], "weights.samples", 1)
    return WeightsSpec(
        divisions=divisions,
        samples=samples,
        seed=check.integer(section.get("seed", 0), "weights.seed", 0, MAX_SEED - 1),
        balance_variant=_variant(section, "weights"),
        w_star=_w_star(section, "weights"),
        tie_tol=_tie_tol(section, "weights"),
        chunk_size=check.integer(section.get("chunk_size", 8192), "weights.chunk_size", 1),
        acceptability_samples=check.integer(
            section.get("acceptability_samples", 10000), "weights.acceptability_samples", 0
        ),
        regions=check.boolean(section.get("regions", True), "weights.regions"),
    )


def _axis_spec(data: Any, field: str) -> AxisSpec:
    from jaxreasons.engine._types import PARAMETER_NAMES, POSITIVE_PARAMETERS

    axis = _table(data, field, AXIS_KEYS)
    name = check.string(axis.get("name"), f"{field}.name", choices=PARAMETER_NAMES)
    # the rule of check_parameters: the comfort bounds (which divide) > 0, the rest >= 0
    sign = dict(positive=True) if name in POSITIVE_PARAMETERS else dict(nonnegative=True)
    if "values" in axis:
        if any(k in axis for k in ("start", "stop", "num")):
            raise InputError(field, "either values or start/stop/num, not both")
        values = check.array(axis["values"], f"{field}.values", ndim=1)
        for i, v in enumerate(values.tolist()):
            check.number(v, f"{field}.values[{i}]", **sign)
        return AxisSpec(name, tuple(values.tolist()), None, None, len(values))
    for key in ("start", "stop", "num"):
        if key not in axis:
            raise InputError(f"{field}.{key}", "a value (or give values = [...])", "nothing")
    start = check.number(axis["start"], f"{field}.start", **sign)
    stop = check.number(axis["stop"], f"{field}.stop", **sign)
    num = check.integer(axis["num"], f"{field}.num", 1)
    return AxisSpec(name, None, start, stop, num)


def _parameters_spec(data: Any) -> ParametersSpec:
    section = _table(data, "parameters", PARAMETERS_KEYS)
    axes_cfg = section.get("axis")
    if not isinstance(axes_cfg, list) or not 1 <= len(axes_cfg) <= 2:
        raise InputError(
            "parameters.axis", "one or two [[parameters.axis]] tables", check._kind(axes_cfg)
        )
    axes = tuple(_axis_spec(a, f"parameters.axis[{i}]") for i, a in enumerate(axes_cfg))
    if len({a.name for a in axes}) != len(axes):
        raise InputError(
            "parameters.axis[1].name", "a parameter other than axis[0]'s", check.plain(axes[1].name)
        )
    weights = None
    if "weights" in section:
        weights = tuple(check.array(section["weights"], "parameters.weights", ndim=1))
    return ParametersSpec(
        axes,
        weights,
        _variant(section, "parameters"),
        _w_star(section, "parameters"),
        _tie_tol(section, "parameters"),
        check.boolean(section.get("regions", True), "parameters.regions"),
    )


def parse_sweep_definition(
    text: str, source: str = "FILE", base: str | os.PathLike = "."
) -> SweepDefinition:
    """Check a sweep definition's TOML text; ``source`` names the file in decode errors."""
    data = parse_toml(text, source)
    if not data:
        raise InputError(source, "a sweep definition (kind, scores, ...)", "an empty TOML file")
    _table(data, "", TOP_KEYS)
    kind = check.string(data.get("kind"), "kind", choices=KINDS)
    if "scores" not in data:
        raise InputError("scores", "a [scores] table (scenario, matrix or file)", "nothing")
    other = "parameters" if kind == "weights" else "weights"
    if other in data:
        raise InputError(other, f"no [{other}] table with kind = {kind!r}")
    title = None if "title" not in data else check.string(data["title"], "title", nonempty=False)
    output = _table(data.get("output", {}), "output", OUTPUT_KEYS)
    out = OutputSpec(
        check.boolean(output.get("figures", True), "output.figures"),
        check.boolean(output.get("points_csv", True), "output.points_csv"),
        check.integer(output.get("dpi", 150), "output.dpi", 10, MAX_DPI),
    )
    scores = _scores_spec(data["scores"])
    weights = _weights_spec(data.get("weights", {})) if kind == "weights" else None
    parameters = _parameters_spec(data.get("parameters", {})) if kind == "parameters" else None
    if kind == "parameters" and scores.source != "scenario":
        raise InputError(
            "scores.scenario",
            "a scenario source: a parameter map re-runs the "
            "reason kernels, which a fixed score matrix does not have",
        )
    return SweepDefinition(source, Path(base), title, kind, scores, weights, parameters, out)


def read_sweep_definition(path: str | os.PathLike) -> SweepDefinition:
    """Read and check a sweep definition file (UTF-8 TOML); relative paths start beside it."""
    path = Path(path)
    text = decode_utf8(read_input_bytes(path), str(path))
    return parse_sweep_definition(text, str(path), path.parent)


def builtin_scenario(name: str) -> Path:
    """The path of ``jaxreasons/data/NAME.json``; ``InputError`` listing the names otherwise."""
    root = resources.files("jaxreasons") / "data"
    path = root / f"{name}.json"
    if not name or "/" in name or not path.is_file():
        avail = sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".json"))
        raise InputError(
            "scores.scenario",
            "builtin:NAME with NAME one of " + ", ".join(avail),
            repr(f"builtin:{name}"),
        )
    return Path(str(path))


def scenario_path(defn: SweepDefinition) -> Path:
    """Where the scenario of a scenario source lies."""
    ref = defn.scores.scenario or ""
    if ref.startswith("builtin:"):
        return builtin_scenario(ref[len("builtin:") :])
    return defn.base / ref


def load_scores(defn: SweepDefinition) -> LoadedScores:
    """Read the ``[scores]`` source: a scenario (scored by ``agent_scores``), a matrix or a file."""
    spec = defn.scores
    if spec.source == "scenario":
        from jaxreasons.engine._kernels import agent_scores
        from jaxreasons.io._scenario_file import load_scenario

        scenario = load_scenario(scenario_path(defn))
        kwargs: dict[str, Any] = {}
        if spec.phi is not None:
            kwargs["phi"] = spec.phi
        if spec.discount is not None:
            kwargs["discount"] = spec.discount
        scores = np.asarray(agent_scores(scenario, **kwargs), np.float64)
        return LoadedScores(
            scores, tuple(scenario.candidate_names), tuple(scenario.agent_names), scenario, kwargs
        )
    if spec.matrix is not None:
        scores, table_cands, table_agents = spec.matrix, None, None
    else:
        from jaxreasons.io._scores import read_scores

        table = read_scores(defn.base / (spec.file or ""))
        scores, table_cands, table_agents = table.scores, table.candidates, table.agents
    k, n = scores.shape
    cands = spec.candidates if spec.candidates is not None else table_cands
    agents = spec.agents if spec.agents is not None else table_agents
    if cands is not None and len(cands) != k:
        raise InputError("scores.candidates", f"a list of {k} names", f"{len(cands)}")
    if agents is not None and len(agents) != n:
        raise InputError("scores.agents", f"a list of {n} names", f"{len(agents)}")
    return LoadedScores(
        scores,
        cands or tuple(f"T{a + 1}" for a in range(k)),
        agents or tuple(f"agent{i + 1}" for i in range(n)),
        None,
        {},
    )


def resolve_options(defn: SweepDefinition, n: int) -> dict[str, Any]:
    """``balance_variant``, ``w_star``, ``tie_tol`` for the sweep functions, checked for ``n``."""
    section: WeightsSpec | ParametersSpec = (
        weights_section(defn) if defn.kind == "weights" else parameters_section(defn)
    )
    field = defn.kind
    out: dict[str, Any] = {"balance_variant": section.balance_variant}
    if section.w_star is not None:
        out["w_star"] = check.w_star(list(section.w_star), n, f"{field}.w_star")
    if section.tie_tol is not None:
        out["tie_tol"] = section.tie_tol
    return out


def parameter_weights(defn: SweepDefinition, agents: tuple[str, ...]) -> np.ndarray | None:
    """The fixed weights of a parameter map, checked against the agents (or ``None``)."""
    weights = parameters_section(defn).weights
    if weights is None:
        return None
    return check.simplex_weights(list(weights), agents, "parameters.weights")
