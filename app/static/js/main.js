// The bench page: four views (Tune, Check given gains, Sweep, Approach–retract) over the /v1
// routes. The forms are generated from the published schema; one set of inputs is shared by
// the views (a field named `scaling.af` has one value everywhere) and kept in the URL, so that
// a link reproduces what it shows.

import { ApiProblem, apiKey, call, schema as loadSchema, setApiKey } from "./api.js";
import { $, el } from "./dom.js";
import { fmt, seconds } from "./format.js";
import { mount } from "./plot.js";
import { buildForm, clearErrors, deref, helpOf, pick, requestOf, resolve, showErrors, unitOf } from "./schema.js";

/** The views: their form, the route the form posts to, and how the form is laid out. */
const VIEWS = {
  tune: { form: "tune", route: "/v1/tune", primary: ["kc", "scheme"], sections: [{ title: "Advanced options", fields: "rest" }] },
  check: { form: "analyze", route: "/v1/analyze", primary: ["kc", "scheme", "gains"], sections: [{ title: "Advanced options", fields: "rest" }] },
  sweep: { form: "sweep", route: "/v1/sweeps", primary: ["kc", "scheme"], sections: [{ title: "Advanced options", fields: "rest" }] },
  approach: {
    form: "simulate",
    route: "/v1/simulate",
    primary: ["kc", "scheme", "gains"],
    sections: [
      { title: "Experiment", fields: ["experiment"] },
      { title: "Advanced options", fields: "rest" },
    ],
  },
};
/** Views whose link runs them on opening (cheap and side-effect free; a sweep is not). */
const RUN_ON_OPEN = new Set(["tune", "check", "approach"]);
const POLL_MS = 250;

let doc = null; // the published schema
let defaults = {}; // GET /v1/defaults
const state = new Map(); // field path -> text, shared by the views and kept in the URL
let view = "tune";
let jobId = null;
let pairShown = false; // the Approach–retract view shows the Check view's destabilizing pair
let syncing = false;

// -- schema helpers ------------------------------------------------------------------------------
function requestSchema(route) {
  const ref = doc.paths?.[route]?.post?.requestBody?.content?.["application/json"]?.schema?.$ref;
  return ref ? ref.split("/").pop() : null;
}

function resultSchema(route, method = "post") {
  const ok = doc.paths?.[route]?.[method]?.responses;
  const content = ok && (ok["200"] || ok["202"])?.content;
  const ref = content?.["application/json"]?.schema?.$ref;
  return ref ? deref(doc, doc.components.schemas[ref.split("/").pop()]) : { properties: {} };
}

function propertyOf(node, key) {
  return resolve(doc, (node.properties || {})[key] || {}).node;
}

const has = (route) => Boolean(doc.paths && doc.paths[route]);

// -- URL and shared inputs ----------------------------------------------------------------------
function saveUrl() {
  const params = new URLSearchParams();
  params.set("view", view);
  for (const [k, v] of state) if (v !== "") params.set(k, v);
  if (view === "sweep" && jobId) params.set("job", jobId);
  if (view === "approach" && pairShown) params.set("pair", "1");
  history.replaceState(null, "", `${location.pathname}?${params}`);
}

function textOf(input) {
  if (input.type === "checkbox") return input.checked ? "1" : "";
  return input.value.trim();
}

function apply(input, text) {
  if (input.type === "checkbox") {
    const on = text === "1" || text === "true";
    if (input.checked !== on) {
      input.checked = on;
      input.dispatchEvent(new Event("change", { bubbles: true }));
    }
  } else if (input.tagName === "SELECT") {
    if ([...input.options].some((o) => o.value === text)) {
      input.value = text;
      input.dispatchEvent(new Event("change", { bubbles: true }));
    }
  } else {
    input.value = text;
  }
}

function setField(name, text, except) {
  if (text === "") state.delete(name);
  else state.set(name, text);
  syncing = true;
  try {
    for (const input of document.querySelectorAll(`form.request [name="${CSS.escape(name)}"]`)) {
      if (input !== except) apply(input, text);
    }
  } finally {
    syncing = false;
  }
}

function onEdit(event) {
  const input = event.target;
  if (syncing || !input.name || !input.closest("form.request")) return;
  setField(input.name, textOf(input), input);
  saveUrl();
}

function flatten(obj, prefix = "", out = []) {
  for (const [k, v] of Object.entries(obj)) {
    const path = prefix ? `${prefix}.${k}` : k;
    if (v && typeof v === "object" && !Array.isArray(v)) {
      out.push([path, "1"]); // a group given: its toggle, if it has one, is on
      flatten(v, path, out);
    } else out.push([path, Array.isArray(v) ? v.join(", ") : String(v)]);
  }
  return out;
}

// -- status, errors, copy ---------------------------------------------------------------------------
function status(form, text) {
  $(".status", form).textContent = text;
}

function fail(form, err) {
  if (!(err instanceof ApiProblem)) {
    status(form, `Failed: ${err && err.message ? err.message : err}`);
    return;
  }
  const first = showErrors(form, err.problem);
  status(form, `Not done: ${err.problem.title || "error"} (HTTP ${err.status || "—"}).`);
  if (err.status === 401) {
    $("#auth-status").textContent = "This service needs its API key: enter it here, then try again.";
    $("#api-key").setAttribute("aria-invalid", "true");
    $("#api-key").focus();
  } else if (first && first.focus) {
    if (first.matches("input, select")) first.focus();
  }
}

async function copyText(text, button) {
  let ok = false;
  try {
    if (navigator.clipboard && window.isSecureContext) {
      await navigator.clipboard.writeText(text);
      ok = true;
    }
  } catch {
    ok = false;
  }
  if (!ok) {
    // Plain http on a lab network is not a secure context: the older way still copies.
    const area = el("textarea", { readonly: true, class: "offscreen" });
    area.value = text;
    document.body.append(area);
    area.select();
    try {
      ok = document.execCommand("copy");
    } catch {
      ok = false;
    }
    area.remove();
  }
  const note = button.nextElementSibling?.classList.contains("copied") ? button.nextElementSibling : null;
  const msg = ok ? "Copied." : "Could not copy: select the text and copy it.";
  if (note) note.textContent = msg;
  else button.after(el("span", { class: "copied", role: "status", text: msg }));
}

function copyButton(label, text, field) {
  const b = el("button", { type: "button", class: "copy", "data-copy": field, text: label });
  b.addEventListener("click", () => copyText(typeof text === "function" ? text() : text, b));
  return b;
}

// -- result tables ---------------------------------------------------------------------------
function complexList(v) {
  return v.map(([re, im]) => (Math.abs(im) > 0 ? `${fmt(re)} ${im < 0 ? "−" : "+"} ${fmt(Math.abs(im))}j` : fmt(re))).join(", ");
}

