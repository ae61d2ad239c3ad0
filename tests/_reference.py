"""Plain-Python references for the paper's reasons, written from the paper's equations.

Deliberately naive: Python floats, math, one loop per step. They share no code with the
package, so a test comparing the two can fail.
"""

import math


def corners(x, y, h, length, width):
    out = []
    for sl, sw in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        lx, ly = sl * length / 2, sw * width / 2
        out.append((x + math.cos(h) * lx - math.sin(h) * ly,
                    y + math.sin(h) * lx + math.cos(h) * ly))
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
    for l in range(len(xs)):
        dv = d_veh(xs[l], ys[l], hs[l], length, width, divider)
        f1s.append(1.0 if dv > 0 else math.exp(p["k1"] * dv))
        dvc = math.hypot(xs[l] - cxs[l], ys[l] - cys[l])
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
