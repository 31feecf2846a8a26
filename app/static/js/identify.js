// "From records" on the Tune view: a CSV record (the haptic master, the stage or the cantilever's
// thermal noise) POSTed as it is to /v1/identify/{kind}; the fit drawn (SVG, the identify plot
// kind: /v1/plots/identify?record={kind}), the estimates with
// their 95 % intervals and the warnings listed, and "Use in tune" fills the tune form's plant
// fields (or kc) with what the record identified.

import { ApiProblem, apiKey } from "./api.js";
import { $ } from "./dom.js";

function headers(accept) {
  const h = { "Content-Type": "text/csv", Accept: accept };
  const key = apiKey();
  if (key) h.Authorization = `Bearer ${key}`;
  return h;
}

function fill(name, value) {
  for (const input of document.querySelectorAll(`form.request [name="${CSS.escape(name)}"]`)) {
    input.value = String(value);
    input.dispatchEvent(new Event("input", { bubbles: true }));
  }
}

function listOf(result) {
  const ul = document.createElement("ul");
  for (const [name, e] of Object.entries(result.estimates || {})) {
    if (!e) continue;
    const li = document.createElement("li");
    li.textContent = `${name}: ${e.value.toPrecision(5)} [${e.low.toPrecision(5)}, ${e.high.toPrecision(5)}]`;
    ul.append(li);
  }
  for (const w of result.warnings || []) {
    const li = document.createElement("li");
    li.className = "warning";
    li.textContent = `${w.code}: ${w.message}`;
    ul.append(li);
  }
  return ul;
}

async function identify(form) {
  const kind = form.elements.kind.value;
  const file = form.elements.record.files[0];
  const out = $("#records-output");
  const status = $(".status", form);
  out.replaceChildren();
  if (!file) {
    status.textContent = "Choose a CSV record first.";
    return;
  }
  status.textContent = "Identifying…";
  const text = await file.text();
  const path = `/v1/identify/${kind}`;
  try {
    const response = await fetch(path, {
      method: "POST",
      headers: headers("application/json"),
      body: text,
    });
    if (!response.ok) {
      const problem = await response.json().catch(() => ({ detail: `HTTP ${response.status}` }));
      const first = (problem.errors || [])[0];
      throw new ApiProblem(response.status, { ...problem, detail: first ? `${first.field}: ${first.reason}` : problem.detail });
    }
    const result = await response.json();
    const plot = await fetch(`/v1/plots/identify?record=${encodeURIComponent(kind)}`, {
      method: "POST",
      headers: headers("image/svg+xml"),
      body: text,
    });
    if (plot.ok) {
      const img = document.createElement("img");
      img.alt = `The ${kind} record against its identified model`;
      img.src = URL.createObjectURL(await plot.blob());
      img.className = "records-plot";
      out.append(img);
    }
    out.append(listOf(result));
    const use = document.createElement("button");
    use.type = "button";
    use.textContent = "Use in tune";
    use.addEventListener("click", () => {
      if (result.plant) for (const [k, v] of Object.entries(result.plant)) fill(`plant.${k}`, v);
      if (result.kc) fill("kc", result.kc.value);
      status.textContent = "The tune form now holds the identified values.";
    });
    out.append(use);
    status.textContent = `NRMSE ${result.fit.nrmse.toPrecision(3)} over ${result.fit.samples} samples.`;
  } catch (err) {
    status.textContent = err instanceof ApiProblem ? err.message : String(err);
  }
}

const form = $("#records");
if (form) {
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    identify(form);
  });
}
