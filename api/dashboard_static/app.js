// The yarnfit dashboard: a single page over the service's own HTTP API.
// Views (by URL hash): #/ library, #/yarns/ID yarn, #/compare?ids=A,B, #/jobs, #/jobs/ID, #/upload,
// #/textile?yarn=ID (a textile job).
// Every value from the API is put into the page as text (never as HTML).

import { ApiFailure, api, badge, checkKey, errorText, failureOf, fmt, getKey, h, inlineError, keyLabel, keyPanel, keyState, postForm, scrollBox, seconds, setKey, shortId, sleep, usableKey, yarnLink } from "./common.js";
import { intervalsTable, paramsTables, typesetText } from "./params.js";
import { textileView } from "./textile.js";
import { COMPARE_MAX, compareView, previewUrl, rendered, reportFigures, yarnVisuals, thumbnail } from "./visual.js";

const PAGE_SIZE = 25;
const POLL_MS = 1000;
const JOBS_POLL_MS = 2000;
const CHILD_SCAN_LIMIT = 1000; // yarns scanned for the children of a yarn (GET /yarns has no parent filter)
const GEOMETRY_FORMATS = ["bcc", "txt", "obj", "ply", "mitsuba", "usd", "usda"]; // core.export.FORMATS

const view = () => document.getElementById("view");

function showError(err) {
  const box = document.getElementById("error");
  if (!err) { box.hidden = true; box.replaceChildren(); return; }
  box.replaceChildren(errorText(err));
  box.hidden = false;
}

// The API's times are UTC; a time without a zone is read as UTC.
const when = (iso) => (iso ? new Date(/(Z|[+-]\d\d:?\d\d)$/i.test(iso) ? iso : iso + "Z").toLocaleString() : "—");
const jobLink = (id, text) => h("a", { href: `#/jobs/${encodeURIComponent(id)}` }, text ?? shortId(id));

// ---------------------------------------------------------------- library view

const yarnNames = new Map(); // id -> name, for parent links

async function nameOf(id, signal) {
  if (!yarnNames.has(id)) {
    try {
      yarnNames.set(id, (await api(`/yarns/${encodeURIComponent(id)}`, { signal })).data.name);
    } catch (e) {
      if (e.name === "AbortError") throw e;
      yarnNames.set(id, shortId(id));
    }
  }
  return yarnNames.get(id);
}

const PAGE_SIZES = [24, 48, 96];
const SORTS = [["-created", "Newest first"], ["created", "Oldest first"], ["name", "Name"], ["material", "Material"],
  ["plies", "Plies K"], ["fibers_per_ply", "Fibers per ply m"], ["-ply_pitch", "Ply twist pitch (high first)"],
  ["ply_pitch", "Ply twist pitch (low first)"], ["-hair_density", "Hairs per cm (high first)"],
  ["hair_density", "Hairs per cm (low first)"]];
// The range filters: the parameter, its label and the step of its fields.
const RANGES = [["plies", "K (plies)", "1"], ["fibers_per_ply", "m (fibers per ply)", "1"],
  ["ply_pitch", "α_ply (cm/turn)", "any"], ["hair_density", "ρ_hair (1/cm)", "any"]];
const TEXT_FILTERS = ["name", "material", "source"];
const RANGE_KEYS = RANGES.flatMap(([f]) => [`${f}_min`, `${f}_max`]);

// The library's state from the address: filters, sort, page, page size and the compare picks.
function libraryState(query) {
  const size = Number(query.get("size"));
  const state = { sort: SORTS.some(([k]) => k === query.get("sort")) ? query.get("sort") : "-created",
    size: PAGE_SIZES.includes(size) ? size : PAGE_SIZES[0], page: Math.max(1, Math.floor(Number(query.get("page"))) || 1),
    picks: [...new Set((query.get("pick") || "").split(",").filter(Boolean))] };
  for (const k of [...TEXT_FILTERS, ...RANGE_KEYS]) state[k] = (query.get(k) || "").trim();
  return state;
}

function libraryHash(state) {
  const q = new URLSearchParams();
  for (const k of [...TEXT_FILTERS, ...RANGE_KEYS]) if (state[k] !== "") q.set(k, state[k]);
  if (state.sort !== "-created") q.set("sort", state.sort);
  if (state.size !== PAGE_SIZES[0]) q.set("size", state.size);
  if (state.page > 1) q.set("page", state.page);
  if (state.picks.length) q.set("pick", state.picks.join(","));
  const s = q.toString();
  return s ? `#/?${s}` : "#/";
}

// The whole card is the link to the yarn (its name's link covers the card); the compare box sits above it.
function yarnCard(y, signal, picked, onPick) {
  const box = h("input", { type: "checkbox", id: `pick-${y.id}`, checked: picked.has(y.id),
    onchange: (e) => onPick(y.id, e.target.checked) });
  return h("li", { class: "card", "data-id": y.id, "data-source": y.source },
    thumbnail(y, signal),
    h("h2", { class: "card-name" }, yarnLink(y.id, y.name)),
    h("dl", { class: "card-meta" },
      h("dt", {}, "Material"), h("dd", { class: "material" }, y.material ?? "—"),
      h("dt", {}, "K × m"), h("dd", { class: "counts", "data-plies": y.params.plies, "data-m": y.params.fibers_per_ply },
        `${y.params.plies} × ${y.params.fibers_per_ply}`),
      h("dt", {}, "Source"), h("dd", { class: "source" }, badge(y.source)),
      y.parent_id ? [h("dt", {}, "Parent"), h("dd", { class: "parent" }, yarnLink(y.parent_id))] : null),
    h("label", { class: "pick", for: `pick-${y.id}` }, box, "Compare"));
}

