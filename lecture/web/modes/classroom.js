// modes/classroom.js: owns classroom following (`pbr-lecture serve --classroom`; started by
// modes/classroom-entry.js once /api/classroom answers). Talks to /classroom/ws (lecture/classroom/room.py):
//   presenter (opened the link with #presenter=TOKEN; the boot script moved the token to
//   sessionStorage before anything read the URL): sends {type: "hello", token}, then an update on
//   every change of the slide, a fragment, a demo (getState() of demo/demo.js), the probed
//   pixel, the pace; shows how many follow and how many are on their own (bar, speaker notes).
//   follower (everyone else): applies the lecturer's state (Reveal.slide, demo.setState); the
//   lecturer's current demo's frames are pushed on this socket (rendered once for the room), other
//   demos render through the ordinary frame path; a user change of a demo (its "change" event) or, when the
//   lecturer paces, a slide change of its own detaches it; the "Rejoin" button or the R key snaps
//   back. In portrait on a phone the current slide is laid out for the screen (#pbr-phone).
// Hand-ins: on an exercise's slide a follower may hand in its BRDF ({type: "handin", view, source};
//   the answer {type: "handin", n, label} or an error with its lines); the presenter is sent the
//   list ({type: "handins", items, shown}) and shows one to the room ({type: "show", n, params};
//   n: null stops): the state's `shown` puts its text in every follower's editor, read-only, and
//   the room's pushed frames are drawn with it; the presenter's own page draws it as its own BRDF.
// The audience address and its QR code go on the title slide (and the speaker notes). Its layout:
// css/classroom.css.
import { controlFocused } from "../deck/keys.js";
import { h } from "../lib/dom.js";
import { socketUrl } from "../deck/transport.js";

const TOKEN_KEY = "pbrPresenterToken";
const PHONE = "(max-width: 600px) and (orientation: portrait)";
const SIZES = [256, 512, 768, 1024];

export class Classroom {
  // deck: the Deck (deck/deck.js); info: /api/classroom's answer {audience_url, qr, ...}
  constructor(deck, info) {
    this.deck = deck; this.info = info;
    this.token = sessionStorage.getItem(TOKEN_KEY);
    this.role = "follower";
    this.claiming = !!this.token;
    this.lecturer = { version: 0, pace: "lecturer", slide: null, demos: {}, pins: {} };
    this.applied = {};        // demo id -> version of the lecturer's entry last applied
    this.appliedPins = {};    // demo id -> version of the lecturer's pins last applied
    this.detached = false;
    this.applying = 0;        // > 0 while this module moves the deck (not the user)
    this.queue = { slide: false, demos: new Set(), pins: new Set(), pace: null };
    this.probe = {};          // presenter: demo id -> {u, v} or null
    this.seq = 0;
    this.counts = null;
    this.stats = { states: 0, applied: 0, refused: [], sent: 0, pushed: 0 };
    this.localAt = {};        // demo id -> [[lecturer version, the demo's own version once applied], ...]
    this.handins = null;      // presenter: the room's hand-ins {items, shown, shown_params}
  }

  bind() {
    document.documentElement.classList.add("classroom");
    this.buildBar();
    this.joinBox();
    for (const d of this.deck.demos.values()) this.watchDemo(d);
    // demos are built lazily (the first slide's first, the others once its frame is up)
    const demos = this.deck.demos, set = demos.set.bind(demos);
    demos.set = (k, d) => { set(k, d); this.watchDemo(d); return demos; };
    document.addEventListener("keydown", (e) => {
      if (controlFocused()) return;  // a control keeps its keys (deck/keys.js)
      if ((e.key === "r" || e.key === "R") && this.role === "follower" && !e.ctrlKey && !e.metaKey) this.rejoin();
    });
    this.phone = matchMedia(PHONE);
    this.phone.addEventListener("change", () => this.layoutPhone());
    const onReveal = () => {
      Reveal.on("slidechanged", () => this.onSlide());
      Reveal.on("fragmentshown", () => this.onFragment());
      Reveal.on("fragmenthidden", () => this.onFragment());
      this.layoutPhone();
      this.applyLecturer();
    };
    if (Reveal.isReady()) onReveal(); else Reveal.on("ready", onReveal);
    this.connect();
  }

