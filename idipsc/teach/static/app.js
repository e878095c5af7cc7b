// idipsc teach: the page. Draws the world the server sends and sends the user's decisions back.
"use strict";

const COLORS = { GoAlone: "#2e7d32", Halt: "#c62828", Follow: "#1565c0", Pass: "#ef6c00" };
const MEANING = { GoAlone: "drive straight to the goal", Halt: "stop and stay", Follow: "walk behind the person ahead",
  Pass: "overtake the person ahead" };
const TICK_MS = 100; // the browser's clock: one tick is one 0.1 s control step at speed 1
const POLL_MS = { mine: 1000, busy: 500, watching: 250 }; // state polls: heartbeat, repair running, read-only tab
const BACKOFF_MS = [500, 1000, 2000, 4000, 8000, 10000]; // reconnecting to a server that does not answer
const $ = (id) => document.getElementById(id);
// One id per page load: which tab sends a request (the server lets one tab change the session at a time).
const TAB = Array.from(crypto.getRandomValues(new Uint8Array(9)), (b) => b.toString(16).padStart(2, "0")).join("");
let view = null;
let busy = false; // one request at a time, so ticks never overtake a click
let lastPoll = 0;
let wasMine = null; // whether this tab controlled the session at the last view
let offline = null; // { attempt, timer, refused } while the server does not answer
let preview = null; // { step, frame } while the user points at a past moment
const frames = new Map(); // step -> frame, for the current episode and rewind window
let framesKey = "";
let ready = false; // the controls are wired up (after the first view)
let pageNotice = ""; // what the page itself has to say (reconnected, restarted)

// ---- talking to the server ---------------------------------------------------------------------------
class Unreachable extends Error {}

async function request(path, body) {
  const opts = body === undefined ? { method: "GET" } :
    { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ ...body, tab: TAB }) };
  let resp;
  try { resp = await fetch(path, opts); } catch (e) { throw new Unreachable(String(e)); }
  if (resp.status === 403) { // the guard: a plain-text reason (a restarted server has a new token)
    const reason = await resp.text();
    throw new Unreachable(reason, { cause: "refused" });
  }
  let data = null;
  try { data = await resp.json(); } catch (e) { data = { error: `the server answered ${resp.status} without JSON` }; }
  return { ok: resp.ok, status: resp.status, data };
}

async function api(path, body) {
  if (offline) return null;
  try {
    const r = await request(path, body);
    if (!r.ok) { showError(r.data.error || `request failed (${r.status})`); return null; }
    $("error").hidden = true;
    return r.data;
  } catch (e) {
    if (e instanceof Unreachable) { goOffline(e); return null; }
    throw e;
  }
}

function showError(msg) { const e = $("error"); e.textContent = msg; e.hidden = false; }

async function send(name, body = {}) {
  busy = true;
  if (name !== "tick") pageNotice = ""; // the user moved on
  try {
    const data = await api(`/api/${name}`, body);
    if (data) show(data);
    return data;
  } finally { busy = false; }
}

async function poll() {
  busy = true;
  lastPoll = Date.now();
  try {
    const data = await api(`/api/state?tab=${TAB}`);
    if (data) {
      show(data);
      if (!data.control.yours && data.control.free) await claim(false); // the controlling tab went away
    }
  } finally { busy = false; }
}

async function claim(force) {
  const data = await api("/api/claim", { force });
  if (data) show(data);
}

function show(data) {
  const restarted = view && data.server !== view.server;
  view = data;
  if (restarted) { // a new server: the world started over, with the last repaired policy from the journal
    frames.clear(); preview = null;
    pageNotice = `The server was restarted and goes on with the policy of ${data.policy.origin}. ` +
      "Your demonstrations were kept; the trial starts over.";
  }
  if (!ready) { ready = true; setup(); loop(); }
  render();
}

