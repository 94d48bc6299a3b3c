// The "Community jobs" panel: urban community clustering jobs over the REST API (docs/web.md).
// Uses app.js's $, api and appReady; plain JS, no dependencies.
"use strict";

const TERMINAL_STATES = ["done", "failed", "cancelled"];
// Each SSE stream holds one of the browser's ~6 connections to the server, so only the first few
// active jobs stream their progress; the others show the list poll's numbers until a stream frees up.
const MAX_STREAMS = 2;
const LIST_POLL_MS = 10_000;
const jobsPanel = { rows: new Map(), streams: new Map(), poll: null };

const isActive = (row) => !TERMINAL_STATES.includes(row.state);

function describeSettings(settings) {
  const s = settings || {};
  const gamma = s.resolution === undefined ? "γ sweep" : `γ ${s.resolution}`;
  return [s.descriptor || "case2 (default)", s.similarity || "l2", s.algorithm || "leiden", gamma].join(" · ");
}

function link(text, href, cls) {
  const a = document.createElement("a");
  a.textContent = text;
  a.href = href;
  a.className = cls;
  return a;
}

function button(text, cls, onClick) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = text;
  b.className = cls;
  b.addEventListener("click", onClick);
  return b;
}

// -- one job's list item, updated in place --------------------------------------------------
function jobItem(id) {
  let li = $("cj-list").querySelector(`li[data-job="${id}"]`);
  if (li) return li;
  li = document.createElement("li");
  li.dataset.job = id;
  li.innerHTML = `<div class="cj-head"><span class="cj-name"></span><span><span class="cj-state"></span><span class="cj-stage"></span></span></div>
    <div class="cj-meta muted"></div><progress max="1" value="0"></progress>
    <div class="cj-error-text error"></div><div class="cj-actions"></div>`;
  $("cj-list").prepend(li);  // newest first, as the list answer
  return li;
}

function renderJob(id) {
  const row = jobsPanel.rows.get(id);
  const li = jobItem(id);
  li.dataset.state = row.state;
  li.querySelector(".cj-name").textContent = row.filename || row.path || id;
  li.querySelector(".cj-state").textContent =
    row.state === "running" ? `running ${(100 * row.progress).toFixed(0)}%` : row.state;
  li.querySelector(".cj-stage").textContent = row.stage || "";  // a job with more than one step (GET /api/jobs)
  const created = row.created ? new Date(row.created * 1000).toLocaleString() : "";
  li.querySelector(".cj-meta").textContent = `${id} · ${created} · ${describeSettings(row.settings)}`;
  li.querySelector("progress").value = row.state === "done" ? 1 : row.progress;
  // Server errors verbatim (a failed job names the archive member, line and field).
  if (row.error) li.querySelector(".cj-error-text").textContent = row.error;
  const actions = li.querySelector(".cj-actions");
  const kind = isActive(row) ? "active" : row.state;
  if (actions.dataset.kind === kind) return;
  actions.dataset.kind = kind;
  actions.innerHTML = "";
  if (isActive(row)) actions.appendChild(button("Cancel", "cj-cancel", () => cancelJob(id)));
  if (row.state === "done") {
    const result = link("result.json", `/api/jobs/${id}/result`, "cj-result");
    result.download = `communities-${id}.json`;
    actions.append(result, " ", link("similarity", `/api/jobs/${id}/files/similarity.png`, "cj-similarity"),
      " ", link("route", `/api/jobs/${id}/files/route.png`, "cj-route"), " ",
      button("Viewer", "cj-viewer", () => openViewer(id)));
    const gj = link("GeoJSON", `/api/jobs/${id}/files/communities.geojson`, "cj-geojson");
    gj.download = `communities-${id}.geojson`;
    actions.append(" ", gj);
    for (const a of actions.querySelectorAll("a:not([download])")) a.target = "_blank";
    actions.appendChild(localiseControl(id));
    const picture = document.createElement("div");
    picture.className = "cj-picture";
    actions.appendChild(picture);
    drawSummary(id, picture).catch((e) => { picture.textContent = `no picture: ${e.message}`; });
  }
}

// -- the result as a picture: route coloured by community, class histograms, per-area table ---------------
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
  "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd"];
const colour = (i) => PALETTE[((i % PALETTE.length) + PALETTE.length) % PALETTE.length];
const SVG = "http://www.w3.org/2000/svg";

function svgEl(tag, attrs, parent) {
  const el = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (parent) parent.appendChild(el);
  return el;
}

