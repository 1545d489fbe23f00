// demo/exercise.js: owns a demo's exercise (a slide's `exercise:` front matter, lecture/deck/slides.py):
// an editor holding a BRDF in BRDF Explorer's .brdf form (lecture/model/brdffile.py), compiled on the
// server, its compile errors shown with their lines, its own parameters as sliders, the ball drawn
// with it as f_r, and the check against the lecture's term (lecture/lab/brdfcheck.py): A, B, |A - B|
// of the state with the largest error, the verdict with its tolerance, each state's largest error
// and where it is.
//
// The editor is CodeMirror 6 (bundles/codemirror.js: one ES module served as /vendor/codemirror/codemirror.js),
// loaded when the pane first opens: line numbers, C highlighting (GLSL reads as C), Tab indents and
// Escape then Tab leaves it (indentWithTab), Ctrl+Enter compiles, each compile error a lint diagnostic
// on its line (marked in the gutter, underlined, mapped through later edits until the next compile);
// reveal.js's keys stop at the editor. Until it is loaded the source is the exercise's starting code.
// The tests reach the editor as the pane's `view` (its EditorView: __pbrTest.demos.get(id).exercise.view).
// The pane (demo/panes.js's seam, slot "brdf"): the demo routes replies of type brdf and
// brdf_check here, and decorate(msg) adds the BRDF's digest and its parameters to the demo's frame
// requests while "on the ball" is checked. Messages: {type: "brdf", view, seq, source} (the reply:
// {ok, digest, params, bound, compile_ms} or {ok: false, errors: [{line, message}], message}) and
// {type: "brdf_check", view, seq, brdf} (three JPEGs, the check in the header). The server forgets a
// socket's BRDF when the socket closes: after a reconnect the source is sent again.
// In a classroom (modes/classroom.js): enableHandin(fn) shows a "Hand in to the lecturer" button
// (fn(source) sends it; handedIn(reply) shows the answer), and showHandin(entry) puts the hand-in
// the lecturer shows to the room in the editor, read-only, until showHandin(null) gives the
// page its own text back.
import { h, fmt } from "../lib/dom.js";

const LABEL = { D: "D", G: "G", F: "F", specular: "the specular" };

export class ExercisePane {
  constructor(demo) {
    this.demo = demo; this.slot = "brdf"; this.visible = false;
    const ex = (this.ex = demo.decl.exercise);
    this.digest = null; this.params = {}; this.decls = []; this.onBall = true; this.compileSeq = null; this.checkSeq = null;
    this.view = null; this.cm = null; this.loading = null; this.errors = [];
    // reveal.js's keys (arrows, space, F, S...) are not for the editor (nor its search panel)
    this.editor = h("div", { class: "ex-editor", onkeydown: (e) => e.stopPropagation() });
    this.help = h("div", { class: "ex-help", id: `${demo.id}-ex-help` },
      "Ctrl+Enter compiles. Tab indents; Escape then Tab leaves the editor.");
    this.bytes = h("span", { class: "ex-bytes" });
    this.status = h("div", { class: "ex-status", role: "status" });
    this.sliders = h("div", { class: "ex-sliders" });
    this.ballBox = h("input", { type: "checkbox", class: "ex-on-ball", checked: "" });
    this.ballBox.addEventListener("change", () => { this.onBall = this.ballBox.checked; this.demo.touch(); });
    this.checkButton = h("button", { class: "ex-check", onclick: () => this.check(), disabled: "" },
      `Check against the lecture's ${LABEL[ex.term] || ex.term}`);
    this.canvases = ["a", "b", "d"].map((k) => h("canvas", { class: `ex-frame ex-${k}`, width: 128, height: 128 }));
    this.captions = ["the lecture's", "yours", "|A \u2212 B|"].map((t) => h("figcaption", {}, t));
    this.verdict = h("div", { class: "ex-verdict" });
    this.report = h("ol", { class: "ex-report" });
    this.result = h("div", { class: "ex-result", hidden: "" },
      h("div", { class: "ex-row" }, ...this.canvases.map((c, i) => h("figure", {}, c, this.captions[i]))),
      this.verdict, this.report);
    this.el = h("div", { class: "ex-panel", hidden: "" },
      h("div", { class: "ex-head" }, h("b", {}, ex.title),
        h("span", {}, ` \u2014 checked against the lecture's ${LABEL[ex.term] || ex.term}, relative error at most ${fmt(ex.tolerance)}`)),
      this.editor, this.help,
      h("div", { class: "ex-buttons" },
        h("button", { class: "ex-compile", onclick: () => this.compile(), title: "compile on the server (Ctrl+Enter)" }, "Compile"),
        this.checkButton,
        h("label", {}, this.ballBox, " on the ball"),
        h("button", { class: "ex-restart", onclick: () => this.restart(), title: "the exercise's starting code" }, "Start again"),
        this.bytes),
      this.status, this.sliders, this.result);
    this.toggle = h("button", { class: "ex-toggle", onclick: () => this.setVisible(!this.visible, true),
      title: `${ex.title}: write a BRDF, compile it, check it against the lecture's term` }, "Your BRDF");
    // the classroom's hand-in (hidden outside a classroom) and the hand-in the lecturer shows
    this.handinButton = h("button", { class: "ex-handin", hidden: "", onclick: () => this.handIn && this.handIn(this.text()),
      title: "send this BRDF to the lecturer, who may show it to the room" }, "Hand in to the lecturer");
    this.el.querySelector(".ex-buttons").insertBefore(this.handinButton, this.bytes);
    this.shownNote = h("div", { class: "ex-shown-note", hidden: "" });
    this.el.querySelector(".ex-head").after(this.shownNote);
    this.count();
  }

