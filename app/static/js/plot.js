// Line charts in SVG, drawn from the service's JSON (no plotting library: a lab network may
// have no internet, and this is all the page needs: log or linear axes, stacked panels that
// share the x axis, shaded bands, marked frequencies or events, negative parts shaded).
//
// A chart is drawn at its container's width, so that its text stays readable on a phone, and
// drawn again when that width changes.

import { fmt } from "./format.js";

const NS = "http://www.w3.org/2000/svg";

function svg(tag, attrs = {}, text) {
  const e = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

const finite = (v) => typeof v === "number" && Number.isFinite(v);

function extent(values, log) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    if (!finite(v) || (log && v <= 0)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (lo === Infinity) return log ? [1, 10] : [0, 1];
  if (lo === hi) {
    if (log) return [lo / 2, hi * 2];
    const d = Math.abs(lo) || 1;
    return [lo - d / 2, hi + d / 2];
  }
  return [lo, hi];
}

function niceStep(span, count) {
  const raw = span / Math.max(count, 1);
  const p = 10 ** Math.floor(Math.log10(raw));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

function ticks([lo, hi], log, count) {
  if (log && Math.log10(hi / lo) < 1) {
    // Less than a decade: plain steps read better than one or no power of ten.
    return ticks([lo, hi], false, count).filter((t) => t > 0);
  }
  if (log) {
    const a = Math.floor(Math.log10(lo));
    const b = Math.ceil(Math.log10(hi));
    const decades = b - a;
    const every = Math.max(1, Math.ceil(decades / count));
    const out = [];
    for (let k = a; k <= b; k += every) out.push(10 ** k);
    if (decades <= 1) for (const m of [2, 5]) out.push(m * 10 ** a);
    return out.filter((t) => t >= lo * 0.999 && t <= hi * 1.001).sort((x, y) => x - y);
  }
  const step = niceStep(hi - lo, count);
  const out = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push(Math.abs(t) < step * 1e-9 ? 0 : t);
  return out;
}

function scale([lo, hi], log, [a, b]) {
  if (log) {
    const l0 = Math.log10(lo);
    const span = Math.log10(hi) - l0 || 1;
    return (v) => a + ((Math.log10(v) - l0) / span) * (b - a);
  }
  const span = hi - lo || 1;
  return (v) => a + ((v - lo) / span) * (b - a);
}

function pathOf(xs, ys, sx, sy, xlog, ylog) {
  let d = "";
  let pen = false;
  for (let i = 0; i < xs.length; i++) {
    const x = xs[i];
    const y = ys[i];
    if (!finite(x) || !finite(y) || (xlog && x <= 0) || (ylog && y <= 0)) {
      pen = false;
      continue;
    }
    d += `${pen ? "L" : "M"}${sx(x).toFixed(1)},${sy(y).toFixed(1)}`;
    pen = true;
  }
  return d;
}

/** The area between a curve and 0 where the curve is negative (a failed condition). */
function negativeArea(xs, ys, sx, sy) {
  let d = "";
  let run = [];
  const flush = () => {
    if (run.length > 1) {
      d += `M${sx(run[0][0]).toFixed(1)},${sy(0).toFixed(1)}`;
      for (const [x, y] of run) d += `L${sx(x).toFixed(1)},${sy(y).toFixed(1)}`;
      d += `L${sx(run[run.length - 1][0]).toFixed(1)},${sy(0).toFixed(1)}Z`;
    }
    run = [];
  };
  for (let i = 0; i < xs.length; i++) {
    const x = xs[i];
    const y = ys[i];
    if (!finite(x) || !finite(y) || x <= 0) {
      flush();
      continue;
    }
    if (y < 0) {
      if (!run.length && i > 0 && finite(ys[i - 1]) && ys[i - 1] >= 0) {
        // Start at the crossing, interpolated in x (log x).
        const x0 = xs[i - 1];
        const f = ys[i - 1] / (ys[i - 1] - y);
        run.push([x0 * (x / x0) ** f, 0]);
      }
      run.push([x, y]);
    } else {
      if (run.length) {
        const x0 = xs[i - 1];
        const y0 = ys[i - 1];
        const f = y0 / (y0 - y);
        run.push([x0 * (x / x0) ** f, 0]);
      }
      flush();
    }
  }
  flush();
  return d;
}

/**
 * Draw `spec` as an SVG of `width` px:
 * {title, xlabel, xlog, x: [...], panels: [{ylabel, ylog, zero, height, series: [{y, label,
 * cls, x?, dash?, negative?}], marks: [{x, y, label, cls, data}]}], bands: [{x0, x1, label}],
 * vlines: [{x, label, cls, data}], summary}.
 */
export function draw(spec, width) {
  const W = Math.max(280, Math.round(width));
  const narrow = W < 480;
  const font = narrow ? 11 : 12;
  const left = narrow ? 50 : 62;
  const right = 12;
  const top = spec.title ? 26 : 10;
  const gap = 14;
  const bottom = 38;
  const heights = spec.panels.map((p) => p.height || (narrow ? 150 : 170));
  const legendH = spec.panels.map((p) => 16 * Math.ceil(p.series.filter((s) => s.label).length / (narrow ? 2 : 4)));
  const H = top + heights.reduce((a, b) => a + b, 0) + legendH.reduce((a, b) => a + b, 0) + gap * (spec.panels.length - 1) + bottom;
  const root = svg("svg", {
    xmlns: NS,
    viewBox: `0 0 ${W} ${H}`,
    width: W,
    height: H,
    class: "chart",
    role: "img",
    "font-size": font,
  });
  root.append(svg("title", {}, spec.summary || spec.title || "chart"));
  if (spec.title) root.append(svg("text", { x: left, y: 17, class: "chart-title" }, spec.title));

  const allX = [];
  for (const p of spec.panels) for (const s of p.series) allX.push(...(s.x || spec.x));
  const xr = spec.xrange || extent(allX, spec.xlog);
  const sx = scale(xr, spec.xlog, [left, W - right]);
  const xt = ticks(xr, spec.xlog, narrow ? 4 : 7);
  let y0 = top;

  spec.panels.forEach((panel, k) => {
    const lh = legendH[k];
    // Legend above the panel.
    const perRow = narrow ? 2 : 4;
    const colW = (W - left - right) / perRow;
    panel.series
      .filter((s) => s.label)
      .forEach((s, i) => {
        const lx = left + (i % perRow) * colW;
        const ly = y0 + 11 + 16 * Math.floor(i / perRow);
        root.append(svg("line", { x1: lx, x2: lx + 18, y1: ly - 4, y2: ly - 4, class: `line ${s.cls || "s0"}`, "stroke-dasharray": s.dash }));
        root.append(svg("text", { x: lx + 22, y: ly, class: "legend" }, s.label));
      });
    const ptop = y0 + lh;
    const h = heights[k];
    const pbot = ptop + h;
    const ys = [];
    for (const s of panel.series) ys.push(...s.y);
    if (panel.zero) ys.push(0);
    for (const m of panel.marks || []) if (finite(m.y)) ys.push(m.y);
    let yr = panel.yrange || extent(ys, panel.ylog);
    if (!panel.ylog && !panel.yrange) {
      const pad = (yr[1] - yr[0]) * 0.06;
      yr = [yr[0] - pad, yr[1] + pad];
    }
    const sy = scale(yr, panel.ylog, [pbot, ptop]);
    const g = svg("g", { class: "panel", "data-panel": panel.name || k });
    g.append(svg("rect", { x: left, y: ptop, width: W - left - right, height: h, class: "frame" }));
    for (const b of spec.bands || []) {
      const a = Math.max(sx(Math.max(b.x0, xr[0])), left);
      const z = Math.min(sx(Math.min(b.x1, xr[1])), W - right);
      if (z > a) g.append(svg("rect", { x: a, y: ptop, width: z - a, height: h, class: "band" }));
    }
    for (const t of xt) {
      const x = sx(t);
      g.append(svg("line", { x1: x, x2: x, y1: ptop, y2: pbot, class: "grid" }));
    }
    for (const t of ticks(yr, panel.ylog, narrow ? 3 : 4)) {
      const y = sy(t);
      g.append(svg("line", { x1: left, x2: W - right, y1: y, y2: y, class: "grid" }));
      g.append(svg("text", { x: left - 4, y: y + 4, class: "tick", "text-anchor": "end" }, fmt(t, 3)));
    }
    if (panel.zero && !panel.ylog && yr[0] < 0 && yr[1] > 0) {
      g.append(svg("line", { x1: left, x2: W - right, y1: sy(0), y2: sy(0), class: "zero" }));
    }
    const clipId = `clip-${Math.random().toString(36).slice(2)}`;
    const clip = svg("clipPath", { id: clipId });
    clip.append(svg("rect", { x: left, y: ptop, width: W - left - right, height: h }));
    g.append(clip);
    const plotArea = svg("g", { "clip-path": `url(#${clipId})` });
    for (const s of panel.series) {
      const xs = s.x || spec.x;
      if (s.negative) {
        const area = negativeArea(xs, s.y, sx, sy);
        if (area) plotArea.append(svg("path", { d: area, class: "negative" }));
      }
      plotArea.append(
        svg("path", { d: pathOf(xs, s.y, sx, sy, spec.xlog, panel.ylog), class: `line ${s.cls || "s0"}`, "stroke-dasharray": s.dash, "data-series": s.name || s.label }),
      );
    }
    g.append(plotArea);
    let lastLabel = -Infinity;
    let row = 0;
    for (const v of spec.vlines || []) {
      if (!(v.x >= xr[0] && v.x <= xr[1])) continue;
      const x = sx(v.x);
      // Labels of close lines go one under the other.
      row = x - lastLabel < 70 ? row + 1 : 0;
      if (v.label) lastLabel = x;
      const line = svg("line", { x1: x, x2: x, y1: ptop, y2: pbot, class: `vline ${v.cls || ""}` });
      for (const [a, b] of Object.entries(v.data || {})) line.setAttribute(`data-${a}`, b);
      g.append(line);
      if (k === 0 && v.label) {
        const anchor = x > (left + W - right) / 2 ? "end" : "start";
        g.append(svg("text", { x: x + (anchor === "end" ? -4 : 4), y: ptop + 13 + 14 * row, class: `vlabel ${v.cls || ""}`, "text-anchor": anchor }, v.label));
      }
    }
    for (const m of panel.marks || []) {
      if (!(m.x >= xr[0] && m.x <= xr[1]) || !finite(m.y)) continue;
      const x = sx(m.x);
      const y = sy(m.y);
      const mark = svg("g", { class: `mark ${m.cls || ""}` });
      for (const [a, b] of Object.entries(m.data || {})) mark.setAttribute(`data-${a}`, b);
      mark.append(svg("circle", { cx: x, cy: y, r: 4.5 }));
      if (m.label) {
        const anchor = x > (left + W - right) / 2 ? "end" : "start";
        const ty = y - 8 < ptop + 12 ? y + 16 : y - 8;
        mark.append(svg("text", { x: x + (anchor === "end" ? -7 : 7), y: ty, "text-anchor": anchor }, m.label));
      }
      g.append(mark);
    }
    g.append(svg("text", { x: 12, y: (ptop + pbot) / 2, class: "axis-label", transform: `rotate(-90 12 ${(ptop + pbot) / 2})`, "text-anchor": "middle" }, panel.ylabel || ""));
    if (k === spec.panels.length - 1) {
      for (const t of xt) g.append(svg("text", { x: sx(t), y: pbot + 15, class: "tick", "text-anchor": "middle" }, fmt(t, 3)));
      g.append(svg("text", { x: (left + W - right) / 2, y: pbot + 32, class: "axis-label", "text-anchor": "middle" }, spec.xlabel || ""));
    }
    root.append(g);
    y0 = pbot + gap;
  });
  return root;
}

const mounted = new WeakMap();
const observer =
  typeof ResizeObserver === "undefined"
    ? null
    : new ResizeObserver((entries) => {
        for (const entry of entries) {
          const state = mounted.get(entry.target);
          if (!state) continue;
          const w = Math.round(entry.contentRect.width);
          // Redraw on a change of width only, after this frame (the height follows).
          if (w === 0 || Math.abs(w - state.width) < 2) continue; // hidden, or the same width
          requestAnimationFrame(() => render(entry.target));
        }
      });

function render(container) {
  const state = mounted.get(container);
  if (!state) return;
  const w = container.clientWidth || 600;
  state.width = w;
  container.replaceChildren(draw(state.spec, w));
}

/** Draw `spec` into `container` and keep it drawn at the container's width. */
export function mount(container, spec) {
  mounted.set(container, { spec, width: 0 });
  render(container);
  if (observer) observer.observe(container);
}
