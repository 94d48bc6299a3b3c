// The "Alternative maps" panel: the k most probable distinct maps over all particles (GET .../hypotheses?k=,
// docs/uncertainty.md), each with its probability and how it differs from the most probable one. Choosing one
// shows its regions in the regions panel and its trajectory, coloured by region, under the viewer.
// Uses app.js's $, api, pretty, state and drawRegions.
"use strict";

const HYPOTHESES_K = 5;
// While a replay maps, hypotheses are asked at most every BUSY_MS: each answer is k full maps, computed in the
// mapper's process between bursts.
const BUSY_MS = 10_000;
const hyp = { answer: null, applied: null, loading: false, chosen: null, at: 0 };  // chosen: a hypothesis's key, or null

const hypKey = (h) => h.particles.join(",");
const chosenHypothesis = () =>
  hyp.chosen === null || !hyp.answer ? null : hyp.answer.hypotheses.find((h) => hypKey(h) === hyp.chosen) || null;

// The live map is the ML particle's (GET .../regions); a hypothesis holding the ML particle has the same regions.
function viewingLiveMap() {
  const h = chosenHypothesis();
  return h === null || h.holds_ml;
}

const regionList = (ids) => ids.map((r) => `R${r}`).join(", ");

// How hypothesis number n differs from #1, in words (ids: this map's; "of #1": the most probable map's).
function diffText(h, n) {
  if (n === 1) return "the most probable map";
  const d = h.diff;
  const parts = [];
  const joinedHere = new Set(d.joined.map((j) => j.region));
  const dividedTop = new Set(d.divided.map((x) => x.top_region));
  for (const j of d.joined) parts.push(`R${j.region} joins ${regionList(j.top_regions)} of #1`);
  for (const x of d.divided) parts.push(`R${x.top_region} of #1 is split into ${regionList(x.regions)}`);
  const onlyHere = d.regions_only_here.filter((r) => !joinedHere.has(r) && !d.divided.some((x) => x.regions.includes(r)));
  const onlyTop = d.regions_only_in_top.filter((r) => !dividedTop.has(r) && !d.joined.some((j) => j.top_regions.includes(r)));
  if (onlyHere.length) parts.push(`regions drawn differently: ${regionList(onlyHere)}`);
  if (onlyTop.length) parts.push(`regions of #1 not here: ${regionList(onlyTop)}`);
  const pairs = (cs) => cs.map(([a, b]) => `R${a}–R${b}`).join(", ");
  if (d.closures_only_here.length) parts.push(`closures only here: ${pairs(d.closures_only_here)}`);
  if (d.closures_only_in_top.length) parts.push(`closures of #1 missing: ${pairs(d.closures_only_in_top)}`);
  return parts.length ? parts.join("; ") : "same regions and closures as #1 (other edges)";
}

function hypothesisOption(value, text, detail, checked) {
  const li = document.createElement("li");
  li.dataset.key = value;
  const label = document.createElement("label");
  const input = document.createElement("input");
  input.type = "radio";
  input.name = "hypothesis";
  input.value = value;
  input.checked = checked;
  input.addEventListener("change", () => chooseHypothesis(value === "live" ? null : value));
  const head = document.createElement("span");
  head.className = "head";
  head.textContent = text;
  label.append(input, head);
  li.appendChild(label);
  if (detail) {
    const diff = document.createElement("div");
    diff.className = "diff muted";
    diff.textContent = detail;
    li.appendChild(diff);
  }
  return li;
}

function drawHypotheses() {
  const a = hyp.answer;
  const ul = $("hypotheses");
  ul.innerHTML = "";
  if (!a) return;
  if (chosenHypothesis() === null) hyp.chosen = null;  // the chosen topology is gone from the k shown
  ul.appendChild(hypothesisOption("live", "most likely particle (live map)", "", hyp.chosen === null));
  a.hypotheses.forEach((h, i) => {
    const n = i + 1;
    const who = h.particles.length === 1 ? `particle ${h.particles[0]}` : `particles ${h.particles.join(", ")}`;
    const text = `#${n} · p = ${h.probability.toFixed(2)} · ${h.map.regions.length} region${h.map.regions.length === 1 ? "" : "s"} · ${who}`
      + (h.holds_ml ? " (holds the most likely)" : "");
    const li = hypothesisOption(hypKey(h), text, diffText(h, n), hyp.chosen === hypKey(h));
    li.dataset.probability = h.probability;
    ul.appendChild(li);
  });
  const shown = a.hypotheses.length;
  $("hypotheses-total").textContent = `${shown} of ${a.distinct} distinct map${a.distinct === 1 ? "" : "s"} shown, `
    + `together p = ${a.total_probability.toFixed(2)}.`;
}

