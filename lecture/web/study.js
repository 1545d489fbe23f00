// study.js: owns studying vs presenting. While studying (the default), each demo slide shows a
// "What to look for" panel (the slide's declared `look:` hint and its parameters' help texts) and
// every slide whose notes have "Precise:" paragraphs gets a "More" disclosure with them, so a
// student alone reaches what the speaker view says. One key (W) hides both for presenting and shows
// them again; the choice is in the URL (?mode=present), so a link opens the way it was left.
import { h } from "./dom.js";

export class Study {
  constructor(url) {
    this.url = url;
    this.present = url.params.get("mode") === "present";
  }
  // before reveal.js lays out the deck: the disclosures, and the mode the URL asks for
  // Each slide's text column, .slide-text, also holds its "More", (demo slides) its panel and the
  // pixel readout: it is the column (class "side"), and whatever moves the slide's text (the
  // classroom's phone view) moves them with it.
  prepare() {
    for (const section of document.querySelectorAll(".reveal .slides section")) {
      const text = section.querySelector(":scope > .slide-text");
      if (!text) continue;
      text.classList.add("side");
      this.more(section);
    }
    this.apply();
  }
  bind() {
    this.onKey = () => this.toggle();
    // in reveal.js's key map, so its help overlay (?) lists it
    Reveal.addKeyBinding({ keyCode: 87, key: "W", description: "Hide / show \u201cwhat to look for\u201d and \u201cmore\u201d (present / study)" }, this.onKey);
  }
  unbind() { Reveal.removeKeyBinding(87); }
  toggle(present = !this.present) {
    this.present = present;
    this.apply();
    this.url.setMode(present ? "present" : null);
  }
  apply() {
    document.documentElement.classList.toggle("present-mode", this.present);
    if (!this.present && window.Reveal && Reveal.isReady()) {
      const d = window.__pbrDemos && window.__pbrDemos.get(Reveal.getCurrentSlide().id);
      if (d) Study.place(d);
    }
  }

  // the notes' "Precise:" paragraphs, in a disclosure on the slide itself
  more(section) {
    const notes = section.querySelector("aside.notes");
    const text = section.querySelector(".slide-text");
    if (!notes || !text || section.querySelector(".more")) return;
    const precise = [...notes.querySelectorAll("p")].filter((p) => /^\s*Precise:/.test(p.textContent));
    if (!precise.length) return;
    const body = h("div", { class: "more-body" }, ...precise.map((p) => {
      const q = p.cloneNode(true);
      q.innerHTML = q.innerHTML.replace(/^\s*Precise:\s*/, "");
      return q;
    }));
    text.append(h("details", { class: "more" }, h("summary", {}, "More: what is precise here"), body));
  }

  // a demo's panel: built by the demo (it knows its declaration), placed beside the slide text
  static look(demo) {
    const decl = demo.decl;
    const items = decl.params.filter((p) => p.help).map((p) =>
      h("li", {}, h("b", {}, p.label), " ", p.help));
    const panel = h("div", { class: "look", role: "note" },
      h("div", { class: "look-title" }, "What to look for"),
      decl.look ? h("p", { class: "look-hint" }, decl.look) : null,
      items.length ? h("ul", {}, ...items) : null);
    (demo.section.querySelector(".side") || demo.section).append(panel);
    return panel;
  }

  // The panel goes where it fits, in this order: the row under the render (beside the plots, if
  // any), under the demo's controls, under the slide's text; where none has the room it stays in
  // the one it overflows least and scrolls. The slide is laid out in its own 1920x1080 pixels at
  // every window size, so this is decided once per demo, when first shown.
  static place(demo) {
    const panel = demo.look;
    if (!panel || demo.lookPlaced || document.documentElement.classList.contains("present-mode")) return;
    const boxes = [demo.host.querySelector(".plots"), demo.host.querySelector(".demo-controls"), demo.section.querySelector(".side")];
    if (boxes.some((b) => !b) || !boxes[1].offsetHeight) return;
    const over = (box) => Math.max(box.scrollHeight - box.clientHeight, box.scrollWidth - box.clientWidth);
    const put = (box) => { const probe = box.querySelector(":scope > .probe"); box.insertBefore(panel, probe); };
    let best = null;
    for (const box of boxes) {
      put(box);
      const o = over(box);
      if (o <= 1) { best = null; break; }
      if (!best || o < best.o) best = { box, o };
    }
    if (best) put(best.box);
    demo.lookPlaced = true;
  }
}