function routeSvg(route) {
  const W = 300, H = 200, pad = 8;
  const xs = route.xy.map((p) => p[0]), ys = route.xy.map((p) => p[1]);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const s = Math.min((W - 2 * pad) / Math.max(x1 - x0, 1e-9), (H - 2 * pad) / Math.max(y1 - y0, 1e-9));
  const ox = (W - (x1 - x0) * s) / 2, oy = (H - (y1 - y0) * s) / 2;  // centred
  const at = ([x, y]) => [ox + (x - x0) * s, H - oy - (y - y0) * s];
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, class: "cj-route-svg", role: "img",
    "aria-label": "route coloured by community" });
  // One polyline per run of consecutive frames in one community.
  let start = 0;
  for (let i = 1; i <= route.xy.length; i++) {
    if (i < route.xy.length && route.community[i] === route.community[start]) continue;
    const pts = route.xy.slice(start, Math.min(i + 1, route.xy.length)).map(at).map((p) => p.join(",")).join(" ");
    svgEl("polyline", { points: pts, fill: "none", stroke: colour(route.community[start]), "stroke-width": 3,
      "data-community": route.community[start] }, svg);
    start = i;
  }
  return svg;
}

function histogram(communities) {
  const box = document.createElement("div");
  box.className = "cj-hist";
  const classes = [...new Set(communities.flatMap((c) => Object.keys(c.classes)))].sort();
  for (const c of communities) {
    const row = document.createElement("div");
    row.className = "cj-hist-row";
    row.dataset.community = c.community;
    const name = document.createElement("span");
    name.className = "cj-hist-name";
    name.style.borderLeft = `.8em solid ${colour(c.community)}`;
    name.textContent = ` C${c.community} · ${c.frames} frames`;
    const bar = document.createElement("span");
    bar.className = "cj-hist-bar";
    for (const [cls, share] of Object.entries(c.classes).sort((a, b) => b[1] - a[1])) {
      const seg = document.createElement("span");
      seg.style.width = `${(100 * share).toFixed(1)}%`;
      seg.style.background = colour(classes.indexOf(cls) + 3);
      seg.title = `${cls} ${(100 * share).toFixed(0)}%`;
      seg.dataset.cls = cls;
      bar.appendChild(seg);
    }
    const top = Object.entries(c.classes).sort((a, b) => b[1] - a[1]).slice(0, 3)
      .map(([cls, share]) => `${cls} ${(100 * share).toFixed(0)}%`).join(", ");
    const text = document.createElement("span");
    text.className = "cj-hist-top muted";
    text.textContent = top;
    row.append(name, bar, text);
    box.appendChild(row);
  }
  return box;
}

function table(headers, rows, cls) {
  const t = document.createElement("table");
  t.className = cls;
  const head = t.createTHead().insertRow();
  for (const h of headers) { const th = document.createElement("th"); th.textContent = h; head.appendChild(th); }
  const body = t.createTBody();
  for (const r of rows) { const tr = body.insertRow(); for (const v of r) tr.insertCell().textContent = v; }
  return t;
}

async function drawSummary(id, box) {
  const s = await api(`/api/jobs/${id}/files/summary.json`);
  box.innerHTML = "";
  const title = document.createElement("div");
  title.className = "muted";
  title.textContent = s.route.from_poses ? "route (poses), coloured by community" : "route along the frame index, coloured by community";
  box.append(title, routeSvg(s.route), histogram(s.communities));
  if (s.areas.length) {
    box.appendChild(table(["area", "frames", "community", "accuracy"],
      s.areas.map((a) => [a.area, a.frames, a.community === null ? "–" : `C${a.community}`, `${(100 * a.accuracy).toFixed(0)}%`]),
      "cj-areas"));
    const mean = document.createElement("div");
    mean.className = "muted";
    mean.textContent = `mean per-area accuracy ${(100 * s.mean_per_area).toFixed(0)}%`;
    box.appendChild(mean);
  } else {
    box.appendChild(table(["community", "frames", "mean confidence"],
      s.communities.map((c) => [`C${c.community}`, c.frames, c.mean_confidence === null ? "–" : c.mean_confidence.toFixed(2)]),
      "cj-areas"));
  }
}

// -- localise new frames in a finished job's communities (POST /api/jobs/{id}/localise) -------------
function localiseControl(id) {
  const box = document.createElement("div");
  box.className = "cj-localise";
  const input = document.createElement("input");
  input.type = "file";
  input.accept = "image/png";
  input.multiple = true;
  input.className = "cj-localise-files";
  input.setAttribute("aria-label", `label images to localise in job ${id}`);
  const out = document.createElement("ol");
  out.className = "cj-localise-out";
  const go = button("Localise", "cj-localise-go", async () => {
    if (!input.files.length) return;
    const form = new FormData();
    for (const f of input.files) form.append("labels", f);
    out.innerHTML = "";
    jobItem(id).querySelector(".cj-error-text").textContent = "";
    try {
      const answer = await api(`/api/jobs/${id}/localise`, { method: "POST", body: form });
      for (const f of answer.frames) {
        const li = document.createElement("li");
        li.textContent = `${f.frame}: community ${f.community} (confidence ${f.confidence.toFixed(2)})`;
        out.appendChild(li);
      }
    } catch (e) { jobItem(id).querySelector(".cj-error-text").textContent = e.message; }
  });
  box.append(input, go, out);
  return box;
}