// Fetched once per applied-events count (a replay moves it; one request at a time).
async function loadHypotheses(session, applied, mapping) {
  if (hyp.loading || (hyp.applied === applied && hyp.answer)) return;
  if (mapping && hyp.answer && Date.now() - hyp.at < BUSY_MS) return;
  hyp.loading = true;
  hyp.at = Date.now();
  try {
    const a = await api(`/api/sessions/${session}/hypotheses?k=${HYPOTHESES_K}`);
    if (state.session !== session) return;
    hyp.answer = a;
    hyp.applied = applied;
    drawHypotheses();
    if (hyp.chosen !== null) showChosen();
  } catch (e) {
    $("hypotheses-total").textContent = `no alternative maps: ${e.message}`;
  } finally {
    hyp.loading = false;
  }
}

function resetHypotheses() {
  Object.assign(hyp, { answer: null, applied: null, chosen: null, at: 0 });
  $("hypotheses").innerHTML = "";
  $("hypotheses-total").textContent = "";
  $("regions-source").textContent = "";
  $("hyp-map").toggleAttribute("hidden", true);
}

// A semantic-map document's regions as the regions panel draws them (GET .../regions' shape).
function mapRegions(doc) {
  const best = (dist) => Object.entries(dist).sort((x, y) => y[1] - x[1])[0][0];
  return doc.regions.map((r) => ({
    region: r.id, nodes: r.nodes.length, node_ids: r.nodes, category: r.category, labels: r.labels,
    top_category: best(r.category), top_label: Object.keys(r.labels).length ? best(r.labels) : "",
  }));
}

function showChosen() {
  const h = chosenHypothesis();
  if (h === null) { $("regions-source").textContent = ""; $("hyp-map").toggleAttribute("hidden", true); refresh(); return; }
  const n = hyp.answer.hypotheses.indexOf(h) + 1;
  const regions = mapRegions(h.map);
  const last = h.map.nodes[h.map.nodes.length - 1];
  const here = last ? regions.find((r) => r.region === last.region) || null : null;
  $("regions-source").textContent = `Showing map #${n} (p = ${h.probability.toFixed(2)}), drawn with particle `
    + `${h.representative}'s poses; in the 3D viewer, Particles → particle ${h.representative} draws it.`;
  drawRegions(regions, here);
  drawTrajectory(h.map, n);
}

function chooseHypothesis(key) {
  hyp.chosen = key;
  if (typeof prov !== "undefined" && prov.shown !== null) showProvenance(prov.shown, { force: true });
  showChosen();
}

// The viewer's region colours (server/viewer.py region_colour): golden-ratio hues.
const regionColour = (r) => `hsl(${((r * 0.618033988749895) % 1) * 360}, 80%, 45%)`;

function drawTrajectory(doc, n) {
  const svg = $("hyp-map");
  svg.innerHTML = "";
  const xs = doc.nodes.map((v) => v.pose[0]);
  const ys = doc.nodes.map((v) => v.pose[1]);
  if (!xs.length) { svg.toggleAttribute("hidden", true); return; }
  const pad = 1;
  const [x0, x1, y0, y1] = [Math.min(...xs) - pad, Math.max(...xs) + pad, Math.min(...ys) - pad, Math.max(...ys) + pad];
  svg.setAttribute("viewBox", `${x0} ${-y1} ${x1 - x0} ${y1 - y0}`);  // y up: drawn at -y
  const ns = "http://www.w3.org/2000/svg";
  const add = (tag, attrs, text) => {
    const el = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
    if (text !== undefined) el.textContent = text;
    svg.appendChild(el);
    return el;
  };
  const size = Math.max(x1 - x0, y1 - y0);
  add("polyline", { points: doc.nodes.map((v) => `${v.pose[0]},${-v.pose[1]}`).join(" "), fill: "none",
    stroke: "#999", "stroke-width": size / 300 });
  for (const v of doc.nodes) {
    add("circle", { cx: v.pose[0], cy: -v.pose[1], r: size / 120, fill: regionColour(v.region), "data-region": v.region });
  }
  for (const r of doc.regions) {
    const pts = doc.nodes.filter((v) => v.region === r.id);
    if (!pts.length) continue;
    const cx = pts.reduce((s, v) => s + v.pose[0], 0) / pts.length;
    const cy = pts.reduce((s, v) => s + v.pose[1], 0) / pts.length;
    add("text", { x: cx, y: -cy, "font-size": size / 25, fill: regionColour(r.id), class: "region-id" }, `R${r.id}`);
  }
  add("text", { x: x0 + size / 50, y: -y1 + size / 20, "font-size": size / 30, fill: "#333" },
    `map #${n}: trajectory, nodes by region`);
  svg.toggleAttribute("hidden", false);  // an SVG element has no .hidden property
}
