// idipsc teach: the page. Draws the world the server sends and sends the user's decisions back.
"use strict";

const COLORS = { GoAlone: "#2e7d32", Halt: "#c62828", Follow: "#1565c0", Pass: "#ef6c00" };
const TICK_MS = 100; // the browser's clock: one tick is one 0.1 s control step at speed 1
const $ = (id) => document.getElementById(id);
let view = null;
let polls = 0;
let busy = false; // one request at a time, so ticks never overtake a click

async function api(path, body) {
  const opts = body === undefined ? { method: "GET" } :
    { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) };
  const resp = await fetch(path, opts);
  const data = await resp.json();
  if (!resp.ok) { showError(data.error || `request failed (${resp.status})`); return null; }
  $("error").hidden = true;
  return data;
}

function showError(msg) { const e = $("error"); e.textContent = msg; e.hidden = false; }

async function send(name, body = {}) {
  busy = true;
  try {
    const data = await api(`/api/${name}`, body);
    if (data) { view = data; render(); }
    return data;
  } finally { busy = false; }
}

// ---- drawing ---------------------------------------------------------------------------------------
function drawHall() {
  const cv = $("hall"), g = cv.getContext("2d");
  const L = view.hall.length, W = view.hall.width;
  const m = 20, s = (cv.width - 2 * m) / L, top = (cv.height - W * s) / 2;
  const X = (x) => m + x * s, Y = (y) => top + (W / 2 - y) * s;
  g.clearRect(0, 0, cv.width, cv.height);
  g.fillStyle = "#fff"; g.fillRect(X(0), Y(W / 2), L * s, W * s);
  g.strokeStyle = "#e3e3e3"; g.lineWidth = 1;
  for (let x = 0; x <= L; x += 1) { g.beginPath(); g.moveTo(X(x), Y(W / 2)); g.lineTo(X(x), Y(-W / 2)); g.stroke(); }
  g.fillStyle = "#888"; g.font = "11px system-ui";
  for (let x = 0; x <= L; x += 5) g.fillText(`${x} m`, X(x) - 8, Y(-W / 2) + 14);
  g.strokeStyle = "#37474f"; g.lineWidth = 4;
  g.strokeRect(X(0), Y(W / 2), L * s, W * s);
  if (view.door) {
    const d = view.door;
    g.lineWidth = 6; g.strokeStyle = d.closed ? "#6d4c41" : "#c8b7a6";
    g.setLineDash(d.closed ? [] : [6, 6]);
    g.beginPath(); g.moveTo(X(d.x), Y(W / 2)); g.lineTo(X(d.x), Y(-W / 2)); g.stroke(); g.setLineDash([]);
    g.fillStyle = "#6d4c41"; g.font = "12px system-ui";
    g.fillText(d.closed ? "door closed" : "door open", X(d.x) - 30, Y(W / 2) - 6);
  }
  const [gx, gy] = view.goal; // the goal: a flag-like target
  g.strokeStyle = "#7b1fa2"; g.lineWidth = 2;
  g.beginPath(); g.arc(X(gx), Y(gy), 0.5 * s, 0, 2 * Math.PI); g.stroke();
  g.beginPath(); g.moveTo(X(gx) - 6, Y(gy)); g.lineTo(X(gx) + 6, Y(gy)); g.moveTo(X(gx), Y(gy) - 6); g.lineTo(X(gx), Y(gy) + 6); g.stroke();
  g.fillStyle = "#7b1fa2"; g.fillText("goal", X(gx) - 0.5 * s - 30, Y(gy) + 4);
  for (const [x, y, vx, vy] of view.humans) {
    g.fillStyle = "#90a4ae"; g.strokeStyle = "#455a64"; g.lineWidth = 1.5;
    g.beginPath(); g.arc(X(x), Y(y), 0.3 * s, 0, 2 * Math.PI); g.fill(); g.stroke();
    arrow(g, X(x), Y(y), X(x + vx), Y(y + vy), "#455a64");
  }
  const [rx, ry] = view.robot.pos, h = view.robot.heading, col = COLORS[view.action] || "#000";
  g.fillStyle = col; g.strokeStyle = "#111"; g.lineWidth = 2;
  g.beginPath(); g.arc(X(rx), Y(ry), 0.35 * s, 0, 2 * Math.PI); g.fill(); g.stroke();
  g.strokeStyle = "#fff"; g.lineWidth = 3; // heading tick
  g.beginPath(); g.moveTo(X(rx), Y(ry)); g.lineTo(X(rx + 0.35 * Math.cos(h)), Y(ry + 0.35 * Math.sin(h))); g.stroke();
  const [vx, vy] = view.robot.vel;
  arrow(g, X(rx), Y(ry), X(rx + vx), Y(ry + vy), "#111");
  // The action's name in a tag beside the robot, on the side away from the nearer wall.
  const text = view.action + (view.hold ? " (yours)" : "");
  g.font = "bold 13px system-ui";
  const tw = g.measureText(text).width, ty = ry > 0 ? Y(ry) + 0.35 * s + 6 : Y(ry) - 0.35 * s - 22;
  g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(X(rx) - tw / 2 - 4, ty, tw + 8, 17);
  g.fillStyle = col; g.fillText(text, X(rx) - tw / 2, ty + 13);
}

