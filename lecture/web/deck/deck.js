// deck/deck.js: owns the deck: builds a Demo per section[data-demo] (the slide the page opens on
// first, the others once its first frame is on screen), routes the transport's replies to demos,
// starts reveal.js, KaTeX and the speaker-notes plugin in that order. In reveal.js's print view
// (?print-pdf, modes/print.js) every demo is a PrintDemo: stills, no controls.
//
// What it is handed (by the entry module, startDeck): the page's data (deck/boot.js readPage), the stats
// (deck/stats.js), a Transport (deck/transport.js's interface: the server's socket or the static
// copy's precomputed frames) and the print view, if any. What a Demo reads of it: transport, url,
// stats, receiver, initial, revealReady, abConventions, afterFirstPaint(), page.assetBase (the exercise's editor).
import { UrlState } from "./url.js";
import { Maths } from "./maths.js";
import { Study } from "./study.js";
import { layoutReport, textReport } from "./report.js";
import { exposeForTests } from "./hook.js";
import { Keys, keyboardCondition } from "./keys.js";
import { Demo } from "../demo/demo.js";
import * as plot from "../lib/plot.js";
import { PrintMode } from "../modes/print.js";

export class Deck {
  constructor({ page, stats, transport, print = null }) {
    this.page = page; this.stats = stats; this.transport = transport; this.print = print;
    this.url = new UrlState();
    this.receiver = this.url.receiver; this.initial = this.url.initial;
    this.abConventions = page.abConventions;
    this.demos = new Map();
    this.maths = new Maths(stats, this.initial, page.assetBase);
    this.study = new Study(this.url, this.demos);
    this.keys = new Keys();
    this.revealReady = false; this.afterDone = false;
    this.sections = [];
  }

  // what the first slide does not need waits until its frame is on screen
  afterFirstPaint() {
    if (this.afterDone) return;
    this.afterDone = true;
    this.maths.load();
    setTimeout(() => { this.buildAll(); this.maths.renderRest(); this.loadNotes(); this.loadFonts(); }, 0);
  }
  buildDemo(section) {
    if (this.demos.has(section.id)) return;
    try { this.demos.set(section.id, this.print ? this.print.demo(section, this) : new Demo(section, this)); } catch (e) { console.error("demo", section.id, e); }
  }
  buildAll() { for (const section of this.sections) this.buildDemo(section); }
  // every font face the deck declares (KaTeX's, the theme's), once the first slide is up: a slide shown
  // later is laid out in its own fonts at once (only the slides near the current one are laid out;
  // the others would fetch theirs when first shown, and shift as they come)
  loadFonts() { if (document.fonts) for (const f of document.fonts) if (f.status === "unloaded") f.load().catch(() => {}); }
  // the speaker-notes plugin (S key) is loaded once the first slide is up
  loadNotes() {
    const s = document.createElement("script");
    s.src = `${this.page.assetBase}vendor/reveal.js/plugin/notes.js`;
    s.onload = () => Reveal.registerPlugin(RevealNotes);
    document.head.append(s);
  }

  onReply(e) {
    const { header, payload } = e.detail;
    const d = this.demos.get(header.view);
    if (!d) return;
    const t0 = performance.now(), stats = this.stats;
    d.onReply(header, payload);
    const busy = (stats.busy = stats.busy || {});
    busy[header.type] = (busy[header.type] || 0) + performance.now() - t0;
  }
  onError(e) {
    const { header } = e.detail;
    const d = this.demos.get(header.view);
    this.stats.errors.push(header.message);
    if (d) { d.showError(header.message); d.onError(header); } else console.warn("server:", header.message);
  }