// ---- when the server does not answer: a banner, and reconnecting with backoff -------------------------
function goOffline(err) {
  const refused = err.cause === "refused";
  if (!offline) offline = { attempt: 0, timer: null, refused };
  offline.refused = refused;
  const wait = BACKOFF_MS[Math.min(offline.attempt, BACKOFF_MS.length - 1)];
  offline.attempt += 1;
  if (refused) {
    $("offline-title").textContent = "The teaching server refuses this page.";
    $("offline-text").textContent = `${err.message.replace(/^403 Forbidden: /, "")} ` +
      "Your demonstrations and repairs are kept in the journal.";
  } else {
    $("offline-title").textContent = "The teaching server does not answer (stopped, or restarting?).";
    $("offline-text").textContent = `Trying again in ${(wait / 1000).toFixed(1)} s. Everything you showed up to now ` +
      "is kept in the journal; restart `idipsc teach` with the same options to go on.";
  }
  $("offline").hidden = false;
  document.body.classList.add("is-offline");
  clearTimeout(offline.timer);
  offline.timer = setTimeout(reconnect, wait);
}

async function reconnect() {
  if (!offline) return;
  clearTimeout(offline.timer);
  try {
    const r = await request(`/api/state?tab=${TAB}`);
    if (!r.ok) throw new Unreachable(r.data.error || `status ${r.status}`);
    offline = null;
    pageNotice = "Reconnected to the teaching server.";
    $("offline").hidden = true;
    document.body.classList.remove("is-offline");
    show(r.data);
    if (!r.data.control.yours) await claim(false);
  } catch (e) {
    if (!(e instanceof Unreachable)) throw e;
    goOffline(e);
  }
}