function arrow(g, x0, y0, x1, y1, color) {
  const dx = x1 - x0, dy = y1 - y0, n = Math.hypot(dx, dy);
  if (n < 3) return;
  g.strokeStyle = color; g.fillStyle = color; g.lineWidth = 2;
  g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
  const ux = dx / n, uy = dy / n;
  g.beginPath(); g.moveTo(x1, y1);
  g.lineTo(x1 - 8 * ux + 4 * uy, y1 - 8 * uy - 4 * ux); g.lineTo(x1 - 8 * ux - 4 * uy, y1 - 8 * uy + 4 * ux);
  g.closePath(); g.fill();
}

function drawTimeline() {
  const cv = $("timeline"), g = cv.getContext("2d");
  const m = 20, w = cv.width - 2 * m, total = Math.round(view.time_limit * 10), px = w / total;
  g.clearRect(0, 0, cv.width, cv.height);
  g.fillStyle = "#eceff1"; g.fillRect(m, 8, w, 20);
  const [lo, hi] = view.window;
  g.fillStyle = "rgba(38,50,56,0.12)"; g.fillRect(m + lo * px, 4, (hi - lo) * px, 28); // the rewind window
  for (const [action, a, b, source] of view.timeline) {
    g.fillStyle = COLORS[action]; g.fillRect(m + a * px, 8, Math.max(1, (b - a) * px), 20);
    if (source === "teach:label") { // a label: a marker above the bar
      g.fillStyle = "#111"; g.beginPath();
      g.moveTo(m + a * px, 8); g.lineTo(m + a * px - 5, 0); g.lineTo(m + a * px + 5, 0); g.fill();
    } else if (source === "teach:hold") {
      g.fillStyle = "rgba(255,255,255,0.35)"; g.fillRect(m + a * px, 22, Math.max(1, (b - a) * px), 6);
    }
  }
  g.strokeStyle = "#111"; g.lineWidth = 2;
  g.beginPath(); g.moveTo(m + hi * px, 4); g.lineTo(m + hi * px, 32); g.stroke();
  g.fillStyle = "#555"; g.font = "11px system-ui";
  let x = m;
  for (const a of view.actions) { g.fillStyle = COLORS[a]; g.fillRect(x, 34, 10, 8); g.fillStyle = "#555"; g.fillText(a, x + 13, 42); x += 80; }
  g.fillText("light band: your held action · ▼ your label · shaded: rewind window (10 s)", x + 10, 42);
}

// ---- the panels ------------------------------------------------------------------------------------
function render() {
  if (!view) return;
  drawHall(); drawTimeline();
  $("policy").textContent = `policy: ${view.policy.origin}`;
  $("scenario").textContent = `${view.scenario} · seed ${view.seed} · trial ${view.trial}`;
  $("clock").textContent = `t = ${view.t.toFixed(1)} s`;
  $("play").textContent = view.playing ? "❚❚ Pause" : "▶ Play";
  $("play").disabled = !!view.finished && !view.playing;
  $("step").disabled = view.playing || !!view.finished;
  const sel = $("speed");
  if (!sel.options.length) for (const s of view.speeds) sel.add(new Option(`${s}×`, String(s)));
  sel.value = String(view.speed);
  const rw = $("rewind"), [lo, hi] = view.window;
  rw.min = lo; rw.max = hi; if (document.activeElement !== rw || view.playing) rw.value = hi;
  $("rewind-at").textContent = `step ${rw.value} · t = ${(rw.value / 10).toFixed(1)} s`;
  for (const b of document.querySelectorAll("button.act")) b.disabled = view.playing || !!view.finished;
  $("release").disabled = !view.hold;
  $("drive").textContent = view.hold ? `The robot holds your ${view.hold}; every step you let run says "stay ${view.hold}".`
    : "The policy drives; every step you let run says the policy chose right.";
  let st = view.notice;
  if (!st && view.finished === "goal") st = "Reached the goal. Restart, take the next trial, or Repair.";
  if (!st && view.finished === "time") st = "Out of time (60 s).";
  if (!st && view.door) st = `door ${view.door.closed ? "closed" : "open"}, ${view.door.dist.toFixed(1)} m ahead`;
  $("status").textContent = `${st || ""}${view.collisions ? ` · collisions: ${view.collisions}` : ""}`;
  $("demos").textContent = `${view.demos} demonstrations`;
  renderRepair(view.repair);
  const ol = $("labels"); ol.replaceChildren();
  for (const l of view.labels) {
    const li = document.createElement("li"), ok = l.now === l.next;
    li.innerHTML = `episode ${l.episode}, t = ${l.t.toFixed(1)} s: ${l.prev} → <b>${l.next}</b> · the policy now does ` +
      `<span class="${ok ? "ok" : "bad"}">${l.now} ${ok ? "✓" : "✗"}</span>`;
    ol.append(li);
  }
  $("undo").disabled = view.policy.versions < 2 || view.repair.state === "running";
}

