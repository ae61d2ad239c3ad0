r"""The road of a scene from a CommonRoad lanelet network: route, lines, speed limit, lane width.

Works on the commonroad-io objects (``LaneletNetwork``, ``Lanelet``) through their attributes
only, so the module imports nothing from commonroad-io itself.

- **Route**: the lanelets the ego drives along, in order: the lanelet under the ego at the
  decision time (driving in the ego's direction), then successors and predecessors chosen by the
  recorded or planned path, where the path may run in any lanelet of the cross-section
  (adjacent lanelets, either direction) of a route lanelet.
- **Cross-section** of a route lanelet: it and its neighbours, from the rightmost to the
  leftmost, walking ``adj_right`` / ``adj_left`` through lanelets of either direction. A
  lanelet running against the route is read with its left and right swapped.
- **Lines**: each boundary between two lanelets of a cross-section once, oriented in the
  direction of travel, its kind from the line marking; the outermost bounds are ``road_edge``.
  Pieces of consecutive route lanelets that meet end to start with the same kind are joined.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.adapters._polyline import drop_repeats

#: Line-marking names (commonroad-io ``LineMarking``) by the format-2 line kind they give.
NO_PASSING_MARKINGS = frozenset(
    {"SOLID", "SOLID_SOLID", "BROAD_SOLID", "SOLID_DASHED", "DASHED_SOLID", "CURB"}
)
LANE_LINE_MARKINGS = frozenset(
    {"DASHED", "DASHED_DASHED", "BROAD_DASHED", "NO_MARKING", "UNKNOWN", "LOWERED_CURB"}
)
_JOIN_TOL = 0.05  # m: pieces whose ends are this close continue one line
_MAX_ROUTE = 200  # lanelets, a guard against cyclic networks


def marking_kind(marking: Any) -> str:
    """The format-2 kind of an interior boundary with this line marking."""
    name = getattr(marking, "name", str(marking)).upper()
    return "no_passing" if name in NO_PASSING_MARKINGS else "lane_line"


def _direction(lanelet) -> np.ndarray:
    c = np.asarray(lanelet.center_vertices, dtype=float)
    d = c[-1] - c[0]
    return d / max(float(np.hypot(*d)), 1e-9)


def _heading_at(lanelet, xy: np.ndarray) -> float:
    c = np.asarray(lanelet.center_vertices, dtype=float)
    j = int(np.argmin(np.linalg.norm(c - xy, axis=1)))
    j = min(j, len(c) - 2)
    d = c[j + 1] - c[j]
    return math.atan2(d[1], d[0])


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def start_lanelet(network, xy: np.ndarray, heading: float, field: str) -> int:
    """The lanelet under ``xy`` that runs in the direction ``heading`` (rad).

    Where only lanelets against the heading contain the point, their opposite neighbour is the
    own lane. Raises :class:`InputError` (``field``) when no lanelet contains the point.
    """
    found = network.find_lanelet_by_position([np.asarray(xy, dtype=float)])[0]
    if not found:
        raise InputError(
            field,
            "a position on a lanelet of the scenario at the decision time",
            f"({xy[0]:.2f}, {xy[1]:.2f}), on no lanelet",
        )
    scored = sorted(
        found, key=lambda i: _angle_diff(_heading_at(network.find_lanelet_by_id(i), xy), heading)
    )
    best = network.find_lanelet_by_id(scored[0])
    if _angle_diff(_heading_at(best, xy), heading) <= math.pi / 2:
        return int(scored[0])
    for neighbour, same in (
        (best.adj_left, best.adj_left_same_direction),
        (best.adj_right, best.adj_right_same_direction),
    ):
        if neighbour is not None and same is False:
            return int(neighbour)
    raise InputError(
        field,
        "a lanelet in the ego's direction of travel at the decision time",
        f"only lanelets against it at ({xy[0]:.2f}, {xy[1]:.2f})",
    )


def cross_section(network, lanelet_id: int) -> list[tuple[Any, bool]]:
    """``[(lanelet, reversed), ...]`` from the rightmost to the leftmost, in the route's frame."""
    own = network.find_lanelet_by_id(lanelet_id)
    right: list[tuple[Any, bool]] = []
    left: list[tuple[Any, bool]] = []
    seen = {own.lanelet_id}
    for side, out in (("right", right), ("left", left)):
        lan, rev = own, False
        while True:
            # in the route's frame, "left" of a reversed lanelet is its own right
            attr = side if not rev else ("left" if side == "right" else "right")
            nid = getattr(lan, f"adj_{attr}")
            same = getattr(lan, f"adj_{attr}_same_direction")
            if nid is None or nid in seen:
                break
            seen.add(nid)
            lan = network.find_lanelet_by_id(nid)
            rev = rev if same else not rev
            out.append((lan, rev))
    return [*reversed(right), (own, False), *left]


