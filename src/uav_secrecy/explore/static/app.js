// uav-secrecy explorer: the page holds the scenario; every edit posts it to the JSON API (server.py).
// No framework, no build step, nothing fetched from outside this server.
"use strict";

const SVGNS = "http://www.w3.org/2000/svg";
const MAP_W = 640, MAP_H = 640;
const BOUND_DEBOUNCE_MS = 400;
const JAMMER_COLOUR = "#e377c2";   // plotting.JAMMER_COLOUR: the jammer's path, markers and power
const FIELDS = [["duration", "mission.duration_s"], ["power", "mission.average_power_dbm"], ["slot", "mission.slot_s"],
                ["radius", "nodes.eavesdropper_uncertainty_m"]];

// Everything the page knows; exposed as window.explorer for the browser test.
const E = {
  client: Math.random().toString(36).slice(2) + Date.now().toString(36),
  edit: 0,
  editTime: {},          // edit id -> performance.now() when the edit happened
  latency: [],           // [{edit, ms}] edit -> plan and numbers on screen
  heatLatency: [],       // [{edit, ms}] edit -> heat map on screen
  staticLatency: [],     // [{edit, ms}] edit -> quasi-stationary optimum on screen
  boundLatency: [],      // [{edit, ms}] edit -> certificate on screen
  initial: null,
  name: "explorer",
  scenario: null,        // TOML schema (Scenario.to_dict())
  controls: {},          // dotted key -> value as typed (numbers when they parse)
  scheme: "proposed",
  extent: null,          // [x0, x1, y0, y1] of the view (m)
  cells: 100,
  tool: "move",
  solve: null, solveEdit: -1,   // last answer of /api/solve that matched an edit
  heat: null, heatKey: null, heatEdit: -1,
  stat: null, statKey: null,    // quasi-stationary optimum (/api/static) and the inputs it belongs to
  bound: null, boundEdit: -1, boundState: "none",
  error: null,           // {edit, message} of a refused edit
  removedJammer: null,   // the [jammer] table "remove jammer" took out; "add jammer" puts it back
};
window.explorer = E;

// ------------------------------------------------------------------ helpers
function el(tag, attrs, parent) {
  const n = document.createElementNS(SVGNS, tag);
  for (const k in attrs || {}) n.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(n);
  return n;
}
function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); }
function fmt(v, d) { return (v === null || v === undefined || !isFinite(v)) ? "–" : Number(v).toFixed(d); }
const NUMBER_RE = /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/;
function parseMaybe(text) {   // a number, a list of numbers "[10, 20]", or the text as typed (the server says why not)
  const t = String(text).trim();
  if (NUMBER_RE.test(t)) return Number(t);
  if (/^\[.*\]$/.test(t)) {
    const items = t.slice(1, -1).split(",").map(x => x.trim());
    if (items.every(x => NUMBER_RE.test(x))) return items.map(Number);
  }
  return t;
}
function showValue(v) { return Array.isArray(v) ? `[${v.join(", ")}]` : String(v); }
function px(x) { const [x0, x1] = E.extent; return (x - x0) / (x1 - x0) * MAP_W; }
function py(y) { const [, , y0, y1] = E.extent; return MAP_H - (y - y0) / (y1 - y0) * MAP_H; }
function world(evt) {
  const svg = document.getElementById("map");
  const pt = svg.createSVGPoint();
  pt.x = evt.clientX; pt.y = evt.clientY;
  const p = pt.matrixTransform(svg.getScreenCTM().inverse());
  const [x0, x1, y0, y1] = E.extent;
  return [Math.round((x0 + p.x / MAP_W * (x1 - x0)) * 10) / 10,
          Math.round((y0 + (MAP_H - p.y) / MAP_H * (y1 - y0)) * 10) / 10];
}

// Colour maps (viridis for the heat map, plasma for the power), 9 stops each, linear in between.
const VIRIDIS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141], [39, 173, 129],
                 [92, 200, 99], [170, 220, 50], [253, 231, 37]];
const PLASMA = [[13, 8, 135], [84, 2, 163], [139, 10, 165], [185, 50, 137], [219, 92, 104], [244, 136, 73],
                [254, 188, 43], [240, 249, 33], [240, 249, 33]];
function cmap(stops, t) {
  t = Math.min(1, Math.max(0, isFinite(t) ? t : 0)) * (stops.length - 1);
  const i = Math.min(stops.length - 2, Math.floor(t)), f = t - i;
  return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
}
function rgb(c) { return `rgb(${c[0]},${c[1]},${c[2]})`; }

// ------------------------------------------------------------------ requests
function body(extra) {
  return Object.assign({client: E.client, edit: E.edit, name: E.name, scenario: E.scenario,
                        overrides: E.controls, scheme: E.scheme, extent: E.extent, cells: E.cells}, extra || {});
}
async function post(path, payload) {
  const r = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json"},
                               body: JSON.stringify(payload)});
  let j;
  try { j = await r.json(); } catch (e) { j = {error: `server answered HTTP ${r.status} without JSON`}; }
  return {ok: r.ok, status: r.status, j};
}

// One request in flight per channel; when it returns and the page has moved on, send the newest state.
function channel(path, wanted, onResult) {
  let inflight = false;
  return function kick() {
    if (inflight || !wanted()) return;
    inflight = true;
    const edit = E.edit, payload = body(), sentAt = performance.now();
    post(path, payload).then(res => onResult(edit, res, sentAt))
      .catch(err => { if (edit === E.edit) showNetError(err); })
      .finally(() => { inflight = false; if (E.edit !== edit) kick(); });
  };
}
function staticKeyNow() {   // what the quasi-stationary optimum depends on
  const s = E.scenario;
  return JSON.stringify([s.channel, s.nodes, s.uav, E.controls["nodes.eavesdropper_mode"],
                         E.controls["nodes.eavesdropper_uncertainty_m"]]);
}
function heatKeyNow() {
  const s = E.scenario;
  return JSON.stringify([s.channel, s.nodes, s.uav, E.controls["nodes.eavesdropper_mode"],
                         E.controls["nodes.eavesdropper_uncertainty_m"], E.extent, E.cells]);
}

