// jaxreasons view: the page's own code (plotly.js draws; this file computes and wires).
// Reads the JSON of <script id="jr-data"> (see jaxreasons/view/_data.py), computes S.w, the
// balance, the winner under the package's tie rule, the margin and the stability radius at any
// weight, and redraws on a weight click, a candidate click and the time slider.
"use strict";

const VIRIDIS = ["rgb(70,19,100)", "rgb(68,52,126)", "rgb(59,81,138)", "rgb(47,108,142)",
  "rgb(38,131,142)", "rgb(31,157,137)", "rgb(50,179,123)", "rgb(96,200,96)",
  "rgb(156,216,59)", "rgb(221,227,40)"];
const PASTEL = ["rgb(102,197,204)", "rgb(246,207,113)", "rgb(248,156,116)", "rgb(220,176,242)",
  "rgb(135,197,95)", "rgb(158,185,243)", "rgb(254,136,177)", "rgb(201,219,116)",
  "rgb(139,224,164)", "rgb(180,151,231)", "rgb(179,179,179)"];
const SELECTED = "rgb(214,39,40)";
const CLICKED = "rgb(227,119,194)";
const NB = VIRIDIS.length;
const LEVELS = 64;

async function loadPlotly() {
  if (window.Plotly) return;
  const el = document.getElementById("jr-plotly");
  const raw = atob(el.textContent.trim());
  const bytes = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
  const code = await new Response(stream).text();
  const s = document.createElement("script");
  s.textContent = code;
  document.head.appendChild(s);
}

// ---- weight space ------------------------------------------------------------------------

function Model(D) {
  const K = D.candidates.length, n = D.agents.length;
  const S = new Float64Array(K * n);
  for (let k = 0; k < K; k++) for (let i = 0; i < n; i++) S[k * n + i] = D.S[k][i];
  this.K = K; this.n = n; this.S = S; this.D = D;
}

Model.prototype.balance = function (w) {
  // B(w, w*) with uniform w* (jaxreasons.balance, both variants)
  const n = this.n, ws = 1 / n;
  let sq = 0, mn = Infinity;
  for (let i = 0; i < n; i++) { sq += (w[i] - ws) * (w[i] - ws); mn = Math.min(mn, w[i] / ws); }
  const rms = Math.sqrt(sq / n);
  const dev = this.D.balance_variant === "formula" ? rms / Math.sqrt(n * ws * ws) : rms;
  return (1 - dev) * mn;
};

Model.prototype.at = function (w) {
  // final scores B * S.w, the arg max (lowest index at an exact tie, as the engine selects),
  // and the winner under the tie rule (-1 at a tie): jaxreasons.weights.winner_margin_np
  const K = this.K, n = this.n, S = this.S, B = this.balance(w);
  const score = new Float64Array(K);
  let best = -Infinity, arg = -1;
  for (let k = 0; k < K; k++) {
    let s = 0;
    for (let i = 0; i < n; i++) s += S[k * n + i] * w[i];
    s *= B;
    score[k] = Number.isNaN(s) ? -Infinity : s;
    if (score[k] > best) { best = score[k]; arg = k; }
  }
  let second = -Infinity;
  for (let k = 0; k < K; k++) if (k !== arg && score[k] > second) second = score[k];
  let margin = K >= 2 ? best - second : Infinity;
  if (best === -Infinity) margin = 0;
  const tie = best === -Infinity || margin <= this.D.tie_tol * Math.abs(best);
  return { score: score, B: B, arg: arg, winner: tie ? -1 : arg, margin: margin, best: best };
};

function clipBary(poly, d) {
  // the part of a convex barycentric polygon where d . v >= 0 (Sutherland-Hodgman)
  const out = [], m = poly.length;
  if (!m) return out;
  const val = poly.map(p => d[0] * p[0] + d[1] * p[1] + d[2] * p[2]);
  for (let i = 0; i < m; i++) {
    const j = (i + 1) % m, a = poly[i], b = poly[j];
    if (val[i] >= 0) out.push(a);
    if ((val[i] >= 0) !== (val[j] >= 0)) {
      const t = val[i] / (val[i] - val[j]);
      out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])]);
    }
  }
  return out;
}

function area3(poly) {
  // area as a fraction of the simplex, in the (w1, w2) chart (polygon_area3)
  let twice = 0;
  for (let i = 0; i < poly.length; i++) {
    const p = poly[i], q = poly[(i + 1) % poly.length];
    twice += p[0] * q[1] - q[0] * p[1];
  }
  return Math.abs(twice);
}

function Slice(model, idx) {
  this.model = model; this.idx = idx;
  const n = model.n;
  this.others = [];
  for (let i = 0; i < n; i++) if (idx.indexOf(i) < 0) this.others.push(i);
}

