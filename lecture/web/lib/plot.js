// lib/plot.js: owns drawing the plot data the server computes (lecture/model/plotdata.py plot_data). Line
// plots (term curves, albedo, tone curve) are uPlot charts (node_modules/uplot, loaded by the page's
// vendor script tag as the global uPlot, /vendor/uplot/uPlot.iife.min.js): axes, log scales, legend,
// cursor; the polar plot (uPlot has no polar axes) is drawn here on the canvas. The numbers come from
// the server, never from here.
//
// Exports: draw(canvas, data, pins), readout(canvas, data, event), fmt(v), title(kind), summary(data)
// and table(data) (the plot in words, for screen readers), minTextPx()
// and MIN_TEXT_PX; redrawAll(); bind() / unbind() redraw every chart when the window or reveal.js
// resizes; chart(canvas), legendLayout(canvas) and drawMs (the time of each draw) for the tests and
// `make bench`. The caller's canvas keeps its place and size in the layout; a line plot's uPlot chart
// lies over it (pointer events go to the canvas).
//
// Readable: every text is sized from the on-screen scale of the slide (reveal.js scales it) so that
// it is at least MIN_TEXT_PX on screen, and drawn at devicePixelRatio x that scale. minTextPx()
// returns the smallest on-screen size (CSS px of the viewport) of the text the plots drew last.
import { fmt as fmtNumber } from "./dom.js";
export const MIN_TEXT_PX = 14;
const SLIDE_TEXT_PX = 21;  // slide px (the 1920x1080 layout): 14 px on screen at 1280x720
const BG = "#16171a", FG = "#e8e8e8", MUTED = "#b9bcc2", GRID = "rgba(255,255,255,0.13)";
const PALETTE = ["#ffd166", "#4cc9f0", "#f72585", "#80ed99", "#ff9f1c", "#c77dff"];
const CHANNEL = { R: "#ff6b6b", G: "#51cf66", B: "#5c9dff" };  // channels of a coloured value, on the dark page
const PIN_COLORS = ["#9aa0a6", "#8fb3e8", "#d2a8e0", "#b6d69a"];
const PIN_DASH = [7, 5];
const MARK_COLOR = { light: "#ffd166", l: "#ffd166", normal: "#ffffff", n: "#ffffff", mirror: "#4dd6e0", reflect: "#4dd6e0", view: "#c77dff" };
const TITLES = { polar: "Polar plot, plane of incidence", curve_D: "D against \u03b8h", curve_G: "G1 against \u03b8",
  curve_F: "F against \u03b8", curve_F_edge: "The metal's F against \u03b8: exact, Schlick, F82-tint", albedo: "Directional albedo (F = 1)", tone_curve: "Tone curve: displayed value against radiance", lobe: "3D lobe (drag to rotate)" };
const STATES = new Map();  // canvas -> {kind, data, pins, u, host, minPx}

const isLog = (d) => !!(d.log || (d.options && d.options.log) || (d.scale && d.scale.log));
const finite = (a) => a.filter((v) => Number.isFinite(v));
// tick and readout numbers: three significant digits, a dash for a missing value
export const fmt = (v) => (v == null || !Number.isFinite(v) ? "\u2013" : fmtNumber(v, { digits: 3, exp: 1, small: 1e-2 }));

// ---- on-screen scale and text size ----
function screen(el) {
  const r = el.getBoundingClientRect(), w = el.offsetWidth;
  let s = w > 0 && r.width > 0 ? r.width / w : 1;
  if (!(s > 0.05 && s < 20)) s = 1;
  const dpr = window.devicePixelRatio || 1;
  // integer CSS px (uPlot scales "Npx" fonts by its pixel ratio) that are >= MIN_TEXT_PX on screen,
  // and no smaller than SLIDE_TEXT_PX of the slide: on a larger screen the text grows with the slide
  // (the layout is the same at every size, so its legends fit as they fit at 1280x720). On a screen
  // of more than one device pixel per CSS px (a page zoomed to 200 %: a 1280x720 window is a
  // 640x360 viewport at ratio 2) the minimum is in device pixels: reveal.js scales the slide to the
  // window, so its text keeps its size on the screen, and the plots keep theirs with it
  const px = (min) => Math.max(Math.ceil((min - 1e-6) / (s * Math.max(1, dpr))), min === MIN_TEXT_PX ? SLIDE_TEXT_PX : SLIDE_TEXT_PX + 1);
  return { s, dpr, ratio: dpr * s, tick: px(MIN_TEXT_PX), label: px(MIN_TEXT_PX + 1) };
}
const font = (px, weight = "") => `${weight ? weight + " " : ""}${px}px sans-serif`;

function luminanceHex(c) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(c || "");
  if (!m) return 0.5;
  const lin = (v) => { v /= 255; return v <= 0.04045 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
  return 0.2126 * lin(parseInt(m[1], 16)) + 0.7152 * lin(parseInt(m[2], 16)) + 0.0722 * lin(parseInt(m[3], 16));
}
// a line too dark to see on the dark background gets a light casing under it (it keeps its colour)
const needsCasing = (c) => (luminanceHex(c) + 0.05) / (luminanceHex(BG) + 0.05) < 2.2;

function markList(data) {
  const out = [];
  for (const [k, v] of Object.entries(data.marks || {})) {
    if (typeof v === "number") out.push({ name: k, label: k, x: v });
    else if (v && typeof v === "object" && typeof v.x === "number") out.push({ name: k, label: v.label || k, x: v.x });
    else if (v && typeof v === "object" && typeof v.y === "number") out.push({ name: k, label: v.label || k, y: v.y });
    else if (v && typeof v === "object" && typeof v.angle === "number") out.push({ name: k, label: v.label || k, x: v.angle });
  }
  return out;
}

