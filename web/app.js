// The guided-tour page: plain JS over the semmap REST API (it talks to nothing else).
"use strict";

const $ = (id) => document.getElementById(id);
// applied: the session's applied-events count (keys the provenance cache); liveRegions: the ML particle's regions.
const state = { session: null, job: null, events: null, poll: null, applied: null, liveRegions: [], drawn: "" };

async function api(path, options = {}) {
  const res = await fetch(path, { credentials: "same-origin", ...options });
  if (res.status === 204) return null;
  const type = res.headers.get("content-type") || "";
  const body = type.includes("json") ? await res.json() : await res.text();
  if (!res.ok) {
    const err = new Error(body && body.detail ? body.detail : `HTTP ${res.status}`);
    err.status = res.status;
    throw err;
  }
  return body;
}
const postJSON = (path, body) =>
  api(path, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });

function setStatus(text) { $("status").textContent = text; }

// Other panels (jobs.js) start once the page has logged in, whichever script loads first.
let signalReady;
const appReady = new Promise((resolve) => { signalReady = resolve; });

// -- login --------------------------------------------------------------------------------
async function login(token) {
  await postJSON("/api/login", { token });
  // The token never stays in the address bar; the query (?session=ID, read by start()) does.
  history.replaceState(null, "", location.pathname + location.search);
}

async function start() {
  const fromHash = new URLSearchParams(location.hash.slice(1)).get("token");
  if (fromHash) { try { await login(fromHash); } catch (e) { $("login-error").textContent = e.message; } }
  try {
    await loadSessions();
  } catch (e) {
    if (e.status === 401) { $("login").hidden = false; setStatus("log in with the token the server printed"); return; }
    throw e;
  }
  $("login").hidden = true;
  $("app").hidden = false;
  signalReady();
  const wanted = new URLSearchParams(location.search).get("session");
  if (wanted) await pickSession(wanted);
  else if ($("session-select").value) await pickSession($("session-select").value);
  setStatus("ready");
}

$("login-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  try { await login($("token").value); await start(); } catch (e) { $("login-error").textContent = e.message; }
});

// -- sessions -----------------------------------------------------------------------------
function sessionLabel(s) {
  const counts = s.nodes ? ` · ${s.nodes} nodes · ${s.regions} regions` : ` · ${s.events} events`;
  return `${s.name || s.id} · ${s.state}${counts}`;
}

// The drop-down keeps its options (so an open list is not rebuilt under the pointer) and updates their text.
async function loadSessions() {
  const sessions = await api("/api/sessions");
  const sel = $("session-select");
  const keep = new Set(sessions.map((s) => s.id));
  for (const opt of [...sel.options]) if (!keep.has(opt.value)) opt.remove();
  for (const s of sessions) {
    let opt = [...sel.options].find((o) => o.value === s.id);
    if (!opt) {
      opt = document.createElement("option");
      opt.value = s.id;
      sel.appendChild(opt);
    }
    opt.dataset.state = s.state;
    if (opt.textContent !== sessionLabel(s)) opt.textContent = sessionLabel(s);
  }
  if (state.session) sel.value = state.session;
  return sessions;
}

$("session-select").addEventListener("change", () => pickSession($("session-select").value));

$("create-session").addEventListener("click", async () => {
  try {
    const s = await postJSON("/api/sessions", {
      particles: Number($("particles").value), seed: Number($("seed").value), profile: $("profile").value,
      name: `tour ${new Date().toLocaleTimeString()}`,
    });
    state.session = s.id;
    await loadSessions();
    await pickSession(s.id);
    setStatus(`session ${s.id} created`);
  } catch (e) { setStatus(e.message); }
});

async function pickSession(id) {
  state.session = id;
  $("session-select").value = id;
  // The address names the session, so a reload opens it (and re-lists its chat) again.
  history.replaceState(null, "", `${location.pathname}?session=${encodeURIComponent(id)}`);
  $("chat-log").innerHTML = "";
  Object.assign(state, { applied: null, liveRegions: [], drawn: "" });
  resetProvenance();
  resetHypotheses();
  resetCorrections();
  loadCorrections(id);
  setDownloads(id);
  loadChat(id).catch((e) => setStatus(`chat history: ${e.message}`));
  try {
    const v = await api(`/api/sessions/${id}/viewer`);
    $("viewer").src = v.url;
  } catch (e) { $("viewer").removeAttribute("src"); }
  if (state.poll) clearInterval(state.poll);
  state.poll = setInterval(refresh, 1500);
  await refresh();
}