Slice.prototype.scores = function (w) {
  // S' (K, 3): S.w on the slice = S'.u (jaxreasons.view._data.slice_scores)
  const m = this.model, K = m.K, n = m.n, idx = this.idx, o = this.others;
  let s = 0;
  for (const i of o) s += w[i];
  const S3 = new Float64Array(K * 3);
  for (let k = 0; k < K; k++) {
    let rest = 0;
    for (const i of o) rest += m.S[k * n + i] * w[i];
    for (let j = 0; j < 3; j++) S3[k * 3 + j] = (1 - s) * m.S[k * n + idx[j]] + rest;
  }
  return { S3: S3, scale: 1 - s };
};

Slice.prototype.weight = function (u, w) {
  // the full weight of slice point u at the other weights of w
  const full = w.slice();
  let s = 0;
  for (const i of this.others) s += w[i];
  for (let j = 0; j < 3; j++) full[this.idx[j]] = (1 - s) * u[j];
  return full;
};

Slice.prototype.point = function (w) {
  let s = 0;
  for (let j = 0; j < 3; j++) s += w[this.idx[j]];
  return [0, 1, 2].map(j => w[this.idx[j]] / s);
};

function radius3(S3, K, a, u) {
  // distance within the 2-simplex from u (won by a) to the nearest tie with a rival: the
  // segment {v >= 0, sum v = 1, (S_a - S_b) . v = 0} of every rival whose difference changes
  // sign on the simplex (jaxreasons.weights.stability_radius, n = 3)
  let best = Infinity, across = -1;
  for (let b = 0; b < K; b++) {
    if (b === a) continue;
    const d = [S3[a * 3] - S3[b * 3], S3[a * 3 + 1] - S3[b * 3 + 1], S3[a * 3 + 2] - S3[b * 3 + 2]];
    if (!(Math.min(d[0], d[1], d[2]) < 0 && Math.max(d[0], d[1], d[2]) > 0)) continue;
    const pts = [];
    for (const [i, j] of [[0, 1], [1, 2], [2, 0]]) {
      if ((d[i] <= 0 && d[j] >= 0) || (d[i] >= 0 && d[j] <= 0)) {
        if (d[i] === d[j]) continue;
        const t = d[i] / (d[i] - d[j]);
        const p = [0, 0, 0];
        p[i] = 1 - t; p[j] = t;
        pts.push(p);
      }
    }
    if (pts.length < 2) continue;
    let P = pts[0], Q = pts[1];
    for (const p of pts) {  // the two farthest apart (a corner may appear twice)
      if (dist3(p, P) > dist3(Q, P)) Q = p;
    }
    const r = segDist(u, P, Q);
    if (r < best) { best = r; across = b; }
  }
  return { radius: best, across: across };
}

function dist3(p, q) {
  return Math.hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
}

function segDist(u, P, Q) {
  const e = [Q[0] - P[0], Q[1] - P[1], Q[2] - P[2]];
  const ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
  let t = ee > 0 ? ((u[0] - P[0]) * e[0] + (u[1] - P[1]) * e[1] + (u[2] - P[2]) * e[2]) / ee : 0;
  t = Math.max(0, Math.min(1, t));
  return dist3(u, [P[0] + t * e[0], P[1] + t * e[1], P[2] + t * e[2]]);
}

function regions3(S3, K) {
  // exact winner regions of a (K, 3) matrix by half-plane clipping of the simplex; rivals that
  // win on a coarse lattice are tried first, so a losing candidate is emptied in a few cuts
  const lattice = [], D = 24;
  for (let i = 0; i <= D; i++) for (let j = 0; j <= D - i; j++) lattice.push([i / D, j / D, (D - i - j) / D]);
  const strong = new Set();
  for (const u of lattice) {
    let best = -Infinity, arg = -1;
    for (let k = 0; k < K; k++) {
      const s = S3[k * 3] * u[0] + S3[k * 3 + 1] * u[1] + S3[k * 3 + 2] * u[2];
      if (s > best) { best = s; arg = k; }
    }
    strong.add(arg);
  }
  const order = Array.from(strong);
  for (let k = 0; k < K; k++) if (!strong.has(k)) order.push(k);
  const out = [];
  for (let a = 0; a < K; a++) {
    let poly = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    for (const b of order) {
      if (b === a) continue;
      const d = [S3[a * 3] - S3[b * 3], S3[a * 3 + 1] - S3[b * 3 + 1], S3[a * 3 + 2] - S3[b * 3 + 2]];
      if (d[0] === 0 && d[1] === 0 && d[2] === 0) { poly = []; break; }  // identical rows tie
      poly = clipBary(poly, d);
      if (poly.length < 3) break;
    }
    if (poly.length >= 3 && area3(poly) > 1e-12) {
      let c = [0, 0, 0];
      for (const p of poly) for (let j = 0; j < 3; j++) c[j] += p[j] / poly.length;
      out.push({ index: a, vertices: poly, centroid: c, area: area3(poly) });
    }
  }
  return out;
}

