// demo/demo.js: owns one live demo, built from its slide's declaration (section[data-demo]): its state
// (params, solo term, pins), the main render's frame requests and paints (one in flight, the newest
// state next, lighter drafts while a slider moves, the full-size frame once it rests, never an
// older frame over a newer one), and the parts it is made of (Controls, ColorScale, Probe,
// PlotPanes, extra panes).
//
// The seams:
//   getState() -> {params, view, compare, pins}   params: the values that differ from the slide's
//                 defaults (no view); view: the solo term shown; compare: whether the side-by-side
//                 comparison is shown; pins: {plotKind: [plot data, ...]} for the 2D plots
//   setState(state)   applies such a state (missing keys: defaults / unchanged) and renders it;
//                 emits nothing
//   "change" event (Demo is an EventTarget): detail {name, value}, emitted when the USER changes
//                 the demo (a control, a preset, reset, a pin); never by setState
//   addPane(pane, where = "render" | "plots")   hosts an extra image pane (see demo/panes.js)
//   transport     the deck's Transport (deck/transport.js); replies come in through onReply/onError
import { h } from "../lib/dom.js";
import { Controls } from "./controls.js";
import { ColorScale } from "./colorscale.js";
import { Probe } from "./probe.js";
import { PlotPanes } from "./plotpanes.js";
import { FramePane } from "./panes.js";
import { Study } from "../deck/study.js";
import { attach as attachAB } from "./ab.js";
import { attach as attachExercise } from "./exercise.js";
import { decodeJpeg, frameCanvas } from "./frames.js";
import { Description } from "./describe.js";

const DRAG_MS = 120;
// a draft's size follows what a draft costs here: the page measures each draft from its request to
// its decoded bitmap and takes the largest size of the ladder whose cost, scaled by its area, fits
// the budget (a little over one 60 Hz frame); measured, not fixed, it is smaller on a loaded server
// or a slow machine. The ladder stops at 320: larger drafts measured within the budget on a quiet
// machine but cost the browser and the server more than they saved (slider_to_paint p50 11.6 ms
// with 320 px drafts, 21-23 ms with 512 px, make bench's GGX drag)
export const DRAFT_BUDGET_MS = 20, DRAFT_SIZES = [128, 192, 256, 320];
const DRAFT_START = 320;

// the draft size for a cost of ``costMs`` measured at ``size``: one step of the ladder at a time,
// down when the cost is over the budget, up when the next size's cost would fit it with room
export function nextDraftSize(size, costMs, budget = DRAFT_BUDGET_MS, sizes = DRAFT_SIZES) {
  const i = Math.max(0, sizes.indexOf(size));
  const at = (j) => costMs * (sizes[j] / size) ** 2;
  if (costMs > budget && i > 0) return sizes[i - 1];
  if (i + 1 < sizes.length && at(i + 1) < 0.8 * budget) return sizes[i + 1];
  return sizes[i];
}

export class Demo extends EventTarget {
  // deck: the Deck (deck/deck.js): transport, url, stats, receiver, initial, revealReady, abConventions, afterFirstPaint()
  constructor(section, deck) {
    super();
    this.section = section;
    this.deck = deck;
    this.transport = deck.transport;
    this.stats = deck.stats;
    this.id = section.id;
    this.decl = JSON.parse(section.dataset.demo);
    this.defaults = Object.assign({}, this.decl.defaults);
    // seq numbers frames; auxSeq numbers probes, plots and pane frames
    this.seq = 0; this.auxSeq = 0; this.drawnSeq = -1; this.inFlight = null; this.dirty = false;
    this.version = 0; this.pendingInputs = []; this.requestedVersion = {};
    this.framePainted = false; this.firstFrameWaiters = [];
    // the draft size, its measured cost (ms), the samples since its last step, the budget (ms)
    this.draft = { size: DRAFT_START, cost: null, samples: 0, budget: DRAFT_BUDGET_MS };
    this.panes = {};
    const { params, errors } = deck.url.read(this.id, this.decl);
    this.params = params; this.urlErrors = errors;
    this.build(section.querySelector(".demo-host"));
  }