// ---- line plots: uPlot ----
function seriesSpecs(data, pins) {
  // the series in drawing order: pins (dashed, muted), the data's series, y-valued marks (horizontal)
  const specs = [];
  pins.forEach((p, ip) => p.series.forEach((s, i) => specs.push({ src: p, y: s.y, label: `pin ${ip + 1}: ${s.label || "y"}`,
    stroke: PIN_COLORS[(ip + i) % PIN_COLORS.length], width: 1.6, dash: PIN_DASH, pin: true, marker: s.marker || null })));
  let free = 0;
  data.series.forEach((s) => {
    const stroke = s.channel && CHANNEL[s.channel] ? CHANNEL[s.channel] : s.color || (s.current ? FG : PALETTE[free++ % PALETTE.length]);
    specs.push({ src: data, y: s.y, label: s.legend || s.label || "y", stroke, width: s.current || data.series.length < 4 ? 2.6 : 2.0,
      dash: s.dash && s.dash.length ? s.dash : null, marker: s.marker || null, casing: needsCasing(stroke), band: s.y_lo && s.y_hi ? [s.y_lo, s.y_hi] : null, serie: s });
  });
  for (const m of markList(data)) {
    if (typeof m.y !== "number") continue;
    specs.push({ src: data, y: data.x.map(() => m.y), label: m.label, stroke: MUTED, width: 1.5, dash: [3, 4], mark: m });
  }
  return specs;
}

function aligned(data, specs) {
  // uPlot wants one x array: join the pins' x grids (they can differ, e.g. curve_D's) with the data's
  const srcs = [...new Set(specs.map((s) => s.src))];
  const log = isLog(data);
  const clean = (y) => y.map((v) => (Number.isFinite(v) && (!log || v > 0) ? v : null));
  const tables = srcs.map((src) => [src.x, ...specs.filter((s) => s.src === src).map((s) => clean(s.y))]);
  const order = srcs.flatMap((src) => specs.filter((s) => s.src === src));
  const joined = tables.length === 1 ? tables[0] : uPlot.join(tables);
  const out = [joined[0]];
  for (const s of specs) out.push(joined[1 + order.indexOf(s)]);
  return out;
}

function yRange(data, specs) {
  const sc = data.scale || {};
  if (isLog(data)) {
    const top = sc.top || Math.max(...specs.flatMap((s) => finite(s.y)), 1e-12);
    return [sc.bottom || top * 1e-3, top];
  }
  if (["curve_G", "curve_F", "curve_F_edge", "tone_curve"].includes(data.kind)) return [0, 1.05];
  if (data.kind === "albedo") return [0, Math.max(1.08, (sc.top || 0) * 1.02)];  // a BRDF of one's own may pass 1
  const top = Math.max(...specs.flatMap((s) => finite(s.y)), 1e-12);
  return [Math.min(0, ...specs.flatMap((s) => finite(s.y))), top * 1.08];
}

function lineOpts(st, data, specs, W, H, sc) {
  const log = isLog(data);
  const tickFont = font(sc.tick), labelFont = font(sc.label);
  // an axis label too long for its side is cut to its symbol (the part before ':'); the caption and readout say the rest
  const meas = document.createElement("canvas").getContext("2d"); meas.font = labelFont;
  const fit = (t, room) => (t && meas.measureText(t).width > room ? t.split(":")[0] : t || "");
  const xLabel = fit(data.x_label, W - 16), yLabel = fit(data.y_label, H - 60);
  const xr = [Math.min(...finite(data.x)), Math.max(...finite(data.x))];
  const sizes = new Map();  // tick labels -> the axis's size: a drag redraws the same labels often
  let widest = 0;  // the axis only grows while this chart lives: a narrower one would resize the chart
  const axisSize = (u, values, i, cycle) => {
    const a = u.axes[i];
    if (cycle > 1) return a._size;
    const key = (values || []).join("|");
    if (!sizes.has(key)) {
      u.ctx.font = a.font[0];
      const w = Math.max(0, ...(values || []).map((v) => u.ctx.measureText(v).width)) / sc.dpr;
      if (sizes.size > 256) sizes.clear();
      sizes.set(key, Math.ceil(w + 6 + 6 + 4));  // widest tick label, tick and gaps: labels never overlap the ticks
    }
    // (uPlot reallocates its canvas and moves its layers whenever an axis's size changes: during
    // a drag through 0.5 and 1e+3 that was a canvas resize and a relayout every few frames)
    return (widest = Math.max(widest, sizes.get(key)));
  };
  return {
    width: W, height: H,
    padding: [sc.tick + 10, Math.ceil(sc.tick * 1.3), 4, 4],  // top: a row for the x marks' labels
    legend: { show: true, live: false, markers: { width: 0 } },
    cursor: { drag: { x: false, y: false }, points: { size: Math.ceil(sc.tick * 0.6) }, bind: { mousemove: () => null, mouseleave: () => null, mouseenter: () => null, mousedown: () => null, mouseup: () => null, dblclick: () => null } },
    scales: { x: { time: false, range: xr }, y: log ? { distr: 3, log: 10, range: yRange(data, specs) } : { range: yRange(data, specs) } },
    axes: [
      { stroke: MUTED, font: tickFont, labelFont, label: xLabel, labelSize: sc.label + 8, size: sc.tick + 12,
        grid: { stroke: GRID, width: 1 }, ticks: { stroke: GRID, width: 1, size: 5 }, gap: 4, space: sc.tick * 4 },
      { stroke: MUTED, font: tickFont, labelFont, label: yLabel, labelSize: sc.label + 8, size: axisSize, gap: 6,
        grid: { stroke: GRID, width: 1 }, ticks: { stroke: GRID, width: 1, size: 6 }, space: sc.tick * 2.2,
        values: log ? (_u, splits) => splits.map((v) => (Math.abs(Math.log10(v) - Math.round(Math.log10(v))) < 1e-6 ? fmt(v) : "")) : (_u, splits) => splits.map(fmt) },
    ],
    series: [{ label: data.x_label || "x" }, ...specs.map((s) => ({ label: s.label, stroke: s.stroke, width: s.width, dash: s.dash || undefined, spanGaps: true, points: { show: false } }))],
    hooks: { drawAxes: [(u) => underlay(u, st)], draw: [(u) => overlay(u, st)] },
  };
}