function cellText(path, v) {
  if (path === "stability.certified") return v === null ? "—" : v ? "certified" : "not certified";
  if (typeof v === "boolean") return v ? "yes" : "no";
  if (v === null || v === undefined) return "—";
  if (Array.isArray(v)) {
    if (v.length && Array.isArray(v[0])) return complexList(v);
    if (v.length === 2 && v.every((x) => typeof x === "number")) return `${fmt(v[0])} – ${fmt(v[1])}`;
    return v.map((x) => (typeof x === "number" ? fmt(x) : String(x))).join(", ") || "none";
  }
  if (typeof v === "object") return v.summary || v.message || JSON.stringify(v);
  return typeof v === "number" ? fmt(v) : String(v);
}

/** A table of one result section, rows in the schema's order, each cell tagged with its path. */
function table(caption, obj, node, prefix) {
  const t = el("table", { class: "kv", "data-section": prefix });
  t.append(el("caption", { text: caption }));
  const body = el("tbody");
  const props = node.properties || {};
  const keys = Object.keys(props).filter((k) => obj && k in obj);
  for (const k of Object.keys(obj || {})) if (!keys.includes(k)) keys.push(k);
  for (const key of keys) {
    const v = obj[key];
    const sub = propertyOf(node, key);
    const path = prefix ? `${prefix}.${key}` : key;
    if (v && typeof v === "object" && !Array.isArray(v) && !v.summary && !v.message && sub.properties) {
      for (const [k2, v2] of Object.entries(v)) {
        const node2 = propertyOf(sub, k2);
        body.append(row(`${key}.${k2}`, `${path}.${k2}`, v2, node2));
      }
      continue;
    }
    body.append(row(key, path, v, sub));
  }
  t.append(body);
  return el("div", { class: "table-box" }, t);
}

function row(label, path, v, node) {
  const unit = unitOf(node.description);
  const th = el("th", { scope: "row", title: helpOf(node.description) || undefined });
  label.split(/(?<=[_.])/).forEach((part, i) => {
    if (i) th.append(el("wbr")); // long names break after "_" or "." only
    th.append(part);
  });
  const td = el("td", { "data-field": path, "data-value": typeof v === "object" ? JSON.stringify(v) : String(v), text: cellText(path, v) });
  if (path === "stability.certified" && v !== null) td.classList.add(v ? "good" : "bad");
  if (typeof v === "number" || typeof v === "boolean" || v === null || (Array.isArray(v) && v.length <= 2 && v.every((x) => typeof x === "number"))) {
    td.classList.add("num");
  }
  return el("tr", {}, th, td, el("td", { class: "unit", text: v === null ? "" : unit }));
}

function failingCondition(stability, curves) {
  const inBand = ["c1", "c2", "c3"].filter((c) => typeof stability[`${c}_min`] === "number" && stability[`${c}_min`] < 0);
  if (inBand.length) return inBand[0];
  const wc = stability.w_c;
  if (!curves || typeof wc !== "number") return null;
  // Above the band: the condition that is negative just after w_c on the plot's grid.
  const i = curves.w.findIndex((w) => w > wc);
  if (i < 0) return null;
  for (let j = i; j < Math.min(i + 5, curves.w.length); j++) {
    const neg = ["c1", "c2", "c3"].find((c) => typeof curves[c][j] === "number" && curves[c][j] < 0);
    if (neg) return neg;
  }
  return null;
}

function verdict(result) {
  const s = result.stability || {};
  const box = el("div", { class: "verdict", "data-field": "verdict" });
  const band = Array.isArray(s.band) ? `${fmt(s.band[0])}–${fmt(s.band[1])} rad/s` : "";
  if (result.status === "infeasible") {
    box.classList.add("bad");
    box.append(el("h3", { text: "Infeasible: no certified gains for this request" }));
  } else if (result.status === "error") {
    box.classList.add("bad");
    box.append(el("h3", { text: `Rejected: ${result.message || ""}` }));
  }
  if (result.dff && result.scheme === "dff") {
    const d = result.dff;
    const ok = Boolean(d.stable);
    if (result.status !== "infeasible") box.classList.add(ok ? "good" : "bad");
    const bound = d.r_max_sampled !== undefined ? d.r_max_sampled : d.r_max;
    box.append(
      el("p", {
        text: `DFF ${ok ? "stable" : "unstable"} (${(s.criterion || "Routh–Hurwitz").replace(/_/g, " ")}): R = Af/Ad = ${fmt(d.r)} ${ok ? "≤" : ">"} margin × bound = ${fmt(d.r_allowed)} (bound ${fmt(bound)}).`,
      }),
    );
  } else if (s.certified === true) {
    box.classList.add("good");
    box.append(el("h3", { text: "Certified" }));
    box.append(
      el("p", {
        text: `Llewellyn's conditions hold on the band ${band}${s.method ? ` (${s.method})` : ""}; ${typeof s.w_c === "number" ? `the first failure is at ω_c = ${fmt(s.w_c)} rad/s, above it.` : "none fails below π/Te."}`,
      }),
    );
  } else if (s.certified === false && result.gains) {
    box.classList.add("bad");
    box.append(el("h3", { text: "Not certified" }));
    const cond = failingCondition(s, null);
    box.append(
      el("p", {
        text: `${cond ? `${cond.toUpperCase()} < 0` : "A Llewellyn condition fails"}${typeof s.w_c === "number" ? ` from ω_c = ${fmt(s.w_c)} rad/s` : ""}, inside the band ${band}: absolute stability is not guaranteed.`,
      }),
    );
  }
  if (s.robust) box.append(robustVerdict(s.robust, result.transparency));
  const dg = result.diagnosis;
  if (dg) {
    if (dg.message) box.append(el("p", { class: "diagnosis", "data-field": "diagnosis.message", text: dg.message }));
    if (dg.relax && dg.relax.length) {
      box.append(el("p", { text: "What to relax:" }));
      box.append(el("ul", { "data-field": "diagnosis.relax" }, ...dg.relax.map((r) => el("li", { text: r }))));
    }
    if (dg.conflicts && dg.conflicts.length) {
      box.append(el("p", { "data-field": "diagnosis.conflicts", text: `In conflict: ${dg.conflicts.join(", ")}.` }));
    }
  }
  if (result.choice) {
    const c = result.choice;
    box.append(el("p", { "data-field": "choice", text: c.reason || c.message || `auto chose ${c.scheme || result.scheme}` }));
  }
  return box;
}

/** The robust certificate (stability.robust) in words: proven on the box, or the plant and ω
 * where a condition fails, and what the robust tuning cost against the nominal one. */