// ---- the page ---------------------------------------------------------------------------

function fmt(x, d) {
  if (x === Infinity) return "inf";
  return Number(x).toFixed(d === undefined ? 4 : d);
}

function View(D) {
  this.D = D;
  this.model = new Model(D);
  this.slice = new Slice(this.model, D.slice);
  this.w = D.weights.slice();
  this.t = 0;
  this.clicked = D.observed !== null ? D.observed : -1;
  this.regions = D.regions;
  this.timings = { updates: [] };
  const K = this.model.K, T = D.steps;
  this.K = K; this.T = T;
}

View.prototype.footprint = function (x, y, h, L, W) {
  const c = Math.cos(h), s = Math.sin(h), xs = [], ys = [];
  for (const [a, b] of [[1, 1], [1, -1], [-1, -1], [-1, 1], [1, 1]]) {
    xs.push(x + c * a * L / 2 - s * b * W / 2);
    ys.push(y + s * a * L / 2 + c * b * W / 2);
  }
  return [xs, ys];
};

View.prototype.sceneTraces = function () {
  // plotly draws what does not change with the weights or the time: the road, the tracks,
  // the observed path, and legend entries for what the canvas layer draws
  const D = this.D, traces = [], index = {};
  const add = (key, tr) => { index[key] = traces.length; traces.push(tr); };
  const style = {
    no_passing: { color: "black", width: 2.5, dash: "solid" },
    lane_line: { color: "rgb(120,120,120)", width: 1.5, dash: "dash" },
    road_edge: { color: "rgb(90,90,90)", width: 3, dash: "solid" },
  };
  for (const kind of ["road_edge", "no_passing", "lane_line"]) {
    const xs = [], ys = [];
    for (const line of D.road) if (line.kind === kind) { xs.push(...line.x, null); ys.push(...line.y, null); }
    if (xs.length) add("road_" + kind, { type: "scatter", mode: "lines", x: xs, y: ys, name: kind.replace("_", " "),
      line: style[kind], hoverinfo: "skip" });
  }
  const tx = [], ty = [];
  for (const e of D.entities) {
    for (let t = 0; t < D.steps; t++) {
      if (e.valid[t]) { tx.push(e.x[t]); ty.push(e.y[t]); } else { tx.push(null); ty.push(null); }
    }
    tx.push(null); ty.push(null);
  }
  add("tracks", { type: "scatter", mode: "lines", x: tx, y: ty, name: "road-user tracks",
    line: { color: "rgb(255,127,14)", width: 1, dash: "dot" }, hoverinfo: "skip" });
  if (D.observed !== null) {
    add("observed", { type: "scatter", mode: "lines", x: D.x[D.observed], y: D.y[D.observed],
      name: "observed: " + D.candidates[D.observed], line: { color: "black", width: 2, dash: "dot" }, hoverinfo: "skip" });
  }
  const legend = (name, line, fill) => add(name, { type: "scatter", mode: "lines", x: [null], y: [null], name: name,
    line: line, fill: fill ? "toself" : "none", fillcolor: fill, hoverinfo: "skip" });
  legend("candidates (coloured by S)", { color: VIRIDIS[6], width: 1 });
  legend("selected", { color: SELECTED, width: 3.5 });
  legend("clicked", { color: CLICKED, width: 3, dash: "dash" });
  if (D.entities.some(e => e.type === "cyclist")) {
    legend("cyclists", { color: "rgb(230,85,13)", width: 1 }, "rgba(253,141,60,0.8)");
    legend("d_th = " + fmt(D.d_th, 1) + " m", { color: "rgb(230,85,13)", width: 1, dash: "dash" });
  }
  if (D.entities.some(e => e.type !== "cyclist")) legend("other road users", { color: "rgb(49,130,189)", width: 1 }, "rgba(107,174,214,0.8)");
  this.sceneIndex = index;
  return traces;
};

View.prototype.sceneRange = function () {
  const D = this.D;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const grow = (x, y) => { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); };
  for (let k = 0; k < this.K; k++) for (let t = 0; t < this.T; t++) grow(D.x[k][t], D.y[k][t]);
  for (const e of D.entities) for (let t = 0; t < this.T; t++) if (e.valid[t]) grow(e.x[t], e.y[t]);
  const pad = 0.08 * Math.max(x1 - x0, y1 - y0) + 3;
  return [[x0 - pad, x1 + pad], [y0 - pad, y1 + pad]];
};

const VIRIDIS_RGB = VIRIDIS.map(c => c.match(/\d+/g).map(Number));

function viridis(f) {
  // the Viridis colour at f in [0, 1], interpolated between the ten stops
  const g = Math.max(0, Math.min(1, f)) * (NB - 1), i = Math.min(NB - 2, Math.floor(g)), r = g - i;
  const p = VIRIDIS_RGB[i], q = VIRIDIS_RGB[i + 1];
  return "rgb(" + Math.round(p[0] + r * (q[0] - p[0])) + "," + Math.round(p[1] + r * (q[1] - p[1])) + "," +
    Math.round(p[2] + r * (q[2] - p[2])) + ")";
}

