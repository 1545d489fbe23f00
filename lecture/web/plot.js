// plot.js: draws the plot data the server computes (lecture/plots.py plot_data) on a canvas:
// line plots (term curves) and polar plots (plane of incidence), overlays of pinned data, and a
// readout of the value under the cursor. The numbers come from the server, never from here.
(() => {
  "use strict";
  const COLORS = ["#ffd166", "#4cc9f0", "#f72585", "#80ed99", "#ff9f1c", "#c77dff"];
  const PIN_COLORS = ["#9aa0a6", "#6c8ebf", "#b48ead", "#a3be8c"];
  const TITLES = { polar: "Polar plot, plane of incidence", curve_D: "D against \u03b8h", curve_G: "G1 against \u03b8",
    curve_F: "F against \u03b8", albedo: "Directional albedo (F = 1)", tone_curve: "Tone curve: displayed value against radiance", lobe: "3D lobe (drag to rotate)" };
  const M = { l: 46, r: 12, t: 12, b: 34 };

  const isLog = (d) => !!(d.log || (d.options && d.options.log));
  const tr = (d, y) => (isLog(d) ? Math.log10(Math.max(y, 1e-12)) : y);
  const finite = (a) => a.filter((v) => Number.isFinite(v));

  function ranges(data, pins) {
    const all = [data, ...pins];
    let ymax = -Infinity, ymin = Infinity, xmin = Infinity, xmax = -Infinity;
    for (const d of all) {
      for (const x of finite(d.x)) { xmin = Math.min(xmin, x); xmax = Math.max(xmax, x); }
      for (const s of d.series) for (const y of finite(s.y.map((v) => tr(data, v)))) { ymax = Math.max(ymax, y); ymin = Math.min(ymin, y); }
    }
    if (!isLog(data)) ymin = Math.min(0, ymin);
    if (!(ymax > ymin)) ymax = ymin + 1;
    return { xmin, xmax, ymin, ymax };
  }
  const fmt = (v) => (Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-2 && v !== 0) ? v.toExponential(1) : +v.toPrecision(3));

  function markList(data) {
    const out = [];
    for (const [k, v] of Object.entries(data.marks || {})) {
      if (typeof v === "number") out.push({ label: k, x: v });
      else if (v && typeof v === "object" && typeof v.x === "number") out.push({ label: v.label || k, x: v.x, y: v.y });
      else if (v && typeof v === "object" && typeof v.y === "number") out.push({ label: v.label || k, yOnly: v.y });
      else if (v && typeof v === "object" && typeof v.angle === "number") out.push({ label: v.label || k, x: v.angle });
    }
    return out;
  }

  function drawLine(canvas, data, pins) {
    const g = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
    g.clearRect(0, 0, W, H); g.fillStyle = "#16171a"; g.fillRect(0, 0, W, H);
    const R = ranges(data, pins);
    const px = (x) => M.l + ((x - R.xmin) / (R.xmax - R.xmin || 1)) * (W - M.l - M.r);
    const py = (y) => H - M.b - ((y - R.ymin) / (R.ymax - R.ymin)) * (H - M.t - M.b);
    canvas._map = { R, px, py };
    g.strokeStyle = "#555"; g.lineWidth = 1; g.font = "12px sans-serif"; g.fillStyle = "#bbb";
    for (let i = 0; i <= 4; i++) {
      const y = R.ymin + ((R.ymax - R.ymin) * i) / 4, x = R.xmin + ((R.xmax - R.xmin) * i) / 4;
      g.beginPath(); g.moveTo(M.l, py(y)); g.lineTo(W - M.r, py(y)); g.stroke();
      g.textAlign = "right"; g.fillText(isLog(data) ? "1e" + fmt(y) : fmt(y), M.l - 4, py(y) + 4);
      g.textAlign = "center"; g.fillText(fmt(x), px(x), H - M.b + 14);
    }
    g.fillText(data.x_label || "", (M.l + W - M.r) / 2, H - 4);
    g.save(); g.translate(12, (M.t + H - M.b) / 2); g.rotate(-Math.PI / 2); g.fillText(data.y_label || "", 0, 0); g.restore();
    const series = (d, colors, width, dash) => d.series.forEach((s, i) => {
      g.strokeStyle = colors[i % colors.length]; g.lineWidth = width; g.setLineDash(dash); g.beginPath();
      let started = false;
      d.x.forEach((x, j) => { const y = tr(data, s.y[j]); if (!Number.isFinite(y)) { started = false; return; }
        if (!started) { g.moveTo(px(x), py(y)); started = true; } else g.lineTo(px(x), py(y)); });
      g.stroke(); g.setLineDash([]);
    });
    pins.forEach((p) => series(p, PIN_COLORS, 1.5, [5, 4]));
    series(data, COLORS, 2.2, []);
    legend(g, data, W);
    for (const m of markList(data)) {
      if (typeof m.yOnly === "number") {  // a y value: a horizontal line, labelled above it at the right
        const Y = py(tr(data, m.yOnly));
        if (!(Y >= M.t && Y <= H - M.b)) continue;
        g.strokeStyle = "#fff"; g.setLineDash([6, 4]); g.beginPath(); g.moveTo(M.l, Y); g.lineTo(W - M.r, Y); g.stroke(); g.setLineDash([]);
        g.fillStyle = "#fff"; g.textAlign = "right"; g.fillText(m.label, W - M.r - 2, Y - 4);
        continue;
      }
      if (m.x < R.xmin || m.x > R.xmax) continue;
      g.strokeStyle = "#fff"; g.setLineDash([2, 3]); g.beginPath(); g.moveTo(px(m.x), M.t); g.lineTo(px(m.x), H - M.b); g.stroke(); g.setLineDash([]);
      g.fillStyle = "#fff"; g.textAlign = "left"; g.fillText(m.label, px(m.x) + 3, M.t + 12);
      if (typeof m.y === "number") { g.beginPath(); g.arc(px(m.x), py(tr(data, m.y)), 4, 0, 2 * Math.PI); g.fill(); }
    }
  }

  function legend(g, data, W) {
    g.textAlign = "right"; g.font = "12px sans-serif";
    data.series.slice(0, 8).forEach((s, i) => { g.fillStyle = COLORS[i % COLORS.length]; g.fillText(s.label || "", W - M.r - 2, M.t + 14 + 14 * i); });
  }

  function drawPolar(canvas, data, pins) {
    const g = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
    g.clearRect(0, 0, W, H); g.fillStyle = "#16171a"; g.fillRect(0, 0, W, H);
    const R = ranges(data, pins);
    const cx = W / 2, cy = H - 24, rad = Math.min(W / 2 - 16, H - 40);
    const rr = (y) => (Math.max(0, tr(data, y) - (isLog(data) ? R.ymin : 0)) / ((R.ymax - (isLog(data) ? R.ymin : 0)) || 1)) * rad;
    canvas._map = { R, cx, cy, rad, rr };
    g.strokeStyle = "#444"; g.fillStyle = "#999"; g.font = "12px sans-serif"; g.textAlign = "left";
    for (let i = 1; i <= 4; i++) { g.beginPath(); g.arc(cx, cy, (rad * i) / 4, Math.PI, 2 * Math.PI); g.stroke(); }
    g.beginPath(); g.moveTo(cx - rad, cy); g.lineTo(cx + rad, cy); g.stroke();
    g.fillText(isLog(data) ? "max 1e" + fmt(R.ymax) : "max " + fmt(R.ymax), 6, 16);
    const pt = (deg, r) => [cx + r * Math.sin((deg * Math.PI) / 180), cy - r * Math.cos((deg * Math.PI) / 180)];
    const series = (d, colors, width, dash) => d.series.forEach((s, i) => {
      g.strokeStyle = colors[i % colors.length]; g.lineWidth = width; g.setLineDash(dash); g.beginPath();
      d.x.forEach((x, j) => { const [X, Y] = pt(x, rr(s.y[j])); j ? g.lineTo(X, Y) : g.moveTo(X, Y); });
      g.stroke(); g.setLineDash([]);
    });
    pins.forEach((p) => series(p, PIN_COLORS, 1.5, [5, 4]));
    series(data, COLORS, 2.2, []);
    legend(g, data, W);
    const colors = { light: "#ffd166", l: "#ffd166", normal: "#ffffff", n: "#ffffff", mirror: "#f72585", reflect: "#f72585" };
    for (const m of markList(data)) {
      const [X, Y] = pt(m.x, rad);
      g.strokeStyle = colors[m.label] || "#80ed99"; g.lineWidth = 1.5; g.setLineDash([4, 3]);
      g.beginPath(); g.moveTo(cx, cy); g.lineTo(X, Y); g.stroke(); g.setLineDash([]);
      g.fillStyle = g.strokeStyle; g.textAlign = "center"; g.fillText(m.label, X, Math.max(12, Y - 4));
    }
  }

  function draw(canvas, data, pins = []) {
    if (data.kind === "polar") drawPolar(canvas, data, pins); else drawLine(canvas, data, pins);
  }

  function readout(canvas, data, e) {
    const r = canvas.getBoundingClientRect();
    const X = ((e.clientX - r.left) / r.width) * canvas.width, Y = ((e.clientY - r.top) / r.height) * canvas.height;
    const m = canvas._map; if (!m) return "";
    let x;
    if (data.kind === "polar") x = (Math.atan2(X - m.cx, m.cy - Y) * 180) / Math.PI;
    else x = m.R.xmin + ((X - M.l) / (canvas.width - M.l - M.r)) * (m.R.xmax - m.R.xmin);
    let best = 0;
    data.x.forEach((v, i) => { if (Math.abs(v - x) < Math.abs(data.x[best] - x)) best = i; });
    const xs = data.x[best];
    return `${data.x_label || "x"} = ${fmt(xs)}: ` + data.series.map((s) => `${s.label || "y"} = ${fmt(s.y[best])}`).join(", ");
  }

  window.PBRPlot = { draw, readout, fmt, title: (k) => TITLES[k] || k };
})();
