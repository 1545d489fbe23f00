"""Accessibility, end to end: the server started as `make serve` (tests/harness.py), Debian's
chromium driven by Playwright. axe-core (pinned in package.json, injected from node_modules into
the page by the test only: the lecture page does not ship it) audits every slide at 1280x720 in
studying and presenting modes and with the A/B mode open; no violation of impact serious or
critical is allowed, and every moderate or minor one found is named in the README's
Accessibility section with the reason it is accepted. Screenshots go to build/e2e/."""
from __future__ import annotations

import re

import pytest
from harness import ROOT, browser, served, watch
from waiting import demo_at_rest

from lecture.deck.slides import load_deck

pytestmark = pytest.mark.e2e
ART = ROOT / "build" / "e2e"
AXE = ROOT / "node_modules" / "axe-core" / "axe.min.js"
DEMO = "ggx"
BLOCKING = ("serious", "critical")
AB_PAINTED = "id => { const p = document.querySelector(`#${id} .ab-panel`); return !p.hidden && !!p.dataset.painted; }"


@pytest.fixture(scope="module")
def server():
    ART.mkdir(parents=True, exist_ok=True)
    with served() as url:
        yield url


@pytest.fixture(scope="module")
def chromium():
    with browser() as b:
        yield b


def open_deck(chromium, url, viewport=(1280, 720), **context):
    page = chromium.new_page(viewport={"width": viewport[0], "height": viewport[1]}, **context)
    problems = watch(page)
    page.goto(url, wait_until="domcontentloaded", timeout=120000)
    page.wait_for_function("window.Reveal && Reveal.isReady()", timeout=60000)
    page.wait_for_function("window.__pbrTest.stats.mathDone === true", timeout=60000)
    return page, problems


def show(page, slide_id):
    """reveal.js shows the slide; a demo's resting frame is painted, its plots drawn."""
    page.evaluate("id => Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById(id))))", slide_id)
    page.wait_for_function("id => Reveal.getCurrentSlide().id === id", arg=slide_id, timeout=10000)
    # reveal.js's slide transition over (the slides' CSS transitions): mid-fade, text has less contrast
    page.wait_for_function("() => !document.getAnimations().some(a => a.playState === 'running' && a.effect &&"
                           " a.effect.target instanceof Element && a.effect.target.matches('.reveal .slides section'))",
                           timeout=10000)
    if page.evaluate("id => !!document.getElementById(id).dataset.demo", slide_id):
        demo_at_rest(page, slide_id, 90)
        page.wait_for_function("id => [...document.querySelectorAll(`#${id} canvas.plot`)].every(c => c.dataset.seq)",
                               arg=slide_id, timeout=60000)
    page.evaluate("document.fonts.ready")
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def axe(page) -> list[dict]:
    """axe-core's violations on the page as it is now: [{id, impact, help, nodes: [target ...]}]."""
    if not page.evaluate("!!window.axe"):
        page.add_script_tag(path=str(AXE))
    return page.evaluate("""async () => {
        const r = await axe.run(document, { resultTypes: ["violations"] });
        return r.violations.map((v) => ({ id: v.id, impact: v.impact, help: v.help,
          nodes: v.nodes.map((n) => n.target.join(" ")) })); }""")


