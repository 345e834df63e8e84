// The dashboard's pictures of yarns: Mitsuba thumbnails from the preview cache, the
// interactive 3D view with p(R) (Eq. 1) and the migration curve (Eq. 3) of POST /sketch,
// the editor (sliders, live view beside the parent, save as a derived yarn), the fit
// report as figures (Figs. 7 and 8, radial profiles) and the comparison of 2-4 yarns.

import { api, badge, failureOf, fmt, getKey, h, inlineError, keyPanel, sleep, yarnLink } from "./common.js";
import { PARAM_GROUPS, symbol } from "./params.js";
import { densityMap, linePlot, scatterPlot } from "./plots.js";

// The library's thumbnails: small and quick, so that a render queue of anonymous visitors
// stays short; rendered once by a worker and then served from the preview cache.
export const THUMB = { width: 128, height: 64, spp: 4, length: 0.5 };
export const previewUrl = (id, opts) => `/yarns/${encodeURIComponent(id)}/preview.png?${new URLSearchParams(opts)}`;

// Resolve once the preview at ``url`` is rendered (asking again after each Retry-After,
// also when the service asks to slow down); ``pending(state)`` hears every "queued" or
// "rendering". The session's key, if any, goes with the request.
export async function rendered(url, signal, pending) {
  const headers = getKey() ? { "X-API-Key": getKey() } : {};
  for (;;) {
    const res = await fetch(url, { signal, headers });
    if (res.status === 202 || res.status === 429) {
      const body = await res.json().catch(() => ({}));
      pending?.(body.state || "queued");
      await sleep(1000 * (Number(res.headers.get("Retry-After")) || body.retry_after || 2), signal);
      if (signal.aborted) throw new DOMException("view left", "AbortError");
      continue;
    }
    if (!res.ok) throw await failureOf(res);
    return url;
  }
}

// A thumbnail that starts rendering when it scrolls into view; a placeholder until then.
const thumbObserver = new IntersectionObserver((entries) => {
  for (const e of entries) if (e.isIntersecting) { thumbObserver.unobserve(e.target); e.target.start(); }
}, { rootMargin: "200px" });

export function thumbnail(yarn, signal, opts = THUMB) {
  const url = previewUrl(yarn.id, opts);
  const fig = h("figure", { class: "thumb", "data-state": "waiting" },
    h("div", { class: "placeholder", "aria-hidden": "true" }), h("span", { class: "sr-only" }, "Preview not rendered yet"));
  fig.start = () => {
    fig.dataset.state = "queued";
    rendered(url, signal, (state) => { fig.dataset.state = state; }).then(() => {
      const img = h("img", { src: url, width: opts.width, height: opts.height, alt: `Render of ${yarn.name}` });
      img.addEventListener("load", () => { fig.dataset.state = "ready"; }, { once: true });
      fig.replaceChildren(img);
    }, (e) => {
      if (e.name === "AbortError") return;
      fig.dataset.state = "failed";
      fig.replaceChildren(h("span", { class: "hint" }, "No preview: " + e.message));
    });
  };
  thumbObserver.observe(fig);
  signal.addEventListener("abort", () => thumbObserver.unobserve(fig), { once: true });
  return fig;
}


// ---------------------------------------------------------------- 3D view and plots

const SKETCH = { length: 0.5, max_vertices: 30000 };
const COMPARE_SKETCH = { length: 0.5, max_vertices: 15000 };

const sketchOf = (params, signal, opts = SKETCH) =>
  api("/sketch", { method: "POST", json: { params, ...opts }, signal }).then((r) => r.data);

// Colours of the vertex classes of /sketch: 0 regular fiber, 1 loop, 2 hair.
const CLASS_COLORS = ["#5b6f8f", "#e08a1e", "#c2185b"];
const CLASS_NAMES = ["regular fiber", "loop", "hair"];