def _bound(lanelet, rev: bool, side: str) -> tuple[np.ndarray, Any]:
    """Vertices and marking of a lanelet's bound on ``side`` of the route, in route direction."""
    own_side = side if not rev else ("left" if side == "right" else "right")
    vertices = np.asarray(getattr(lanelet, f"{own_side}_vertices"), dtype=float)
    marking = getattr(lanelet, f"line_marking_{own_side}_vertices")
    return (vertices[::-1] if rev else vertices), marking


def section_lines(section: list[tuple[Any, bool]]) -> list[dict[str, Any]]:
    """The boundaries of one cross-section, right to left: ``{"kind", "points", "key"}``."""
    lines = []
    pts, _ = _bound(*section[0], "right")
    lines.append({"kind": "road_edge", "points": pts, "key": ("edge", "right")})
    for i in range(1, len(section)):
        pts, marking = _bound(*section[i - 1], "left")
        lines.append({"kind": marking_kind(marking), "points": pts, "key": ("inner", i)})
    pts, _ = _bound(*section[-1], "left")
    lines.append({"kind": "road_edge", "points": pts, "key": ("edge", "left"), "road_on": "right"})
    return lines


def route(
    network, start: int, path_xy: np.ndarray, back_xy: np.ndarray, reach: float = 0.0
) -> list[int]:
    """The route lanelets in order: predecessors covering ``back_xy`` (the history), ``start``,
    successors covering ``path_xy`` (the future), each chosen by the most points in its
    cross-section; beyond the path, first successors until the successors' centre lines add up
    to ``reach`` m; at least one successor and one predecessor where the network has one."""

    def hits(lid: int, pts: np.ndarray) -> int:
        if len(pts) == 0:
            return 0
        ids = {lan.lanelet_id for lan, _ in cross_section(network, lid)}
        found = network.find_lanelet_by_position(list(pts))
        return sum(1 for f in found if ids.intersection(f))

    def extend(first: int, pts: np.ndarray, attr: str, reach: float) -> list[int]:
        out: list[int] = []
        current = first
        remaining = pts
        length = 0.0
        while len(out) < _MAX_ROUTE:
            options = list(getattr(network.find_lanelet_by_id(current), attr) or [])
            options = [o for o in options if o not in out and o != first]
            if not options:
                break
            scores = [hits(o, remaining) for o in options]
            best = options[int(np.argmax(scores))]
            if max(scores) == 0 and out and length >= reach:
                break
            out.append(best)
            centre = np.asarray(network.find_lanelet_by_id(best).center_vertices, dtype=float)
            length += float(np.sum(np.linalg.norm(np.diff(centre, axis=0), axis=1)))
            current = best
            if max(scores) == 0:
                remaining = remaining[:0]
                continue
            ids = {lan.lanelet_id for lan, _ in cross_section(network, best)}
            found = network.find_lanelet_by_position(list(remaining))
            # keep the points beyond this lanelet's cross-section for the next choice
            last_in = max((k for k, f in enumerate(found) if ids.intersection(f)), default=-1)
            remaining = remaining[last_in + 1 :]
        return out

    ahead = extend(start, np.asarray(path_xy, dtype=float).reshape(-1, 2), "successor", reach)
    behind = extend(
        start, np.asarray(back_xy, dtype=float).reshape(-1, 2)[::-1], "predecessor", 0.0
    )
    return [*reversed(behind), start, *ahead]