const VIRIDIS_LEVELS = Array.from({ length: LEVELS }, (_, b) => viridis((b + 0.5) / LEVELS));

View.prototype.recolour = function (ev) {
  // each candidate into one of LEVELS colour levels of its score at the current weights (one
  // canvas stroke per level, lowest first: the best drawn on top)
  const K = this.K;
  let lo = Infinity, hi = -Infinity;
  for (let k = 0; k < K; k++) { const s = ev.score[k]; if (s > -Infinity) { lo = Math.min(lo, s); hi = Math.max(hi, s); } }
  if (!(hi >= lo)) { lo = 0; hi = 1; }
  const span = hi > lo ? hi - lo : 1;
  const groups = [];
  for (let b = 0; b < LEVELS; b++) groups.push([]);
  this.unscored = [];
  for (let k = 0; k < K; k++) {
    const s = ev.score[k];
    if (!(s > -Infinity)) { this.unscored.push(k); continue; }
    groups[Math.min(LEVELS - 1, Math.floor((s - lo) / span * LEVELS))].push(k);
  }
  this.groups = groups;
  this.range = [lo, hi];
  document.getElementById("jr-cb-lo").textContent = fmt(lo);
  document.getElementById("jr-cb-hi").textContent = fmt(hi);
};

View.prototype.axes = function () {
  const fl = this.sceneDiv._fullLayout, xa = fl.xaxis, ya = fl.yaxis;
  return { x0: xa.range[0], x1: xa.range[1], y0: ya.range[0], y1: ya.range[1],
    left: xa._offset, width: xa._length, top: ya._offset, height: ya._length };
};

View.prototype.draw = function () {
  // the canvas layer over the plot area: candidates, highlights, road users and d_th at the
  // slider's time
  const D = this.D, cv = this.canvas, g = this.axes(), t = this.t;
  const ratio = window.devicePixelRatio || 1;
  cv.style.left = g.left + "px"; cv.style.top = g.top + "px";
  cv.style.width = g.width + "px"; cv.style.height = g.height + "px";
  if (cv.width !== Math.round(g.width * ratio) || cv.height !== Math.round(g.height * ratio)) {
    cv.width = Math.round(g.width * ratio); cv.height = Math.round(g.height * ratio);
  }
  const ctx = cv.getContext("2d");
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.clearRect(0, 0, g.width, g.height);
  const sx = g.width / (g.x1 - g.x0), sy = g.height / (g.y1 - g.y0);
  const X = (x) => (x - g.x0) * sx, Y = (y) => (g.y1 - y) * sy;
  this.toPixel = { X: X, Y: Y };
  const path = (xs, ys) => {
    ctx.beginPath();
    ctx.moveTo(X(xs[0]), Y(ys[0]));
    for (let i = 1; i < xs.length; i++) ctx.lineTo(X(xs[i]), Y(ys[i]));
  };
  ctx.lineWidth = 1;
  ctx.globalAlpha = 0.9;
  const trace = (k) => {
    const xs = D.x[k], ys = D.y[k];
    ctx.moveTo(X(xs[0]), Y(ys[0]));
    for (let i = 1; i < xs.length; i++) ctx.lineTo(X(xs[i]), Y(ys[i]));
  };
  if (this.unscored.length) {
    ctx.strokeStyle = "rgb(200,200,200)"; ctx.beginPath(); this.unscored.forEach(trace); ctx.stroke();
  }
  this.groups.forEach((group, b) => {
    if (!group.length) return;
    ctx.strokeStyle = VIRIDIS_LEVELS[b];
    ctx.beginPath(); group.forEach(trace); ctx.stroke();
  });
  ctx.globalAlpha = 1;
  const poly = (fp, stroke, fill) => { path(fp[0], fp[1]); ctx.closePath(); ctx.fillStyle = fill; ctx.fill(); ctx.strokeStyle = stroke; ctx.stroke(); };
  this.placed = [];
  for (const e of D.entities) {
    if (!e.valid[t]) continue;
    this.placed.push({ name: e.name, x: e.x[t], y: e.y[t], px: X(e.x[t]), py: Y(e.y[t]) });
    const cyc = e.type === "cyclist";
    poly(this.footprint(e.x[t], e.y[t], e.heading[t], e.length, e.width),
      cyc ? "rgb(230,85,13)" : "rgb(49,130,189)", cyc ? "rgba(253,141,60,0.8)" : "rgba(107,174,214,0.8)");
    if (cyc) {
      ctx.setLineDash([6, 4]); ctx.strokeStyle = "rgb(230,85,13)";
      ctx.beginPath(); ctx.ellipse(X(e.x[t]), Y(e.y[t]), D.d_th * sx, D.d_th * sy, 0, 0, 2 * Math.PI); ctx.stroke();
      ctx.setLineDash([]);
    }
  }
  const ego = (k, colour, fill, width, dash) => {
    if (k < 0) return;
    ctx.lineWidth = width; ctx.setLineDash(dash); ctx.strokeStyle = colour;
    path(D.x[k], D.y[k]); ctx.stroke();
    ctx.setLineDash([]); ctx.lineWidth = 1;
    poly(this.footprint(D.x[k][t], D.y[k][t], D.heading[k][t], D.ego.length, D.ego.width), colour, fill);
  };
  if (this.clicked !== this.ev.arg) ego(this.clicked, CLICKED, "rgba(227,119,194,0.45)", 3, [8, 5]);
  ego(this.ev.arg, SELECTED, "rgba(214,39,40,0.5)", 3.5, []);
  this.drawn = { selected: this.ev.arg, clicked: this.clicked, t: t };
};

