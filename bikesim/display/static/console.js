// bikesim's operator console: the session's plan and progress, the current trial from above,
// the loop's timing and the links' health, and the operator's controls.
//
// It connects to ws://<this host>/operator (docs/scene-protocol.md, "Console"). The server
// tells it whether it drives the session or watches; it then gets the session's `session` and
// `status` messages and the scene stream's `world`, `frame` and `end`. A console that drives
// sends `operator` commands; a watching one has its controls disabled (and the server would
// refuse them anyway).
//
// The trial is drawn north up, centred on the middle of the rider's crossing, VIEW_SPAN_M
// metres of the world across the canvas's width (docs/scene-protocol.md).

const VERSION = 1;
const VIEW_SPAN_M = 80;
const RECONNECT_MS = 1000;
const COLOURS = {
  ground: "#3b4a36",
  lane: "#58585c",
  marking: "#ecece8",
  kerb: "#c4c2bc",
  crossing: "rgba(240, 200, 80, 0.9)",
  conflict: "#f0c850",
  rider: "rgb(255, 140, 0)",
  text: "#ffffff",
};
const UNKNOWN_VEHICLE_COLOUR = [128, 128, 128];
const KEYS = { g: "go", p: "pause_after_trial", r: "resume", a: "abort_trial", e: "end_session" };

const canvas = document.getElementById("top-down");
const context = canvas.getContext("2d");
const noteText = document.getElementById("note-text");
const buttons = [...document.querySelectorAll("button[data-command]")];

const state = {
  connected: false,
  role: null,
  session: null,
  status: null,
  world: null,
  frame: null,
  frames: 0,
  outcome: null,
  sent: [],
  refused: [],
};
let socket = null;
let drawPending = false;