function underlay(u, st) {
  // under the curves: the plastic range (a band), casings of lines too dark for the background
  const g = u.ctx, specs = st.specs;
  g.save();
  g.beginPath(); g.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height); g.clip();
  const X = (x) => u.valToPos(x, "x", true), Y = (y) => u.valToPos(y, "y", true);
  specs.forEach((s) => {
    if (!s.band || s.src !== st.data) return;
    const [lo, hi] = s.band, xs = s.src.x;
    g.beginPath();
    xs.forEach((x, j) => (j ? g.lineTo(X(x), Y(hi[j])) : g.moveTo(X(x), Y(hi[j]))));
    for (let j = xs.length - 1; j >= 0; j--) g.lineTo(X(xs[j]), Y(lo[j]));
    g.closePath(); g.fillStyle = "rgba(200,200,210,0.22)"; g.fill();
  });
  specs.forEach((s) => {
    if (!s.casing) return;
    g.beginPath();
    let on = false;
    s.src.x.forEach((x, j) => { const y = s.y[j]; if (!Number.isFinite(y)) { on = false; return; }
      on ? g.lineTo(X(x), Y(y)) : g.moveTo(X(x), Y(y)); on = true; });
    g.strokeStyle = "rgba(190,195,205,0.85)"; g.lineWidth = (s.width + 2.4) * st.sc.dpr; g.setLineDash([]); g.stroke();
  });
  g.restore();
}

function overlay(u, st) {
  // x-valued marks: vertical lines, labelled in the row above the plot area (never over a curve),
  // moved apart when two labels would overlap; the current points as dots
  const g = u.ctx, data = st.data, sc = st.sc, r = sc.dpr;
  const X = (x) => u.valToPos(x, "x", true), Y = (y) => u.valToPos(y, "y", true);
  const top = u.bbox.top, bottom = u.bbox.top + u.bbox.height, fpx = Math.round(sc.tick * r);
  g.save();
  g.font = `${fpx}px sans-serif`; g.textBaseline = "bottom";
  const placed = [];
  let minPx = Infinity;
  const marks = [];  // marks at the same place share one label ("L = 1, clips")
  for (const m of markList(data)) {
    if (!(typeof m.x === "number" && m.x >= u.scales.x.min && m.x <= u.scales.x.max)) continue;
    const same = marks.find((o) => Math.abs(X(o.x) - X(m.x)) < 1);
    if (same) same.label += ", " + m.label; else marks.push({ ...m });
  }
  for (const m of marks) {
    const x = X(m.x), col = MARK_COLOR[m.name] || "#ffffff";
    g.strokeStyle = col; g.lineWidth = 1.2 * r; g.setLineDash([3 * r, 4 * r]);
    g.beginPath(); g.moveTo(x, top); g.lineTo(x, bottom); g.stroke(); g.setLineDash([]);
    const w = g.measureText(m.label).width;
    let left = Math.min(Math.max(x - w / 2, u.bbox.left), u.bbox.left + u.bbox.width - w);
    for (const p of placed) if (left < p.right + 4 * r && left + w > p.left - 4 * r) left = p.right + 6 * r;
    if (left + w > g.canvas.width) continue;  // no room: the legend and readout still name it
    placed.push({ left, right: left + w });
    g.fillStyle = col; g.textAlign = "left"; g.fillText(m.label, left, top - 3 * r);
    minPx = Math.min(minPx, fpx / sc.dpr);
  }
  // markers along the curves that have one (lecture/model/plotdata.py: told apart without colour)
  st.specs.forEach((sp, k) => {
    if (!sp.marker) return;
    const at = sp.src.x.map((x, j) => { const y = sp.y[j]; return Number.isFinite(y) && (!isLog(data) || y > 0) ? [X(x), Y(y)] : null; });
    g.save(); g.beginPath(); g.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height); g.clip();
    markersAlong(g, at, sp.marker, sp.stroke, Math.max(3, sc.tick * 0.22) * r, k);
    g.restore();
  });
  const cur = data.current || {};
  const pts = cur.points || (typeof cur.x === "number" && typeof cur.y === "number" ? [{ x: cur.x, y: cur.y }] : []);
  for (const p of pts) {
    if (!(Number.isFinite(p.x) && Number.isFinite(p.y)) || (isLog(data) && p.y <= 0)) continue;
    g.beginPath(); g.arc(X(p.x), Y(p.y), 4.5 * r, 0, 2 * Math.PI); g.fillStyle = FG; g.fill();
    g.lineWidth = 1.5 * r; g.strokeStyle = BG; g.stroke();
  }
  g.restore();
  st.markPx = minPx;
  report(st);
}

