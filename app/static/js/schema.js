// Forms generated from the published schema (/openapi.json) and GET /v1/defaults.
//
// Each input is named by its field's dotted path in the contract (`kc`, `scaling.af`,
// `band.w_max`), the very name the API's errors use; labels, units, help and defaults come
// from the schema's descriptions and the service's defaults, never from this file.

import { el } from "./dom.js";
import { fmt } from "./format.js";

/** The schema node behind `$ref`s, with what the referring node says about it. */
export function deref(doc, node) {
  let seen = 0;
  while (node && node.$ref && seen++ < 20) {
    const name = node.$ref.split("/").pop();
    const { $ref, ...rest } = node;
    node = { ...doc.components.schemas[name], ...rest };
  }
  return node || {};
}

/**
 * A field's schema, resolved: {node, nullable}. `anyOf: [X, null]` is X and nullable; a
 * `oneOf` of a list and a group (the sweep's kc) is the group, since a form fills a grid.
 */
export function resolve(doc, node) {
  node = deref(doc, node);
  let nullable = false;
  for (const key of ["anyOf", "oneOf"]) {
    if (!node[key] || node.type) continue;
    const options = node[key].map((o) => deref(doc, o));
    nullable = nullable || options.some((o) => o.type === "null");
    const rest = options.filter((o) => o.type !== "null");
    const group = rest.find((o) => o.type === "object" || o.properties);
    const pick = group || rest[0] || {};
    const { [key]: _, ...outer } = node;
    node = { ...pick, ...outer, description: outer.description || pick.description };
  }
  return { node, nullable };
}

export function kindOf(node) {
  if (node.properties) return "group";
  if (node.enum) return "enum";
  if (node.type === "integer") return "integer";
  if (node.type === "number") return "number";
  if (node.type === "boolean") return "boolean";
  if (node.type === "array") return "list";
  return "text";
}

// A unit is SI symbols with prefixes, products, quotients and powers: "N·s/m", "m/(N·s)",
// "m²/(N·s)²", "rad/s"; parenthesised words ("(Force-Position)", "(null)") are not units.
const UNIT = /\(([^\s()]+(?:\([^\s()]*\)[^\s()]*)*)\)/g;
const ATOM = /^(?:[pnµumkMG]?(?:N|m|s|g|Pa|Hz|J|W|V|A|K|rad)|deg|°|1|dimensionless|count)$/;

function isUnit(text) {
  const atoms = text.split(/[·*/()^²³⁻¹0-9.-]+/).filter(Boolean);
  return atoms.length > 0 && atoms.every((a) => ATOM.test(a));
}

/** The unit a description states last, e.g. "(m/(N·s))"; "" for none or dimensionless. */
export function unitOf(description) {
  const found = [...(description || "").matchAll(UNIT)].map((m) => m[1]).filter(isUnit);
  const unit = found.length ? found[found.length - 1] : "";
  return unit === "dimensionless" || unit === "count" ? "" : unit;
}

/** The description without its unit's parentheses (the unit is shown beside the input). */
export function helpOf(description) {
  const text = (description || "").replace(UNIT, (m, u) => (isUnit(u) ? "" : m));
  return text.replace(/\s+([.;,])/g, "$1").replace(/\s{2,}/g, " ").trim();
}

function at(obj, path) {
  return path.split(".").reduce((o, k) => (o == null ? undefined : o[k]), obj);
}

function valueText(v) {
  if (Array.isArray(v)) return v.map(valueText).join(", ");
  if (typeof v === "number") return fmt(v);
  return String(v);
}

/**
 * One input (or select, or checkbox) for the field `path`, with its label, unit, help, the
 * default as placeholder and a slot for the API's error about it.
 */