  // ---- the pane's seam ----
  setVisible(v, user = false) {
    this.visible = !!v; this.el.hidden = !v;
    if (v) this.load();
    this.toggle.classList.toggle("active", this.visible);
    this.demo.section.classList.toggle("ex-on", this.visible);
    if (user) this.demo.changed("exercise", this.visible);
    if (v && this.digest === null && this.compileSeq === null) this.compile();
    // opened by the user: the ball shows the exercise's term, the one the check compares
    // and the plots take the row under it (the A/B lab's row otherwise): yours against the lecture's term
    if (v && user && this.demo.ab && this.demo.ab.visible) this.demo.ab.setVisible(false, true);
    if (v && user && this.demo.decl.views.includes(this.ex.term)) this.demo.set("view", this.ex.term);
    else this.demo.touch();
  }
  request() {}
  onFrame() {}
  onError(header) {
    // a frame of a BRDF the server no longer holds (its worker was replaced after a deadline): back
    // to the lecture's f_r until it is compiled again; the demo still clears its frame in flight
    if (header.request_type === "frame" && this.digest !== null && /BRDF|deadline/.test(header.message || "")) {
      this.digest = null; this.checkButton.disabled = true; this.say(header.message, "bad");
      setTimeout(() => this.demo.touch(), 0);
      return false;
    }
    if (header.request_type === "brdf" && header.seq === this.compileSeq) {
      this.compileSeq = null; this.say(header.message, "bad"); return true;
    }
    if (header.request_type === "brdf_check" && header.seq === this.checkSeq) {
      this.checkSeq = null; this.say(header.message, "bad"); return true;
    }
    return false;
  }
  reset() {  // a new socket: the server has forgotten this page's BRDF
    const had = this.digest !== null;
    this.digest = null; this.compileSeq = null; this.checkSeq = null;
    if (had) this.compile();
  }
  active() { return this.visible && this.onBall && this.digest !== null; }
  // the demo's frame and plot requests, drawn with this BRDF (its digest, its parameters' values)
  decorate(msg) {
    if (!this.active()) return;
    msg.brdf = this.digest;
    Object.assign(msg.params, this.params);
  }