// a marker's shape at (x, y), radius r, in the current fill and stroke colour
function drawMarker(g, shape, x, y, r) {
  g.beginPath();
  if (shape === "circle") g.arc(x, y, r, 0, 2 * Math.PI);
  else if (shape === "square") g.rect(x - r * 0.85, y - r * 0.85, 1.7 * r, 1.7 * r);
  else if (shape === "triangle") { g.moveTo(x, y - r * 1.1); g.lineTo(x + r, y + r * 0.75); g.lineTo(x - r, y + r * 0.75); g.closePath(); }
  else if (shape === "diamond") { g.moveTo(x, y - r * 1.2); g.lineTo(x + r, y); g.lineTo(x, y + r * 1.2); g.lineTo(x - r, y); g.closePath(); }
  if (shape === "cross") {
    g.save(); g.lineWidth = r * 0.6; g.setLineDash([]);
    g.moveTo(x - r, y - r); g.lineTo(x + r, y + r); g.moveTo(x + r, y - r); g.lineTo(x - r, y + r); g.stroke(); g.restore();
  } else g.fill();
}
// markers along a curve (points [X, Y] or null): about a dozen, each series' shifted a little so
// that markers of curves that run together do not sit on one another
function markersAlong(g, pts, shape, color, r, k = 0) {
  const n = pts.length, step = Math.max(1, Math.floor(n / 12)), phase = Math.floor(((k * 0.37) % 1) * step);
  g.fillStyle = color; g.strokeStyle = color; g.setLineDash([]);
  for (let j = phase; j < n; j += step) if (pts[j]) drawMarker(g, shape, pts[j][0], pts[j][1], r);
}
const MARKER_GLYPH = { circle: "\u25cf", square: "\u25a0", triangle: "\u25b2", diamond: "\u25c6", cross: "\u2715" };
// a legend row's sample of its curve: the line's dash pattern (a CSS gradient of one period) and its marker
function legendMarker(mk, s) {
  const w = Math.max(2, Math.round(s.width)), c = s.stroke;
  const dash = s.dash && s.dash.length ? s.dash : null;
  let line = `linear-gradient(${c}, ${c})`, size = "100%";
  if (dash) {
    const period = dash.reduce((a, b) => a + b, 0) * (dash.length % 2 ? 2 : 1), stops = [];
    let at = 0;
    (dash.length % 2 ? [...dash, ...dash] : dash).forEach((v, i) => { stops.push(`${i % 2 ? "transparent" : c} ${at}px ${at + v}px`); at += v; });
    line = `linear-gradient(90deg, ${stops.join(", ")})`; size = `${period}px`;
  }
  mk.style.border = "0";
  mk.style.background = `${line} left center / ${size} ${w}px repeat-x${s.casing ? ", rgba(190,195,205,0.85)" : ""}`;
  mk.style.color = c;
  // the marker is drawn by CSS (plot.css), not text: a symbol, no word for the page's text report
  if (s.marker) mk.dataset.glyph = MARKER_GLYPH[s.marker] || ""; else delete mk.dataset.glyph;
  mk.classList.toggle("with-marker", !!s.marker);
}

function report(st) {
  st.minPx = Math.min(st.basePx ?? Infinity, st.markPx ?? Infinity);
  if (st.canvas) writeMinPx(st.canvas, st.minPx);
}
// the smallest text drawn, on the canvas for the page's report (written only when it changes: a
// drag redraws with the same sizes)
function writeMinPx(canvas, minPx) {
  const px = Number.isFinite(minPx) ? minPx.toFixed(2) : null;
  if (px !== null && canvas.dataset.minTextPx !== px) canvas.dataset.minTextPx = px;
}

function ensureHost(canvas, st) {
  if (st.host) return st.host;
  const fig = canvas.parentElement;
  if (fig && getComputedStyle(fig).position === "static") fig.style.position = "relative";
  const host = document.createElement("div");
  host.className = "pbr-uplot";
  host.setAttribute("aria-hidden", "true");  // the canvas's description says what it shows (demo/plotpanes.js)
  canvas.after(host);
  canvas.classList.add("under-chart");
  st.host = host;
  canvas.addEventListener("mousemove", (e) => cursorAt(canvas, e));
  canvas.addEventListener("mouseleave", () => st.u && st.u.setCursor({ left: -10, top: -10 }));
  if (window.ResizeObserver) {  // the canvas's box, or its panel's (the canvas may move in it), changed
    const ro = new ResizeObserver(() => { if (st.layout) st.layout.ok = false; if (st.data) redraw(canvas); });
    ro.observe(canvas);
    if (fig) ro.observe(fig);
  }
  return host;
}

function cursorAt(canvas, e) {
  const st = STATES.get(canvas);
  if (!st || !st.u) return;
  const over = st.u.over.getBoundingClientRect(), s = innerScale(st);
  st.u.setCursor({ left: (e.clientX - over.left) / s, top: (e.clientY - over.top) / s });
}

// the chart's box, over the canvas, is undone the slide's scale (transform: scale(1/s)), so inside
// it a CSS px is a screen px: uPlot draws at devicePixelRatio (its own pixel ratio, global in
// the npm build), fonts are given in screen px, and its mouse mapping holds
const innerScale = (st) => { const r = st.host.getBoundingClientRect(); return st.host.offsetWidth > 0 && r.width > 0 ? r.width / st.host.offsetWidth : 1; };