// A 3D view in a new host element, disposed of when the page's view goes away; three.js
// is loaded by the first page that shows one (the library does not need it).
function viewer(signal, label, id) {
  const host = h("div", { class: "view3d", id });
  const ready = import("./view3d.js").then(({ createYarnView }) => {
    const v = createYarnView(host, label, CLASS_COLORS);
    signal.addEventListener("abort", () => v.dispose(), { once: true });
    return v;
  });
  ready.catch((e) => host.replaceChildren(h("p", { class: "hint" }, `No 3D view in this browser (${e.message}).`)));
  return {
    host,
    show: (s) => ready.then((v) => {
      v.show(s.fibers);
      host.dataset.drawn = String(s.fibers.offsets.length - 1);
    }, () => {}),
  };
}

function legend3d() {
  return h("ul", { class: "legend3d", "aria-label": "Colours of the 3D view" }, CLASS_NAMES.map((name, i) => {
    const swatch = document.createElementNS("http://www.w3.org/2000/svg", "svg");
    swatch.setAttribute("width", "14"); swatch.setAttribute("height", "14"); swatch.setAttribute("aria-hidden", "true");
    const r = document.createElementNS("http://www.w3.org/2000/svg", "rect");
    for (const [k, v] of Object.entries({ width: 14, height: 14, rx: 3, fill: CLASS_COLORS[i] })) r.setAttribute(k, v);
    swatch.append(r);
    return h("li", {}, swatch, h("span", {}, `${name}s`));
  }));
}

function shownNote(s) {
  const n = s.fibers.shown;
  const part = (k, total, what) => (n[k] < n[total] ? `${n[k]} of ${n[total]} ${what}` : `${n[k]} ${what}`);
  return `${part("regular", "regular_total", "regular fibers")}, ${part("hairs", "hairs_total", "hairs")}, ` +
    `${n.loops} loops in ${SKETCH.length} cm (${(s.fibers.positions.length / 3).toLocaleString()} vertices).`;
}

function figure(id, svg, caption) {
  return h("figure", { class: "figure", id }, svg, h("figcaption", { class: "hint" }, caption));
}

// The two curves of a parameter set, the parent's solid and the edit's dashed.
function curvePlots() {
  const density = h("div", { class: "figslot" });
  const migration = h("div", { class: "figslot" });
  function update(parent, edit) {
    const series = (key) => [{ ...parent[key], name: "this yarn" }, ...(edit ? [{ ...edit[key], name: "edited", dashed: true }] : [])]
      .map((c) => ({ x: c.x, y: c.y, name: c.name, dashed: c.dashed }));
    density.replaceChildren(figure("plot-density", linePlot({ title: "Fiber density p(R) (Eq. 1)", xlabel: "R / R_ply",
      ylabel: "p(R)", series: series("density") }), "Cross-sectional density of fiber centres, relative to the ply radius."));
    migration.replaceChildren(figure("plot-migration", linePlot({ title: "Fiber migration (Eq. 3)", xlabel: "fiber turns θ / 2π",
      ylabel: "R(θ) / R_i", series: series("migration") }), "A fiber's distance from its ply centre as it winds, relative to its R_i."));
  }
  return { density, migration, update };
}

// ---------------------------------------------------------------- editor

// What a designer changes, each with the symbol of Table 1; ".mean" edits a flyaway
// distribution's mean and keeps its spread.
const EDITS = [
  ["ply_pitch", "α_ply", "Ply twist pitch", "cm/turn"],
  ["fiber_pitch", "α", "Fiber twist pitch", "cm/turn"],
  ["ellipse_x", "e_X", "Ply ellipse, tangent semi-axis", "cm"],
  ["ellipse_y", "e_Y", "Ply ellipse, radial semi-axis", "cm"],
  ["migration_min", "R_min", "Migration, smallest radius", ""],
  ["migration_max", "R_max", "Migration, largest radius", ""],
  ["migration_frequency", "s", "Migration cycles per turn", ""],
  ["density_epsilon", "ε", "Density floor", ""],
  ["density_beta", "β", "Density fall-off", ""],
  ["loop_density", "ρ_loop", "Loops per cm per ply", "1/cm"],
  ["hair_density", "ρ_hair", "Hairs per cm per ply", "1/cm"],
  ["loop_max_radius.mean", "R^loop_max", "Loop peak radius (mean)", "cm"],
  ["hair_span_radius.mean", "R^hair_span", "Hair radial extent (mean)", "cm"],
  ["hair_span_z.mean", "z^hair_span", "Hair axial extent (mean)", "cm"],
];
const FIXED_RANGES = { density_epsilon: [0, 0.5] };
const SLIDER_STEPS = 300;

