// A region's provenance in words (GET .../regions/{r}/provenance, docs/uncertainty.md): the utterances,
// corrections and classifier outputs behind its label and category, each with what removing it would change.
// Hovering a region in the regions panel shows its card; clicking pins it (and shows the correction controls).
// Uses app.js's $, api, pretty and state.
"use strict";

const prov = { cache: new Map(), pinned: null, hovered: null, shown: null };
const SHOWN_OUTPUTS = 6;  // classifier outputs listed before "show all"

const percent = (p) => `${(100 * p).toFixed(0)}%`;
const points = (d) => `${d >= 0 ? "+" : "−"}${Math.abs(100 * d).toFixed(1)} pts`;
const logOdds = (d) => `${d >= 0 ? "+" : "−"}${Math.abs(d).toFixed(2)}`;

// The entries of a change-per-name dict that moved most, in words: "hallway −20.4 pts, lab +3.1 pts".
function largestChanges(changes, n = 2) {
  return Object.entries(changes || {})
    .filter(([, d]) => Math.abs(d) >= 0.0005)
    .sort((a, b) => Math.abs(b[1]) - Math.abs(a[1]))
    .slice(0, n)
    .map(([name, d]) => `${pretty(name)} ${points(d)}`)
    .join(", ");
}

// What one factor did: the names it moved most, in percentage points (its log-odds changes: effectTitle).
function effectText(e) {
  if (!e) return "";
  const parts = [];
  const labels = largestChanges(e.labels);
  const cats = largestChanges(e.category);
  if (labels) parts.push(`label ${labels}`);
  if (cats) parts.push(`category ${cats}`);
  return parts.length ? `Effect: ${parts.join("; ")}.` : "Effect: less than a tenth of a point.";
}

const effectTitle = (e) => (e ? `log-odds of label “${pretty(e.top_label)}” ${logOdds(e.top_label_log_odds)}, `
  + `of category ${pretty(e.top_category)} ${logOdds(e.top_category_log_odds)}` : "");

const magnitude = (f) => Math.abs((f.effect && f.effect.top_category_log_odds) || 0)
  + Math.abs((f.effect && f.effect.top_label_log_odds) || 0);

function utteranceText(f) {
  const parse = f.parse ? `, ${f.parse}` : "";
  const nodes = (f.grounding || []).map((g) => g.node);
  const at = nodes.length ? ` at node${nodes.length > 1 ? "s" : ""} ${nodes.join(", ")}` : "";
  const p = f.grounding_probability === null || f.grounding_probability === undefined
    ? "" : ` Grounded in this region${at} with probability ${f.grounding_probability.toFixed(2)}.`;
  return `You said “${f.text}” (utterance ${f.utterance}${parse}).${p}`;
}

function outputText(f) {
  const from = f.builtin === false ? " (given in the tour's log)" : " (built-in classifier)";
  return `${f.source === "camera" ? "Camera" : "Laser"} classifier output at node ${f.node}${from}.`;
}

// A correction (issue 20 item 4) once the server lists corrections as factors; any fields it has, in words.
function correctionFactorText(f) {
  if (typeof describeCorrection === "function") return `Correction: ${describeCorrection(f.correction || f)}.`;
  return `Correction${f.text ? ` “${f.text}”` : ""}.`;
}

function factorItem(text, effect) {
  const li = document.createElement("li");
  const what = document.createElement("div");
  what.className = "what";
  what.textContent = text;
  const eff = document.createElement("div");
  eff.className = "effect";
  eff.textContent = effectText(effect);
  eff.title = effectTitle(effect);
  li.append(what, eff);
  return li;
}

function section(card, title, items, note) {
  const h = document.createElement("h4");
  h.textContent = `${title} (${items.length})`;
  card.appendChild(h);
  if (note) {
    const p = document.createElement("p");
    p.className = "muted";
    p.textContent = note;
    card.appendChild(p);
  }
  const ul = document.createElement("ul");
  ul.className = "factors";
  ul.dataset.kind = title;
  card.appendChild(ul);
  return ul;
}

const mostLikely = (dist) => Object.entries(dist || {}).sort((a, b) => b[1] - a[1])[0] || ["none", 0];