function robustVerdict(r, tr) {
  const cls = r.certified === true ? "good" : r.certified === false ? "bad" : "undecided";
  const div = el("div", { class: `robust ${cls}`, "data-field": "verdict.robust", "data-value": String(r.certified) });
  const title =
    r.certified === true
      ? "Robust: certified for every plant of the box"
      : r.certified === false
        ? "Not robust: a plant of the box fails"
        : "Robust certificate undecided within its budget";
  div.append(el("h4", { text: title }));
  const c = r.counterexample;
  if (c) {
    div.append(
      el("p", {
        "data-field": "verdict.robust.counterexample",
        "data-value": JSON.stringify(c),
        text: `C${c.condition} = ${fmt(c.value)} at ω = ${fmt(c.w)} rad/s for Mv = ${fmt(c.mv)} kg, Bv = ${fmt(c.bv)} N·s/m, Te = ${fmt(c.te)} s (confirmed by that plant's exact certificate).`,
      }),
    );
  } else if (r.certified === true) {
    div.append(el("p", { text: `Proven for every plant of the box and every ω of the band (${r.boxes} boxes of the branch and bound).` }));
  }
  if (tr && typeof tr.robustness_cost === "number") {
    const by = tr.robustness_driver ? `, driven by the interval of ${tr.robustness_driver}` : "";
    div.append(
      el("p", {
        "data-field": "verdict.robustness_cost",
        "data-value": String(tr.robustness_cost),
        text: `The robust tuning's objective is ${fmt(tr.robustness_cost)} times the nominal tuning's${by}.`,
      }),
    );
  }
  return div;
}

// -- the destabilizing pair ------------------------------------------------------------------------
/** How long the pair's run lasts: until the pole's envelope has grown by e^GROWTH_E_FOLDS
 * (visible, far from the simulator's divergence limits), at least MIN_CYCLES periods of its
 * oscillation and MIN_SAMPLES samples, at most MAX_SAMPLES samples (the service's limit is
 * larger). */
const GROWTH_E_FOLDS = 10;
const MIN_CYCLES = 5;
const MIN_SAMPLES = 50;
const MAX_SAMPLES = 20_000;
/** The step of force on the handle that starts the motion (N), Destabilizing.experiment's. */
const PAIR_PUSH_FORCE = 1e-3;

function pairDuration(d) {
  const te = d.plant.te;
  const p = d.pole || {};
  let t = MIN_SAMPLES * te;
  if (p.growth_rate > 0) t = Math.max(t, GROWTH_E_FOLDS / p.growth_rate);
  if (p.frequency > 0) t = Math.max(t, MIN_CYCLES / p.frequency);
  return Math.min(Math.ceil(t / te) * te, MAX_SAMPLES * te);
}

/** simulate's experiment that runs the pair as the certificate's loop models it (the page's
 * copy of bilatune.sim.destabilize.pair_experiment: force-driven, in contact from the start,
 * linear law with the sample behind the cantilever, no saturation). */
function pairExperiment(d) {
  const e = d.environment;
  return {
    duration: pairDuration(d),
    gap: 0.0,
    saturation: null,
    hand: d.hand ? { held: true, mass: d.hand.mass, damping: d.hand.damping, stiffness: d.hand.stiffness } : { held: false },
    operator: { mode: "force", push_force: PAIR_PUSH_FORCE },
    interaction: { law: "linear", sample_mass: e.mass, sample_damping: e.damping, sample_stiffness: e.stiffness },
  };
}

/** The simulate request of the pair: the same request (band, operator damping...), the gains and
 * scaling that were checked, the pair's plant (the box's plant when the robust certificate
 * failed; one plant, so no uncertainty) and the pair's experiment. */
function pairRequest(d, request, result) {
  const body = {
    ...request,
    scheme: "fp",
    kc: result.kc,
    gains: { ...result.gains },
    plant: { ...(request.plant || {}), ...d.plant },
    experiment: pairExperiment(d),
  };
  if (result.scaling) body.scaling = { af: result.scaling.af, ad: result.scaling.ad };
  delete body.uncertainty;
  return pick(doc, requestSchema(VIEWS.approach.route), body);
}

function plantText(p) {
  const delay = p.delay ? `, delay ${p.delay} sample${p.delay > 1 ? "s" : ""}` : "";
  return `Mv = ${fmt(p.mv)} kg, Bv = ${fmt(p.bv)} N·s/m, Te = ${fmt(p.te)} s${delay}`;
}

function poleText(p) {
  return `|z| = ${fmt(p.modulus)}: grows at ${fmt(p.growth_rate)} 1/s (e-folds every ${fmt(1 / p.growth_rate)} s), oscillating at ${fmt(p.frequency)} Hz`;
}

/** stability.destabilizing: the passive hand and sample that make the coupling grow, its pole,
 * and a button that runs them in the Approach–retract view. */
function destabilizingPanel(d, request, result, node) {
  const div = el("section", { class: `destabilizing${d.found ? " found" : ""}`, "data-field": "stability.destabilizing", "data-value": String(d.found) });
  if (!d.found) {
    div.append(el("h3", { text: "No destabilizing pair" }));
    div.append(el("p", { "data-field": "stability.destabilizing.reason", text: d.reason }));
    return div;
  }
  div.append(el("h3", { text: "A passive hand and sample that make it grow" }));
  const where = d.in_band === true ? "inside the band" : d.in_band === false ? "above the band" : "";
  div.append(
    el("p", {
      "data-field": "stability.destabilizing.summary",
      text: `Built where ${String(d.condition || "a condition").toUpperCase()} < 0, at ω = ${fmt(d.w)} rad/s${where ? `, ${where}` : ""}, on the plant ${plantText(d.plant)}${result.stability?.robust?.certified === false ? " (the box's, where the robust certificate fails)" : ""}. The loop's pole: ${poleText(d.pole)}.`,
    }),
  );
  if (result.gains && d.environment && has(VIEWS.approach.route)) {
    const button = el("button", { type: "button", class: "secondary", "data-action": "simulate-pair", text: "Simulate it" });
    button.addEventListener("click", () => simulatePair(d, pairRequest(d, request, result), button));
    div.append(el("div", { class: "copy-row" }, button, el("span", { class: "hint", text: "in the Approach–retract view, with these gains and this plant" })));
  }
  div.append(el("p", { class: "reason", "data-field": "stability.destabilizing.reason", text: d.reason }));
  const grid = el("div", { class: "tables" });
  const prefix = "stability.destabilizing";
  if (d.hand) grid.append(table("The hand on the handle", d.hand, propertyOf(node, "hand"), `${prefix}.hand`));
  else grid.append(el("div", { class: "table-box" }, el("p", { "data-field": `${prefix}.hand`, text: "No hand: the handle is free." })));
  grid.append(table("The sample behind the cantilever", d.environment, propertyOf(node, "environment"), `${prefix}.environment`));
  const shown = Object.fromEntries(["modulus", "growth_rate", "frequency"].map((k) => [k, d.pole[k]]));
  grid.append(table("The growing pole", shown, propertyOf(node, "pole"), `${prefix}.pole`));
  const built = Object.fromEntries(["condition", "w", "in_band"].map((k) => [k, d[k]]));
  grid.append(table("Where it was built", built, node, prefix));
  if (d.plant) grid.append(table("The plant of the loop", d.plant, propertyOf(node, "plant"), `${prefix}.plant`));
  div.append(grid);
  return div;
}

