// FORTUNE operator view. Plain JS, no dependencies: the page must work on
// a ground station without internet. Live: server-sent events from
// /api/events; replay: the whole mission from /api/replay, shown frame by
// frame under a slider. The DOM carries the values shown (data-*
// attributes) so that tests and scripts read what an operator sees.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const ACT_COLOUR = {
  ground: "#777", climb: "#7b3fe4", descend: "#7b3fe4", cruise: "#0b7285",
  hover: "#c2255c", collect: "#e8590c", landed: "#444",
};
const UAV_COLOURS = ["#1864ab", "#c92a2a", "#2b8a3e", "#862e9c", "#e67700", "#0b7285",
  "#5f3dc4", "#a61e4d", "#364fc7", "#087f5b", "#d9480f", "#495057"];

const st = {
  map: null,
  frames: [],
  alerts: new Map(),
  decisions: new Map(), // alert id -> first decision
  order: [], // alert ids in decision order (live)
  windows: null, // poi id -> [[start, end]] from the forecaster
  windowsSource: null,
  pActive: null, // poi id -> P(active) per slot, from sampled windows
  final: null,
  services: {},
  shown: -1, // index into frames (replay: the slider)
  pending: false,
};

const $ = (id) => document.getElementById(id);
const fmt = (v, d) => (v === null || v === undefined || Number.isNaN(v) ? "–" : Number(v).toFixed(d));

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function yOf(y) { return st.map.height_m - y; }

// Colour between a (p = 0) and b (p = 1), both #rrggbb.
function mix(a, b, p) {
  const c = (h, i) => parseInt(h.slice(1 + 2 * i, 3 + 2 * i), 16);
  const x = [0, 1, 2].map(i => Math.round(c(a, i) + (c(b, i) - c(a, i)) * Math.min(1, Math.max(0, p))));
  return "#" + x.map(v => v.toString(16).padStart(2, "0")).join("");
}

function active(windows, slot) {
  return (windows || []).some(([s, e]) => slot >= s && slot <= e);
}

function drawCity() {
  const m = st.map;
  const svg = $("map");
  svg.setAttribute("viewBox", `0 0 ${m.width_m} ${m.height_m}`);
  svg.innerHTML = "";
  const city = el("g", { id: "city" }, svg);
  const hMax = Math.max(1, ...m.buildings.map((b) => b[4]));
  for (const [x0, y0, x1, y1, h] of m.buildings) {
    const shade = Math.round(215 - 120 * (h / hMax));
    const r = el("rect", {
      x: x0, y: yOf(y1), width: x1 - x0, height: y1 - y0,
      fill: `rgb(${shade},${shade + 4},${shade + 12})`, "data-height": h,
    }, city);
    el("title", {}, r).textContent = `building, ${h} m`;
  }
  for (const [x, y] of m.depots) {
    el("rect", { x: x - 12, y: yOf(y) - 12, width: 24, height: 24, fill: "none", stroke: "#333", "stroke-width": 3 }, city);
  }
  el("g", { id: "pois" }, svg);
  el("g", { id: "trails" }, svg);
  el("g", { id: "alerts" }, svg);
  el("g", { id: "fleet" }, svg);
  $("scenario").textContent = m.scenario;
  $("slots").textContent = m.slots;
  $("mode").textContent = m.mode === "live" ? "live" : "replay";
  document.body.dataset.mode = m.mode;
  document.body.dataset.nUavs = m.n_uavs;
  $("n-uavs").textContent = m.n_uavs;
}

function r(m) { return Math.max(m.width_m, m.height_m) / 110; }