  build(host) {
    const receiver = this.deck.receiver;
    this.host = host;
    this.description = new Description(this);
    const title = this.description.title;
    // the render: its name, and its text alternative (what it shows now: demo/describe.js)
    this.canvas = h("canvas", { class: "frame", width: 512, height: 512,
      "aria-label": `${title}: the render; arrow keys move a cursor that reads the pixel under it`,
      "aria-describedby": this.description.el.id });
    this.show = frameCanvas(this.canvas);
    this.still = h("img", { class: "frame still", alt: `${title}: a still of the render in the slide's current state` });
    this.scale = new ColorScale(this);
    this.probe = new Probe(this, this.canvas);
    this.controls = new Controls(this);
    this.plots = new PlotPanes(this);
    this.plotState = this.plots.state;
    this.errorBox = h("div", { class: "demo-error", role: "alert" });
    // a draft on screen says so, with its size: the resting frame replaces it at full size
    this.draftMark = h("span", { class: "draft-mark", hidden: "" });
    this.render = h("div", { class: "render" }, receiver ? this.still : this.canvas, this.draftMark, this.scale.el,
      this.description.el);
    const c = this.controls;
    const plots = (this.decl.plots || []).length, panes = plots + (this.decl.compare ? 1 : 0);
    // the layout (deck.css) sizes the render and the plots from what the slide has: with plots,
    // a row of them under the render and the controls; with only a comparison, it sits under the
    // render and the controls keep the whole height
    this.section.classList.toggle("with-plots", plots > 0);
    this.section.classList.toggle("with-pane", plots === 0 && panes > 0);
    this.section.dataset.panes = panes;
    host.append(h("div", { class: "demo" },
      this.render,
      h("div", { class: "demo-controls" }, c.terms, c.sliders, this.scale.logRow, c.presets, c.tools, this.errorBox),
      this.plots.el));
    this.look = Study.look(this);
    // the pixel readout: at the foot of the slide's text column, next to the render
    (this.section.querySelector(".side") || host).append(this.probe.el);
    if (this.decl.compare && !receiver) {
      // the same state with the declared changes, beside the plots (e.g. IBL | point lights)
      this.cmp = this.addPane(new FramePane(this, { slot: "compare", set: this.decl.compare.set,
        label: this.decl.compare.label, sizes: [192, 320], className: "compare" }), "plots");
    }
    this.ab = attachAB(this);  // the A/B mode (demo/ab.js)
    this.exercise = attachExercise(this);  // a BRDF of one's own, when the slide declares an exercise (demo/exercise.js)
    for (const part of [this.scale, this.probe, this.controls, this.plots]) part.bind();
    this.syncControls();
    if (this.urlErrors.length) this.showError(this.urlErrors.join("; "));
  }
  addPane(pane, where = "render") {
    this.panes[pane.slot] = pane;

    if (where === "plots") this.plots.el.prepend(pane.el);
    else this.render.insertBefore(pane.el, this.scale.el);
    return pane;
  }

  value(name) { return name in this.params ? this.params[name] : this.defaults[name]; }
  // only what differs from the declaration's defaults travels; the server fills the rest
  requestParams() { return { ...this.params }; }
  syncControls(only) { this.controls.sync(only); }

  // ---- state, for whoever mirrors or restores a demo (classroom, links) ----
  getState() {
    const params = { ...this.params };
    delete params.view;
    return { params, view: this.value("view"), compare: this.cmp ? this.cmp.visible : false, pins: this.plots.getPins(),
      ab: this.ab ? this.ab.getState() : undefined };
  }
  setState(state = {}) {
    if (state.params) {
      this.params = {};
      for (const [k, v] of Object.entries(state.params)) if (k !== "view") this.params[k] = v;
    }
    if (state.view !== undefined) this.params.view = state.view;
    else if (state.params && "view" in state.params) this.params.view = state.params.view;
    if (state.pins !== undefined) this.plots.setPins(state.pins);
    if (state.compare !== undefined && this.cmp) this.cmp.setVisible(state.compare);
    if (state.ab !== undefined && this.ab) this.ab.setState(state.ab);
    this.touch();
  }
  // fn once the first frame is on screen (or after a second, if no frame comes: a refused request)
  afterFirstFrame(fn) {
    if (this.framePainted) return fn();
    this.firstFrameWaiters.push(fn);
    clearTimeout(this.firstFrameTimer);
    this.firstFrameTimer = setTimeout(() => this.firstFramePainted(), 1000);
  }
  firstFramePainted() {
    this.framePainted = true;
    clearTimeout(this.firstFrameTimer);
    for (const fn of this.firstFrameWaiters.splice(0)) fn();
  }
  changed(name, value) { this.dispatchEvent(new CustomEvent("change", { detail: { name, value } })); }