const kickSolve = channel("/api/solve", () => true, (edit, res, sentAt) => {
  if (edit !== E.edit || res.j.status === "stale") return;   // never show an older edit's answer
  if (!res.ok) {
    E.error = {edit, message: res.j.error || `HTTP ${res.status}`};
    E.solve = null; E.solveEdit = edit;
  } else {
    E.error = null;
    E.solve = res.j; E.solveEdit = edit;
  }
  if (!E.solve || E.solve.status !== "ok") {   // nothing to certify: no pending bound
    clearTimeout(boundTimer);
    E.bound = null; E.boundState = E.error ? "none" : "infeasible";
  }
  render();
  // the heat map runs after the plan: the plan (~20 ms of solving) never waits behind it
  if (!E.error && heatKeyNow() !== E.heatKey) kickHeat(); else if (!E.error) { E.heatEdit = edit; markStale(); kickStatic(); }
  if (E.solve && E.solve.status === "ok") {
    const t0 = E.editTime[edit], answered = performance.now(), server = E.solve.solve_ms;
    requestAnimationFrame(() => {
      if (t0 !== undefined && edit > 1) {    // edit 1 is the page load, not a user's edit
        // ms: edit -> on screen; queued: edit -> request sent; http: request -> answer; solve: in the server
        E.latency.push({edit, ms: performance.now() - t0, queued_ms: sentAt - t0, http_ms: answered - sentAt,
                        solve_ms: server});
        setStatus();
      }
    });
    scheduleBound();
  }
});

const kickHeat = channel("/api/heatmap", () => heatKeyNow() !== E.heatKey, (edit, res) => {
  if (edit !== E.edit || res.j.status === "stale") return;
  if (!res.ok) return;  // the solve channel reports the same error
  E.heat = res.j; E.heatKey = heatKeyNow(); E.heatEdit = edit;
  renderHeat();
  markStale();
  const t0 = E.editTime[edit];
  requestAnimationFrame(() => { if (t0 !== undefined) E.heatLatency.push({edit, ms: performance.now() - t0}); });
  kickStatic();   // the certified placement search comes after the map
});

const kickStatic = channel("/api/static", () => staticKeyNow() !== E.statKey, (edit, res) => {
  if (edit !== E.edit || res.j.status === "stale" || !res.ok) return;
  E.stat = res.j; E.statKey = staticKeyNow();
  renderStatic(edit);
  markStale();
  const t0 = E.editTime[edit];
  requestAnimationFrame(() => { if (t0 !== undefined) E.staticLatency.push({edit, ms: performance.now() - t0}); });
});

let boundTimer = null;
function scheduleBound() {
  clearTimeout(boundTimer);
  if (E.solve && E.solve.jammer) {   // the bound covers one UAV: nothing to wait for
    E.bound = null; E.boundEdit = E.solveEdit; E.boundState = "unavailable";
    renderBound();
    return;
  }
  E.boundState = "waiting";
  renderBound();
  boundTimer = setTimeout(() => {
    const edit = E.edit;
    if (!E.solve || E.solve.status !== "ok" || E.solveEdit !== edit) return;
    E.boundState = "running"; renderBound();
    post("/api/bound", body()).then(res => {
      if (edit !== E.edit || res.j.status === "stale") return;
      if (res.ok && res.j.status === "unavailable") { E.bound = null; E.boundEdit = edit; E.boundState = "unavailable"; }
      else if (res.ok && res.j.status === "ok") {
        E.bound = res.j; E.boundEdit = edit; E.boundState = "ok";
        if (E.editTime[edit] !== undefined) E.boundLatency.push({edit, ms: performance.now() - E.editTime[edit]});
      }
      else { E.bound = null; E.boundEdit = edit; E.boundState = "failed"; E.boundError = res.j.error || res.j.message; }
      renderBound();
    }).catch(() => { if (edit === E.edit) { E.boundState = "failed"; renderBound(); } });
  }, BOUND_DEBOUNCE_MS);
}

// Every change of the scenario or the controls goes through here.
function edited() {
  E.edit += 1;
  E.editTime[E.edit] = performance.now();
  clearTimeout(boundTimer);
  E.boundState = "waiting";
  markStale();
  updateDownloads();
  kickSolve();
}

function showNetError(err) {
  E.error = {edit: E.edit, message: `cannot reach the explorer server (${err}); is uav-secrecy explore still running?`};
  render();
}

// ------------------------------------------------------------------ rendering
function markStale() {
  const planCurrent = E.solveEdit === E.edit;
  for (const id of ["traj-layer", "jammer-layer", "chart-z", "chart-p", "chart-r", "numbers"]) {
    const n = document.getElementById(id);
    if (n) n.classList.toggle("stale", !planCurrent);
  }
  const heatCurrent = E.heatKey === heatKeyNow(), staticCurrent = E.statKey === staticKeyNow();
  for (const [id, current] of [["heat-layer", heatCurrent], ["static-layer", staticCurrent], ["static-opt", staticCurrent]]) {
    const n = document.getElementById(id);
    if (n) n.classList.toggle("stale", !current);
  }
  renderNodes();
  setStatus();
}

function setStatus() {
  const st = document.getElementById("status");
  if (E.solveEdit !== E.edit) { st.textContent = "solving…"; st.dataset.state = "busy"; return; }
  if (E.error) { st.textContent = "edit refused"; st.dataset.state = "error"; return; }
  if (E.solve && E.solve.status === "infeasible") {
    st.textContent = "no feasible plan: T is too short"; st.dataset.state = "error"; return;
  }
  const last = E.latency.length ? E.latency[E.latency.length - 1] : null;
  const s = E.solve;
  let t = "up to date";
  if (s && s.solve_ms !== undefined) t += ` · solve ${s.solve_ms.toFixed(0)} ms`;
  if (last && last.edit === E.edit) t += ` · edit → screen ${last.ms.toFixed(0)} ms`;
  st.textContent = t; st.dataset.state = "ok";
}

function render() {
  enableDownloads();
  renderMessage();
  renderNodes();
  renderPlan();
  renderJammer();
  renderNumbers();
  renderCharts();
  renderBound();
  markStale();
}

function renderMessage() {
  const m = document.getElementById("message");
  clear(m);
  m.hidden = true;
  if (E.error && E.error.edit === E.edit) {
    m.hidden = false; m.dataset.kind = "error";
    m.textContent = "error: " + E.error.message;
  } else if (E.notice && E.notice.edit === E.edit) {   // a refused gesture; the plan stays valid
    m.hidden = false; m.dataset.kind = "notice";
    m.textContent = "error: " + E.notice.message;
  } else if (E.solve && E.solve.status === "infeasible" && E.solveEdit === E.edit) {
    m.hidden = false; m.dataset.kind = "infeasible";
    m.appendChild(document.createTextNode("error: " + E.solve.message));
    const T = E.solve.shortest_feasible_s;
    if (T !== null && T !== undefined) {
      const b = document.createElement("button");
      b.id = "use-shortest"; b.type = "button"; b.textContent = `use the shortest feasible duration, ${T} s`;
      b.onclick = () => { E.controls["mission.duration_s"] = T; syncControls(); edited(); };
      m.appendChild(b);
    }
  }
  for (const [id, key] of FIELDS) {
    const bad = E.error && E.error.edit === E.edit && E.error.message.startsWith(key + ":");
    document.getElementById(id).classList.toggle("invalid", !!bad);
  }
}