const valueAt = (params, path) => path.split(".").reduce((o, k) => o[k], params);
const fieldId = (path) => `e-${path.replace(".", "-")}`;

function withEdits(params, edits) {
  const out = structuredClone(params);
  for (const [path, v] of Object.entries(edits)) {
    const keys = path.split(".");
    let o = out;
    for (const k of keys.slice(0, -1)) o = o[k];
    o[keys.at(-1)] = v;
  }
  return out;
}

function rangeOf(path, v) {
  if (FIXED_RANGES[path]) return FIXED_RANGES[path];
  if (v > 0) return [0, 3 * v];
  if (v < 0) return [3 * v, 0];
  return [0, 1];
}

// The edit whose field an API error names ("params.ellipse_x", "set.hair_span_z.mean", "ellipse_x").
function editOf(field) {
  if (!field) return null;
  const f = field.replace(/^(params|set|scale)\./, "");
  return EDITS.find(([p]) => p === f) || EDITS.find(([p]) => p.split(".")[0] === f.split(".")[0]) || null;
}

function slider(path, sym, label, unit, value, onChange) {
  const id = fieldId(path);
  const [lo, hi] = rangeOf(path, value);
  const range = h("input", { id, type: "range", min: lo, max: hi, step: (hi - lo) / SLIDER_STEPS, value,
    "aria-describedby": `${id}-err` });
  const number = h("input", { id: `${id}-n`, type: "number", step: "any", value, "aria-describedby": `${id}-err` });
  const error = h("p", { class: "field-error", id: `${id}-err`, "aria-live": "polite" });
  range.addEventListener("input", () => { number.value = range.value; onChange(); });
  number.addEventListener("input", () => { range.value = number.value; onChange(); });
  const row = h("div", { class: "slider", "data-field": path },
    h("label", { for: id }, symbol(sym), " ", label, unit ? h("span", { class: "unit" }, ` (${unit})`) : null),
    range, h("label", { for: `${id}-n`, class: "sr-only" }, `${label}, exact value`), number, error);
  return { path, row, number, error, value: () => Number(number.value), reset: () => { range.value = value; number.value = value; } };
}