  // ---- the editor ----
  load() {
    this.loading ||= import(`${this.demo.deck.page.assetBase}vendor/codemirror/codemirror.js`)
      .then((cm) => this.mount(cm), (e) => this.say(`the editor did not load: ${e.message}`, "bad"));
  }
  mount(cm) {
    const run = () => { this.compile(); return true; };
    this.cm = cm;
    this.roCompartment = new cm.Compartment();
    this.view = new cm.EditorView({ doc: this.text(), parent: this.editor, extensions: [
      this.roCompartment.of(cm.EditorState.readOnly.of(!!this.readOnly)),
      cm.basicSetup, cm.cpp(), cm.indentUnit.of("    "), cm.oneDark, cm.lintGutter(),  // the .brdf files' four spaces
      cm.EditorView.lineWrapping,  // the starting code's comments, read whole in the pane's width
      // before basicSetup's own Mod-Enter (a blank line below)
      cm.Prec.highest(cm.keymap.of([{ key: "Mod-Enter", run }, { key: "Ctrl-Enter", run }])),
      cm.keymap.of([cm.indentWithTab]),
      // tabindex: the text is a tab stop already (contenteditable); said so, axe sees its scroller reached by the keyboard
      cm.EditorView.contentAttributes.of({ "aria-label": `${this.ex.title}: the BRDF's text`, "aria-describedby": this.help.id,
        tabindex: "0" }),
      cm.EditorView.updateListener.of((u) => { if (u.docChanged) this.count(); }),
    ] });
    this.mark(this.errors);
  }
  // the text: the editor's, or before it is mounted the one it will open on
  text() { return this.view ? this.view.state.doc.toString() : this.pendingText ?? this.ex.code; }
  setText(text) {
    if (this.view) this.view.dispatch({ changes: { from: 0, to: this.view.state.doc.length, insert: text } });
    else this.pendingText = text;
  }
  // read-only while the lecturer shows a hand-in (the editor's readOnly state; the flag for the tests)
  setReadOnly(ro) {
    this.readOnly = ro;
    this.editor.dataset.readonly = String(ro);
    if (this.view) this.view.dispatch({ effects: this.roCompartment.reconfigure(this.cm.EditorState.readOnly.of(ro)) });
  }
  count() {
    const n = new TextEncoder().encode(this.text()).length;
    this.bytes.textContent = `${n} / ${this.ex.max_bytes} bytes`;
    this.bytes.classList.toggle("over", n > this.ex.max_bytes);
  }
  // the compile's errors ({line, message}, lines 1-based) as the editor's diagnostics, each on its whole line
  mark(errors) {
    this.errors = errors;
    if (!this.view) return;
    const doc = this.view.state.doc;
    const diagnostics = errors.filter((e) => e.line >= 1 && e.line <= doc.lines).map((e) => {
      const line = doc.line(e.line);
      return { from: line.from, to: line.to, severity: "error", message: e.message };
    });
    this.view.dispatch(this.cm.setDiagnostics(this.view.state, diagnostics));
  }
  // select line n (1-based) of the editor and scroll it into view
  goto(n) {
    if (!this.view) return;
    const line = this.view.state.doc.line(Math.min(Math.max(n, 1), this.view.state.doc.lines));
    this.view.dispatch({ selection: { anchor: line.from, head: line.to }, scrollIntoView: true });
    this.view.focus();
  }
  restart() { this.setText(this.ex.code); this.mark([]); this.compile(); }
  say(text, kind = "") { this.status.className = `ex-status ${kind}`.trim(); this.status.replaceChildren(text); }