function mapLayer(id) {
  const svg = document.getElementById("map");
  let g = document.getElementById(id);
  if (!g) g = el("g", {id}, svg);
  return g;
}

function initMap() {
  const svg = document.getElementById("map");
  clear(svg);
  // drawing order = layer order
  for (const id of ["heat-layer", "grid-layer", "disk-layer", "jammer-layer", "traj-layer", "static-layer", "node-layer"]) mapLayer(id);
}

function niceStep(span, n) {
  const raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

function renderGrid() {
  const g = mapLayer("grid-layer");
  clear(g);
  const [x0, x1, y0, y1] = E.extent;
  const step = niceStep(x1 - x0, 6);
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
    el("line", {x1: px(x), x2: px(x), y1: 0, y2: MAP_H, stroke: "#fff", "stroke-opacity": 0.25}, g);
    if (px(x) < MAP_W - 30) el("text", {x: px(x) + 2, y: MAP_H - 4}, g).textContent = `${Math.round(x)}`;
  }
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
    el("line", {x1: 0, x2: MAP_W, y1: py(y), y2: py(y), stroke: "#fff", "stroke-opacity": 0.25}, g);
    el("text", {x: 3, y: py(y) - 3}, g).textContent = `${Math.round(y)}`;
  }
  el("text", {x: MAP_W - 40, y: MAP_H - 18}, g).textContent = "x (m)";
  el("text", {x: 3, y: 12}, g).textContent = "y (m)";
}

function renderHeat() {
  const g = mapLayer("heat-layer");
  clear(g);
  const h = E.heat;
  if (!h) return;
  const nx = h.x_m.length, ny = h.y_m.length;
  const canvas = document.createElement("canvas");
  canvas.width = nx; canvas.height = ny;
  const ctx = canvas.getContext("2d");
  const img = ctx.createImageData(nx, ny);
  const vmax = h.rate_max_bps_hz > 0 ? h.rate_max_bps_hz : 1;
  for (let j = 0; j < ny; j++) {
    const row = h.rate_bps_hz[j];
    for (let i = 0; i < nx; i++) {
      const c = cmap(VIRIDIS, row[i] / vmax), k = 4 * ((ny - 1 - j) * nx + i);
      img.data[k] = c[0]; img.data[k + 1] = c[1]; img.data[k + 2] = c[2]; img.data[k + 3] = 255;
    }
  }
  ctx.putImageData(img, 0, 0);
  const dx = nx > 1 ? h.x_m[1] - h.x_m[0] : 1, dy = ny > 1 ? h.y_m[1] - h.y_m[0] : 1;
  const xa = px(h.x_m[0] - dx / 2), xb = px(h.x_m[nx - 1] + dx / 2);
  const ya = py(h.y_m[ny - 1] + dy / 2), yb = py(h.y_m[0] - dy / 2);
  el("image", {href: canvas.toDataURL(), x: xa, y: ya, width: xb - xa, height: yb - ya,
               preserveAspectRatio: "none"}, g);
  renderLegend();
}

function renderStatic(edit) {
  const g = mapLayer("static-layer");
  clear(g);
  const h = E.stat;
  if (!h) return;
  const [x, y] = h.static.position_m;
  const cx = px(x), cy = py(y), r = 11, pts = [];
  for (let k = 0; k < 10; k++) {
    const a = -Math.PI / 2 + k * Math.PI / 5, rr = k % 2 ? r * 0.45 : r;
    pts.push(`${cx + rr * Math.cos(a)},${cy + rr * Math.sin(a)}`);
  }
  el("polygon", {points: pts.join(" "), fill: "#fff", stroke: "#000", "stroke-width": 1.2, id: "static-point"}, g)
    .appendChild(el("title", {})).textContent = "optimal quasi-stationary point";
  const s = h.static;
  const t = document.getElementById("static-text");
  t.textContent = `${fmt(s.secrecy_rate_bps_hz, 4)} bps/Hz at (${fmt(s.position_m[0], 1)}, ${fmt(s.position_m[1], 1)}, ` +
                  `${fmt(s.position_m[2], 1)}) m, p = ${fmt(s.power_w, 3)} W (P = ${h.power_dbm} dBm, ${h.mode})`;
  if (edit !== undefined) document.getElementById("static-opt").dataset.edit = String(edit);
}

// Uncertainty disks of the robust design: each node lies somewhere in a disk of the given radius and the
// plan is optimised for the worst case. The eavesdroppers' radius is a control of the page (one number for
// all, or one per eavesdropper); receivers' radii come from the scenario file.
function radiiList(value, count) {
  if (Array.isArray(value)) return value.map(v => Number(v) || 0);
  const r = Number(value) || 0;
  return Array(count).fill(r);
}
function uncertaintyDisks() {
  const n = E.scenario.nodes, out = [];
  const re = radiiList(E.controls["nodes.eavesdropper_uncertainty_m"], n.eavesdroppers.length);
  n.eavesdroppers.forEach((p, i) => { if (re[i] > 0) out.push({kind: "eavesdroppers", x: p[0], y: p[1], r: re[i]}); });
  const rr = radiiList(n.receiver_uncertainty_m, n.receivers.length);
  n.receivers.forEach((p, i) => { if (rr[i] > 0) out.push({kind: "receivers", x: p[0], y: p[1], r: rr[i]}); });
  return out;
}

function renderDisks() {
  const g = mapLayer("disk-layer");
  clear(g);
  for (const d of uncertaintyDisks()) {
    const c = d.kind === "eavesdroppers" ? "#d62728" : "#1f77b4";
    el("ellipse", {cx: px(d.x), cy: py(d.y), rx: Math.abs(px(d.x + d.r) - px(d.x)), ry: Math.abs(py(d.y + d.r) - py(d.y)),
                   fill: "#fff", "fill-opacity": 0.35, stroke: c, "stroke-width": 1.5, "stroke-dasharray": "4 3",
                   class: `disk ${d.kind}`}, g);
  }
}