// The yarn page's 3D view, p(R) and migration plots and editor, side by side with the parent.
export function yarnVisuals(ctx, yarn) {
  const { signal } = ctx;
  const here = viewer(signal, `3D view of ${yarn.name}: regular fibers, loops and hairs`, "view-yarn");
  const edited = viewer(signal, `3D view of ${yarn.name} with the edits below`, "view-edit");
  const note = h("p", { class: "hint", id: "view-note" });
  const plots = curvePlots();
  const problem = h("div", { id: "edit-problem" });
  const sketches = { parent: null, edit: null };
  let timer = 0;
  let inflight = null;

  const sliders = EDITS.map(([path, sym, label, unit]) => slider(path, sym, label, unit, valueAt(yarn.params, path), schedule));
  const edits = () => Object.fromEntries(sliders.filter((s) => s.value() !== valueAt(yarn.params, s.path)).map((s) => [s.path, s.value()]));

  function clearErrors() {
    problem.replaceChildren();
    for (const s of sliders) { s.error.textContent = ""; s.number.removeAttribute("aria-invalid"); }
  }
  function showFailure(e, where = problem) {
    const edit = editOf(e.field);
    const s = edit && sliders.find((x) => x.path === edit[0]);
    if (s) { s.error.textContent = `${e.code}: ${e.message}`; s.number.setAttribute("aria-invalid", "true"); }
    else where.replaceChildren(inlineError(e));
  }

  function schedule() {
    clearTimeout(timer);
    timer = setTimeout(redraw, 120);
  }
  async function redraw() {
    inflight?.abort();
    inflight = new AbortController();
    const stop = () => inflight.abort();
    signal.addEventListener("abort", stop, { once: true });
    try {
      const s = await sketchOf(withEdits(yarn.params, edits()), inflight.signal);
      clearErrors();
      sketches.edit = s;
      edited.show(s);
      plots.update(sketches.parent, s);
    } catch (e) {
      if (e.name !== "AbortError") { clearErrors(); showFailure(e); }
    } finally {
      signal.removeEventListener("abort", stop);
    }
  }

  sketchOf(yarn.params, signal).then((s) => {
    sketches.parent = s;
    here.show(s);
    edited.show(s);
    note.textContent = shownNote(s);
    plots.update(s, null);
  }, (e) => { if (e.name !== "AbortError") problem.replaceChildren(inlineError(e)); });

  const name = h("input", { id: "d-name", type: "text", maxlength: "200", value: `${yarn.name} (edited)` });
  const save = h("button", { type: "submit", class: "primary", id: "d-save" }, "Save as derived yarn");
  const outcome = h("div", { id: "derive-outcome", "aria-live": "polite" });
  async function onSave(e) {
    e.preventDefault();
    clearErrors();
    outcome.replaceChildren();
    const changed = edits();
    const set = {};
    const params = withEdits(yarn.params, changed);
    for (const path of Object.keys(changed)) { const top = path.split(".")[0]; set[top] = params[top]; }
    save.disabled = true;
    try {
      const child = (await api(`/yarns/${encodeURIComponent(yarn.id)}/derive`, { method: "POST",
        json: { name: name.value.trim() || undefined, set }, key: getKey(), signal })).data;
      fetch(previewUrl(child.id, THUMB), { signal }).catch(() => {}); // queues its preview
      outcome.replaceChildren(h("p", { class: "success" }, "Saved as ", yarnLink(child.id, child.name),
        "; its preview is rendering and it is in the ", h("a", { href: "#/" }, "library"), "."));
    } catch (err) {
      if (err.name !== "AbortError") showFailure(err, outcome);
    } finally {
      save.disabled = false;
    }
  }
  const reset = h("button", { type: "button", onclick: () => { for (const s of sliders) s.reset(); schedule(); } }, "Reset");

  return h("section", { "aria-labelledby": "h-visual", class: "visual" },
    h("h2", { id: "h-visual" }, "3D view and editor"),
    h("p", { class: "hint" }, "Drag to orbit, scroll to zoom; with the view focused, arrow keys turn it and + / − zoom."),
    h("div", { class: "side-by-side" },
      h("div", {}, h("h3", {}, "This yarn"), here.host),
      h("div", {}, h("h3", {}, "Edited"), edited.host)),
    legend3d(), note,
    h("div", { class: "plots" }, plots.density, plots.migration),
    h("form", { class: "editor", onsubmit: onSave, "aria-labelledby": "h-edit" },
      h("h3", { id: "h-edit" }, "Edit"),
      h("div", { class: "sliders" }, sliders.map((s) => s.row)),
      problem,
      h("div", { class: "save" }, h("label", { for: "d-name" }, "Name of the derived yarn", name), save, reset),
      getKey() ? null : h("p", { class: "hint" }, "Saving needs an API key:"),
      outcome),
    getKey() ? null : keyPanel());
}

// ---------------------------------------------------------------- fit report

const CLASS_LABELS = ["regular", "flyaway", "alien"];