function control(formId, path, node, { required, nullable, defaults }) {
  const kind = kindOf(node);
  const id = `${formId}--${path}`;
  const unit = unitOf(node.description);
  const fallback = at(defaults, path);
  const dflt = fallback !== undefined ? fallback : node.default;
  const key = path.split(".").pop();
  const helpId = `${id}--help`;
  const errId = `${id}--error`;
  const label = el("label", { for: id }, el("span", { class: "key", text: key }));
  if (unit) label.append(" ", el("span", { class: "unit", text: `(${unit})` }));

  let input;
  const common = {
    id,
    name: path,
    "data-kind": kind,
    "aria-describedby": helpId,
    required: required || undefined,
  };
  if (kind === "enum") {
    input = el("select", common);
    for (const option of node.enum) {
      input.append(el("option", { value: option, text: option, selected: option === dflt }));
    }
  } else if (kind === "boolean") {
    input = el("input", { ...common, type: "checkbox", checked: dflt === true });
  } else {
    let placeholder;
    if (required && node.examples) placeholder = `e.g. ${valueText(node.examples[0])}`;
    else if (dflt === null || (dflt === undefined && nullable)) placeholder = "not set";
    else if (dflt !== undefined) placeholder = valueText(dflt);
    input = el("input", {
      ...common,
      type: "text",
      inputmode: kind === "integer" ? "numeric" : kind === "text" ? undefined : "decimal",
      autocomplete: "off",
      spellcheck: "false",
      placeholder,
    });
  }

  const help = helpOf(node.description);
  let dfltText = "";
  if (dflt !== undefined && kind !== "enum") {
    dfltText = dflt === null ? " Default: not set." : ` Default: ${valueText(dflt)}${unit ? ` ${unit}` : ""}.`;
  } else if (kind === "enum" && dflt !== undefined) {
    dfltText = ` Default: ${dflt}.`;
  }
  if (required) dfltText += " Required.";
  const small = el("small", { id: helpId, class: "help", text: `${help}${dfltText}`.trim() });
  const error = el("p", { id: errId, class: "field-error", "data-error-for": path, hidden: true });
  const row = el("div", { class: `field field-${kind}`, "data-path": path });
  if (kind === "boolean") row.append(el("div", { class: "check" }, input, label), small, error);
  else row.append(label, input, small, error);
  return row;
}

/** A fieldset for the group `path` (nullable groups get a checkbox that turns them on). */
function group(doc, formId, path, node, opts) {
  const key = path.split(".").pop();
  const fs = el("fieldset", { class: "group", "data-path": path });
  const legend = el("legend", {}, el("span", { class: "key", text: key }));
  fs.append(legend);
  const help = helpOf(node.description);
  const helpId = `${formId}--${path}--help`;
  if (help) fs.append(el("small", { class: "help", id: helpId, text: help }));
  let toggle;
  if (opts.nullable) {
    const id = `${formId}--${path}`;
    toggle = el("input", {
      id,
      type: "checkbox",
      name: path,
      "data-kind": "toggle",
      "aria-describedby": helpId,
    });
    fs.append(el("div", { class: "check" }, toggle, el("label", { for: id, text: `Include ${key} (off: not set)` })));
    fs.append(el("p", { id: `${id}--error`, class: "field-error", "data-error-for": path, hidden: true }));
  }
  // A nullable group's fields sit in an inner fieldset, disabled (so not sent) while off.
  const body = el(toggle ? "fieldset" : "div", { class: toggle ? "group-fields group-inner" : "group-fields" });
  const required = new Set(node.required || []);
  for (const [name, child] of Object.entries(node.properties)) {
    const req = required.has(name) && !opts.nullable;
    body.append(field(doc, formId, `${path}.${name}`, child, { ...opts, required: req }));
  }
  fs.append(body);
  if (toggle) {
    const sync = () => {
      body.disabled = !toggle.checked;
      body.hidden = !toggle.checked;
    };
    toggle.addEventListener("change", sync);
    sync();
  }
  return fs;
}

export function field(doc, formId, path, schemaNode, opts) {
  const { node, nullable } = resolve(doc, schemaNode);
  if (kindOf(node) === "group") return group(doc, formId, path, node, { ...opts, nullable });
  return control(formId, path, node, { ...opts, nullable });
}

/**
 * Fill `form` with the fields of request schema `name`: `primary` first, then `sections`
 * ([{title, fields, open}]; a field list "rest" takes all the others) folded in <details>.
 */
export function buildForm(doc, form, name, { primary, sections = [], defaults = {} }) {
  const request = deref(doc, doc.components.schemas[name]);
  const required = new Set(request.required || []);
  const props = request.properties || {};
  const used = new Set();
  const make = (key) => {
    used.add(key);
    return field(doc, form.id, key, props[key], { required: required.has(key), defaults });
  };
  const head = form.querySelector(".form-fields") || form;
  for (const key of primary) if (props[key]) head.append(make(key));
  for (const section of sections) {
    const keys = section.fields === "rest" ? Object.keys(props).filter((k) => !used.has(k) && !primary.includes(k)) : section.fields;
    const present = keys.filter((k) => props[k] && !used.has(k));
    if (!present.length) continue;
    const details = el("details", { class: "section", open: section.open || undefined });
    details.append(el("summary", { text: section.title }));
    for (const key of present) details.append(make(key));
    head.append(details);
  }
  return form;
}

