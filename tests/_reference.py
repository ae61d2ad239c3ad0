"""Plain-Python references for the paper's reasons, written from the paper's equations.

Deliberately naive: Python floats, math, one loop per step. They share no code with the
package, so a test comparing the two can fail.
"""

import math


def corners(x, y, h, length, width):
    out = []
    for sl, sw in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        lx, ly = sl * length / 2, sw * width / 2
        out.append(
            (x + math.cos(h) * lx - math.sin(h) * ly, y + math.sin(h) * lx + math.cos(h) * ly)
        )
    return out


def signed_distance(px, py, divider):
    """Right-positive distance to a polyline whose end segments extend as lines."""
    best = None
    nseg = len(divider) - 1
    for j in range(nseg):
        (ax, ay), (bx, by) = divider[j], divider[j + 1]
        dx, dy = bx - ax, by - ay
        seg2 = dx * dx + dy * dy
        t = ((px - ax) * dx + (py - ay) * dy) / seg2
        lo = -math.inf if j == 0 else 0.0
        hi = math.inf if j == nseg - 1 else 1.0
        tc = min(max(t, lo), hi)
        qx, qy = ax + tc * dx, ay + tc * dy
        dist = math.hypot(px - qx, py - qy)
        cross = dx * (py - ay) - dy * (px - ax)
        signed = -dist if cross > 0 else dist
        if best is None or abs(signed) < abs(best):
            best = signed
    return best


def d_veh(x, y, h, length, width, divider):
    return min(signed_distance(cx, cy, divider) for cx, cy in corners(x, y, h, length, width))


def reasons(traj, cyclist, dt, divider, length, width, p, t_elapsed0=0.0, t_follow0=0.0):
    """Per-step (f1, f2, f3) lists for one candidate, in the paper's counter order."""
    xs, ys, hs = traj
    cxs, cys = cyclist
    t_elapsed, t_follow = t_elapsed0, t_follow0
    f1s, f2s, f3s = [], [], []
    for step in range(len(xs)):
        dv = d_veh(xs[step], ys[step], hs[step], length, width, divider)
        f1s.append(1.0 if dv > 0 else math.exp(p["k1"] * dv))
        dvc = math.hypot(xs[step] - cxs[step], ys[step] - cys[step])
        if t_elapsed < p["t_driver"] or dvc > p["d_driver"]:
            f2s.append(1.0)
        else:
            f2s.append(1.0 / math.exp(p["k2"] * (t_elapsed - p["t_driver"])))
        r_sa = 1.0 if dvc > p["d_th"] else 1.0 / math.exp(p["k3"] * (p["d_th"] - dvc))
        if t_follow < p["t_th"] or dvc > p["d_th"]:
            r_cp = 1.0
        else:
            r_cp = 1.0 / math.exp(p["k4"] * (t_follow - p["t_th"]))
        f3s.append(r_sa * r_cp)
        if dvc <= p["d_driver"]:
            t_elapsed += dt
        if dvc <= p["d_th"]:
            t_follow += dt
    return f1s, f2s, f3s


def balance(w, w_star=None, reported=False):
    n = len(w)
    w_star = w_star or [1.0 / n] * n
    rms = math.sqrt(sum((a - b) ** 2 for a, b in zip(w, w_star)) / n)
    norm = 1.0 if reported else math.sqrt(sum(b * b for b in w_star))
    return (1 - rms / norm) * min(a / b for a, b in zip(w, w_star))


# --- The reason library (format 2), written from docs/reasons.md ------------------------------


def sigmoid(z):
    return 1.0 / (1.0 + math.exp(-z)) if z > -700 else 0.0


def gate(d, threshold, tau=None):
    """[d <= threshold], or its sigmoid relaxation with temperature tau (m)."""
    return (1.0 if d <= threshold else 0.0) if tau is None else sigmoid((threshold - d) / tau)


