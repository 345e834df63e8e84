// What every view of the dashboard shares: API access (errors in the API's shape), the
// session's API key, and building DOM from values (always as text, never as HTML).

export const KEY_STORAGE = "yarnfit.apiKey";

// ---------------------------------------------------------------- API access

export class ApiFailure extends Error {
  constructor(status, code, message, field) {
    super(message);
    Object.assign(this, { status, code, field });
  }
}

export async function failureOf(res) {
  let err = { code: `http_${res.status}`, message: `${res.status} ${res.statusText || "error"}` };
  try {
    const body = await res.json();
    if (body && body.error && body.error.message) err = body.error;
  } catch { /* not the API's JSON error body */ }
  return new ApiFailure(res.status, err.code, err.message, err.field ?? null);
}

export async function api(path, { method = "GET", body, json, key, signal } = {}) {
  const headers = { Accept: "application/json" };
  if (json !== undefined) { headers["Content-Type"] = "application/json"; body = JSON.stringify(json); }
  if (key) headers["X-API-Key"] = key;
  let res;
  try {
    res = await fetch(path, { method, body, headers, signal });
  } catch (e) {
    if (e.name === "AbortError") throw e;
    throw new ApiFailure(0, "network", `the service did not answer (${e.message})`, null);
  }
  if (!res.ok) throw await failureOf(res);
  return { status: res.status, data: res.status === 204 ? null : await res.json() };
}

export const getKey = () => sessionStorage.getItem(KEY_STORAGE) || "";
export const setKey = (k) => (k ? sessionStorage.setItem(KEY_STORAGE, k) : sessionStorage.removeItem(KEY_STORAGE));

// ---------------------------------------------------------------- DOM helpers

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "class") el.className = v;
    else if (v === true) el.setAttribute(k, "");
    else el.setAttribute(k, String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function errorText(err) {
  const where = err.field ? ` (field: ${err.field})` : "";
  return h("span", {}, h("strong", {}, err.code ? `${err.code}: ` : "Error: "), err.message + where);
}

export function inlineError(err) {
  return h("p", { class: "error inline", role: "alert" }, errorText(err));
}

export function fmt(v) {
  if (typeof v !== "number") return String(v);
  if (Number.isInteger(v)) return String(v);
  return String(Number(v.toPrecision(5)));
}

export const shortId = (id) => (id && id.length > 12 ? id.slice(0, 8) + "…" : id);

export const sleep = (ms, signal) => new Promise((resolve) => {
  const t = setTimeout(resolve, ms);
  signal.addEventListener("abort", () => { clearTimeout(t); resolve(); }, { once: true });
});

// The API key is asked for once and kept for this browser tab only (sessionStorage).
export function keyPanel(onChange) {
  const input = h("input", { id: "api-key", type: "password", autocomplete: "off", spellcheck: "false",
    value: getKey(), placeholder: "yf_…" });
  const status = h("span", { class: "hint", "aria-live": "polite" });
  const show = () => { status.textContent = getKey() ? "A key is set for this browser tab." : "No key set."; };
  show();
  return h("form", { class: "key", onsubmit: (e) => { e.preventDefault(); setKey(input.value.trim()); show(); onChange?.(); } },
    h("label", { for: "api-key" }, "API key (kept in this tab only)", input),
    h("button", { type: "submit" }, "Use key"),
    h("button", { type: "button", onclick: () => { input.value = ""; setKey(""); show(); onChange?.(); } }, "Forget"),
    status,
    h("p", { class: "hint" }, "Create one with ", h("code", {}, "yarnfit apikey create NAME"), "."));
}

export const yarnLink = (id, text) => h("a", { href: `#/yarns/${encodeURIComponent(id)}` }, text ?? shortId(id));
export const badge = (text, kind) => h("span", { class: `badge badge-${kind || text}` }, text);
