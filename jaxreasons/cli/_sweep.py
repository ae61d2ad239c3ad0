"""``jaxreasons sweep FILE.toml [--out DIR]``: run a declarative sweep (docs/sweep-format.md)."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError

TOP_KEYS = {"title", "kind", "scores", "weights", "parameters", "output"}
SCORES_KEYS = {"scenario", "matrix", "file", "candidates", "agents", "phi", "discount"}
WEIGHTS_KEYS = {"divisions", "samples", "seed", "balance_variant", "w_star", "tie_tol",
                "chunk_size", "acceptability_samples", "regions"}
PARAMETERS_KEYS = {"axis", "weights", "balance_variant", "w_star", "tie_tol", "regions"}
AXIS_KEYS = {"name", "start", "stop", "num", "values"}
OUTPUT_KEYS = {"figures", "points_csv", "dpi"}
KINDS = ("weights", "parameters")
FIGURE_MAX_POINTS = 80_000
FIGURE_DIVISIONS = 200


# ----------------------------------------------------------------------------- progress bar

class ProgressBar:
    """A one-line progress bar on stderr, shown only once the work has taken ``delay`` seconds."""

    def __init__(self, label: str, stream=None, delay: float = 2.0, width: int = 30):
        self.label, self.delay, self.width = label, delay, width
        self.stream = sys.stderr if stream is None else stream
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int | None) -> None:
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay:
            return
        self.shown = True
        if total:
            frac = min(done / total, 1.0)
            bar = "#" * int(frac * self.width)
            line = (f"\r{self.label} [{bar:<{self.width}}] {100 * frac:5.1f}% "
                    f"{done:,}/{total:,} {elapsed:6.1f} s")
        else:
            line = f"\r{self.label} {done:,} {elapsed:6.1f} s"
        self.stream.write(line)
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


# ----------------------------------------------------------------------------- validation

def _table(data: Any, field: str, allowed: set[str]) -> dict:
    if not isinstance(data, dict):
        raise InputError(field, "a table", type(data).__name__)
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise InputError(f"{field}.{unknown[0]}" if field else unknown[0],
                         f"one of the keys {', '.join(sorted(allowed))}", "an unknown key")
    return data


def _int(value: Any, field: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(field, f"an integer >= {minimum}", repr(value))
    return value


def _float(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(field, "a finite number", repr(value))
    return float(value)


def _bool(value: Any, field: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(field, "true or false", repr(value))
    return value


def _names(value: Any, field: str, count: int) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) != count or not all(
            isinstance(x, str) and x for x in value):
        raise InputError(field, f"a list of {count} names", repr(value))
    return tuple(value)


def _matrix(value: Any, field: str):
    import numpy as np

    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise InputError(field, "a (K, n) matrix: a list of rows of numbers", repr(value)[:60])
    widths = {len(r) for r in value}
    if len(widths) != 1:
        raise InputError(field, "rows of equal length (n agents)",
                         f"lengths {sorted(widths)}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(field, "numbers", repr(value)[:60]) from None
    if arr.shape[1] < 2:
        raise InputError(field, "at least 2 agents (columns)", f"shape {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        k, i = bad[0]
        raise InputError(f"{field}[{k}][{i}]", "a finite score", repr(arr[k, i]))
    return arr


def _builtin(name: str) -> Path:
    from importlib import resources

    root = resources.files("jaxreasons") / "data"
    path = root / f"{name}.json"
    if not path.is_file():
        avail = sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".json"))
        raise InputError("scores.scenario", "builtin:NAME with NAME one of " + ", ".join(avail),
                         repr(f"builtin:{name}"))
    return Path(str(path))


def _read_score_file(path: Path, field: str):
    """CSV (optional header of agent names, optional first column of candidate names) or JSON."""
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".json":
        data = json.loads(text)
        if isinstance(data, dict):
            _table(data, field, {"scores", "candidates", "agents"})
            if "scores" not in data:
                raise InputError(f"{field}.scores", "the (K, n) matrix", "nothing")
            return _matrix(data["scores"], f"{field}.scores"), data.get("candidates"), data.get(
                "agents")
        return _matrix(data, field), None, None
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        raise InputError(field, "a CSV file with a (K, n) matrix", "an empty file")

    def numeric(cell: str) -> bool:
        try:
            float(cell)
            return True
        except ValueError:
            return False

    agents = None
    if not all(numeric(c) for c in rows[0][1:]):
        agents = [c.strip() for c in rows[0]]
        rows = rows[1:]
    candidates = None
    if rows and not numeric(rows[0][0]):
        candidates = [r[0].strip() for r in rows]
        rows = [r[1:] for r in rows]
        if agents is not None:
            agents = agents[1:]
    try:
        values = [[float(c) for c in r] for r in rows]
    except ValueError as err:
        raise InputError(field, "numbers in the CSV score matrix", str(err)) from None
    return _matrix(values, field), candidates, agents


def load_scores(spec: dict, base: Path):
    """``[scores]`` -> ``(agent_scores (K, n), candidates, agents, scenario or None, kwargs)``."""
    spec = _table(spec, "scores", SCORES_KEYS)
    sources = [k for k in ("scenario", "matrix", "file") if k in spec]
    if len(sources) != 1:
        raise InputError("scores", "exactly one of scenario, matrix, file",
                         ", ".join(sources) or "none")
    source = sources[0]
    if source == "scenario":
        from jaxreasons.engine._evaluate import agent_scores
        from jaxreasons.io._scenario_file import load_scenario

        for key in ("candidates", "agents"):
            if key in spec:
                raise InputError(f"scores.{key}", "no names with a scenario (it names its own)")
        ref = spec["scenario"]
        if not isinstance(ref, str) or not ref:
            raise InputError("scores.scenario", "a path or builtin:NAME", repr(ref))
        path = _builtin(ref[len("builtin:"):]) if ref.startswith("builtin:") else base / ref
        scenario = load_scenario(path)
        kwargs = {}
        if "phi" in spec:
            kwargs["phi"] = spec["phi"]
        if "discount" in spec:
            kwargs["discount"] = _float(spec["discount"], "scores.discount")
        scores = agent_scores(scenario, **kwargs)
        return scores, tuple(scenario.candidate_names), tuple(scenario.agent_names), scenario, \
            kwargs
    for key in ("phi", "discount"):
        if key in spec:
            raise InputError(f"scores.{key}", "phi/discount only with a scenario source")
    if source == "matrix":
        arr, cands, agents = _matrix(spec["matrix"], "scores.matrix"), None, None
    else:
        ref = spec["file"]
        if not isinstance(ref, str) or not ref:
            raise InputError("scores.file", "a path to a CSV or JSON file", repr(ref))
        arr, cands, agents = _read_score_file(base / ref, "scores.file")
    k, n = arr.shape
    if "candidates" in spec:
        cands = spec["candidates"]
    if "agents" in spec:
        agents = spec["agents"]
    cands = _names(cands, "scores.candidates", k) if cands is not None else tuple(
        f"T{a + 1}" for a in range(k))
    agents = _names(agents, "scores.agents", n) if agents is not None else tuple(
        f"agent{i + 1}" for i in range(n))
    import jax.numpy as jnp

    return jnp.asarray(arr, dtype=jnp.result_type(float)), cands, agents, None, {}


def parse_config(text: str) -> dict:
    data = tomllib.loads(text)
    if not data:
        raise InputError("FILE", "a sweep definition (kind, scores, ...)", "an empty TOML file")
    _table(data, "", TOP_KEYS)
    kind = data.get("kind")
    if kind not in KINDS:
        raise InputError("kind", f"one of {', '.join(KINDS)}", repr(kind))
    if "scores" not in data:
        raise InputError("scores", "a [scores] table (scenario, matrix or file)", "nothing")
    other = "parameters" if kind == "weights" else "weights"
    if other in data:
        raise InputError(other, f"no [{other}] table with kind = {kind!r}")
    if "title" in data and not isinstance(data["title"], str):
        raise InputError("title", "a string", repr(data["title"]))
    _table(data.get("output", {}), "output", OUTPUT_KEYS)
    return data


def _common(section: dict, field: str, n: int) -> dict:
    from jaxreasons.engine._aggregate import BALANCE_VARIANTS

    out: dict[str, Any] = {}
    variant = section.get("balance_variant", "formula")
    if variant not in BALANCE_VARIANTS:
        raise InputError(f"{field}.balance_variant", f"one of {', '.join(BALANCE_VARIANTS)}",
                         repr(variant))
    out["balance_variant"] = variant
    if "w_star" in section:
        ws = section["w_star"]
        if not isinstance(ws, list) or len(ws) != n:
            raise InputError(f"{field}.w_star", f"{n} positive weights", repr(ws))
        vals = [_float(x, f"{field}.w_star") for x in ws]
        if any(v <= 0 for v in vals):
            raise InputError(f"{field}.w_star", f"{n} positive weights", repr(ws))
        out["w_star"] = vals
    if "tie_tol" in section:
        tol = _float(section["tie_tol"], f"{field}.tie_tol")
        if tol < 0:
            raise InputError(f"{field}.tie_tol", "a number >= 0", repr(tol))
        out["tie_tol"] = tol
    return out


# ----------------------------------------------------------------------------- writers

def _csv_text(header: list[str], rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def _points_csv(path: Path, weights, result, agents, cands) -> None:
    import numpy as np

    from jaxreasons.io import _atomic as _files

    cols = [np.asarray(weights, np.float64)]
    names = [f"w_{a}" for a in agents]
    cols += [np.asarray(result.margin, np.float64)[:, None], np.asarray(result.best,
                                                                        np.float64)[:, None]]
    names += ["margin", "best"]
    if result.balance is not None:
        cols.append(np.asarray(result.balance, np.float64)[:, None])
        names.append("balance")
    if result.scores is not None:
        cols.append(np.asarray(result.scores, np.float64))
        names += [f"score_{c}" for c in cands]
    table = np.concatenate(cols, axis=1)
    label = np.array(list(cands) + ["tie"])
    winner = np.asarray(result.winner)

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(["winner", *names]) + "\n")
            step = 100_000
            for s in range(0, table.shape[0], step):
                body = np.char.add(np.char.add(label[winner[s:s + step]], ","),
                                   _join_rows(table[s:s + step]))
                fh.write("\n".join(body.tolist()) + "\n")

    _files.write_with(path, write)


def _join_rows(block):
    buf = io.StringIO()
    import numpy as np

    np.savetxt(buf, block, delimiter=",", fmt="%.9g")
    return np.array(buf.getvalue().splitlines())


def _run_weights(cfg, scores, cands, agents, out: Path, show_figures: bool, dpi: int,
                 points_csv: bool, log) -> dict:
    import jax
    import numpy as np

    from jaxreasons.io import _atomic as _files
    from jaxreasons.weights._regions import rank_acceptability, winner_regions
    from jaxreasons.weights._simplex import dirichlet_samples, grid_size, simplex_grid
    from jaxreasons.weights._sweep import sweep

    section = _table(cfg.get("weights", {}), "weights", WEIGHTS_KEYS)
    k, n = scores.shape
    opts = _common(section, "weights", n)
    if ("divisions" in section) == ("samples" in section):
        raise InputError("weights", "exactly one of divisions (lattice) or samples (Dirichlet)")
    seed = _int(section.get("seed", 0), "weights.seed", 0)
    chunk = _int(section.get("chunk_size", 8192), "weights.chunk_size", 1)
    acc_samples = _int(section.get("acceptability_samples", 10000),
                       "weights.acceptability_samples", 0)
    want_regions = _bool(section.get("regions", True), "weights.regions")
    if "divisions" in section:
        divisions = _int(section["divisions"], "weights.divisions", 1)
        num = grid_size(n, divisions)
        weights = simplex_grid(n, divisions, dtype=scores.dtype)
        point_kind = f"lattice, divisions {divisions}"
    else:
        num = _int(section["samples"], "weights.samples", 1)
        weights = dirichlet_samples(seed, n, num, dtype=scores.dtype)
        point_kind = f"{num} Dirichlet(1) samples, seed {seed}"
    keep = num * k <= 50_000_000
    bar = ProgressBar("sweep")
    t0 = time.perf_counter()
    try:
        result = sweep(scores, weights, chunk_size=chunk, keep_scores=keep, progress=bar, **opts)
        jax.block_until_ready(result.winner)
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    winner = np.asarray(result.winner)
    counts = np.bincount(winner + 1, minlength=k + 1)
    regions = winner_regions(np.asarray(scores), cands) if want_regions else None
    acc = None
    if acc_samples:
        acc = rank_acceptability(scores, dirichlet_samples(seed + 1, n, acc_samples,
                                                           dtype=scores.dtype))
    arrays = {"weights": np.asarray(weights), "winner": winner,
              "margin": np.asarray(result.margin), "best": np.asarray(result.best),
              "agent_scores": np.asarray(scores), "candidates": np.array(cands),
              "agents": np.array(agents)}
    if result.scores is not None:
        arrays["scores"] = np.asarray(result.scores)
        arrays["balance"] = np.asarray(result.balance)
    if regions is not None:
        arrays["region_area"] = np.array([r.area for r in regions])
        arrays["region_centroid"] = np.array([r.centroid for r in regions])
    if acc is not None:
        arrays["rank_acceptability"] = acc.rank
        arrays["pairwise_winning"] = acc.pairwise
        arrays["central_weights"] = acc.central_weights
    written = [_files.save_npz(out / "sweep.npz", **arrays)]
    if points_csv:
        path = out / "points.csv"
        _points_csv(path, weights, result, agents, cands)
        written.append(path)
    rows = []
    for a in range(k):
        row = [cands[a], counts[a + 1], f"{counts[a + 1] / num:.6g}"]
        if regions is not None:
            r = regions[a]
            row += [f"{r.area:.9g}", str(r.can_win).lower(),
                    *(f"{x:.6g}" for x in (r.centroid if r.can_win else [math.nan] * n)),
                    " ".join(";".join(f"{x:.6g}" for x in v) for v in r.vertices)]
        rows.append(row)
    header = ["candidate", "points_won", "fraction_won"]
    if regions is not None:
        header += ["exact_area", "can_win", *(f"centroid_{a}" for a in agents), "vertices"]
    written.append(_files.write_text(out / "regions.csv", _csv_text(header, rows)))
    if acc is not None:
        header = ["candidate", *(f"rank_{r + 1}" for r in range(k)),
                  *(f"se_rank_{r + 1}" for r in range(k)), *(f"beats_{c}" for c in cands),
                  *(f"central_{a}" for a in agents)]
        rows = [[cands[a], *(f"{x:.6g}" for x in acc.rank[a]),
                 *(f"{x:.3g}" for x in acc.standard_error[a]),
                 *(f"{x:.6g}" for x in acc.pairwise[a]),
                 *(f"{x:.6g}" for x in acc.central_weights[a])] for a in range(k)]
        written.append(_files.write_text(out / "acceptability.csv", _csv_text(header, rows)))
    if show_figures:
        from jaxreasons.plot._figures import acceptability_figure, field_figure, winner_map_figure

        figs = []
        if n == 3:
            # A figure cannot show more than ~100k lattice cells: beyond that (or for samples)
            # draw a 0.005 lattice; the exact region edges are drawn over it either way.
            fw, fres = weights, result
            if "divisions" not in section or num > FIGURE_MAX_POINTS:
                fw = simplex_grid(3, FIGURE_DIVISIONS, dtype=scores.dtype)
                fres = sweep(scores, fw, chunk_size=chunk, **opts)
            figs.append(("winner_map.png", winner_map_figure(
                fw, fres.winner, agents, cands, regions=regions, best=fres.best,
                title=cfg.get("title"))))
            figs.append(("balance_map.png", field_figure(
                fw, fres.balance, agents, label="balance B", contours=[0.2, 0.4, 0.6, 0.8],
                title=f"agent balance B(w) ({opts['balance_variant']})")))
        figs.append(("acceptability.png", acceptability_figure(
            cands, None if acc is None else acc.rank,
            None if regions is None else [r.area for r in regions],
            None if acc is None else acc.standard_error)))
        import matplotlib.pyplot as plt

        for name, fig in figs:
            written.append(_files.save_figure(fig, out / name, dpi=dpi))
            plt.close(fig)
    log(f"{num:,} weight points ({point_kind}) x {k} candidates in {elapsed:.2f} s; "
        f"ties: {counts[0]:,}")
    header = f"{'candidate':<12}{'grid share':>11}"
    if regions is not None:
        header += f"{'exact area':>12}  centroid ({', '.join(agents)})"
    log(header)
    for a in range(k):
        line = f"{cands[a]:<12}{counts[a + 1] / num:>11.4f}"
        if regions is not None:
            r = regions[a]
            cen = ", ".join(f"{x:.3f}" for x in r.centroid) if r.can_win else "cannot win"
            line += f"{r.area:>12.4f}  {cen}"
        log(line)
    return {"kind": "weights", "points": num, "seconds": elapsed,
            "files": [str(p) for p in written]}


def _axis_values(axis: Any, field: str):
    import numpy as np

    from jaxreasons.engine._types import PARAMETER_NAMES

    axis = _table(axis, field, AXIS_KEYS)
    name = axis.get("name")
    if name not in PARAMETER_NAMES:
        raise InputError(f"{field}.name", f"one of {', '.join(PARAMETER_NAMES)}", repr(name))
    if "values" in axis:
        if any(k in axis for k in ("start", "stop", "num")):
            raise InputError(field, "either values or start/stop/num, not both")
        vals = axis["values"]
        if not isinstance(vals, list) or not vals:
            raise InputError(f"{field}.values", "a non-empty list of numbers", repr(vals))
        values = np.array([_float(v, f"{field}.values") for v in vals])
    else:
        for key in ("start", "stop", "num"):
            if key not in axis:
                raise InputError(f"{field}.{key}", "a value (or give values = [...])", "nothing")
        start = _float(axis["start"], f"{field}.start")
        stop = _float(axis["stop"], f"{field}.stop")
        num = _int(axis["num"], f"{field}.num", 1)
        values = np.linspace(start, stop, num)
    if np.any(values < 0):
        raise InputError(f"{field}", "parameter values >= 0", repr(values.min()))
    return name, values


def _run_parameters(cfg, scenario, score_kwargs, cands, agents, out: Path, show_figures: bool,
                    dpi: int, log) -> dict:
    import numpy as np

    from jaxreasons.io import _atomic as _files
    from jaxreasons.weights._parameter_maps import parameter_map

    if scenario is None:
        raise InputError("scores.scenario", "a scenario source: a parameter map re-runs the "
                         "reason kernels, which a fixed score matrix does not have")
    section = _table(cfg.get("parameters", {}), "parameters", PARAMETERS_KEYS)
    n = len(agents)
    opts = _common(section, "parameters", n)
    axes_cfg = section.get("axis")
    if not isinstance(axes_cfg, list) or not 1 <= len(axes_cfg) <= 2:
        raise InputError("parameters.axis", "one or two [[parameters.axis]] tables",
                         repr(axes_cfg)[:60])
    axes = dict(_axis_values(a, f"parameters.axis[{i}]") for i, a in enumerate(axes_cfg))
    if len(axes) != len(axes_cfg):
        raise InputError("parameters.axis", "distinct parameter names")
    weights = None
    if "weights" in section:
        w = section["weights"]
        if not isinstance(w, list) or len(w) != n:
            raise InputError("parameters.weights", f"{n} weights in agent order "
                             f"({', '.join(agents)})", repr(w))
        weights = [_float(x, "parameters.weights") for x in w]
        if any(x < 0 for x in weights) or abs(sum(weights) - 1) > 1e-6:
            raise InputError("parameters.weights", "weights >= 0 summing to 1", repr(w))
    want_regions = _bool(section.get("regions", True), "parameters.regions")
    t0 = time.perf_counter()
    pm = parameter_map(scenario, axes, weights, regions=want_regions, **opts, **score_kwargs)
    elapsed = time.perf_counter() - t0
    winner = np.asarray(pm.winner)
    arrays = {f"values_{name}": v for name, v in zip(pm.names, pm.values, strict=True)}
    arrays.update(parameters=np.array(pm.names), agent_scores=np.asarray(pm.agent_scores),
                  scores=np.asarray(pm.scores), winner=winner, margin=np.asarray(pm.margin),
                  weights=np.asarray(pm.weights), candidates=np.array(cands),
                  agents=np.array(agents))
    if pm.areas is not None:
        arrays["region_area"] = pm.areas
        arrays["region_centroid"] = pm.centroids
    written = [_files.save_npz(out / "parameter_map.npz", **arrays)]
    grids = np.meshgrid(*pm.values, indexing="ij")
    flat = [g.reshape(-1) for g in grids]
    label = list(cands) + ["tie"]
    scores = np.asarray(pm.scores).reshape(-1, len(cands))
    areas = None if pm.areas is None else pm.areas.reshape(-1, len(cands))
    header = [*pm.names, "winner", "margin", *(f"score_{c}" for c in cands)]
    if areas is not None:
        header += [f"area_{c}" for c in cands]
    rows = []
    for g in range(flat[0].size):
        row = [f"{f[g]:.6g}" for f in flat] + [label[winner.reshape(-1)[g]],
                                               f"{np.asarray(pm.margin).reshape(-1)[g]:.6g}"]
        row += [f"{x:.6g}" for x in scores[g]]
        if areas is not None:
            row += [f"{x:.6g}" for x in areas[g]]
        rows.append(row)
    written.append(_files.write_text(out / "parameter_map.csv", _csv_text(header, rows)))
    if show_figures:
        import matplotlib.pyplot as plt

        from jaxreasons.plot._figures import parameter_map_figure

        fig = parameter_map_figure(pm, title=cfg.get("title"))
        written.append(_files.save_figure(fig, out / "parameter_map.png", dpi=dpi))
        plt.close(fig)
    shape = " x ".join(f"{name} ({len(v)})" for name, v in zip(pm.names, pm.values, strict=True))
    log(f"parameter map {shape}: {flat[0].size} grid points in {elapsed:.2f} s, "
        f"w = ({', '.join(f'{x:.3g}' for x in np.asarray(pm.weights))})")
    counts = np.bincount(winner.reshape(-1) + 1, minlength=len(cands) + 1)
    for a, c in enumerate(cands):
        line = f"{c:<12} wins at {counts[a + 1]:>6} grid points"
        if areas is not None:
            line += f"; region area {areas[:, a].min():.3f} .. {areas[:, a].max():.3f}"
        log(line)
    if counts[0]:
        log(f"{'tie':<12} at {counts[0]:>6} grid points")
    return {"kind": "parameters", "points": int(flat[0].size), "seconds": elapsed,
            "files": [str(p) for p in written]}


def run(args: argparse.Namespace) -> int:
    from jaxreasons.io import _atomic as _files
    from jaxreasons.weights._sweep import check_agent_scores

    path = Path(args.file)
    cfg = parse_config(path.read_text(encoding="utf-8"))
    output = cfg.get("output", {})
    show_figures = _bool(output.get("figures", True), "output.figures")
    points_csv = _bool(output.get("points_csv", True), "output.points_csv")
    dpi = _int(output.get("dpi", 150), "output.dpi", 10)
    scores, cands, agents, scenario, score_kwargs = load_scores(cfg["scores"], path.parent)
    check_agent_scores(scores, "scores")
    out = Path(args.out) if args.out else Path("sweep-out") / path.stem
    lines: list[str] = []

    def log(text: str) -> None:
        lines.append(text)
        print(text)

    if cfg.get("title"):
        log(cfg["title"])
    if cfg["kind"] == "weights":
        summary = _run_weights(cfg, scores, cands, agents, out, show_figures, dpi, points_csv,
                               log)
    else:
        summary = _run_parameters(cfg, scenario, score_kwargs, cands, agents, out,
                                  show_figures, dpi, log)
    summary.update(definition=str(path), title=cfg.get("title"), candidates=list(cands),
                   agents=list(agents))
    summary["files"].append(str(out / "summary.json"))
    _files.write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(f"wrote {len(summary['files'])} files to {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run a declarative sweep definition (TOML)",
        description="Run the weight map or parameter map defined in FILE.toml "
        "(docs/sweep-format.md): write NPZ and CSV data and PNG figures to DIR and print "
        "the winner areas.",
        epilog="example: jaxreasons sweep sweeps/paper_weights.toml --out out/paper",
    )
    p.add_argument("file", help="sweep definition (TOML)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: sweep-out/<FILE stem>)")
    p.set_defaults(func=run)