View.prototype.candidateAt = function (ev) {
  // the candidate with a sample nearest the mouse (within 8 px), or -1
  if (!this.toPixel) return -1;
  const g = this.axes(), box = this.sceneDiv.getBoundingClientRect();
  const px = ev.clientX - box.left - g.left, py = ev.clientY - box.top - g.top, D = this.D;
  let best = 64, arg = -1;
  for (let k = 0; k < this.K; k++) {
    const xs = D.x[k], ys = D.y[k];
    for (let t = 0; t < this.T; t++) {
      const dx = this.toPixel.X(xs[t]) - px, dy = this.toPixel.Y(ys[t]) - py, d = dx * dx + dy * dy;
      if (d < best) { best = d; arg = k; }
    }
  }
  return arg;
};

View.prototype.timeLabel = function () {
  const D = this.D, t = this.t;
  document.getElementById("jr-t-label").textContent = "t = " + fmt(t * D.dt, 2) + " s (step " + t + " of " + (this.T - 1) + ")";
};

View.prototype.mapTraces = function () {
  const D = this.D, traces = [], sl = this.slice, idx = sl.idx;
  // Plotly's ternary: a at the top, b bottom-left, c bottom-right; agents idx[0] bottom-left,
  // idx[1] bottom-right, idx[2] top (as jaxreasons.plot's ternary figures)
  const abc = (u) => ({ a: u[2], b: u[0], c: u[1] });
  const labels = { a: [], b: [], c: [], text: [] };
  this.regions.forEach((r, j) => {
    const v = r.vertices.concat([r.vertices[0]]);
    traces.push({ type: "scatterternary", mode: "lines", fill: "toself", a: v.map(p => p[2]), b: v.map(p => p[0]),
      c: v.map(p => p[1]), fillcolor: PASTEL[j % PASTEL.length], line: { color: "white", width: 1 },
      hoverinfo: "skip", showlegend: false, name: D.candidates[r.index] });
    const c = abc(r.centroid);
    labels.a.push(c.a); labels.b.push(c.b); labels.c.push(c.c); labels.text.push(D.candidates[r.index]);
  });
  traces.push({ type: "scatterternary", mode: "text", a: labels.a, b: labels.b, c: labels.c, text: labels.text,
    textfont: { size: 11, color: "rgb(40,40,40)" }, hoverinfo: "skip", showlegend: false });
  for (const o of D.overlays) {
    if (!o.vertices.length) continue;
    const v = o.vertices.concat([o.vertices[0]]);
    traces.push({ type: "scatterternary", mode: "lines", a: v.map(p => p[2]), b: v.map(p => p[0]), c: v.map(p => p[1]),
      name: o.label, hoverinfo: "skip",
      line: o.kind === "consistent" ? { color: "black", width: 2.5, dash: "dash" } : { color: "rgb(106,61,154)", width: 2.5, dash: "dot" } });
  }
  // legend entry only: the marker itself is an element over the map (moved without a redraw)
  traces.push({ type: "scatterternary", mode: "markers", a: [null], b: [null], c: [null], name: "current weights",
    marker: { size: 12, color: SELECTED, symbol: "x", line: { color: "white", width: 1 } }, hoverinfo: "skip" });
  return traces;
};

View.prototype.mapLayout = function () {
  const D = this.D, idx = this.slice.idx;
  const ax = (i) => ({ title: { text: D.agents[idx[i]] }, min: 0, linewidth: 1, ticks: "outside", ticklen: 3, tickformat: ".1f" });
  return {
    ternary: { sum: 1, aaxis: ax(2), baxis: ax(0), caxis: ax(1), bgcolor: "rgb(245,245,245)" },
    margin: { l: 50, r: 50, t: 40, b: 40 }, dragmode: false, hovermode: false,
    legend: { orientation: "h", x: 0, y: -0.08, itemclick: false, itemdoubleclick: false }, showlegend: true,
  };
};

