// The live view's source: `swarm view` streams the world's public state as Server-Sent Events
// (scene, state, status). The page keeps the newest periods (MAX_FRAMES, fewer for big swarms)
// so that one can scrub back while the run goes on; "live" returns to the newest.
"use strict";

(() => {
  const MAX_FRAMES = 3000, MAX_BYTES = 150e6;
  const loading = QS.$("qs-loading");
  loading.textContent = "waiting for the world's state…";
  const decode = (b64, Type) => {
    const bytes = QS.bytesOf(b64);
    return new Type(bytes.buffer, 0, bytes.length / Type.BYTES_PER_ELEMENT);
  };
  let status = { text: "connecting…", cls: "warn" }, ended = null, app = null, serverGone = false;
  const src = {
    scene: null, live: true, steps: [], events: [], frames: [], trailXY: [], bytes: 0,
    series: { links: [], applied_share: [], latency_p50_ms: [], latency_p99_ms: [], refused: [], held: [] },
    seen: null,           // the box of every position seen, for the "whole arena" view
    length() { return this.frames.length; },
    frame(i) { return this.frames[i]; },
    trail(i) { return this.trailXY.length ? new Float32Array(this.trailXY.slice(0, 2 * (i + 1))) : null; },
    indexOf(step) {
      const first = this.steps.length ? this.steps[0] : 0, i = step - first;
      return i >= 0 && i < this.steps.length && this.steps[i] === step ? i : this.steps.indexOf(step) >= 0 ? this.steps.indexOf(step) : null;
    },
    box() {
      const s = this.scene, b = this.seen ? this.seen.slice() : [-10, -10, 10, 10];
      for (const w of s.walls) { b[0] = Math.min(b[0], w[0], w[2]); b[1] = Math.min(b[1], w[1], w[3]); b[2] = Math.max(b[2], w[0], w[2]); b[3] = Math.max(b[3], w[1], w[3]); }
      return b;
    },
    status() {
      // Over: the world has gone, so "lost it: reconnecting" is what follows, not news.
      if (ended) return { text: `run over (${ended.reason}) at step ${ended.step} · ` + (serverGone ? "the view has stopped (scrub back through the run above)"
        : `waiting for the next run on ${status.endpoint || "the endpoint"}`), cls: ended.reason === "completed" ? "ok" : "warn" };
      if (status.connected && !this.frames.length) return { text: `${status.text}: waiting for the world's state`, cls: "warn" };
      return status;
    },
    reset(scene) {
      this.scene = scene; this.steps = []; this.events = []; this.frames = []; this.trailXY = []; this.bytes = 0;
      for (const k of Object.keys(this.series)) this.series[k] = [];
      this.seen = null; ended = null;
    },
    push(m) {
      const n = this.scene.n;
      if (m.n !== n) return;
      const pos = decode(m.pos, Float32Array);
      const f = { step: m.step, t: m.t_s, pos, pairs: decode(m.pairs, Uint16Array), applied: decode(m.applied, Uint8Array),
                  held: decode(m.held, Uint8Array), modes: decode(m.modes, Uint8Array), lat: decode(m.lat, Float32Array) };
      this.frames.push(f); this.steps.push(m.step); this.bytes += 8 * n + 2 * f.pairs.length + 10 * n;
      const fig = m.fig, ser = this.series;
      ser.links.push(fig.links); ser.applied_share.push(fig.applied_share);
      ser.latency_p50_ms.push(fig.latency_p50_s === null ? null : 1e3 * fig.latency_p50_s);
      ser.latency_p99_ms.push(fig.latency_p99_s === null ? null : 1e3 * fig.latency_p99_s);
      ser.refused.push(m.refused); ser.held.push(f.held.reduce((a, b) => a + b, 0));
      if (m.refused) this.events.push({ step: m.step, type: "refused", kind: "stale", slot: null, detail: `${m.refused} answers refused` });
      const L = this.scene.leader;
      if (L >= 0) this.trailXY.push(pos[2 * L], pos[2 * L + 1]);
      if (!this.scene.leader_start && L >= 0) this.scene.leader_start = [pos[2 * L], pos[2 * L + 1]];
      const b = QS.boxOf(pos, n, 2 * this.scene.robot_diameter);
      this.seen = this.seen ? [Math.min(this.seen[0], b[0]), Math.min(this.seen[1], b[1]), Math.max(this.seen[2], b[2]), Math.max(this.seen[3], b[3])] : b;
      while (this.frames.length > MAX_FRAMES || (this.bytes > MAX_BYTES && this.frames.length > 2)) this.drop();
    },
    drop() {
      const f = this.frames.shift(), n = this.scene.n;
      this.bytes -= 8 * n + 2 * f.pairs.length + 10 * n;
      this.steps.shift();
      for (const k of Object.keys(this.series)) this.series[k].shift();
      if (this.scene.leader >= 0) this.trailXY.splice(0, 2);
      while (this.events.length && this.events[0].step < this.steps[0]) this.events.shift();
      if (app) app.index = Math.max(0, app.index - 1);
    },
    onchange: null,
  };
  const changed = () => { if (src.onchange) src.onchange(); };
  const events = new EventSource("events");
  events.addEventListener("status", (e) => {
    status = JSON.parse(e.data); serverGone = false;
    if (!app) loading.textContent = src.status().text;
    changed();
  });
  events.addEventListener("scene", (e) => {
    const scene = JSON.parse(e.data);
    if (!src.scene || src.scene.run !== scene.run) {
      src.reset(scene);
      if (app) { app.scene = scene; app.describe(); app.view.user = false; app.index = 0; app.following = true; }
    }
    if (!app) { loading.hidden = true; app = new QS.App(src); }
    changed();
  });
  events.addEventListener("events", (e) => {      // joins, leaves, faults (before their period's state)
    if (!src.scene) return;
    for (const ev of JSON.parse(e.data)) src.events.push(ev);
    changed();
  });
  events.addEventListener("state", (e) => {
    if (!src.scene) return;
    const m = JSON.parse(e.data);
    if (m.end) { ended = m; changed(); return; }
    if (m.run !== src.scene.run) return;
    ended = null;
    src.push(m);
    changed();
  });
  events.onerror = () => {
    serverGone = true;
    status = { text: "lost the page's server (swarm view stopped?): the browser keeps trying", cls: "bad" };
    if (!app) loading.textContent = status.text;
    changed();
  };
  // Before the first scene the page has no App: the hook says what it is waiting for.
  window.quietswarm = {
    errors: QS.errors,
    state: () => ({ ready: false, live: true, frames: 0, robotsDrawn: 0, status: src.status().text, errors: QS.errors.slice() }),
  };
})();