def accepted_in_readme() -> set[str]:
    """The axe rule ids the README's Accessibility section accepts (each `rule-id` in its list)."""
    text = (ROOT / "README.md").read_text()
    m = re.search(r"^## Accessibility\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, "the README has no Accessibility section"
    return set(re.findall(r"^- `([a-z0-9-]+)`", m.group(1), re.M))


def audit(page, slides, where) -> tuple[list[str], dict[str, list[str]]]:
    """axe on each slide: the blocking violations, and the others by rule id."""
    blocking, others = [], {}
    for s in slides:
        show(page, s)
        for v in axe(page):
            line = f"{where} {s}: {v['id']} ({v['impact']}): {v['help']}: {', '.join(v['nodes'][:4])}"
            if v["impact"] in BLOCKING:
                blocking.append(line)
            else:
                others.setdefault(v["id"], []).append(line)
    return blocking, others


@pytest.mark.parametrize("mode", ["study", "present", "ab"])
def test_axe_finds_no_serious_violation(server, chromium, mode):
    """Every slide in studying and presenting modes, and the GGX slide with its A/B mode open."""
    ids = [s.id for s in load_deck()]
    query = {"study": "", "present": "?mode=present", "ab": f"?{DEMO}.ab=on"}[mode]
    first = DEMO if mode == "ab" else ids[0]
    page, problems = open_deck(chromium, f"{server}/{query}#/{first}")
    if mode == "present":
        assert page.evaluate("document.documentElement.classList.contains('present-mode')")
    if mode == "ab":
        page.wait_for_function(AB_PAINTED, arg=DEMO, timeout=60000)
    blocking, others = audit(page, [DEMO] if mode == "ab" else ids, mode)
    assert not blocking, "\n".join(blocking)
    unlisted = sorted(set(others) - accepted_in_readme())
    assert not unlisted, "moderate or minor violations the README does not list: " + "\n".join(
        line for rule in unlisted for line in others[rule][:3])
    assert problems == [], problems
    page.close()


# -- keyboard ------------------------------------------------------------------------------------
# what has focus, as the tests name it
FOCUSED = """() => { const a = document.activeElement; if (!a || a === document.body) return null;
  const cs = getComputedStyle(a);
  return { tag: a.tagName.toLowerCase(),
    name: a.name || a.getAttribute("aria-label") || a.textContent.trim().slice(0, 30),
    cls: typeof a.className === "string" ? a.className : "", view: a.dataset.view || null,
    slide: a.closest("section") ? a.closest("section").id : null,
    ring: cs.outlineStyle !== "none" && parseFloat(cs.outlineWidth) >= 2, visible: a.matches(":focus-visible") }; }"""
CONTROLS = """id => [...document.getElementById(id).querySelectorAll(
  "button, input, select, summary, canvas[tabindex], a[href]")]
  .filter((e) => e.checkVisibility({ checkVisibilityCSS: true }) && e.getClientRects().length)
  .map((e) => e.name || e.getAttribute("aria-label") || e.textContent.trim().slice(0, 30))"""


def slide_id(page):
    return page.evaluate("Reveal.getCurrentSlide().id")


def focus_slide(page, slide):
    """Focus on the slide itself, as Escape in a control leaves it: Tab goes on from there."""
    page.evaluate("id => { const s = document.getElementById(id); s.setAttribute('tabindex', '-1'); s.focus(); }",
                  slide)


def tab_walk(page, slide, limit=80):
    """Tab from the slide until focus leaves it: what had focus, in order."""
    out = []
    for _ in range(limit):
        page.keyboard.press("Tab")
        f = page.evaluate(FOCUSED)
        if not f or f["slide"] != slide:
            break
        out.append(f)
    return out


def test_every_control_is_reached_by_tab_in_order_with_a_ring(server, chromium):
    """Tab from the GGX slide reaches every control it shows, each with its focus ring, in reading
    order: the render, the term buttons, the sliders, the presets and tools, then the plots'."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}")
    show(page, DEMO)
    focus_slide(page, DEMO)
    walk = tab_walk(page, DEMO)
    names = [f["name"] for f in walk]
    missing = [c for c in page.evaluate(CONTROLS, DEMO) if c not in names]
    assert not missing, f"not reached by Tab: {missing} (reached: {names})"
    assert all(f["ring"] and f["visible"] for f in walk), [f for f in walk if not (f["ring"] and f["visible"])]
    where = {k: next(i for i, f in enumerate(walk) if pred(f)) for k, pred in {
        "render": lambda f: f["tag"] == "canvas", "terms": lambda f: f["tag"] == "button" and f["view"] is not None,
        "slider": lambda f: f["name"] == "roughness", "tools": lambda f: "reset" in f["cls"],
        "plots": lambda f: "pin" in f["cls"]}.items()}
    assert where["render"] < where["terms"] < where["slider"] < where["tools"] < where["plots"], where
    page.screenshot(path=str(ART / "a11y-focus-1280x720.png"))
    assert problems == [], problems
    page.close()


def test_sliders_keep_their_keys_and_the_deck_gets_them_back(server, chromium):
    """A focused slider takes the arrows (one step) and Page Up/Down (a tenth of its range) and says
    its value with its name; reveal.js's keys do nothing meanwhile; Escape gives them back."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}")
    show(page, DEMO)
    decl = page.evaluate("id => JSON.parse(document.getElementById(id).dataset.demo)"
                         ".params.find(p => p.name === 'roughness')", DEMO)
    slider = page.locator(f"#{DEMO} input[name=roughness]")
    slider.focus()
    v0 = float(slider.input_value())
    page.keyboard.press("ArrowRight")
    assert float(slider.input_value()) == pytest.approx(min(decl["max"], v0 + decl["step"]))
    assert slide_id(page) == DEMO, "an arrow on a slider moved the deck"
    page.keyboard.press("PageDown")
    v1 = float(slider.input_value())
    assert v1 == pytest.approx(max(decl["min"], v0 + decl["step"] - (decl["max"] - decl["min"]) / 10))
    for key in ("Space", "ArrowDown", "n", "o"):
        page.keyboard.press(key)
        assert slide_id(page) == DEMO and not page.evaluate("Reveal.isOverview()"), key
    demo_at_rest(page, DEMO)
    assert slider.get_attribute("aria-valuetext") == f"roughness {float(slider.input_value()):.2f}"
    page.keyboard.press("Escape")
    assert page.evaluate(FOCUSED)["tag"] == "section" and not page.evaluate("Reveal.isOverview()")
    page.keyboard.press("ArrowRight")
    page.wait_for_function("id => Reveal.getCurrentSlide().id !== id", arg=DEMO, timeout=10000)
    assert problems == [], problems
    page.close()


# the readout shows pixel px of the frame
PROBED = """([id, px]) => { const p = window.__pbrTest.demos.get(id).probe;
  return !!p.el.querySelector('table') && !!p.lastPixel && p.lastPixel.join() === px.join(); }"""


# whole CSS px [x, y] where the mouse reads frame pixel px (demo/probe.js pixelAt), or null
MOUSE_AT = """([id, px]) => { const d = window.__pbrTest.demos.get(id), r = d.canvas.getBoundingClientRect();
  const size = d.frameHeader.size, find = (p, lo, w) => {
    for (let X = Math.floor(lo + p * w / size) - 2; X < lo + (p + 2) * w / size; X++) {
      if (Math.floor(((X - lo) / w) * size) === p) return X;
    }
    return null; };
  const x = find(px[0], r.left, r.width), y = find(px[1], r.top, r.height);
  return x === null || y === null ? null : [x, y]; }"""


def probe_table(page):
    return page.inner_text(f"#{DEMO} .probe table")


def test_the_probe_cursor_reads_what_the_mouse_reads(server, chromium):
    """The render takes focus, its cursor starts on the light's highlight (n.h = 1 there: D's peak),
    the arrows move it, and the readout at the cursor's pixel is the mouse's at that pixel."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}")
    show(page, DEMO)
    canvas = page.locator(f"#{DEMO} canvas.frame")
    canvas.focus()
    page.wait_for_function(f"document.querySelector('#{DEMO} .probe table') !== null", timeout=20000)
    assert page.locator(f"#{DEMO} .probe-cursor").is_visible()
    nh = page.inner_text(f"#{DEMO} .probe table")
    assert "n\u00b7h\t1" in nh or "n\u00b7h\t0.99" in nh, nh
    for key in ("ArrowLeft", "ArrowLeft", "ArrowDown", "Shift+ArrowRight"):
        page.keyboard.press(key)
    # a frame pixel is smaller than a CSS px here (512 px in about 420): the cursor goes on by single
    # pixels until the mouse, whose events land on whole CSS px, can point at the same one
    for _ in range(4):
        px = page.evaluate("id => window.__pbrTest.demos.get(id).probe.cursorPixel()", DEMO)
        at = page.evaluate(MOUSE_AT, [DEMO, px])
        if at:
            break
        page.keyboard.press("Shift+ArrowRight")
        page.keyboard.press("Shift+ArrowDown")
    assert at, "no whole CSS px lands on the cursor's pixel"
    page.wait_for_function(PROBED, arg=[DEMO, px], timeout=20000)
    by_keys = probe_table(page)
    page.screenshot(path=str(ART / "a11y-probe-cursor-1280x720.png"))
    canvas.blur()
    page.mouse.move(*at)
    page.wait_for_function(PROBED, arg=[DEMO, px], timeout=20000)
    assert probe_table(page) == by_keys
    assert problems == [], problems
    page.close()


# a plot's summary and table are those of the data it shows now
WORDS_WRITTEN = """([id, k]) => { const c = document.querySelector(`#${id} canvas.plot-${k}`);
  return !!c.dataset.words && c.dataset.words === c.dataset.seq; }"""


# -- screen readers ------------------------------------------------------------------------------
def live_text(page, demo=DEMO):
    return page.inner_text(f"#{demo}-description") if page.locator(f"#{demo}-description").count() else ""


def test_the_accessibility_tree_names_the_demo_its_plots_and_formulas(server, chromium):
    """In chromium's accessibility tree (Playwright's ARIA snapshot): the term buttons are a labelled
    group of toggle buttons, the sliders say their value with its name, the render is named and
    described by its live region, which names the term, the parameters and the probe at the
    highlight (n.h = 1 there); each plot is an image whose summary gives its peak and its value at
    the current angle, with its data table behind "Data"; the formulas are MathML."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}")
    show(page, DEMO)
    page.wait_for_function("id => /At the highlight/.test(document.getElementById(id + '-description').textContent)",
                           arg=DEMO, timeout=30000)
    text = live_text(page)
    assert page.get_attribute(f"#{DEMO}-description", "aria-live") == "polite"
    assert "showing D, in false colour (viridis) from 0 to" in text and "roughness 0.30" in text, text
    nh = float(text.split("n\u00b7h ")[1].split(",")[0])
    assert nh > 0.99, text  # the highlight is where n = h
    snap = page.locator(f"#{DEMO}").aria_snapshot()
    (ART / "a11y-ggx-snapshot.yaml").write_text(snap)
    assert 'group "Show"' in snap, snap
    assert 'button "D" [pressed]' in snap and 'button "G"' in snap, snap
    assert 'slider "Roughness"' in snap and "math" in snap, snap
    assert 'application "' in snap, snap
    # the plot's summary: its peak and its value at the current angle, from the data it drew
    page.wait_for_function(WORDS_WRITTEN, arg=[DEMO, "curve_D"], timeout=30000)
    data = page.evaluate("id => window.__pbrTest.demos.get(id).plotState.curve_D.data", DEMO)
    summary = page.evaluate("id => document.getElementById(id + '-curve_D-summary').textContent", DEMO)
    ys = data["series"][0]["y"]
    peak = max(v for v in ys if v is not None)
    assert f"peak {page.evaluate('v => window.__pbrTest.plot.fmt(v)', peak)}" in summary, summary
    cur = data["marks"]["current"]
    i = min(range(len(data["x"])), key=lambda j: abs(data["x"][j] - cur))
    at_current = summary.split("At the current value")[1]
    assert page.evaluate("v => window.__pbrTest.plot.fmt(v)", ys[i]) in at_current, summary
    page.click(f"#{DEMO} .plot-panel-curve_D .plot-data > summary")
    rows = page.locator(f"#{DEMO} .plot-panel-curve_D table.plot-table tbody tr")
    assert 5 < rows.count() <= 25
    assert page.locator(f"#{DEMO} .plot-panel-curve_D table.plot-table tr.current").count() == 1
    page.screenshot(path=str(ART / "a11y-plot-data-1280x720.png"))
    assert problems == [], problems
    page.close()


