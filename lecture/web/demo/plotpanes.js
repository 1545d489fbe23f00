// demo/plotpanes.js: owns a demo's plot panels: where each plot sits, its request/reply bookkeeping
// (2D plots ride in the demo's frame requests where the transport bundles them, so they follow the
// frames at their rate; elsewhere one in flight, the newest state next, at most every PLOT_MS
// while a slider moves; the 3D lobe once it rests), pins (overlays of an earlier state), the lobe's
// drag-to-rotate and the readout of the value under the cursor. Drawing is lib/plot.js's:
// plot.draw(canvas, data, pins), plot.readout(canvas, data, event), plot.title(kind), plot.fmt(x).
import { h } from "../lib/dom.js";
import * as plot from "../lib/plot.js";

const PLOT_MS = 22, WORDS_MS = 300;

// the 3D lobe in words: its largest value and where, and a table of its largest values (the pick
// points the server projected: [x, y, depth, value, theta, phi])
function lobeWords(pick) {
  const top = [...pick].sort((a, b) => b[3] - a[3]);
  const deg = (v) => `${v.toFixed(1)} deg`;
  const text = top.length ? `3D lobe: the largest value ${plot.fmt(top[0][3])} at \u03b8 ${deg(top[0][4])}, \u03c6 ${deg(top[0][5])}.` : "3D lobe.";
  const rows = top.slice(0, 15).sort((a, b) => a[4] - b[4] || a[5] - b[5]).map((p) => [deg(p[4]), deg(p[5]), plot.fmt(p[3])]);
  return { text, t: { head: ["\u03b8", "\u03c6", "value"], rows: rows.map((r) => [r[0], r[1], r[2]]), current: -1 } };
}

export class PlotPanes {
  constructor(demo) {
    this.demo = demo;
    this.state = {};   // per plot kind: {inFlight, dirty, options, canvas, readout, data, ...}
    this.pins = {};    // per plot kind: [data, ...] (the lobe: [canvas, ...])
    this.els = {};
    // plots-0 / plots-1: a row with no plot or one plot (deck.css sizes its panes and plot for it)
    const n = (demo.decl.plots || []).length;
    this.el = h("div", { class: n < 2 ? `plots plots-${n}` : "plots" });
    for (const kind of demo.decl.plots || []) this.el.append(this.panel(kind));
  }
  bind() {}
  unbind() {}
  kinds() { return Object.keys(this.state); }