  // ---- the socket --------------------------------------------------------------------------------
  connect() {
    const ws = new WebSocket(socketUrl("/classroom/ws"));
    this.ws = ws;
    ws.onopen = () => {
      if (this.token) ws.send(JSON.stringify({ type: "hello", token: this.token }));
      else if (this.detached) this.sendStatus();
      this.pushSize = undefined; this.syncPush();  // a new socket: ask for the frames again
    };
    ws.binaryType = "arraybuffer";
    ws.onmessage = (e) => (typeof e.data === "string" ? this.onMessage(JSON.parse(e.data)) : this.onPushed(e.data));
    ws.onclose = () => { this.ws = null; setTimeout(() => this.connect(), 1000); };
  }
  send(obj) { if (this.ws && this.ws.readyState === 1) { this.ws.send(JSON.stringify(obj)); return true; } return false; }
  onMessage(msg) {
    if (msg.type === "state") return this.onState(msg);
    if (msg.type === "counts") return this.onCounts(msg);
    if (msg.type === "handins") return this.onHandins(msg);
    if (msg.type === "handin" || (msg.type === "error" && msg.request_type === "handin")) {
      const d = this.deck.demos.get(msg.view || this.handinView);
      if (d && d.exercise) d.exercise.handedIn(msg);
      if (msg.type === "handin") return;
    }
    if (msg.type === "hello") {
      if (msg.role === "presenter") { this.role = "presenter"; this.claiming = false; this.becomePresenter(); }
      return;
    }
    if (msg.type === "error") {
      this.stats.refused.push(msg.message);
      if (msg.request_type === "hello") {
        // a wrong or stale token: this page follows like any other
        sessionStorage.removeItem(TOKEN_KEY);
        this.token = null; this.claiming = false;
        this.notice(msg.message);
        this.applyLecturer();
      } else if (msg.request_type === "show") this.notice(msg.message);
      else console.warn("classroom:", msg.message);
    }
  }