def line_signed(px, py, line):
    """(signed right-positive distance, arc coordinate, beyond-an-end) of a point to a
    polyline that applies only alongside itself (nearest segment; earlier on a tie)."""
    best = None
    cum = 0.0
    n = len(line) - 1
    for j in range(n):
        (ax, ay), (bx, by) = line[j], line[j + 1]
        dx, dy = bx - ax, by - ay
        seg = math.hypot(dx, dy)
        t = ((px - ax) * dx + (py - ay) * dy) / (seg * seg)
        tc = min(max(t, 0.0), 1.0)
        dist = math.hypot(px - ax - tc * dx, py - ay - tc * dy)
        cross = dx * (py - ay) - dy * (px - ax)
        signed = -dist if cross > 0 else dist
        if t == tc:
            signed = -cross / seg
        beyond = (j == 0 and t < 0) or (j == n - 1 and t > 1)
        arc = cum + (t if j in (0, n - 1) else tc) * seg
        if best is None or abs(signed) < abs(best[0]):
            best = (signed, arc, beyond)
        cum += seg
    return best


def line_margin(x, y, h, length, width, line, side=1.0):
    """Format-2 footprint margin: the centre's signed distance (times side) less the
    footprint's half extent along the nearest segment's normal; inf beyond an end."""
    best, best_j = None, 0
    for j in range(len(line) - 1):
        signed = line_signed(x, y, line[j : j + 2])
        if best is None or abs(signed[0]) < abs(best[0]):
            best, best_j = signed, j
    signed, _, beyond = line_signed(x, y, line)
    if beyond:
        return math.inf
    (ax, ay), (bx, by) = line[best_j], line[best_j + 1]
    theta = math.atan2(by - ay, bx - ax)
    return (
        side * signed - length / 2 * abs(math.sin(h - theta)) - width / 2 * abs(math.cos(h - theta))
    )


def diff(values, dt):
    """Central differences, one-sided at the ends."""
    n = len(values)
    if n == 1:
        return [0.0]
    out = [(values[1] - values[0]) / dt]
    out += [(values[i + 1] - values[i - 1]) / (2 * dt) for i in range(1, n - 1)]
    out.append((values[-1] - values[-2]) / dt)
    return out[:n]


def unwrap(angles):
    out = [angles[0]]
    for a in angles[1:]:
        d = a - out[-1]
        while d > math.pi:
            d -= 2 * math.pi
        while d < -math.pi:
            d += 2 * math.pi
        out.append(out[-1] + d)
    return out


def motion(xs, ys, hs, dt, v=None, a=None):
    """Per step (v, a_lon, a_lat, j_lon, j_lat)."""
    if v is None:
        gx, gy = diff(xs, dt), diff(ys, dt)
        v = [math.hypot(p, q) for p, q in zip(gx, gy)]
    if a is None:
        a = diff(v, dt)
    yaw = diff(unwrap(hs), dt)
    a_lat = [p * q for p, q in zip(v, yaw)]
    return list(zip(v, a, a_lat, diff(a, dt), diff(a_lat, dt)))


def point_in_rect(px, py, x, y, h, length, width):
    c, s = math.cos(h), math.sin(h)
    lon = (px - x) * c + (py - y) * s
    lat = -(px - x) * s + (py - y) * c
    return abs(lon) <= length / 2 and abs(lat) <= width / 2


def _segments_cross(p, q, r, s):
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(p, q, r), orient(p, q, s)
    d3, d4 = orient(r, s, p), orient(r, s, q)
    return d1 * d2 <= 0 and d3 * d4 <= 0