// The layout (the canvas's box, the slide's scale) is measured once and again only after a resize
// (window, reveal.js, the canvas's own box): during a drag a draw reads and writes no layout.
function layout(canvas, st) {
  if (st.layout && st.layout.ok) return st.layout;
  const outer = screen(canvas), host = ensureHost(canvas, st);
  const Wc = canvas.offsetWidth, Hc = canvas.offsetHeight;
  if (!(Wc > 0 && Hc > 0)) return null;
  const W = Math.round(Wc * outer.s), H = Math.round(Hc * outer.s);
  Object.assign(host.style, { left: canvas.offsetLeft + "px", top: canvas.offsetTop + "px", width: W + "px", height: H + "px",
    transform: `scale(${1 / outer.s})`, transformOrigin: "0 0" });
  const inner = innerScale(st);  // 1, unless the page zooms in a way a transform cannot undo
  // (the minimum in device pixels where there are more than one per CSS px, as screen() says)
  const onScreen = (min) => Math.max(min / Math.max(1, outer.dpr), Math.round((min === MIN_TEXT_PX ? SLIDE_TEXT_PX : SLIDE_TEXT_PX + 1) * outer.s));
  const sc = { s: inner, dpr: outer.dpr, ratio: outer.dpr, tick: Math.ceil((onScreen(MIN_TEXT_PX) - 1e-6) / inner),
    label: Math.ceil((onScreen(MIN_TEXT_PX + 1) - 1e-6) / inner) };
  host.style.setProperty("--plot-text", sc.tick + "px");
  // the readout under the plot is in the slide's scale
  if (canvas.parentElement) canvas.parentElement.style.setProperty("--plot-text", outer.tick + "px");
  canvas.getContext("2d").clearRect(0, 0, canvas.width, canvas.height);
  return (st.layout = { ok: true, W, H, sc });
}

function drawLine(canvas, data, pins, st) {
  const L = layout(canvas, st);
  if (!L) return;
  const { W, H, sc } = L, host = st.host;
  const specs = seriesSpecs(data, pins);
  st.specs = specs; st.data = data; st.sc = sc;
  // what needs a new chart: the series' number and styles, the axes, the size; a label that
  // changes with a slider ("D, alpha = 0.09") is updated in place
  const sig = JSON.stringify([specs.map((s) => [!!s.pin, s.stroke, s.dash, s.marker, s.serie ? s.serie.material : s.mark && s.mark.name]), isLog(data), data.kind, data.x_label, data.y_label, sc.tick, sc.ratio]);
  const values = aligned(data, specs);
  if (st.u && st.sig === sig && st.W === W && st.H === H) {
    const yr = yRange(data, specs);
    const rows = st.u.root.querySelectorAll(".u-legend .u-series");
    specs.forEach((p, i) => {
      const row = rows[i], old = st.specs0 && st.specs0[i];
      if (!row || !old || old.label === p.label) { if (old) p.shown = old.shown; return; }
      p.shown = old.shown === old.label ? p.label : old.shown;
      st.u.series[i + 1].label = p.shown; row.dataset.label = p.label;
      row.querySelector(".u-label").textContent = p.shown;
    });
    st.specs0 = specs;
    st.u.batch(() => {
      st.u.setData(values, false);
      st.u.setScale("x", { min: Math.min(...finite(data.x)), max: Math.max(...finite(data.x)) });
      st.u.setScale("y", { min: yr[0], max: yr[1] });
    });
  } else {
    // the legend sits under the chart inside the canvas's box and the chart gets what is left.
    // Where that leaves the chart too little: shorter labels (a material's name, * for the
    // luminance of an RGB F0, said once in a note), then, in a wide box, a column beside the chart
    const build = (short) => {
      if (st.u) st.u.destroy();
      host.classList.remove("side");
      specs.forEach((p) => { p.shown = short && p.serie && p.serie.material ? p.serie.material + (p.serie.channel === "luminance" ? "*" : "") : p.label; });
      st.u = new uPlot(lineOpts(st, data, specs.map((p) => ({ ...p, label: p.shown })), W, Math.max(60, H - 10), sc), values, host);
      const leg = st.u.root.querySelector(".u-legend tbody");
      if (leg && specs.some((p) => p.shown.endsWith("*"))) {
        const tr = document.createElement("tr"); tr.className = "pbr-note";
        tr.innerHTML = '<th><div class="u-label">* luminance of an RGB F0</div></th>'; leg.append(tr);
      }
      return st.u.root.querySelector(".u-legend");
    };
    // below or beside (in as many columns as its height needs), with the full or (materials) the
    // short labels: whichever leaves the more useful plot area (a chart much wider than tall shows
    // its curves no better: width counts up to 2.5 times the height); the full labels unless the
    // short ones leave clearly more
    const measure = (leg, short) => {
      const lh = leg ? leg.offsetHeight : 0;
      const rows = leg ? [...leg.querySelectorAll("tr")] : [], series = rows.filter((r) => !r.classList.contains("pbr-note"));
      const colW = Math.max(0, ...series.map((r) => r.offsetWidth)) + 16, rowH = Math.max(1, ...series.map((r) => r.offsetHeight));
      // the note wraps to the column's width (two rows)
      const perCol = Math.max(1, Math.floor((H - 6) / rowH)), cols = Math.ceil((rows.length + (rows.length > series.length ? 1 : 0)) / perCol);
      const legW = cols * colW;
      // the room the axes take, as this chart measured it (its canvas is W x (H - 10))
      const axesW = Math.max(0, W - st.u.bbox.width / sc.dpr), axesH = Math.max(0, H - 10 - st.u.bbox.height / sc.dpr);
      const useful = (w, h) => Math.min(Math.max(0, w), 2.5 * Math.max(0, h)) * Math.max(0, h);
      const below = useful(W - axesW, H - lh - axesH), beside = leg && legW <= 0.6 * W ? useful(W - legW - axesW, H - axesH) : 0;
      return { short, W, H, lh, legW, colW, perCol, cols, below, beside, side: beside > 1.15 * below, best: Math.max(below, beside) };
    };
    let leg = build(false), choice = measure(leg, false);
    if (leg && specs.some((p) => p.serie && p.serie.material)) {
      const long = choice, legS = build(true), shortC = measure(legS, true);
      if (shortC.best > 1.15 * long.best) { leg = legS; choice = shortC; } else leg = build(false);
    }
    const { legW, colW, perCol, lh } = choice;
    st.legendChoice = choice;
    if (choice.side) {
      host.classList.add("side");
      leg.style.width = legW + "px";
      leg.style.setProperty("--legend-rows", perCol);
      leg.style.setProperty("--legend-col", colW - 12 + "px");
      st.u.setSize({ width: W - legW, height: H - 2 });
    } else st.u.setSize({ width: W, height: Math.max(40, H - lh - 2) });
    {  // an axis label longer than its side is cut: to the part before ':', before its unit ' (',
      // to its last word (the symbol: "E(n.v)"), else left out (the caption and readout name it)
      const m = document.createElement("canvas").getContext("2d"); m.font = font(sc.label);
      let fit = true;
      for (const [i, room] of [[0, st.u.bbox.width / sc.dpr - 8], [1, st.u.bbox.height / sc.dpr - 8]]) {
        const a = st.u.axes[i], full = a.label;
        const cuts = [(t) => t.split(":")[0], (t) => t.split(" (")[0], (t) => t.trim().split(/\s+/).pop(), () => ""];
        for (const cut of cuts) if (a.label && m.measureText(a.label).width > room) a.label = cut(a.label);
        if (a.label !== full) st.u.redraw(false, true);
        fit = fit && m.measureText(a.label).width <= room + 0.5;
      }
      canvas.dataset.axisLabelsFit = fit ? "yes" : "no";
    }
    st.fits = !(leg && (host.classList.contains("side") ? leg.offsetHeight > H + 1 : leg.offsetHeight > 0.6 * H));
    canvas.dataset.plotFits = st.fits ? "yes" : "no";  // no: the box is too small for the chart and its legend at this text size
    st.sig = sig; st.W = W; st.H = H; st.specs0 = specs;
    // the legend's rows (uPlot leaves out the x series when the legend is not live)
    st.u.root.querySelectorAll(".u-legend .u-series").forEach((row, i) => {
      const s = specs[i], mk = row.querySelector(".u-marker");
      if (!s) return;
      if (mk) legendMarker(mk, s);
      row.dataset.stroke = s.stroke;
      row.dataset.label = s.label;
      if (s.serie && s.serie.material) row.dataset.material = s.serie.material;
      if (s.mark) row.dataset.mark = s.mark.name;
    });
    const legPx = [...st.u.root.querySelectorAll(".u-legend .u-label")].map((e) => parseFloat(getComputedStyle(e).fontSize) * sc.s);
    const axisPx = Math.min(...st.u.axes.map((a) => Math.min(a.font[1], a.labelFont[1]))) / sc.dpr;
    st.basePx = Math.min(axisPx, ...legPx);
  }
  report(st);
}