// Per-node radius lists follow the nodes when one is added or removed.
function radiiFollow(kind, op, index) {
  const holder = kind === "eavesdroppers" ? E.controls : E.scenario.nodes;
  const key = kind === "eavesdroppers" ? "nodes.eavesdropper_uncertainty_m" : "receiver_uncertainty_m";
  const v = holder[key];
  if (!Array.isArray(v)) return;
  if (op === "add") v.push(v.length ? v[v.length - 1] : 0); else v.splice(index, 1);
  if (kind === "eavesdroppers") syncControls();
}

function nodeShape(kind, x, y, g) {
  if (kind === "receivers") {
    el("polygon", {points: `${x},${y - 9} ${x - 8},${y + 6} ${x + 8},${y + 6}`, fill: "#1f77b4", stroke: "#000"}, g);
  } else if (kind === "eavesdroppers") {
    el("path", {d: `M${x - 7},${y - 7} L${x + 7},${y + 7} M${x + 7},${y - 7} L${x - 7},${y + 7}`,
                stroke: "#000", "stroke-width": 6, "stroke-linecap": "round"}, g);
    el("path", {d: `M${x - 7},${y - 7} L${x + 7},${y + 7} M${x + 7},${y - 7} L${x - 7},${y + 7}`,
                stroke: "#d62728", "stroke-width": 4, "stroke-linecap": "round"}, g);
  } else if (kind === "start") {
    el("circle", {cx: x, cy: y, r: 7, fill: "#fff", stroke: "#000", "stroke-width": 2}, g);
  } else if (kind === "jammer-start") {
    el("circle", {cx: x, cy: y, r: 6.5, fill: "#fff", stroke: JAMMER_COLOUR, "stroke-width": 3.5}, g);
  } else if (kind === "jammer-end") {
    el("rect", {x: x - 6, y: y - 6, width: 12, height: 12, fill: JAMMER_COLOUR, stroke: "#000", "stroke-width": 1.2}, g);
  } else if (kind === "jammer-fixed") {
    el("polygon", {points: `${x},${y - 9} ${x + 9},${y} ${x},${y + 9} ${x - 9},${y}`, fill: JAMMER_COLOUR, stroke: "#000",
                   "stroke-width": 1.2}, g);
  } else {
    el("rect", {x: x - 6.5, y: y - 6.5, width: 13, height: 13, fill: "#000"}, g);
  }
  el("circle", {cx: x, cy: y, r: 13, fill: "transparent"}, g);  // a larger grab area
}

function nodeList() {
  const s = E.scenario, out = [];
  s.nodes.receivers.forEach((p, i) => out.push({kind: "receivers", index: i, x: p[0], y: p[1]}));
  s.nodes.eavesdroppers.forEach((p, i) => out.push({kind: "eavesdroppers", index: i, x: p[0], y: p[1]}));
  out.push({kind: "start", index: 0, x: s.mission.start_m[0], y: s.mission.start_m[1]});
  out.push({kind: "end", index: 0, x: s.mission.end_m[0], y: s.mission.end_m[1]});
  const j = s.jammer;
  if (j && j.fixed_m) out.push({kind: "jammer-fixed", index: 0, x: j.fixed_m[0], y: j.fixed_m[1]});
  else if (j) {
    out.push({kind: "jammer-start", index: 0, x: j.start_m[0], y: j.start_m[1]});
    out.push({kind: "jammer-end", index: 0, x: j.end_m[0], y: j.end_m[1]});
  }
  return out;
}

function nodeName(n) {
  if (n.kind === "start" || n.kind === "end") return n.kind;
  if (n.kind.startsWith("jammer-")) return n.kind === "jammer-fixed" ? "static jammer" : `jammer ${n.kind.slice(7)}`;
  return `${n.kind.slice(0, -1)} ${n.index + 1}`;
}

function renderNodes() {
  if (!E.scenario) return;
  renderDisks();
  renderLegend();
  const g = mapLayer("node-layer");
  clear(g);
  for (const n of nodeList()) {
    const ng = el("g", {class: `node ${n.kind}`, "data-kind": n.kind, "data-index": n.index}, g);
    nodeShape(n.kind, px(n.x), py(n.y), ng);
    el("title", {}, ng).textContent = `${nodeName(n)} (${n.x.toFixed(1)}, ${n.y.toFixed(1)}) m`;
  }
  renderJammerControls();
}

// the flown path: start, the slots and the end (in the endpoint form the last slot is the end itself)
function flown(plan) {
  return [plan.start_m].concat(plan.trajectory_m, plan.final_waypoint_at_end ? [] : [plan.end_m]);
}

function renderPlan() {
  const g = mapLayer("traj-layer");
  clear(g);
  const s = E.solve;
  if (!s || s.status !== "ok") return;
  const plan = s.plan;
  const full = flown(plan);
  const pw = plan.power_w, pmax = Math.max(...pw, 1e-12);
  for (let k = 0; k + 1 < full.length; k++) {
    // segment k joins q[k] and q[k+1] (q[0] start, q[N+1] end): coloured by the mean power of its ends
    const mid = k === 0 ? pw[0] : (k >= pw.length ? pw[pw.length - 1] : 0.5 * (pw[k - 1] + pw[k]));
    el("line", {x1: px(full[k][0]), y1: py(full[k][1]), x2: px(full[k + 1][0]), y2: py(full[k + 1][1]),
                stroke: rgb(cmap(PLASMA, mid / pmax)), "stroke-width": 4,
                "stroke-linecap": "round"}, g);
  }
  // time markers: every 10 s (every 5 s for short missions)
  const every = plan.duration_s > 30 ? 10 : 5;
  for (let n = 1; n <= plan.slots; n++) {
    const t = n * plan.slot_s;
    if (Math.abs(t / every - Math.round(t / every)) > 1e-9) continue;
    const q = plan.trajectory_m[n - 1];
    el("circle", {cx: px(q[0]), cy: py(q[1]), r: 3.2, fill: "#fff", stroke: "#000"}, g);
    el("text", {x: px(q[0]) + 6, y: py(q[1]) - 5, class: "tmark", fill: "#000", stroke: "#fff",
                "stroke-width": 3, "paint-order": "stroke"}, g).textContent = `${t.toFixed(0)} s`;
  }
  g.dataset.edit = String(E.solveEdit);
  renderLegend();
}