  // the deck's start, in the order the first frame needs: formulas of the first slide, the panels'
  // places, the transport (its socket opens while reveal.js lays out the deck), the first demo, reveal.js
  bind() {
    const { maths, stats, study, transport, url, print } = this;
    if (print) print.bind(this);  // before anything reads the slides: ?only= leaves those only
    plot.bind();
    maths.bind();
    stats.timeline.katex = performance.now();
    study.prepare();  // before the first layout: no panel flashes in present mode
    url.bind(this.demos);
    maths.current = () => (this.revealReady ? Reveal.getCurrentSlide() : null);
    transport.addEventListener("open", () => { for (const d of this.demos.values()) d.onReconnect(); });
    transport.addEventListener("reply", (e) => this.onReply(e));
    transport.addEventListener("error", (e) => this.onError(e));

    this.sections = [...document.querySelectorAll("section[data-demo]")];
    for (const section of this.sections) if (section.id === this.initial) this.buildDemo(section);
    setTimeout(() => this.afterFirstPaint(), 1500);
    if (!this.receiver) transport.bind();   // at once: the socket opens while reveal.js lays out the deck
    const initialDemo = this.demos.get(this.initial);
    if (initialDemo) initialDemo.shownAt = 0;  // timed from navigation

    if (print) print.beforeReveal();  // every slide's stills now, before reveal.js copies pages
    this.keys.bind();
    // a reader who asked the system for less motion gets no slide transitions (css/deck.css stops
    // the page's own animations)
    const still = window.matchMedia ? matchMedia("(prefers-reduced-motion: reduce)") : null;
    const transition = () => (still && still.matches ? "none" : "fade");
    if (still) still.addEventListener("change", () => { if (Reveal.isReady()) Reveal.configure({ transition: transition(), backgroundTransition: transition() }); });
    Reveal.initialize({
      hash: true, history: false, slideNumber: "c/t", controls: false, width: 1920, height: 1080, margin: 0,
      minScale: 0.2, maxScale: 2.0, center: false, transition: transition(), backgroundTransition: transition(), transitionSpeed: "fast",
      keyboardCondition, plugins: [], ...this.page.reveal, ...(print ? print.revealConfig() : {}),
    }).then(() => this.onReveal(initialDemo));
  }

  onReveal(initialDemo) {
    const stats = this.stats, demos = this.demos;
    stats.timeline.reveal = performance.now();
    this.revealReady = true;
    this.study.bind();
    if (!initialDemo) this.afterFirstPaint();
    if (initialDemo && initialDemo.drawnSeq >= 0) {
      // its frame arrived while the deck was being laid out: it is on screen with the slide
      requestAnimationFrame(() => {
        if (!(initialDemo.id in stats.firstFrame)) stats.firstFrame[initialDemo.id] = performance.now();
        this.afterFirstPaint();
        setTimeout(() => initialDemo.firstFramePainted(), 0);
      });
    }
    let initial = true;
    const show = () => {
      const cur = Reveal.getCurrentSlide();
      this.maths.fit(cur);
      if (cur && cur.dataset.demo) this.buildDemo(cur);
      const d = cur && demos.get(cur.id);
      // first frame is timed from navigation: page load (time origin 0) or the slide change
      if (d) { if (d.shownAt === undefined) d.shownAt = initial ? 0 : performance.now(); d.update(); Study.place(d); }
      initial = false;
    };
    Reveal.on("slidechanged", show);
    Reveal.on("ready", show);
    if (this.receiver) for (const d of demos.values()) d.updateStill();
    show();
  }
}

// The entry modules' start: the print view where reveal.js's ?print-pdf asks for it, the deck, the
// test hook; returns the deck. transport: the Transport this page's frames come from.
export function startDeck({ page, stats, transport }) {
  const print = PrintMode.requested() ? new PrintMode(location.search) : null;
  const deck = new Deck({ page, stats, transport, print });
  exposeForTests({ deck, demos: deck.demos, stats, textReport, layoutReport,
    plot: { minTextPx: plot.minTextPx, redrawAll: plot.redrawAll, chart: plot.chart, legendLayout: plot.legendLayout, drawMs: plot.drawMs,
      fmt: plot.fmt, summary: plot.summary },
    ...(print ? { print: print.status } : {}) });
  deck.bind();
  return deck;
}