/** Run the pair in the Approach–retract view, with what the pole predicts beside what ran. */
async function simulatePair(d, body, button) {
  const form = $(`#${VIEWS.approach.form}`);
  const out = $("#approach-output");
  const token = (tokens.approach = (tokens.approach || 0) + 1);
  button.disabled = true;
  showView("approach");
  clearErrors(form);
  status(form, "Simulating the destabilizing pair…");
  try {
    const result = await call("POST", VIEWS.approach.route, { body });
    if (token !== tokens.approach) return;
    renderApproach(out, body, result);
    const source = $('[data-field="gains_source"]', out);
    if (source) source.textContent = "Gains: those the certificate checked.";
    out.prepend(pairNote(d, body, result));
    pairShown = true;
    saveUrl();
    if (window.matchMedia("(max-width: 860px)").matches) out.scrollIntoView({ block: "start" });
    status(form, "Done: the destabilizing pair (its request is in the output, not in this form).");
  } catch (err) {
    if (token !== tokens.approach) return;
    fail(form, err);
  } finally {
    button.disabled = false;
  }
}

/** A link to a pair's run: check the gains the link holds, then run their pair (the pair is
 * the service's answer to that request, so the link needs no more than the Check view's). */
async function pairFromLink() {
  const form = $(`#${VIEWS.check.form}`);
  const request = requestOf(form);
  status($(`#${VIEWS.approach.form}`), "Checking the gains of the link…");
  try {
    const result = await call("POST", VIEWS.check.route, { body: request });
    renderResult($("#check-output"), VIEWS.check.route, request, result, { given: true });
    const d = result.stability?.destabilizing;
    const button = $('#check-output button[data-action="simulate-pair"]');
    if (d && d.found && button) await simulatePair(d, pairRequest(d, request, result), button);
    else status($(`#${VIEWS.approach.form}`), `No destabilizing pair for these gains${d ? `: ${d.reason}` : " (certified)"}.`);
  } catch (err) {
    fail($(`#${VIEWS.approach.form}`), err);
  }
}

function pairNote(d, body, result) {
  const box = el("div", { class: "pair-note", "data-field": "pair" });
  box.append(el("h3", { text: "The destabilizing pair from the certificate" }));
  const hand = d.hand ? `a hand of ${fmt(d.hand.mass)} kg, ${fmt(d.hand.damping)} N·s/m, ${fmt(d.hand.stiffness)} N/m` : "no hand";
  const e = d.environment;
  box.append(
    el("p", {
      text: `${hand[0].toUpperCase()}${hand.slice(1)}; a sample of ${fmt(e.mass)} kg, ${fmt(e.damping)} N·s/m, ${fmt(e.stiffness)} N/m behind the cantilever; pushed by ${fmt(body.experiment.operator.push_force)} N, in contact from the start, no saturation, for ${fmt(body.experiment.duration)} s.`,
    }),
  );
  box.append(el("p", { "data-field": "pair.predicted", "data-value": String(d.pole.growth_rate), text: `The pole predicts: ${poleText(d.pole)}.` }));
  const osc = result.verdict?.oscillation;
  if (osc) {
    box.append(
      el("p", {
        "data-field": "pair.measured",
        "data-value": String(osc.growth_rate),
        text: `The simulation measured: ${fmt(osc.growth_rate)} 1/s at ${fmt(osc.frequency)} Hz (relative difference ${fmt(Math.abs(osc.growth_rate / d.pole.growth_rate - 1))}).`,
      }),
    );
  }
  const json = JSON.stringify(body, null, 2);
  box.append(el("div", { class: "copy-row" }, copyButton("Copy the request (JSON)", json, "pair.request")));
  return box;
}

// -- plots ---------------------------------------------------------------------------------------------
function figure(caption) {
  const holder = el("div", { class: "chart-box" });
  const cap = el("figcaption", { text: caption });
  return { fig: el("figure", { class: "plot" }, holder, cap), holder, cap };
}

function llewellynChart(d, stability) {
  const wc = typeof d.w_c === "number" ? d.w_c : null;
  const cond = failingCondition(stability || { w_c: wc }, d);
  const units = d.units || {};
  const { fig, holder, cap } = figure("");
  fig.dataset.plot = "llewellyn";
  const panels = ["c1", "c2", "c3"].map((name) => ({
    name,
    ylabel: `${name.toUpperCase()} (${units[name] || ""})`,
    zero: true,
    series: [{ y: d[name], cls: name === cond ? "s3" : "s0", negative: true, name }],
    marks:
      name === cond && wc !== null
        ? [{ x: wc, y: 0, label: `${name.toUpperCase()} < 0 from here`, cls: "fail", data: { mark: "failure", condition: name } }]
        : [],
  }));
  mount(holder, {
    title: "Llewellyn's conditions (all ≥ 0: absolutely stable)",
    xlabel: "ω (rad/s); shaded: the band",
    xlog: true,
    x: d.w,
    bands: d.band ? [{ x0: d.band[0], x1: d.band[1] }] : [],
    vlines: wc !== null ? [{ x: wc, label: `ω_c = ${fmt(wc)} rad/s`, cls: "fail", data: { mark: "w_c" } }] : [],
    panels,
    summary: `C1, C2, C3 against frequency; ${cond ? `${cond.toUpperCase()} becomes negative at ${fmt(wc)} rad/s` : "no condition fails on the axis"}`,
  });
  const inside = wc !== null && d.band && wc < d.band[1];
  cap.textContent =
    wc === null
      ? "No condition fails below π/Te."
      : `${cond ? `${cond.toUpperCase()} < 0` : "A condition fails"} from ω_c = ${fmt(wc)} rad/s, ${inside ? "inside the band: not certified" : "above the band: certified on it"}.`;
  return fig;
}