// Page links: first, last and the pages around the current one.
function pageList(page, pages, hashOf) {
  const wanted = [...new Set([1, page - 2, page - 1, page, page + 1, page + 2, pages])]
    .filter((p) => p >= 1 && p <= pages).sort((a, b) => a - b);
  const items = [];
  wanted.forEach((p, i) => {
    if (i && p - wanted[i - 1] > 1) items.push(h("li", { class: "gap", "aria-hidden": "true" }, "…"));
    items.push(h("li", {}, p === page
      ? h("a", { "aria-current": "page", href: hashOf(p), "aria-label": `Page ${p}, current` }, String(p))
      : h("a", { href: hashOf(p), "aria-label": `Page ${p}` }, String(p))));
  });
  return h("nav", { class: "pages", "aria-label": "Pages of the library" }, h("ul", {}, items));
}

async function libraryView(ctx, query) {
  const state = libraryState(query);
  const input = (id, attrs) => h("input", { id, autocomplete: "off", ...attrs });
  const nameIn = input("f-name", { type: "search", name: "name", value: state.name });
  const materials = h("datalist", { id: "materials" });
  const materialIn = input("f-material", { type: "search", name: "material", value: state.material, list: "materials" });
  const sourceIn = h("select", { id: "f-source", name: "source" },
    ["", "preset", "fit", "created", "derived"].map((s) => h("option", { value: s, selected: s === state.source }, s || "any")));
  const sortIn = h("select", { id: "f-sort", name: "sort" },
    SORTS.map(([k, label]) => h("option", { value: k, selected: k === state.sort }, label)));
  const sizeIn = h("select", { id: "f-size", name: "size" },
    PAGE_SIZES.map((n) => h("option", { value: n, selected: n === state.size }, `${n} per page`)));
  const rangeIns = Object.fromEntries(RANGE_KEYS.map((k) => [k, input(`f-${k}`, { type: "number", name: k, step: "any",
    value: state[k], inputmode: "decimal", class: "range-bound" })]));
  for (const [f, , step] of RANGES) { rangeIns[`${f}_min`].step = step; rangeIns[`${f}_max`].step = step; }
  const cards = h("ul", { class: "cards library", "aria-label": "Yarns of the library" });
  const summary = h("p", { class: "summary", "aria-live": "polite" });
  const pager = h("div", { class: "pager" });
  const problem = h("div", {});
  const picked = new Set(state.picks);
  const compare = h("a", { id: "compare-link", class: "button" }, "Compare");
  const pickNote = h("span", { class: "hint", "aria-live": "polite" });

  // Picks live in the address too (a reload keeps them); a disabled Compare link has no href, so it is inert.
  function onPick(id, on) {
    if (id) { if (on) picked.add(id); else picked.delete(id); }
    state.picks = [...picked];
    const n = picked.size;
    const ok = n >= 2 && n <= COMPARE_MAX;
    if (ok) { compare.href = `#/compare?ids=${state.picks.map(encodeURIComponent).join(",")}`; compare.removeAttribute("aria-disabled"); }
    else { compare.removeAttribute("href"); compare.setAttribute("aria-disabled", "true"); compare.setAttribute("role", "link"); }
    pickNote.textContent = n > COMPARE_MAX ? `${n} picked: compare takes at most ${COMPARE_MAX}; untick ${n - COMPARE_MAX}.`
      : `${n} picked; compare 2 to ${COMPARE_MAX} yarns.`;
    if (id) history.replaceState(null, "", libraryHash(state));
  }
  onPick(null, false);

  const rangeFields = h("fieldset", { class: "ranges" }, h("legend", {}, "Parameter ranges"),
    RANGES.map(([f, label]) => h("div", { class: "range" },
      h("span", { class: "range-name", id: `r-${f}`, "aria-hidden": "true" }, typesetText(label)),
      h("label", { for: `f-${f}_min`, class: "sr-only" }, `${label.replace("_", " ")}, at least`), rangeIns[`${f}_min`],
      h("span", { "aria-hidden": "true" }, "to"),
      h("label", { for: `f-${f}_max`, class: "sr-only" }, `${label.replace("_", " ")}, at most`), rangeIns[`${f}_max`])));
  const openRanges = RANGE_KEYS.some((k) => state[k] !== "");
  view().replaceChildren(
    h("h1", { tabindex: "-1" }, "Yarn library"),
    h("form", { class: "filters", role: "search", onsubmit: (e) => { e.preventDefault(); go(1, false); } },
      h("label", { for: "f-name" }, "Name contains", nameIn),
      h("label", { for: "f-material" }, "Material contains", materialIn, materials),
      h("label", { for: "f-source" }, "Source", sourceIn),
      h("label", { for: "f-sort" }, "Sort by", sortIn),
      h("label", { for: "f-size" }, "Page size", sizeIn),
      h("details", { class: "range-box", open: openRanges }, h("summary", {}, "Parameter ranges"), rangeFields),
      h("div", { class: "compare-bar" }, compare, pickNote)),
    problem, summary, cards, pager);

  let timer = 0;
  const later = () => { clearTimeout(timer); timer = setTimeout(() => go(1, true), 300); };
  for (const el of [nameIn, materialIn, ...Object.values(rangeIns)]) el.addEventListener("input", later);
  for (const el of [sourceIn, sortIn, sizeIn]) el.addEventListener("change", () => go(1, false));

  // A new state: a new history entry (Back returns to the previous page or filter), typing
  // included once it pauses; a page turn also goes back to the top.
  function go(page, typing) {
    state.name = nameIn.value.trim();
    state.material = materialIn.value.trim();
    state.source = sourceIn.value;
    state.sort = sortIn.value;
    state.size = Number(sizeIn.value);
    for (const k of RANGE_KEYS) state[k] = rangeIns[k].validity.valid ? rangeIns[k].value.trim() : state[k];
    state.page = Math.max(1, page);
    const hash = libraryHash(state);
    if (hash === location.hash || (hash === "#/" && !location.hash)) return;
    if (typing && history.state?.typing) history.replaceState({ typing: true }, "", hash);
    else history.pushState(typing ? { typing: true } : null, "", hash);
    load();
  }
  const turnTo = (p) => (e) => { e.preventDefault(); go(p, false); window.scrollTo({ top: 0 }); view().querySelector("h1").focus({ preventScroll: true }); };

  let loading = 0;
  async function load() {
    const mine = ++loading;
    const q = new URLSearchParams({ limit: state.size, offset: (state.page - 1) * state.size, sort: state.sort });
    if (state.name) q.set("name", state.name);
    if (state.material) q.set("material_contains", state.material);
    if (state.source) q.set("source", state.source);
    for (const k of RANGE_KEYS) if (state[k] !== "") q.set(k, state[k]);
    cards.setAttribute("aria-busy", "true");
    try {
      const page = (await api(`/yarns?${q}`, { signal: ctx.signal })).data;
      if (mine !== loading) return;
      problem.replaceChildren();
      for (const y of page.items) yarnNames.set(y.id, y.name);
      const pages = Math.max(1, Math.ceil(page.total / state.size));
      if (state.page > pages && page.total) { go(pages, false); return; }
      cards.replaceChildren(...page.items.map((y) => yarnCard(y, ctx.signal, picked, onPick)));
      if (!page.items.length) cards.replaceChildren(h("li", { class: "empty" }, "No yarn matches these filters."));
      const first = page.total ? page.offset + 1 : 0;
      summary.textContent = `${first}–${page.offset + page.items.length} of ${page.total} yarns · page ${state.page} of ${pages}`;
      const hashOf = (p) => libraryHash({ ...state, page: p });
      const prev = h("a", { class: "button", id: "page-prev", href: state.page > 1 ? hashOf(state.page - 1) : null,
        "aria-disabled": state.page > 1 ? null : "true", onclick: state.page > 1 ? turnTo(state.page - 1) : null }, "← Previous");
      const next = h("a", { class: "button", id: "page-next", href: state.page < pages ? hashOf(state.page + 1) : null,
        "aria-disabled": state.page < pages ? null : "true", onclick: state.page < pages ? turnTo(state.page + 1) : null }, "Next →");
      const list = pageList(state.page, pages, hashOf);
      for (const a of list.querySelectorAll("a")) a.addEventListener("click", turnTo(Number(a.textContent)));
      pager.replaceChildren(prev, list, next);
      for (const cell of cards.querySelectorAll("dd.parent a")) {
        const id = decodeURIComponent(cell.getAttribute("href").slice("#/yarns/".length));
        nameOf(id, ctx.signal).then((n) => { cell.textContent = n; }, () => {});
      }
    } catch (e) {
      if (e.name !== "AbortError") problem.replaceChildren(inlineError(e));
    } finally {
      if (mine === loading) cards.removeAttribute("aria-busy");
    }
  }

  load();
  // material suggestions from the whole library (GET /yarns/materials), as the field is typed in
  let asked = null;
  const suggest = () => {
    const text = materialIn.value.trim();
    if (text === asked) return;
    asked = text;
    api(`/yarns/materials?${new URLSearchParams({ contains: text, limit: 20 })}`, { signal: ctx.signal }).then(({ data }) => {
      if (asked === text) materials.replaceChildren(...data.items.map((m) => h("option", { value: m.material }, `${m.yarns} yarns`)));
    }, () => {});
  };
  materialIn.addEventListener("focus", suggest);
  materialIn.addEventListener("input", suggest);
}