function mergeJob(row, { fromStream = false } = {}) {
  const known = jobsPanel.rows.get(row.id);
  // While a stream follows a job, its events are newer than a list answer's state and progress.
  if (known && !fromStream && jobsPanel.streams.has(row.id) && isActive(row)) {
    row = { ...row, state: known.state, progress: known.progress };
  }
  jobsPanel.rows.set(row.id, { ...known, ...row });
  renderJob(row.id);
}

// -- progress streams -----------------------------------------------------------------------
function follow(id) {
  const row = jobsPanel.rows.get(id);
  const es = new EventSource(row.events_url);
  jobsPanel.streams.set(id, es);
  const stop = () => { es.close(); jobsPanel.streams.delete(id); };
  es.addEventListener("progress", (ev) => mergeJob(JSON.parse(ev.data), { fromStream: true }));
  es.addEventListener("end", async () => {
    stop();
    await refreshJob(id);  // the full row: error text, final progress
    ensureStreams();
  });
  // An expired ticket or a restarted server: ask for the job again (a fresh ticket) and re-follow.
  es.onerror = () => {
    stop();
    setTimeout(async () => { await refreshJob(id); ensureStreams(); }, 2000);
  };
}

function ensureStreams() {
  const waiting = [...jobsPanel.rows.values()]
    .filter((r) => isActive(r) && !jobsPanel.streams.has(r.id))
    .sort((a, b) => (a.state === "running" ? 0 : 1) - (b.state === "running" ? 0 : 1) || a.created - b.created);
  for (const row of waiting.slice(0, Math.max(0, MAX_STREAMS - jobsPanel.streams.size))) follow(row.id);
}

async function refreshJob(id) {
  try {
    mergeJob(await api(`/api/jobs/${id}`));
  } catch (e) {
    if (e.status === 404) { jobsPanel.rows.delete(id); jobItem(id).remove(); }
  }
}

async function loadJobs() {
  try {
    const rows = await api("/api/jobs?kind=communities&limit=50");
    const ids = new Set(rows.map((r) => r.id));
    for (const id of [...jobsPanel.rows.keys()]) {
      if (!ids.has(id)) { jobsPanel.rows.delete(id); jobItem(id).remove(); }
    }
    for (const row of [...rows].reverse()) mergeJob(row);  // oldest first, each prepended
    ensureStreams();
  } catch (e) { $("cj-error").textContent = e.message; }
}

// -- actions --------------------------------------------------------------------------------
async function cancelJob(id) {
  try { mergeJob(await api(`/api/jobs/${id}`, { method: "DELETE" })); } catch (e) {
    jobItem(id).querySelector(".cj-error-text").textContent = e.message;
  }
}

async function openViewer(id) {
  try {
    const v = await api(`/api/jobs/${id}/viewer`);
    $("viewer").src = v.url;
    setStatus(`community viewer of job ${id}: ${v.frames} frames, ${v.communities} communities`);
  } catch (e) { jobItem(id).querySelector(".cj-error-text").textContent = e.message; }
}

$("cj-fixed").addEventListener("change", () => {
  $("cj-resolution").disabled = !$("cj-fixed").checked;
  $("cj-sweep").hidden = $("cj-fixed").checked;
});

$("cj-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  // An uploaded archive or a path under the server's data root; the server checks that exactly one is given.
  const file = $("cj-file").files[0];
  const path = $("cj-path").value.trim();
  const form = new FormData();
  if (file) form.append("file", file);
  if (path) form.append("path", path);
  const settings = {};
  for (const name of ["descriptor", "similarity", "algorithm"]) settings[name] = $(`cj-${name}`).value;
  if ($("cj-fixed").checked) settings.resolution = Number($("cj-resolution").value);
  for (const [name, value] of Object.entries(settings)) form.append(name, String(value));
  $("cj-error").textContent = "";
  $("cj-start").disabled = true;
  const bar = $("cj-upload");
  bar.hidden = false;
  bar.value = 0;
  const xhr = new XMLHttpRequest();
  xhr.open("POST", "/api/jobs/communities");
  xhr.upload.onprogress = (e) => { if (e.lengthComputable) bar.value = e.loaded / e.total; };
  const done = () => { $("cj-start").disabled = false; bar.hidden = true; };
  xhr.onerror = () => { done(); $("cj-error").textContent = "upload failed: the server did not answer"; };
  xhr.onload = () => {
    done();
    let body = {};
    try { body = JSON.parse(xhr.responseText || "{}"); } catch (e) { body = { detail: xhr.responseText }; }
    if (xhr.status !== 202) {
      $("cj-error").textContent = body.detail || `upload failed (HTTP ${xhr.status})`;
      return;
    }
    mergeJob({ id: body.job, kind: "communities", state: "queued", progress: 0, error: null,
      events_url: body.events_url, created: Date.now() / 1000, filename: file ? file.name : null,
      path: file ? null : path, settings });
    ensureStreams();
  };
  xhr.send(form);
});

appReady.then(() => {
  loadJobs();
  if (!jobsPanel.poll) jobsPanel.poll = setInterval(loadJobs, LIST_POLL_MS);
});
