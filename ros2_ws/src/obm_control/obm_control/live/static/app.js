// obm live dashboard: a Foxglove WebSocket protocol client (subprotocol foxglove.sdk.v1) in plain JS.
// It subscribes to the derived JSON channels (/obm/live/*), draws them, and calls the JSON services.
// window.obmLive exposes what is drawn (tests read it; nothing else depends on it).
"use strict";
(function () {
  const WINDOW_S = 10;                       // seconds shown by the scrolling plots
  const MAX_POINTS = 5000;
  const state = {
    connected: false, config: null, channels: {}, services: {}, callId: 1, pending: {},
    errors: [], torque: [], arm: null, health: {}, status: {}, lastSwap: null, received: {},
  };
  window.obmLive = state;
  const $ = (id) => document.getElementById(id);
  const dec = new TextDecoder();
  const enc = new TextEncoder();

  // ---- protocol ------------------------------------------------------------------------------
  function connect(url) {
    const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
    ws.binaryType = "arraybuffer";
    state.ws = ws;
    ws.onopen = () => setConn(true);
    ws.onclose = () => { setConn(false); setTimeout(() => connect(url), 1000); };
    ws.onmessage = (ev) => (typeof ev.data === "string" ? onText(JSON.parse(ev.data)) : onBinary(ev.data));
  }
  function setConn(on) {
    state.connected = on;
    const b = $("conn");
    b.textContent = on ? "connected" : "disconnected";
    b.className = "badge " + (on ? "on" : "off");
    b.dataset.state = on ? "connected" : "disconnected";
  }
  function onText(msg) {
    if (msg.op === "advertise") {
      const subs = [];
      for (const c of msg.channels) {
        state.channels[c.id] = c;
        if (c.topic.startsWith("/obm/live/")) subs.push({ id: c.id, channelId: c.id });
      }
      if (subs.length) state.ws.send(JSON.stringify({ op: "subscribe", subscriptions: subs }));
    } else if (msg.op === "unadvertise") {
      for (const id of msg.channelIds) delete state.channels[id];
    } else if (msg.op === "advertiseServices") {
      for (const s of msg.services) state.services[s.name] = s.id;
    } else if (msg.op === "serviceCallFailure") {
      const p = state.pending[msg.callId];
      if (p) { delete state.pending[msg.callId]; p.reject(new Error(msg.message)); }
    } else if (msg.op === "status") {
      console.log("server status:", msg.message);
    }
  }
  function onBinary(buf) {
    const v = new DataView(buf);
    const op = v.getUint8(0);
    if (op === 1) {                                         // message data
      const sub = v.getUint32(1, true);
      const c = state.channels[sub];
      if (!c) return;
      onMessage(c.topic, JSON.parse(dec.decode(new Uint8Array(buf, 13))));
    } else if (op === 3) {                                  // service call response
      const callId = v.getUint32(5, true);
      const n = v.getUint32(9, true);
      const p = state.pending[callId];
      if (p) { delete state.pending[callId]; p.resolve(JSON.parse(dec.decode(new Uint8Array(buf, 13 + n)))); }
    }
  }
  function call(name, body) {
    const sid = state.services[name];
    if (sid === undefined) return Promise.reject(new Error(`service ${name} is not advertised`));
    const callId = state.callId++;
    const e = enc.encode("json");
    const payload = enc.encode(JSON.stringify(body));
    const out = new Uint8Array(13 + e.length + payload.length);
    const v = new DataView(out.buffer);
    v.setUint8(0, 2); v.setUint32(1, sid, true); v.setUint32(5, callId, true); v.setUint32(9, e.length, true);
    out.set(e, 13); out.set(payload, 13 + e.length);
    return new Promise((resolve, reject) => { state.pending[callId] = { resolve, reject }; state.ws.send(out); });
  }

  // ---- data ----------------------------------------------------------------------------------
  function push(buf, item) {
    buf.push(item);
    if (buf.length > MAX_POINTS) buf.splice(0, buf.length - MAX_POINTS);
  }
  function onMessage(topic, m) {
    state.received[topic] = (state.received[topic] || 0) + 1;
    if (topic === "/obm/live/errors") {
      push(state.errors, m);
      const r = $("err-readout");
      if (m.e_deg) {
        r.textContent = `t ${m.t.toFixed(2)} s  e1 ${m.e_deg[0].toFixed(3)}°  e2 ${m.e_deg[1].toFixed(3)}°`;
        r.dataset.e1 = m.e1; r.dataset.e2 = m.e2;
      } else {
        r.textContent = `t ${m.t.toFixed(2)} s  distance ${(1000 * m.distance).toFixed(2)} mm`;
        r.dataset.distance = m.distance;
      }
      r.dataset.stampNs = m.stamp_ns;
      $("clock").textContent = `t = ${m.t.toFixed(2)} s`;
    } else if (topic === "/obm/live/torque") {
      push(state.torque, m);
      if (m.fraction[0] !== null)
        $("tau-readout").textContent = `τ1/τmax ${m.fraction[0].toFixed(3)}  τ2/τmax ${m.fraction[1].toFixed(3)}`;
    } else if (topic === "/obm/live/arm") {
      state.arm = m;
      $("qb").textContent = deg(m.qb);
      $("qbhat").textContent = m.qb_estimate === null ? "–" : deg(m.qb_estimate);
    } else if (topic === "/obm/live/health") {
      state.health = m; drawHealth();
    } else if (topic === "/obm/live/status") {
      onStatus(m);
    }
  }
  const deg = (r) => (r * 180 / Math.PI).toFixed(2) + "°";

  function onStatus(m) {
    state.status = m;
    if (m.did_seek) { state.errors.length = 0; state.torque.length = 0; }
    if (m.mode === "replay") {
      const s = $("scrub");
      s.max = (m.end - m.start).toFixed(2);
      if (!state.scrubbing) s.value = (m.time - m.start).toFixed(2);
      $("scrub-time").textContent = `${(m.time - m.start).toFixed(2)} / ${(m.end - m.start).toFixed(2)} s` + (m.playing ? "" : " (paused)");
    }
    if ("recording" in m) setRecording(m.recording);
  }

  // ---- drawing -------------------------------------------------------------------------------
  function drawArm(id, pts, angle, estimate) {
    const cv = $(id), g = cv.getContext("2d");
    const W = cv.width, H = cv.height;
    const reach = Math.max(...[pts.root, pts.elbow, pts.payload].map((p) => Math.hypot(p[0], p[1])));
    state.reach = Math.max(state.reach || 0, reach);                // metres -> pixels: the arm fills the view
    const s = Math.min(W / 2, H * 0.8) * 0.85 / state.reach;
    g.clearRect(0, 0, W, H);
    const X = (p) => W / 2 + s * p[0], Y = (p) => H * 0.85 - s * p[1];
    g.strokeStyle = "#3a4450"; g.lineWidth = 1;
    g.beginPath(); g.moveTo(0, Y([0, 0])); g.lineTo(W, Y([0, 0])); g.stroke();
    const base = (a, color, dash) => {                        // the base: a line through O at angle a
      g.save(); g.setLineDash(dash); g.strokeStyle = color; g.lineWidth = 3;
      const c = Math.cos(a), sn = Math.sin(a), L = 1.1 * state.reach;
      g.beginPath(); g.moveTo(X([-L * c, -L * sn]), Y([-L * c, -L * sn])); g.lineTo(X([L * c, L * sn]), Y([L * c, L * sn])); g.stroke();
      g.restore();
    };
    if (estimate !== null && estimate !== undefined) base(estimate, "#8a94a3", [6, 4]);
    base(angle, "#e6e9ee", []);
    g.strokeStyle = "#e6e9ee"; g.lineWidth = 1.5;
    g.beginPath(); g.moveTo(X([0, 0]), Y([0, 0])); g.lineTo(X(pts.root), Y(pts.root)); g.stroke();
    g.lineWidth = 6; g.lineCap = "round";
    g.strokeStyle = "#4fc3f7"; g.beginPath(); g.moveTo(X(pts.root), Y(pts.root)); g.lineTo(X(pts.elbow), Y(pts.elbow)); g.stroke();
    g.strokeStyle = "#ffb74d"; g.beginPath(); g.moveTo(X(pts.elbow), Y(pts.elbow)); g.lineTo(X(pts.payload), Y(pts.payload)); g.stroke();
    g.fillStyle = "#ef5350"; g.beginPath(); g.arc(X(pts.payload), Y(pts.payload), 6, 0, 2 * Math.PI); g.fill();
  }
  function drawPlot(id, buf, series, fixed) {
    const cv = $(id), g = cv.getContext("2d");
    const W = cv.width, H = cv.height;
    g.clearRect(0, 0, W, H);
    if (!buf.length) return;
    const t1 = buf[buf.length - 1].t, t0 = t1 - WINDOW_S;
    let lo = fixed ? fixed[0] : Infinity, hi = fixed ? fixed[1] : -Infinity;
    const vis = buf.filter((m) => m.t >= t0);
    if (!fixed) for (const m of vis) for (const s of series) { const y = s.get(m); if (y !== null && isFinite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); } }
    if (!(hi > lo)) { hi = lo + 1; lo -= 1; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const X = (t) => ((t - t0) / WINDOW_S) * W, Y = (y) => H - ((y - lo) / (hi - lo)) * H;
    g.strokeStyle = "#2a323c"; g.lineWidth = 1; g.fillStyle = "#8a94a3"; g.font = "11px monospace";
    for (const y of [lo + pad, 0, hi - pad]) { g.beginPath(); g.moveTo(0, Y(y)); g.lineTo(W, Y(y)); g.stroke(); g.fillText(y.toFixed(3), 4, Y(y) - 2); }
    for (const s of series) {
      g.strokeStyle = s.color; g.lineWidth = 1.5; g.beginPath();
      let first = true;
      for (const m of vis) { const y = s.get(m); if (y === null || !isFinite(y)) { first = true; continue; } if (first) g.moveTo(X(m.t), Y(y)); else g.lineTo(X(m.t), Y(y)); first = false; }
      g.stroke();
    }
    series.forEach((s, i) => { g.fillStyle = s.color; g.fillText(s.label, W - 60, 14 + 14 * i); });
  }
  function drawHealth() {
    const rows = Object.entries(state.health).filter(([k]) => k !== "t");
    const bad = new Set(["overruns", "watchdog_trips", "commands_foreign", "deadline_misses"]);
    const show = (k, v) => (v === null || v === "None" ? "–" : typeof v === "number" && k.includes("_us") ? Math.round(v) + " µs" : v);
    $("health").tBodies[0].innerHTML = rows.map(([k, v]) =>
      `<tr><td>${k}</td><td class="${bad.has(k) && v > 0 ? "warn" : ""}" data-key="${k}">${show(k, v)}</td></tr>`).join("");
  }
  function frame() {
    if (state.arm) {
      drawArm("arm-global", state.arm.global, state.arm.qb, state.arm.qb_estimate);
      drawArm("arm-base", state.arm.base, 0, null);
    }
    const deg1 = (i) => (m) => (m.e_deg ? m.e_deg[i] : null);
    if (state.errors.length && !state.errors[state.errors.length - 1].e_deg) {
      $("err-unit").textContent = "[mm]";
      drawPlot("plot-errors", state.errors, [{ label: "distance", color: "#4fc3f7", get: (m) => 1000 * m.distance }]);
    } else {
      drawPlot("plot-errors", state.errors, [{ label: "e1", color: "#4fc3f7", get: deg1(0) }, { label: "e2", color: "#ffb74d", get: deg1(1) }]);
    }
    drawPlot("plot-torque", state.torque, [{ label: "τ1/max", color: "#4fc3f7", get: (m) => m.fraction[0] },
      { label: "τ2/max", color: "#ffb74d", get: (m) => m.fraction[1] }], [-1, 1]);
    requestAnimationFrame(frame);
  }

  // ---- controls ------------------------------------------------------------------------------
  function showResult(el, text, good) { el.textContent = text; el.className = "mono result " + (good ? "good" : "bad"); }
  async function swap() {
    const name = $("controller-name").value.trim() || $("controller").value;
    const body = { name, design: $("controller-design").value.trim(), base_source: $("base-source").value };
    const el = $("swap-result");
    el.dataset.accepted = "";
    try {
      const res = await call("/obm/live/controller_set", body);
      state.lastSwap = res;
      showResult(el, res.message || res.error, !!res.accepted);
      el.dataset.accepted = String(!!res.accepted);
    } catch (e) { state.lastSwap = { error: String(e) }; showResult(el, String(e), false); el.dataset.accepted = "false"; }
  }
  function setRecording(path) {
    state.recording = path;
    $("record").textContent = path ? "Stop recording" : "Start recording";
  }
  async function record() {
    const el = $("record-result");
    try {
      const res = await call("/obm/live/record", { action: state.recording ? "stop" : "start" });
      setRecording(res.recording);
      showResult(el, res.message, true);
    } catch (e) { showResult(el, String(e), false); }
  }
  const playback = (command, value) => call("/obm/live/playback", value === undefined ? { command } : { command, value })
    .then(onStatus).catch((e) => console.log(e));

  async function main() {
    const cfg = await (await fetch("config.json")).json();
    state.config = cfg;
    $("scenario").textContent = `${cfg.scenario} (${cfg.problem}, ${cfg.mode})`;
    const sel = $("controller");
    for (const n of cfg.laws) { const o = document.createElement("option"); o.textContent = n; if (n === cfg.controller) o.selected = true; sel.appendChild(o); }
    if (cfg.mode === "replay") { $("live-controls").hidden = true; $("replay-controls").hidden = false; }
    $("swap").onclick = swap;
    $("record").onclick = record;
    $("play").onclick = () => playback("play");
    $("pause").onclick = () => playback("pause");
    $("rate").onchange = (e) => playback("rate", parseFloat(e.target.value));
    const s = $("scrub");
    s.oninput = () => { state.scrubbing = true; };
    s.onchange = () => { state.scrubbing = false; playback("seek", parseFloat(s.value)); };
    const url = `ws://${location.hostname}:${cfg.ws_port}`;
    $("ws-url").textContent = url;
    connect(url);
    requestAnimationFrame(frame);
  }
  main();
})();