// ---- drawing ---------------------------------------------------------------------------------------
function drawHall(f) {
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
  if (f.door) {
    const d = f.door;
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
  for (const [x, y, vx, vy] of f.humans) {
    g.fillStyle = "#90a4ae"; g.strokeStyle = "#455a64"; g.lineWidth = 1.5;
    g.beginPath(); g.arc(X(x), Y(y), 0.3 * s, 0, 2 * Math.PI); g.fill(); g.stroke();
    arrow(g, X(x), Y(y), X(x + vx), Y(y + vy), "#455a64");
  }
  const [rx, ry] = f.robot.pos, h = f.robot.heading, col = COLORS[f.action] || "#000";
  g.fillStyle = col; g.strokeStyle = "#111"; g.lineWidth = 2;
  g.beginPath(); g.arc(X(rx), Y(ry), 0.35 * s, 0, 2 * Math.PI); g.fill(); g.stroke();
  g.strokeStyle = "#fff"; g.lineWidth = 3; // heading tick
  g.beginPath(); g.moveTo(X(rx), Y(ry)); g.lineTo(X(rx + 0.35 * Math.cos(h)), Y(ry + 0.35 * Math.sin(h))); g.stroke();
  const [vx, vy] = f.robot.vel;
  arrow(g, X(rx), Y(ry), X(rx + vx), Y(ry + vy), "#111");
  // The action's name in a tag beside the robot, on the side away from the nearer wall.
  const text = f.action + (f.hold ? " (yours)" : "");
  g.font = "bold 13px system-ui";
  const tw = g.measureText(text).width, ty = ry > 0 ? Y(ry) + 0.35 * s + 6 : Y(ry) - 0.35 * s - 22;
  g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(X(rx) - tw / 2 - 4, ty, tw + 8, 17);
  g.fillStyle = col; g.fillText(text, X(rx) - tw / 2, ty + 13);
  if (f !== view) { // a preview: say so on the picture itself
    const ago = ((view.step - f.step) / 10).toFixed(1);
    g.fillStyle = "rgba(38,50,56,0.85)"; g.fillRect(cv.width - 330, 8, 310, 26);
    g.fillStyle = "#fff"; g.font = "bold 14px system-ui";
    g.fillText(`PREVIEW · ${ago} s ago · click to go back here`, cv.width - 320, 26);
  }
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

const TL_MARGIN = 20;
function timelineScale() {
  const cv = $("timeline"), w = cv.width - 2 * TL_MARGIN;
  return { cv, w, px: w / Math.round(view.time_limit * 10) };
}

function drawTimeline() {
  const { cv, w, px } = timelineScale(), m = TL_MARGIN, g = cv.getContext("2d");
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
  if (preview) { // where the preview is
    g.strokeStyle = "#ff6f00"; g.lineWidth = 3;
    g.beginPath(); g.moveTo(m + preview.step * px, 2); g.lineTo(m + preview.step * px, 34); g.stroke();
  }
  g.font = "11px system-ui";
  let x = m;
  for (const a of view.actions) { g.fillStyle = COLORS[a]; g.fillRect(x, 34, 10, 8); g.fillStyle = "#555"; g.fillText(a, x + 13, 42); x += 80; }
  g.fillText("light band: your held action · ▼ a moment you corrected · shaded: the last 10 s, where you can go back", x + 10, 42);
}

// ---- the panels ------------------------------------------------------------------------------------
function render() {
  if (!view) return;
  const mine = view.control.yours;
  renderControl(mine);
  drawHall(preview && preview.frame ? preview.frame : view); drawTimeline();
  $("policy").textContent = `policy: ${view.policy.origin}`;
  $("scenario").textContent = `${view.scenario} · seed ${view.seed} · trial ${view.trial}`;
  $("clock").textContent = `t = ${view.t.toFixed(1)} s`;
  $("play").textContent = view.playing ? "❚❚ Pause" : "▶ Play";
  const idle = mine && !view.playing;
  $("play").disabled = !mine || (!!view.finished && !view.playing);
  $("step").disabled = !idle || !!view.finished;
  const sel = $("speed");
  if (!sel.options.length) for (const s of view.speeds) sel.add(new Option(`${s}×`, String(s)));
  sel.value = String(view.speed);
  sel.disabled = !mine;
  const rw = $("rewind"), [lo, hi] = view.window;
  rw.min = lo; rw.max = hi;
  if (!preview || view.playing) rw.value = hi;
  rw.disabled = !idle || hi === lo;
  $("back").disabled = !idle || hi === lo;
  rewindLabel(preview ? preview.step : hi);
  for (const b of document.querySelectorAll("button.act")) b.disabled = !idle || !!view.finished;
  for (const id of ["restart", "next"]) $(id).disabled = !mine;
  $("release").disabled = !mine || !view.hold;
  $("drive").textContent = view.hold ? `The robot holds your ${view.hold}; every step you let run says "stay ${view.hold}".`
    : "The policy drives; every step you let run says the policy chose right.";
  let st = view.notice;
  if (!st && view.finished === "goal") st = "Reached the goal. Restart, take the next trial, or repair the policy.";
  if (!st && view.finished === "time") st = `Out of time (${view.time_limit} s).`;
  if (!st && view.door) st = `door ${view.door.closed ? "closed" : "open"}, ${view.door.dist.toFixed(1)} m ahead`;
  $("status").textContent = `${st || ""}${view.collisions ? ` · collisions: ${view.collisions}` : ""}`;
  $("notice").textContent = pageNotice; $("notice").hidden = !pageNotice;
  $("demos").textContent = `${view.demos} demonstrations so far`;
  renderRepair(view.repair, mine);
  renderGeneral(view.repair);
  renderPolicy(view.policy);
  renderLabels();
  $("undo").disabled = !mine || view.policy.versions < 2 || view.repair.state === "running";
  $("save").disabled = !mine;
}

function rewindLabel(step) {
  const ago = (view.step - step) / 10;
  $("rewind-at").textContent = ago > 0 ? `${ago.toFixed(1)} s ago (t = ${(step / 10).toFixed(1)} s)` : `now (t = ${view.t.toFixed(1)} s)`;
}

function renderControl(mine) {
  if (wasMine !== null && wasMine && !mine) {
    $("watching-text").textContent = "Another tab took over this session: this tab only watches now.";
  } else if (!mine && wasMine === null) {
    $("watching-text").textContent = "This session is open in another tab: this tab only watches.";
  }
  $("watching").hidden = mine;
  document.body.classList.toggle("is-watching", !mine);
  wasMine = mine;
}

function renderRepair(r, mine) {
  const running = r.state === "running";
  $("repair").disabled = running || !mine;
  $("progress").hidden = !running;
  if (running) $("bar").style.width = `${Math.min(100, 100 * r.elapsed / r.timeout)}%`;
  renderStages(r);
  $("repair-msg").textContent = running ? `Repairing on ${r.examples} demonstrations: ${r.elapsed.toFixed(0)} s ` +
    `(at most ${r.timeout} s). The page stays usable meanwhile.` : r.message || $("repair-msg").textContent;
  const tb = $("scores").querySelector("tbody");
  $("scores").hidden = !r.before;
  tb.replaceChildren();
  if (r.before) {
    const names = { satisfaction: ["agreement (satisfaction)", "share of your demonstrations the policy agrees with"],
      baseline_stay: ["\"always stay\" would get", "what never switching action would score: the bar to beat"],
      transition_recall: ["switches it makes where you did", "switch recall"],
      transition_precision: ["its switches that you made too", "switch precision"],
      closed_loop: ["closed loop", "agreement when the policy's own earlier choices are replayed"] };
    for (const [k, [name, tip]] of Object.entries(names)) {
      const tr = document.createElement("tr"), b = r.before[k], a = r.after[k];
      tr.title = tip;
      tr.innerHTML = `<td>${name}</td><td class="num">${(100 * b).toFixed(1)}%</td>` +
        `<td class="num ${a > b ? "up" : ""}">${(100 * a).toFixed(1)}%</td>`;
      tb.append(tr);
    }
  }
  const diff = $("diff");
  diff.hidden = !r.diff; $("diff-title").hidden = !r.diff;
  if (r.diff && diff.dataset.text !== r.diff) {
    diff.dataset.text = r.diff; diff.replaceChildren();
    for (const line of r.diff.split("\n")) {
      const span = document.createElement("span");
      span.className = line.startsWith("@@") ? "hunk" : line.startsWith("+") ? "add" : line.startsWith("-") ? "del" : "";
      span.textContent = line + "\n"; diff.append(span);
    }
  }
}

// The repair engine reports no progress of its own: the stages are the teaching server's, and the second
// one covers localization, SRTR and predicate repair together.
function renderStages(r) {
  const ol = $("stages");
  ol.hidden = r.state !== "running";
  if (ol.hidden) return;
  const at = r.stages.findIndex(([k]) => k === r.stage);
  ol.replaceChildren();
  r.stages.forEach(([, text], i) => {
    const li = document.createElement("li");
    li.className = i < at ? "done" : i === at ? "active" : "todo";
    li.textContent = (i < at ? "✓ " : i === at ? "… " : "") + text;
    ol.append(li);
  });
  if (r.check_trials) {
    const li = document.createElement("li");
    li.className = "todo";
    li.textContent = `then: ${r.check_trials} new trials, before and after (see below)`;
    ol.append(li);
  }
  const note = document.createElement("li");
  note.className = "note";
  note.textContent = "The repair engine reports no finer progress: its localization, SRTR and predicate " +
    "repair all run in the second stage.";
  ol.append(note);
}

function checkCell(c) {
  if (!c) return "—";
  if (c.state === "failed") return `could not run: ${c.message}`;
  if (c.state !== "done") return `running… ${c.done} of ${c.total} trials`;
  const door = view.kind === "door" ? `; touched the closed door in ${c.door_collisions}` : "";
  return `<b>${c.successes} of ${c.total}</b> succeeded (reached the goal in ${c.reached}${door})`;
}

function renderGeneral(r) {
  const box = $("general");
  box.hidden = !(r.check_before || r.check_after);
  if (box.hidden) return;
  const n = r.check_trials, first = r.check_first, k = r.check_stride;
  const which = n <= 3 ? Array.from({ length: n }, (_, i) => first + k * i).join(", ")
    : `${first}, ${first + k}, …, ${first + k * (n - 1)}`;
  $("general-caption").textContent = `${n} ${view.kind} trials this page never shows you (trials ${which} ` +
    `of seed ${view.seed}), run in the background after the repair. ` +
    "Succeeded: reached the goal without touching anyone or anything.";
  const tb = $("general-table").querySelector("tbody");
  tb.innerHTML = `<tr><td>success</td><td>${checkCell(r.check_before)}</td><td>${checkCell(r.check_after)}</td></tr>`;
}

function renderPolicy(p) {
  const pre = $("policy-text");
  $("policy-origin").textContent = p.origin;
  if (pre.dataset.id !== p.id) { pre.dataset.id = p.id; pre.textContent = p.text; }
}

function renderLabels() {
  const ol = $("labels"), key = JSON.stringify(view.labels);
  if (ol.dataset.key === key) return;
  ol.dataset.key = key; ol.replaceChildren();
  for (const l of view.labels) {
    const li = document.createElement("li"), ok = l.now === l.next;
    li.innerHTML = `episode ${l.episode}, t = ${l.t.toFixed(1)} s: ${l.prev} → <b>${l.next}</b> · the policy now does ` +
      `<span class="${ok ? "ok" : "bad"}">${l.now} ${ok ? "✓" : "✗"}</span>`;
    ol.append(li);
  }
}

// ---- previewing a past moment ------------------------------------------------------------------------
async function previewAt(step) {
  if (!view || view.playing || !view.control.yours) return;
  const [lo, hi] = view.window;
  step = Math.max(lo, Math.min(hi, Math.round(step)));
  const key = `${view.server}:${view.episode}:${hi}`;
  if (key !== framesKey) { frames.clear(); framesKey = key; }
  preview = { step, frame: frames.get(step) || (preview && preview.frame) };
  rewindLabel(step);
  if (!frames.has(step)) {
    const f = await api(`/api/frame?step=${step}`);
    if (!f) return;
    frames.set(step, f);
    if (!preview || preview.step !== step) return; // the pointer moved on meanwhile
    preview.frame = f;
  }
  preview.frame = frames.get(step);
  render();
}

function endPreview() { if (preview) { preview = null; render(); } }

async function goBackTo(step) {
  preview = null;
  if (step >= view.window[1]) { render(); return; }
  await send("rewind", { step });
}

function sliderStep(e) { // the step under the pointer on the slider
  const rw = $("rewind"), r = rw.getBoundingClientRect(), thumb = 8;
  const frac = Math.max(0, Math.min(1, (e.clientX - r.left - thumb) / (r.width - 2 * thumb)));
  return Number(rw.min) + frac * (Number(rw.max) - Number(rw.min));
}

function timelineStep(e) { // the step under the pointer on the timeline (null outside the rewind window)
  const { cv, px } = timelineScale(), r = cv.getBoundingClientRect();
  const x = (e.clientX - r.left) * (cv.width / r.width);
  const step = Math.round((x - TL_MARGIN) / px), [lo, hi] = view.window;
  return step >= lo && step <= hi ? step : null;
}

// ---- input -----------------------------------------------------------------------------------------
function setup() {
  const acts = $("actions");
  view.actions.forEach((a, i) => {
    const b = document.createElement("button");
    b.className = "act"; b.id = `act-${a}`; b.style.background = COLORS[a];
    b.title = `from this moment on the robot should ${MEANING[a] || a} (key ${i + 1})`;
    b.innerHTML = `<kbd>${i + 1}</kbd>${a}<small>${MEANING[a] || ""}</small>`;
    b.onclick = () => send("label", { action: a });
    acts.append(b);
  });
  $("play").onclick = () => { preview = null; send("play", { playing: !view.playing }); };
  $("step").onclick = () => send("step", { n: 1 });
  $("back").onclick = () => stepBack();
  $("speed").onchange = (e) => send("speed", { speed: Number(e.target.value) });
  $("restart").onclick = () => send("restart", {});
  $("next").onclick = () => send("restart", { trial: view.trial + 1 });
  const rw = $("rewind");
  rw.addEventListener("pointermove", (e) => { if (!rw.disabled) previewAt(e.buttons ? Number(rw.value) : sliderStep(e)); });
  rw.addEventListener("pointerleave", (e) => { if (!e.buttons) endPreview(); });
  rw.oninput = (e) => previewAt(Number(e.target.value));
  rw.onchange = (e) => goBackTo(Number(e.target.value));
  const tl = $("timeline");
  tl.addEventListener("pointermove", (e) => { const s = timelineStep(e); if (s === null) endPreview(); else previewAt(s); });
  tl.addEventListener("pointerleave", endPreview);
  tl.addEventListener("click", (e) => { const s = timelineStep(e); if (s !== null && !view.playing) goBackTo(s); });
  $("release").onclick = () => send("release", {});
  $("repair").onclick = () => send("repair", {});
  $("undo").onclick = () => send("undo", {});
  $("takeover").onclick = () => claim(true);
  $("retry").onclick = () => { if (offline) { offline.attempt = 0; reconnect(); } };
  $("save").onclick = async () => {
    const d = await send("save", {});
    if (d) $("repair-msg").textContent = `Saved the policy to ${d.saved.policy} and ${d.saved.examples} demonstrations to ${d.saved.demos}.`;
  };
  document.addEventListener("keydown", onKey);
  // Tell the server this tab is gone, so another one may take the session at once.
  window.addEventListener("pagehide", () => {
    if (view && view.control.yours) {
      fetch("/api/leave", { method: "POST", keepalive: true, headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ tab: TAB }) }).catch(() => {});
    }
  });
}