// ---------------------------------------------------------------- yarn view

// The yarn page's preview: rendered once by a worker (Mitsuba 3), then served from the cache.
const PREVIEW = { width: 512, height: 256, spp: 16, length: 1 };

function previewSection(yarn, signal) {
  const url = previewUrl(yarn.id, PREVIEW);
  const status = h("p", { class: "hint", "aria-live": "polite" }, "Rendering…");
  const frame = h("figure", { class: "preview", "data-state": "queued" }, status);
  rendered(url, signal, (state, wait) => {
    frame.dataset.state = state;
    status.textContent = state === "rendering" ? "Rendering…"
      : state === "limited" ? `The render quota without a valid API key is reached; trying again in ${Math.ceil(wait / 60)} min (a key renders at once).`
        : "Rendering… (waiting for a worker)";
  }, usableKey()).then(() => {
    // the image loads from the same URL (the browser's cache has it, keyed by its ETag)
    const img = h("img", { src: url, width: PREVIEW.width, height: PREVIEW.height,
      alt: `Mitsuba 3 render of ${PREVIEW.length} cm of ${yarn.name}` });
    frame.dataset.state = "ready";
    frame.replaceChildren(img, h("figcaption", { class: "hint" },
      `${PREVIEW.length} cm of yarn generated from these parameters, path traced by Mitsuba 3 at ${PREVIEW.spp} samples per pixel.`));
  }, (e) => {
    if (e.name === "AbortError") return;
    frame.dataset.state = "failed";
    frame.replaceChildren(inlineError(e instanceof ApiFailure ? e : new ApiFailure(0, "network", e.message, null)));
  });
  return h("section", { "aria-labelledby": "h-preview" }, h("h2", { id: "h-preview" }, "Preview"), frame);
}

function geometryForm(yarn) {
  const p = yarn.params;
  const format = h("select", { id: "g-format", name: "format" },
    GEOMETRY_FORMATS.map((f) => h("option", { value: f }, f)));
  const length = h("input", { id: "g-length", name: "length", type: "number", min: "0.01", step: "any", value: "1", required: true });
  const seed = h("input", { id: "g-seed", name: "seed", type: "number", min: "0", max: "4294967295", step: "1", value: "1", required: true });
  const spacing = h("input", { id: "g-spacing", name: "spacing", type: "number", min: "0.0001", step: "any", value: "0.01", required: true });
  const link = h("a", { id: "geometry-link", class: "button", download: "" }, "Download geometry");
  const estimate = h("span", { class: "hint" });
  const problem = h("div", {});

  function update() {
    const q = new URLSearchParams({ length: length.value, seed: seed.value, spacing: spacing.value, format: format.value });
    link.href = `/yarns/${encodeURIComponent(yarn.id)}/geometry?${q}`;
    const steps = Math.ceil(Number(length.value) / Number(spacing.value));
    estimate.textContent = Number.isFinite(steps) && steps > 0
      ? `≈ ${(p.plies * p.fibers_per_ply * steps).toLocaleString()} vertices of regular fibers, plus hairs` : "";
    problem.replaceChildren();
  }
  // The download is an ordinary link (the browser streams it to disk); ask first whether the
  // service accepts it, so a refused request shows the service's message instead of a broken file.
  link.addEventListener("click", async (e) => {
    if (link.dataset.checked === link.href) { delete link.dataset.checked; return; }
    e.preventDefault();
    const ctl = new AbortController();
    try {
      const res = await fetch(link.href, { signal: ctl.signal });
      if (!res.ok) { problem.replaceChildren(inlineError(await failureOf(res))); return; }
      ctl.abort();
      link.dataset.checked = link.href;
      link.click();
    } catch (err) {
      if (err.name !== "AbortError") problem.replaceChildren(inlineError(err));
    }
  });
  for (const el of [format, length, seed, spacing]) el.addEventListener("input", update);
  update();
  return h("form", { class: "geometry", onsubmit: (e) => e.preventDefault() },
    h("label", { for: "g-format" }, "Format", format),
    h("label", { for: "g-length" }, "Length (cm)", length),
    h("label", { for: "g-seed" }, "Seed", seed),
    h("label", { for: "g-spacing" }, "Vertex spacing (cm)", spacing),
    h("div", { class: "actions" }, link, estimate), problem);
}