// The jammer's flown path (start, slots, end), thicker where it jams harder, with a dot every 10 s (the
// transmitter's time marks): both UAVs at the same time. A static jammer is its marker alone.
function renderJammer() {
  const g = mapLayer("jammer-layer");
  clear(g);
  const s = E.solve;
  if (!s || s.status !== "ok" || !s.jammer) return;
  const jam = s.jammer;
  if (!jam.static) {
    const path = jam.path_m, pw = jam.power_w, pmax = Math.max(...pw, 1e-12);
    const width = (k) => {
      const p = k === 0 ? pw[0] : (k >= pw.length ? pw[pw.length - 1] : 0.5 * (pw[k - 1] + pw[k]));
      return 3 + 4 * p / pmax;
    };
    for (const [colour, extra] of [["#333", 1.6], [JAMMER_COLOUR, 0]]) {
      for (let k = 0; k + 1 < path.length; k++) {
        el("line", {x1: px(path[k][0]), y1: py(path[k][1]), x2: px(path[k + 1][0]), y2: py(path[k + 1][1]),
                    stroke: colour, "stroke-width": width(k) + extra, "stroke-linecap": "round",
                    class: extra ? "jammer-outline" : "jammer-path"}, g);
      }
    }
    const plan = s.plan, every = plan.duration_s > 30 ? 10 : 5;
    for (let n = 1; n <= plan.slots; n++) {
      const t = n * plan.slot_s;
      if (Math.abs(t / every - Math.round(t / every)) > 1e-9) continue;
      const q = path[n];
      el("circle", {cx: px(q[0]), cy: py(q[1]), r: 2.6, fill: "#fff", stroke: JAMMER_COLOUR, "stroke-width": 1.5}, g);
    }
  }
  g.dataset.edit = String(E.solveEdit);
}

function hasJammer() { return !!(E.scenario && E.scenario.jammer); }
function schemesNow() {
  if (!hasJammer()) return E.initial.single_schemes;
  return E.scenario.jammer.fixed_m ? E.initial.static_jammer_schemes : E.initial.jammer_schemes;
}

// "add jammer" puts a flying jammer near the transmitter's start and end (service.default_jammer), or back
// the one "remove jammer" took out; the scheme menu follows (the jammer's schemes, or the single-UAV ones).
function defaultJammer() {
  const m = E.scenario.mission, off = E.initial.jammer_offsets_m;
  const at = (p, d) => p.map((v, i) => Math.round((v + d[i]) * 10) / 10);
  return {start_m: at(m.start_m, off.start_m), end_m: at(m.end_m, off.end_m)};
}
function toggleJammer() {
  const s = E.scenario;
  if (s.jammer) { E.removedJammer = s.jammer; delete s.jammer; }
  else { s.jammer = E.removedJammer || defaultJammer(); E.removedJammer = null; }
  renderSchemeOptions();
  edited();
}
function renderSchemeOptions() {
  const sel = document.getElementById("scheme"), list = schemesNow();
  if (!list.includes(E.scheme)) E.scheme = "proposed";
  clear(sel);
  for (const s of list) { const o = document.createElement("option"); o.value = s; o.textContent = s; sel.appendChild(o); }
  sel.value = E.scheme;
}
function renderJammerControls() {
  const b = document.getElementById("jammer-toggle");
  b.textContent = hasJammer() ? "remove jammer" : "add jammer";
  b.dataset.jammer = hasJammer() ? "on" : "off";
  document.getElementById("static-note").hidden = !hasJammer();
}

function renderLegend() {
  const lg = document.getElementById("legend");
  clear(lg);
  const add = (html) => { const s = document.createElement("span"); s.innerHTML = html; lg.appendChild(s); };
  add('<span class="sw" style="background:#1f77b4"></span>receiver');
  add('<span class="sw" style="background:#d62728"></span>eavesdropper');
  add('<span class="sw" style="background:#fff;border:1px solid #000;border-radius:50%"></span>start ' +
      '<span class="sw" style="background:#000"></span>end');
  const j = hasJammer() ? E.scenario.jammer : null;
  if (j && j.fixed_m) {
    add(`<span class="sw" style="background:${JAMMER_COLOUR};border:1px solid #000;transform:rotate(45deg) scale(0.8)"></span>static jammer`);
  } else if (j) {
    add(`<span class="sw" style="background:#fff;border:2.5px solid ${JAMMER_COLOUR};border-radius:50%;box-sizing:border-box"></span>jammer start ` +
        `<span class="sw" style="background:${JAMMER_COLOUR};border:1px solid #000;box-sizing:border-box"></span>jammer end`);
  }
  add('☆ quasi-stationary optimum' + (j ? ' (transmitter alone)' : ''));
  if (uncertaintyDisks().length) add('<span class="sw" style="border:1.5px dashed #d62728;border-radius:50%"></span>location uncertainty (worst case)');
  const grad = (stops) => `linear-gradient(to right, ${stops.map(rgb).join(",")})`;
  if (E.heat) add(`heat map: secrecy rate at optimal altitude, 0 <span class="sw" style="width:5em;background:${grad(VIRIDIS)}"></span> ` +
                  `${fmt(E.heat.rate_max_bps_hz, 2)} bps/Hz (P = ${E.heat.power_dbm} dBm${j ? ", transmitter alone" : ""})`);
  if (E.solve && E.solve.status === "ok") {
    const pmax = Math.max(...E.solve.plan.power_w);
    add(`trajectory by power, 0 <span class="sw" style="width:5em;background:${grad(PLASMA)}"></span> ${fmt(pmax, 2)} W; dots every 10 s`);
    const jam = E.solve.jammer;
    if (jam && !jam.static) {
      add(`<span class="sw" style="background:${JAMMER_COLOUR};height:0.35em;vertical-align:0.15em;border:1px solid #000"></span>` +
          `jammer path, thicker where it jams harder (peak ${fmt(Math.max(...jam.power_w), 3)} W); dots every 10 s`);
    }
  }
}