  panel(kind) {
    // the plot in words: its summary describes the canvas (an image to assistive technology) and
    // opens its data table, a disclosure beside Pin (written once the plot rests: words())
    const sid = `${this.demo.id}-${kind}-summary`;
    const canvas = h("canvas", { class: `plot plot-${kind}`, width: 420, height: 300, "data-kind": kind,
      role: "img", "aria-label": plot.title(kind), "aria-describedby": sid });
    const readout = h("div", { class: "plot-readout" }, "\u00a0");
    const opts = h("div", { class: "plot-opts" });
    const words = h("p", { class: "plot-summary", id: sid });
    const grid = h("table", { class: "plot-table" });
    const data = h("details", { class: "plot-data" }, h("summary", { title: "the plot's numbers as a table" }, "Data"),
      h("div", { class: "plot-data-body" }, words, grid));
    const state = (this.state[kind] = { inFlight: null, dirty: false, options: {}, canvas, readout, data: null, words, grid });
    if (kind === "polar") {
      for (const [k, label] of [["cos_weighted", "\u00d7 n\u00b7l"], ["log", "log"]]) {
        const cb = h("input", { type: "checkbox", name: `${kind}-${k}` });
        cb.addEventListener("change", () => { state.options[k] = cb.checked; this.request(kind); });
        opts.append(h("label", {}, cb, " " + label));
      }
    }
    const pin = h("button", { class: "pin", onclick: () => this.togglePin(kind, pin), title: "keep this curve while the state changes" }, "Pin");
    opts.append(pin, data);
    if (kind !== "lobe") {
      canvas.addEventListener("mousemove", (e) => {
        if (!state.data) return;
        readout.textContent = plot.readout(canvas, state.data, e) || "\u00a0";
      });
    } else {
      state.az = 30; state.el = 25;
      let drag = null;
      canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, az: state.az, el: state.el }; canvas.setPointerCapture(e.pointerId); });
      canvas.addEventListener("pointermove", (e) => {
        if (!drag) return;
        state.az = drag.az - (e.clientX - drag.x) * 0.5;
        state.el = Math.max(-80, Math.min(80, drag.el + (e.clientY - drag.y) * 0.5));
        this.request(kind, true);
      });
      canvas.addEventListener("pointerup", () => (drag = null));
      // the keyboard turns it too: arrows by 5 degrees, with Shift by 15 (a control: keys.js keeps
      // the arrows from reveal.js while it has focus)
      canvas.tabIndex = 0;
      canvas.setAttribute("aria-roledescription", "rotatable 3D plot");
      canvas.setAttribute("aria-keyshortcuts", "ArrowLeft ArrowRight ArrowUp ArrowDown");
      canvas.title = "drag or use the arrow keys to turn the lobe";
      canvas.addEventListener("keydown", (e) => {
        const step = e.shiftKey ? 15 : 5;
        const turn = { ArrowLeft: [step, 0], ArrowRight: [-step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] }[e.key];
        if (!turn) return;
        e.preventDefault();
        state.az += turn[0];
        state.el = Math.max(-80, Math.min(80, state.el + turn[1]));
        this.request(kind, true);
      });
      // the value under the cursor: the nearest, frontmost lobe vertex the server projected
      canvas.addEventListener("mousemove", (e) => {
        if (drag || !state.pick) return;
        const r = canvas.getBoundingClientRect();
        const x = ((e.clientX - r.left) / r.width) * canvas.width, y = ((e.clientY - r.top) / r.height) * canvas.height;
        let best = null, bestScore = Infinity;
        for (const p of state.pick) {
          const d2 = (p[0] - x) ** 2 + (p[1] - y) ** 2;
          if (d2 > 64) continue;
          const score = p[2] + d2 * 1e-4;  // frontmost first (smaller depth), then nearest
          if (score < bestScore) { bestScore = score; best = p; }
        }
        readout.textContent = best ? `\u03b8 ${best[4].toFixed(1)}\u00b0, \u03c6 ${best[5].toFixed(1)}\u00b0: ${plot.fmt(best[3])}` : "\u00a0";
      });
    }
    this.els[kind] = canvas;
    return h("figure", { class: `plot-panel plot-panel-${kind}` }, canvas, h("figcaption", {}, plot.title(kind), opts, readout));
  }

  // the 2D plots that ride with a frame request (transport.bundles): each one whose data is older
  // than the demo's state, even if an older request of it is still out (the server keeps one
  // running and the newest queued per plot: the plots follow the frames, at their rate);
  // [{plot, options, seq}]
  bundle(frameSeq) {
    const demo = this.demo, out = [];
    for (const [kind, st] of Object.entries(this.state)) {
      if (kind === "lobe") continue;
      if (st.version === demo.version && (st.data || st.inFlight !== null)) continue;  // e.g. the resting frame of a drag
      clearTimeout(st.timer);
      const seq = ++demo.auxSeq;
      out.push({ plot: kind, options: st.options, seq });
      st.inFlight = seq; st.dirty = false; st.version = demo.version; st.lastSent = performance.now(); st.ride = frameSeq;
    }
    return out;
  }
  unbundle(list) { for (const p of list) { const st = this.state[p.plot]; if (st && st.inFlight === p.seq) st.inFlight = null; } }
  // the frame request they rode with was refused as a whole: none of them will be answered
  refused(frameSeq) { for (const st of Object.values(this.state)) if (st.ride === frameSeq && st.inFlight !== null) { st.inFlight = null; st.dirty = true; } }
  // the demo's resting frame came: the lobe that waited for it goes out now
  frameDone() {
    const st = this.state.lobe;
    if (st && st.afterFrame) { st.afterFrame = false; clearTimeout(st.timer); this.request("lobe"); }
  }
  // the plots that wait for a frame to ride with, when none is coming: sent on their own
  flush() { for (const [kind, st] of Object.entries(this.state)) if (kind !== "lobe" && st.dirty && st.inFlight === null) this.request(kind); }

  request(kind, rotating = false) {
    const demo = this.demo, st = this.state[kind];
    if (!st || !demo.active()) return;
    if (st.inFlight !== null) { st.dirty = true; return; }
    if (kind !== "lobe") {
      // 2D plots: at most one update per PLOT_MS while a slider moves (the frame comes first)
      const wait = (st.lastSent || 0) + PLOT_MS - performance.now();
      if (wait > 0) { st.dirty = true; clearTimeout(st.timer); st.timer = setTimeout(() => { st.dirty = false; this.request(kind); }, wait); return; }
      st.lastSent = performance.now();
    }
    if (kind === "lobe" && !rotating) {
      // the 3D lobe costs tens of ms of CPU: while a slider moves it follows once the slider
      // rests (120 ms), so the render and the 2D plots keep their frame rate; and it waits for the
      // resting frame in flight (its CPU would delay that frame's render on the same cores)
      clearTimeout(st.timer);
      if (demo.moving()) { st.timer = setTimeout(() => this.request(kind), 130); return; }
      if (demo.inFlight !== null && !demo.inFlightDraft) {
        st.afterFrame = true;
        st.timer = setTimeout(() => { st.afterFrame = false; this.request(kind); }, 400);  // it comes anyway
        return;
      }
    }
    const msg = { type: kind === "lobe" ? "lobe" : "plot", view: demo.id, seq: ++demo.auxSeq, params: demo.requestParams() };
    if (kind === "lobe") msg.options = { azimuth: ((st.az % 360) + 360) % 360, elevation: st.el, size: 320 };
    else { msg.plot = kind; msg.options = st.options; }
    if (demo.exercise) demo.exercise.decorate(msg);  // the user's BRDF beside the lecture's term while it is on the ball
    if (demo.transport.send(msg)) { st.inFlight = msg.seq; st.dirty = false; st.version = demo.version; }
  }
  onPlot(header) {
    const st = this.state[header.plot];
    if (!st) return;
    if (header.seq === st.inFlight) st.inFlight = null;
    // a newer state waits: with the next frame if one is in flight (bundled), else on its own
    if (st.dirty && !(this.demo.transport.bundles && this.demo.inFlight !== null)) this.request(header.plot);
    if (header.seq < (st.drawnSeq || 0)) return;
    st.drawnSeq = header.seq;
    st.data = header.data;
    // the slide's render comes first: until its first frame is on screen, its plots wait (their
    // first draw builds a chart: tens of ms that would otherwise hold that frame back)
    if (!this.demo.framePainted) {
      if (!st.waiting) { st.waiting = true; this.demo.afterFirstFrame(() => { st.waiting = false; this.show(header.plot); }); }
      return;
    }
    this.show(header.plot, header.seq);
  }
  show(kind, seq = this.state[kind].drawnSeq) {
    const st = this.state[kind];
    if (!st.data) return;
    plot.draw(st.canvas, st.data, this.pins[kind] || []);
    st.canvas.dataset.seq = seq;
    this.painted(kind, st.version);
    this.words(kind);
  }
  // the summary and the table, once the plot has rested WORDS_MS (a drag redraws it every frame)
  words(kind) {
    const st = this.state[kind];
    clearTimeout(st.wordsTimer);
    st.wordsTimer = setTimeout(() => {
      if (this.demo.moving()) return this.words(kind);
      let text, t;
      if (kind === "lobe") ({ text, t } = lobeWords(st.pick || []));
      else { text = plot.summary(st.data); t = plot.table(st.data); }
      if (st.words.textContent !== text) st.words.textContent = text;
      st.grid.replaceChildren(h("thead", {}, h("tr", {}, ...t.head.map((c) => h("th", { scope: "col" }, c)))),
        h("tbody", {}, ...t.rows.map((r, i) => h("tr", { class: i === t.current ? "current" : "" },
          h("th", { scope: "row" }, r[0]), ...r.slice(1).map((c) => h("td", {}, c))))));
      st.canvas.dataset.words = st.canvas.dataset.seq || "";
    }, WORDS_MS);
  }
  async onLobe(header, payload) {
    const st = this.state.lobe;
    if (!st) return;
    if (header.seq === st.inFlight) st.inFlight = null;
    if (st.dirty) this.request("lobe");
    if (header.seq < (st.drawnSeq || 0)) return;
    st.drawnSeq = header.seq;
    const bmp = await createImageBitmap(new Blob([payload], { type: "image/png" }));
    const c = st.canvas;
    if (c.width !== bmp.width) { c.width = bmp.width; c.height = bmp.height; }
    const g = c.getContext("2d");
    g.drawImage(bmp, 0, 0);
    for (const pin of this.pins.lobe || []) { g.globalAlpha = 0.45; g.drawImage(pin, 0, 0, c.width, c.height); g.globalAlpha = 1; }
    bmp.close();
    st.pick = header.pick;  // in this image's pixels: set once the canvas has its size
    if (header.text_px) c.dataset.textPx = header.text_px;  // its smallest text, image pixels (deck/report.js)
    st.canvas.dataset.seq = header.seq;
    this.painted("lobe", st.version);
    this.words("lobe");
  }
  painted(kind, v) {
    const demo = this.demo, stats = demo.stats;
    requestAnimationFrame(() => { stats.plotPaint = stats.plotPaint || [];
      if (stats.plotPaint.length < 20000) stats.plotPaint.push({ kind, t: performance.now(), v, demo: demo.id }); });
  }
  onError(header) {
    const st = this.state[header.request_type === "plot" ? header.plot : header.request_type];
    if (st && (header.seq === undefined || header.seq === st.inFlight)) st.inFlight = null;
  }
  reset() { for (const s of Object.values(this.state)) s.inFlight = null; }

  togglePin(kind, _button) {
    const st = this.state[kind];
    if (!st.data && kind !== "lobe") return;
    this.pins[kind] = this.pins[kind] || [];
    if (kind === "lobe") {
      const copy = document.createElement("canvas"); copy.width = st.canvas.width; copy.height = st.canvas.height;
      copy.getContext("2d").drawImage(st.canvas, 0, 0); this.pins.lobe.push(copy);
    } else this.pins[kind].push(st.data);
    this.pinLabels();
    if (st.data) plot.draw(st.canvas, st.data, this.pins[kind]);
    this.demo.changed("pins");
  }
  pinLabels() {
    for (const b of this.el.querySelectorAll("button.pin")) {
      const kind = b.closest("figure").querySelector("canvas.plot").dataset.kind;
      const n = (this.pins[kind] || []).length;
      b.textContent = n ? `Pin (${n})` : "Pin";
    }
  }
  // the 2D plots' pins are data (serialisable: a presenter's pins can be sent to followers); the
  // lobe's are images of this page and stay local
  getPins() { const out = {}; for (const [k, v] of Object.entries(this.pins)) if (k !== "lobe" && v.length) out[k] = v.slice(); return out; }
  setPins(pins) {
    const lobe = this.pins.lobe;
    this.pins = {};
    for (const [k, v] of Object.entries(pins || {})) if (this.state[k] && k !== "lobe") this.pins[k] = v.slice();
    if (lobe) this.pins.lobe = lobe;
    this.pinLabels();
    for (const [k, st] of Object.entries(this.state)) if (k !== "lobe" && st.data) plot.draw(st.canvas, st.data, this.pins[k] || []);
  }
  unpinAll() { this.pins = {}; this.pinLabels(); }
}