function bodeChart(d) {
  const { fig, holder, cap } = figure("Felt impedance Zop in contact and in free motion, against the ideal (Af/Ad)·Ze.");
  fig.dataset.plot = "bode";
  const unit = (d.units && d.units.mag) || "N·s/m";
  const series = [
    { y: d.contact.mag, label: "contact", cls: "s0" },
    { y: d.free.mag, label: "free motion", cls: "s1" },
    { y: d.ideal.mag, label: "ideal (Af/Ad)·Ze", cls: "s2", dash: "6 4" },
  ];
  const asym = d.asymptotes || {};
  if (asym.high) series.push({ y: asym.high.mag, label: "Mv·jω", cls: "s4", dash: "2 3" });
  mount(holder, {
    title: "Felt impedance",
    xlabel: "ω (rad/s); shaded: the band",
    xlog: true,
    x: d.w,
    bands: d.band ? [{ x0: d.band[0], x1: d.band[1] }] : [],
    panels: [
      { name: "mag", ylabel: `|Zop| (${unit})`, ylog: true, series },
      {
        name: "phase",
        ylabel: "phase (°)",
        series: [
          { y: d.contact.phase_deg, cls: "s0" },
          { y: d.free.phase_deg, cls: "s1" },
        ],
      },
    ],
    summary: "Magnitude and phase of the felt impedance against frequency",
  });
  return fig;
}

async function plotsFor(request, result, out) {
  const plots = el("div", { class: "plots" });
  out.append(plots);
  const wanted = [];
  const base = { ...request };
  delete base.points;
  delete base.gains;
  if (result.scheme === "fp" && result.gains && has("/v1/plots/llewellyn")) {
    wanted.push(["llewellyn", { ...base, scheme: "fp", gains: result.gains }]);
  }
  if (has("/v1/plots/bode") && (result.gains || (result.scheme === "dff" && result.dff && result.dff.stable))) {
    wanted.push(["bode", result.gains ? { ...base, scheme: "fp", gains: result.gains } : { ...base, scheme: "dff" }]);
  }
  if (!wanted.length) return;
  plots.append(el("p", { class: "loading", text: "Drawing the plots…" }));
  const got = await Promise.allSettled(
    wanted.map(([kind, body]) => call("POST", `/v1/plots/${kind}`, { body: pick(doc, requestSchema(`/v1/plots/${kind}`), body) })),
  );
  plots.replaceChildren();
  got.forEach((g, i) => {
    const kind = wanted[i][0];
    if (g.status === "rejected") {
      plots.append(el("p", { class: "form-error", text: `The ${kind} plot: ${g.reason.message}` }));
    } else if (kind === "llewellyn") plots.append(llewellynChart(g.value, result.stability));
    else plots.append(bodeChart(g.value));
  });
}

// -- the controller to embed ---------------------------------------------------------------------
function controllerPanel(request, result) {
  const details = el("details", { class: "controller" });
  details.append(el("summary", { text: "Controller to embed (JSON, C header)" }));
  const body = el("div");
  details.append(body);
  let loaded = false;
  details.addEventListener("toggle", async () => {
    if (!details.open || loaded) return;
    loaded = true;
    if (!has("/v1/export")) {
      body.append(el("p", { text: "This service has no POST /v1/export." }));
      return;
    }
    const req = { ...request, scheme: result.scheme };
    if (result.gains) req.gains = result.gains;
    else delete req.gains;
    const payload = pick(doc, requestSchema("/v1/export"), req);
    body.append(el("p", { class: "loading", text: "Exporting…" }));
    try {
      const [json, header] = await Promise.all([
        call("POST", "/v1/export", { body: payload, as: "text" }),
        call("POST", "/v1/export", { body: payload, accept: "text/x-c", as: "text" }),
      ]);
      const pretty = JSON.stringify(JSON.parse(json), null, 2);
      body.replaceChildren(
        el("div", { class: "copy-row" }, copyButton("Copy the controller (JSON)", pretty, "controller.json")),
        el("pre", { class: "code", "data-field": "controller.json", tabindex: "0" }, pretty),
        el("div", { class: "copy-row" }, copyButton("Copy the C header", header, "controller.h")),
        el("pre", { class: "code", "data-field": "controller.h", tabindex: "0" }, header),
      );
    } catch (err) {
      body.replaceChildren(el("p", { class: "form-error", text: `Export failed: ${err.message}` }));
    }
  });
  return details;
}

// -- Tune ----------------------------------------------------------------------------------------
function gainsActions(result) {
  const g = result.gains;
  const box = el("div", { class: "copy-row" });
  box.append(copyButton("Copy the gains", () => JSON.stringify(g), "gains"));
  const use = (target) => () => {
    for (const k of ["kfp", "bfp", "gn"]) setField(`gains.${k}`, String(g[k]));
    setField("kc", String(result.kc));
    showView(target);
    saveUrl();
    const form = $(`#${VIEWS[target].form}`);
    if (form) form.requestSubmit();
  };
  if (has(VIEWS.check.route)) box.append(el("button", { type: "button", class: "secondary", "data-action": "check", text: "Check these gains" }));
  if (has(VIEWS.approach.route)) box.append(el("button", { type: "button", class: "secondary", "data-action": "approach", text: "Approach–retract with them" }));
  box.querySelector('[data-action="check"]')?.addEventListener("click", use("check"));
  box.querySelector('[data-action="approach"]')?.addEventListener("click", use("approach"));
  return box;
}

function renderResult(out, route, request, result, { given = false } = {}) {
  const node = resultSchema(route);
  out.replaceChildren();
  out.append(verdict(result));
  const destab = result.stability?.destabilizing;
  if (destab) out.append(destabilizingPanel(destab, request, result, propertyOf(propertyOf(node, "stability"), "destabilizing")));
  const grid = el("div", { class: "tables" });
  if (result.gains) {
    const t = table(given ? "Gains (given)" : "Gains (certified)", result.gains, propertyOf(node, "gains"), "gains");
    if (!given) t.append(gainsActions(result));
    grid.append(t);
  }
  const top = Object.fromEntries(["scheme", "kc", "keq"].filter((k) => k in result).map((k) => [k, result[k]]));
  grid.append(table("Case", top, node, ""));
  if (result.scaling) grid.append(table("Scaling", result.scaling, propertyOf(node, "scaling"), "scaling"));
  if (result.stability) {
    // The destabilizing pair has its own panel above (a table row cannot hold its groups).
    const { destabilizing: _pair, ...certificate } = result.stability;
    grid.append(table("Certificate", certificate, propertyOf(node, "stability"), "stability"));
  }
  if (result.checks) grid.append(checksTable(result.checks, propertyOf(node, "checks")));
  if (result.limits) grid.append(table("Limits", result.limits, propertyOf(node, "limits"), "limits"));
  if (result.transparency) grid.append(table("Transparency", result.transparency, propertyOf(node, "transparency"), "transparency"));
  if (result.dff) {
    const t = table("DFF", result.dff, propertyOf(node, "dff"), "dff");
    t.classList.add("wide");
    grid.append(t);
  }
  if (result.active) {
    const box = el("div", { class: "table-box" });
    box.append(el("h3", { text: "Active constraints" }));
    box.append(
      result.active.length
        ? el("ul", { "data-field": "active", class: "tags" }, ...result.active.map((a) => el("li", { text: a })))
        : el("p", { "data-field": "active", text: "none" }),
    );
    grid.append(box);
  }
  out.append(grid);
  if (result.status !== "infeasible" && (result.gains || result.dff)) out.append(controllerPanel(request, result));
  if (result.solver) {
    const d = el("details", { class: "solver" }, el("summary", { text: "How it was solved" }));
    d.append(table("Solver", result.solver, propertyOf(node, "solver"), "solver"));
    out.append(d);
  }
  if (result.status !== "infeasible") plotsFor(request, result, out);
}