function reportSummary(report) {
  const c = report.classify?.counts;
  const v = report.validation || {};
  const table = (caption, rows) => h("table", { class: "report" }, h("caption", {}, caption), h("tbody", {}, rows));
  const row = (k, val, note) => h("tr", {}, h("th", { scope: "row" }, typesetText(k)),
    h("td", { class: "num" }, val === undefined || val === null ? "—" : fmt(val)), h("td", { class: "unit" }, note || ""));
  const parts = [];
  if (c) {
    const total = (c.regular || 0) + (c.flyaway || 0) + (c.alien || 0);
    const share = (n) => (total ? `${fmt(100 * n / total)} %` : "");
    parts.push(table("Fiber classification (Eq. 6)", [
      row("Regular fibers", c.regular, share(c.regular)), row("Flyaway fibers", c.flyaway, share(c.flyaway)),
      row("Alien fibers", c.alien, share(c.alien)), row("Hairs found", report.flyaways?.hairs),
      row("Loops found", report.flyaways?.loops)]));
  }
  parts.push(...intervalsTable(report.intervals));
  parts.push(table("Goodness of fit", [
    row("Migration error E_mig", report.migration?.error, "Eq. 7"),
    row("Density log-likelihood", report.density?.log_likelihood, "Eqs. 9–10"),
    row("Radial distribution spread (KS)", report.density?.distribution_spread_ks,
        "how far the fibers leave the distribution open"),
    row("Radial profile TV distance", v.profile_tv_distance, "0 = identical, 1 = disjoint"),
    row("Bounding radius, regenerated / measured", v.bounding_radius_ratio, "1 = equal"),
    v.skipped ? h("tr", {}, h("th", { scope: "row" }, "Validation"), h("td", { colspan: 2 }, v.skipped)) : null]));
  const syn = report.synthesis;
  if (syn) {
    const rel = syn.relative_difference || {};
    parts.push(table("Regenerated and damaged as the scan was", [
      row("Length inside the ply, difference", rel.length_inside_ply, "relative"),
      row("Length beyond the ply boundary, difference", rel.length_beyond_boundary, "relative"),
      row("Piece ends beyond the boundary, difference", rel.ends_beyond_boundary, "relative"),
      row("Mismatch", syn.mismatch, `threshold ${fmt(syn.threshold)}`),
      row("Fig. 8 scatter, d_max distribution (KS)", syn.scatter?.d_max_ks, "0 = identical, 1 = disjoint"),
      row("Fig. 8 scatter, d_min distribution (KS)", syn.scatter?.d_min_ks, "0 = identical, 1 = disjoint")]));
  }
  const d = report.damage;
  if (d) {
    parts.push(table("What the scan did", [
      row("Pieces", d.pieces), row("Mean piece length", d.piece_length_mean, "cm"),
      row("Vertex spacing", d.spacing, "cm"), row("Jitter across the yarn", d.jitter_xy, "cm"),
      row("Median gap", d.gap_median, "cm")]));
  }
  for (const w of report.warnings || []) parts.push(h("p", { class: "warning", role: "alert" }, w));
  return parts;
}

// A yarn of a key can be renamed, re-noted and deleted with that key (the service refuses any other).
function manageSection(ctx, yarn, shown) {
  const outcome = h("div", { id: "manage-outcome", "aria-live": "polite" });
  const needKey = () => { outcome.replaceChildren(inlineError({ code: "missing_key" }), keyPanel()); };
  const name = h("input", { id: "m-name", type: "text", required: true, maxlength: "200", value: yarn.name });
  const notes = h("textarea", { id: "m-notes", rows: "3", maxlength: "10000" }, yarn.notes || "");
  const saveInfo = h("button", { type: "submit", id: "m-save" }, "Save name and notes");
  async function onSave(e) {
    e.preventDefault();
    if (!usableKey()) { needKey(); return; }
    const newName = name.value.trim();
    if (!newName) { name.setAttribute("aria-invalid", "true"); name.focus();
      outcome.replaceChildren(inlineError({ code: "invalid", message: "a yarn needs a name" })); return; }
    name.removeAttribute("aria-invalid");
    saveInfo.disabled = true;
    try {
      const changed = (await api(`/yarns/${encodeURIComponent(yarn.id)}`, { method: "PATCH",
        json: { name: newName, notes: notes.value }, key: usableKey(), signal: ctx.signal })).data;
      Object.assign(yarn, { name: changed.name, notes: changed.notes });
      yarnNames.set(yarn.id, changed.name);
      shown(changed);
      outcome.replaceChildren(h("p", { class: "success" }, "Saved."));
    } catch (err) {
      if (err.name !== "AbortError") outcome.replaceChildren(inlineError(err));
    } finally {
      saveInfo.disabled = false;
    }
  }
  const remove = h("button", { type: "button", id: "y-delete" }, "Delete this yarn");
  remove.addEventListener("click", async () => {
    if (!usableKey()) { needKey(); return; }
    if (!window.confirm(`Delete ${yarn.name}? Yarns derived from it keep their parameters.`)) return;
    remove.disabled = true;
    try {
      await api(`/yarns/${encodeURIComponent(yarn.id)}`, { method: "DELETE", key: usableKey(), signal: ctx.signal });
      outcome.replaceChildren(h("p", { class: "success" }, `${yarn.name} is deleted. `, h("a", { href: "#/" }, "Back to the library"), "."));
      ctx.stop();  // the yarn's renders still polled would only answer 404 now
    } catch (e) {
      if (e.name !== "AbortError") outcome.replaceChildren(inlineError(e));
      remove.disabled = false;
    }
  });
  return h("section", { "aria-labelledby": "h-manage" }, h("h2", { id: "h-manage" }, "Manage"),
    h("p", { class: "hint" }, "Only the key that made this yarn can change or delete it; its parameters never change."),
    h("form", { class: "manage", onsubmit: onSave, novalidate: true },
      h("label", { for: "m-name" }, "Name", name), h("label", { for: "m-notes" }, "Notes", notes), saveInfo),
    remove, outcome);
}