function renderNumbers() {
  const s = E.solve;
  const avg = document.getElementById("avg-rate");
  const tb = document.querySelector("#rates tbody");
  clear(tb);
  const infeasible = !!s && s.status === "infeasible";
  avg.classList.toggle("message", infeasible);          // the reason in place of the number
  document.getElementById("avg-unit").hidden = infeasible;
  const noJam = document.getElementById("no-jammer-rate");
  const withJammer = !!s && s.status === "ok" && s.no_jammer_rate_bps_hz !== undefined;
  noJam.hidden = !withJammer;
  noJam.textContent = withJammer ? `without jammer: ${fmt(s.no_jammer_rate_bps_hz, 4)} bps/Hz` : "";
  noJam.dataset.value = withJammer ? String(s.no_jammer_rate_bps_hz) : "";
  if (!s || s.status !== "ok") {
    document.getElementById("nominal-rate").textContent = "";
    avg.textContent = infeasible ? s.message : "–";
    avg.dataset.value = ""; avg.dataset.edit = String(E.solveEdit);
    return;
  }
  const nominal = s.plan.nominal_average_secrecy_rate_bps_hz;
  document.getElementById("nominal-rate").textContent = (nominal === undefined || nominal === null) ? "" :
    ` worst case over the uncertainty disks; ${fmt(nominal, 4)} bps/Hz at the nominal positions`;
  avg.textContent = fmt(s.plan.average_secrecy_rate_bps_hz, 4);
  avg.dataset.value = String(s.plan.average_secrecy_rate_bps_hz);
  avg.dataset.edit = String(E.solveEdit);
  for (const name of s.schemes || E.initial.schemes) {
    const tr = document.createElement("tr");
    if (name === E.scheme) tr.className = "chosen";
    const v = s.rates[name];
    tr.innerHTML = `<td>${name}${name === "2d" ? ` (z = ${E.initial.fixed_altitude_m} m)` : ""}</td>` +
      `<td data-scheme="${name}">${v === null || v === undefined ? (s.notes[name] ? "infeasible" : "–") : fmt(v, 4)}</td>`;
    tb.appendChild(tr);
  }
}

function renderBound() {
  const b = document.getElementById("bound"), t = document.getElementById("bound-text");
  b.dataset.state = E.boundState;
  if (E.boundState === "ok" && E.bound && E.boundEdit === E.edit) {
    const b_ = E.bound;
    t.textContent = `${fmt(b_.upper_bound_bps_hz, 4)} bps/Hz; the ${b_.scheme} plan is within ` +
                    `${fmt(100 * b_.gap, 2)} % of the best possible (a fixed budget of ` +
                    `${Number(b_.work_limit).toPrecision(2)} cell operations, ${b_.budget_s} s at the reference ` +
                    `speed: the same bound on any machine; it took ${fmt(b_.bound_ms / 1000, 1)} s here)`;
    b.dataset.edit = String(E.boundEdit);
  } else if (E.boundState === "running" || E.boundState === "waiting") {
    t.textContent = "certifying…"; b.dataset.edit = "-1";
  } else if (E.boundState === "unavailable") {
    t.textContent = E.initial.no_jamming_certificate; b.dataset.edit = String(E.boundEdit);
  } else if (E.boundState === "infeasible") {
    t.textContent = "not computed: there is no feasible plan to certify"; b.dataset.edit = "-1";
  } else if (E.boundState === "failed") {
    t.textContent = "not available" + (E.boundError ? ` (${E.boundError})` : ""); b.dataset.edit = "-1";
  } else { t.textContent = "–"; b.dataset.edit = "-1"; }
}

// A time chart: the series ys (colour opts.color), opts.extra series on the same axis, opts.right one series on
// its own axis at the right (its ticks in its colour), grey dashed opts.hlines and coloured dotted opts.marks
// ([{y, color}]), and opts.labels ([{text, color}]) right-aligned on the title line.
function chart(id, xs, ys, opts) {
  const svg = document.getElementById(id);
  clear(svg);
  const right = opts.right;
  const W = 460, H = 150, L = 52, R = right ? 46 : 10, T = 18, B = 28;
  el("text", {x: L, y: 12}, svg).textContent = opts.title;
  let lx = W - 4;
  for (const lab of (opts.labels || []).slice().reverse()) {
    const t = el("text", {x: lx, y: 12, "text-anchor": "end", style: `fill:${lab.color}`, class: "series-label"}, svg);
    t.textContent = lab.text;
    lx -= 6 * lab.text.length + 10;
  }
  if (!xs.length) return;
  const marks = (opts.marks || []).map(m => m.y), extra = opts.extra || [];
  const all = ys.concat(...extra.map(e => e.ys), opts.hlines || [], marks);
  let lo = Math.min(...all), hi = Math.max(...all);
  if (opts.zero) lo = Math.min(lo, 0);
  if (hi - lo < 1e-9) { hi += 1; lo -= opts.zero ? 0 : 1; }
  const pad = 0.05 * (hi - lo); hi += pad; if (!opts.zero) lo -= pad;
  const xmax = Math.max(...xs);
  const X = (v) => L + v / xmax * (W - L - R), Y = (v) => T + (hi - v) / (hi - lo) * (H - T - B);
  const ax = el("g", {class: "axis"}, svg);
  el("line", {x1: L, x2: W - R, y1: H - B, y2: H - B}, ax);
  el("line", {x1: L, x2: L, y1: T, y2: H - B}, ax);
  const xs_ = niceStep(xmax, 6), ys_ = niceStep(hi - lo, 4);
  for (let v = 0; v <= xmax + 1e-9; v += xs_) {
    el("line", {x1: X(v), x2: X(v), y1: H - B, y2: H - B + 4}, ax);
    el("text", {x: X(v) - 6, y: H - B + 15}, ax).textContent = `${+v.toFixed(6)}`;
  }
  for (let v = Math.ceil(lo / ys_) * ys_; v <= hi + 1e-9; v += ys_) {
    el("line", {x1: L - 4, x2: L, y1: Y(v), y2: Y(v)}, ax);
    el("text", {x: 2, y: Y(v) + 4}, ax).textContent = `${+v.toPrecision(4)}`;
  }
  el("text", {x: (W + L) / 2 - 20, y: H - 1}, ax).textContent = "time (s)";
  for (const h of opts.hlines || []) el("line", {x1: L, x2: W - R, y1: Y(h), y2: Y(h), stroke: "#999", "stroke-dasharray": "3 3"}, svg);
  for (const m of opts.marks || []) {
    el("line", {x1: L, x2: W - R, y1: Y(m.y), y2: Y(m.y), stroke: m.color, "stroke-width": 1.5, "stroke-dasharray": "2 3",
                class: "mark"}, svg);
  }
  const line = (xv, yv, Yf, step) => {
    let d = "";
    if (step) {
      const dt = xv.length > 1 ? xv[1] - xv[0] : 1;
      xv.forEach((x, i) => { d += `${i ? "L" : "M"}${X(Math.max(x - dt / 2, 0))},${Yf(yv[i])} L${X(Math.min(x + dt / 2, xmax))},${Yf(yv[i])} `; });
    } else xv.forEach((x, i) => { d += `${i ? "L" : "M"}${X(x)},${Yf(yv[i])} `; });
    return d;
  };
  for (const e of extra) el("path", {d: line(e.xs, e.ys, Y, e.step), fill: "none", stroke: e.color, "stroke-width": 1.8,
                                     class: e.name || ""}, svg);
  if (right) {
    const rhi = Math.max(...right.ys, 0) > 1e-12 ? Math.max(...right.ys) * 1.05 : 1;
    const Yr = (v) => T + (rhi - v) / rhi * (H - T - B);
    const rax = el("g", {class: "axis right-axis"}, svg);
    el("line", {x1: W - R, x2: W - R, y1: T, y2: H - B, style: `stroke:${right.color}`}, rax);
    const step = niceStep(rhi, 4);
    for (let v = 0; v <= rhi + 1e-12; v += step) {
      el("line", {x1: W - R, x2: W - R + 4, y1: Yr(v), y2: Yr(v), style: `stroke:${right.color}`}, rax);
      el("text", {x: W - R + 6, y: Yr(v) + 4, style: `fill:${right.color}`}, rax).textContent = `${+v.toPrecision(3)}`;
    }
    el("path", {d: line(right.xs, right.ys, Yr, right.step), fill: "none", stroke: right.color, "stroke-width": 1.8,
                class: right.name || ""}, svg);
  }
  el("path", {d: line(xs, ys, Y, opts.step), fill: "none", stroke: opts.color, "stroke-width": 1.8}, svg);
}

