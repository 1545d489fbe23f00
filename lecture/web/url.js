// url.js: owns the page's URL state: ?<demo>.<param>=value beside reveal.js's #/slide. Reads a
// demo's values from a link (only what its declaration allows; the rest is named, not used) and
// writes every demo's non-default values back (debounced: browsers throttle history updates).
export class UrlState {
  constructor() {
    this.params = new URLSearchParams(location.search);
    this.timer = null;
    this.receiver = /receiver/i.test(location.search);   // speaker-view previews: stills only
    this.initial = decodeURIComponent((location.hash.match(/^#\/([^/?#]+)/) || [])[1] || "");
  }
  bind(demos) { this.demos = demos; }
  unbind() { clearTimeout(this.timer); }

  // {params, errors}: the values the link sets for this demo, and what it ignored and why
  read(id, decl) {
    const params = {}, errors = [];
    const own = new Set(decl.params.map((p) => p.name).concat(["view", "log_scale"]));
    for (const [k, v] of this.params) {
      const [did, name] = k.split(".");
      if (did !== id || !own.has(name)) continue;
      const p = decl.params.find((q) => q.name === name);
      if (name === "view") { if (decl.views.includes(v)) params.view = v; continue; }
      if (name === "log_scale" && !p) { params.log_scale = v === "true"; continue; }
      // a value from a link is used only if the declaration allows it; otherwise the default
      // stays and the page says what was ignored (the server would refuse it anyway)
      const inRange = (x) => Number.isFinite(x) && x >= p.min && x <= p.max;
      let ok = true;
      if (p.kind === "float") { const x = Number(v); if (inRange(x)) params[name] = x; else ok = false; }
      else if (p.kind === "color") { const xs = v.split(",").map(Number); if (xs.length === 3 && xs.every(inRange)) params[name] = xs; else ok = false; }
      else if (p.kind === "bool") { if (v === "true" || v === "false") params[name] = v === "true"; else ok = false; }
      else if (p.options.includes(v)) params[name] = v;
      else ok = false;
      if (!ok) errors.push(`ignored ${k}=${v.slice(0, 24)} from the link: allowed ` +
        (p.kind === "float" || p.kind === "color" ? `${p.min} to ${p.max}` : p.kind === "bool" ? "true or false" : p.options.join(", ")));
    }
    return { params, errors };
  }
  // ?mode=present (study.js); null removes it
  setMode(mode) {
    const q = new URLSearchParams(location.search);
    if (mode) q.set("mode", mode); else q.delete("mode");
    const s = q.toString();
    history.replaceState(null, "", location.pathname + (s ? "?" + s : "") + location.hash);
  }
  flush() { clearTimeout(this.timer); this.write(); }
  schedule() { clearTimeout(this.timer); this.timer = setTimeout(() => this.write(), 250); }
  write() {
    const q = new URLSearchParams(location.search);
    for (const k of [...q.keys()]) if (this.demos.has(k.split(".")[0])) q.delete(k);
    for (const d of this.demos.values()) {
      for (const [name, value] of Object.entries(d.params)) {
        const key = `${d.id}.${name}`;
        if (JSON.stringify(value) === JSON.stringify(d.defaults[name])) q.delete(key);
        else q.set(key, Array.isArray(value) ? value.join(",") : String(value));
      }
    }
    const s = q.toString();
    history.replaceState(null, "", location.pathname + (s ? "?" + s : "") + location.hash);
  }
}