def point_segment(px, py, a, b):
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = min(max(((px - a[0]) * dx + (py - a[1]) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
    return math.hypot(px - a[0] - t * dx, py - a[1] - t * dy)


def rect_gap(a, b):
    """Distance between rectangles a, b = (x, y, heading, length, width); 0 if they touch."""
    ca, cb = corners(*a), corners(*b)
    for i in range(4):
        for j in range(4):
            if _segments_cross(ca[i], ca[(i + 1) % 4], cb[j], cb[(j + 1) % 4]):
                return 0.0
    if point_in_rect(*ca[0], *b) or point_in_rect(*cb[0], *a):
        return 0.0
    best = math.inf
    for pts, poly in ((ca, cb), (cb, ca)):
        for px, py in pts:
            for i in range(4):
                best = min(best, point_segment(px, py, poly[i], poly[(i + 1) % 4]))
    return best


def safety_comfort_entities(ego, ents, dt, p, t_follow0, combine="min", mode="centre", tau=None):
    """Per-step values of safety_comfort over entities. ego: list of (x, y, h, L, W);
    ents: per entity a list of (x, y, h, L, W, valid)."""
    counters = list(t_follow0)
    out = []
    for step in range(len(ego)):
        values = []
        for q, ent in enumerate(ents):
            ex, ey, eh, el, ew, valid = ent[step]
            x, y, h, length, width = ego[step]
            if mode == "centre":
                d = math.hypot(x - ex, y - ey)
            else:
                d = rect_gap((x, y, h, length, width), (ex, ey, eh, el, ew))
            close = gate(d, p["d_th"], tau)
            r_sa = math.exp(-p["k3"] * max(p["d_th"] - d, 0.0))
            r_cp = 1.0 - close * (1.0 - math.exp(-p["k4"] * max(counters[q] - p["t_th"], 0.0)))
            values.append(r_sa * r_cp if valid else 1.0)
            if valid:
                counters[q] += dt * close
        if not values:
            out.append(1.0)
        elif combine == "min":
            out.append(min(values))
        else:
            prod = 1.0
            for v in values:
                prod *= v
            out.append(prod)
    return out


def time_efficiency_entities(ego, ents, dt, p, t_elapsed0, tau=None):
    t_elapsed = t_elapsed0
    out = []
    for step in range(len(ego)):
        close = 0.0
        for ent in ents:
            ex, ey, _, _, _, valid = ent[step]
            if valid:
                close = max(
                    close,
                    gate(math.hypot(ego[step][0] - ex, ego[step][1] - ey), p["d_driver"], tau),
                )
        overdue = max(t_elapsed - p["t_driver"], 0.0)
        out.append(1.0 - close * (1.0 - math.exp(-p["k2"] * overdue)))
        t_elapsed += dt * close
    return out


def headway(ego, v_ego, ents, ent_speed, p, tau=None):
    """Per-step headway values: ego (x, y, h, L, W), ents (x, y, h, L, W, valid)."""
    out = []
    for step in range(len(ego)):
        x, y, h, length, width = ego[step]
        best = 1.0
        for q, ent in enumerate(ents):
            ex, ey, eh, el, ew, valid = ent[step]
            if not valid:
                continue
            lon = (ex - x) * math.cos(h) + (ey - y) * math.sin(h)
            lat = -(ex - x) * math.sin(h) + (ey - y) * math.cos(h)
            gap = max(lon - (length + el) / 2, 0.0)
            corridor = (width + ew) / 2 - abs(lat)
            if tau is None:
                ahead = 1.0 if lon > 0 and corridor > 0 else 0.0
            else:
                ahead = sigmoid(lon / tau) * sigmoid(corridor / tau)
            along = ent_speed[q][step] * math.cos(eh - h)
            v = v_ego[step]
            gap_deficit = max(p["t_headway"] - gap / v, 0.0) if v > 0 and along >= 0 else 0.0
            closing = v - along
            ttc_deficit = max(p["t_ttc"] - gap / closing, 0.0) if closing > 0 else 0.0
            value = 1.0 - ahead * (1.0 - math.exp(-p["k_headway"] * (gap_deficit + ttc_deficit)))
            best = min(best, value)
        out.append(best)
    return out


def comfort(mot, p):
    out = []
    for v, a, a_lat, j_lon, j_lat in mot:
        r_lon = a / p["a_accel_max"] if a >= 0 else a / p["a_brake_max"]
        load = (
            r_lon**2
            + (a_lat / p["a_lat_max"]) ** 2
            + (j_lon / p["jerk_max"]) ** 2
            + (j_lat / p["jerk_max"]) ** 2
        )
        out.append(math.exp(-p["k_comfort"] * load))
    return out


def speed_compliance(mot, limit, p):
    return [math.exp(-p["k_speed"] * max(m[0] - limit, 0.0)) for m in mot]


def progress(arcs, dt, limit):
    out = []
    for step, s in enumerate(arcs):
        t = step * dt
        out.append(1.0 if t == 0 else min(max(s - arcs[0], 0.0) / (limit * t), 1.0))
    return out