function renderCharts() {
  const s = E.solve;
  if (!s || s.status !== "ok") {
    chart("chart-z", [], [], {title: "altitude z (m)"});
    chart("chart-p", [], [], {title: "transmit power (W)"});
    chart("chart-r", [], [], {title: "per-slot secrecy rate (bps/Hz)"});
    return;
  }
  const plan = s.plan, n = plan.slots, dt = plan.slot_s;
  const tf = [], zf = [], ts = [];
  const full = flown(plan);
  full.forEach((q, i) => { tf.push(i * dt); zf.push(q[2]); });
  for (let k = 1; k <= n; k++) ts.push(k * dt);
  const u = E.scenario.uav, jam = s.jammer;
  const z = {title: "altitude z (m)", color: "#ff7f0e", hlines: [u.altitude_min_m, u.altitude_max_m]};
  const p = {title: `transmit power (W); average ${fmt(plan.average_power_w, 3)} W`, color: "#9467bd", step: true, zero: true};
  const r = {title: `per-slot secrecy rate (bps/Hz); average ${fmt(plan.average_secrecy_rate_bps_hz, 4)}`,
             color: "#8c564b", step: true, zero: true, hlines: [plan.average_secrecy_rate_bps_hz]};
  if (jam) {   // the jammer: its altitude, its power on its own axis, the average rate without it
    const tj = jam.static ? ts : jam.path_m.map((q, i) => i * dt);
    z.extra = [{xs: tj, ys: jam.path_m.map(q => q[2]), color: JAMMER_COLOUR, name: "jammer-altitude"}];
    z.labels = [{text: "— transmitter", color: "#ff7f0e"}, {text: "— jammer", color: JAMMER_COLOUR}];
    const pj = jam.power_w, mean = pj.reduce((a, b) => a + b, 0) / pj.length;
    p.right = {xs: ts, ys: pj, color: JAMMER_COLOUR, step: true, name: "jammer-power"};
    p.labels = [{text: `jamming (W, right): avg ${fmt(mean, 3)}`, color: JAMMER_COLOUR}];
    r.marks = [{y: s.no_jammer_rate_bps_hz, color: JAMMER_COLOUR}];
    r.labels = [{text: `··· without jammer ${fmt(s.no_jammer_rate_bps_hz, 4)}`, color: JAMMER_COLOUR}];
  }
  chart("chart-z", tf, zf, z);
  chart("chart-p", ts, plan.power_w, p);
  chart("chart-r", ts, plan.secrecy_rate_bps_hz, r);
}

function enableDownloads() {
  const valid = !E.error && E.solveEdit === E.edit, planned = valid && E.solve && E.solve.status === "ok";
  document.getElementById("dl-toml").classList.toggle("disabled", !valid);
  for (const id of ["dl-plan", "dl-fig-plan", "dl-fig-map"]) document.getElementById(id).classList.toggle("disabled", !planned);
}

function updateDownloads() {
  const state = encodeURIComponent(JSON.stringify(body()));
  document.getElementById("dl-toml").href = `/api/scenario.toml?state=${state}`;
  document.getElementById("dl-plan").href = `/api/plan.json?state=${state}`;
  document.getElementById("dl-fig-plan").href = `/api/figure.png?state=${encodeURIComponent(JSON.stringify(body({which: "plan"})))}`;
  document.getElementById("dl-fig-map").href = `/api/figure.png?state=${encodeURIComponent(JSON.stringify(body({which: "map"})))}`;
}