// ---- the polar plot: drawn here ----
function drawPolar(canvas, data, pins, st) {
  if (!(st.layout && st.layout.ok)) {
    const sc = screen(canvas), Wc = canvas.offsetWidth, Hc = canvas.offsetHeight;
    if (!(Wc > 0 && Hc > 0)) return;
    st.layout = { ok: true, sc, Wc, Hc };
    if (!st.observed && window.ResizeObserver) {
      st.observed = true;
      new ResizeObserver(() => { st.layout.ok = false; if (st.data) redraw(canvas); }).observe(canvas);
    }
  }
  const { sc, Wc, Hc } = st.layout;
  const r = sc.ratio, W = Math.round(Wc * r), H = Math.round(Hc * r);
  if (canvas.width !== W || canvas.height !== H) { canvas.width = W; canvas.height = H; }
  const g = canvas.getContext("2d", { alpha: false });  // opaque: it fills its background
  g.clearRect(0, 0, W, H); g.fillStyle = BG; g.fillRect(0, 0, W, H);
  const fpx = Math.round(sc.tick * r), lh = fpx * 1.25;
  g.font = `${fpx}px sans-serif`; g.textBaseline = "alphabetic";
  const log = isLog(data), scl = data.scale || {};
  const all = [data, ...pins].flatMap((d) => d.series.flatMap((s) => finite(s.y)));
  const top = log ? (scl.top || Math.max(...all, 1e-12)) : Math.max(...all, 1e-12);
  const dec = scl.decades || 3, bottom = top * 10 ** -dec;
  const rr0 = (y) => (log ? Math.max(0, Math.log10(Math.max(y, 1e-300) / bottom)) / dec : Math.max(0, y) / top);
  // legend lines (series and marks), top left and top right, outside the half disc
  const specs = [];
  pins.forEach((p, ip) => p.series.forEach((s, i) => specs.push({ d: p, s, label: `pin ${ip + 1}: ${s.label}`, color: PIN_COLORS[(ip + i) % PIN_COLORS.length], width: 1.6 * r,
    dash: PIN_DASH.map((v) => v * r), marker: s.marker || null })));
  let free = 0;
  data.series.forEach((s) => specs.push({ d: data, s, label: s.label, color: s.channel && CHANNEL[s.channel] ? CHANNEL[s.channel] : s.color || PALETTE[free++ % PALETTE.length],
    width: 2.6 * r, dash: (s.dash || []).map((v) => v * r), marker: s.marker || null }));
  const marks = markList(data).filter((m) => typeof m.x === "number" && m.x >= -90 && m.x <= 90);
  const letter = { light: "l", normal: "n", mirror: "r" };
  const left = [`${log ? `log, ${dec} decades, ` : ""}max ${fmt(top)}`];
  const right = specs.map((p) => ({ text: p.label, color: p.color, dash: p.dash, marker: p.marker }));
  // the marks: letters at the rim, and one row under the horizon saying their angles
  const bottomRow = marks.map((m) => ({ text: `${letter[m.name] || m.name} ${fmt(m.x)}\u00b0`, color: MARK_COLOR[m.name] || "#80ed99" }));
  const pad = 6 * r, sw = 2.2 * fpx;
  const wL = Math.max(...left.map((t) => g.measureText(t).width)), wR = Math.max(...right.map((t) => g.measureText(t.text).width)) + sw + pad;
  const hL = left.length * lh + pad, hR = right.length * lh + pad;
  // the disc: centred at the bottom, as large as fits beside the rim letters and clear of both legends
  const cx = W / 2, cy = H - fpx * 1.7;
  let rad = Math.min(W / 2 - fpx * 1.4, cy - fpx * 1.6);
  const clear = (bx0, by0, bx1, by1) => { const nx = Math.max(bx0, Math.min(cx, bx1)), ny = Math.max(by0, Math.min(cy, by1)); return Math.hypot(nx - cx, ny - cy); };
  rad = Math.max(20 * r, Math.min(rad, clear(0, 0, wL + pad, hL) - fpx * 1.4, clear(W - wR - pad, 0, W, hR) - fpx * 1.4));
  const rr = (y) => rr0(y) * rad;
  canvas._map = { cx, cy, rad, rr, W, H };
  g.strokeStyle = "#444"; g.lineWidth = r;
  for (let i = 1; i <= 4; i++) { g.beginPath(); g.arc(cx, cy, (rad * i) / 4, Math.PI, 2 * Math.PI); g.stroke(); }
  g.beginPath(); g.moveTo(cx - rad, cy); g.lineTo(cx + rad, cy); g.stroke();
  const pt = (deg, R) => [cx + R * Math.sin((deg * Math.PI) / 180), cy - R * Math.cos((deg * Math.PI) / 180)];
  for (const p of specs) {
    g.strokeStyle = p.color; g.lineWidth = p.width; g.setLineDash(p.dash); g.beginPath();
    p.d.x.forEach((x, j) => { const [X, Y] = pt(x, rr(p.s.y[j])); j ? g.lineTo(X, Y) : g.moveTo(X, Y); });
    g.stroke(); g.setLineDash([]);
    if (p.marker) markersAlong(g, p.d.x.map((x, j) => pt(x, rr(p.s.y[j]))), p.marker, p.color, fpx * 0.24, specs.indexOf(p));
  }
  const rim = [];
  for (const m of marks) {
    const col = MARK_COLOR[m.name] || "#80ed99";
    const [X, Y] = pt(m.x, rad);
    g.strokeStyle = col; g.lineWidth = 1.5 * r; g.setLineDash([4 * r, 3 * r]);
    g.beginPath(); g.moveTo(cx, cy); g.lineTo(X, Y); g.stroke(); g.setLineDash([]);
    // the rim letter just outside the disc, pushed outwards while it would cover another
    const t = letter[m.name] || m.name, w = g.measureText(t).width;
    let R = rad + fpx * 0.8, box;
    for (let k = 0; k < 4; k++) {
      const [lx, ly] = pt(m.x, R);
      box = [lx - w / 2, ly - fpx / 2, lx + w / 2, ly + fpx / 2];
      if (!rim.some((b) => box[0] < b[2] && box[2] > b[0] && box[1] < b[3] && box[3] > b[1])) break;
      R += fpx;
    }
    rim.push(box);
    g.fillStyle = col; g.textAlign = "center"; g.textBaseline = "middle"; g.fillText(t, (box[0] + box[2]) / 2, (box[1] + box[3]) / 2);
  }
  g.textBaseline = "alphabetic";
  g.fillStyle = MUTED; g.textAlign = "left";
  left.forEach((t, i) => g.fillText(t, pad, pad + fpx + i * lh));
  g.textAlign = "left";
  right.forEach((t, i) => {
    const y = pad + fpx + i * lh, x0 = W - wR;
    g.strokeStyle = t.color; g.lineWidth = 2.4 * r; g.setLineDash(t.dash);
    g.beginPath(); g.moveTo(x0, y - fpx * 0.35); g.lineTo(x0 + sw - pad, y - fpx * 0.35); g.stroke(); g.setLineDash([]);
    if (t.marker) { g.fillStyle = t.color; g.strokeStyle = t.color; drawMarker(g, t.marker, x0 + (sw - pad) / 2, y - fpx * 0.35, fpx * 0.24); }
    g.fillStyle = t.color; g.fillText(t.text, x0 + sw, y);
  });
  {
    const gap = fpx * 0.9, ws = bottomRow.map((t) => g.measureText(t.text).width);
    let x = cx - (ws.reduce((a, b) => a + b, 0) + gap * (ws.length - 1)) / 2;
    bottomRow.forEach((t, i) => { g.fillStyle = t.color; g.fillText(t.text, x, H - fpx * 0.35); x += ws[i] + gap; });
  }
  if (data.marks && data.marks.light_below_horizon) {
    g.fillStyle = MUTED; g.textAlign = "center"; g.fillText("light below the horizon: nothing is reflected", cx, cy - rad / 3);
  }
  st.minPx = fpx / sc.dpr;
}

