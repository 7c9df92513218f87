// quietswarm's page: the arena, the strips and the controls, shared by the replay (replay.js)
// and the live view (live.js). A source gives the scene, its frames by index and the per-period
// series; this draws them. No library, no network: everything is in this file and the page.
"use strict";

const QS = (() => {
  const errors = [];
  window.addEventListener("error", (e) => errors.push(String(e.message || e)));
  window.addEventListener("unhandledrejection", (e) =>
    errors.push("unhandled rejection: " + String((e.reason && e.reason.message) || e.reason)));

  // ------------------------------------------------------------------ data helpers
  function bytesOf(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  async function gunzip(bytes) {
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }

  const $ = (id) => document.getElementById(id);
  const fmt = (x, digits) => (x === null || x === undefined || !isFinite(x)) ? "–" : x.toFixed(digits);

  // ------------------------------------------------------------------ colours
  // Categorical, colour-blind-friendly; red is kept for the leader.
  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
                   "#bcbd22", "#17becf", "#7f7f7f", "#393b79", "#637939", "#8c6d31"];
  const LEADER = "#d62728";
  const NO_PLAN = "#aaaaaa";
  const LINK = "rgba(110, 110, 115, 0.55)";
  const modeColour = (m) => (m === 255 ? NO_PLAN : PALETTE[m % PALETTE.length]);
  // Latency as a share of dt: viridis-like from 0 to dt, red beyond (missed its period).
  const RAMP = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  function latencyColour(frac) {
    if (!isFinite(frac)) return "#ffffff";
    if (frac >= 1) return "#d62728";
    const x = Math.max(0, frac) * (RAMP.length - 1), i = Math.min(Math.floor(x), RAMP.length - 2);
    const t = x - i, a = RAMP[i], b = RAMP[i + 1];
    return `rgb(${Math.round(a[0] + t * (b[0] - a[0]))},${Math.round(a[1] + t * (b[1] - a[1]))},${Math.round(a[2] + t * (b[2] - a[2]))})`;
  }

  // ------------------------------------------------------------------ the view: world <-> screen
  class View {
    constructor(canvas) {
      this.canvas = canvas;
      this.cx = 0; this.cy = 0; this.scale = 1;      // world centre and pixels per unit
      this.user = false;                             // zoomed or panned by hand
      this.measure();
    }
    // The canvas's size, read once a frame: sx and sy run for every robot and link end, and a
    // layout query each time cost more than the drawing.
    measure() {
      const r = this.canvas.getBoundingClientRect();
      this.w = Math.max(r.width, 10); this.h = Math.max(r.height, 10);
    }
    size() { return [this.w, this.h]; }
    fit(box, margin = 0.04) {
      const [w, h] = this.size();
      const bw = Math.max(box[2] - box[0], 1e-6), bh = Math.max(box[3] - box[1], 1e-6);
      this.scale = Math.min(w / bw, h / bh) * (1 - 2 * margin);
      this.cx = (box[0] + box[2]) / 2; this.cy = (box[1] + box[3]) / 2;
    }
    sx(x) { return (x - this.cx) * this.scale + this.w / 2; }
    sy(y) { return this.h / 2 - (y - this.cy) * this.scale; }
    world(px, py) {
      const [w, h] = this.size();
      return [(px - w / 2) / this.scale + this.cx, (h / 2 - py) / this.scale + this.cy];
    }
    zoom(px, py, factor) {
      const [wx, wy] = this.world(px, py);
      this.scale *= factor;
      const [nx, ny] = this.world(px, py);
      this.cx += wx - nx; this.cy += wy - ny; this.user = true;
    }
    pan(dx, dy) { this.cx -= dx / this.scale; this.cy += dy / this.scale; this.user = true; }
  }

  function boxOf(pos, n, pad) {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let i = 0; i < n; i++) {
      const x = pos[2 * i], y = pos[2 * i + 1];
      if (x < x0) x0 = x; if (x > x1) x1 = x; if (y < y0) y0 = y; if (y > y1) y1 = y;
    }
    return isFinite(x0) ? [x0 - pad, y0 - pad, x1 + pad, y1 + pad] : [-10, -10, 10, 10];
  }

  // ------------------------------------------------------------------ the arena
  function prepare(canvas) {
    const dpr = window.devicePixelRatio || 1, r = canvas.getBoundingClientRect();
    const w = Math.max(Math.round(r.width * dpr), 1), h = Math.max(Math.round(r.height * dpr), 1);
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, r.width, r.height);
    return [ctx, r.width, r.height];
  }

  function fillFor(frame, i, how, scene) {
    if (how === "latency") return latencyColour(frame.lat[i] / scene.dt_s);
    if (how === "applied") return frame.applied[i] ? "#4c78a8" : "#f58518";
    return modeColour(frame.modes[i]);
  }

  // Draws one frame; returns what it drew (the page's test hook reads it back).
  function drawArena(canvas, view, scene, frame, trail, opts) {
    const [ctx] = prepare(canvas);
    view.measure();
    const sx = (x) => view.sx(x), sy = (y) => view.sy(y);
    const n = scene.n, pos = frame.pos;
    // walls
    ctx.lineCap = "square"; ctx.strokeStyle = "#111"; ctx.lineWidth = Math.max(1.5, Math.min(4, 0.35 * view.scale));
    ctx.beginPath();
    for (const w of scene.walls) { ctx.moveTo(sx(w[0]), sy(w[1])); ctx.lineTo(sx(w[2]), sy(w[3])); }
    ctx.stroke();
    // the leader's waypoint path (dashed) and its trail so far (solid)
    if (scene.leader >= 0 && scene.waypoints.length) {
      ctx.setLineDash([6, 4]); ctx.strokeStyle = "#8d8d92"; ctx.lineWidth = 1;
      ctx.beginPath();
      const s0 = scene.leader_start || scene.waypoints[0];
      ctx.moveTo(sx(s0[0]), sy(s0[1]));
      for (const p of scene.waypoints) ctx.lineTo(sx(p[0]), sy(p[1]));
      ctx.stroke(); ctx.setLineDash([]);
    }
    if (opts.trail && trail && trail.length >= 4) {
      ctx.strokeStyle = LEADER; ctx.lineWidth = 1.4; ctx.beginPath();
      ctx.moveTo(sx(trail[0]), sy(trail[1]));
      for (let k = 2; k < trail.length; k += 2) ctx.lineTo(sx(trail[k]), sy(trail[k + 1]));
      ctx.stroke();
    }
    // links
    let links = 0;
    if (opts.links && frame.pairs) {
      const p = frame.pairs;
      ctx.strokeStyle = LINK; ctx.lineWidth = 0.8; ctx.beginPath();
      for (let k = 0; k + 1 < p.length; k += 2) {
        const a = p[k], b = p[k + 1];
        ctx.moveTo(sx(pos[2 * a]), sy(pos[2 * a + 1])); ctx.lineTo(sx(pos[2 * b]), sy(pos[2 * b + 1]));
        links++;
      }
      ctx.stroke();
    }
    // disks, batched by colour: filled if the robot's command moved it, hollow if not, dashed
    // grey if no process holds its slot
    const r = Math.max(1.6, (scene.robot_diameter / 2) * view.scale);
    const groups = new Map();
    let drawn = 0;
    for (let i = 0; i < n; i++) {
      if (i === scene.leader) continue;
      const vacant = frame.held && !frame.held[i];
      const key = vacant ? "vacant" : fillFor(frame, i, opts.colour, scene) + (frame.applied[i] || frame.step === 0 || opts.colour !== "mode" ? "" : "|hollow");
      if (!groups.has(key)) groups.set(key, []);
      groups.get(key).push(i);
    }
    for (const [key, members] of groups) {
      const [colour, style] = key.split("|");
      ctx.beginPath();
      for (const i of members) {
        const x = sx(pos[2 * i]), y = sy(pos[2 * i + 1]);
        ctx.moveTo(x + r, y); ctx.arc(x, y, r, 0, 2 * Math.PI);
        drawn++;
      }
      if (key === "vacant") {
        ctx.setLineDash([3, 2]); ctx.strokeStyle = "#999"; ctx.lineWidth = 1; ctx.stroke(); ctx.setLineDash([]);
      } else if (style === "hollow") {
        ctx.fillStyle = "#fff"; ctx.fill(); ctx.strokeStyle = colour; ctx.lineWidth = Math.max(1, r * 0.3); ctx.stroke();
      } else {
        ctx.fillStyle = colour; ctx.fill();
        if (r > 3) { ctx.strokeStyle = "rgba(0,0,0,0.55)"; ctx.lineWidth = 0.7; ctx.stroke(); }
      }
    }
    if (scene.leader >= 0 && scene.leader < n) {
      const x = sx(pos[2 * scene.leader]), y = sy(pos[2 * scene.leader + 1]);
      ctx.beginPath(); ctx.arc(x, y, r * 1.05, 0, 2 * Math.PI);
      ctx.fillStyle = LEADER; ctx.fill(); ctx.strokeStyle = "#000"; ctx.lineWidth = 1.2; ctx.stroke();
      drawn++;
    }
    if (opts.selected !== null && opts.selected !== undefined && opts.selected < n) {
      const i = opts.selected, x = sx(pos[2 * i]), y = sy(pos[2 * i + 1]);
      ctx.beginPath(); ctx.arc(x, y, r + 4, 0, 2 * Math.PI);
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5; ctx.stroke();
    }
    return { robots: drawn, links };
  }

  // ------------------------------------------------------------------ strips
  // One series against the index, with optional reference lines and the cursor.
  function drawStrip(canvas, ys, cursor, opt) {
    const [ctx, w, h] = prepare(canvas);
    const m = ys.length, top = 4, bottom = h - 4;
    let lo = opt.lo !== undefined ? opt.lo : Infinity, hi = opt.hi !== undefined ? opt.hi : -Infinity;
    if (opt.lo === undefined || opt.hi === undefined) {
      for (const y of ys) if (y !== null && isFinite(y)) { if (y < lo) lo = y; if (y > hi) hi = y; }
      for (const ref of opt.refs || []) { if (ref.y > hi) hi = ref.y; if (ref.y < lo) lo = ref.y; }
      if (!isFinite(lo)) { lo = 0; hi = 1; }
      if (opt.lo !== undefined) lo = opt.lo;
      hi = hi + (hi - lo) * 0.08 || lo + 1;
    }
    const X = (i) => (m <= 1 ? w / 2 : (i / (m - 1)) * (w - 1));
    const Y = (y) => bottom - ((y - lo) / (hi - lo || 1)) * (bottom - top);
    for (const ref of opt.refs || []) {
      ctx.strokeStyle = ref.colour || "#000"; ctx.setLineDash([4, 3]); ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(0, Y(ref.y)); ctx.lineTo(w, Y(ref.y)); ctx.stroke(); ctx.setLineDash([]);
    }
    ctx.strokeStyle = opt.colour || "#1f4e9c"; ctx.lineWidth = 1.1;
    if (m > 2 * w) {            // dense: one min-max bar per pixel column
      const cols = Math.ceil(w), mn = new Float64Array(cols).fill(Infinity), mx = new Float64Array(cols).fill(-Infinity);
      for (let i = 0; i < m; i++) {
        const y = ys[i]; if (y === null || !isFinite(y)) continue;
        const c = Math.min(cols - 1, Math.floor(X(i)));
        if (y < mn[c]) mn[c] = y; if (y > mx[c]) mx[c] = y;
      }
      ctx.beginPath();
      for (let c = 0; c < cols; c++) if (isFinite(mn[c])) { ctx.moveTo(c + 0.5, Y(mn[c]) + 0.5); ctx.lineTo(c + 0.5, Y(mx[c]) - 0.5); }
      ctx.stroke();
    } else {
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < m; i++) {
        const y = ys[i];
        if (y === null || !isFinite(y)) { pen = false; continue; }
        if (pen) ctx.lineTo(X(i), Y(y)); else { ctx.moveTo(X(i), Y(y)); pen = true; }
      }
      ctx.stroke();
    }
    if (cursor !== null && m) {
      ctx.strokeStyle = "#d62728"; ctx.lineWidth = 1; ctx.beginPath();
      ctx.moveTo(X(cursor) + 0.5, 0); ctx.lineTo(X(cursor) + 0.5, h); ctx.stroke();
    }
    ctx.fillStyle = "#888"; ctx.font = "10px system-ui, sans-serif";
    const top_label = opt.label !== undefined ? opt.label : hi / 1.08;
    ctx.fillText(fmt(top_label, top_label >= 10 ? 0 : 1) + (opt.unit || ""), 3, 11);
  }

  const EVENT_STYLE = { fault: ["#d62728", 1.0], refused: ["#f58518", 0.45], join: ["#2ca02c", 0.3], leave: ["#555", 0.3] };

  function drawTimeline(canvas, count, events, indexOf, cursor) {
    const [ctx, w, h] = prepare(canvas);
    const X = (i) => (count <= 1 ? w / 2 : (i / (count - 1)) * (w - 1));
    for (const e of events) {
      const i = indexOf(e.step); if (i === null) continue;
      const [colour, share] = EVENT_STYLE[e.type] || ["#333", 0.5];
      ctx.strokeStyle = colour; ctx.lineWidth = e.type === "fault" ? 2 : 1;
      const y0 = e.type === "join" || e.type === "leave" ? 0 : h - share * h;
      ctx.beginPath(); ctx.moveTo(X(i) + 0.5, y0); ctx.lineTo(X(i) + 0.5, y0 + share * h); ctx.stroke();
    }
    if (cursor !== null) {
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.beginPath();
      ctx.moveTo(X(cursor) + 0.5, 0); ctx.lineTo(X(cursor) + 0.5, h); ctx.stroke();
    }
  }

  return { errors, bytesOf, gunzip, $, fmt, View, boxOf, drawArena, drawStrip, drawTimeline,
           modeColour, latencyColour, LEADER, NO_PLAN };
})();