async function childrenOf(id, signal) {
  const found = [];
  for (let offset = 0; offset < CHILD_SCAN_LIMIT; offset += 200) {
    const page = (await api(`/yarns?source=derived&limit=200&offset=${offset}`, { signal })).data;
    found.push(...page.items.filter((y) => y.parent_id === id));
    if (offset + page.items.length >= page.total) return { found, complete: true };
  }
  return { found, complete: false };
}

async function yarnView(ctx, id, query) {
  view().replaceChildren(h("p", { class: "loading" }, "Loading yarn…"));
  let yarn;
  try {
    yarn = (await api(`/yarns/${encodeURIComponent(id)}`, { signal: ctx.signal })).data;
  } catch (e) {
    if (e.name === "AbortError") return;
    view().replaceChildren(h("h1", {}, "Yarn"), inlineError(e), h("p", {}, h("a", { href: "#/" }, "Back to the library")));
    return;
  }
  yarnNames.set(yarn.id, yarn.name);
  document.title = `${yarn.name} · yarnfit`;
  const base = `/yarns/${encodeURIComponent(yarn.id)}`;
  const lineage = h("section", { "aria-labelledby": "h-lineage" }, h("h2", { id: "h-lineage" }, "Lineage"));
  const report = h("section", { "aria-labelledby": "h-report" }, h("h2", { id: "h-report" }, "Fit report"));
  const title = h("span", { id: "yarn-name" }, yarn.name);
  const heading = h("h1", { tabindex: "-1" }, title, " ", badge(yarn.source));
  const crumb = h("span", {}, yarn.name);
  const notesShown = h("dd", { id: "yarn-notes" }, yarn.notes || "—");
  const shown = (y) => {
    title.textContent = y.name; crumb.textContent = y.name; notesShown.textContent = y.notes || "—";
    document.title = `${y.name} · yarnfit`;
  };

  view().replaceChildren(
    h("p", { class: "crumbs" }, h("a", { href: "#/" }, "Library"), " / ", crumb),
    heading,
    previewSection(yarn, ctx.signal),
    h("dl", { class: "meta" },
      h("dt", {}, "Material"), h("dd", {}, yarn.material ?? "—"),
      h("dt", {}, "Id"), h("dd", {}, h("code", {}, yarn.id)),
      h("dt", {}, "Owner"), h("dd", {}, yarn.owner_id ? h("code", {}, yarn.owner_id) : "none (preset)"),
      h("dt", {}, "Created"), h("dd", {}, when(yarn.created_at)),
      h("dt", {}, "Notes"), notesShown),
    yarnVisuals(ctx, yarn, query),
    h("div", { class: "columns" },
      h("section", { "aria-labelledby": "h-params", class: "wide" },
        h("h2", { id: "h-params" }, "Parameters"), paramsTables(yarn.params)),
      h("div", {},
        h("section", { "aria-labelledby": "h-downloads" },
          h("h2", { id: "h-downloads" }, "Downloads"),
          h("ul", { class: "downloads" },
            h("li", {}, h("a", { id: "params-json", href: `${base}/params`, download: `${yarn.name}.json` }, "Parameters (JSON)")),
            h("li", {}, h("a", { id: "params-authors", href: `${base}/params?format=authors`, download: "" },
              "Parameters (authors' file format)")),
            GEOMETRY_FORMATS.map((f) => h("li", {}, h("a", { class: "geometry-format", "data-format": f, download: "",
              href: `${base}/geometry?${new URLSearchParams({ length: 1, format: f })}` }, `1 cm of fibers (${f})`)))),
          h("h3", {}, "Fiber geometry of a straight sample"), geometryForm(yarn),
          h("p", {}, h("a", { id: "make-textile", href: `#/textile?${new URLSearchParams({ yarn: yarn.id })}` },
            "Make a textile of this yarn"), " (upload the centre curves of a cloth).")),
        yarn.fit_job_id || yarn.source === "fit" ? report : null,
        lineage, yarn.owner_id ? manageSection(ctx, yarn, shown) : null)));

  if (yarn.fit_job_id || yarn.source === "fit") {
    api(`${base}/report`, { signal: ctx.signal }).then(({ data }) => {
      report.append(reportFigures(data), ...reportSummary(data));
      if (yarn.fit_job_id) report.append(h("p", {}, "From fit job ", jobLink(yarn.fit_job_id), " (visible to its owner's key)."));
    }, (e) => { if (e.name !== "AbortError") report.append(inlineError(e)); });
  }

  const parent = yarn.parent_id
    ? h("p", {}, "Derived from ", yarnLink(yarn.parent_id, await nameOf(yarn.parent_id, ctx.signal).catch(() => yarn.parent_id)), ".")
    : h("p", {}, "No parent: this yarn is not derived from another.");
  lineage.append(parent);
  try {
    const { found, complete } = await childrenOf(yarn.id, ctx.signal);
    lineage.append(found.length
      ? h("div", {}, h("p", {}, "Derived yarns:"), h("ul", { class: "children" },
          found.map((c) => h("li", {}, yarnLink(c.id, c.name)))))
      : h("p", {}, "No derived yarns."));
    if (!complete) lineage.append(h("p", { class: "hint" }, `Only the first ${CHILD_SCAN_LIMIT} derived yarns were searched.`));
  } catch (e) {
    if (e.name !== "AbortError") lineage.append(inlineError(e));
  }
}

