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
  const LATE = "#111111";        // a latency of a period or longer
  const NO_PLAN = "#aaaaaa";
  const LINK = "rgba(110, 110, 115, 0.55)";
  const modeColour = (m) => (m === 255 ? NO_PLAN : PALETTE[m % PALETTE.length]);
  // Latency as a share of dt: viridis-like from 0 to dt, black beyond (missed its period; red
  // is the leader's).
  const RAMP = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  function latencyColour(frac) {
    if (!isFinite(frac)) return "#ffffff";
    if (frac >= 1) return LATE;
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
    if (opts.axes !== false) drawAxes(ctx, view, "grid");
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
    let seenDrawn = null;
    if (opts.seen && opts.picked !== null && opts.picked !== undefined) seenDrawn = drawSeen(ctx, view, scene, pos, opts.picked, opts.seen, opts.seenInfo);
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
    if (opts.picked !== null && opts.picked !== undefined && opts.picked < n) {
      const i = opts.picked, x = sx(pos[2 * i]), y = sy(pos[2 * i + 1]);
      ctx.beginPath(); ctx.arc(x, y, r + 6, 0, 2 * Math.PI);
      ctx.strokeStyle = "#e6007e"; ctx.lineWidth = 2.5; ctx.stroke();
    }
    if (opts.axes !== false) drawAxes(ctx, view, "bar");
    return { robots: drawn, links, seen: seenDrawn };
  }

  // The picked robot's scan, drawn from where it truly stood: its sensing range, its beams, each
  // point with its cone (bearing +- the angle error, range +- the range error), its noisy fix,
  // and the step it asked in answer, as the motion of one second at that speed.
  const SEEN = "#e6007e";
  function drawSeen(ctx, view, scene, pos, i, s, info) {
    const sx = (x) => view.sx(x), sy = (y) => view.sy(y);
    const ox = pos[2 * i], oy = pos[2 * i + 1], X = sx(ox), Y = sy(oy);
    if (info.dmax > 0) {
      ctx.beginPath(); ctx.arc(X, Y, info.dmax * view.scale, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(230, 0, 126, 0.04)"; ctx.fill();
      ctx.setLineDash([5, 4]); ctx.strokeStyle = "rgba(230, 0, 126, 0.5)"; ctx.lineWidth = 1; ctx.stroke(); ctx.setLineDash([]);
    }
    let beams = 0;
    if (s.beams) {
      const B = s.beams.length;
      ctx.strokeStyle = "rgba(23, 190, 207, 0.75)"; ctx.lineWidth = 0.8; ctx.beginPath();
      for (let b = 0; b < B; b++) {
        const r = s.beams[b]; if (!isFinite(r)) continue;
        const a = (2 * Math.PI * b) / B;
        ctx.moveTo(X, Y); ctx.lineTo(sx(ox + r * Math.cos(a)), sy(oy + r * Math.sin(a))); beams++;
      }
      ctx.stroke();
    }
    const m = s.points.length / 2, da = (info.angleErrorDeg * Math.PI) / 180, dr = info.rangeError;
    for (let k = 0; k < m; k++) {
      const px = s.points[2 * k], py = s.points[2 * k + 1], d = Math.hypot(px, py), a = Math.atan2(py, px);
      const r0 = Math.max(0, d - dr) * view.scale, r1 = (d + dr) * view.scale;
      ctx.beginPath();           // the cone: screen y runs down, so angles go negative
      ctx.arc(X, Y, r1, -a - da, -a + da); ctx.arc(X, Y, r0, -a + da, -a - da, true); ctx.closePath();
      ctx.fillStyle = "rgba(230, 0, 126, 0.16)"; ctx.fill();
      ctx.strokeStyle = "rgba(230, 0, 126, 0.35)"; ctx.lineWidth = 0.6; ctx.beginPath();
      ctx.moveTo(X, Y); ctx.lineTo(sx(ox + px), sy(oy + py)); ctx.stroke();
    }
    ctx.fillStyle = SEEN;
    for (let k = 0; k < m; k++) {
      const x = sx(ox + s.points[2 * k]), y = sy(oy + s.points[2 * k + 1]);
      ctx.fillRect(x - 3, y - 3, 6, 6);
    }
    if (isFinite(s.fix[0])) {           // its fix: a cross where it believes it is
      const fx = sx(s.fix[0]), fy = sy(s.fix[1]);
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5; ctx.beginPath();
      ctx.moveTo(fx - 5, fy - 5); ctx.lineTo(fx + 5, fy + 5); ctx.moveTo(fx - 5, fy + 5); ctx.lineTo(fx + 5, fy - 5); ctx.stroke();
    }
    let arrow = false;
    const c = s.answer;
    if (c && (c.dx || c.dy)) {
      const ex = sx(ox + c.dx / scene.dt_s), ey = sy(oy + c.dy / scene.dt_s), a = Math.atan2(ey - Y, ex - X);
      ctx.strokeStyle = c.atClamp ? "#d62728" : "#111"; ctx.fillStyle = ctx.strokeStyle; ctx.lineWidth = 2.2;
      ctx.beginPath(); ctx.moveTo(X, Y); ctx.lineTo(ex, ey); ctx.stroke();
      ctx.beginPath(); ctx.moveTo(ex, ey);
      ctx.lineTo(ex - 9 * Math.cos(a - 0.4), ey - 9 * Math.sin(a - 0.4)); ctx.lineTo(ex - 9 * Math.cos(a + 0.4), ey - 9 * Math.sin(a + 0.4));
      ctx.closePath(); ctx.fill();
      arrow = true;
    }
    return { slot: i, points: m, beams, arrow };
  }

  // A scale bar (a round length) in the lower left, and x / y axes at the world's origin when
  // it is in view; grid lines every bar length, faint.
  function drawAxes(ctx, view, part) {
    const [w, h] = view.size();
    const want = 120 / view.scale, pow = 10 ** Math.floor(Math.log10(want));
    const unit = [1, 2, 5, 10].map((f) => f * pow).find((u) => u >= want * 0.5) || pow;
    const [wx0, wy1] = view.world(0, 0), [wx1, wy0] = view.world(w, h);
    if (part === "bar") {
      const len = unit * view.scale, x0 = 40, y0 = h - 22;
      ctx.fillStyle = "rgba(255,255,255,0.8)"; ctx.fillRect(x0 - 6, y0 - 12, len + 90, 20);
      ctx.strokeStyle = "#111"; ctx.lineWidth = 2; ctx.beginPath();
      ctx.moveTo(x0, y0 - 4); ctx.lineTo(x0, y0); ctx.lineTo(x0 + len, y0); ctx.lineTo(x0 + len, y0 - 4); ctx.stroke();
      ctx.fillStyle = "#111"; ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(`${fmt(unit, unit < 1 ? 1 : 0)} units`, x0 + len + 6, y0 + 3);
      return;
    }
    ctx.strokeStyle = "rgba(0, 0, 0, 0.06)"; ctx.lineWidth = 1; ctx.beginPath();
    for (let x = Math.ceil(wx0 / unit) * unit; x <= wx1; x += unit) { ctx.moveTo(view.sx(x), 0); ctx.lineTo(view.sx(x), h); }
    for (let y = Math.ceil(wy0 / unit) * unit; y <= wy1; y += unit) { ctx.moveTo(0, view.sy(y)); ctx.lineTo(w, view.sy(y)); }
    ctx.stroke();
    ctx.fillStyle = "#555"; ctx.font = "10px system-ui, sans-serif";
    for (let x = Math.ceil(wx0 / unit) * unit; x <= wx1; x += unit) ctx.fillText(fmt(x, unit < 1 ? 1 : 0), view.sx(x) + 2, h - 4);
    for (let y = Math.ceil(wy0 / unit) * unit; y <= wy1; y += unit) ctx.fillText(fmt(y, unit < 1 ? 1 : 0), 2, view.sy(y) - 2);
    if (wx0 <= 0 && 0 <= wx1 && wy0 <= 0 && 0 <= wy1) {      // the world's axes through its origin
      ctx.strokeStyle = "rgba(0, 0, 0, 0.25)"; ctx.beginPath();
      ctx.moveTo(view.sx(0), 0); ctx.lineTo(view.sx(0), h); ctx.moveTo(0, view.sy(0)); ctx.lineTo(w, view.sy(0)); ctx.stroke();
      ctx.fillText("x", w - 10, view.sy(0) - 3); ctx.fillText("y", view.sx(0) + 3, 10);
    }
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

  // An event in words, as swarm_contract/event_words.py says it: "step 12: slot 3 left (liveliness lost)".
  function eventText(e, full) {
    const who = e.slot !== null && e.slot !== undefined && e.slot >= 0 ? `slot ${e.slot}` : "";
    const verbs = { join: "joined", leave: "left" };
    const what = verbs[e.type] ? `${who} ${verbs[e.type]}`.trim()
      : e.type === "refused" ? `${who} answer refused as ${e.kind || "stale"}`.trim()
      : `fault ${e.kind}${who ? " on " + who : ""}`;
    return full ? `step ${e.step}: ${what}${e.detail ? " (" + e.detail + ")" : ""}` : what;
  }

  return { errors, bytesOf, eventText, gunzip, $, fmt, View, boxOf, drawArena, drawStrip, drawTimeline,
           modeColour, latencyColour, LEADER, LATE, NO_PLAN };
})();