  // ---- the server ----
  compile() {
    const d = this.demo;
    if (this.shown && !this.shown.compile) return;  // a follower: the room's frames are drawn with it
    this.compileSeq = ++d.auxSeq;
    this.say("compiling\u2026");
    if (!d.transport.send({ type: "brdf", view: d.id, seq: this.compileSeq, source: this.text() })) {
      this.compileSeq = null; this.say("not connected", "bad");
    }
  }
  check() {
    const d = this.demo;
    if (this.digest === null) return;
    this.checkSeq = ++d.auxSeq;
    this.verdict.textContent = "checking\u2026";
    if (!d.transport.send({ type: "brdf_check", view: d.id, seq: this.checkSeq, brdf: this.digest })) this.checkSeq = null;
  }
  onReply(header, payload) {
    if (header.type === "brdf") return this.onCompiled(header);
    if (header.type === "brdf_check") return this.onChecked(header, payload);
  }
  onCompiled(r) {
    if (r.seq !== this.compileSeq) return;
    this.compileSeq = null;
    if (!r.ok) {
      this.digest = null; this.checkButton.disabled = true;
      this.showErrors(r.errors || []);
      this.demo.touch();
      return;
    }
    this.digest = r.digest; this.checkButton.disabled = false;
    this.mark([]);
    this.say(`compiled in ${Math.round(r.compile_ms)} ms` + (r.bound.length ? `; it reads the lecture's ${r.bound.join(", ")}` : ""), "good");
    this.buildSliders(r.params, r.defaults);
    this.demo.touch();
  }
  showErrors(errors) {
    this.mark(errors);
    this.status.className = "ex-status bad";
    this.status.replaceChildren(...errors.slice(0, 6).map((e) => h("div", { class: "ex-error" },
      // a button, not a link: reveal.js takes a click on any href="#..." in a slide for a slide's address
      e.line ? h("button", { class: "ex-line", onclick: () => this.goto(e.line), title: "select it in the editor" }, `line ${e.line}`)
        : "after the shader",
      `: ${e.message}`)));
  }
  buildSliders(decls, defaults) {
    const old = this.params;
    this.params = {};
    this.sliders.replaceChildren(...decls.map((p) => {
      const keep = p.name in old && JSON.stringify(typeof old[p.name]) === JSON.stringify(typeof defaults[p.name]);
      this.params[p.name] = keep ? old[p.name] : defaults[p.name];
      return this.control(p);
    }));
  }
  control(p) {
    const id = `${this.demo.id}-${p.name}`, v = this.params[p.name];
    const set = (value) => { this.params[p.name] = value; this.demo.touch(); if (this.onParams) this.onParams(this.params); };
    if (p.kind === "bool") {
      const box = h("input", { type: "checkbox", id, name: p.name });
      box.checked = !!v;
      box.addEventListener("change", () => set(box.checked));
      return h("div", { class: "control control-bool", title: p.help }, h("label", { for: id }, box, ` ${p.label}`));
    }
    const chans = p.kind === "color" ? [0, 1, 2] : [null];
    const out = h("output", { for: id }, p.kind === "color" ? v.map(fmt).join(", ") : fmt(v));
    const inputs = chans.map((i) => {
      const s = h("input", { type: "range", id: i === null ? id : `${id}-${i}`, min: p.min, max: p.max, step: p.step });
      s.value = String(i === null ? v : v[i]);
      s.addEventListener("input", () => {
        const value = i === null ? Number(s.value) : this.params[p.name].map((c, k) => (k === i ? Number(s.value) : c));
        out.textContent = Array.isArray(value) ? value.map(fmt).join(", ") : fmt(value);
        set(value);
      });
      return s;
    });
    return h("div", { class: `control control-${p.kind}`, title: p.help }, h("label", { for: inputs[0].id }, p.label), ...inputs, out);
  }
  async onChecked(header, payload) {
    if (header.seq !== this.checkSeq) return;
    this.checkSeq = null;
    const c = header.check;
    let at = 0;
    const bitmaps = await Promise.all(header.parts.map((n) => {
      const part = payload.subarray(at, at + n); at += n;
      return createImageBitmap(new Blob([part], { type: "image/jpeg" }));
    }));
    bitmaps.forEach((bmp, i) => {
      const cv = this.canvases[i];
      if (cv.width !== bmp.width) { cv.width = bmp.width; cv.height = bmp.height; }
      cv.getContext("2d").drawImage(bmp, 0, 0);
      bmp.close();
    });
    this.captions[0].textContent = `the lecture's ${c.term}`;
    this.captions[2].textContent = `|A \u2212 B| (0 to ${fmt(header.scale_max)} ${header.unit})`;
    this.result.hidden = false;
    this.verdict.className = `ex-verdict ${c.passed ? "pass" : "fail"}`;
    this.verdict.textContent = c.verdict;
    this.report.replaceChildren(...c.states.map((s, i) => {
      const a = s.at || {};
      const where = a.pixel ? ` at pixel ${a.pixel[0]},${a.pixel[1]} (\u03b8h ${a.theta_h_deg.toFixed(1)}\u00b0, n\u00b7l ${a.NoL.toFixed(2)}): lecture ${fmt(a.a)}, yours ${fmt(a.b)}` : "";
      const state = Object.entries(s.state).map(([k, v]) => `${k} ${Array.isArray(v) ? v.map(fmt).join(",") : fmt(v)}`).join(", ");
      return h("li", { class: s.passed ? "pass" : "fail" }, `${s.passed ? "\u2713" : "\u2717"} ${state}: largest error ${fmt(s.max_error)} (relative ${fmt(s.max_relative)})${where}; ${(100 * s.share_over_one_code).toFixed(1)}% of pixels over one 8-bit code${i === header.shown ? " \u2014 shown" : ""}`);
    }));
    const f = c.furnace;
    if (f && f.what === "d_norm") {
      this.report.append(h("li", {}, `furnace, ∫ D (n·h) dh (1 for a normalised D): ${f.roughness.map((r, i) =>
        `roughness ${fmt(r)}: lecture ${f.lecture[i].toFixed(4)}, yours ${f.yours[i].toFixed(4)}`).join("; ")}`));
    } else if (f) {
      this.report.append(h("li", {}, `furnace, E(v) with F = 1 at roughness ${fmt(f.roughness)}, θv ${f.theta_v_deg.map((t) => t.toFixed(0)).join(", ")}°: lecture ${f.lecture.map((x) => x.toFixed(3)).join(" ")}; yours ${f.yours.map((x) => x.toFixed(3)).join(" ")}`));
    }
    this.el.dataset.checked = String(c.passed);
  }
}