function socketUrl() {
  const token = new URLSearchParams(location.search).get("token");
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${location.host}/operator` + (token ? `?token=${encodeURIComponent(token)}` : "");
}

function connect() {
  socket = new WebSocket(socketUrl());
  socket.addEventListener("open", () => { state.connected = true; showControls(); });
  socket.addEventListener("message", (event) => received(JSON.parse(event.data)));
  socket.addEventListener("close", () => {
    state.connected = false;
    state.role = null;
    showControls();
    setTimeout(connect, RECONNECT_MS);
  });
}

function received(message) {
  switch (message.type) {
    case "console": state.role = message.role; showControls(); break;
    case "session": state.session = message; showPlan(); break;
    case "status": state.status = message; showStatus(); requestDraw(); break;
    case "world": state.world = message; state.frame = null; state.outcome = null; requestDraw(); break;
    case "frame": state.frame = message; state.frames += 1; requestDraw(); break;
    case "end": state.outcome = message.outcome; requestDraw(); break;
    case "operator_sent": state.sent.push(message); showSent(message); break;
    case "error": state.refused.push(message); say(message.message); break;
    default: break; // a message this console does not show
  }
}

// -- controls ---------------------------------------------------------------------------------

function send(command, text) {
  const message = { type: "operator", version: VERSION, command };
  if (text !== undefined) message.text = text;
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

function command(name) {
  if (state.role !== "driver") return;
  if (name === "note") {
    const text = noteText.value.trim();
    if (!text) { say("write the note first"); return; }
    send("note", text);
    noteText.value = "";
    return;
  }
  send(name);
}

function showControls() {
  const driving = state.connected && state.role === "driver";
  for (const button of buttons) button.disabled = !driving;
  noteText.disabled = !driving;
  const role = document.getElementById("role");
  role.className = state.role || "";
  role.textContent = !state.connected ? "not connected"
    : state.role === "driver" ? "drives this session"
      : state.role === "watcher" ? "watches (another console drives)" : "connecting";
}

function say(text) { document.getElementById("message").textContent = text; }

function showSent(message) {
  const line = document.createElement("div");
  line.textContent = `${message.time} ${message.command}` + (message.text ? `: ${message.text}` : "");
  const log = document.getElementById("sent");
  log.prepend(line);
  say("");
}

for (const button of buttons) button.addEventListener("click", () => command(button.dataset.command));
noteText.addEventListener("keydown", (event) => {
  if (event.key === "Enter") { event.preventDefault(); command("note"); }
  if (event.key === "Escape") noteText.blur();
});
document.addEventListener("keydown", (event) => {
  if (event.target === noteText || event.ctrlKey || event.metaKey || event.altKey) return;
  const key = event.key.toLowerCase();
  if (key === "n") { event.preventDefault(); noteText.focus(); return; }
  if (KEYS[key]) { event.preventDefault(); command(KEYS[key]); }
});

// -- the plan and the status ------------------------------------------------------------------

function cell(row, text) {
  const td = document.createElement("td");
  td.textContent = text;
  row.append(td);
}

function laneText(lanes) {
  return Object.entries(lanes || {}).map(([lane, design]) =>
    `${lane}: lag ${fixed(design.lag)} s, gaps ${(design.gaps || []).map((gap) => fixed(gap)).join(" ")} s`
      + (design.speed != null ? `, ${fixed(design.speed)} m/s` : "")).join("; ");
}

function fixed(value, digits = 1) {
  return typeof value === "number" ? value.toFixed(digits) : "–";
}

function showPlan() {
  const session = state.session;
  document.getElementById("who").textContent =
    `${session.participant} · ${session.experiment}` + (session.session > 1 ? ` · session ${session.session}` : "");
  const table = document.createElement("table");
  const head = table.insertRow();
  for (const name of ["trial", "block", "#", "kind", "factors", "rep.", "conditions", "state"]) {
    const th = document.createElement("th");
    th.textContent = name;
    head.append(th);
  }
  for (const trial of session.trials) {
    const row = table.insertRow();
    row.className = trial.state;
    row.dataset.trial = trial.trial;
    cell(row, trial.trial);
    cell(row, trial.block);
    cell(row, trial.block_trial || "");
    cell(row, trial.block_kind);
    cell(row, Object.entries(trial.factors || {}).map(([k, v]) => `${k}=${v}`).join(", "));
    cell(row, trial.repetition);
    cell(row, laneText(trial.lanes));
    cell(row, trial.state === "done" && trial.outcome ? trial.outcome : trial.state.replace("_", " "));
  }
  const done = session.trials.filter((t) => t.state === "done").length;
  const plan = document.getElementById("plan");
  plan.replaceChildren(table);
  plan.prepend(`${done} of ${session.trials.length} trials done. `);
}

function definitions(list, pairs) {
  list.replaceChildren();
  for (const [name, value] of pairs) {
    const dt = document.createElement("dt");
    dt.textContent = name;
    const dd = document.createElement("dd");
    dd.textContent = value;
    list.append(dt, dd);
  }
}

function showStatus() {
  const status = state.status;
  definitions(document.getElementById("trial-status"), [
    ["trial", status.trial], ["phase", status.phase], ["time", `${fixed(status.t)} s`],
    ["speed", `${fixed(status.speed)} m/s`]]);
  const gaps = document.getElementById("gaps");
  gaps.textContent = status.gaps.length === 0 ? "none" : status.gaps.map((gap) =>
    gap.opens <= status.t
      ? `${gap.lane}: ${fixed(gap.length)} s open, ${fixed(gap.opens + gap.length - status.t)} s left`
      : `${gap.lane}: ${fixed(gap.length)} s in ${fixed(gap.opens - status.t)} s`).join("\n");
  gaps.style.whiteSpace = "pre-line";
  const health = [];
  const timing = status.timing;
  health.push(["loop", timing ? `${timing.ticks} ticks, ${timing.overruns} overruns, late ${fixed(timing.lateness_us, 0)} µs`
    : "not paced in real time"]);
  const rig = status.rig_link;
  health.push(["rig link", rig ? `${rig.accepted} ok, ${rig.corrupt} corrupt, ${rig.disordered} disordered, ${rig.late} late, ${rig.stale} stale polls`
    : "no rig"]);
  const view = status.view_link;
  if (view) {
    health.push(["view link", `${view.frames_sent} frames sent, ${view.frames_dropped} dropped, ${view.frames_drawn} drawn`
      + (view.latency_ms != null ? `, latency ${fixed(view.latency_ms)} ms` : "")]);
  }
  definitions(document.getElementById("health"), health);
}

// -- the trial from above ---------------------------------------------------------------------

function requestDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { drawPending = false; draw(); });
}

// Where a world point [m] is on the canvas [CSS px]: north up, the crossing's middle at the centre.
function projection(world, width, height) {
  const crossing = world.crossing;
  const half = crossing ? crossing.length / 2 : 0;
  const cx = crossing ? crossing.start[0] + half * Math.cos(crossing.heading) : 0;
  const cy = crossing ? crossing.start[1] + half * Math.sin(crossing.heading) : 0;
  const scale = width / VIEW_SPAN_M;
  return { scale, at: ([x, y]) => [width / 2 + (x - cx) * scale, height / 2 - (y - cy) * scale] };
}

function polyline(points, at) {
  context.beginPath();
  points.forEach((point, i) => {
    const [px, py] = at(point);
    if (i === 0) context.moveTo(px, py); else context.lineTo(px, py);
  });
}

// A rectangle `length` × `width` [m] centred at (x, y), its length along `heading` [rad].
function box(x, y, heading, length, width, fill, view) {
  const [px, py] = view.at([x, y]);
  context.save();
  context.translate(px, py);
  context.rotate(-heading); // the canvas's y runs south
  context.fillStyle = fill;
  context.fillRect(-length * view.scale / 2, -width * view.scale / 2, length * view.scale, width * view.scale);
  context.restore();
}

function draw() {
  const dpr = window.devicePixelRatio || 1;
  const width = canvas.clientWidth;
  const height = canvas.clientHeight;
  if (canvas.width !== Math.round(width * dpr) || canvas.height !== Math.round(height * dpr)) {
    canvas.width = Math.round(width * dpr);
    canvas.height = Math.round(height * dpr);
  }
  context.setTransform(dpr, 0, 0, dpr, 0, 0);
  context.fillStyle = COLOURS.ground;
  context.fillRect(0, 0, width, height);
  const world = state.world;
  if (!world) {
    label("waiting for a trial");
    return;
  }
  const view = projection(world, width, height);
  context.fillStyle = COLOURS.lane;
  for (const lane of world.lanes) {
    polyline([...lane.left, ...[...lane.right].reverse()], view.at);
    context.closePath();
    context.fill();
  }
  context.strokeStyle = COLOURS.marking;
  for (const marking of world.markings || []) {
    context.lineWidth = Math.max(1, marking.width * view.scale);
    if (marking.style === "dashed") {
      for (let i = 0; i + 1 < marking.points.length; i += 2) {
        polyline([marking.points[i], marking.points[i + 1]], view.at);
        context.stroke();
      }
    } else {
      polyline(marking.points, view.at);
      context.stroke();
    }
  }
  context.strokeStyle = COLOURS.kerb;
  context.lineWidth = 2;
  for (const kerb of world.kerbs || []) {
    polyline(kerb.points, view.at);
    context.stroke();
  }
  const crossing = world.crossing;
  if (crossing) {
    const half = crossing.length / 2;
    const [sx, sy] = crossing.start;
    context.save();
    context.strokeStyle = COLOURS.crossing;
    context.setLineDash([6, 4]);
    context.lineWidth = 1.5;
    const c = Math.cos(crossing.heading);
    const s = Math.sin(crossing.heading);
    const w = crossing.width / 2;
    polyline([[sx + w * s, sy - w * c], [sx + w * s + 2 * half * c, sy - w * c + 2 * half * s],
      [sx - w * s + 2 * half * c, sy + w * c + 2 * half * s], [sx - w * s, sy + w * c]], view.at);
    context.closePath();
    context.stroke();
    context.restore();
  }
  context.fillStyle = COLOURS.conflict;
  for (const conflict of world.conflict_points || []) {
    const [px, py] = view.at(conflict.point);
    context.beginPath();
    context.arc(px, py, 3, 0, 2 * Math.PI);
    context.fill();
  }
  const frame = state.frame;
  if (frame) {
    for (const [, type, x, y, , heading, , length, vehicleWidth] of frame.vehicles) {
      const kind = world.vehicle_types[type];
      const [r, g, b] = kind ? kind.colour : UNKNOWN_VEHICLE_COLOUR;
      box(x, y, heading, length, vehicleWidth, `rgb(${r}, ${g}, ${b})`, view);
    }
    const [x, y, , heading] = frame.rider;
    const rider = world.rider;
    // The rider's pose is the vehicle's front; its box is centred half a length behind.
    box(x - rider.length / 2 * Math.cos(heading), y - rider.length / 2 * Math.sin(heading),
      heading, rider.length, rider.width, COLOURS.rider, view);
  }
  drawGaps(world, width);
  const phase = state.outcome || (frame ? frame.phase : "waiting");
  label(`trial ${world.trial.index} · ${phase}` + (frame ? ` · t ${fixed(frame.t)} s` : ""));
}

// Each crossed lane's designed gap open now or coming next, in the canvas's top-right corner,
// in the order the rider crosses the lanes.
function drawGaps(world, width) {
  const status = state.status;
  if (!status || status.trial !== world.trial.index) return;
  context.font = "13px system-ui, sans-serif";
  context.textBaseline = "middle";
  (world.conflict_points || []).forEach((conflict, row) => {
    const gap = status.gaps.find((g) => g.lane === conflict.lane);
    const text = !gap ? `${conflict.lane}: no gap left`
      : gap.opens <= status.t ? `${conflict.lane}: ${fixed(gap.length)} s gap open, ${fixed(gap.opens + gap.length - status.t)} s left`
        : `${conflict.lane}: next gap ${fixed(gap.length)} s in ${fixed(gap.opens - status.t)} s`;
    const textWidth = context.measureText(text).width;
    context.fillStyle = "rgba(0, 0, 0, 0.55)";
    context.fillRect(width - textWidth - 12, 20 * row, textWidth + 12, 20);
    context.fillStyle = COLOURS.conflict;
    context.fillText(text, width - textWidth - 6, 20 * row + 10);
  });
}

function label(text) {
  context.font = "14px system-ui, sans-serif";
  context.fillStyle = "rgba(0, 0, 0, 0.55)";
  context.fillRect(0, 0, 12 + context.measureText(text).width, 24);
  context.fillStyle = COLOURS.text;
  context.textBaseline = "middle";
  context.fillText(text, 6, 12);
}

// For tests and for whoever debugs a session: what this console holds.
window.bikesimConsole = {
  state: () => ({
    connected: state.connected, role: state.role, session: state.session, status: state.status,
    world_received: state.world !== null, trial: state.world ? state.world.trial.index : null,
    frames: state.frames,
    frame_seq: state.frame ? state.frame.seq : null, t: state.frame ? state.frame.t : null,
    vehicles: state.frame ? state.frame.vehicles.length : 0, outcome: state.outcome,
    sent: state.sent, refused: state.refused, view_span_m: VIEW_SPAN_M,
  }),
  // Send a command whatever the console's role (the server decides): for tests.
  send,
};

showControls();
draw();
connect();
