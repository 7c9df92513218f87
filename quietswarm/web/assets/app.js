// The page's controller: playback, the scrubber, the strips' labels, the legend, hovering, and
// the test hook (window.quietswarm). Works on any source with the interface replay.js and
// live.js implement: scene, live, length(), frame(i), steps, series, events, trail(i), status().
"use strict";

QS.App = class {
  constructor(source) {
    const $ = QS.$;
    this.src = source;
    this.scene = source.scene;
    this.arena = $("qs-arena");
    this.view = new QS.View(this.arena);
    this.index = 0;                 // the cursor, a frame index (fractional while playing)
    this.playing = false;
    this.following = source.live;   // live: stay on the newest period
    this.speed = 1;
    this.selected = null;
    this.picked = null;             // clicked: its scan and its answer are drawn (--record-scans)
    this.dirty = true;
    this.drawn = { robots: 0, links: 0 };
    this.smooth = null;             // "follow" view: the eased box
    this.ui = { play: $("qs-play"), scrub: $("qs-scrub"), clock: $("qs-clock"), speed: $("qs-speed"),
                colour: $("qs-colour"), viewMode: $("qs-view"), links: $("qs-links"), trail: $("qs-trail"),
                live: $("qs-live"), legend: $("qs-legend"), tip: $("qs-tip"), status: $("qs-status") };
    this.strips = { timeline: $("qs-timeline"), links: $("qs-strip-links"),
                    applied: $("qs-strip-applied"), latency: $("qs-strip-latency") };
    this.bind();
    this.describe();
    source.onchange = () => this.changed();
    window.quietswarm = this.hook();
    let last = performance.now();
    const tick = (now) => {
      const elapsed = Math.min((now - last) / 1000, 0.25);
      last = now;
      this.advance(elapsed);
      if (this.dirty) this.render();
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  describe() {
    const s = this.scene, $ = QS.$;
    $("qs-name").textContent = s.name || "quietswarm";
    document.title = (s.name || "quietswarm") + (this.src.live ? " (live)" : " (replay)");
    const facts = [`${s.n} robots`, s.dim === 3 ? "3-D, seen from above" : null,
                   s.mode ? `${s.mode.replace("_", " ")}` : null, `dt ${QS.fmt(1e3 * s.dt_s, 0)} ms`,
                   s.seed !== undefined && s.seed !== null ? `seed ${s.seed}` : null];
    $("qs-facts").textContent = facts.filter(Boolean).join(" · ");
    this.ui.live.hidden = !this.src.live;
  }

  changed() {
    const n = this.src.length();
    this.ui.scrub.max = String(Math.max(n - 1, 0));
    if (this.following) this.index = Math.max(n - 1, 0);
    this.dirty = true;
  }

  // ---------------------------------------------------------------- input
  bind() {
    const ui = this.ui;
    ui.play.onclick = () => (this.playing ? this.pause() : this.play());
    QS.$("qs-back").onclick = () => this.seek(Math.round(this.index) - 1);
    QS.$("qs-fwd").onclick = () => this.seek(Math.round(this.index) + 1);
    ui.scrub.oninput = () => this.seek(Number(ui.scrub.value));
    ui.speed.onchange = () => { this.speed = Number(ui.speed.value); };
    for (const el of [ui.colour, ui.links, ui.trail]) el.onchange = () => { this.dirty = true; };
    ui.viewMode.onchange = () => { this.view.user = false; this.smooth = null; this.dirty = true; };
    ui.live.onclick = () => { this.following = true; this.changed(); };
    window.addEventListener("resize", () => { this.dirty = true; });
    document.addEventListener("keydown", (e) => {
      if (e.target && (e.target.tagName === "SELECT" || e.target.tagName === "INPUT" && e.target.type !== "range")) return;
      const k = e.key;
      if (k === " ") { e.preventDefault(); this.playing ? this.pause() : this.play(); }
      else if (k === "ArrowLeft") { e.preventDefault(); this.seek(Math.round(this.index) - 1); }
      else if (k === "ArrowRight") { e.preventDefault(); this.seek(Math.round(this.index) + 1); }
      else if (k === "Escape") this.pick(null);
      else if (k === "Home") this.seek(0);
      else if (k === "End") this.seek(this.src.length() - 1);
    });
    // zoom, pan, hover
    const a = this.arena;
    a.addEventListener("wheel", (e) => {
      e.preventDefault();
      const r = a.getBoundingClientRect();
      this.view.zoom(e.clientX - r.left, e.clientY - r.top, Math.exp(-e.deltaY * 0.0015));
      this.dirty = true;
    }, { passive: false });
    let drag = null, down = null;
    a.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; down = drag; a.classList.add("dragging"); });
    window.addEventListener("mouseup", (e) => {
      if (down && e.target === a && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 4) {
        const r = a.getBoundingClientRect();       // a click, not a drag: pick the robot under it
        this.pick(this.nearest(e.clientX - r.left, e.clientY - r.top));
      }
      drag = null; down = null; a.classList.remove("dragging");
    });
    a.addEventListener("mousemove", (e) => {
      if (drag) {
        this.view.pan(e.clientX - drag[0], e.clientY - drag[1]);
        drag = [e.clientX, e.clientY]; this.dirty = true; return;
      }
      const r = a.getBoundingClientRect();
      this.hover(e.clientX - r.left, e.clientY - r.top);
    });
    a.addEventListener("mouseleave", () => { this.selected = null; ui.tip.hidden = true; this.dirty = true; });
    a.addEventListener("dblclick", () => { this.view.user = false; this.smooth = null; this.dirty = true; });
    for (const c of Object.values(this.strips)) {
      const seekAt = (e) => {
        const r = c.getBoundingClientRect(), n = this.src.length();
        this.seek(Math.round(((e.clientX - r.left) / Math.max(r.width, 1)) * (n - 1)));
      };
      let down = false;
      c.addEventListener("mousedown", (e) => { down = true; seekAt(e); });
      window.addEventListener("mouseup", () => { down = false; });
      c.addEventListener("mousemove", (e) => { if (down) seekAt(e); });
    }
    this.strips.timeline.addEventListener("mousemove", (e) => this.eventTip(e));
    this.strips.timeline.addEventListener("mouseleave", () => { ui.tip.hidden = true; });
  }

  play() {
    if (!this.src.live && Math.round(this.index) >= this.src.length() - 1) this.index = 0;
    this.playing = true; this.ui.play.innerHTML = "&#10074;&#10074;"; this.dirty = true;
  }
  pause() { this.playing = false; this.ui.play.innerHTML = "&#9654;"; this.dirty = true; }

  seek(i) {
    const n = this.src.length();
    this.index = Math.max(0, Math.min(n - 1, Math.round(i)));
    this.following = this.src.live && this.index >= n - 1;
    this.dirty = true;
  }

  advance(elapsed) {
    if (!this.playing) return;
    const n = this.src.length();
    this.index += (elapsed / this.scene.dt_s) * this.speed;
    if (this.index >= n - 1) {
      this.index = Math.max(n - 1, 0);
      if (this.src.live) this.following = true; else this.pause();
    }
    this.dirty = true;
  }

  // ---------------------------------------------------------------- drawing
  viewBox(frame) {
    const s = this.scene;
    if (this.ui.viewMode.value === "follow") {
      const box = QS.boxOf(frame.pos, s.n, 4 * s.robot_diameter);
      const w = box[2] - box[0], h = box[3] - box[1], side = Math.max(w, h, 20 * s.robot_diameter);
      const target = [(box[0] + box[2] - side) / 2, (box[1] + box[3] - side) / 2, (box[0] + box[2] + side) / 2, (box[1] + box[3] + side) / 2];
      if (!this.smooth) this.smooth = target;
      else this.smooth = this.smooth.map((v, k) => v + 0.15 * (target[k] - v));
      if (this.playing || this.src.live) this.dirty = true;      // keep easing
      return this.smooth;
    }
    return this.src.box ? this.src.box(frame) : s.box;
  }

  render() {
    const started = performance.now();
    this.dirty = false;
    const n = this.src.length(), ui = this.ui;
    this.renderStatus();
    if (!n) { this.drawn = { robots: 0, links: 0 }; return; }
    const i = Math.max(0, Math.min(n - 1, Math.floor(this.index)));
    const frame = this.src.frame(i);
    this.view.measure();
    if (!this.view.user) this.view.fit(this.viewBox(frame));
    const seen = this.src.seen && this.picked !== null ? this.src.seen.at(i, this.picked) : null;
    const opts = { colour: ui.colour.value, links: ui.links.checked, trail: ui.trail.checked, selected: this.selected,
                   picked: this.picked, seen, seenInfo: this.src.seen };
    this.drawn = QS.drawArena(this.arena, this.view, this.scene, frame, this.src.trail(i), opts);
    this.renderSeen(frame, seen);
    this.current = { i, frame };
    ui.scrub.max = String(n - 1);
    ui.scrub.value = String(i);
    const steps = this.scene.steps_planned;
    ui.clock.textContent = `step ${frame.step}${steps ? " / " + steps : ""} · sim t ${QS.fmt(frame.step * this.scene.dt_s, 2)} s`;
    ui.clock.title = "sim t = step × dt, the exports' sim_t_s and the MCAP's time";
    this.renderLegend(frame, opts.colour);
    this.renderStrips(i);
    this.renderMs = performance.now() - started;
  }

  renderStatus() {
    const st = this.src.status();
    this.ui.status.textContent = st.text;
    this.ui.status.className = "status " + (st.cls || "");
  }

  renderLegend(frame, how) {
    const s = this.scene, rows = [];
    const sw = (colour, border, dashed) => `<span class="sw" style="background:${colour};border-color:${border || "#333"};${dashed ? "border-style:dashed" : ""}"></span>`;
    if (how === "mode") {
      const counts = new Map();
      for (let i = 0; i < s.n; i++) if (i !== s.leader) counts.set(frame.modes[i], (counts.get(frame.modes[i]) || 0) + 1);
      for (const [m, c] of [...counts].sort((a, b) => a[0] - b[0])) {
        const name = m === 255 ? "no plan" : (s.costs[m] || `mode ${m}`), kind = m === 255 ? "" : (s.kinds[m] || "");
        rows.push(`<div class="row">${sw(QS.modeColour(m))}${esc(name)}${kind ? ` <i>(${esc(kind)})</i>` : ""}&nbsp; ${c}</div>`);
      }
      rows.push(`<div class="row">${sw("#fff", "#555")}no command applied this period</div>`);
    } else if (how === "latency") {
      const stops = [0, 0.25, 0.5, 0.75, 0.999].map((f) => QS.latencyColour(f)).join(",");
      rows.push(`<div class="row">0 <span class="bar" style="background:linear-gradient(90deg,${stops})"></span> ${QS.fmt(1e3 * s.dt_s, 0)} ms</div>`);
      rows.push(`<div class="row">${sw(QS.LATE)}a period or longer · ${sw("#fff", "#555")}no command</div>`);
    } else {
      rows.push(`<div class="row">${sw("#4c78a8")}applied · ${sw("#f58518")}not applied</div>`);
    }
    if (frame.held && frame.held.some((h) => !h)) rows.push(`<div class="row">${sw("#fff", "#999", true)}slot vacant</div>`);
    if (s.leader >= 0) rows.push(`<div class="row">${sw(QS.LEADER, "#000")}leader (slot ${s.leader})</div>`);
    this.ui.legend.innerHTML = rows.join("");
  }

  renderStrips(i) {
    const src = this.src, s = this.scene, ser = src.series, $ = QS.$;
    const at = (arr) => (arr && i < arr.length ? arr[i] : null);
    const idx = (step) => src.indexOf(step);
    QS.drawTimeline(this.strips.timeline, src.length(), src.events, idx, i);
    QS.drawStrip(this.strips.links, ser.links, i, { lo: 0, refs: [{ y: s.n - 1, colour: "#000" }], colour: "#1f4e9c" });
    QS.drawStrip(this.strips.applied, ser.applied_share.map((x) => (x === null ? null : 100 * x)), i, { lo: 0, hi: 104, label: 100, unit: " %", colour: "#2ca02c", refs: [{ y: 100, colour: "#bbb" }] });
    QS.drawStrip(this.strips.latency, ser.latency_p99_ms, i, { lo: 0, unit: " ms", refs: [{ y: 1e3 * s.dt_s, colour: "#d62728" }], colour: "#9467bd" });
    const counts = { fault: 0, refused: 0, join: 0, leave: 0 };
    for (const e of src.events) counts[e.type] = (counts[e.type] || 0) + 1;
    const here = src.events.filter((e) => e.step === src.steps[i]);
    $("qs-timeline-label").innerHTML = `events: <b>${counts.fault}</b> faults (red) · <b>${counts.refused}</b> refused as stale (orange) · ${counts.join} joins, ${counts.leave} leaves (top)` +
      (here.length ? ` · this step: ${esc(here.slice(0, 3).map((e) => QS.eventText(e, false)).join("; "))}${here.length > 3 ? " …" : ""}` : "");
    $("qs-links-label").innerHTML = `links <b>${at(ser.links) ?? "–"}</b> · dashed: N−1 = ${s.n - 1}, the fewest that can keep ${s.n} robots connected`;
    const share = at(ser.applied_share), held = at(ser.held);
    $("qs-applied-label").innerHTML = `commands applied <b>${share === null ? "–" : QS.fmt(100 * share, 1) + " %"}</b> of ${held ?? "–"} held slots`;
    $("qs-latency-label").innerHTML = `scan → command latency p99 <b>${QS.fmt(at(ser.latency_p99_ms), 2)} ms</b> · dashed red: dt = ${QS.fmt(1e3 * s.dt_s, 0)} ms`;
  }

  nearest(px, py) {
    if (!this.current) return null;
    const s = this.scene, pos = this.current.frame.pos;
    let best = null, bestD = Math.max(8, (s.robot_diameter / 2) * this.view.scale + 3);
    for (let i = 0; i < s.n; i++) {
      const d = Math.hypot(this.view.sx(pos[2 * i]) - px, this.view.sy(pos[2 * i + 1]) - py);
      if (d < bestD) { bestD = d; best = i; }
    }
    return best;
  }

  pick(i) { this.picked = i; this.dirty = true; }

  // The picked robot's scan and answer in words (the drawing is core.js's drawSeen).
  renderSeen(frame, seen) {
    const box = QS.$("qs-seen"), i = this.picked, s = this.scene;
    if (!box) return;
    if (i === null) { box.hidden = true; return; }
    const lines = [`<b>slot ${i}${i === s.leader ? " (leader)" : ""}</b> at step ${frame.step} <span class="x" title="Esc">click elsewhere or Esc to close</span>`];
    if (!this.src.seen) lines.push(this.src.live ? "the live state carries no scans: replay a record made with <code>--record-scans</code>" : "recorded without its scans: run with <code>--record-scans</code> to see what it sensed");
    else if (!seen) lines.push("no scan sent to it this step (slot vacant, or the run's last step)");
    else {
      const m = seen.points.length / 2, info = this.src.seen;
      const off = Math.hypot(seen.fix[0] - frame.pos[2 * i], seen.fix[1] - frame.pos[2 * i + 1]);
      lines.push(`scan: <b>${m}</b> robots sensed (squares; shaded: ±${QS.fmt(info.angleErrorDeg, 1)}° bearing, ±${QS.fmt(info.rangeError, 2)} range) within d<sub>max</sub> ${QS.fmt(info.dmax, 1)} (dashed)`);
      lines.push(`fix (×): off its true position by ${QS.fmt(off, 3)}` + (seen.beams ? ` · ${seen.beams.length} beams (cyan), nearest ${QS.fmt(Math.min(...seen.beams), 2)}` : ""));
      const c = seen.answer;
      if (!c) lines.push("answer: none arrived in time for the next step");
      else {
        const len = Math.hypot(c.dx, c.dy);
        lines.push(`answer: step (${QS.fmt(c.dx, 3)}, ${QS.fmt(c.dy, 3)}), |step| ${QS.fmt(len, 3)} of a bound ${QS.fmt(c.bound, 3)} along it` +
                   (c.atClamp ? " · <b class=\"clamp\">at its clamp</b>" : "") + ` · latency ${QS.fmt(1e3 * c.latency, 2)} ms`);
        lines.push(`arrow: one second at that speed (${QS.fmt(len / s.dt_s, 2)} units/s)${c.atClamp ? ", red: clamped" : ""}`);
      }
    }
    box.innerHTML = lines.map((l) => `<div>${l}</div>`).join("");
    box.hidden = false;
  }

  hover(px, py) {
    if (!this.current) return;
    const { frame } = this.current, s = this.scene, pos = frame.pos;
    const best = this.nearest(px, py);
    if (best !== this.selected) { this.selected = best; this.dirty = true; }
    const tip = this.ui.tip;
    if (best === null) { tip.hidden = true; return; }
    const m = frame.modes[best], lat = frame.lat[best];
    let degree = 0;
    if (frame.pairs) for (let k = 0; k < frame.pairs.length; k++) if (frame.pairs[k] === best) degree++;
    // the slot's process at this step: its last join's detail (pid on host: a pod's name)
    const joined = this.src.events.filter((ev) => ev.type === "join" && ev.slot === best && ev.step <= frame.step).pop();
    tip.textContent = [`slot ${best}${best === s.leader ? " (leader)" : ""}${joined ? " · " + joined.detail : ""}`,
      `mode ${m === 255 ? "no plan" : s.costs[m] || m}`,
      frame.held && !frame.held[best] ? "slot vacant" : (frame.applied[best] ? "command applied" : "no command applied"),
      `latency ${isFinite(lat) ? QS.fmt(1e3 * lat, 2) + " ms" : "–"} · ${degree} links`,
      `at (${QS.fmt(pos[2 * best], 2)}, ${QS.fmt(pos[2 * best + 1], 2)})`].join("\n");
    tip.hidden = false;
    tip.style.left = Math.min(px + 14, this.arena.clientWidth - 190) + "px";
    tip.style.top = Math.max(py - 10, 0) + "px";
  }

  eventTip(e) {
    const c = this.strips.timeline, r = c.getBoundingClientRect(), n = this.src.length();
    const i = Math.round(((e.clientX - r.left) / Math.max(r.width, 1)) * (n - 1));
    const near = this.src.events.filter((ev) => { const j = this.src.indexOf(ev.step); return j !== null && Math.abs(j - i) <= Math.max(1, n / r.width * 3); });
    const tip = this.ui.tip;
    if (!near.length) { tip.hidden = true; return; }
    tip.textContent = near.slice(0, 8).map((ev) => QS.eventText(ev, true)).join("\n") + (near.length > 8 ? `\n… ${near.length - 8} more` : "");
    tip.hidden = false;
    const stage = QS.$("qs-stage").getBoundingClientRect();
    tip.style.left = Math.max(0, Math.min(e.clientX - stage.left, stage.width - 320)) + "px";
    tip.style.top = (stage.height - 20 - 16 * Math.min(near.length, 9)) + "px";
  }

  // ---------------------------------------------------------------- what a test reads back
  hook() {
    return {
      errors: QS.errors,
      state: () => {
        const n = this.src.length(), i = Math.max(0, Math.min(n - 1, Math.floor(this.index)));
        return { ready: true, live: this.src.live, frames: n, index: n ? i : -1,
                 step: n ? this.src.steps[i] : null, robots: this.scene.n,
                 robotsDrawn: this.drawn.robots, linksDrawn: this.drawn.links, picked: this.picked,
                 drawnStep: this.current ? this.current.frame.step : null,
                 seenDrawn: this.drawn.seen || null, seenText: QS.$("qs-seen") && !QS.$("qs-seen").hidden ? QS.$("qs-seen").textContent : "",
                 playing: this.playing, following: this.following, speed: this.speed,
                 renderMs: this.renderMs, decodeMs: this.src.decodeMs,
                 status: this.src.status().text, errors: QS.errors.slice() };
      },
      play: () => this.play(), pause: () => this.pause(), seek: (i) => this.seek(i), pick: (i) => this.pick(i),
      robotAt: (i) => {         // where robot i is drawn, in page pixels (for a test's click)
        if (!this.current) return null;
        const r = this.arena.getBoundingClientRect(), p = this.current.frame.pos;   // as last drawn
        return [r.left + this.view.sx(p[2 * i]), r.top + this.view.sy(p[2 * i + 1])];
      },
      setSpeed: (x) => { this.speed = x; },
    };
  }
};

function esc(text) {
  return String(text).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
}