export function reportFigures(report) {
  const figs = [];
  const cs = report.untie?.cross_section;
  if (cs?.length) {
    figs.push(figure("fig-cross-section", densityMap({ title: "Stacked ply cross-section", points: cs }),
      `As the paper's Fig. 7: ${cs.length.toLocaleString()} fiber vertices in their ply's frame, in units of the fitted ellipse (dashed).`));
  }
  const sc = report.classify?.scatter;
  if (sc?.d_min?.length) {
    const groups = CLASS_LABELS.map((name, label) => {
      const idx = sc.label.flatMap((l, i) => (l === label ? [i] : []));
      return { name, x: idx.map((i) => sc.d_min[i]), y: idx.map((i) => sc.d_max[i]) };
    });
    figs.push(figure("fig-classification", scatterPlot({ title: "Fiber classification (Eq. 6)", xlabel: "d_min / R_ply",
      ylabel: "d_max / R_ply", groups }), "As the paper's Fig. 8: each fiber's nearest and farthest distance from its ply centre."));
  }
  const v = report.validation;
  if (v?.profile_measured) {
    const mid = v.profile_bins.slice(1).map((b, i) => (b + v.profile_bins[i]) / 2);
    figs.push(figure("fig-profile", linePlot({ title: "Radial profile", xlabel: "distance from the yarn axis (cm)",
      ylabel: "share of vertices", series: [{ x: mid, y: v.profile_measured, name: "measured" },
        { x: mid, y: v.profile_regenerated, name: "regenerated", dashed: true }] }),
      `Measured fibers against fibers regenerated from the fit (TV distance ${fmt(v.profile_tv_distance)}).`));
  }
  return h("div", { class: "plots report-figures" }, figs);
}

// ---------------------------------------------------------------- compare

const FIELDS = PARAM_GROUPS.flatMap((g) => g.rows);
const shownValue = (v) => (v && typeof v === "object" ? `${fmt(v.mean)} ± ${fmt(v.std)}` : fmt(v));

export async function compareView(ctx, query) {
  const main = document.getElementById("view");
  const ids = (query.get("ids") || "").split(",").filter(Boolean).slice(0, 4);
  main.replaceChildren(h("h1", {}, "Compare yarns"));
  if (ids.length < 2) {
    main.append(h("p", {}, "Pick two to four yarns in the ", h("a", { href: "#/" }, "library"), " to compare them."));
    return;
  }
  let yarns;
  try {
    yarns = await Promise.all(ids.map((id) => api(`/yarns/${encodeURIComponent(id)}`, { signal: ctx.signal }).then((r) => r.data)));
  } catch (e) {
    if (e.name !== "AbortError") main.append(inlineError(e));
    return;
  }
  const views = yarns.map((y, i) => viewer(ctx.signal, `3D view of ${y.name}`, `view-compare-${i}`));
  const differs = FIELDS.filter(([f]) => new Set(yarns.map((y) => JSON.stringify(y.params[f]))).size > 1);
  main.append(
    h("div", { class: `compare-grid n${yarns.length}` }, yarns.map((y, i) => h("section", { class: "compared", "data-id": y.id },
      h("h2", {}, yarnLink(y.id, y.name), " ", badge(y.source)), thumbnail(y, ctx.signal), views[i].host))),
    legend3d(),
    h("table", { class: "params compare" },
      h("caption", {}, `Parameters (${differs.length} of ${FIELDS.length} differ, highlighted)`),
      h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"), yarns.map((y) => h("th", { scope: "col", class: "num" }, y.name)))),
      h("tbody", {}, FIELDS.map(([f, sym, meaning]) => h("tr", { "data-field": f, class: differs.some(([d]) => d === f) ? "differs" : null },
        h("th", { scope: "row" }, symbol(sym), " ", h("span", { class: "hint" }, meaning),
          differs.some(([d]) => d === f) ? h("span", { class: "sr-only" }, " (differs)") : null),
        yarns.map((y) => h("td", { class: "num" }, shownValue(y.params[f]))))))));
  yarns.forEach((y, i) => sketchOf(y.params, ctx.signal, COMPARE_SKETCH).then((s) => views[i].show(s),
    (e) => { if (e.name !== "AbortError") views[i].host.append(inlineError(e)); }));
}
