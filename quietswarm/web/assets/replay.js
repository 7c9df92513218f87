// The replay's source: the run inlined in the page (quietswarm/web/replay_data.py writes it),
// inflated by the browser's own DecompressionStream, decoded frame by frame as it is shown.
"use strict";

QS.replaySource = async function (data) {
  const started = performance.now();
  const scene = data.scene, n = scene.n, T = data.steps.length;
  const raw = {};
  for (const [key, b64] of Object.entries(data.blobs)) raw[key] = await QS.gunzip(QS.bytesOf(b64));
  const need = (key, bytes) => {
    if (raw[key].length !== bytes) throw new Error(`replay data: ${key} holds ${raw[key].length} bytes, expected ${bytes}`);
  };
  need("pos", T * n * 4); need("modes", T * n); need("latency", T * n);
  const rowBits = Math.ceil(n / 8);
  need("applied", T * rowBits); need("held", T * rowBits);

  // positions: low bytes, then high bytes, of differences modulo 2^16 -> absolute quanta
  // (a Uint16Array wraps as it stores)
  const cells = T * n * 2, q = new Uint16Array(cells);
  for (let c = 0; c < cells; c++) q[c] = raw.pos[c] | (raw.pos[cells + c] << 8);
  const row = 2 * n;
  for (let t = 1; t < T; t++) for (let c = 0, a = t * row, b = a - row; c < row; c++) q[a + c] += q[b + c];
  const [x0, y0, x1, y1] = scene.box, qx = (x1 - x0) / 65535, qy = (y1 - y0) / 65535;
  const leaderTrail = new Float32Array(2 * T);
  if (scene.leader >= 0) for (let t = 0; t < T; t++) {
    leaderTrail[2 * t] = x0 + q[t * row + 2 * scene.leader] * qx;
    leaderTrail[2 * t + 1] = y0 + q[t * row + 2 * scene.leader + 1] * qy;
  }

  // links: where each step's varint list starts (one pass), then sets rebuilt on demand
  const L = raw.links;
  let at = 0;
  const varint = () => {
    let v = 0, shift = 0, b;
    do { b = L[at++]; v += (b & 0x7f) * 2 ** shift; shift += 7; } while (b & 0x80);
    return v;
  };
  const starts = new Uint32Array(T);
  for (let t = 0; t < T; t++) {
    starts[t] = at;
    let m = varint();
    while (m-- > 0) { while (L[at++] & 0x80); }
  }
  if (at !== L.length) throw new Error(`replay data: links end at ${at} of ${L.length} bytes`);
  const listAt = (t) => {
    at = starts[t];
    const m = varint(), out = new Float64Array(m);
    let id = -1;
    for (let k = 0; k < m; k++) { id += varint() + 1; out[k] = id; }
    return out;
  };
  const xor = (a, b) => {            // symmetric difference of two sorted lists
    const out = new Float64Array(a.length + b.length);
    let i = 0, j = 0, k = 0;
    while (i < a.length && j < b.length) {
      if (a[i] < b[j]) out[k++] = a[i++]; else if (b[j] < a[i]) out[k++] = b[j++]; else { i++; j++; }
    }
    while (i < a.length) out[k++] = a[i++];
    while (j < b.length) out[k++] = b[j++];
    return out.subarray(0, k);
  };
  let cache = { t: -1, ids: null };
  const idsAt = (t) => {
    const K = data.keyframe, key = t - (t % K);
    let from = cache.t >= key && cache.t <= t ? cache.t : key, ids = from === cache.t ? cache.ids : listAt(key);
    for (let s = from + 1; s <= t; s++) ids = xor(ids, listAt(s));
    cache = { t, ids };
    return ids;
  };

  const bits = (buf, t) => {
    const out = new Uint8Array(n), base = t * rowBits;
    for (let i = 0; i < n; i++) out[i] = (buf[base + (i >> 3)] >> (i & 7)) & 1;
    return out;
  };
  const quantum = data.latency_quantum_s;
  let last = null;
  const frame = (t) => {
    if (last && last.index === t) return last;
    const pos = new Float32Array(row), base = t * row;
    for (let i = 0; i < n; i++) { pos[2 * i] = x0 + q[base + 2 * i] * qx; pos[2 * i + 1] = y0 + q[base + 2 * i + 1] * qy; }
    const ids = idsAt(t), pairs = new Uint32Array(2 * ids.length);
    for (let k = 0; k < ids.length; k++) { const a = Math.floor(ids[k] / n); pairs[2 * k] = a; pairs[2 * k + 1] = ids[k] - a * n; }
    const lat = new Float32Array(n);
    for (let i = 0; i < n; i++) { const c = raw.latency[t * n + i]; lat[i] = c ? (c - 1) * quantum : NaN; }
    last = { index: t, step: data.steps[t], pos, pairs, applied: bits(raw.applied, t), held: bits(raw.held, t),
             modes: raw.modes.subarray(t * n, (t + 1) * n), lat };
    return last;
  };
  const seen = data.seen ? await QS.seenSource(data.seen, T, n) : null;
  const first = data.steps.length ? data.steps[0] : 0;
  const contiguous = data.steps.every((s, k) => s === first + k);
  const rec = data.record;
  let status = { text: "", cls: "" };
  if (rec.truncated) status = { text: `This record was cut short: it replays up to step ${rec.last_step}, its last whole entry (the world did not end cleanly).`, cls: "warn" };
  else if (!rec.summary) status = { text: `No summary: the world did not end cleanly; the record replays up to step ${rec.last_step}.`, cls: "warn" };
  else if (rec.summary !== "completed") status = { text: `The run ended ${rec.summary} at step ${rec.last_step}.`, cls: "warn" };
  else if (rec.leader_reached_end_step !== null && rec.leader_reached_end_step !== undefined) status = { text: `completed · the leader reached its last waypoint at step ${rec.leader_reached_end_step}`, cls: "ok" };
  else status = { text: "completed · the leader did not reach its last waypoint", cls: "" };
  return {
    scene, live: false, steps: data.steps, series: data.series, events: data.events,
    length: () => T, frame,
    trail: (t) => leaderTrail.subarray(0, 2 * (t + 1)),
    indexOf: (step) => (contiguous ? (step - first >= 0 && step - first < T ? step - first : null) : (data.steps.indexOf(step) >= 0 ? data.steps.indexOf(step) : null)),
    status: () => status, decodeMs: performance.now() - started, seen,
  };
};