// ------------------------------------------------------------------ interaction
let drag = null, lastDown = null;
function onMapPointerDown(evt) {
  if (!E.scenario) return;
  const target = evt.target.closest ? evt.target.closest(".node") : null;
  const s = E.scenario;
  if (E.tool === "move" && target) {
    const kind = target.dataset.kind, index = Number(target.dataset.index), now = performance.now();
    if (lastDown && lastDown.kind === kind && lastDown.index === index && now - lastDown.t < 450) {
      lastDown = null;                       // a double click removes the node
      removeNode(kind, index);
      return;
    }
    lastDown = {kind, index, t: now};
    drag = {kind, index, id: evt.pointerId};
    target.classList.add("dragging");
    document.getElementById("map").setPointerCapture(evt.pointerId);
    evt.preventDefault();
  } else if (E.tool === "remove" && target) {
    removeNode(target.dataset.kind, Number(target.dataset.index));
  } else if (E.tool.startsWith("add-") && !target) {
    const kind = E.tool.slice(4);
    s.nodes[kind].push(world(evt));
    radiiFollow(kind, "add");
    edited();
  }
}
function removeNode(kind, index) {
  const s = E.scenario;
  if (kind.startsWith("jammer-")) {
    E.notice = {edit: E.edit, message: `jammer.${kind.slice(7)}_m: the jammer's ${kind === "jammer-fixed" ? "point" : kind.slice(7) + " point"} ` +
                                       `cannot be removed alone; drag it, or use "remove jammer"`};
    renderMessage(); return;
  }
  if (kind !== "receivers" && kind !== "eavesdroppers") {
    E.notice = {edit: E.edit, message: `mission.${kind}_m: the ${kind} point cannot be removed; drag it instead`};
    renderMessage(); return;
  }
  if (kind === "receivers" && s.nodes.receivers.length <= 1) {
    E.notice = {edit: E.edit, message: "nodes.receivers: the last receiver cannot be removed; add another one first"};
    renderMessage(); return;
  }
  s.nodes[kind].splice(index, 1);
  radiiFollow(kind, "remove", index);
  edited();
}
function onPointerMove(evt) {
  if (!drag || evt.pointerId !== drag.id) return;
  const [x, y] = world(evt);
  const s = E.scenario;
  if (drag.kind === "start" || drag.kind === "end") {
    const key = drag.kind === "start" ? "start_m" : "end_m";
    if (s.mission[key][0] === x && s.mission[key][1] === y) return;
    s.mission[key] = [x, y, s.mission[key][2]];
  } else if (drag.kind.startsWith("jammer-")) {
    const key = drag.kind.slice(7) + "_m", p = s.jammer[key];
    if (p[0] === x && p[1] === y) return;
    s.jammer[key] = [x, y, p[2]];
  } else {
    const p = s.nodes[drag.kind][drag.index];
    if (p[0] === x && p[1] === y) return;
    s.nodes[drag.kind][drag.index] = [x, y];
  }
  lastDown = null;                           // a drag is not half of a double click
  edited();
}
function onPointerUp(evt) {
  if (!drag || evt.pointerId !== drag.id) return;
  drag = null;
  renderNodes();
}

// The channel model lives in the scenario's [channel] table: the selector sets channel.model (free space: no
// key, as the server writes it) and drops the other models' keys; each key of the model that takes one of a
// few names (channel_models[model]) gets its own menu, default first.
function channelModel() { return E.scenario.channel.model || "free-space"; }
function setChannel(model) {
  const ch = E.scenario.channel, models = E.initial.channel_models;
  for (const m in models) for (const key in models[m]) if (m !== model) delete ch[key];
  if (model === "free-space") delete ch.model; else ch.model = model;
  for (const key in models[model] || {}) if (!(key in ch)) ch[key] = models[model][key][0];
}
function renderChannelOptions() {
  const box = document.getElementById("channel-options");
  clear(box);
  const choices = E.initial.channel_models[channelModel()] || {};
  for (const key in choices) {
    const label = document.createElement("label");
    label.textContent = `${key} `;
    const sel = document.createElement("select");
    sel.id = `channel-${key}`;
    for (const v of choices[key]) { const o = document.createElement("option"); o.value = v; o.textContent = v; sel.appendChild(o); }
    sel.value = E.scenario.channel[key] || choices[key][0];
    sel.onchange = (e) => { E.scenario.channel[key] = e.target.value; edited(); };
    label.appendChild(sel);
    box.appendChild(label);
  }
}

function syncControls() {
  document.getElementById("channel").value = channelModel();
  renderChannelOptions();
  document.getElementById("mode").value = E.controls["nodes.eavesdropper_mode"];
  renderSchemeOptions();
  document.getElementById("duration").value = E.controls["mission.duration_s"];
  document.getElementById("power").value = E.controls["mission.average_power_dbm"];
  document.getElementById("slot").value = E.controls["mission.slot_s"];
  document.getElementById("radius").value = showValue(E.controls["nodes.eavesdropper_uncertainty_m"]);
}

function bindControls() {
  const sel = document.getElementById("scheme");
  document.getElementById("mode").onchange = (e) => { E.controls["nodes.eavesdropper_mode"] = e.target.value; edited(); };
  sel.onchange = (e) => { E.scheme = e.target.value; edited(); };
  const chan = document.getElementById("channel");
  clear(chan);
  for (const m in E.initial.channel_models) { const o = document.createElement("option"); o.value = m; o.textContent = m; chan.appendChild(o); }
  chan.onchange = (e) => { setChannel(e.target.value); renderChannelOptions(); edited(); };
  for (const [id, key] of FIELDS) {
    const inp = document.getElementById(id);
    const apply = () => {
      const v = parseMaybe(inp.value);
      if (JSON.stringify(v) === JSON.stringify(E.controls[key])) return;
      E.controls[key] = v; edited();
    };
    inp.addEventListener("change", apply);
    inp.addEventListener("keydown", (e) => { if (e.key === "Enter") apply(); });
  }
  document.querySelectorAll('input[name="tool"]').forEach(r => r.addEventListener("change", (e) => {
    E.tool = e.target.value;
    document.getElementById("map").setAttribute("class", `tool-${E.tool}`);
  }));
  document.getElementById("fit").onclick = () => { E.extent = fitExtent(); renderAll(); edited(); };
  document.getElementById("reset").onclick = () => { start(E.initial); edited(); };
  document.getElementById("jammer-toggle").onclick = toggleJammer;
  const svg = document.getElementById("map");
  svg.addEventListener("pointerdown", onMapPointerDown);
  svg.addEventListener("pointermove", onPointerMove);
  svg.addEventListener("pointerup", onPointerUp);
  svg.addEventListener("pointercancel", onPointerUp);
}

function fitExtent() {
  const pts = nodeList();
  const xs = pts.map(p => p.x), ys = pts.map(p => p.y);
  const cx = (Math.min(...xs) + Math.max(...xs)) / 2, cy = (Math.min(...ys) + Math.max(...ys)) / 2;
  const half = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 200) / 2 * 1.24;
  return [cx - half, cx + half, cy - half, cy + half];
}

function renderAll() { renderGrid(); renderHeat(); renderStatic(); render(); }

function start(init) {
  E.name = init.name;
  E.scenario = JSON.parse(JSON.stringify(init.scenario));
  E.controls = JSON.parse(JSON.stringify(init.controls));
  E.scheme = init.scheme;
  E.extent = init.extent.slice();
  E.cells = init.cells;
  E.heat = null; E.heatKey = null; E.stat = null; E.statKey = null; E.solve = null; E.error = null;
  E.removedJammer = null;
  document.getElementById("scenario-name").textContent = `scenario '${init.name}'`;
  syncControls();
  initMap();
  renderAll();
}

async function boot() {
  try {
    const r = await fetch("/api/initial");
    E.initial = await r.json();
  } catch (err) { showNetError(err); return; }
  bindControls();
  start(E.initial);
  edited();
}
boot();