  // ---- follower ----------------------------------------------------------------------------------
  onState(msg) {
    this.stats.states++;
    const L = this.lecturer;
    Object.assign(L.demos, msg.demos);
    Object.assign(L.pins, msg.pins || {});
    if (msg.shown) { L.shown = msg.shown.handin; L.shownV = msg.shown.v; }
    L.version = msg.version; L.pace = msg.pace; L.slide = msg.slide; L.seq = msg.seq;
    if (this.role === "presenter" || this.claiming) return;
    this.updateBar();
    if (!this.detached) this.applyLecturer();
  }
  applyLecturer() {
    if (this.role !== "follower" || this.claiming || this.detached || !window.Reveal || !Reveal.isReady()) return;
    const L = this.lecturer;
    if (L.slide && L.pace === "lecturer") this.goTo(L.slide);
    for (const [id, entry] of Object.entries(L.demos)) {
      const d = this.deck.demos.get(id);
      if (d && this.applied[id] !== entry.v) this.applyDemo(d, entry);
    }
    for (const [id, entry] of Object.entries(L.pins)) {
      const d = this.deck.demos.get(id);
      if (d && this.appliedPins[id] !== entry.v) this.applyPins(d, entry);
    }
    this.applyShown();
    this.syncPush();
    this.updateBar();
  }
  // pushed frames: while this page follows and shows the lecturer's slide, that demo's frames come
  // on this socket right after each state, rendered once for the room (one message per state, no
  // request); the demo asks for no frame of its own meanwhile (demo.pushed). Any other demo, or
  // this one once detached, asks for its own as ever.
  syncPush() {
    const L = this.lecturer, cur = window.Reveal && Reveal.isReady() ? Reveal.getCurrentSlide() : null;
    const follow = this.role === "follower" && !this.claiming && !this.detached && L.slide && cur && cur.id === L.slide.id;
    const here = follow ? this.deck.demos.get(L.slide.id) || null : null;
    for (const d of this.deck.demos.values()) {
      const on = d === here;
      if (!!d.pushed !== on) { d.pushed = on; if (!on && d.active()) d.update(); }
    }
    const size = here ? here.frameSize() : null;
    if (size !== this.pushSize && this.send({ type: "frames", size })) this.pushSize = size;
  }
  onPushed(data) {
    const n = new DataView(data).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(data, 4, n)));
    const d = this.deck.demos.get(header.view);
    if (!d || !d.pushed) return;
    this.stats.pushed++;
    // the demo's own version for that lecturer state (for its paint bookkeeping)
    let version = d.version;
    for (const [lv, dv] of this.localAt[d.id] || []) if (lv <= header.version) version = dv;
    d.onPushed(header, new Uint8Array(data, 4 + n), version);
  }
  goTo(s) {
    const cur = Reveal.getIndices();
    if (cur.h === s.h && (cur.v || 0) === s.v && (cur.f ?? -1) === s.f) return;
    const target = document.getElementById(s.id);
    const idx = target ? Reveal.getIndices(target) : { h: s.h, v: s.v };
    this.applying++;
    try { Reveal.slide(idx.h, idx.v || 0, s.f); } finally { this.applying--; }
  }
  applyDemo(d, entry) {
    const params = { ...entry.params }, ui = entry.ui || {};
    const view = params.view !== undefined ? params.view : d.defaults.view;
    delete params.view;
    this.applying++;
    try {
      d.setState({ params, view, compare: ui.compare !== undefined ? ui.compare : true });
    } finally { this.applying--; }
    this.applied[d.id] = entry.v;
    const at = (this.localAt[d.id] = this.localAt[d.id] || []);
    at.push([entry.v, d.version]);
    if (at.length > 64) at.splice(0, 32);
    this.stats.applied++;
    this.followProbe(d, ui.probe || null);
  }
  applyPins(d, entry) {
    this.applying++;
    try { d.plots.setPins(entry.pins || {}); } finally { this.applying--; }
    this.appliedPins[d.id] = entry.v;
  }
  // the lecturer's probed pixel: the same probe request for this page's frame, and a marker
  followProbe(d, probe) {
    let mark = d.render.querySelector(".classroom-probe");
    if (!probe) { if (mark) mark.hidden = true; return; }
    if (!mark) { mark = h("div", { class: "classroom-probe", title: "the pixel the lecturer reads" }); d.render.append(mark); }
    mark.hidden = false;
    mark.style.left = `${d.canvas.offsetLeft + probe.u * d.canvas.offsetWidth}px`;
    mark.style.top = `${d.canvas.offsetTop + probe.v * d.canvas.offsetHeight}px`;
    const size = d.frameHeader ? d.frameHeader.size : 512;
    const x = Math.min(size - 1, Math.floor(probe.u * size)), y = Math.min(size - 1, Math.floor(probe.v * size));
    d.transport.send({ type: "probe", view: d.id, seq: ++d.auxSeq, size, x, y, params: d.requestParams() });
  }
  watchDemo(d) {
    if (d.__classroom) return;
    d.__classroom = true;
    if (d.exercise) {
      d.exercise.enableHandin(this.role === "presenter" ? null : (source) => this.handIn(d, source));
      d.exercise.onParams = (params) => this.showParams(d, params);
      if (this.role === "presenter") this.listHandins();
    }
    // frame sizes in a few steps, so the room's screens ask for the same (params, size, quality)
    // and the server renders each state once for all of them
    const own = d.frameSize.bind(d);
    d.frameSize = () => { const s = own(); return SIZES.find((x) => x >= s) || SIZES[SIZES.length - 1]; };
    // "change" is emitted for the user's own changes only (never by setState)
    d.addEventListener("change", (e) => {
      if (this.role === "presenter") {
        if (e.detail && e.detail.name === "pins") { this.queue.pins.add(d.id); return this.flushSoon(); }
        return this.queueDemo(d.id);
      }
      if (!this.applying) this.detach();
    });
    d.canvas.addEventListener("mousemove", (e) => {
      if (this.role !== "presenter") return;
      const r = d.canvas.getBoundingClientRect();
      this.probe[d.id] = { u: Math.max(0, Math.min(1, (e.clientX - r.left) / r.width)), v: Math.max(0, Math.min(1, (e.clientY - r.top) / r.height)) };
      this.queueDemo(d.id);
    });
    d.canvas.addEventListener("mouseleave", () => { if (this.role === "presenter") { this.probe[d.id] = null; this.queueDemo(d.id); } });
    if (this.role === "follower" && !this.detached) {
      const entry = this.lecturer.demos[d.id], pins = this.lecturer.pins[d.id];
      if (entry) this.applyDemo(d, entry);
      if (pins) this.applyPins(d, pins);
      if (d.exercise) this.applyShown();
    }
  }
  onSlide() {
    if (this.role === "presenter") { this.queue.slide = true; return this.flushSoon(); }
    this.layoutPhone();
    // while the lecturer paces, a slide change of the follower's own is a detach
    const L = this.lecturer;
    if (!this.applying && !this.detached && L.pace === "lecturer" && L.slide && Reveal.getCurrentSlide().id !== L.slide.id) this.detach();
    this.syncPush();
    this.updateBar();
  }
  onFragment() { if (this.role === "presenter") { this.queue.slide = true; this.flushSoon(); } }
  // the hand-in the lecturer shows: in the editor of its demo while this page follows
  applyShown() {
    if (this.role !== "follower" || this.claiming) return;  // the presenter's own: listHandins
    const s = !this.detached ? this.lecturer.shown || null : null;
    for (const d of this.deck.demos.values()) if (d.exercise) d.exercise.showHandin(s && s.view === d.id ? s : null);
  }
  handIn(d, source) {
    this.handinView = d.id;
    if (!this.send({ type: "handin", view: d.id, source })) d.exercise.handedIn({ type: "error", message: "not connected to the classroom" });
  }
  detach() {
    if (this.detached) return;
    this.detached = true;
    this.applyShown();
    this.sendStatus();
    this.syncPush();
    this.updateBar();
  }
  rejoin() {
    this.detached = false;
    // demos this follower changed that the lecturer never touched go back to their defaults
    for (const d of this.deck.demos.values()) {
      const entry = this.lecturer.demos[d.id];
      if (entry) this.applyDemo(d, entry);
      else if (Object.keys(d.params).length) { this.applying++; try { d.setState({ params: {}, view: d.defaults.view }); } finally { this.applying--; } }
      this.applyPins(d, this.lecturer.pins[d.id] || { pins: {}, v: 0 });
    }
    this.applied = {}; this.appliedPins = {};
    if (this.lecturer.slide) this.goTo(this.lecturer.slide);
    this.applyLecturer();
    this.sendStatus();
    this.updateBar();
  }
  sendStatus() { this.send({ type: "status", status: this.detached ? "detached" : "following" }); }

  // ---- presenter ---------------------------------------------------------------------------------
  becomePresenter() {
    document.documentElement.classList.add("classroom-presenter");
    this.layoutPhone();
    // the presenter's page is the truth: everything it shows goes out at once
    this.queue.slide = true; this.queue.pace = this.lecturer.pace || "lecturer";
    for (const d of this.deck.demos.values()) { this.queue.demos.add(d.id); this.queue.pins.add(d.id); }
    this.flushSoon();
    this.updateBar();
    this.speakerNotes();
    for (const d of this.deck.demos.values()) if (d.exercise) d.exercise.enableHandin(null);
    this.listHandins();
  }

  // ---- hand-ins (presenter) ----------------------------------------------------------------------
  onHandins(msg) {
    if (this.role !== "presenter") return;
    this.handins = msg;
    this.listHandins();
  }
  // the list in each exercise's pane, newest first: the label, the time, the server's check, and
  // a button that shows it to the room (or stops showing it)
  listHandins() {
    const H = this.handins;
    if (this.role !== "presenter" || !H) return;
    const shown = H.items.find((e) => e.n === H.shown) || null;
    for (const d of this.deck.demos.values()) {
      const pane = d.exercise;
      if (!pane) continue;
      let box = pane.el.querySelector(".ex-handins");
      if (!box) { box = h("div", { class: "ex-handins", role: "region", "aria-label": "hand-ins" }); pane.el.querySelector(".ex-head").after(box); }
      const mine = H.items.filter((e) => e.view === d.id).reverse();
      const status = { checking: "checking…", passed: "✓ passes the check", failed: "✗ fails the check", broken: "✗ broken", unchecked: "not checked" };
      box.replaceChildren(h("b", {}, mine.length ? `Hand-ins (${mine.length}, the last ${H.max} kept)` : "No hand-ins yet"),
        ...(shown && shown.view === d.id ? [h("button", { class: "ex-unshow", onclick: () => this.send({ type: "show", n: null }) }, `Stop showing ${shown.label}`)] : []),
        h("ol", {}, ...mine.map((e) => h("li", { class: `ex-handin-item ${e.status}${e.n === H.shown ? " shown" : ""}`, "data-n": e.n,
          title: e.message || e.verdict || "" },
          h("span", { class: "ex-handin-label" }, `${e.label} · ${new Date(e.t * 1000).toLocaleTimeString([], { hour: "2-digit", minute: "2-digit" })} · ${status[e.status] || e.status}`),
          e.n === H.shown ? h("span", { class: "ex-handin-on" }, "shown to the room")
            : h("button", { class: "ex-show", disabled: e.status === "broken" ? "" : null, onclick: () => this.send({ type: "show", n: e.n }) }, "Show to the room")))));
      const entry = shown && shown.view === d.id ? { ...shown, params: H.shown_params || {}, compile: true } : null;
      pane.showHandin(entry);
      pane.toggle.textContent = mine.length ? `Your BRDF · ${mine.length} hand-in${mine.length > 1 ? "s" : ""}` : "Your BRDF";
    }
  }
  // the presenter moves a shown hand-in's own sliders: the room's frames follow (once a frame)
  showParams(d, params) {
    const H = this.handins;
    if (this.role !== "presenter" || !H || H.shown === null || !d.exercise.shown) return;
    this.showQueued = { type: "show", n: H.shown, params: { ...params } };
    if (this.showTimer) return;
    this.showTimer = requestAnimationFrame(() => { this.showTimer = null; this.send(this.showQueued); });
  }
  queueDemo(id) { this.queue.demos.add(id); this.flushSoon(); }
  flushSoon() {
    // one update per animation frame at most: a 60 Hz drag is 60 updates a second
    if (this.flushing) return;
    this.flushing = true;
    const go = () => { this.flushing = false; this.flush(); };
    if (document.hidden) setTimeout(go, 16); else requestAnimationFrame(go);
  }
  flush() {
    if (this.role !== "presenter" || !Reveal.isReady()) return;
    const msg = { type: "update", seq: ++this.seq };
    if (this.queue.slide) {
      const cur = Reveal.getCurrentSlide(), idx = Reveal.getIndices();
      msg.slide = { id: cur.id, h: idx.h, v: idx.v || 0, f: idx.f ?? -1 };
    }
    if (this.queue.pace) msg.pace = this.queue.pace;
    if (this.queue.demos.size) {
      msg.demos = {};
      for (const id of this.queue.demos) {
        const d = this.deck.demos.get(id);
        if (!d) continue;
        const s = d.getState();
        msg.demos[id] = { params: { ...s.params, view: s.view }, ui: { compare: s.compare, probe: this.probe[id] || null } };
      }
    }
    if (this.queue.pins.size) {
      msg.pins = {};
      for (const id of this.queue.pins) { const d = this.deck.demos.get(id); if (d) msg.pins[id] = d.getState().pins; }
    }
    if (this.send(msg)) { this.queue = { slide: false, demos: new Set(), pins: new Set(), pace: null }; this.stats.sent++; }
  }
  setPace(pace) { this.lecturer.pace = pace; this.queue.pace = pace; this.flushSoon(); this.updateBar(); }
  onCounts(c) {
    this.counts = c;
    this.updateBar();
    this.speakerNotes();
  }
  speakerNotes() {
    // the speaker view (S) shows the current slide's notes: each carries the audience address,
    // its QR code and the counts; the notes are re-sent to the speaker window when they change
    if (this.role !== "presenter") return;
    const c = this.counts || { following: 0, detached: 0 };
    // inline styles: the speaker window does not load this page's style sheets
    const html = `<div class="classroom-notes" style="display:flex;gap:12px;align-items:center;margin-bottom:10px">` +
      `<img alt="QR code of the audience address" src="${location.origin}${this.info.qr}" style="width:120px;height:120px;background:#fff">` +
      `<div><b>Audience:</b> ${this.info.audience_url}<br><span class="classroom-counts">${c.following} following, ` +
      `${c.detached} on their own</span> (${this.lecturer.pace}-paced)</div></div>`;
    for (const aside of document.querySelectorAll("aside.notes")) {
      let box = aside.querySelector(".classroom-notes-host");
      if (!box) { box = h("div", { class: "classroom-notes-host" }); aside.prepend(box); }
      box.innerHTML = html;
    }
    if (Reveal.isReady() && !this.notesTimer) this.notesTimer = setTimeout(() => {
      this.notesTimer = null;
      Reveal.dispatchEvent({ type: "resumed" });  // the notes plugin re-sends the current notes
    }, 250);
  }

  // ---- what the page shows -----------------------------------------------------------------------
  joinBox() {
    // the title slide: the audience address and its QR code, so a room joins in seconds
    const first = document.querySelector(".reveal .slides > section");
    if (!first || first.querySelector(".classroom-join")) return;
    first.append(h("div", { class: "classroom-join" },
      h("img", { src: this.info.qr, alt: `QR code of ${this.info.audience_url}` }),
      h("div", { class: "classroom-join-text" }, "Follow live on your phone or laptop:", h("br"), h("b", {}, this.info.audience_url))));
  }
  buildBar() {
    this.bar = h("div", { class: "classroom-bar", role: "status" });
    this.barText = h("span", { class: "classroom-bar-text" });
    this.rejoinButton = h("button", { class: "classroom-rejoin", onclick: () => this.rejoin(), title: "back to the lecturer's slide and values (R)" }, "Back to the lecturer (R)");
    this.paceButton = h("button", { class: "classroom-pace", onclick: () => this.setPace(this.lecturer.pace === "lecturer" ? "student" : "lecturer") });
    this.bar.append(this.barText, this.rejoinButton, this.paceButton);
    document.body.append(this.bar);
    this.updateBar();
  }
  notice(text) { this.noticeText = text; this.updateBar(); setTimeout(() => { this.noticeText = null; this.updateBar(); }, 8000); }
  updateBar() {
    if (!this.bar) return;
    const L = this.lecturer, here = window.Reveal && Reveal.isReady() ? Reveal.getCurrentSlide() : null;
    const lecturerTitle = L.slide ? (document.querySelector(`#${CSS.escape(L.slide.id)} h1, #${CSS.escape(L.slide.id)} h2`) || {}).textContent || L.slide.id : "";
    let text, rejoin = false;
    if (this.role === "presenter") {
      const c = this.counts || { following: 0, detached: 0 };
      text = `Classroom: ${c.following} following, ${c.detached} on their own`;
      this.paceButton.textContent = L.pace === "lecturer" ? "Lecturer-paced (switch to student-paced)" : "Student-paced (switch to lecturer-paced)";
    } else if (this.detached) {
      text = "On your own: your changes are yours alone."; rejoin = true;
    } else if (L.pace === "student" && L.slide && here && here.id !== L.slide.id) {
      text = `Student-paced: the lecturer is on \u201c${lecturerTitle}\u201d.`; rejoin = true;
    } else {
      text = L.slide ? "Following the lecturer" + (L.pace === "student" ? " (student-paced: browse freely)" : "") : "Waiting for the lecturer";
    }
    if (this.noticeText) text = this.noticeText;
    this.barText.textContent = text;
    this.rejoinButton.hidden = !rejoin;
    this.paceButton.hidden = this.role !== "presenter";
    this.bar.dataset.state = this.role === "presenter" ? "presenter" : this.detached ? "detached" : "following";
    if (this.valuesEl) this.showValues();
  }

  // ---- phone, portrait: the current slide laid out for the screen --------------------------------
  layoutPhone() {
    const on = this.role === "follower" && this.phone.matches && window.Reveal && Reveal.isReady();
    document.documentElement.classList.toggle("pbr-phone", !!on);
    const cur = on ? Reveal.getCurrentSlide() : null;
    if (this.phoneSlide && this.phoneSlide !== cur) this.unmountPhone();
    if (!on) { if (this.wasPhone) { this.wasPhone = false; Reveal.layout(); } return; }
    if (!this.wasPhone) { this.wasPhone = true; Reveal.layout(); }
    if (this.phoneSlide === cur) return;
    if (!this.phoneEl) {
      // the deck's own arrows and swipes are hidden with it: previous and next slide here
      const nav = h("nav", { class: "classroom-phone-nav" },
        h("button", { class: "prev", "aria-label": "previous slide", onclick: () => Reveal.prev() }, "‹ previous"),
        h("button", { class: "next", "aria-label": "next slide", onclick: () => Reveal.next() }, "next ›"));
      this.phoneEl = h("main", { id: "pbr-phone" }, nav);
      document.body.append(this.phoneEl);
    }
    // the slide's own elements move (listeners, canvases and typeset formulas with them)
    this.phoneSlide = cur;
    this.moved = [];
    for (const el of cur.querySelectorAll(":scope > .slide-text, :scope > .demo-host")) {
      const mark = document.createComment("pbr-phone");
      el.before(mark);
      this.moved.push([el, mark]);
      this.phoneEl.append(el);
    }
    // the lecturer's values right under the render, above this page's own controls
    this.valuesEl = h("div", { class: "classroom-values" });
    const d = this.deck.demos.get(cur.id);
    if (d) d.render.after(this.valuesEl); else this.phoneEl.append(this.valuesEl);
    this.showValues();
    if (d) { d.sizeKey = null; d.update(); }  // the canvas's new size: a frame for it
  }
  unmountPhone() {
    for (const [el, mark] of this.moved || []) { mark.replaceWith(el); }
    this.moved = [];
    if (this.valuesEl) this.valuesEl.remove();
    this.valuesEl = null;
    const d = this.phoneSlide && this.deck.demos.get(this.phoneSlide.id);
    this.phoneSlide = null;
    // after reveal.js has laid the slide out again: frames and plots for its sizes
    if (d) requestAnimationFrame(() => { d.sizeKey = null; d.update(); });
  }
  showValues() {
    // the lecturer's current values on this slide's demo, beside the follower's own controls
    const id = this.phoneSlide && this.phoneSlide.id, entry = id && this.lecturer.demos[id];
    const d = id && this.deck.demos.get(id);
    if (!d) { this.valuesEl.replaceChildren(); return; }
    const vals = entry ? entry.params : {};
    const rows = d.decl.params.map((p) => {
      const v = p.name in vals ? vals[p.name] : d.defaults[p.name];
      const s = Array.isArray(v) ? v.map((x) => Number(x).toFixed(2)).join(", ") : typeof v === "number" ? String(+v.toFixed(3)) : String(v);
      return h("li", {}, h("span", {}, p.label), " ", h("b", {}, s));
    });
    this.valuesEl.replaceChildren(h("h3", {}, "The lecturer's values"), h("ul", {}, ...rows));
  }
}