// --record-scans: each robot's scan and its answer by frame (quietswarm/web/seen_data.py).
QS.seenSource = async function (seen, T, n) {
  const raw = {};
  for (const key of ["counts", "points", "fix", "answer", "beams"]) if (seen[key]) raw[key] = await QS.gunzip(QS.bytesOf(seen[key]));
  const view = (bytes, Type) => new Type(bytes.buffer, bytes.byteOffset, bytes.byteLength / Type.BYTES_PER_ELEMENT);
  const counts = view(raw.counts, Uint16Array), packed = view(raw.points, Int16Array);
  const points = new Float32Array(packed.length);
  for (let k = 0; k < packed.length; k++) points[k] = packed[k] * seen.points_quantum;
  const fix = view(raw.fix, Float32Array), answer = view(raw.answer, Float32Array);
  const beams = raw.beams ? view(raw.beams, Float32Array) : null, B = seen.beam_count;
  const NONE = 0xffff;
  const offsets = new Uint32Array(T * n + 1);       // where each (frame, robot)'s points start
  for (let c = 0; c < T * n; c++) offsets[c + 1] = offsets[c] + (counts[c] === NONE ? 0 : counts[c]);
  return {
    dmax: seen.dmax, rangeError: seen.range_error, angleErrorDeg: seen.angle_error_deg, beams: B,
    at: (t, i) => {
      const c = t * n + i;
      if (t < 0 || t >= T || i < 0 || i >= n || counts[c] === NONE) return null;
      const a = answer.subarray(5 * c, 5 * c + 5);
      return { points: points.subarray(2 * offsets[c], 2 * offsets[c + 1]), fix: [fix[2 * c], fix[2 * c + 1]],
               answer: isFinite(a[0]) ? { dx: a[0], dy: a[1], bound: a[2], atClamp: a[3] > 0.5, latency: a[4] } : null,
               beams: beams ? beams.subarray(B * c, B * (c + 1)) : null };
    },
  };
};

(async () => {
  const loading = QS.$("qs-loading");
  try {
    const data = JSON.parse(QS.$("qs-data").textContent);
    const source = await QS.replaySource(data);
    loading.hidden = true;
    new QS.App(source);
    QS.$("qs-footer").textContent = `replay of ${data.scene.record} · ${data.steps.length} steps recorded · ${data.events.length} events · written by swarm replay`;
  } catch (err) {
    loading.textContent = "cannot show this run: " + (err && err.message ? err.message : err);
    QS.errors.push(String(err && err.message ? err.message : err));
  }
})();