  // a user's change of one value
  set(name, value) {
    this.params[name] = value;
    this.touch(name);
    this.changed(name, value);
  }
  // the user let go of a slider: the state is at rest now, not DRAG_MS later
  rest() {
    this.restAt = performance.now();
    clearTimeout(this.refineTimer);
    this.deck.url.flush();  // the link is current as soon as the slider rests
    // the resting frame goes out now, even while the last draft is still out: it is needed either
    // way, and waiting for that draft first added a draft's round trip to every settle
    this.requestFrame(this.inFlightDraft);
    for (const kind of this.plots.kinds()) if (kind === "lobe") this.plots.request(kind);
  }
  // a slider is moving: an input in the last DRAG_MS, and not let go since
  moving() { return performance.now() - (this.lastInput || -1e9) < DRAG_MS && !(this.restAt >= this.lastInput); }
  // a new state to show: timed, written to the URL, rendered
  touch(only) {
    this.version++;
    const t = performance.now(), stats = this.stats;
    this.lastInput = t;
    this.pendingInputs.push({ t, v: this.version });
    stats.inputs = stats.inputs || [];
    if (stats.inputs.length < 5000) stats.inputs.push({ t, v: this.version, demo: this.id });
    if (this.pendingInputs.length > 1000) this.pendingInputs.splice(0, 500);
    this.syncControls(only);
    this.deck.url.schedule();  // browsers throttle history updates at slider rates
    this.update();
  }
  applyPreset(set) {
    for (const [k, v] of Object.entries(set)) this.params[k] = v;
    this.set("view", this.value("view"));
    this.syncControls();
  }
  reset() { this.params = {}; this.plots.unpinAll(); this.set("view", this.defaults.view); this.syncControls(); }

  active() {
    // before reveal.js has laid out the deck, the slide named in the URL is the one shown
    if (!this.deck.revealReady) return this.id === this.deck.initial;
    return !this.section.hidden && this.section.classList.contains("present");
  }
  update() {
    if (this.deck.receiver) return this.updateStill();
    if (!this.active()) return;
    if (this.pushed) {  // a follower's demo: the classroom pushes its frames (modes/classroom.js)
      for (const kind of this.plots.kinds()) this.plots.request(kind);
      return;
    }
    this.requestFrame();  // with the 2D plots where the transport bundles them
    for (const kind of this.plots.kinds()) if (kind === "lobe" || !this.transport.bundles) this.plots.request(kind);
  }
  onReconnect() {
    this.inFlight = null;
    for (const p of Object.values(this.panes)) p.reset();
    this.plots.reset();
    if (this.active()) this.update();
  }