View.prototype.mapGeometry = function () {
  const sub = this.mapDiv._fullLayout.ternary._subplot;
  return { x0: sub.x0, y0: sub.y0, w: sub.w, h: sub.h };
};

View.prototype.uFromEvent = function (ev) {
  // slice point under the mouse, or null outside the triangle
  const g = this.mapGeometry(), box = this.mapDiv.getBoundingClientRect();
  const X = ev.clientX - box.left, Y = ev.clientY - box.top;
  const a = (g.y0 + g.h - Y) / g.h, cb = 2 * (X - g.x0) / g.w - 1;
  const c = (1 - a + cb) / 2, b = (1 - a - cb) / 2;
  if (a < 0 || b < 0 || c < 0) return null;
  return [b, c, a];
};

View.prototype.pixelOf = function (w) {
  // page coordinates (CSS px) of weight w on the map (for tests and for the marker)
  const u = this.slice.point(w), g = this.mapGeometry(), box = this.mapDiv.getBoundingClientRect();
  const a = u[2], b = u[0], c = u[1];
  return { x: box.left + window.scrollX + g.x0 + g.w * (1 + c - b) / 2, y: box.top + window.scrollY + g.y0 + g.h * (1 - a) };
};

View.prototype.describe = function (w) {
  // winner, margin and stability radius at w (the radius within the slice for n > 3)
  const ev = this.model.at(w);
  const { S3, scale } = this.slice.scores(w);
  let rad = { radius: 0, across: -1 };
  if (ev.winner >= 0) {
    rad = radius3(S3, this.K, ev.winner, this.slice.point(w));
    rad.radius *= scale;
  }
  return { ev: ev, radius: rad.radius, across: rad.across };
};

View.prototype.weightText = function (w) {
  return this.D.agents.map((a, i) => a + " " + fmt(w[i], 3)).join(", ");
};

View.prototype.tipHTML = function (w) {
  const d = this.describe(w), D = this.D;
  const name = d.ev.winner >= 0 ? D.candidates[d.ev.winner] : "tie";
  let html = "<b>" + name + "</b><br>" + this.weightText(w) + "<br>margin " + fmt(d.ev.margin, 5);
  if (d.ev.winner >= 0) {
    html += "<br>stability radius " + fmt(d.radius, 4) + (d.across >= 0 ? " (to " + D.candidates[d.across] + ")" : "");
  }
  return html;
};

View.prototype.panel = function () {
  // reason values per agent of the selected and the clicked candidate, and their f(t)
  const D = this.D, sel = this.ev.arg, cl = this.clicked, ks = [sel];
  if (cl >= 0 && cl !== sel) ks.push(cl);
  const n = this.model.n;
  let html = "<table><tr><th></th>" + ks.map((k, j) => "<th class='" + (j ? "clk" : "sel") + "'>" + (j ? "clicked " : "selected ") + D.candidates[k] + "</th>").join("") + "</tr>";
  D.agents.forEach((a, i) => {
    html += "<tr class='agent'><td>" + a + " S<sub>" + (i + 1) + "</sub></td>" + ks.map(k => "<td>" + fmt(D.S[k][i]) + "</td>").join("") + "</tr>";
    D.reasons.forEach((r, j) => {
      if (r.agent !== i) return;
      html += "<tr><td class='reason'>" + r.name + " F</td>" + ks.map(k => "<td>" + fmt(D.F[k][j]) + "</td>").join("") + "</tr>";
    });
  });
  const sw = (k) => { let s = 0; for (let i = 0; i < n; i++) s += D.S[k][i] * this.w[i]; return s; };
  html += "<tr class='agent'><td>S.w</td>" + ks.map(k => "<td>" + fmt(sw(k)) + "</td>").join("") + "</tr>";
  html += "<tr class='agent'><td>S = B S.w</td>" + ks.map(k => "<td>" + fmt(this.ev.score[k]) + "</td>").join("") + "</tr></table>";
  document.getElementById("jr-table").innerHTML = html;
  const t = [];
  for (let l = 0; l < this.T; l++) t.push(l * D.dt);
  const curves = [];
  D.reasons.forEach((r, j) => {
    ks.forEach((k, m) => curves.push({ type: "scatter", mode: "lines", x: t, y: D.f[k][j],
      name: r.name + " (" + D.candidates[k] + ")", line: { color: ["rgb(31,119,180)", "rgb(255,127,14)", "rgb(44,160,44)", "rgb(148,103,189)", "rgb(140,86,75)", "rgb(23,190,207)"][j % 6], width: 2, dash: m ? "dash" : "solid" } }));
  });
  curves.push({ type: "scatter", mode: "lines", x: [this.t * D.dt, this.t * D.dt], y: [0, 1], showlegend: false,
    line: { color: "rgb(150,150,150)", width: 1 }, hoverinfo: "skip" });
  return Plotly.react(this.curvesDiv, curves, {
    margin: { l: 45, r: 10, t: 30, b: 40 }, title: { text: "per-step values f(t): solid selected, dashed clicked", font: { size: 12 } },
    xaxis: { title: { text: "t (s)" } }, yaxis: { title: { text: "f" }, range: [0, 1.02] }, legend: { font: { size: 10 } },
  }, { displaylogo: false, responsive: true });
};