# -- colour --------------------------------------------------------------------------------------
# every visible text of the current slide whose contrast with what lies behind it is below WCAG's
# AA (4.5:1; 3:1 for large text: 24 px on screen, or 18.67 px bold); the background is the first
# opaque one up the tree, blended with the translucent ones on the way
LOW_CONTRAST = """() => {
  const lin = (c) => { c /= 255; return c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4; };
  const rgba = (s) => { const m = s.match(/[\\d.]+/g) || [0, 0, 0, 0]; return m.map(Number).concat([1]).slice(0, 4); };
  const lum = ([r, g, b]) => 0.2126 * lin(r) + 0.7152 * lin(g) + 0.0722 * lin(b);
  const over = (top, under) => [0, 1, 2].map((i) => top[i] * top[3] + under[i] * (1 - top[3])).concat([1]);
  const page = rgba(getComputedStyle(document.querySelector(".reveal-viewport") || document.body).backgroundColor);
  const background = (el) => {
    const layers = [];
    for (let a = el; a; a = a.parentElement) {
      const c = rgba(getComputedStyle(a).backgroundColor);
      if (c[3] > 0) layers.push(c);
      if (c[3] >= 1) break;
    }
    let bg = layers.length && layers[layers.length - 1][3] >= 1 ? layers.pop() : page;
    while (layers.length) bg = over(layers.pop(), bg);
    return bg;
  };
  const slide = Reveal.getCurrentSlide(), scale = slide.getBoundingClientRect().width / slide.offsetWidth, out = [];
  const walker = document.createTreeWalker(slide, NodeFilter.SHOW_TEXT);
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const el = n.parentElement;
    if (!n.nodeValue.trim() || el.closest("aside.notes, .katex-mathml, .sr-only, script, style")) continue;
    if (!el.checkVisibility({ checkVisibilityCSS: true, opacityProperty: true })) continue;
    if (!el.getClientRects().length) continue;
    const cs = getComputedStyle(el), fg = rgba(cs.color), bg = background(el);
    const l1 = lum(over(fg, bg)), l2 = lum(bg), ratio = (Math.max(l1, l2) + 0.05) / (Math.min(l1, l2) + 0.05);
    const px = parseFloat(cs.fontSize) * scale, large = px >= 24 || (px >= 18.67 && Number(cs.fontWeight) >= 700);
    const text = n.nodeValue.trim().slice(0, 30);
    if (ratio < (large ? 3 : 4.5))
      out.push(`${slide.id}: "${text}" ${ratio.toFixed(2)}:1 (${cs.color} on ${bg})`);
  }
  return out; }"""