function stepBack() {
  const [lo, hi] = view.window;
  if (!view.playing && hi > lo) goBackTo(hi - 1);
}

function onKey(e) {
  if (e.target.tagName === "SELECT" || e.ctrlKey || e.metaKey || e.altKey || !view || !view.control.yours) return;
  if (e.target.id === "rewind" && (e.key === "ArrowLeft" || e.key === "ArrowRight")) e.preventDefault(); // ours, not the slider's
  const i = Number(e.key);
  if (i >= 1 && i <= view.actions.length) { if (!view.playing) send("label", { action: view.actions[i - 1] }); }
  else if (e.key === " ") { e.preventDefault(); send("play", { playing: !view.playing }); }
  else if (e.key === "s" || e.key === "ArrowRight") { if (!view.playing) send("step", { n: 1 }); }
  else if (e.key === "ArrowLeft") stepBack();
  else if (e.key === "p") send("release", {});
  else if (e.key === "r") send("restart", {});
  else if (e.key === "n") send("restart", { trial: view.trial + 1 });
  else if (e.key === "Escape") endPreview();
}

async function loop() {
  if (!offline && !busy && view) {
    const mine = view.control.yours, running = view.repair.state === "running" ||
      [view.repair.check_before, view.repair.check_after].some((c) => c && c.state !== "done" && c.state !== "failed");
    if (mine && view.playing) await send("tick", {});
    else if (Date.now() - lastPoll > (!mine ? POLL_MS.watching : running ? POLL_MS.busy : POLL_MS.mine)) await poll();
  }
  setTimeout(loop, TICK_MS);
}

// The address held the token; the cookie now does. Out of the address bar, it is not shared by accident.
if (location.search.includes("token=")) history.replaceState(null, "", "/");
claim(false);
