// Corrections from the person who knows the building (issue 20 item 4): rename a region, merge it with another,
// split it at a node, say two regions are not the same place; each is stored as evidence
// (POST .../corrections → {index}) and undone with DELETE .../corrections/{index}; GET .../corrections lists them.
// A server without those routes (404 "Not Found") gets a sentence saying corrections are unavailable.
// Uses app.js's $, api, postJSON, pretty, state and refresh; provenance.js's fetchProvenance and prov.
"use strict";

const corr = { available: null, list: [], session: null };  // available: null = not asked yet
const UNAVAILABLE = "Corrections are unavailable on this server: it has no …/corrections route.";

// FastAPI's own 404 for a path it does not route (a session or index the route does not know has a detail).
const routeMissing = (e) => (e.status === 404 && e.message === "Not Found") || e.status === 405;

function describeCorrection(c) {
  const pair = (rs) => (rs || []).map((r) => `R${r}`).join(" and ");
  switch (c.kind) {
    case "rename": return `R${c.region} is called “${pretty(c.label)}”`;
    case "merge": return `${pair(c.regions)} are one room`;
    case "split": return `R${c.region} is two rooms, split at node ${c.at_node}`;
    case "not_same": return `${pair(c.regions)} are not the same place`;
    default: return c.kind ? pretty(c.kind) : "a correction";
  }
}

const bodyOf = (c) => c.correction || c.body || c;
const isUndone = (c) => Boolean(c.undone || c.withdrawn || c.deleted);
const indexOf = (c) => (c.index !== undefined ? c.index : c.correction_index);

function setUnavailable() {
  corr.available = false;
  $("corrections-list").innerHTML = "";
  $("corrections-note").textContent = UNAVAILABLE;
  const box = $("corrections-box");
  if (!box.hidden) drawCorrectionControls(Number($("provenance").dataset.region));
}

async function loadCorrections(session) {
  corr.session = session;
  try {
    const got = await api(`/api/sessions/${session}/corrections`);
    if (state.session !== session) return;
    corr.available = true;
    corr.list = Array.isArray(got) ? got : got.corrections || [];
    drawCorrectionList(session);
  } catch (e) {
    if (state.session !== session) return;
    if (routeMissing(e)) setUnavailable();
    else $("corrections-note").textContent = `corrections: ${e.message}`;
  }
}

function drawCorrectionList(session) {
  const ul = $("corrections-list");
  ul.innerHTML = "";
  $("corrections-note").textContent = corr.list.length ? "" : "No corrections yet: pin a region (click it) to correct it.";
  for (const c of corr.list) {
    const li = document.createElement("li");
    const i = indexOf(c);
    li.dataset.index = i;
    const text = document.createElement("span");
    text.textContent = `${describeCorrection(bodyOf(c))}`;
    li.appendChild(text);
    if (isUndone(c)) li.classList.add("undone");
    else li.appendChild(undoButton(session, i, li));
    ul.appendChild(li);
  }
}

function undoButton(session, index, li) {
  const b = document.createElement("button");
  b.type = "button";
  b.className = "undo";
  b.textContent = "undo";
  b.addEventListener("click", async () => {
    b.disabled = true;
    try {
      await api(`/api/sessions/${session}/corrections/${index}`, { method: "DELETE" });
      li.classList.add("undone");
      b.remove();
      afterCorrection(session, `correction ${index} undone`);
    } catch (e) {
      if (routeMissing(e)) setUnavailable();
      else $("corrections-note").textContent = `not undone: ${e.message}`;
      b.disabled = false;
    }
  });
  return b;
}

function afterCorrection(session, message) {
  $("correction-status").textContent = message;
  prov.cache.clear();
  loadCorrections(session);
  refresh();
  if (prov.pinned !== null) showProvenance(prov.pinned, { force: true });
}

async function sendCorrection(body) {
  const session = state.session;
  const status = $("correction-status");
  status.textContent = "sending…";
  try {
    const out = await postJSON(`/api/sessions/${session}/corrections`, body);
    afterCorrection(session, `stored as correction ${out.index}: ${describeCorrection(body)}`);
  } catch (e) {
    if (routeMissing(e)) { status.textContent = ""; setUnavailable(); }
    else status.textContent = `not stored: ${e.message}`;
  }
}

function control(labelText, field, buttonText, onClick, cls) {
  const row = document.createElement("div");
  row.className = `correction ${cls}`;
  const label = document.createElement("label");
  label.textContent = labelText;
  if (field) label.appendChild(field);
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = buttonText;
  b.addEventListener("click", onClick);
  row.append(label, b);
  return row;
}

function regionSelect(except) {
  const sel = document.createElement("select");
  for (const r of state.liveRegions || []) {
    if (r.region === except) continue;
    const o = document.createElement("option");
    o.value = r.region;
    o.textContent = `R${r.region} (${pretty(r.top_label)})`;
    sel.appendChild(o);
  }
  return sel;
}

// The controls for the pinned region (shown in its provenance card).
async function drawCorrectionControls(region) {
  const box = $("corrections-box");
  box.innerHTML = "";
  const h = document.createElement("h4");
  h.textContent = `Correct R${region}`;
  box.appendChild(h);
  const say = (text) => { const p = document.createElement("p"); p.className = "muted"; p.textContent = text; box.appendChild(p); };
  if (corr.available === false) { say(UNAVAILABLE); return; }
  if (!viewingLiveMap()) { say("Corrections act on the most likely particle's regions: choose “live map” under Alternative maps."); return; }
  const name = document.createElement("input");
  name.className = "rename-label";
  name.placeholder = "kitchen";
  name.setAttribute("aria-label", "new label");
  box.appendChild(control("it is called ", name, "rename", () => {
    const label = name.value.trim();
    if (label) sendCorrection({ kind: "rename", region, label });
  }, "rename"));
  const other = regionSelect(region);
  if (other.options.length) {
    box.appendChild(control("one room with ", other, "merge", () =>
      sendCorrection({ kind: "merge", regions: [region, Number(other.value)] }), "merge"));
    const apart = regionSelect(region);
    box.appendChild(control("not the same place as ", apart, "not the same place", () =>
      sendCorrection({ kind: "not_same", regions: [region, Number(apart.value)] }), "not-same"));
  }
  const at = document.createElement("select");
  at.className = "split-node";
  box.appendChild(control("two rooms, split at node ", at, "split", () =>
    sendCorrection({ kind: "split", region, at_node: Number(at.value) }), "split"));
  try {
    const doc = await fetchProvenance(state.session, region);
    for (const n of doc.nodes.slice(1)) {  // the first node cannot start a second room
      const o = document.createElement("option");
      o.value = n;
      o.textContent = n;
      at.appendChild(o);
    }
  } catch (e) { /* the card says why provenance failed; the split list stays empty */ }
}

function resetCorrections() {
  Object.assign(corr, { available: null, list: [], session: null });
  $("corrections-list").innerHTML = "";
  $("corrections-note").textContent = "";
}