// ---- the classroom (modes/classroom.js) ----
Object.assign(ExercisePane.prototype, {
  enableHandin(handIn) { this.handIn = handIn; this.handinButton.hidden = !handIn; },
  handedIn(r) {  // the server's answer to a hand-in: its label, or why it was refused (with the line)
    if (r.type === "handin") this.say(`handed in as ${r.label}: the lecturer sees it and may show it to the room`, "good");
    else this.showErrors(r.errors || [{ line: null, message: r.message }]);
  },
  // entry: {n, label, source, params, compile} (compile: this page draws it with its own socket,
  // the presenter's), or null: the page's own text back
  showHandin(entry) {
    const was = this.shown || null;
    if ((was ? was.n : null) === (entry ? entry.n : null)) {  // the same one (or still none): its values only
      if (entry) this.shown = entry;
      return;
    }
    if (entry && !was) this.ownCode = this.text();
    this.shown = entry;
    this.setText(entry ? entry.source : this.ownCode ?? this.text());
    this.setReadOnly(!!entry);
    this.el.classList.toggle("ex-shown", !!entry);
    this.shownNote.hidden = !entry;
    this.shownNote.textContent = entry ? `Shown by the lecturer to the room: ${entry.label} (read-only while it is shown)` : "";
    for (const b of this.el.querySelectorAll(".ex-compile, .ex-restart, .ex-handin")) b.disabled = !!entry;
    this.sliders.hidden = !!entry && !entry.compile;
    this.count(); this.mark([]);
    this.digest = null; this.checkButton.disabled = true;
    if (entry) this.params = { ...this.params, ...entry.params };
    if (entry && !entry.compile) this.say(`the room's ball is drawn with ${entry.label}`, "good");
    if (entry && !this.visible) this.setVisible(true);
    else if (this.visible) this.compile();
    this.demo.touch();
  },
});

// the hook: a demo whose slide declares an exercise gets the "Your BRDF" toggle among its tools.
// Its BRDF is compiled by the server: a transport that cannot (the static copy's) has no exercise.
export function attach(demo) {
  if (demo.deck.receiver || !demo.decl.exercise || !demo.transport.ab) return null;
  const pane = demo.addPane(new ExercisePane(demo), "plots");
  (demo.section.querySelector(".side") || demo.host).append(pane.el);  // over the slide's text column
  demo.controls.tools.append(pane.toggle);
  return pane;
}
