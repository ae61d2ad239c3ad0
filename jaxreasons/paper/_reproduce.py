r"""The paper's overtaking experiment end to end, and its report.

:func:`reproduce` builds the scenario (:func:`jaxreasons.scenarios.overtaking`), runs the
history and the 0.7 trigger, generates T1-T4 from the trigger state, evaluates them at equal
weights, sweeps a dense simplex lattice, computes the exact winner regions, and checks each of
the paper's claims. :func:`write_report` writes ``report.md``, ``report.json`` and every
figure (PNG and PDF) into a folder.

Nothing here is tuned to a claim: the scenario's values are the documented defaults of
:class:`jaxreasons.scenarios.OvertakingConfig`, and each claim is tested by a rule fixed in
advance (:mod:`jaxreasons.paper._claims`). The result type is in
:mod:`jaxreasons.paper._result`, the text of ``report.md`` in :mod:`jaxreasons.paper._report`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons.io import _atomic as _files
from jaxreasons.paper._claims import (
    B_POINT,
    B_REPORTED_PAPER,
    OTHER_INTENSITIES,
    STRONG_WEIGHT,
    paper_claims,
    strong_point,
)
from jaxreasons.paper._report import report_markdown
from jaxreasons.paper._result import Reproduction

DEFAULT_DIVISIONS = 300
#: The preset of the search's setting (the values of ``claims_fitted.json``).
FITTED_PRESET = "claims-fitted"
PRESETS = ("paper", "authors-code", FITTED_PRESET)


def fitted_document() -> dict[str, Any]:
    """``claims_fitted.json``: the search's setting, its fragility and sensitivities."""
    import json

    from jaxreasons.paper.search import FITTED_PATH

    return json.loads(FITTED_PATH.read_text())


def fitted_overrides() -> dict[str, Any]:
    """The :func:`jaxreasons.scenarios.overtaking` keywords of the ``claims-fitted`` preset."""
    from jaxreasons._errors import InputError
    from jaxreasons.paper import _space as sp

    doc = fitted_document()
    values = doc["search"]["values"]
    if values is None:
        raise InputError("preset", "a preset with values", "the search found no setting")
    return sp.overrides([values[k] for k in sp.NAMES])


def reproduce(
    preset: str = "paper", *, divisions: int = DEFAULT_DIVISIONS, **overrides: Any
) -> Reproduction:
    r"""Run the whole experiment.

    **Arguments:**

    - ``preset``: ``"paper"`` or ``"authors-code"`` (see :func:`jaxreasons.scenarios.overtaking`),
      or ``"claims-fitted"``: the ``"paper"`` preset with the values of
      ``jaxreasons/paper/claims_fitted.json``, the setting nearest the defaults under which
      every claim holds that the search found (``python -m jaxreasons.paper.search``;
      docs/overtaking.md).
    - ``divisions``: simplex lattice resolution of the dense sweep, $N$ (spacing $1/N$;
      300 gives 45,451 points against the authors' 1,326 at $N = 50$).
    - ``overrides``: fields of :class:`jaxreasons.scenarios.OvertakingConfig` (with
      ``"claims-fitted"``, ``parameters`` updates the fitted reason parameters).

    **Returns:** :class:`Reproduction`.
    """
    import jax.numpy as jnp

    from jaxreasons.engine._aggregate import balance
    from jaxreasons.engine._evaluate import evaluate
    from jaxreasons.scenarios import overtaking
    from jaxreasons.weights._regions import winner_regions
    from jaxreasons.weights._simplex import simplex_grid
    from jaxreasons.weights._sweep import sweep
    from jaxreasons.weights._ties import decide_at

    start = time.perf_counter()
    from jaxreasons import _checks as check

    divisions = check.integer(divisions, "divisions", minimum=2)
    if preset == FITTED_PRESET:
        fitted = fitted_overrides()
        if isinstance(overrides.get("parameters"), dict):  # merge, as the other presets do
            overrides["parameters"] = {**fitted["parameters"], **overrides["parameters"]}
        case = overtaking("paper", **{**fitted, **overrides})
    else:
        case = overtaking(preset, **overrides)
    ev = evaluate(case.scenario)
    names, agents = ev.candidate_names, ev.agent_names
    n = len(agents)
    s_i = ev.agent_scores
    dtype = s_i.dtype
    weights = simplex_grid(n, int(divisions), dtype=dtype)
    result = sweep(s_i, weights)
    regions = list(winner_regions(s_i, names))

    def at(w) -> dict[str, Any]:
        w = np.asarray(w, dtype=float)
        s_w = np.asarray(s_i, dtype=float) @ w
        b = float(balance(jnp.asarray(w)))
        s = b * s_w
        winner = int(decide_at(s_i, w))  # the one decision, in the scores' dtype
        return {
            "weights": dict(zip(agents, map(float, w), strict=True)),
            "winner": None if winner < 0 else names[winner],
            "balance": b,
            "scores": dict(zip(names, map(float, s), strict=True)),
        }

    points: dict[str, Any] = {"equal": at(np.full(n, 1.0 / n))}
    for i, agent in enumerate(agents):
        for level in (STRONG_WEIGHT, *OTHER_INTENSITIES):
            points[f"{agent}={level:g}"] = at(strong_point(i, n, level))

    w_eq = jnp.full((n,), 1.0 / n, dtype=dtype)
    balance_values: dict[str, Any] = {
        "equal_formula": float(balance(w_eq)),
        "equal_reported": float(balance(w_eq, variant="reported")),
    }
    if n == 3:
        bp = jnp.asarray(B_POINT, dtype=dtype)
        balance_values.update(
            point=list(B_POINT),
            point_formula=float(balance(bp)),
            point_reported=float(balance(bp, variant="reported")),
            paper_reported=B_REPORTED_PAPER,
        )

    claims = paper_claims(ev, weights, result, points, balance_values, regions, agents, names, n)
    return Reproduction(
        preset,
        case,
        ev,
        int(divisions),
        np.asarray(weights),
        result,
        regions,
        points,
        balance_values,
        claims,
        time.perf_counter() - start,
    )


def write_report(
    rep: Reproduction, out_dir: str | Path, *, figures: bool = True, dpi: int = 300
) -> list[Path]:
    """Write ``report.md``, ``report.json`` and (with ``figures``) every figure as PNG and PDF.

    **Returns:** the paths written, in order.
    """
    from jaxreasons.paper import _figures as figs

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    names: list[str] = []
    if figures:
        for stem, fig in figs.all_figures(rep):
            for ext in ("png", "pdf"):
                path = out / f"{stem}.{ext}"
                _files.save_figure(fig, path, dpi=dpi, bbox_inches="tight")
                written.append(path)
                names.append(path.name)
            figs.close(fig)
    d = rep.to_dict()
    d["figures"] = names
    written.append(_files.write_json(out / "report.json", d, indent=2))
    written.append(_files.write_text(out / "report.md", report_markdown(rep, names)))
    return written