async function refresh() {
  if (!state.session) return;
  const id = state.session;
  loadSessions().catch(() => {});
  try {
    const s = await api(`/api/sessions/${id}`);
    $("session-info").textContent = `${s.state}: ${s.events} events, ${s.nodes} nodes, ${s.regions} regions`
      + (s.profile && s.profile !== "paper" ? `, profile ${s.profile}` : "");
    $("downloads").classList.toggle("disabled", s.nodes === 0);
    if (s.nodes > 0) {
      const [regions, here] = await Promise.all([api(`/api/sessions/${id}/regions`), api(`/api/sessions/${id}/region`)]);
      if (state.session !== id) return;
      state.applied = s.applied;
      state.liveRegions = regions;
      if (chosenHypothesis() === null) drawRegions(regions, here);  // else the chosen map's regions stay
      if (!$("grid").src.endsWith(`r=${s.applied}`)) $("grid").src = `/api/sessions/${id}/grid.png?r=${s.applied}`;
      loadHypotheses(id, s.applied, s.state === "mapping");
    }
  } catch (e) { $("session-info").textContent = e.message; }
}

// Redrawn only when what it shows changed, so a hovered or clicked item is not replaced under the pointer.
function drawRegions(regions, here) {
  const drawn = JSON.stringify([regions, here && here.region]);
  if (drawn === state.drawn) return;
  state.drawn = drawn;
  $("current-region").textContent = here
    ? `You are in region ${here.region}: label “${pretty(here.top_label)}”, category “${pretty(here.top_category)}”` : "";
  const ul = $("regions");
  ul.innerHTML = "";
  for (const r of regions) {
    const li = document.createElement("li");
    li.dataset.region = r.region;
    li.tabIndex = 0;
    li.title = "hover: where this region's label and category come from; click: keep it shown and correct it";
    li.addEventListener("mouseenter", () => showProvenance(r.region));
    li.addEventListener("mouseleave", () => leaveRegion(r.region));
    li.addEventListener("click", () => showProvenance(r.region, { pin: true }));
    li.addEventListener("keydown", (ev) => { if (ev.key === "Enter") showProvenance(r.region, { pin: true }); });
    if (here && here.region === r.region) li.className = "here";
    if (prov.pinned === r.region) li.classList.add("pinned");
    const title = document.createElement("div");
    title.textContent = `R${r.region} · label: ${pretty(r.top_label)} · ${r.nodes} nodes`;
    li.appendChild(title);
    const cats = Object.entries(r.category).sort((a, b) => b[1] - a[1]).slice(0, 4);
    for (const [name, p] of cats) {
      const bar = document.createElement("div");
      bar.className = "bar";
      bar.innerHTML = `<span class="name"></span><span class="fill"></span><span class="p"></span>`;
      bar.querySelector(".name").textContent = pretty(name);
      bar.querySelector(".name").title = pretty(name);
      bar.querySelector(".fill").style.width = `${Math.round(p * 100)}px`;
      bar.querySelector(".p").textContent = p.toFixed(2);
      li.appendChild(bar);
    }
    ul.appendChild(li);
  }
}

// -- tours and uploads --------------------------------------------------------------------
function followJob(job, eventsUrl) {
  state.job = job;
  $("job-stage").textContent = "";
  if (state.events) state.events.close();
  const es = new EventSource(eventsUrl);
  state.events = es;
  es.addEventListener("progress", (ev) => {
    const d = JSON.parse(ev.data);
    $("progress").value = d.progress;
    $("job-status").textContent = `replay ${d.state} ${(100 * d.progress).toFixed(0)}%` + (d.error ? `: ${d.error}` : "");
    // A log job's step (estimating the odometry delay, then mapping), sent by the stream when it changes.
    if (d.stage !== undefined) $("job-stage").textContent = d.stage;
  });
  es.addEventListener("end", (ev) => {
    const d = JSON.parse(ev.data);
    $("job-status").textContent = `replay ${d.state}`;
    es.close();
    refresh();
    loadSessions();
    if (state.session) loadChat(state.session).catch(() => {});
  });
}

