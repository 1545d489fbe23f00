// main.js: the entry module. Owns the deck: builds a Demo per section[data-demo] (the slide the
// page opens on first, the others once its first frame is on screen), routes the transport's
// replies to demos, starts reveal.js, KaTeX and the speaker-notes plugin in that order.
//
// What others plug into: window.__pbrDeck = {demos, transport, url, maths, study, stats}; a module that
// wants a different transport (offline copy, print stills) sets window.__pbrTransport before this
// module runs (any object with transport.js's interface).
import { stats } from "./stats.js";
import { SocketTransport } from "./transport.js";
import { UrlState } from "./url.js";
import { Maths } from "./maths.js";
import { Demo } from "./demo.js";
import { Study } from "./study.js";
import "./report.js";
import { PRINT, PrintDemo, printConfig, printLaidOut } from "./print.js";

const url = new UrlState();
const RECEIVER = url.receiver, INITIAL = url.initial;
const maths = new Maths(stats, INITIAL);
maths.bind();
stats.timeline.katex = performance.now();

const study = new Study(url);
study.prepare();  // before the first layout: no panel flashes in present mode
const transport = window.__pbrTransport || new SocketTransport(stats);
const demos = new Map();
url.bind(demos);

let afterDone = false;
const deck = {
  transport, url, stats, maths, demos, study, receiver: RECEIVER, initial: INITIAL, revealReady: false,
  // what the first slide does not need waits until its frame is on screen
  afterFirstPaint() {
    if (afterDone) return;
    afterDone = true;
    maths.load();
    setTimeout(() => { buildAll(); maths.renderRest(); loadNotes(); loadFonts(); }, 0);
  },
};
window.__pbrDeck = deck;
window.__pbrDemos = demos;
maths.current = () => (deck.revealReady ? Reveal.getCurrentSlide() : null);

transport.addEventListener("open", () => { for (const d of demos.values()) d.onReconnect(); });
transport.addEventListener("reply", (e) => {
  const { header, payload } = e.detail;
  const d = demos.get(header.view);
  if (!d) return;
  const t0 = performance.now();
  d.onReply(header, payload);
  const busy = (stats.busy = stats.busy || {});
  busy[header.type] = (busy[header.type] || 0) + performance.now() - t0;
});
transport.addEventListener("error", (e) => {
  const { header } = e.detail;
  const d = demos.get(header.view);
  stats.errors.push(header.message);
  if (d) { d.showError(header.message); d.onError(header); } else console.warn("server:", header.message);
});

const buildDemo = (section) => {
  if (demos.has(section.id)) return;
  try { demos.set(section.id, new (PRINT ? PrintDemo : Demo)(section, deck)); } catch (e) { console.error("demo", section.id, e); }
};
const sectionsWithDemos = [...document.querySelectorAll("section[data-demo]")];
for (const section of sectionsWithDemos) if (section.id === INITIAL) buildDemo(section);
const buildAll = () => { for (const section of sectionsWithDemos) buildDemo(section); };
// every font face the deck declares (KaTeX's, the theme's), once the first slide is up: a slide shown
// later is laid out in its own fonts at once (only the slides near the current one are laid out;
// the others would fetch theirs when first shown, and shift as they come)
const loadFonts = () => { if (document.fonts) for (const f of document.fonts) if (f.status === "unloaded") f.load().catch(() => {}); };
// the speaker-notes plugin (S key) is loaded once the first slide is up
const loadNotes = () => {
  const s = document.createElement("script");
  s.src = `${window.__pbrAssetBase ?? "/"}vendor/reveal.js/plugin/notes.js`;  // "" in the static copy
  s.onload = () => Reveal.registerPlugin(RevealNotes);
  document.head.append(s);
};
setTimeout(() => deck.afterFirstPaint(), 1500);
if (!RECEIVER) transport.bind();   // at once: the socket opens while reveal.js lays out the deck
const initialDemo = demos.get(INITIAL);
if (initialDemo) initialDemo.shownAt = 0;  // timed from navigation

if (PRINT) {  // every slide's images now: a page prints them all (on screen they load when shown)
  for (const img of document.querySelectorAll('img[loading="lazy"]')) img.loading = "eager";
  buildAll(); Reveal.on("pdf-ready", printLaidOut);
}  // stills, before reveal.js copies pages
Reveal.initialize({
  hash: true, history: false, slideNumber: "c/t", controls: false, width: 1920, height: 1080, margin: 0,
  minScale: 0.2, maxScale: 2.0, center: false, transition: "fade", transitionSpeed: "fast",
  plugins: [], ...printConfig(),
}).then(() => {
  stats.timeline.reveal = performance.now();
  deck.revealReady = true;
  deck.study.bind();
  if (!initialDemo) deck.afterFirstPaint();
  if (initialDemo && initialDemo.drawnSeq >= 0) {
    // its frame arrived while the deck was being laid out: it is on screen with the slide
    requestAnimationFrame(() => {
      if (!(initialDemo.id in stats.firstFrame)) stats.firstFrame[initialDemo.id] = performance.now();
      deck.afterFirstPaint();
      setTimeout(() => initialDemo.firstFramePainted(), 0);
    });
  }
  let initial = true;
  const show = () => {
    const cur = Reveal.getCurrentSlide();
    maths.fit(cur);
    if (cur && cur.dataset.demo) buildDemo(cur);
    const d = cur && demos.get(cur.id);
    // first frame is timed from navigation: page load (time origin 0) or the slide change
    if (d) { if (d.shownAt === undefined) d.shownAt = initial ? 0 : performance.now(); d.update(); Study.place(d); }
    initial = false;
  };
  Reveal.on("slidechanged", show);
  Reveal.on("ready", show);
  if (RECEIVER) for (const d of demos.values()) d.updateStill();
  show();
});