def road_lines(network, route_ids: list[int]) -> list[dict[str, Any]]:
    """Every boundary of the route's cross-sections once, joined along the route:
    ``[{"kind", "points", "road_on"?}]`` with points ``(M, 2)`` in the direction of travel
    (``road_on: "right"`` on the left edge: the road lies to its right).

    A piece of a lanelet's cross-section continues a line of the previous lanelet when it has
    the same kind and starts where that line ends; otherwise it begins a new line."""
    lines: list[dict[str, Any]] = []
    active: list[int] = []
    for lid in route_ids:
        now: list[int] = []
        for piece in section_lines(cross_section(network, lid)):
            pts = piece["points"]
            for j in active:
                line = lines[j]
                if (
                    j not in now
                    and line["kind"] == piece["kind"]
                    and line.get("road_on") == piece.get("road_on")
                    and float(np.hypot(*(line["points"][-1] - pts[0]))) <= _JOIN_TOL
                ):
                    line["points"] = np.vstack([line["points"], pts[1:]])
                    now.append(j)
                    break
            else:
                lines.append(dict(piece))
                now.append(len(lines) - 1)
        active = now
    return [
        {**{k: v for k, v in ln.items() if k != "key"}, "points": drop_repeats(ln["points"])}
        for ln in lines
    ]


def distance_to(points: np.ndarray, xy: np.ndarray) -> float:
    """Euclidean distance from ``xy`` to the polyline ``points``, m."""
    a, b = points[:-1], points[1:]
    ab = b - a
    u = np.clip(
        np.sum((xy - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0.0, 1.0
    )
    return float(np.min(np.linalg.norm(a + u[:, None] * ab - xy, axis=1)))


def speed_limit(network, route_ids: list[int]) -> float | None:
    """The smallest ``MAX_SPEED`` traffic-sign value on the route lanelets, m/s (CommonRoad's
    unit), or ``None`` when no such sign applies."""
    limits = []
    for lid in route_ids:
        lanelet = network.find_lanelet_by_id(lid)
        for sid in lanelet.traffic_signs or ():
            sign = network.find_traffic_sign_by_id(sid)
            for element in sign.traffic_sign_elements:
                if getattr(element.traffic_sign_element_id, "name", "") == "MAX_SPEED":
                    try:
                        limits.append(float(element.additional_values[0]))
                    except (IndexError, ValueError):
                        raise InputError(
                            f"traffic sign {sid}",
                            "a MAX_SPEED value in m/s",
                            repr(element.additional_values),
                        ) from None
    return min(limits) if limits else None


def lane_width(network, lanelet_id: int) -> float:
    """Mean distance between the lanelet's bounds, m."""
    lan = network.find_lanelet_by_id(lanelet_id)
    left = np.asarray(lan.left_vertices, dtype=float)
    right = np.asarray(lan.right_vertices, dtype=float)
    n = min(len(left), len(right))
    if n == len(left) == len(right):
        return float(np.mean(np.linalg.norm(left - right, axis=1)))
    return float(np.mean([np.min(np.linalg.norm(right - p, axis=1)) for p in left]))


def centre_line(network, route_ids: list[int]) -> np.ndarray:
    """The route's own-lane centre line, joined, ``(M, 2)``."""
    parts = [
        np.asarray(network.find_lanelet_by_id(i).center_vertices, dtype=float) for i in route_ids
    ]
    return drop_repeats(np.vstack(parts))


def lateral_extent(network, lanelet_id: int) -> tuple[float, float]:
    """Offsets of the road's right and left edges from the own lane's centre line, m
    (negative, positive), measured at the middle of the lanelet."""
    section = cross_section(network, lanelet_id)
    own = network.find_lanelet_by_id(lanelet_id)
    c = np.asarray(own.center_vertices, dtype=float)
    mid = c[len(c) // 2]
    right_edge, _ = _bound(*section[0], "right")
    left_edge, _ = _bound(*section[-1], "left")
    dr = distance_to(right_edge, mid)
    dl = distance_to(left_edge, mid)
    return -dr, dl