// ---- interface ----
export const drawMs = [];  // how long each draw took in this page (make bench reads it)
export function draw(canvas, data, pins = []) {
  const t0 = performance.now();
  try { drawNow(canvas, data, pins); } finally { if (drawMs.length < 20000) drawMs.push(performance.now() - t0); }
}
function drawNow(canvas, data, pins) {
  let st = STATES.get(canvas);
  if (!st) STATES.set(canvas, (st = { kind: data.kind, canvas }));
  st.data = data; st.pins = pins;
  if (data.kind === "polar") drawPolar(canvas, data, pins, st); else drawLine(canvas, data, pins, st);
  writeMinPx(canvas, st.minPx);
}
function redraw(canvas) { const st = STATES.get(canvas); if (st && st.data) draw(canvas, st.data, st.pins); }

export function minTextPx() {
  // the smallest on-screen text size of the plots now on screen (Infinity when none is)
  let m = Infinity;
  for (const [c, st] of STATES) if (c.isConnected && c.getClientRects().length && c.offsetWidth > 0 && Number.isFinite(st.minPx)) m = Math.min(m, st.minPx);
  return m;
}

function nearest(xs, x) {
  let best = 0;
  xs.forEach((v, i) => { if (Math.abs(v - x) < Math.abs(xs[best] - x)) best = i; });
  return best;
}
export function readout(canvas, data, e) {
  const st = STATES.get(canvas);
  const rect = canvas.getBoundingClientRect();
  let x, yv = null;
  if (data.kind === "polar") {
    const m = canvas._map; if (!m) return "";
    const X = ((e.clientX - rect.left) / rect.width) * m.W, Y = ((e.clientY - rect.top) / rect.height) * m.H;
    x = (Math.atan2(X - m.cx, m.cy - Y) * 180) / Math.PI;
  } else {
    if (!st || !st.u) return "";
    const over = st.u.over.getBoundingClientRect(), s = innerScale(st);
    x = st.u.posToVal((e.clientX - over.left) / s, "x");
    yv = st.u.posToVal((e.clientY - over.top) / s, "y");
  }
  const i = nearest(data.x, x), xs = data.x[i];
  const name = (data.x_label || "x").split(":")[0];
  let shown = data.series;
  if (shown.length > 4) {  // many curves (curve_F): the current ones and the one nearest the cursor
    const cur = shown.filter((s) => s.current);
    const rest = shown.filter((s) => !s.current && Number.isFinite(s.y[i]));
    rest.sort((a, b) => Math.abs(a.y[i] - yv) - Math.abs(b.y[i] - yv));
    shown = [...cur, ...rest.slice(0, 1)];
  }
  return `${name} = ${fmt(xs)}: ` + shown.map((s) => `${s.label || "y"} = ${fmt(s.y[i])}`).join("; ");
}