def test_text_contrast_on_every_slide(server, chromium):
    """Every text of every slide, the formulas' typeset glyphs included, at least 4.5:1 (3:1 large)."""
    page, problems = open_deck(chromium, f"{server}/#/{load_deck()[0].id}")
    low = []
    for s in load_deck():
        show(page, s.id)
        low += page.evaluate(LOW_CONTRAST)
    assert not low, "\n".join(low[:30])
    assert problems == [], problems
    page.close()


# a line plot's legend rows (no pins, no marks): [label, its sample's line pattern, its size, its marker],
# the colours left out
LEGEND_SAMPLES = """([id, k]) => [...document.querySelectorAll(`#${id} .plot-panel-${k} .u-legend .u-series`)]
  .filter((r) => !/^pin /.test(r.dataset.label || "") && !r.dataset.mark)
  .map((r) => { const m = r.querySelector(".u-marker"), cs = getComputedStyle(m);
    const pattern = cs.backgroundImage.replace(/rgba?\\([^)]*\\)/g, "c").replace(/#[0-9a-f]{3,8}/gi, "c");
    return [r.dataset.label, pattern, cs.backgroundSize, m.dataset.glyph || ""]; })"""


def test_every_curve_is_told_apart_without_its_colour(server, chromium):
    """On every slide with line plots, no two curves of a plot share their legend sample's line style
    and marker (the colour left aside), and the polar plot's channels are drawn in three styles."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}")
    seen = 0
    for s in load_deck():
        kinds = [k for k in (s.demo.plots if s.demo else []) if k != "lobe"]
        if not kinds:
            continue
        show(page, s.id)
        for kind in kinds:
            rows = page.evaluate(LEGEND_SAMPLES, [s.id, kind])
            styles = [tuple(r[1:]) for r in rows]
            assert len(set(styles)) == len(styles), (s.id, kind, rows)
            seen += len(rows) > 1
            data = page.evaluate("([id, k]) => window.__pbrTest.demos.get(id).plotState[k].data", [s.id, kind])
            pairs = [(tuple(x.get("dash") or ()), x.get("marker")) for x in data["series"]]
            assert len(data["series"]) < 2 or len(set(pairs)) == len(pairs), (s.id, kind, pairs)
    assert seen >= 3, "no multi-series line plot was checked"
    assert problems == [], problems
    page.close()


# -- zoom and motion -----------------------------------------------------------------------------
def test_at_200_percent_zoom_nothing_is_cut_or_overlapping(server, chromium):
    """A 1280x720 window at 200% zoom: a 640x360 CSS viewport at device scale factor 2. On every slide
    the page's own layout report finds no text outside the slide, clipped or overlapping, and its
    smallest text is at least 14 device pixels."""
    page, problems = open_deck(chromium, f"{server}/#/{load_deck()[0].id}", viewport=(640, 360), device_scale_factor=2)
    failures = []
    for s in load_deck():
        show(page, s.id)
        for kind, items in page.evaluate("window.__pbrTest.layoutReport()").items():
            failures += [f"{s.id}: {kind}: {x}" for x in items]
        text = page.evaluate("window.__pbrTest.textReport()")
        if text["min_px"] * 2 < 14:
            failures.append(f"{s.id}: text {text['min_px'] * 2:.1f} device px: {text['text']!r} ({text['where']})")
        if s.id in (DEMO, "fresnel", "your-shader"):
            page.screenshot(path=str(ART / f"a11y-zoom200-{s.id}.png"))
    assert not failures, "\n".join(failures[:30])
    assert problems == [], problems
    page.close()


def test_reduced_motion_turns_the_transitions_off(server, chromium):
    """prefers-reduced-motion: reveal.js's slide and background transitions are 'none', the page's
    own CSS transitions take no time; without it the deck fades."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}", reduced_motion="reduce")
    assert page.evaluate("[Reveal.getConfig().transition, Reveal.getConfig().backgroundTransition]") == ["none", "none"]
    assert page.evaluate("getComputedStyle(Reveal.getCurrentSlide()).transitionDuration") in ("0s", "0s, 0s")
    page.emulate_media(reduced_motion="no-preference")
    page.wait_for_function("Reveal.getConfig().transition === 'fade'", timeout=5000)
    assert problems == [], problems
    page.close()
    page, _ = open_deck(chromium, f"{server}/#/{DEMO}")
    assert page.evaluate("Reveal.getConfig().transition") == "fade"
    page.close()