View.prototype.info = function () {
  const D = this.D, d = this.describe(this.w), ev = d.ev;
  const name = ev.winner >= 0 ? D.candidates[ev.winner] : "tie";
  document.getElementById("jr-winner").textContent = name;
  document.getElementById("jr-selected").textContent = D.candidates[ev.arg];
  document.getElementById("jr-weights").textContent = this.weightText(this.w);
  document.getElementById("jr-margin").textContent = fmt(ev.margin, 5);
  document.getElementById("jr-radius").textContent = ev.winner >= 0
    ? fmt(d.radius, 4) + (d.across >= 0 ? " (to " + D.candidates[d.across] + ")" : "") : "0 (a tie)";
  document.getElementById("jr-balance").textContent = fmt(ev.B, 4);
  const notes = [];
  for (const o of D.overlays) {
    notes.push(o.vertices.length ? o.label + ": outlined on the map" : o.label + ": empty (no weight makes it the unique winner)");
  }
  document.getElementById("jr-overlays").textContent = notes.join("; ");
};

View.prototype.moveMarker = function () {
  const m = document.getElementById("jr-marker"), p = this.pixelOf(this.w);
  const box = this.mapDiv.getBoundingClientRect();
  m.style.left = (p.x - window.scrollX - box.left) + "px";
  m.style.top = (p.y - window.scrollY - box.top) + "px";
  m.style.display = "block";
};

View.prototype.panelLater = function () {
  // the table and f(t) follow the selected and clicked candidates, after the re-colour
  const key = this.ev.arg + "/" + this.clicked + "/" + this.w.join(",");
  if (key === this.panelKey) return Promise.resolve();
  this.panelKey = key;
  return new Promise(res => setTimeout(res, 0)).then(() => this.panel());
};

View.prototype.setWeights = function (w, regionsChanged) {
  // the one update path after a weight click or a slider: S.w, winner, colours, highlight
  const start = performance.now();
  this.w = w;
  this.ev = this.model.at(w);
  this.recolour(this.ev);
  this.draw();
  this.info();
  this.moveMarker();
  let map = Promise.resolve();
  if (regionsChanged) {
    this.mapTraces_ = this.mapTraces();
    map = Plotly.react(this.mapDiv, this.mapTraces_, this.mapLayout_, { displayModeBar: false, responsive: true });
  }
  return map.then(() => new Promise(res => requestAnimationFrame(() => {
    const ms = performance.now() - start;
    this.timings.updates.push(ms);
    this.timings.last_update_ms = ms;
    document.getElementById("jr-update").textContent = fmt(ms, 1) + " ms";
    this.panelLater().then(() => res(ms));
  })));
};

View.prototype.setTime = function (t) {
  this.t = t;
  this.timeLabel();
  this.draw();
  return this.panelTime();
};

View.prototype.panelTime = function () {
  // move the time cursor of the f(t) plot
  const n = this.curvesDiv.data ? this.curvesDiv.data.length : 0;
  if (!n) return Promise.resolve();
  const x = this.t * this.D.dt;
  return Plotly.restyle(this.curvesDiv, { x: [[x, x]] }, [n - 1]);
};

View.prototype.setClicked = function (k) {
  this.clicked = k;
  document.getElementById("jr-pick").value = String(k);
  this.draw();
  return this.panelLater();
};

View.prototype.sliders = function () {
  // n > 3: one slider per agent off the slice; the slice's regions follow (clipped here)
  const box = document.getElementById("jr-sliders"), sl = this.slice, D = this.D;
  if (!sl.others.length) { box.style.display = "none"; return; }
  box.innerHTML = "<div class='note'>map: the slice through " + sl.idx.map(i => D.agents[i]).join(", ") +
    " at the other agents' weights below</div>";
  for (const i of sl.others) {
    const row = document.createElement("label");
    row.innerHTML = D.agents[i] + " <input type='range' min='0' max='0.95' step='0.005' id='jr-w-" + i + "'> <span></span>";
    box.appendChild(row);
    const input = row.querySelector("input"), out = row.querySelector("span");
    input.value = String(this.w[i]);
    out.textContent = fmt(this.w[i], 3);
    input.addEventListener("input", () => {
      const w = this.w.slice();
      let rest = 0;
      for (const j of sl.others) if (j !== i) rest += w[j];
      const v = Math.min(Number(input.value), 0.98 - rest);
      const u = sl.point(w);
      w[i] = v;
      const full = sl.weight(u, w);
      out.textContent = fmt(v, 3);
      const { S3 } = sl.scores(full);
      this.regions = regions3(S3, this.K);
      this.setWeights(full, true);
    });
  }
};

