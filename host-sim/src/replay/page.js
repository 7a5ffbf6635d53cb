// hetform replay: plays back one host-sim run from the JSON in #run-data. Plain JS on canvas,
// no library, nothing loaded from the network. The data format is written by
// host-sim/src/replay/mod.rs; positions are i16 quanta about a centre, packed as base64.
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("run-data").textContent);

  // ---- unpacking --------------------------------------------------------------------------
  function bytes(b64) {
    const s = atob(b64 || "");
    const out = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }
  function int16(b64) {
    const b = bytes(b64);
    const view = new DataView(b.buffer);
    const out = new Int16Array(b.length >> 1);
    for (let i = 0; i < out.length; i++) out[i] = view.getInt16(2 * i, true);
    return out;
  }
  const MISSING = -32768;
  const N = D.robots.length;
  const T = D.track.t;
  const FRAMES = T.length;
  const FIELDS = D.track.fields;
  const POSE = int16(D.track.pose);
  const Q = bytes(D.track.q);
  const FLAGS = bytes(D.track.flags);
  const PLACES = int16(D.track.places);
  const PLACE_START = D.track.place_start;
  const QUANTUM = D.quantum;
  const CX = D.centre[0];
  const CY = D.centre[1];
  const px = (k) => CX + k * QUANTUM;
  const py = (k) => CY + k * QUANTUM;

  // For a sparse layer (particles, scans, links): the layer's entry in force at each frame.
  function entryAt(layer) {
    const at = new Int32Array(FRAMES).fill(-1);
    if (!layer) return at;
    let j = -1;
    for (let f = 0; f < FRAMES; f++) {
      while (j + 1 < layer.frames.length && layer.frames[j + 1] <= f) j++;
      at[f] = j;
    }
    return at;
  }
  const PARTICLES = D.particles ? int16(D.particles.data) : null;
  const PARTICLE_AT = entryAt(D.particles);
  const SCANS = D.scans ? bytes(D.scans.data) : null;
  const SCAN_AT = entryAt(D.scans);
  const SCAN_OFFSET = []; // per laser robot, its offset in one scan frame
  let scanRow = 0;
  if (D.scans) {
    for (const i of D.scans.robots) {
      SCAN_OFFSET[i] = scanRow;
      scanRow += D.scans.geometry[i][3];
    }
  }
  const LINKS = D.links ? bytes(D.links.data) : null;
  const LINK_AT = entryAt(D.links);
  const LINK_ROW = Math.ceil(N / 8);

  // ---- per-robot reading ------------------------------------------------------------------
  function field(f, r, k) {
    return POSE[(f * N + r) * FIELDS + k];
  }
  function lerp(a, b, s) {
    return a + (b - a) * s;
  }
  function lerpAngle(a, b, s) {
    let d = b - a;
    while (d > Math.PI) d -= 2 * Math.PI;
    while (d < -Math.PI) d += 2 * Math.PI;
    return a + d * s;
  }
  // Robot r at frame f, moved a share s of the way to frame f + 1; null before its first step.
  function robotAt(f, r, s) {
    const flags = FLAGS[f * N + r];
    if (!(flags & 1)) return null;
    const g = Math.min(f + 1, FRAMES - 1);
    const live = FLAGS[g * N + r] & 1 ? s : 0;
    const pos = (k, conv) => {
      const a = field(f, r, k);
      const b = field(g, r, k);
      if (a === MISSING) return NaN;
      return b === MISSING ? conv(a) : lerp(conv(a), conv(b), live);
    };
    const ang = (k) => {
      const a = field(f, r, k);
      const b = field(g, r, k);
      if (a === MISSING) return NaN;
      return b === MISSING ? a / 1e4 : lerpAngle(a / 1e4, b / 1e4, live);
    };
    return {
      x: pos(0, px), y: pos(1, py), theta: ang(2),
      ex: pos(3, px), ey: pos(4, py), etheta: ang(5),
      tx: pos(6, px), ty: pos(7, py),
      q: Q[f * N + r] / 255,
      holding: !!(flags & 2), lost: !!(flags & 4), stuck: !!(flags & 8), dead: !!(flags & 16),
    };
  }

  // ---- colours ----------------------------------------------------------------------------
  const colour = (i, a) => `hsla(${(i * 137.508) % 360}, 65%, 42%, ${a === undefined ? 1 : a})`;
  const KINDS = {
    collision: ["#d62728", "collision"],
    switch: ["#1f77b4", "formation switch"],
    formation: ["#17becf", "formation commanded"],
    passage: ["#9467bd", "passage"],
    stuck: ["#ff7f0e", "stuck"],
    lost: ["#8c564b", "lost"],
    found: ["#2ca02c", "found again"],
    fault: ["#111111", "fault"],
    event: ["#7f7f7f", "other"],
  };
  const kindColour = (k) => (KINDS[k] || KINDS.event)[0];

  // ---- state ------------------------------------------------------------------------------
  const el = (id) => document.getElementById(id);
  const state = {
    t: FRAMES ? T[0] : 0,
    playing: false,
    speed: 5,
    selected: -1,
    view: null, // {scale, ox, oy}: screen = (x * scale + ox, -y * scale + oy)
    lastEventIndex: -2,
  };
  const t0 = FRAMES ? T[0] : 0;
  const t1 = FRAMES ? T[FRAMES - 1] : 1;
  function frameAt(t) {
    let lo = 0;
    let hi = FRAMES - 1;
    if (FRAMES === 0 || t <= T[0]) return 0;
    if (t >= T[hi]) return hi;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (T[mid] <= t) lo = mid;
      else hi = mid;
    }
    return lo;
  }
  function share(f, t) {
    if (f + 1 >= FRAMES) return 0;
    const d = T[f + 1] - T[f];
    return d > 0 ? Math.min(1, Math.max(0, (t - T[f]) / d)) : 0;
  }

  // ---- header -----------------------------------------------------------------------------
  el("title").textContent = `${D.name}: replay`;
  el("description").textContent = D.description || "";
  if (!D.description) el("about").style.display = "none";
  el("summary").textContent =
    `${N} robots · ${D.duration_s.toFixed(1)} s · ${D.collisions} collisions · ` +
    `${FRAMES} frames of ${D.recorded_frames} recorded`;
  const scrub = el("scrub");
  scrub.max = Math.max(0, FRAMES - 1);

  // ---- events list ------------------------------------------------------------------------
  const eventsList = el("events");
  const items = D.events.map((e) => {
    const li = document.createElement("li");
    const dot = document.createElement("b");
    dot.style.background = kindColour(e[2]);
    li.appendChild(dot);
    const who = e[1] === null ? "" : `${D.robots[e[1]].name}: `;
    li.appendChild(document.createTextNode(`${e[0].toFixed(1)} s ${who}${e[3]}`));
    li.addEventListener("click", () => seek(e[0], e[1]));
    eventsList.appendChild(li);
    return li;
  });
  function lastEventBefore(t) {
    let k = -1;
    for (let i = 0; i < D.events.length && D.events[i][0] <= t + 1e-9; i++) k = i;
    return k;
  }

  // ---- legend -----------------------------------------------------------------------------
  const legendKinds = new Set(D.events.map((e) => e[2]));
  el("legend").innerHTML =
    "<div><i style='border:2px solid #f2b800;border-radius:50%;height:8px;width:8px'></i>slot holder" +
    " <i style='border:1px dashed #555;border-radius:50%;height:8px;width:8px'></i>estimate" +
    " <i style='background:none;border-bottom:2px dotted #555;height:4px'></i>to target</div>" +
    "<div>" +
    [...legendKinds]
      .map((k) => `<i style="background:${kindColour(k)}"></i>${(KINDS[k] || KINDS.event)[1]}`)
      .join(" ") +
    "</div>";

  // ---- canvases ---------------------------------------------------------------------------
  const fieldCanvas = el("field");
  const timeline = el("timeline");
  const plots = el("plots");
  let plotCache = null;
  function fit(canvas) {
    const ratio = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * ratio));
    const h = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
      return true;
    }
    return false;
  }
  function fitView() {
    const [x0, y0, x1, y1] = D.bounds;
    const w = fieldCanvas.width;
    const h = fieldCanvas.height;
    const scale = Math.min(w / (x1 - x0), h / (y1 - y0));
    state.view = {
      scale,
      ox: w / 2 - ((x0 + x1) / 2) * scale,
      oy: h / 2 + ((y0 + y1) / 2) * scale,
    };
  }
  const sx = (x) => x * state.view.scale + state.view.ox;
  const sy = (y) => -y * state.view.scale + state.view.oy;

  // ---- the field --------------------------------------------------------------------------
  function drawGrid(ctx) {
    const s = state.view.scale;
    const w = fieldCanvas.width;
    const h = fieldCanvas.height;
    let step = 1;
    for (const c of [1, 2, 5, 10, 20, 50, 100]) {
      step = c;
      if (c * s >= 40) break;
    }
    const xa = Math.floor((0 - state.view.ox) / s / step) * step;
    const xb = (w - state.view.ox) / s;
    const ya = Math.floor((state.view.oy - h) / s / step) * step;
    const yb = state.view.oy / s;
    ctx.strokeStyle = "#eef0f3";
    ctx.lineWidth = 1;
    ctx.fillStyle = "#9aa2ae";
    ctx.font = `${11 * (window.devicePixelRatio || 1)}px sans-serif`;
    ctx.beginPath();
    for (let x = xa; x <= xb; x += step) {
      ctx.moveTo(sx(x), 0);
      ctx.lineTo(sx(x), h);
    }
    for (let y = ya; y <= yb; y += step) {
      ctx.moveTo(0, sy(y));
      ctx.lineTo(w, sy(y));
    }
    ctx.stroke();
    for (let x = xa; x <= xb; x += step) ctx.fillText(`${x} m`, sx(x) + 2, h - 4);
  }

  function drawStatic(ctx) {
    const s = state.view.scale;
    for (const o of D.obstacles) {
      if (o.circle) {
        const [x, y, r] = o.circle;
        ctx.fillStyle = "#9aa0a8";
        ctx.beginPath();
        ctx.arc(sx(x), sy(y), Math.max(1, r * s), 0, 2 * Math.PI);
        ctx.fill();
      } else if (o.wall) {
        const [xa, ya, xb, yb] = o.wall;
        ctx.strokeStyle = "#3b4250";
        ctx.lineWidth = Math.max(2, 0.06 * s);
        ctx.lineCap = "round";
        ctx.beginPath();
        ctx.moveTo(sx(xa), sy(ya));
        ctx.lineTo(sx(xb), sy(yb));
        ctx.stroke();
      }
    }
    const ratio = window.devicePixelRatio || 1;
    for (const [id, x, y] of D.landmarks) {
      const d = 5 * ratio;
      ctx.fillStyle = "#2a9d8f";
      ctx.beginPath();
      ctx.moveTo(sx(x), sy(y) - d);
      ctx.lineTo(sx(x) + d, sy(y) + d * 0.8);
      ctx.lineTo(sx(x) - d, sy(y) + d * 0.8);
      ctx.closePath();
      ctx.fill();
      ctx.fillStyle = "#1d6b62";
      ctx.font = `${10 * ratio}px sans-serif`;
      ctx.fillText(String(id), sx(x) + d + 1, sy(y) + 3 * ratio);
    }
    if (D.waypoints.length) {
      ctx.strokeStyle = "rgba(31,119,180,0.45)";
      ctx.lineWidth = 1.5 * ratio;
      ctx.setLineDash([6 * ratio, 5 * ratio]);
      ctx.beginPath();
      D.waypoints.forEach(([x, y], k) => (k ? ctx.lineTo(sx(x), sy(y)) : ctx.moveTo(sx(x), sy(y))));
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = "rgba(31,119,180,0.7)";
      for (const [x, y] of D.waypoints) {
        ctx.beginPath();
        ctx.arc(sx(x), sy(y), 3 * ratio, 0, 2 * Math.PI);
        ctx.fill();
      }
    }
    D.goals.forEach((g, i) => {
      if (!g) return;
      const d = 4 * ratio;
      ctx.strokeStyle = colour(i, 0.8);
      ctx.lineWidth = 1.5 * ratio;
      ctx.strokeRect(sx(g[0]) - d, sy(g[1]) - d, 2 * d, 2 * d);
    });
  }

  function drawPlaces(ctx, f) {
    if (!el("show-places").checked) return;
    const ratio = window.devicePixelRatio || 1;
    ctx.strokeStyle = "rgba(60,60,60,0.55)";
    ctx.lineWidth = 1 * ratio;
    for (let k = PLACE_START[f]; k < PLACE_START[f + 1]; k++) {
      const x = px(PLACES[2 * k]);
      const y = py(PLACES[2 * k + 1]);
      const d = 4 * ratio;
      ctx.beginPath();
      ctx.moveTo(sx(x) - d, sy(y));
      ctx.lineTo(sx(x), sy(y) - d);
      ctx.lineTo(sx(x) + d, sy(y));
      ctx.lineTo(sx(x), sy(y) + d);
      ctx.closePath();
      ctx.stroke();
    }
  }

  // Radio links heard within the last LINK_WINDOW_S seconds, fading with age: a robot sends in
  // its own slot, so one frame alone shows only the slot holder's links.
  const LINK_WINDOW_S = 2;
  function drawLinks(ctx, f, robots) {
    if (!LINKS || !el("show-links").checked) return;
    const now = T[f];
    const age = new Float32Array(N * N).fill(Infinity);
    for (let e = LINK_AT[f]; e >= 0; e--) {
      const t = T[D.links.frames[e]];
      if (now - t > LINK_WINDOW_S) break;
      const base = e * N * LINK_ROW;
      for (let to = 0; to < N; to++) {
        for (let from = 0; from < N; from++) {
          if (!(LINKS[base + to * LINK_ROW + (from >> 3)] & (1 << (from & 7)))) continue;
          const a = Math.min(to, from);
          const b = Math.max(to, from);
          age[a * N + b] = Math.min(age[a * N + b], now - t);
        }
      }
    }
    const ratio = window.devicePixelRatio || 1;
    ctx.lineWidth = 1 * ratio;
    for (let a = 0; a < N; a++) {
      const p = robots[a];
      if (!p) continue;
      for (let b = a + 1; b < N; b++) {
        const old = age[a * N + b];
        const q = robots[b];
        if (!q || !Number.isFinite(old)) continue;
        ctx.strokeStyle = `rgba(148,103,189,${(0.6 * (1 - old / LINK_WINDOW_S)).toFixed(3)})`;
        ctx.beginPath();
        ctx.moveTo(sx(p.x), sy(p.y));
        ctx.lineTo(sx(q.x), sy(q.y));
        ctx.stroke();
      }
    }
  }

  function drawLasers(ctx, f, robots) {
    if (!SCANS || !el("show-lasers").checked) return;
    const e = SCAN_AT[f];
    if (e < 0) return;
    const ratio = window.devicePixelRatio || 1;
    ctx.lineWidth = 0.7 * ratio;
    for (const i of D.scans.robots) {
      const r = robots[i];
      if (!r || r.dead) continue;
      const [amin, inc, max, beams] = D.scans.geometry[i];
      const base = e * scanRow + SCAN_OFFSET[i];
      ctx.strokeStyle = "rgba(214,39,40,0.28)";
      ctx.beginPath();
      const hits = [];
      // Beams that returned, to what they hit; a beam that saw nothing is not drawn.
      for (let b = 0; b < beams; b++) {
        const v = SCANS[base + b];
        if (v === 255) continue;
        const range = (v / 254) * max;
        const a = r.theta + amin + b * inc;
        const hx = r.x + range * Math.cos(a);
        const hy = r.y + range * Math.sin(a);
        ctx.moveTo(sx(r.x), sy(r.y));
        ctx.lineTo(sx(hx), sy(hy));
        hits.push([hx, hy]);
      }
      ctx.stroke();
      ctx.fillStyle = "rgba(214,39,40,0.8)";
      for (const [hx, hy] of hits) ctx.fillRect(sx(hx) - ratio, sy(hy) - ratio, 2 * ratio, 2 * ratio);
    }
  }

  function drawParticles(ctx, f) {
    if (!PARTICLES || !el("show-particles").checked) return;
    const e = PARTICLE_AT[f];
    if (e < 0) return;
    const count = D.particles.count;
    const ratio = window.devicePixelRatio || 1;
    for (let r = 0; r < N; r++) {
      ctx.fillStyle = colour(r, 0.55);
      const base = (e * N + r) * count * 2;
      for (let k = 0; k < count; k++) {
        const a = PARTICLES[base + 2 * k];
        if (a === MISSING) continue;
        const x = px(a);
        const y = py(PARTICLES[base + 2 * k + 1]);
        ctx.fillRect(sx(x) - ratio, sy(y) - ratio, 2 * ratio, 2 * ratio);
      }
    }
  }

  function drawTrails(ctx, f) {
    if (!el("show-trails").checked) return;
    const ratio = window.devicePixelRatio || 1;
    // The last 20 s of each true path.
    let from = frameAt(T[f] - 20);
    const step = Math.max(1, Math.floor((f - from) / 200));
    ctx.lineWidth = 1.2 * ratio;
    for (let r = 0; r < N; r++) {
      ctx.strokeStyle = colour(r, r === state.selected ? 0.8 : 0.3);
      ctx.beginPath();
      let started = false;
      for (let g = from; g <= f; g += step) {
        const a = field(g, r, 0);
        if (a === MISSING || !(FLAGS[g * N + r] & 1)) continue;
        const x = sx(px(a));
        const y = sy(py(field(g, r, 1)));
        if (started) ctx.lineTo(x, y);
        else ctx.moveTo(x, y);
        started = true;
      }
      ctx.stroke();
    }
  }

  function drawRobots(ctx, robots) {
    const s = state.view.scale;
    const ratio = window.devicePixelRatio || 1;
    const showEst = el("show-estimates").checked;
    const showTargets = el("show-targets").checked;
    const showNames = el("show-names").checked || N <= 12;
    let drawn = 0;
    robots.forEach((r, i) => {
      if (!r || !Number.isFinite(r.x)) return;
      const radius = Math.max(2 * ratio, D.robots[i].radius * s);
      const x = sx(r.x);
      const y = sy(r.y);
      if (showTargets && Number.isFinite(r.tx) && !r.dead) {
        ctx.strokeStyle = colour(i, 0.6);
        ctx.lineWidth = 1 * ratio;
        ctx.setLineDash([2 * ratio, 3 * ratio]);
        ctx.beginPath();
        ctx.moveTo(x, y);
        ctx.lineTo(sx(r.tx), sy(r.ty));
        ctx.stroke();
        ctx.setLineDash([]);
        const d = 4 * ratio;
        ctx.lineWidth = 2 * ratio;
        ctx.beginPath();
        ctx.moveTo(sx(r.tx) - d, sy(r.ty) - d);
        ctx.lineTo(sx(r.tx) + d, sy(r.ty) + d);
        ctx.moveTo(sx(r.tx) - d, sy(r.ty) + d);
        ctx.lineTo(sx(r.tx) + d, sy(r.ty) - d);
        ctx.stroke();
      }
      if (showEst && Number.isFinite(r.ex)) {
        const ex = sx(r.ex);
        const ey = sy(r.ey);
        ctx.strokeStyle = colour(i, 0.9);
        ctx.lineWidth = 1.2 * ratio;
        ctx.setLineDash([3 * ratio, 2 * ratio]);
        ctx.beginPath();
        ctx.arc(ex, ey, radius, 0, 2 * Math.PI);
        ctx.stroke();
        ctx.setLineDash([]);
        ctx.beginPath();
        ctx.moveTo(ex, ey);
        ctx.lineTo(ex + radius * Math.cos(r.etheta), ey - radius * Math.sin(r.etheta));
        ctx.stroke();
        ctx.strokeStyle = "rgba(0,0,0,0.25)";
        ctx.beginPath();
        ctx.moveTo(x, y);
        ctx.lineTo(ex, ey);
        ctx.stroke();
      }
      ctx.fillStyle = r.dead ? "#555" : colour(i, 0.85);
      ctx.beginPath();
      ctx.arc(x, y, radius, 0, 2 * Math.PI);
      ctx.fill();
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = Math.max(1.5 * ratio, radius * 0.18);
      ctx.beginPath();
      ctx.moveTo(x, y);
      ctx.lineTo(x + radius * Math.cos(r.theta), y - radius * Math.sin(r.theta));
      ctx.stroke();
      const ring = (style, width, grow) => {
        ctx.strokeStyle = style;
        ctx.lineWidth = width * ratio;
        ctx.beginPath();
        ctx.arc(x, y, radius + grow * ratio, 0, 2 * Math.PI);
        ctx.stroke();
      };
      if (r.holding) ring("#f2b800", 3, 3);
      if (r.stuck) ring(KINDS.stuck[0], 2, 6);
      if (r.lost) ring(KINDS.lost[0], 2, 9);
      if (i === state.selected) ring("#111", 1.5, 12);
      if (r.dead) {
        ctx.strokeStyle = "#fff";
        ctx.lineWidth = 2 * ratio;
        const d = radius * 0.6;
        ctx.beginPath();
        ctx.moveTo(x - d, y - d);
        ctx.lineTo(x + d, y + d);
        ctx.moveTo(x - d, y + d);
        ctx.lineTo(x + d, y - d);
        ctx.stroke();
      }
      if (showNames) {
        ctx.fillStyle = "#222";
        ctx.font = `${11 * ratio}px sans-serif`;
        ctx.fillText(D.robots[i].name, x + radius + 3 * ratio, y - radius);
      }
      drawn++;
    });
    return drawn;
  }

  function drawField(f, s) {
    if (!state.view) fitView();
    const ctx = fieldCanvas.getContext("2d");
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, fieldCanvas.width, fieldCanvas.height);
    drawGrid(ctx);
    drawStatic(ctx);
    if (!FRAMES) return 0;
    const robots = [];
    for (let r = 0; r < N; r++) robots.push(robotAt(f, r, s));
    drawPlaces(ctx, f);
    drawTrails(ctx, f);
    drawLinks(ctx, f, robots);
    drawLasers(ctx, f, robots);
    drawParticles(ctx, f);
    const drawn = drawRobots(ctx, robots);
    const ratio = window.devicePixelRatio || 1;
    ctx.fillStyle = "#333";
    ctx.font = `${13 * ratio}px sans-serif`;
    ctx.fillText(`t = ${state.t.toFixed(1)} s`, 8 * ratio, 18 * ratio);
    return drawn;
  }

  // ---- timeline ---------------------------------------------------------------------------
  const tx = (canvas, t) => 50 * (window.devicePixelRatio || 1) +
    ((t - t0) / Math.max(1e-9, t1 - t0)) * (canvas.width - 60 * (window.devicePixelRatio || 1));
  const tOf = (canvas, x) => {
    const ratio = window.devicePixelRatio || 1;
    return t0 + ((x - 50 * ratio) / (canvas.width - 60 * ratio)) * (t1 - t0);
  };
  function drawTimeline() {
    const ctx = timeline.getContext("2d");
    const ratio = window.devicePixelRatio || 1;
    const w = timeline.width;
    const h = timeline.height;
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#f5f6f8";
    ctx.fillRect(tx(timeline, t0), 4 * ratio, tx(timeline, t1) - tx(timeline, t0), h - 8 * ratio);
    ctx.fillStyle = "#6a7382";
    ctx.font = `${11 * ratio}px sans-serif`;
    ctx.fillText("events", 4 * ratio, h / 2 + 4 * ratio);
    const rows = Object.keys(KINDS);
    for (const e of D.events) {
      const row = rows.indexOf(e[2]);
      const y = 6 * ratio + ((row < 0 ? rows.length - 1 : row) / rows.length) * (h - 12 * ratio);
      ctx.fillStyle = kindColour(e[2]);
      ctx.fillRect(tx(timeline, e[0]) - ratio, y, 2 * ratio, (h - 12 * ratio) / rows.length + 2 * ratio);
    }
    ctx.strokeStyle = "#111";
    ctx.lineWidth = 2 * ratio;
    ctx.beginPath();
    ctx.moveTo(tx(timeline, state.t), 0);
    ctx.lineTo(tx(timeline, state.t), h);
    ctx.stroke();
  }

  // ---- plots ------------------------------------------------------------------------------
  function panels() {
    const S = D.series;
    const list = [];
    if (S.error_bar.some((v) => v !== null)) list.push("error");
    if (S.f_deg.some((v) => v !== null)) list.push("f");
    if (FRAMES) list.push("q");
    return list;
  }
  const PANELS = panels();
  function renderPlots() {
    const ratio = window.devicePixelRatio || 1;
    const w = plots.width;
    const h = plots.height;
    const off = document.createElement("canvas");
    off.width = w;
    off.height = h;
    const ctx = off.getContext("2d");
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    const S = D.series;
    const ph = h / Math.max(1, PANELS.length);
    ctx.font = `${11 * ratio}px sans-serif`;
    PANELS.forEach((p, k) => {
      const top = k * ph + 6 * ratio;
      const bottom = (k + 1) * ph - 14 * ratio;
      let lo;
      let hi;
      let y;
      let label;
      if (p === "error") {
        const vals = S.error_bar.concat(S.error_true).filter((v) => v !== null && v > 0);
        lo = Math.log10(Math.max(1e-3, Math.min(...vals, D.converged_m) * 0.8));
        hi = Math.log10(Math.max(...vals, D.converged_m) * 1.3);
        y = (v) => bottom - ((Math.log10(Math.max(v, 1e-4)) - lo) / Math.max(1e-9, hi - lo)) * (bottom - top);
        label = "error (m)";
      } else if (p === "f") {
        const vals = S.f_deg.filter((v) => v !== null);
        lo = Math.min(...vals, 80);
        hi = Math.max(...vals, 100);
        y = (v) => bottom - ((v - lo) / Math.max(1e-9, hi - lo)) * (bottom - top);
        label = "F (°)";
      } else {
        lo = 0;
        hi = 1;
        y = (v) => bottom - v * (bottom - top);
        label = "q";
      }
      ctx.strokeStyle = "#d8dce3";
      ctx.lineWidth = 1;
      ctx.strokeRect(tx(off, t0), top, tx(off, t1) - tx(off, t0), bottom - top);
      ctx.fillStyle = "#444";
      ctx.save();
      ctx.translate(12 * ratio, (top + bottom) / 2);
      ctx.rotate(-Math.PI / 2);
      ctx.textAlign = "center";
      ctx.fillText(label, 0, 0);
      ctx.restore();
      const fmt = (v) => (p === "error" ? (10 ** v).toPrecision(2) : v.toFixed(p === "q" ? 1 : 0));
      ctx.fillStyle = "#6a7382";
      ctx.fillText(fmt(hi), 20 * ratio, top + 9 * ratio);
      ctx.fillText(fmt(lo), 20 * ratio, bottom);
      const line = (ts, vs, style, width, map) => {
        ctx.strokeStyle = style;
        ctx.lineWidth = width * ratio;
        ctx.beginPath();
        let on = false;
        for (let i = 0; i < ts.length; i++) {
          const v = vs[i];
          if (v === null || v === undefined || !Number.isFinite(v)) {
            on = false;
            continue;
          }
          const X = tx(off, ts[i]);
          const Y = map(v);
          if (on) ctx.lineTo(X, Y);
          else ctx.moveTo(X, Y);
          on = true;
        }
        ctx.stroke();
      };
      if (p === "error") {
        const th = y(D.converged_m);
        ctx.strokeStyle = "rgba(44,160,44,0.6)";
        ctx.setLineDash([4 * ratio, 4 * ratio]);
        ctx.beginPath();
        ctx.moveTo(tx(off, t0), th);
        ctx.lineTo(tx(off, t1), th);
        ctx.stroke();
        ctx.setLineDash([]);
        line(S.t, S.error_true, "#ff7f0e", 1, y);
        line(S.t, S.error_bar, "#1f77b4", 1.6, y);
        ctx.fillStyle = "#1f77b4";
        ctx.fillText("x̄ − f disagreement (the paper's sense)", tx(off, t0) + 6 * ratio, top + 11 * ratio);
        ctx.fillStyle = "#ff7f0e";
        ctx.fillText("true positions", tx(off, t0) + 230 * ratio, top + 11 * ratio);
        ctx.fillStyle = "rgba(44,160,44,0.9)";
        ctx.fillText(`converged: ${D.converged_m} m`, tx(off, t0) + 330 * ratio, top + 11 * ratio);
      } else if (p === "f") {
        const ninety = y(90);
        ctx.strokeStyle = "rgba(44,160,44,0.6)";
        ctx.setLineDash([4 * ratio, 4 * ratio]);
        ctx.beginPath();
        ctx.moveTo(tx(off, t0), ninety);
        ctx.lineTo(tx(off, t1), ninety);
        ctx.stroke();
        ctx.setLineDash([]);
        line(S.t, S.f_deg, "#9467bd", 1.6, y);
      } else {
        const stride = Math.max(1, Math.floor(FRAMES / 1500));
        const ts = [];
        for (let f = 0; f < FRAMES; f += stride) ts.push(T[f]);
        const series = (r) => {
          const vs = [];
          for (let f = 0; f < FRAMES; f += stride) vs.push(FLAGS[f * N + r] & 1 ? Q[f * N + r] / 255 : null);
          return vs;
        };
        if (N <= 100) for (let r = 0; r < N; r++) line(ts, series(r), colour(r, 0.25), 1, y);
        const mean = [];
        for (let f = 0; f < FRAMES; f += stride) {
          let sum = 0;
          let n = 0;
          for (let r = 0; r < N; r++) {
            if (FLAGS[f * N + r] & 1) {
              sum += Q[f * N + r] / 255;
              n++;
            }
          }
          mean.push(n ? sum / n : null);
        }
        line(ts, mean, "#333", 1.5, y);
        if (state.selected >= 0) line(ts, series(state.selected), colour(state.selected), 2.2, y);
        ctx.fillStyle = "#333";
        ctx.fillText(
          state.selected >= 0 ? `mean, and ${D.robots[state.selected].name}` : "each robot, and the mean (click a robot)",
          tx(off, t0) + 6 * ratio, top + 11 * ratio);
      }
      if (k === PANELS.length - 1) {
        ctx.fillStyle = "#6a7382";
        for (let i = 0; i <= 10; i++) {
          const t = t0 + ((t1 - t0) * i) / 10;
          ctx.fillText(`${t.toFixed(0)} s`, tx(off, t) - 8 * ratio, bottom + 12 * ratio);
        }
      }
    });
    plotCache = off;
  }
  function drawPlots() {
    if (!plotCache || plotCache.width !== plots.width || plotCache.height !== plots.height) renderPlots();
    const ctx = plots.getContext("2d");
    const ratio = window.devicePixelRatio || 1;
    ctx.drawImage(plotCache, 0, 0);
    for (const e of D.events) {
      if (e[2] !== "switch" && e[2] !== "formation" && e[2] !== "collision") continue;
      ctx.strokeStyle = kindColour(e[2]);
      ctx.globalAlpha = 0.35;
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.moveTo(tx(plots, e[0]), 0);
      ctx.lineTo(tx(plots, e[0]), plots.height);
      ctx.stroke();
      ctx.globalAlpha = 1;
    }
    ctx.strokeStyle = "#111";
    ctx.lineWidth = 2 * ratio;
    ctx.beginPath();
    ctx.moveTo(tx(plots, state.t), 0);
    ctx.lineTo(tx(plots, state.t), plots.height);
    ctx.stroke();
  }

  // ---- info panel -------------------------------------------------------------------------
  function drawInfo(f, s) {
    const rows = [];
    let holder = "none";
    let lost = 0;
    let stuck = 0;
    let dead = 0;
    for (let r = 0; r < N; r++) {
      const fl = FLAGS[f * N + r];
      if (fl & 2) holder = D.robots[r].name;
      if (fl & 4) lost++;
      if (fl & 8) stuck++;
      if (fl & 16) dead++;
    }
    rows.push(["slot holder", holder], ["lost / stuck / dead", `${lost} / ${stuck} / ${dead}`]);
    if (state.selected >= 0) {
      const i = state.selected;
      const r = robotAt(f, i, s);
      const spec = D.robots[i];
      rows.push(["robot", `${spec.name} (${spec.role}, ${spec.body}, team ${spec.team})`]);
      rows.push(["α", spec.alpha.toFixed(3)]);
      if (r) {
        rows.push(["q", r.q.toFixed(3)]);
        rows.push(["position", `${r.x.toFixed(2)}, ${r.y.toFixed(2)} m`]);
        if (Number.isFinite(r.ex)) rows.push(["estimate error", `${Math.hypot(r.ex - r.x, r.ey - r.y).toFixed(3)} m`]);
        if (Number.isFinite(r.tx)) rows.push(["to target", `${Math.hypot(r.tx - r.x, r.ty - r.y).toFixed(2)} m`]);
        const st = [r.holding && "holding the slot", r.lost && "lost", r.stuck && "stuck", r.dead && "dead"].filter(Boolean);
        if (st.length) rows.push(["state", st.join(", ")]);
      }
    } else {
      rows.push(["robot", "click one to follow it"]);
    }
    const table = document.createElement("table");
    for (const [k, v] of rows) {
      const tr = table.insertRow();
      tr.insertCell().textContent = k;
      tr.insertCell().textContent = v;
    }
    el("info").replaceChildren(table);
  }

  // ---- the loop ---------------------------------------------------------------------------
  function render() {
    const f = frameAt(state.t);
    const s = share(f, state.t);
    const drawn = drawField(f, s);
    drawTimeline();
    drawPlots();
    drawInfo(f, s);
    scrub.value = f;
    el("clock").textContent = `t = ${state.t.toFixed(1)} s of ${t1.toFixed(1)} s`;
    el("play").innerHTML = state.playing ? "&#10074;&#10074;" : "&#9654;";
    const k = lastEventBefore(state.t);
    if (k !== state.lastEventIndex) {
      items.forEach((li, i) => {
        li.classList.toggle("now", i === k);
        li.classList.toggle("future", i > k);
      });
      if (k >= 0) items[k].scrollIntoView({ block: "nearest" });
      state.lastEventIndex = k;
    }
    document.body.dataset.frame = String(f);
    document.body.dataset.robotsDrawn = String(drawn);
  }
  let lastTick = null;
  function tick(now) {
    if (state.playing) {
      if (lastTick !== null) {
        state.t = Math.min(t1, state.t + ((now - lastTick) / 1000) * state.speed);
        if (state.t >= t1) state.playing = false;
      }
      lastTick = now;
      render();
      requestAnimationFrame(tick);
    } else {
      lastTick = null;
    }
  }
  function setPlaying(on) {
    if (on && state.t >= t1) state.t = t0;
    const was = state.playing;
    state.playing = on;
    if (on && !was) requestAnimationFrame(tick);
    render();
  }
  function seek(t, robot) {
    state.t = Math.min(t1, Math.max(t0, t));
    if (robot !== undefined && robot !== null) {
      state.selected = robot;
      plotCache = null;
    }
    render();
  }
  function step(frames) {
    const f = frameAt(state.t);
    const g = Math.min(FRAMES - 1, Math.max(0, f + frames));
    seek(FRAMES ? T[g] : 0);
  }

  // ---- input ------------------------------------------------------------------------------
  el("play").addEventListener("click", () => setPlaying(!state.playing));
  el("back").addEventListener("click", () => step(-1));
  el("forward").addEventListener("click", () => step(1));
  el("speed").addEventListener("change", (e) => {
    state.speed = Number(e.target.value);
  });
  scrub.addEventListener("input", () => seek(T[Number(scrub.value)] || 0));
  for (const id of ["show-estimates", "show-particles", "show-targets", "show-places", "show-lasers",
    "show-links", "show-trails", "show-names"]) {
    el(id).addEventListener("change", render);
  }
  if (!PARTICLES) el("show-particles").parentElement.style.display = "none";
  if (!SCANS) el("show-lasers").parentElement.style.display = "none";
  if (!LINKS) el("show-links").parentElement.style.display = "none";
  const toggle = (id) => {
    el(id).checked = !el(id).checked;
    render();
  };
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement && e.target.type !== "checkbox" && e.target.type !== "range") return;
    if (e.target instanceof HTMLSelectElement) return;
    const speeds = [...el("speed").options].map((o) => Number(o.value));
    const k = speeds.indexOf(state.speed);
    switch (e.key) {
      case " ": setPlaying(!state.playing); break;
      case "ArrowLeft": step(e.shiftKey ? -10 : -1); break;
      case "ArrowRight": step(e.shiftKey ? 10 : 1); break;
      case "Home": seek(t0); break;
      case "End": seek(t1); break;
      case "+": case "=": state.speed = speeds[Math.min(speeds.length - 1, k + 1)]; el("speed").value = String(state.speed); break;
      case "-": state.speed = speeds[Math.max(0, k - 1)]; el("speed").value = String(state.speed); break;
      case "e": toggle("show-estimates"); break;
      case "p": toggle("show-particles"); break;
      case "l": toggle("show-lasers"); break;
      case "r": toggle("show-links"); break;
      case "t": toggle("show-trails"); break;
      case "n": toggle("show-names"); break;
      default: return;
    }
    e.preventDefault();
  });
  let drag = null;
  fieldCanvas.addEventListener("mousedown", (e) => {
    drag = { x: e.clientX, y: e.clientY, moved: false };
  });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    const ratio = window.devicePixelRatio || 1;
    const dx = (e.clientX - drag.x) * ratio;
    const dy = (e.clientY - drag.y) * ratio;
    if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = true;
    state.view.ox += dx;
    state.view.oy += dy;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.moved) render();
  });
  window.addEventListener("mouseup", (e) => {
    if (drag && !drag.moved) pick(e);
    drag = null;
  });
  function pick(e) {
    const rect = fieldCanvas.getBoundingClientRect();
    const ratio = window.devicePixelRatio || 1;
    const x = (e.clientX - rect.left) * ratio;
    const y = (e.clientY - rect.top) * ratio;
    if (x < 0 || y < 0 || x > fieldCanvas.width || y > fieldCanvas.height) return;
    const f = frameAt(state.t);
    const s = share(f, state.t);
    let best = -1;
    let bestD = Infinity;
    for (let r = 0; r < N; r++) {
      const p = robotAt(f, r, s);
      if (!p) continue;
      const d = Math.hypot(sx(p.x) - x, sy(p.y) - y);
      const reach = Math.max(8 * ratio, D.robots[r].radius * state.view.scale);
      if (d < reach && d < bestD) {
        best = r;
        bestD = d;
      }
    }
    state.selected = best;
    plotCache = null;
    render();
  }
  fieldCanvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const rect = fieldCanvas.getBoundingClientRect();
    const ratio = window.devicePixelRatio || 1;
    const x = (e.clientX - rect.left) * ratio;
    const y = (e.clientY - rect.top) * ratio;
    const k = Math.exp(-e.deltaY * 0.0015);
    state.view.ox = x - (x - state.view.ox) * k;
    state.view.oy = y - (y - state.view.oy) * k;
    state.view.scale *= k;
    render();
  }, { passive: false });
  fieldCanvas.addEventListener("dblclick", () => {
    fitView();
    render();
  });
  const seekAt = (canvas) => (e) => {
    const rect = canvas.getBoundingClientRect();
    const ratio = window.devicePixelRatio || 1;
    seek(tOf(canvas, (e.clientX - rect.left) * ratio));
  };
  timeline.addEventListener("click", seekAt(timeline));
  plots.addEventListener("click", seekAt(plots));
  timeline.addEventListener("mousemove", (e) => {
    const rect = timeline.getBoundingClientRect();
    const ratio = window.devicePixelRatio || 1;
    const x = (e.clientX - rect.left) * ratio;
    let best = null;
    for (const ev of D.events) {
      if (Math.abs(tx(timeline, ev[0]) - x) < 4 * ratio) best = ev;
    }
    timeline.title = best ? `${best[0].toFixed(1)} s ${best[1] === null ? "" : D.robots[best[1]].name + ": "}${best[3]}` : "";
  });
  function resize() {
    const a = fit(fieldCanvas);
    fit(timeline);
    fit(plots);
    if (a || !state.view) fitView();
    plotCache = null;
    render();
  }
  window.addEventListener("resize", resize);

  // #t=12.5 or #t=end opens the page at that time (paused); #play plays from there.
  const hash = new URLSearchParams(location.hash.slice(1));
  if (hash.has("t")) state.t = hash.get("t") === "end" ? t1 : Math.min(t1, Math.max(t0, Number(hash.get("t")) || t0));
  if (hash.has("robot")) state.selected = Math.min(N - 1, Math.max(-1, Number(hash.get("robot"))));
  for (const layer of ["particles", "lasers", "links", "names"]) {
    if (hash.has(layer)) el(`show-${layer}`).checked = hash.get(layer) !== "0";
  }
  resize();
  if (hash.has("play")) setPlaying(true);
  document.body.dataset.ready = "1";
})();