function checksTable(checks, node) {
  const t = el("table", { class: "checks", "data-section": "checks" });
  t.append(el("caption", { text: "Checks" }));
  t.append(el("thead", {}, el("tr", {}, ...["check", "value", "bound", ""].map((h) => el("th", { scope: "col", text: h })))));
  const body = el("tbody");
  for (const [name, c] of Object.entries(checks)) {
    const sub = propertyOf(node, name);
    body.append(
      el(
        "tr",
        { class: c.ok ? "" : "bad-row" },
        el("th", { scope: "row", title: helpOf(sub.description) || undefined, text: name }),
        el("td", { "data-field": `checks.${name}.value`, "data-value": String(c.value), class: "num", text: fmt(c.value) }),
        el("td", { "data-field": `checks.${name}.bound`, "data-value": String(c.bound), class: "num", text: fmt(c.bound) }),
        el("td", { "data-field": `checks.${name}.ok`, "data-value": String(c.ok), class: `num ${c.ok ? "good" : "bad"}`, text: c.ok ? "ok" : "FAILS" }),
      ),
    );
  }
  t.append(body);
  return el("div", { class: "table-box" }, t);
}

const tokens = {};

async function submit(viewName, event) {
  event.preventDefault();
  const spec = VIEWS[viewName];
  const form = $(`#${spec.form}`);
  const out = $(`#${viewName}-output`);
  const token = (tokens[viewName] = (tokens[viewName] || 0) + 1);
  clearErrors(form);
  const body = requestOf(form);
  if (viewName === "sweep") return startSweep(form, out, body);
  status(form, viewName === "approach" ? "Simulating…" : viewName === "check" ? "Checking…" : "Tuning…");
  try {
    const result = await call("POST", spec.route, { body });
    if (token !== tokens[viewName]) return;
    if (viewName === "approach") {
      pairShown = false;
      saveUrl();
      renderApproach(out, body, result);
    } else renderResult(out, spec.route, body, result, { given: viewName === "check" });
    // One column (a phone): the result is under the form, bring it into view.
    if (window.matchMedia("(max-width: 860px)").matches) out.scrollIntoView({ block: "start" });
    status(form, viewName === "approach" ? "Done." : `Done: ${result.status || "report"}.`);
  } catch (err) {
    if (token !== tokens[viewName]) return;
    fail(form, err);
  }
}

// -- Sweep (a job) -------------------------------------------------------------------------------------
let job = null; // {url, results, timer, status}

function sweepPanel(out) {
  let panel = $(".job", out);
  if (!panel) {
    panel = el(
      "div",
      { class: "job" },
      el("h3", {}, "Job ", el("span", { "data-field": "id" }), ": ", el("span", { "data-field": "status", text: "—" })),
      el("label", { for: "sweep-progress", text: "Progress" }),
      el("progress", { id: "sweep-progress", max: "100", value: "0" }),
      el("p", { "data-field": "progress", class: "progress-text" }),
      el("p", { "data-field": "summary" }),
      el("p", { "data-field": "message", hidden: true }),
      el("div", { class: "copy-row downloads" }),
      el("div", { class: "plots" }),
    );
    out.replaceChildren(panel);
  }
  return panel;
}

async function startSweep(form, out, body) {
  stopPolling();
  status(form, "Starting the job…");
  try {
    const response = await call("POST", VIEWS.sweep.route, { body, as: "response" });
    const desc = await response.json();
    const url = response.headers.get("Location") || desc.links.self;
    watch(url, desc);
    status(form, "Job started.");
  } catch (err) {
    fail(form, err);
  }
}

function stopPolling() {
  if (job && job.timer) clearTimeout(job.timer);
  if (job) job.timer = null;
}

function watch(url, desc) {
  const form = $("#sweep");
  const out = $("#sweep-output");
  job = { url, results: desc?.links?.results || `${url}/results`, timer: null, status: null };
  jobId = url.split("/").pop();
  saveUrl();
  const panel = sweepPanel(out);
  $(".downloads", panel).replaceChildren();
  $(".plots", panel).replaceChildren();
  $('[data-field="id"]', panel).textContent = jobId;
  const cancel = $(".cancel", form);
  cancel.onclick = async () => {
    cancel.disabled = true;
    try {
      // cancel keeps the job and what it finished (DELETE would remove both)
      await call("POST", desc?.links?.cancel || `${url}/cancel`);
    } catch (err) {
      fail(form, err);
    }
    poll();
  };
  if (desc) show(desc);
  poll();
}

function show(desc) {
  const panel = sweepPanel($("#sweep-output"));
  const p = desc.progress || {};
  const pct = p.total ? Math.floor((100 * p.done) / p.total) : 0;
  const bar = $("progress", panel);
  bar.value = pct;
  bar.setAttribute("aria-valuetext", `${pct} %`);
  $('[data-field="status"]', panel).textContent = desc.status;
  $('[data-field="status"]', panel).dataset.value = desc.status;
  const left = p.estimate === null || p.estimate === undefined ? "" : ` · ${seconds(p.estimate)} left`;
  const prog = $('[data-field="progress"]', panel);
  prog.textContent = `${p.done} of ${p.total} stiffnesses (${pct} %) · ${seconds(p.elapsed)} elapsed${desc.status === "running" ? left : ""}`;
  prog.dataset.value = String(pct);
  const s = desc.summary || {};
  $('[data-field="summary"]', panel).textContent = `${s.optimal || 0} optimal, ${s.infeasible || 0} infeasible, ${s.error || 0} rejected`;
  const msg = $('[data-field="message"]', panel);
  msg.hidden = !desc.message;
  msg.textContent = desc.message || "";
  const active = desc.status === "queued" || desc.status === "running";
  $("#sweep .cancel").disabled = !active;
}

async function poll() {
  if (!job) return;
  const current = job;
  try {
    const desc = await call("GET", current.url);
    if (job !== current) return;
    show(desc);
    current.status = desc.status;
    if (desc.status === "queued" || desc.status === "running") {
      current.timer = setTimeout(poll, POLL_MS);
    } else {
      status($("#sweep"), `The job is ${desc.status}.`);
      await finished(current, desc);
    }
  } catch (err) {
    if (job !== current) return;
    fail($("#sweep"), err);
  }
}