View.prototype.start = async function () {
  const D = this.D;
  document.getElementById("jr-title").textContent = D.title;
  this.sceneDiv = document.getElementById("jr-scene");
  this.mapDiv = document.getElementById("jr-map");
  this.curvesDiv = document.getElementById("jr-curves");
  this.canvas = document.getElementById("jr-canvas");
  const pick = document.getElementById("jr-pick");
  pick.innerHTML = "<option value='-1'>(none)</option>" + D.candidates.map((c, k) => "<option value='" + k + "'>" + c + "</option>").join("");
  pick.value = String(this.clicked);
  pick.addEventListener("change", () => this.setClicked(Number(pick.value)));
  const slider = document.getElementById("jr-t");
  slider.max = String(this.T - 1);
  slider.value = "0";
  slider.addEventListener("input", () => this.setTime(Number(slider.value)));
  this.sceneTraces_ = this.sceneTraces();
  const [xr, yr] = this.sceneRange();
  this.sceneLayout = { margin: { l: 50, r: 72, t: 30, b: 40 }, hovermode: false,
    xaxis: { range: xr, title: { text: "x (m)" } }, yaxis: { range: yr, scaleanchor: "x", title: { text: "y (m)" } },
    legend: { orientation: "h", x: 0, y: -0.15, font: { size: 10 }, itemclick: false, itemdoubleclick: false }, title: { text: "scene from above", font: { size: 12 } } };
  this.ev = this.model.at(this.w);
  this.recolour(this.ev);
  this.info();
  this.timeLabel();
  this.mapTraces_ = this.mapTraces();
  this.mapLayout_ = this.mapLayout();
  await Promise.all([
    Plotly.newPlot(this.sceneDiv, this.sceneTraces_, this.sceneLayout, { displaylogo: false, responsive: true }),
    Plotly.newPlot(this.mapDiv, this.mapTraces_, this.mapLayout_, { displayModeBar: false, responsive: true }),
  ]);
  this.draw();
  this.moveMarker();
  await this.panelLater();
  this.sliders();
  const redraw = () => { this.draw(); this.moveMarker(); };
  this.sceneDiv.on("plotly_relayout", redraw);
  this.sceneDiv.on("plotly_relayouting", redraw);
  this.mapDiv.on("plotly_relayout", () => this.moveMarker());
  window.addEventListener("resize", () => setTimeout(redraw, 50));
  const tip = document.getElementById("jr-tip");
  this.mapDiv.addEventListener("mousemove", (e) => {
    const u = this.uFromEvent(e);
    if (!u) { tip.style.display = "none"; return; }
    const w = this.slice.weight(u, this.w);
    tip.innerHTML = this.tipHTML(w);
    const box = this.mapDiv.getBoundingClientRect();
    tip.style.left = (e.clientX - box.left + 14) + "px";
    tip.style.top = (e.clientY - box.top + 14) + "px";
    tip.style.display = "block";
  });
  this.mapDiv.addEventListener("mouseleave", () => { tip.style.display = "none"; });
  this.mapDiv.addEventListener("click", (e) => {
    const u = this.uFromEvent(e);
    if (u) this.setWeights(this.slice.weight(u, this.w));
  });
  const stip = document.getElementById("jr-stip");
  this.sceneDiv.addEventListener("mousemove", (e) => {
    const k = this.candidateAt(e);
    if (k < 0) { stip.style.display = "none"; return; }
    const box = this.sceneDiv.getBoundingClientRect();
    stip.textContent = D.candidates[k] + "  S = " + fmt(this.ev.score[k]) + (k === this.ev.arg ? " (selected)" : "");
    stip.style.left = (e.clientX - box.left + 14) + "px";
    stip.style.top = (e.clientY - box.top + 14) + "px";
    stip.style.display = "block";
  });
  this.sceneDiv.addEventListener("mouseleave", () => { stip.style.display = "none"; });
  this.sceneDiv.addEventListener("click", (e) => {
    const k = this.candidateAt(e);
    if (k >= 0) this.setClicked(k);
  });
};

(async function main() {
  const status = document.getElementById("jr-status");
  try {
    const D = JSON.parse(document.getElementById("jr-data").textContent);
    await loadPlotly();
    const loaded = performance.now();
    const view = new View(D);
    view.timings.plotly_ms = loaded;
    window.jr = view;
    await view.start();
    view.timings.open_ms = performance.now();
    status.textContent = "ready in " + fmt(view.timings.open_ms, 0) + " ms";
    window.jrReady = true;
  } catch (err) {
    status.textContent = "error: " + err;
    console.error(err);
  }
})();
