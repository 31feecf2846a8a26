// Calls to the service's /v1 routes from the page: the API key, JSON in, problem+json out.
//
// The key lives in sessionStorage (this tab only, gone when it closes) and travels in the
// Authorization header, never in a URL.

const KEY = "bilatune.apiKey";

export function apiKey() {
  try {
    return sessionStorage.getItem(KEY) || "";
  } catch {
    return ""; // storage disabled: the key field still works for this page's life
  }
}

let memoryKey = "";

export function setApiKey(value) {
  memoryKey = value;
  try {
    if (value) sessionStorage.setItem(KEY, value);
    else sessionStorage.removeItem(KEY);
  } catch {
    // storage disabled: keep it in memory only
  }
}

function headers(accept, json) {
  const h = { Accept: accept };
  if (json) h["Content-Type"] = "application/json";
  const key = apiKey() || memoryKey;
  if (key) h.Authorization = `Bearer ${key}`;
  return h;
}

/** An answer of the service that is not a success: its problem details (RFC 9457). */
export class ApiProblem extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

async function problemOf(response) {
  const type = response.headers.get("content-type") || "";
  let body = null;
  if (type.includes("json")) {
    try {
      body = await response.json();
    } catch {
      body = null;
    }
  }
  if (!body || typeof body !== "object") {
    body = { title: response.statusText || "Error", detail: `HTTP ${response.status}` };
  }
  return new ApiProblem(response.status, body);
}

/**
 * One request. `body` (an object) is sent as JSON; the answer is parsed by `as`:
 * "json" (default), "text", "blob" or "response" (the Response itself, for streams and headers).
 * Errors throw ApiProblem (status 0 when the service cannot be reached).
 */
export async function call(method, path, { body, accept = "application/json", as = "json", signal } = {}) {
  let response;
  try {
    response = await fetch(path, {
      method,
      headers: headers(accept, body !== undefined),
      body: body === undefined ? undefined : JSON.stringify(body),
      signal,
      cache: "no-store",
    });
  } catch (err) {
    if (err && err.name === "AbortError") throw err;
    throw new ApiProblem(0, {
      title: "Service unreachable",
      detail: "The service did not answer (is it running? is the network up?).",
    });
  }
  if (!response.ok) throw await problemOf(response);
  if (as === "response") return response;
  if (as === "text") return response.text();
  if (as === "blob") return response.blob();
  if (response.status === 204) return null;
  return response.json();
}

/** The published schema (no key needed: it describes the contract, not data). */
export async function schema() {
  const response = await fetch("/openapi.json", { cache: "no-store" });
  if (!response.ok) throw await problemOf(response);
  return response.json();
}