def test_the_exercise_editor_keeps_its_keys_and_lets_focus_go(server, chromium):
    """The closing slide's editor (CodeMirror) open: axe finds no serious violation; reached by Tab,
    it keeps reveal.js's keys (arrows, space, F type or move in the text, the slide stays) and Tab
    (it indents the line by four spaces); Escape then Tab moves focus on to the Compile button, with
    its ring, and Shift+Tab comes back into the editor."""
    slide, editor = "your-shader", "window.__pbrTest.demos.get('your-shader').exercise.view"
    page, problems = open_deck(chromium, f"{server}/#/{slide}")
    show(page, slide)
    page.click(f"#{slide} button.ex-toggle")
    page.wait_for_function(f"() => !!{editor}", timeout=60000)
    page.wait_for_function("() => /compiled in/.test(document.querySelector('#your-shader .ex-status').innerText)",
                           timeout=60000)
    blocking = [v for v in axe(page) if v["impact"] in BLOCKING]
    assert not blocking, blocking
    page.screenshot(path=str(ART / "a11y-exercise-1280x720.png"))
    focus_slide(page, slide)
    f = press_until(page, "Tab", lambda f: "cm-content" in f["cls"])
    assert f["name"] == "Implement GGX D: the BRDF's text", f
    doc = page.evaluate(f"{editor}.state.doc.toString()")
    for key in ("ArrowRight", "ArrowDown", "Space", "f", "s"):
        page.keyboard.press(key)
        assert slide_id(page) == slide and not page.evaluate("Reveal.isOverview()"), key
    assert page.evaluate("!document.fullscreenElement && !document.querySelector('.speaker-notes-window')")
    changed = page.evaluate(f"{editor}.state.doc.toString()")
    assert len(changed) == len(doc) + 3 and "fs" in changed, "space, F and S were not typed into the editor"
    line = f"(() => {{ const s = {editor}.state; return s.doc.lineAt(s.selection.main.head).text; }})()"
    before = page.evaluate(line)
    page.keyboard.press("Tab")
    assert page.evaluate(line) == "    " + before and "cm-content" in page.evaluate(FOCUSED)["cls"]
    page.keyboard.press("Escape")
    page.keyboard.press("Tab")
    f = page.evaluate(FOCUSED)
    assert f["tag"] == "button" and f["name"] == "Compile" and f["ring"] and f["visible"], f
    page.keyboard.press("Shift+Tab")
    assert "cm-content" in page.evaluate(FOCUSED)["cls"]
    page.screenshot(path=str(ART / "a11y-exercise-focus-1280x720.png"))
    assert problems == [], problems
    page.close()