  frameSize() {
    // measuring forces a layout of the page: done once per slide show and window size
    const key = `${window.innerWidth}x${window.innerHeight}x${window.devicePixelRatio}`;
    if (this.sizeKey === key && this.sizeCache) return this.sizeCache;
    const r = this.canvas.getBoundingClientRect();
    if (r.width < 1) return 512;  // not laid out yet
    this.sizeKey = key;
    const px = Math.max(r.width, 64) * (window.devicePixelRatio || 1);
    return (this.sizeCache = Math.min(1024, Math.max(128, Math.floor(px / 64) * 64)));
  }
  // the size of the next draft: the ladder's size the measured cost points to, at most the full size
  draftSize(full) {
    const sizes = DRAFT_SIZES.filter((s) => s < full);
    if (!sizes.length) return full;
    return Math.min(this.draft.size, sizes[sizes.length - 1]);
  }
  // a draft's cost from its request to its decoded bitmap (ms): an average of the last few at its
  // size; after three at one size the size moves one step (nextDraftSize)
  measureDraft(size, ms) {
    const d = this.draft;
    if (size !== d.size) Object.assign(d, { size, cost: null, samples: 0 });  // capped by the full size
    d.cost = d.cost === null ? ms : 0.7 * d.cost + 0.3 * ms;
    if (++d.samples < 3) return;
    const next = nextDraftSize(d.size, d.cost, d.budget);
    if (next !== d.size) { d.cost *= (next / d.size) ** 2; d.size = next; d.samples = 0; }
  }
  requestFrame(evenIfOut = false) {
    if (this.inFlight !== null && !evenIfOut) { this.dirty = true; return; }
    // while a slider moves, frames come at a lower resolution (less to render, send and
    // decode); once it rests, the full-resolution frame of the final state follows
    const full = this.frameSize();
    const moving = this.moving();
    const size = moving ? this.draftSize(full) : full;
    clearTimeout(this.refineTimer);
    if (moving) this.refineTimer = setTimeout(() => this.requestFrame(), DRAG_MS + 10);
    const msg = { type: "frame", view: this.id, seq: ++this.seq, size, params: this.requestParams() };
    if (moving) msg.draft = true;  // a frame that the resting one will replace: lighter JPEG
    if (this.exercise) this.exercise.decorate(msg);  // drawn with the user's BRDF while it is on the ball
    // the 2D plots of this state ride in the same message (one send and one parse per input)
    const plots = this.transport.bundles ? this.plots.bundle(msg.seq) : [];  // with the user's BRDF too
    if (plots.length) msg.plots = plots;
    this.requestedVersion[msg.seq] = this.version;
    if (this.transport.send(msg)) {
      this.inFlight = msg.seq; this.inFlightDraft = moving; this.inFlightSize = size; this.dirty = false;
      this.sentAt = performance.now();
      for (const p of Object.values(this.panes)) p.request(moving);  // the extra panes follow
    } else this.plots.unbundle(plots);
  }

  onReply(header, payload) {
    if (header.type === "brdf" || header.type === "brdf_check") return this.exercise && this.exercise.onReply(header, payload);
    if (header.slot === "ab") {  // the A/B mode's frames and probes (demo/ab.js)
      const p = this.panes.ab;
      return p && (header.type === "ab" ? p.onFrame(header, payload) : p.onReply(header));
    }
    if (header.type === "frame" && header.slot && header.slot !== "main") {
      const pane = this.panes[header.slot];
      return pane && pane.onFrame(header, payload);
    }
    if (header.type === "frame") return this.onFrame(header, payload);
    if (header.type === "probe") {
      // the text alternative's probe; at the keyboard's cursor it is the readout's too
      const ours = header.seq === this.description.seq, where = this.description.where;
      if (ours) this.description.onProbe(header);
      return ours && where !== "cursor" ? undefined : this.probe.show(header);
    }
    if (header.type === "plot") return this.plots.onPlot(header);
    if (header.type === "lobe") return this.plots.onLobe(header, payload);
  }
  onError(header) {
    for (const p of Object.values(this.panes)) if (p.onError(header)) return;
    if ((header.request_type === "frame" && (header.slot === undefined || header.slot === "main")) || header.request_type === undefined) {
      const mine = header.seq === this.inFlight;
      this.inFlight = null;
      if (header.seq !== undefined) this.plots.refused(header.seq);
      if (this.dirty) this.requestFrame();
      // a refused or failed resting frame (server load, a worker replaced) is asked again: the
      // picture would otherwise stay behind the controls until the next input
      else if (mine && /too many|worker|hung|died|shut down/i.test(header.message || "") && (this.retries = (this.retries || 0) + 1) <= 3) {
        setTimeout(() => { if (this.inFlight === null && !this.dirty) this.requestFrame(); }, 200 * this.retries);
      }
    }
    this.plots.onError(header);
  }
  showError(message) {
    this.errorBox.textContent = message;
    clearTimeout(this.errorTimer);
    this.errorTimer = setTimeout(() => (this.errorBox.textContent = ""), 6000);
  }

  markDraft(px) {
    const m = this.draftMark;
    if (!px) { if (!m.hidden) m.hidden = true; return; }
    const text = `draft, ${px} px`;
    if (m.textContent !== text) m.textContent = text;
    if (m.hidden) m.hidden = false;
  }

