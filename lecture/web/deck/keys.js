// deck/keys.js: owns who a key goes to. reveal.js's keys (arrows, space, F, S, O, B, W, ...) act
// on the deck only while no control has focus (the keyboardCondition handed to Reveal.initialize):
// a focused slider keeps its arrows and Page Up/Down, a button its space, a select its arrows, the
// render its probe cursor. Escape in a control hands focus back to the slide, and with it the keys
// to the deck (it does not reach reveal.js, whose Escape would open the overview). A control that
// the pointer focused (a click on a button, a slider let go) gives focus back once the pointer is
// done, so a mouse user's arrows move slides as they always did; focus the keyboard brought stays.
export const CONTROL = "input, select, textarea, button, summary, a[href], [contenteditable=true], [tabindex]:not([tabindex='-1'])";
// what a pointer leaves focus on and needs no more: not a select (its list is open) nor a text field
const POINTER_RELEASES = "button, summary, input[type=range], input[type=checkbox], input[type=radio], canvas[tabindex]";

export function controlFocused(doc = document) {
  const a = doc.activeElement;
  return !!(a && a !== doc.body && a.matches && a.matches(CONTROL));
}

// the deck's keys: reveal.js asks before it handles one
export const keyboardCondition = () => !controlFocused();

export class Keys {
  constructor(doc = document) { this.doc = doc; this.pointer = false; }
  bind() {
    const doc = this.doc;
    this.onPointerDown = () => { this.pointer = true; };
    this.onKeyDown = (e) => {
      this.pointer = false;
      if (e.key !== "Escape" || !controlFocused(doc)) return;
      const a = doc.activeElement;
      // a select with its list open closes it itself; a text field keeps Escape for its own use, and so
      // does the exercise's editor (CodeMirror: Escape then Tab leaves it, Escape closes its search panel)
      if (a.matches("textarea, [contenteditable=true]") || a.closest(".cm-editor")) return;
      e.stopPropagation();
      this.toSlide(a);
    };
    this.onPointerUp = () => {
      const a = doc.activeElement;
      if (this.pointer && a && a.matches && a.matches(POINTER_RELEASES)) setTimeout(() => { if (doc.activeElement === a) a.blur(); }, 0);
    };
    // a select changed with the pointer gives focus back too (with the keyboard it keeps it)
    this.onChange = (e) => { if (this.pointer && e.target.matches && e.target.matches("select")) e.target.blur(); };
    doc.addEventListener("pointerdown", this.onPointerDown, true);
    doc.addEventListener("pointerup", this.onPointerUp, true);
    doc.addEventListener("keydown", this.onKeyDown, true);
    doc.addEventListener("change", this.onChange, true);
  }
  unbind() {
    const doc = this.doc;
    doc.removeEventListener("pointerdown", this.onPointerDown, true);
    doc.removeEventListener("pointerup", this.onPointerUp, true);
    doc.removeEventListener("keydown", this.onKeyDown, true);
    doc.removeEventListener("change", this.onChange, true);
  }
  // focus on the slide that holds el (focusable by script only): Tab goes on from there
  toSlide(el) {
    const section = el.closest("section") || (window.Reveal && Reveal.isReady() ? Reveal.getCurrentSlide() : null);
    el.blur();
    if (!section) return;
    if (!section.hasAttribute("tabindex")) section.setAttribute("tabindex", "-1");
    section.focus({ preventScroll: true });
  }
}