// ---------------------------------------------------------------- API key

// ---------------------------------------------------------------- jobs

const running = (job) => job.state === "queued" || job.state === "planning" || job.state === "running";

function progressOf(job) {
  const pct = Math.round(100 * (job.progress || 0));
  return h("span", { class: "progress" },
    h("progress", { max: "100", value: job.state === "succeeded" ? 100 : pct, "aria-label": `progress ${pct} %` }),
    ` ${job.state === "succeeded" ? 100 : pct} %`);
}

// Time left, from the time spent so far and the progress it bought (a running job only).
function etaOf(job) {
  if (job.state !== "running" || !job.started_at || !(job.progress > 0)) return "—";
  const started = Date.parse(/(Z|[+-]\d\d:?\d\d)$/i.test(job.started_at) ? job.started_at : job.started_at + "Z");
  const spent = Math.max(0, (Date.now() - started) / 1000);
  const left = Math.ceil(spent * (1 - job.progress) / job.progress);
  return left < 90 ? `≈ ${left} s` : `≈ ${Math.ceil(left / 60)} min`;
}

function jobName(job) {
  return job.options?.name || job.uploads?.[0]?.name || shortId(job.id);
}

function jobPanel(job) {
  const result = job.state === "succeeded" && job.yarn_id
    ? h("p", { class: "success" }, "The fit succeeded: ", yarnLink(job.yarn_id, "open the fitted yarn"), ".")
    : job.state === "failed"
      ? h("p", { class: "error inline", role: "alert" }, h("strong", {}, "The fit failed: "), job.reason || "no reason recorded")
      : h("p", { class: "hint" }, "Following the job; this page updates while it runs.");
  const timings = job.timings ? Object.entries(job.timings).map(([k, v]) => (typeof v === "number" ? `${k} ${seconds(v)}` : `${k} ${v}`)).join(", ") : "—";
  return h("div", { class: "job", "data-state": job.state },
    h("dl", { class: "meta" },
      h("dt", {}, "Job"), h("dd", {}, jobLink(job.id, job.id)),
      h("dt", {}, "Name"), h("dd", {}, jobName(job)),
      h("dt", {}, "State"), h("dd", {}, badge(job.state)),
      h("dt", {}, "Stage"), h("dd", {}, job.stage || "—"),
      h("dt", {}, "Progress"), h("dd", {}, progressOf(job)),
      h("dt", {}, "Time left"), h("dd", { class: "eta" }, etaOf(job)),
      h("dt", {}, "Attempts"), h("dd", {}, `${job.attempts} of ${job.max_attempts}`),
      h("dt", {}, "Intervals"), h("dd", { class: "intervals" }, job.options?.intervals ? "90 % intervals asked for" : "not asked for"),
      h("dt", {}, "Uploads"), h("dd", {}, (job.uploads || []).map((u) => `${u.role}: ${u.name} (${u.size.toLocaleString()} B)`).join("; ") || "—"),
      h("dt", {}, "Timings"), h("dd", {}, timings)),
    result);
}

// Poll one job until it finishes (or the view goes away), redrawing ``slot`` each time.
async function followJob(ctx, id, slot) {
  while (!ctx.signal.aborted) {
    let job;
    try {
      job = (await api(`/fits/${encodeURIComponent(id)}`, { key: usableKey(), signal: ctx.signal })).data;
    } catch (e) {
      if (e.name !== "AbortError") slot.replaceChildren(inlineError(e));
      return;
    }
    slot.replaceChildren(jobPanel(job));
    if (!running(job)) return job;
    await sleep(POLL_MS, ctx.signal);
  }
}


async function jobView(ctx, id) {
  const slot = h("div", {});
  view().replaceChildren(h("p", { class: "crumbs" }, h("a", { href: "#/jobs" }, "Fit jobs"), " / ", shortId(id)),
    h("h1", { tabindex: "-1" }, "Fit job"), keyPanel(() => route()), slot);
  if (!usableKey()) { slot.append(h("p", {}, "Enter the API key that submitted this job.")); return; }
  await followJob(ctx, id, slot);
}

// A textile job's time left: the service's estimate (from the rate of its finished units).
function textileEta(job) {
  if (job.state !== "running" || job.eta_s == null) return "—";
  const left = Math.ceil(job.eta_s);
  return left < 90 ? `≈ ${left} s` : `≈ ${Math.ceil(left / 60)} min`;
}

function textileResult(job) {
  if (job.state === "failed") return h("span", { class: "reason" }, job.reason || "failed");
  if (job.state === "succeeded") return `${job.format}, ${(job.total_bytes ?? job.bytes).toLocaleString()} B`;
  return job.state === "queued" || job.state === "planning" ? "being planned" : "—";
}