# -- a keyboard-only walk ------------------------------------------------------------------------
def press_until(page, key, pred, limit=60):
    """Press key until what has focus satisfies pred (a function of FOCUSED's dict)."""
    for _ in range(limit):
        page.keyboard.press(key)
        f = page.evaluate(FOCUSED)
        if f and pred(f):
            return f
    raise AssertionError(f"{key} x {limit} never reached the control")


def test_a_keyboard_only_walk_through_the_ggx_slide(server, chromium):
    """With the keyboard only, from the title slide: the arrows to the GGX slide, Tab to roughness,
    Page Up and an arrow, back to the term buttons and G, back to the render, the cursor moved onto
    the ball; the live region then says G is shown at the new roughness and reads the probe's G at
    the cursor, the same number as the readout beside it."""
    page, problems = open_deck(chromium, f"{server}/#/{load_deck()[0].id}")
    for _ in range(len(load_deck())):
        if slide_id(page) == DEMO:
            break
        page.keyboard.press("ArrowRight")
        page.wait_for_timeout(50)
    assert slide_id(page) == DEMO
    demo_at_rest(page, DEMO, 90)
    press_until(page, "Tab", lambda f: f["name"] == "roughness")
    page.keyboard.press("PageUp")
    page.keyboard.press("ArrowRight")
    rough = float(page.locator(f"#{DEMO} input[name=roughness]").input_value())
    assert rough == pytest.approx(0.41)  # 0.3, a tenth of the range up, a step up
    press_until(page, "Shift+Tab", lambda f: f["view"] == "G")
    page.keyboard.press("Enter")
    assert page.get_attribute(f"#{DEMO} button[data-view=G]", "aria-pressed") == "true"
    press_until(page, "Shift+Tab", lambda f: f["tag"] == "canvas")
    for key in ("ArrowLeft", "ArrowLeft", "ArrowDown", "ArrowDown"):
        page.keyboard.press(key)
    assert slide_id(page) == DEMO
    demo_at_rest(page, DEMO)
    page.wait_for_function("id => /showing G\\b.*At the cursor/.test(document.getElementById(`${id}-description`)"
                           ".textContent)", arg=DEMO, timeout=30000)
    text = live_text(page)
    assert f"roughness {rough:.2f}" in text, text
    g_live = text.split("At the cursor")[1].split(" G ")[1].split(",")[0]
    page.wait_for_function(f"document.querySelector('#{DEMO} .probe table') !== null", timeout=20000)
    cells = page.locator(f"#{DEMO} .probe table th, #{DEMO} .probe table td").all_inner_texts()
    assert cells[cells.index("G") + 1] == g_live, (cells, text)
    page.screenshot(path=str(ART / "a11y-walk-ggx-1280x720.png"))
    assert problems == [], problems
    page.close()