function renderProvenance(card, doc) {
  const [label, pl] = mostLikely(doc.labels);
  const [cat, pc] = mostLikely(doc.category);
  const head = document.createElement("p");
  head.className = "summary";
  const span = doc.nodes.length ? ` (nodes ${doc.nodes[0]}–${doc.nodes[doc.nodes.length - 1]})` : "";
  head.textContent = `Label “${pretty(label)}” ${percent(pl)}, category ${pretty(cat)} ${percent(pc)}; `
    + `${doc.nodes.length} nodes${span} of the most likely particle (particle ${doc.particle}).`;
  card.appendChild(head);
  const note = document.createElement("p");
  note.className = "muted";
  note.textContent = "Each effect is what this one input adds: the region's probabilities with it minus without it "
    + "(pts = percentage points; hover an effect for its change in log-odds).";
  card.appendChild(note);
  const said = doc.factors.filter((f) => f.kind === "utterance");
  const corrected = doc.factors.filter((f) => f.kind === "correction");
  const outputs = doc.factors.filter((f) => f.kind === "appearance").sort((a, b) => magnitude(b) - magnitude(a));
  const others = doc.factors.filter((f) => !["utterance", "correction", "appearance"].includes(f.kind));
  const ul1 = section(card, "Narration", said, said.length ? "" : "No utterance was grounded in this region.");
  for (const f of said) ul1.appendChild(factorItem(utteranceText(f), f.effect));
  if (corrected.length) {
    const ul = section(card, "Corrections", corrected);
    for (const f of corrected) ul.appendChild(factorItem(correctionFactorText(f), f.effect));
  }
  const ul2 = section(card, "Classifier outputs", outputs, outputs.length > SHOWN_OUTPUTS ? "largest effect first" : "");
  outputs.forEach((f, i) => {
    const li = factorItem(outputText(f), f.effect);
    if (i >= SHOWN_OUTPUTS) li.hidden = true;
    ul2.appendChild(li);
  });
  if (outputs.length > SHOWN_OUTPUTS) {
    const more = document.createElement("button");
    more.type = "button";
    more.className = "more";
    more.textContent = `show all ${outputs.length}`;
    more.addEventListener("click", () => { for (const li of ul2.children) li.hidden = false; more.remove(); });
    card.appendChild(more);
  }
  for (const f of others) card.appendChild(factorItem(`${f.kind}${f.text ? ` “${f.text}”` : ""}.`, f.effect));
}

// One fetch per (session, applied events, region): hovering back and forth asks the server once.
function fetchProvenance(session, region) {
  const key = `${session}:${state.applied}:${region}`;
  if (!prov.cache.has(key)) {
    if (prov.cache.size > 200) prov.cache.clear();
    const p = api(`/api/sessions/${session}/regions/${region}/provenance`);
    p.catch(() => prov.cache.delete(key));
    prov.cache.set(key, p);
  }
  return prov.cache.get(key);
}

// Show region's card (hover) or pin it (click). Other maps than the ML particle's have no provenance route.
async function showProvenance(region, { pin = false, force = false } = {}) {
  if (pin) prov.pinned = prov.pinned === region ? null : region;
  const wanted = pin ? prov.pinned : region;
  if (pin) for (const li of $("regions").children) li.classList.toggle("pinned", Number(li.dataset.region) === prov.pinned);
  const box = $("provenance");
  if (wanted === null) { hideProvenance(); return; }
  if (prov.shown === wanted && !box.hidden && !pin && !force) return;
  prov.shown = wanted;
  box.hidden = false;
  box.dataset.region = wanted;
  box.classList.toggle("pinned", prov.pinned === wanted);
  $("provenance-title").textContent = `Why R${wanted} is what it is`;
  const card = $("provenance-body");
  card.textContent = "…";
  $("corrections-box").hidden = prov.pinned !== wanted;
  if (typeof drawCorrectionControls === "function" && prov.pinned === wanted) drawCorrectionControls(wanted);
  if (!viewingLiveMap()) {
    card.textContent = "Provenance is kept for the most likely particle's regions only: choose “live map” under "
      + "Alternative maps to see where this one's label and category come from.";
    return;
  }
  const session = state.session;
  try {
    const doc = await fetchProvenance(session, wanted);
    if (prov.shown !== wanted || state.session !== session) return;  // the pointer moved on meanwhile
    card.innerHTML = "";
    renderProvenance(card, doc);
  } catch (e) {
    if (prov.shown === wanted) card.textContent = `No provenance: ${e.message}`;
  }
}

function hideProvenance() {
  prov.shown = null;
  $("provenance").hidden = true;
}

// Leaving a hovered region shows the pinned one again (or nothing).
function leaveRegion(region) {
  if (prov.shown !== region) return;
  if (prov.pinned !== null && prov.pinned !== region) showProvenance(prov.pinned);
  else if (prov.pinned === null) hideProvenance();
}

function resetProvenance() {
  prov.pinned = null;
  prov.cache.clear();
  hideProvenance();
}

$("provenance-close").addEventListener("click", () => {
  prov.pinned = null;
  for (const li of $("regions").children) li.classList.remove("pinned");
  hideProvenance();
});