function drawPois(slot) {
  const g = $("pois");
  g.innerHTML = "";
  const m = st.map;
  for (const p of m.pois) {
    const truly = p.kind === "I" || active(p.windows, slot);
    const believed = p.kind === "I" ? true
      : st.windows && st.windows.has(p.id) ? active(st.windows.get(p.id), slot)
        : st.windows ? false : truly;
    // P(active) from the forecaster's sampled windows, where it gave any.
    const pa = p.kind === "II" && st.pActive && st.pActive[p.id] ? st.pActive[p.id][slot] : undefined;
    const fill = p.kind === "I" ? "#2f6fdf"
      : pa !== undefined ? mix("#d9d9d9", "#f08c00", pa)
        : believed ? "#f08c00" : "#d9d9d9";
    const c = el("circle", {
      cx: p.x, cy: yOf(p.y), r: r(m), fill,
      stroke: p.kind === "II" && truly ? "#f08c00" : "#666",
      "stroke-width": p.kind === "II" && truly ? r(m) / 2 : r(m) / 6,
      "data-poi": p.id, "data-kind": p.kind, "data-active": String(p.kind === "I" || believed),
      ...(pa !== undefined ? { "data-p-active": String(pa) } : {}),
    }, g);
    el("title", {}, c).textContent = `PoI ${p.id} (Type ${p.kind})` +
      (p.kind === "II" ? `: ${believed ? "active" : "inactive"}${st.windows ? ` (${st.windowsSource})` : ""}` +
        `${pa !== undefined ? `, P(active) ${pa.toFixed(2)}` : ""}, truly ${truly ? "active" : "inactive"}` : "");
  }
}

function visibleDecision(id, slot) {
  const d = st.decisions.get(id);
  if (!d) return null;
  return st.map.mode === "replay" && d.slot > slot ? null : d;
}

function drawAlerts(slot) {
  const g = $("alerts");
  g.innerHTML = "";
  const s = r(st.map) * 1.3;
  for (const a of st.alerts.values()) {
    if (st.map.mode === "replay" && a.start > slot) continue;
    const d = visibleDecision(a.id, slot);
    const colour = !d ? "#e6c200" : d.accepted ? "#1a7f37" : "#b42318";
    const y = yOf(a.y);
    const t = el("polygon", {
      points: `${a.x},${y - s} ${a.x - s},${y + s} ${a.x + s},${y + s}`,
      fill: colour, stroke: "#222", "stroke-width": s / 6, opacity: slot > a.end ? 0.35 : 1,
      "data-alert": a.id,
    }, g);
    el("title", {}, t).textContent = `alert ${a.id}, slots ${a.start}–${a.end}: ` +
      (d ? (d.accepted ? `accepted, UAVs ${d.group.join(", ")}` : `rejected (${d.reason})`) : "pending");
  }
}

function drawFleet(i) {
  const f = st.frames[i];
  const trails = $("trails");
  const fleet = $("fleet");
  trails.innerHTML = "";
  fleet.innerHTML = "";
  const m = st.map;
  for (const u of f.uavs) {
    const colour = UAV_COLOURS[u.id % UAV_COLOURS.length];
    const pts = [];
    for (let k = Math.max(0, i - 400); k <= i; k++) {
      const p = st.frames[k].uavs.find((v) => v.id === u.id);
      if (p) pts.push(`${p.x.toFixed(1)},${yOf(p.y).toFixed(1)}`);
    }
    el("polyline", { points: pts.join(" "), fill: "none", stroke: colour, "stroke-width": r(m) / 3, opacity: 0.6 }, trails);
    const c = el("circle", {
      cx: u.x, cy: yOf(u.y), r: r(m) * 0.9, fill: colour,
      stroke: ACT_COLOUR[u.activity] || "#000", "stroke-width": r(m) / 2.5, "data-uav": u.id,
    }, fleet);
    el("title", {}, c).textContent = `UAV ${u.id}: ${u.activity}${u.target ? " → " + u.target : ""}, h ${u.h.toFixed(1)} m`;
    const label = el("text", { x: u.x + r(m) * 1.2, y: yOf(u.y) - r(m) * 1.2, "font-size": r(m) * 2.2, fill: colour }, fleet);
    label.textContent = String(u.id);
  }
}

function drawTable(f) {
  const tb = $("uavs").tBodies[0];
  tb.innerHTML = "";
  for (const u of f.uavs) {
    const tr = tb.insertRow();
    Object.assign(tr.dataset, { uav: u.id, x: u.x, y: u.y, h: u.h, activity: u.activity, target: u.target || "" });
    for (const v of [u.id, u.activity, u.target || "", fmt(u.x, 1), fmt(u.y, 1), fmt(u.h, 1), fmt(u.energy_left_j / 1e3, 1)]) {
      tr.insertCell().textContent = v;
    }
  }
}