$("run-tour").addEventListener("click", async () => {
  if (!state.session) { setStatus("create or pick a session first"); return; }
  try {
    const j = await postJSON(`/api/sessions/${state.session}/simulate`, {
      rooms: Number($("rooms").value), seed: Number($("seed").value), speed: Number($("speed").value),
    });
    $("job-status").textContent = "replay queued";
    followJob(j.job, j.events_url);
  } catch (e) { $("job-status").textContent = e.message; }
});

$("log-file").addEventListener("change", () => {
  const file = $("log-file").files[0];
  if (!file || !state.session) return;
  const form = new FormData();
  form.append("file", file);
  const xhr = new XMLHttpRequest();
  xhr.open("POST", `/api/sessions/${state.session}/log`);
  xhr.upload.onprogress = (ev) => {
    if (ev.lengthComputable) {
      $("progress").value = ev.loaded / ev.total;
      $("job-status").textContent =
        `uploading ${(100 * ev.loaded / ev.total).toFixed(0)}% (${megabytes(ev.loaded)} of ${megabytes(ev.total)})`;
    }
  };
  xhr.onerror = () => { $("job-status").textContent = "upload failed: the connection was lost"; };
  xhr.onload = () => {
    let body = {};
    try { body = JSON.parse(xhr.responseText || "{}"); } catch (e) { body = { detail: xhr.responseText }; }
    if (xhr.status === 202) $("job-status").textContent = "uploaded; replay queued";
    if (xhr.status === 202) followJob(body.job, body.events_url);
    else $("job-status").textContent = body.detail || `upload failed (${xhr.status})`;
  };
  xhr.send(form);
});

// -- narration ----------------------------------------------------------------------------
const pretty = (name) => (name || "").replaceAll("_", " ");
const megabytes = (n) => `${(n / 1e6).toFixed(1)} MB`;

// How an utterance was read: its kind and words (the server's message says what it changed, or why not).
function parsed(p) {
  if (!p) return "";
  const parts = [`understood (${p.kind})`];
  if (p.figure) parts.push(`figure “${pretty(p.figure)}”`);
  if (p.relation) parts.push(`relation “${pretty(p.relation)}”`);
  if (p.landmark) parts.push(`landmark “${pretty(p.landmark)}”`);
  return parts.join(" · ");
}

function describe(reply) {
  if (!reply.understood) return reply.message || `not understood: ${reply.reason}`;
  const parts = [parsed(reply.parse), reply.message];
  if (reply.region) parts.push(`you are in R${reply.region.region} (${pretty(reply.region.top_label)})`);
  return parts.filter(Boolean).join(" · ");
}

// A listed utterance (GET .../utterances): how it was read and where it was grounded in the ML particle.
function describeListed(u) {
  if (!u.understood) return u.message;
  const where = [];
  for (const g of u.grounding || []) {
    const best = Object.entries(g.regions).sort((a, b) => b[1] - a[1]).slice(0, 2);
    if (g.label && best.length) where.push(`“${pretty(g.label)}” → ` + best.map(([r, p]) => `R${r} (${p.toFixed(2)})`).join(", "));
    else if (g.skipped) where.push(`not grounded: ${pretty(g.skipped)}`);
  }
  const grounded = u.grounding === null ? "not grounded (said before the first node)" : where.join("; ");
  return [parsed(u.parse), grounded].filter(Boolean).join(" · ");
}

function chatEntry(text) {
  const li = document.createElement("li");
  li.innerHTML = `<div class="said"></div><div class="reply">…</div>`;
  li.querySelector(".said").textContent = text;
  $("chat-log").appendChild(li);
  $("chat-log").scrollTop = $("chat-log").scrollHeight;  // the newest entry in view
  return li;
}

function markWithdrawn(li, text) {
  const out = li.querySelector(".reply");
  out.textContent = text;
  out.className = "reply withdrawn";
  li.classList.add("withdrawn");
  const btn = li.querySelector("button.withdraw");
  if (btn) btn.remove();
}