/** The value of one control for the request, or undefined when blank (the default). */
function controlValue(input) {
  const kind = input.dataset.kind;
  if (kind === "boolean") return input.checked;
  const text = input.value.trim();
  if (text === "") return undefined;
  if (kind === "enum" || kind === "text") return text;
  if (kind === "list") {
    return text.split(/[,\s]+/).filter(Boolean).map((t) => (Number.isFinite(Number(t)) ? Number(t) : t));
  }
  // Not a number: sent as typed, so that the service names the field and says why.
  const n = Number(text);
  return Number.isFinite(n) ? n : text;
}

function put(obj, path, value) {
  const keys = path.split(".");
  let o = obj;
  for (const k of keys.slice(0, -1)) {
    if (typeof o[k] !== "object" || o[k] === null) o[k] = {};
    o = o[k];
  }
  o[keys[keys.length - 1]] = value;
}

/** The request a form describes: only the fields the user filled (blank means default). */
export function requestOf(form) {
  const body = {};
  for (const input of form.querySelectorAll("[name]")) {
    if (input.matches(":disabled")) continue;
    if (input.dataset.kind === "toggle") {
      if (input.checked && at(body, input.name) === undefined) put(body, input.name, {});
      continue;
    }
    const value = controlValue(input);
    if (value === undefined) continue;
    put(body, input.name, value);
  }
  return body;
}

/** Keep only the fields that request schema `name` takes (a result's request for a plot). */
export function pick(doc, name, body) {
  const props = deref(doc, doc.components.schemas[name]).properties || {};
  return Object.fromEntries(Object.entries(body).filter(([k]) => k in props));
}

export function clearErrors(form) {
  for (const p of form.querySelectorAll(".field-error")) {
    p.hidden = true;
    p.textContent = "";
  }
  for (const i of form.querySelectorAll("[aria-invalid]")) i.removeAttribute("aria-invalid");
  const box = form.querySelector(".form-error");
  if (box) {
    box.hidden = true;
    box.textContent = "";
  }
}

/**
 * Show a problem's `errors` next to the fields they name (the nearest enclosing group when
 * the field itself has no input); the rest, and problems without `errors`, above the button.
 * Returns the first element that shows an error (to move the focus there).
 */
export function showErrors(form, problem) {
  clearErrors(form);
  const box = form.querySelector(".form-error");
  const general = [];
  let first = null;
  for (const e of problem.errors || []) {
    let path = String(e.field || "").replace(/\[\d+\]/g, "");
    let slot = null;
    while (path && !slot) {
      slot = form.querySelector(`.field-error[data-error-for="${CSS.escape(path)}"]`);
      if (!slot) {
        const fs = form.querySelector(`fieldset[data-path="${CSS.escape(path)}"]`);
        if (fs) {
          slot = fs.querySelector(":scope > .field-error");
          if (!slot) {
            slot = el("p", { class: "field-error", "data-error-for": path, hidden: true });
            fs.querySelector("legend").after(slot);
          }
        }
      }
      if (!slot) path = path.includes(".") ? path.slice(0, path.lastIndexOf(".")) : "";
    }
    if (!slot) {
      general.push(`${e.field}: ${e.reason}`);
      continue;
    }
    slot.textContent = slot.textContent ? `${slot.textContent} ${e.reason}` : e.reason;
    slot.hidden = false;
    for (let d = slot.closest("details"); d; d = d.parentElement.closest("details")) d.open = true;
    const input = form.querySelector(`[name="${CSS.escape(path)}"]`);
    if (input) {
      input.setAttribute("aria-invalid", "true");
      const ids = new Set((input.getAttribute("aria-describedby") || "").split(" ").filter(Boolean));
      ids.add(slot.id || (slot.id = `${form.id}--${path}--error`));
      input.setAttribute("aria-describedby", [...ids].join(" "));
    }
    first = first || input || slot;
  }
  if (!problem.errors || general.length) {
    const p = problem;
    const head = p.title && p.detail ? `${p.title}: ${p.detail}` : p.detail || p.title || "Error";
    box.textContent = general.length ? `${head} ${general.join("; ")}` : head;
    box.hidden = false;
    first = first || box;
  }
  return first;
}