function drawAltitude(i) {
  const cv = $("alt");
  const ctx = cv.getContext("2d");
  const m = st.map;
  const W = cv.width, H = cv.height, padL = 40, padB = 18;
  ctx.clearRect(0, 0, W, H);
  ctx.font = "11px sans-serif";
  ctx.fillStyle = "#555";
  ctx.strokeStyle = "#ccc";
  const xs = (slot) => padL + (W - padL - 6) * (slot - m.t0) / Math.max(1, m.slots - m.t0);
  const ys = (h) => H - padB - (H - padB - 6) * h / m.h_max;
  for (const h of [0, m.h_max / 2, m.h_max]) {
    ctx.beginPath(); ctx.moveTo(padL, ys(h)); ctx.lineTo(W - 6, ys(h)); ctx.stroke();
    ctx.fillText(`${Math.round(h)} m`, 2, ys(h) + 4);
  }
  ctx.fillText(`slot ${m.t0}`, padL, H - 4);
  ctx.fillText(`${m.slots}`, W - 30, H - 4);
  if (i < 0) return;
  const ids = st.frames[i].uavs.map((u) => u.id);
  for (const id of ids) {
    ctx.strokeStyle = UAV_COLOURS[id % UAV_COLOURS.length];
    ctx.beginPath();
    let first = true;
    for (let k = 0; k <= i; k++) {
      const u = st.frames[k].uavs.find((v) => v.id === id);
      if (!u) continue;
      const x = xs(st.frames[k].slot), y = ys(u.h);
      if (first) { ctx.moveTo(x, y); first = false; } else ctx.lineTo(x, y);
    }
    ctx.stroke();
  }
  ctx.strokeStyle = "#000";
  ctx.beginPath();
  ctx.moveTo(xs(st.frames[i].slot), 4); ctx.lineTo(xs(st.frames[i].slot), H - padB); ctx.stroke();
}

function drawFeed(slot) {
  const tb = $("feed").tBodies[0];
  tb.innerHTML = "";
  let n = 0, acc = 0;
  const ids = st.map.mode === "replay" ? [...st.decisions.keys()] : st.order;
  for (const id of ids) {
    const d = visibleDecision(id, slot);
    if (!d) continue;
    n += 1;
    if (d.accepted) acc += 1;
    const tr = tb.insertRow(0);
    tr.className = d.accepted ? "accepted" : "rejected";
    Object.assign(tr.dataset, { alert: d.alert, decision: d.accepted ? "accepted" : "rejected", reason: d.reason, group: d.group.join(","), slot: d.slot });
    for (const v of [d.alert, d.slot, d.accepted ? "accepted" : "rejected", d.group.join(", "), fmt(d.delta_j, 3), d.reason, fmt(d.latency_ms, 3), fmt(d.compute_ms, 3)]) {
      tr.insertCell().textContent = v;
    }
  }
  document.body.dataset.decided = n;
  document.body.dataset.accepted = acc;
  $("m-accepted").textContent = acc;
}

function drawMetrics(f, atEnd) {
  const b = document.body.dataset;
  b.slot = f.slot;
  b.phase = f.phase;
  b.netReward = f.metrics.net_reward;
  b.f3tsr = f.metrics.f3tsr === null ? "" : f.metrics.f3tsr;
  $("slot").textContent = f.slot;
  $("phase").textContent = f.phase;
  $("m-net").textContent = fmt(f.metrics.net_reward, 3);
  $("m-f3tsr").textContent = f.metrics.f3tsr === null ? "–" : fmt(f.metrics.f3tsr, 3);
  $("m-done").textContent = f.metrics.completed;
  const alerts = st.map.mode === "replay" ? [...st.alerts.values()].filter((a) => a.start <= f.slot).length : st.alerts.size;
  b.alerts = alerts;
  $("m-alerts").textContent = alerts;
  const fin = atEnd ? st.final : null;
  $("final").hidden = !fin;
  b.done = String(!!fin);
  if (fin) {
    b.prcNr = fin.prc_nr;
    b.offF2 = fin.off_f2;
    b.f3tsrFinal = fin.f3tsr === null ? "" : fin.f3tsr;
    $("m-prc-nr").textContent = fmt(fin.prc_nr, 3);
    $("m-off-f2").textContent = fmt(fin.off_f2, 3);
    $("m-f3tsr-final").textContent = fin.f3tsr === null ? "–" : fmt(fin.f3tsr, 3);
  } else {
    delete b.prcNr; delete b.offF2; delete b.f3tsrFinal;
  }
}