export const redrawAll = () => {
  for (const [c, st] of STATES) { if (st.layout) st.layout.ok = false; if (c.isConnected && c.offsetWidth > 0) redraw(c); }
};
const onResize = () => requestAnimationFrame(redrawAll);
// every chart is laid out again when the window or the slide's scale changes
export function bind() {
  window.addEventListener("resize", onResize);
  if (window.Reveal && Reveal.on) Reveal.on("resize", onResize);
}
export function unbind() {
  window.removeEventListener("resize", onResize);
  if (window.Reveal && Reveal.off) Reveal.off("resize", onResize);
}

export const title = (k) => TITLES[k] || k;

// ---- in words, for screen readers (demo/plotpanes.js): a plot's summary and its data as a table ----
// every number is the server's data (the plot draws the same), formatted as the readout formats it
const axisName = (label) => (label || "x").split(":")[0].trim();
const axisUnit = (label) => { const m = /\(([^()]*)\)\s*$/.exec(label || ""); return m && m[1] !== "unitless" ? ` ${m[1]}` : ""; };
const seriesName = (s) => s.legend || s.label || "y";
// where "the current angle" is: the state's own angle (curve_D, curve_F: a mark), the mirror
// direction (polar), the current point (albedo, tone curve)
function currentX(data) {
  const m = data.marks || {}, c = data.current || {};
  if (typeof m.current === "number") return m.current;
  if (data.kind === "polar" && typeof m.mirror === "number") return m.mirror;
  return typeof c.x === "number" ? c.x : null;
}
export function summary(data) {
  if (!data || !data.series || !data.x) return "";
  const xn = axisName(data.x_label), xu = axisUnit(data.x_label);
  const parts = data.series.map((s) => {
    let best = -1;
    s.y.forEach((v, i) => { if (Number.isFinite(v) && (best < 0 || v > s.y[best])) best = i; });
    return best < 0 ? `${seriesName(s)}: no value` : `${seriesName(s)}: peak ${fmt(s.y[best])} at ${xn} = ${fmt(data.x[best])}${xu}`;
  });
  let text = `${data.title || title(data.kind)}. ${parts.join("; ")}.`;
  const cx = currentX(data);
  if (cx !== null) {
    const i = nearest(data.x, cx), where = data.kind === "polar" ? "the mirror direction" : "the current value";
    text += ` At ${where}, ${xn} = ${fmt(data.x[i])}${xu}: ${data.series.map((s) => `${seriesName(s)}: ${fmt(s.y[i])}`).join("; ")}.`;
  }
  return text;
}
// the data as a table of at most ~rows rows, evenly spaced, with the current value's row:
// {head: [x, series...], rows: [[x, y...]], current: the current row's index or -1}
export function table(data, rows = 18) {
  if (!data || !data.series || !data.x) return { head: [], rows: [], current: -1 };
  const n = data.x.length, step = Math.max(1, Math.ceil((n - 1) / rows));
  const idx = new Set();
  for (let i = 0; i < n; i += step) idx.add(i);
  idx.add(n - 1);
  const cx = currentX(data), ci = cx === null ? -1 : nearest(data.x, cx);
  if (ci >= 0) idx.add(ci);
  const order = [...idx].sort((a, b) => a - b);
  return { head: [`${axisName(data.x_label)}${axisUnit(data.x_label)}`, ...data.series.map(seriesName)],
    rows: order.map((i) => [fmt(data.x[i]), ...data.series.map((s) => fmt(s.y[i]))]), current: order.indexOf(ci) };
}
export const chart = (canvas) => (STATES.get(canvas) || {}).u || null;  // the uPlot instance (tests)
export const legendLayout = (canvas) => (STATES.get(canvas) || {}).legendChoice || null;  // how the legend was placed (tests)