def test_the_3d_lobe_turns_with_the_arrow_keys(server, chromium):
    """The 3D lobe, reached by Tab, turns with the arrows (5 degrees, 15 with Shift) as a drag
    turns it: a new lobe comes from the server at the new azimuth and elevation, and the deck keeps
    its slide (reveal.js does not get the arrows while the lobe has focus)."""
    page, problems = open_deck(chromium, f"{server}/#/{DEMO}")
    show(page, DEMO)
    lobe = f"window.__pbrTest.demos.get('{DEMO}').plotState.lobe"
    page.wait_for_function(f"{lobe}.pick && {lobe}.pick.length", timeout=30000)
    before = page.evaluate(f"JSON.stringify({lobe}.pick)")
    assert page.evaluate(f"[{lobe}.az, {lobe}.el]") == [30, 25]
    focus_slide(page, DEMO)
    press_until(page, "Tab", lambda f: "plot-lobe" in f["cls"])
    for key in ("ArrowLeft", "ArrowLeft", "Shift+ArrowUp"):
        page.keyboard.press(key)
    assert page.evaluate(f"[{lobe}.az, {lobe}.el]") == [40, 10]
    assert slide_id(page) == DEMO
    page.wait_for_function(f"before => {lobe}.inFlight === null && !{lobe}.dirty"
                           f" && JSON.stringify({lobe}.pick) !== before", arg=before, timeout=30000)
    assert problems == [], problems
    page.close()