function render() {
  st.pending = false;
  if (!st.map) return;
  const i = st.map.mode === "replay" ? st.shown : st.frames.length - 1;
  if (i < 0) { drawAltitude(-1); return; }
  const f = st.frames[i];
  drawPois(f.slot);
  drawAlerts(f.slot);
  drawFleet(i);
  drawTable(f);
  drawAltitude(i);
  drawFeed(f.slot);
  drawMetrics(f, st.map.mode === "replay" ? i === st.frames.length - 1 : !!st.final);
}

function schedule() {
  if (!st.pending) { st.pending = true; setTimeout(render, 0); }
}

function on(ev) {
  switch (ev.type) {
    case "reset":
      st.frames = []; st.alerts.clear(); st.decisions.clear(); st.order = [];
      st.final = null; st.windows = null; st.pActive = null; break;
    case "frame": st.frames.push(ev); break;
    case "alert": if (!st.alerts.has(ev.id)) st.alerts.set(ev.id, ev); break;
    case "decision":
      if (!st.decisions.has(ev.alert)) { st.decisions.set(ev.alert, ev); st.order.push(ev.alert); }
      break;
    case "windows": {
      st.windows = new Map();
      st.windowsSource = ev.source;
      st.pActive = ev.p_active && Object.keys(ev.p_active).length ? ev.p_active : null;
      for (const [p, s, e] of ev.windows) {
        if (!st.windows.has(p)) st.windows.set(p, []);
        st.windows.get(p).push([s, e]);
      }
      break;
    }
    case "services": {
      st.services = ev.states;
      const box = $("services");
      box.innerHTML = "";
      for (const [k, v] of Object.entries(ev.states)) {
        const s = document.createElement("span");
        s.className = v; s.dataset.service = k; s.dataset.state = v;
        s.textContent = `${k}: ${v}`;
        box.appendChild(s);
      }
      break;
    }
    case "done": st.final = ev; break;
    default: break;
  }
  schedule();
}

function live() {
  const es = new EventSource("/api/events");
  es.onopen = () => { $("phase").textContent = "connected"; };
  es.onmessage = (m) => {
    const ev = JSON.parse(m.data);
    if (ev.type === "lagged") { es.close(); setTimeout(live, 200); return; }
    on(ev);
  };
  es.onerror = () => { if (!st.frames.length) $("phase").textContent = "reconnecting…"; };
}

async function replay() {
  const rep = await (await fetch("/api/replay")).json();
  st.frames = rep.frames;
  for (const a of rep.alerts) st.alerts.set(a.id, a);
  for (const d of rep.decisions) if (!st.decisions.has(d.alert)) st.decisions.set(d.alert, d);
  st.final = rep.final;
  $("replay").hidden = false;
  const slider = $("slider");
  slider.max = Math.max(0, st.frames.length - 1);
  const want = Number(new URLSearchParams(location.search).get("slot"));
  const at = st.frames.findIndex((f) => f.slot === want);
  st.shown = at >= 0 ? at : 0;
  slider.value = st.shown;
  slider.addEventListener("input", () => { st.shown = Number(slider.value); render(); });
  let timer = null;
  const stop = () => { clearInterval(timer); timer = null; $("play").textContent = "▶ play"; };
  const start = () => {
    if (st.shown >= st.frames.length - 1) st.shown = 0;
    timer = setInterval(() => {
      if (st.shown >= st.frames.length - 1) { stop(); return; }
      st.shown += 1; slider.value = st.shown; render();
    }, 1000 / Number($("speed").value));
    $("play").textContent = "❚❚ pause";
  };
  $("play").addEventListener("click", () => (timer ? stop() : start()));
  $("speed").addEventListener("change", () => { if (timer) { stop(); start(); } });
  render();
}

async function main() {
  st.map = await (await fetch("/api/map")).json();
  drawCity();
  if (st.map.mode === "replay") await replay(); else live();
}

main().catch((e) => { $("phase").textContent = "error: " + e; document.body.dataset.error = String(e); });