function textileTable(page, offset, turn) {
  const table = h("table", { class: "jobs textiles" }, h("caption", {}, `Textile jobs of this key (${page.total})`),
    h("thead", {}, h("tr", {}, ["Job", "Curves", "State", "Units", "Vertices", "Progress", "Time left", "Created", "Result"]
      .map((t) => h("th", { scope: "col", class: ["Curves", "Units", "Vertices"].includes(t) ? "num" : null }, t)))),
    h("tbody", {}, page.items.length ? page.items.map((j) => h("tr", { "data-id": j.id, "data-state": j.state },
      h("td", {}, h("a", { href: `#/textile?${new URLSearchParams({ job: j.id })}`, title: j.id }, shortId(j.id))),
      h("td", { class: "num" }, `${j.curves} (${j.upload})`),
      h("td", {}, badge(j.state)),
      h("td", { class: "num units" }, j.units == null ? "—" : `${j.units_done} / ${j.units}`),
      h("td", { class: "num" }, j.vertices == null ? "—" : j.vertices.toLocaleString()),
      h("td", {}, progressOf(j)), h("td", { class: "eta" }, textileEta(j)),
      h("td", {}, when(j.created_at)), h("td", {}, textileResult(j))))
      : h("tr", {}, h("td", { colspan: 9, class: "empty" }, "No textile jobs yet (POST /textiles)."))));
  const pager = h("div", { class: "pager" },
    h("button", { type: "button", disabled: offset === 0, onclick: turn(offset - PAGE_SIZE) }, "← Newer"),
    h("span", { class: "summary" }, `${page.total ? offset + 1 : 0}–${offset + page.items.length} of ${page.total}`),
    h("button", { type: "button", disabled: offset + page.items.length >= page.total, onclick: turn(offset + PAGE_SIZE) }, "Older →"));
  return [table, pager];
}

async function jobsView(ctx, query) {
  const offset = Math.max(0, Number(query.get("offset")) || 0);
  const textileOffset = Math.max(0, Number(query.get("textiles")) || 0);
  const slot = h("div", {});
  const status = h("p", { class: "hint", id: "jobs-status" });
  view().replaceChildren(h("h1", { tabindex: "-1" }, "Jobs"), keyPanel(() => route()),
    h("p", {}, h("a", { href: "#/upload" }, "Upload measured fibers"), " to start a fit."), status, slot);
  if (!usableKey()) { slot.append(h("p", {}, "Fit and textile jobs belong to an API key: enter yours to list them.")); return; }
  while (!ctx.signal.aborted) {
    let page, textiles;
    try {
      [page, textiles] = (await Promise.all([
        api(`/fits?limit=${PAGE_SIZE}&offset=${offset}`, { key: usableKey(), signal: ctx.signal }),
        api(`/textiles?limit=${PAGE_SIZE}&offset=${textileOffset}`, { key: usableKey(), signal: ctx.signal }),
      ])).map((r) => r.data);
    } catch (e) {
      if (e.name !== "AbortError") slot.replaceChildren(inlineError(e));
      return;
    }
    const table = h("table", { class: "jobs" }, h("caption", {}, `Fit jobs of this key (${page.total})`),
      h("thead", {}, h("tr", {}, ["Job", "Name", "State", "Stage", "Progress", "Time left", "Attempts", "Created", "Result"]
        .map((t) => h("th", { scope: "col", class: t === "Attempts" ? "num" : null }, t)))),
      h("tbody", {}, page.items.length ? page.items.map((j) => h("tr", { "data-id": j.id, "data-state": j.state },
        h("td", {}, jobLink(j.id)), h("td", {}, jobName(j)), h("td", {}, badge(j.state)),
        h("td", {}, j.stage || "—"), h("td", {}, progressOf(j)), h("td", { class: "eta" }, etaOf(j)),
        h("td", { class: "num" }, j.attempts),
        h("td", {}, when(j.created_at)),
        h("td", {}, j.yarn_id ? yarnLink(j.yarn_id, "fitted yarn") : j.reason ? h("span", { class: "reason" }, j.reason) : "—")))
        : h("tr", {}, h("td", { colspan: 9, class: "empty" }, "No fit jobs yet: ", h("a", { href: "#/upload" }, "upload fibers"), "."))));
    const turn = (to) => () => { location.hash = `#/jobs?offset=${Math.max(0, to)}&textiles=${textileOffset}`; };
    const turnTextiles = (to) => () => { location.hash = `#/jobs?offset=${offset}&textiles=${Math.max(0, to)}`; };
    const pager = h("div", { class: "pager" },
      h("button", { type: "button", disabled: offset === 0, onclick: turn(offset - PAGE_SIZE) }, "← Newer"),
      h("span", { class: "summary" }, `${page.total ? offset + 1 : 0}–${offset + page.items.length} of ${page.total}`),
      h("button", { type: "button", disabled: offset + page.items.length >= page.total, onclick: turn(offset + PAGE_SIZE) }, "Older →"));
    const [textileList, textilePager] = textileTable(textiles, textileOffset, turnTextiles);
    slot.replaceChildren(scrollBox("Fit jobs", table), pager, scrollBox("Textile jobs", textileList), textilePager);
    const live = page.items.some(running) || textiles.items.some(running);
    status.textContent = live ? `Jobs are running; refreshing every ${JOBS_POLL_MS / 1000} s.` : `Updated ${new Date().toLocaleTimeString()}.`;
    if (!live) return;
    await sleep(JOBS_POLL_MS, ctx.signal);
  }
}

// ---------------------------------------------------------------- upload