async function finished(current, desc) {
  const panel = sweepPanel($("#sweep-output"));
  const downloads = $(".downloads", panel);
  const csv = el("button", { type: "button", class: "secondary", "data-action": "csv", text: "Download the results (CSV)" });
  csv.addEventListener("click", async () => {
    try {
      const blob = await call("GET", current.results, { accept: "text/csv", as: "blob" });
      const href = URL.createObjectURL(blob);
      const a = el("a", { href, download: `sweep-${jobId}.csv`, class: "offscreen" });
      document.body.append(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(href), 60_000);
    } catch (err) {
      fail($("#sweep"), err);
    }
  });
  downloads.replaceChildren(csv);
  if (!desc.progress || !desc.progress.done) return;
  try {
    const text = await call("GET", current.results, { accept: "application/x-ndjson", as: "text" });
    const items = text.split("\n").filter((l) => l.trim()).map((l) => JSON.parse(l));
    if (job !== current) return;
    $(".plots", panel).replaceChildren(sweepChart(items));
  } catch (err) {
    fail($("#sweep"), err);
  }
}

function sweepChart(items) {
  const node = resultSchema(VIEWS.tune.route);
  const gains = propertyOf(node, "gains");
  const tr = propertyOf(node, "transparency");
  const unit = (n, k) => unitOf(propertyOf(n, k).description);
  const kc = items.map((r) => r.kc);
  const g = (k) => items.map((r) => (r.gains ? r.gains[k] : null));
  const t = (k) => items.map((r) => (r.transparency ? r.transparency[k] : null));
  const { fig, holder } = figure(`${items.length} results: tuned gains and transparency against kc.`);
  fig.dataset.plot = "sweep";
  mount(holder, {
    title: "Sweep",
    xlabel: "kc (N/m)",
    xlog: true,
    x: kc,
    panels: [
      {
        name: "gains",
        ylabel: "gains",
        ylog: true,
        series: [
          { y: g("kfp"), label: `Kfp (${unit(gains, "kfp")})`, cls: "s0" },
          { y: g("bfp"), label: `Bfp (${unit(gains, "bfp")})`, cls: "s1" },
          { y: g("gn"), label: `Gn (${unit(gains, "gn")})`, cls: "s2" },
        ],
      },
      { name: "ratio", ylabel: "stiffness ratio", series: [{ y: t("contact_stiffness_ratio"), label: "felt/ideal contact stiffness", cls: "s3" }] },
      {
        name: "damping",
        ylabel: unit(tr, "free_motion_damping"),
        ylog: true,
        series: [{ y: t("free_motion_damping"), label: "free-motion viscosity felt", cls: "s4" }],
      },
    ],
    summary: "Tuned gains and transparency against the cantilever stiffness",
  });
  return fig;
}

// -- Approach–retract ---------------------------------------------------------------------------------
function renderApproach(out, request, result) {
  const node = resultSchema(VIEWS.approach.route);
  out.replaceChildren();
  const v = result.verdict || {};
  const box = el("div", { class: `verdict ${v.bounded ? "good" : "bad"}`, "data-field": "verdict" });
  box.append(el("h3", { "data-field": "verdict.bounded", "data-value": String(v.bounded), text: v.bounded ? "Bounded" : "Not bounded" }));
  const osc = v.oscillation;
  const words = [];
  if (v.reason) words.push(`${v.reason[0].toUpperCase()}${v.reason.slice(1)}.`);
  else if (osc) words.push(`After contact it oscillates at ${fmt(osc.frequency)} Hz, ${osc.growth_rate > 0 ? "growing" : "decaying"}.`);
  if (osc && v.reason) words.push(`Amplitude ${fmt(osc.amplitude)} N.`);
  else if (osc) words.push(`Amplitude ${fmt(osc.amplitude)} N, growth rate ${fmt(osc.growth_rate)} 1/s.`);
  if (v.saturated) words.push("The force sent to the operator reached its saturation.");
  if (typeof v.diverged_at === "number") words.push(`It diverged at t = ${fmt(v.diverged_at)} s.`);
  box.append(el("p", { "data-field": "verdict.reason", text: words.join(" ") || "No oscillation after contact." }));
  if (result.gains_source) box.append(el("p", { "data-field": "gains_source", text: `Gains: ${result.gains_source === "tune" ? "those that Tune returns for this request" : `${result.gains_source} in the form`}.` }));
  out.append(box);
  const grid = el("div", { class: "tables" });
  if (result.gains) grid.append(table("Gains that ran", result.gains, propertyOf(node, "gains"), "gains"));
  if (result.scaling) grid.append(table("Scaling", result.scaling, propertyOf(node, "scaling"), "scaling"));
  const events = result.events || [];
  const et = el("table", { class: "events", "data-section": "events" });
  et.append(el("caption", { text: "Events" }));
  const evNode = resolve(doc, propertyOf(node, "events").items || {}).node;
  const cols = ["kind", "t", "force_tip", "force_felt"];
  et.append(
    el(
      "thead",
      {},
      el("tr", {}, ...cols.map((c) => {
        const u = unitOf(propertyOf(evNode, c).description);
        return el("th", { scope: "col", text: u ? `${c} (${u})` : c });
      })),
    ),
  );
  const tb = el("tbody");
  events.forEach((e, i) => tb.append(el("tr", {}, ...cols.map((c) => el("td", { "data-field": `events[${i}].${c}`, "data-value": String(e[c]), class: "num", text: cellText(c, e[c]) })))));
  if (!events.length) tb.append(el("tr", {}, el("td", { colspan: "4", text: "none" })));
  et.append(tb);
  grid.append(el("div", { class: "table-box wide" }, et));
  out.append(grid);
  const plots = el("div", { class: "plots" });
  const t = result.series.t;
  if (events.length && t.length) {
    // Around the events (the approach, contact and pull-off take a second or two of the run).
    const span = Math.max(events[events.length - 1].t - events[0].t, 0.2);
    const lo = Math.max(t[0], events[0].t - 0.3 * span);
    const hi = Math.min(t[t.length - 1], events[events.length - 1].t + 0.5 * span);
    plots.append(approachChart(result, [lo, hi], "around-events", "Around the events"));
  }
  plots.append(approachChart(result, null, "approach", "The whole run"));
  out.append(plots);
}