  // a frame the classroom pushed (modes/classroom.js): the lecturer's state ``version`` of this demo,
  // drawn as a reply is, numbered after every frame this page asked for
  onPushed(header, payload, version) {
    const seq = ++this.seq;
    this.requestedVersion[seq] = version;
    return this.onFrame({ ...header, seq }, payload);
  }

  async onFrame(header, payload) {
    const stats = this.stats, tArrive = performance.now();
    let sent = null;  // the request this replies to, if it is the one in flight
    if (header.seq === this.inFlight) {
      sent = { size: this.inFlightSize, at: this.sentAt, draft: this.inFlightDraft };
      this.inFlight = null; this.retries = 0;
      stats.roundTrips = stats.roundTrips || [];
      if (stats.roundTrips.length < 5000) stats.roundTrips.push([performance.now() - this.sentAt, header.render_ms, header.server_ms]);
    }
    if (this.dirty) this.requestFrame();          // the newest slider state goes out at once
    else this.plots.flush();                      // plots left behind with no frame to ride
    if (sent && !sent.draft) this.plots.frameDone();  // a lobe that waited for this resting frame
    const bitmap = await decodeJpeg(payload);
    const tDecoded = performance.now();
    if (sent && sent.draft) this.measureDraft(sent.size, tDecoded - sent.at);
    if (header.seq <= this.drawnSeq) { bitmap.close(); return; }  // never draw an older frame over a newer one
    this.drawnSeq = header.seq;
    stats.timeline.draws = stats.timeline.draws || [];
    if (stats.timeline.draws.length < 3) stats.timeline.draws.push([header.seq, performance.now()]);
    const bitmap_w = bitmap.width;
    this.show(bitmap);
    this.markDraft(header.draft ? bitmap_w : 0);  // the server's (or the room's) word: a draft
    this.frameHeader = header;
    this.render.classList.toggle("busy", !!header.busy);  // the server is loaded: drafts are lighter
    this.canvas.dataset.seq = header.seq;
    this.canvas.dataset.view = this.value("view");
    this.scale.draw(header, this.value("view"));
    const version = this.requestedVersion[header.seq];
    delete this.requestedVersion[header.seq];
    requestAnimationFrame(() => {
      const now = performance.now();
      stats.frames++;
      stats.phases = stats.phases || [];
      if (stats.phases.length < 5000) stats.phases.push([tDecoded - tArrive, now - tDecoded]);
      if (!(this.id in stats.firstFrame) && this.shownAt !== undefined && this.deck.revealReady) {
        stats.firstFrame[this.id] = now - this.shownAt;
        this.deck.afterFirstPaint();
      }
      // every paint of the main render: when, which state, at full resolution or a draft (make bench)
      if (!stats.paints) stats.paints = [];
      if (stats.paints.length < 20000) stats.paints.push({ t: now, v: version, full: bitmap_w === this.frameSize(), demo: this.id });
      this.pendingInputs = this.pendingInputs.filter((inp) => {
        if (inp.v <= version) { stats.latencies.push(now - inp.t); return false; }
        return true;
      });
      this.canvas.dataset.painted = header.seq;
      // the text alternative follows a frame at rest (demo/describe.js waits for the state to rest)
      if (!this.moving()) this.description.rest();
      // its plots wait for this paint (once reveal.js has laid the deck out: deck/deck.js says when, if later)
      if (!this.framePainted && this.deck.revealReady) setTimeout(() => this.firstFramePainted(), 0);
    });
  }

  // ---- stills (speaker view), export, link ----
  updateStill() { this.still.src = this.transport.stillUrl(this.id, this.params, 384); }
  exportPng() {
    const q = new URLSearchParams();
    for (const [k, v] of Object.entries({ ...this.params, size: 2048 })) q.set(k, Array.isArray(v) ? v.join(",") : String(v));
    const a = h("a", { href: `/api/export/${this.id}.png?${q}`, download: `${this.id}-${this.value("view")}.png` });
    document.body.append(a); a.click(); a.remove();
  }
  copyLink() {
    this.deck.url.write();
    const url = location.href;
    (navigator.clipboard ? navigator.clipboard.writeText(url) : Promise.reject()).then(
      () => this.showError("link copied: " + url), () => this.showError(url));
  }
}