function uploadView(ctx) {
  const field = (id, label, input, hint) => h("div", { class: "field" },
    h("label", { for: id }, label), input, hint ? h("span", { class: "hint", id: `${id}-hint` }, hint) : null);
  const inputs = {
    fibers: h("input", { id: "u-fibers", name: "fibers", type: "file", multiple: true, required: true, "aria-describedby": "u-fibers-hint" }),
    ply_centers: h("input", { id: "u-ply_centers", name: "ply_centers", type: "file", multiple: true, "aria-describedby": "u-ply_centers-hint" }),
    plies: h("input", { id: "u-plies", name: "plies", type: "number", min: "1", step: "1" }),
    name: h("input", { id: "u-name", name: "name", type: "text", maxlength: "200" }),
    material: h("input", { id: "u-material", name: "material", type: "text", maxlength: "100" }),
    notes: h("textarea", { id: "u-notes", name: "notes", rows: "2", maxlength: "10000" }),
    c_min: h("input", { id: "u-c_min", name: "c_min", type: "number", step: "any", min: "0", value: "2" }),
    c_max: h("input", { id: "u-c_max", name: "c_max", type: "number", step: "any", min: "0", value: "2" }),
    intervals: h("input", { id: "u-intervals", name: "intervals", type: "checkbox", "aria-describedby": "u-intervals-hint" }),
  };
  const submit = h("button", { type: "submit", class: "primary" }, "Upload and fit");
  const outcome = h("div", { id: "upload-outcome", "aria-live": "polite" });

  const form = h("form", { class: "upload", onsubmit: send },
    field("u-fibers", "Fiber curves", inputs.fibers, "One or more files in any format the core reads (txt, bcc, obj, ply; .gz allowed)."),
    field("u-ply_centers", "Ply centres (optional)", inputs.ply_centers, "One tracked ply-centre file per fiber file, in the same order."),
    field("u-plies", "Plies K (optional)", inputs.plies, "Leave empty to detect."),
    field("u-name", "Name", inputs.name), field("u-material", "Material", inputs.material),
    field("u-notes", "Notes", inputs.notes),
    h("div", { class: "field check" }, h("label", { for: "u-intervals" }, inputs.intervals, "Compute 90 % intervals"),
      h("span", { class: "hint", id: "u-intervals-hint" }, "A 90 % interval for every fitted parameter in the report, "
        + "from a bootstrap of the fit's cheap stages; the fit takes at most about twice as long.")),
    h("details", {}, h("summary", {}, "Classification constants (Eq. 6)"),
      field("u-c_min", typesetText("c_min"), inputs.c_min), field("u-c_max", typesetText("c_max"), inputs.c_max)),
    h("div", { class: "actions" }, submit));

  view().replaceChildren(h("h1", { tabindex: "-1" }, "Upload measured fibers"), keyPanel(), form, outcome);

  async function send(e) {
    e.preventDefault();
    for (const el of Object.values(inputs)) el.removeAttribute("aria-invalid");
    const body = new FormData();
    for (const f of inputs.fibers.files) body.append("fibers", f, f.name);
    for (const f of inputs.ply_centers.files) body.append("ply_centers", f, f.name);
    if (inputs.intervals.checked) body.append("intervals", "true"); // the API's boolean form field, sent when ticked
    const res = await postForm(ctx, "/fits", body,
      { inputs, names: ["plies", "name", "material", "notes", "c_min", "c_max"], submit, outcome });
    if (!res) return;
    const slot = h("div", {});
    outcome.replaceChildren(h("p", {}, res.status === 200
      ? "This upload was already submitted with these options: following the existing job."
      : "Upload accepted; the fit is queued."), slot);
    await followJob(ctx, res.data.id, slot);
  }
}

// ---------------------------------------------------------------- health, routing

async function health() {
  const el = document.getElementById("health");
  try {
    const res = await fetch("/health", { headers: { Accept: "application/json" } });
    const body = await res.json();
    el.textContent = `service ${body.status}`;
    el.dataset.status = body.status;
    el.title = ["database", "broker", "worker"].map((k) => `${k}: ${body[k]?.detail ?? "?"}`).join("\n");
  } catch {
    el.textContent = "service unreachable";
    el.dataset.status = "down";
  }
}

// The header says which key is in use: none, set, valid, or refused (then it is not sent).
function showKey() {
  const el = document.getElementById("key-in-use");
  const st = keyState();
  el.dataset.state = st;
  el.textContent = st === "none" ? "No API key" : st === "invalid" ? `Key ${keyLabel()} refused` : `Key ${keyLabel()}`;
  el.title = st === "invalid" ? "The service refused this key: browsing goes on without it. Enter another on the Jobs page."
    : st === "none" ? "Browsing needs no key; saving, fitting and jobs do. Enter one on the Jobs page."
      : st === "valid" ? "This key is valid and kept for this browser tab." : "This key is set for this browser tab.";
}

// A key kept from before (it may have been revoked since) is checked once, when the page opens.
async function checkStoredKey() {
  if (keyState() !== "unchecked") return;
  const k = getKey();
  const { state } = await checkKey(k);
  if (getKey() === k && state !== "unchecked") setKey(k, state);
}

let current = null;
let routed = 0;

function route() {
  current?.abort();
  const ctl = new AbortController();
  current = ctl;
  // a view's requests end with it; stop() ends them early (its subject is gone)
  const ctx = { signal: ctl.signal, stop: () => ctl.abort() };
  showError(null);
  const hash = location.hash.replace(/^#/, "") || "/";
  const [path, qs] = hash.split("?");
  const query = new URLSearchParams(qs || "");
  const parts = path.split("/").filter(Boolean).map(decodeURIComponent);
  let section = "library";
  document.title = "yarnfit dashboard";
  let shown;
  if (parts[0] === "yarns" && parts[1]) shown = yarnView(ctx, parts[1], query);
  else if (parts[0] === "jobs" && parts[1]) { section = "jobs"; shown = jobView(ctx, parts[1]); }
  else if (parts[0] === "jobs") { section = "jobs"; shown = jobsView(ctx, query); }
  else if (parts[0] === "upload") { section = "upload"; shown = uploadView(ctx); }
  else if (parts[0] === "textile") { section = "textile"; shown = textileView(ctx, query); }
  else if (parts[0] === "compare") { section = "compare"; shown = compareView(ctx, query); }
  else shown = libraryView(ctx, query);
  Promise.resolve(shown).catch((e) => { if (e.name !== "AbortError") showError(e); });
  for (const a of document.querySelectorAll("[data-nav]")) {
    if (a.dataset.nav === section) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  }
  // The first view leaves focus where the browser puts it (Tab reaches the skip link, then
  // the navigation); a later one starts at the top with focus on its heading.
  if (routed++) {
    window.scrollTo({ top: 0 });
    Promise.resolve(shown).finally(() => view().querySelector("h1")?.focus({ preventScroll: true }));
    view().querySelector("h1")?.focus({ preventScroll: true });
  }
}

// The skip link moves focus to the content (its #view target is not a route).
document.querySelector("a.skip").addEventListener("click", (e) => {
  e.preventDefault();
  (view().querySelector("h1") || view()).focus();
});
window.addEventListener("hashchange", route);
window.addEventListener("yarnfit:key", showKey);
showKey();
checkStoredKey();
route();
health();
setInterval(health, 30000);