// "take back": DELETE the utterance (stored as a withdraw event); its factors leave the map.
function withdrawButton(session, index, li) {
  const btn = document.createElement("button");
  btn.type = "button";
  btn.className = "withdraw";
  btn.textContent = "take back";
  btn.addEventListener("click", async () => {
    btn.disabled = true;
    try {
      const gone = await api(`/api/sessions/${session}/utterances/${index}`, { method: "DELETE" });
      markWithdrawn(li, `withdrawn · ${gone.message}`);
      refresh();
    } catch (e) {
      li.querySelector(".reply").textContent = `not withdrawn: ${e.message}`;
      btn.disabled = false;
    }
  });
  return btn;
}

// The chat history from the server: every utterance of the session (a log's own too), take-back on each live one.
async function loadChat(session) {
  const listed = await api(`/api/sessions/${session}/utterances`);
  if (state.session !== session) return;  // switched away meanwhile
  $("chat-log").innerHTML = "";
  for (const u of listed) {
    const li = chatEntry(u.text);
    li.dataset.utterance = u.utterance;
    const out = li.querySelector(".reply");
    out.textContent = describeListed(u);
    out.className = `reply ${u.understood ? "understood" : "rejected"}`;
    if (u.withdrawn) markWithdrawn(li, `withdrawn · ${describeListed(u)}`);
    else if (u.understood) li.appendChild(withdrawButton(session, u.utterance, li));
  }
  $("chat-log").scrollTop = $("chat-log").scrollHeight;
}

// A question ("where is the kitchen?", "which region am I in?") is a read, not an utterance: the server answers
// it from all particles (POST .../questions) and stores nothing.
const isQuestion = (text) => /\?\s*$/.test(text) || /^(where|which|what)\b/i.test(text);

async function ask(text, out) {
  try {
    const reply = await postJSON(`/api/sessions/${state.session}/questions`, { text });
    out.textContent = reply.answer;
    out.className = "reply answer";
  } catch (e) {
    out.textContent = `not answered: ${e.message}`;
    out.className = "reply rejected";
  }
}

$("chat-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const text = $("chat-input").value.trim();
  if (!text || !state.session) return;
  const session = state.session;
  const li = chatEntry(text);
  $("chat-input").value = "";
  const out = li.querySelector(".reply");
  if (isQuestion(text)) {
    await ask(text, out);
    return;
  }
  try {
    const reply = await postJSON(`/api/sessions/${session}/utterances`, { text });
    if (reply.utterance !== null && reply.utterance !== undefined) li.dataset.utterance = reply.utterance;
    out.textContent = describe(reply);
    out.className = `reply ${reply.understood ? "understood" : "rejected"}`;
    if (reply.understood && reply.utterance !== null && reply.utterance !== undefined) {
      li.appendChild(withdrawButton(session, reply.utterance, li));
    }
    $("chat-log").scrollTop = $("chat-log").scrollHeight;
    refresh();
  } catch (e) {
    out.textContent = `not stored: ${e.message}`;
    out.className = "reply rejected";
  }
});

// -- downloads ----------------------------------------------------------------------------
const DOWNLOADS = [
  ["semantic-map", "semantic map (JSON)"], ["geojson", "GeoJSON"], ["tum", "trajectory (TUM)"],
  ["occupancy", "occupancy grid (PGM + YAML, nav2)"], ["spark-dsg", "Spark-DSG scene graph (JSON)"],
];

function setDownloads(id) {
  const ul = $("download-list");
  ul.innerHTML = "";
  for (const [format, title] of DOWNLOADS) {
    const a = document.createElement("a");
    a.href = `/api/sessions/${id}/map?format=${format}`;
    a.download = "";
    a.dataset.format = format;
    a.textContent = title;
    const li = document.createElement("li");
    li.appendChild(a);
    ul.appendChild(li);
  }
}

// Started once every script (provenance.js, hypotheses.js, corrections.js, jobs.js) has run.
document.addEventListener("DOMContentLoaded", () => start().catch((e) => setStatus(e.message)));
