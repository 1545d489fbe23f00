// demo/panes.js: owns an extra image pane of a demo: a canvas fed by frames of its own slot, the demo's
// state with a declared change on top (the slide's side-by-side comparison is one; the convention
// lab's A/B and difference views are others). It follows every main frame request, lighter while
// a slider moves, and settles at full size once the slider rests.
//
// The seam: demo.addPane(pane, where) hosts one; a pane is any object with
//   el                    the element to place (where: "plots" beside the plots, "render" beside
//                         the main canvas)
//   slot                  the frame slot its replies carry (header.slot)
//   request(moving)       called after each main frame request
//   onFrame(header, payload), onError(header) -> true if the error was its own, reset() (reconnect)
//   visible (bool)        false: it is hidden and requests nothing
import { h } from "../lib/dom.js";
import { decodeJpeg, frameCanvas } from "./frames.js";

const DRAG_MS = 120;

export class FramePane {
  constructor(demo, { slot, set = {}, label = "", sizes = [192, 320], className = "" }) {
    this.demo = demo; this.slot = slot; this.set = set; this.sizes = sizes;
    this.canvas = h("canvas", { class: `frame ${className}`.trim(), width: 256, height: 256 });
    this.show = frameCanvas(this.canvas);
    this.el = h("figure", { class: `${className}-panel pane` }, this.canvas, h("figcaption", {}, label));
    this.inFlight = null; this.dirty = false; this.drawnSeq = -1; this.visible = true;
  }
  setVisible(v) { this.visible = !!v; this.el.hidden = !v; if (v) this.request(false); }
  params() { return { ...this.demo.requestParams(), ...this.set }; }
  request(moving) {
    if (!this.visible) return;
    if (this.inFlight !== null) { this.dirty = true; return; }
    const d = this.demo;
    // a draft at the demo's measured draft size, in proportion (demo/demo.js draftSize), at most its own
    const draft = Math.max(64, Math.min(this.sizes[0], Math.round(this.sizes[0] * d.draft.size / 320 / 64) * 64));
    const msg = { type: "frame", slot: this.slot, view: d.id, seq: ++d.auxSeq, size: moving ? draft : this.sizes[1],
      params: this.params() };
    if (moving) msg.draft = true;
    if (d.transport.send(msg)) { this.inFlight = msg.seq; this.dirty = false; this.moving = moving; }
  }
  async onFrame(header, payload) {
    const d = this.demo;
    if (header.seq === this.inFlight) this.inFlight = null;
    if (this.dirty) this.request(d.moving());
    else if (this.moving) setTimeout(() => { if (this.inFlight === null && !this.dirty) this.request(false); }, DRAG_MS + 10);
    const frame = await decodeJpeg(payload);
    if (header.seq <= this.drawnSeq) { frame.close(); return; }
    this.drawnSeq = header.seq;
    this.show(frame);
    this.canvas.dataset.painted = header.seq;
  }
  // its own: its slot and seq (the main frame's seq numbers are another count: they can be equal)
  onError(header) { if (header.slot === this.slot && header.seq === this.inFlight) { this.inFlight = null; return true; } return false; }
  reset() { this.inFlight = null; }
}