function renderRepair(r) {
  const running = r.state === "running";
  $("repair").disabled = running;
  $("progress").hidden = !running;
  if (running) $("bar").style.width = `${Math.min(100, 100 * r.elapsed / r.timeout)}%`;
  $("repair-msg").textContent = running ? `repairing on ${r.examples} demonstrations… ${r.elapsed.toFixed(0)} s (at most ${r.timeout} s)`
    : r.message || "";
  const tb = $("scores").querySelector("tbody");
  $("scores").hidden = !r.before;
  tb.replaceChildren();
  if (r.before) {
    const names = { satisfaction: "satisfaction", baseline_stay: "always stay", transition_recall: "switch recall",
      transition_precision: "switch precision", closed_loop: "closed loop" };
    for (const [k, name] of Object.entries(names)) {
      const tr = document.createElement("tr"), b = r.before[k], a = r.after[k];
      tr.innerHTML = `<td>${name}</td><td class="num">${(100 * b).toFixed(1)}%</td>` +
        `<td class="num ${a > b ? "up" : ""}">${(100 * a).toFixed(1)}%</td>`;
      tb.append(tr);
    }
  }
  const diff = $("diff");
  diff.hidden = !r.diff;
  if (r.diff && diff.dataset.text !== r.diff) {
    diff.dataset.text = r.diff; diff.replaceChildren();
    for (const line of r.diff.split("\n")) {
      const span = document.createElement("span");
      span.className = line.startsWith("@@") ? "hunk" : line.startsWith("+") ? "add" : line.startsWith("-") ? "del" : "";
      span.textContent = line + "\n"; diff.append(span);
    }
  }
}

// ---- input -----------------------------------------------------------------------------------------
function setup() {
  const acts = $("actions");
  view.actions.forEach((a, i) => {
    const b = document.createElement("button");
    b.className = "act"; b.id = `act-${a}`; b.style.background = COLORS[a]; b.title = `key ${i + 1}`;
    b.innerHTML = `<kbd>${i + 1}</kbd>${a}`;
    b.onclick = () => send("label", { action: a });
    acts.append(b);
  });
  $("play").onclick = () => send("play", { playing: !view.playing });
  $("step").onclick = () => send("step", { n: 1 });
  $("speed").onchange = (e) => send("speed", { speed: Number(e.target.value) });
  $("restart").onclick = () => send("restart", {});
  $("next").onclick = () => send("restart", { trial: view.trial + 1 });
  $("rewind").oninput = (e) => { $("rewind-at").textContent = `step ${e.target.value} · t = ${(e.target.value / 10).toFixed(1)} s`; };
  $("rewind").onchange = (e) => send("rewind", { step: Number(e.target.value) });
  $("release").onclick = () => send("release", {});
  $("repair").onclick = () => send("repair", {});
  $("undo").onclick = () => send("undo", {});
  $("save").onclick = async () => {
    const d = await send("save", {});
    if (d) $("repair-msg").textContent = `saved the policy to ${d.saved.policy} and ${d.saved.examples} demonstrations to ${d.saved.demos}`;
  };
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT" || e.ctrlKey || e.metaKey || e.altKey) return;
    const i = Number(e.key);
    if (i >= 1 && i <= view.actions.length) { if (!view.playing) send("label", { action: view.actions[i - 1] }); }
    else if (e.key === " ") { e.preventDefault(); send("play", { playing: !view.playing }); }
    else if (e.key === "s" || e.key === "ArrowRight") { if (!view.playing) send("step", { n: 1 }); }
    else if (e.key === "ArrowLeft") { const [lo, hi] = view.window; if (!view.playing && hi > lo) send("rewind", { step: hi - 1 }); }
    else if (e.key === "p") send("release", {});
    else if (e.key === "r") send("restart", {});
    else if (e.key === "n") send("restart", { trial: view.trial + 1 });
  });
}

async function loop() {
  if (!busy && view) {
    if (view.playing) await send("tick", {});
    else if (view.repair.state === "running" && polls++ % 5 === 0) { // twice a second while repairing
      busy = true;
      try { const d = await api("/api/state"); if (d) { view = d; render(); } } finally { busy = false; }
    }
  }
  setTimeout(loop, TICK_MS);
}

(async () => {
  view = await api("/api/state");
  if (!view) return;
  setup(); render(); loop();
})();