def test_the_ab_images_are_probed_from_the_keyboard_as_by_the_mouse(server, chromium):
    """With the A/B mode open, Tab reaches the A image; the arrows move a cursor over it and the
    readout gives A, B and |A - B| at that pixel: the same table as the mouse over that pixel."""
    page, problems = open_deck(chromium, f"{server}/?{DEMO}.ab=on#/{DEMO}")
    show(page, DEMO)
    page.wait_for_function(AB_PAINTED, arg=DEMO, timeout=60000)
    ab = f"window.__pbrTest.demos.get('{DEMO}').ab"
    focus_slide(page, DEMO)
    press_until(page, "Tab", lambda f: "ab-a" in f["cls"])
    for key in ("ArrowRight", "ArrowRight", "ArrowUp"):
        page.keyboard.press(key)
    table = f"#{DEMO} .ab-probe table"
    page.wait_for_function(f"document.querySelector('{table}') !== null", timeout=15000)
    assert page.is_visible(f"#{DEMO} .ab-panel .probe-cursor")
    x, y = page.evaluate(f"{ab}.cursorPixel()")
    size = page.evaluate(f"{ab}.header.size")
    assert (x, y) == (int((0.5 + 2 / 32) * size), int((0.5 - 1 / 32) * size))
    page.wait_for_function(f"{ab}.probePixel[0] === {x} && {ab}.probePixel[1] === {y}"
                           f" && {ab}.shownSeq === {ab}.probeSeq", timeout=15000)
    keyboard = page.locator(f"{table} td").all_inner_texts()
    assert slide_id(page) == DEMO
    # the mouse over the same pixel's centre reads the same numbers
    page.evaluate("document.activeElement.blur()")
    page.wait_for_function(f"document.querySelector('{table}') === null", timeout=5000)
    box = page.locator(f"#{DEMO} canvas.ab-a").bounding_box()
    page.mouse.move(box["x"] + (x + 0.5) / size * box["width"], box["y"] + (y + 0.5) / size * box["height"])
    page.wait_for_function(f"document.querySelector('{table}') !== null", timeout=15000)
    page.wait_for_function(f"{ab}.shownSeq === {ab}.probeSeq", timeout=15000)
    assert page.evaluate(f"{ab}.probePixel") == [x, y]
    assert page.locator(f"{table} td").all_inner_texts() == keyboard
    assert problems == [], problems
    page.close()