function approachChart(result, range, name, title) {
  const s = result.series;
  const af = result.scaling?.af ?? null;
  const afFe = s.af_fe || (af && s.fe ? s.fe.map((f) => (typeof f === "number" ? af * f : null)) : null);
  const caption = "Force felt by the operator Fm and the tip force amplified Af·Fe against time; events marked.";
  const { fig, holder } = figure(caption);
  fig.dataset.plot = name;
  const events = result.events || [];
  const marks = events.map((e) => ({ x: e.t, label: e.kind.replace("_", "-"), cls: `event ${e.kind}`, data: { event: e.kind } }));
  let x = s.t;
  let cut = (ys) => ys;
  if (range) {
    const i0 = Math.max(0, s.t.findIndex((v) => v >= range[0]));
    let i1 = s.t.findIndex((v) => v > range[1]);
    if (i1 < 0) i1 = s.t.length;
    x = s.t.slice(i0, i1);
    cut = (ys) => ys.slice(i0, i1);
  }
  const series = [{ y: cut(s.fm), label: "felt Fm", cls: "s0", name: "fm" }];
  if (afFe) series.push({ y: cut(afFe), label: "Af·Fe", cls: "s1", dash: "5 3", name: "af_fe" });
  const panels = [{ name: "force", ylabel: "force (N)", zero: true, series }];
  if (s.deflection) panels.push({ name: "deflection", ylabel: "deflection (m)", zero: true, series: [{ y: cut(s.deflection), label: "cantilever deflection", cls: "s2" }] });
  mount(holder, { title, xlabel: "t (s)", x, vlines: marks, panels, summary: `Force felt against time (${title.toLowerCase()})` });
  if (!range) {
    const list = el("ul", { class: "event-list" }, ...events.map((e) => el("li", { text: `${e.kind.replace("_", "-")} at ${fmt(e.t)} s: tip ${fmt(e.force_tip)} N, felt ${fmt(e.force_felt)} N` })));
    fig.append(list);
  }
  return fig;
}

// -- views, tabs ---------------------------------------------------------------------------------------
function showView(name, focus = false) {
  if (!VIEWS[name]) name = "tune";
  view = name;
  for (const tab of document.querySelectorAll('[role="tab"]')) {
    const on = tab.dataset.view === name;
    tab.setAttribute("aria-selected", String(on));
    tab.tabIndex = on ? 0 : -1;
    if (on && focus) tab.focus();
  }
  for (const [key] of Object.entries(VIEWS)) $(`#view-${key}`).hidden = key !== name;
  saveUrl();
}

function tabs() {
  const list = [...document.querySelectorAll('[role="tab"]')];
  list.forEach((tab, i) => {
    tab.addEventListener("click", () => showView(tab.dataset.view));
    tab.addEventListener("keydown", (e) => {
      const step = { ArrowRight: 1, ArrowLeft: -1, Home: -i, End: list.length - 1 - i }[e.key];
      if (step === undefined) return;
      e.preventDefault();
      showView(list[(i + step + list.length) % list.length].dataset.view, true);
    });
  });
}

function schemeRule(form) {
  // Gains are FP's: "dff (and auto) take none" (the requests' rules).
  const scheme = form.querySelector('[name="scheme"]');
  const gains = form.querySelector('fieldset[data-path="gains"]');
  if (!scheme || !gains) return;
  const sync = () => {
    gains.disabled = scheme.value !== "fp";
  };
  scheme.addEventListener("change", sync);
  sync();
}

function exampleButton(form, route) {
  const button = form.querySelector(".example");
  const name = requestSchema(route);
  const examples = (name && doc.components.schemas[name].examples) || [];
  const example = examples.reduce((best, e) => (!best || Object.keys(e).length > Object.keys(best).length ? e : best), null);
  if (!button || !example) return;
  button.hidden = false;
  button.addEventListener("click", () => {
    for (const input of form.querySelectorAll("[name]")) setField(input.name, "", null);
    for (const [path, text] of flatten(example)) if (form.querySelector(`[name="${CSS.escape(path)}"]`)) setField(path, text, null);
    saveUrl();
  });
}

function build() {
  for (const [name, spec] of Object.entries(VIEWS)) {
    const form = $(`#${spec.form}`);
    const fields = $(".form-fields", form);
    fields.replaceChildren();
    const request = requestSchema(spec.route);
    if (!request) {
      fields.append(el("p", { class: "unavailable", text: `This service does not offer ${spec.route} (an older version?).` }));
      form.querySelector('button[type="submit"]').disabled = true;
      continue;
    }
    buildForm(doc, form, request, { primary: spec.primary, sections: spec.sections, defaults });
    form.querySelector('button[type="submit"]').disabled = false;
    schemeRule(form);
    if (!form.dataset.wired) {
      form.dataset.wired = "1";
      form.addEventListener("submit", (e) => submit(name, e));
      form.addEventListener("input", onEdit);
      form.addEventListener("change", onEdit);
      exampleButton(form, spec.route);
    }
  }
  for (const [k, v] of state) setField(k, v, null);
}

async function loadDefaults() {
  try {
    defaults = await call("GET", "/v1/defaults");
    return true;
  } catch (err) {
    if (err instanceof ApiProblem && err.status === 401) {
      $("#auth-status").textContent = "This service needs its API key: enter it to see its defaults and use it.";
    } else {
      $("#auth-status").textContent = `Defaults not loaded: ${err.message}`;
    }
    return false;
  }
}

function auth() {
  const input = $("#api-key");
  input.value = apiKey();
  $("#auth").addEventListener("submit", async (e) => {
    e.preventDefault();
    setApiKey(input.value.trim());
    input.removeAttribute("aria-invalid");
    $("#auth-status").textContent = input.value ? "Key saved for this tab." : "No key.";
    if (doc && (await loadDefaults())) {
      build();
      $("#auth-status").textContent = input.value ? "Key saved for this tab; the service accepts it." : "No key needed.";
    }
  });
}

async function boot() {
  auth();
  tabs();
  document.addEventListener("click", (e) => {
    const a = e.target.closest("a[href^='#']");
    if (a && a.getAttribute("href") === "#main") $("#main").focus();
  });
  const params = new URLSearchParams(location.search);
  const wanted = params.get("view") || "tune";
  for (const [k, v] of params) if (!["view", "job", "pair"].includes(k)) state.set(k, v);
  try {
    doc = await loadSchema();
  } catch (err) {
    $("#boot").textContent = `Could not read the service's schema: ${err.message}`;
    return;
  }
  await loadDefaults();
  build();
  $("#boot").hidden = true;
  showView(wanted);
  document.body.dataset.ready = "1";
  const job = params.get("job");
  if (wanted === "sweep" && job && has(VIEWS.sweep.route)) watch(`${VIEWS.sweep.route}/${encodeURIComponent(job)}`, null);
  else if (wanted === "approach" && params.get("pair") === "1" && has(VIEWS.check.route)) pairFromLink();
  else if (RUN_ON_OPEN.has(wanted) && [...state.keys()].length && has(VIEWS[wanted].route)) {
    $(`#${VIEWS[wanted].form}`).requestSubmit();
  }
}

boot();
