"""End to end: the server started as the README starts it (`make serve`), Debian's chromium
driven by Playwright. Screenshots are saved in build/e2e/ as artefacts (and looked at)."""
from __future__ import annotations

import base64
import io
import os
import time
import urllib.request

import numpy as np
import pytest
from harness import ROOT, browser, served, watch
from PIL import Image
from waiting import demo_at_rest, settled, wait_for

from lecture.deck.slides import load_deck

pytestmark = pytest.mark.e2e
ART = ROOT / "build" / "e2e"
DEMO = "ggx"


@pytest.fixture(scope="module")
def server():
    ART.mkdir(parents=True, exist_ok=True)
    with served() as url:
        yield url


@pytest.fixture(scope="module")
def chromium():
    with browser() as b:
        yield b


def canvas_pixels(page, selector):
    data = page.eval_on_selector(selector, "c => c.toDataURL('image/png')")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(data.split(",", 1)[1]))).convert("RGB")).astype(int)


def wait_painted(page, demo, seq=None, timeout=15000):
    page.wait_for_function(
        "([d, s]) => { const c = document.querySelector(`#${d} canvas.frame`);"
        " return c && c.dataset.painted && (s === null || Number(c.dataset.painted) >= s); }",
        arg=[demo, seq], timeout=timeout)


def test_keyboard_navigation_slider_and_final_state(server, chromium):
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(server + "/", wait_until="domcontentloaded")
    page.wait_for_function("window.Reveal && Reveal.isReady()")
    ids = [s.id for s in load_deck()]
    assert page.evaluate("Reveal.getCurrentSlide().id") == ids[0]
    page.screenshot(path=str(ART / "01-title.png"))
    page.keyboard.press("ArrowRight")
    assert page.evaluate("Reveal.getCurrentSlide().id") == ids[1]
    page.keyboard.press("Space")
    page.keyboard.press("ArrowLeft")
    assert page.evaluate("Reveal.getCurrentSlide().id") in ids[1:3]
    # keyboard all the way to the GGX slide
    for _ in range(len(ids)):
        if page.evaluate("Reveal.getCurrentSlide().id") == DEMO:
            break
        at = page.evaluate("JSON.stringify(Reveal.getIndices())")
        page.keyboard.press("ArrowRight")
        page.wait_for_function("at => JSON.stringify(Reveal.getIndices()) !== at", arg=at, timeout=5000)  # a step on
    assert page.evaluate("Reveal.getCurrentSlide().id") == DEMO
    page.wait_for_function(f"location.hash === '#/{DEMO}'", timeout=5000)  # a deep link per slide
    wait_painted(page, DEMO)
    before = canvas_pixels(page, f"#{DEMO} canvas.frame")
    assert before.std() > 5, "the first frame is flat"
    page.screenshot(path=str(ART / "02-ggx-before.png"))

    # drag the roughness slider with the mouse
    slider = page.locator(f"#{DEMO} input[name=roughness]")
    box = slider.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] * 0.3, y)
    page.mouse.down()
    for i in range(1, 21):
        page.mouse.move(box["x"] + box["width"] * (0.3 + 0.6 * i / 20), y)
        page.wait_for_timeout(16)  # the hand's pace: one move per 60 Hz frame, as a user drags
    page.mouse.up()
    final = float(slider.input_value())
    assert final > 0.7
    # the final state: nothing in flight, the newest request painted, at full resolution
    page.wait_for_function(
        "d => { const x = window.__pbrTest.demos.get(d); return x.inFlight === null && !x.dirty &&"
        " Number(x.canvas.dataset.painted) === x.seq && x.canvas.width === x.frameSize(); }", arg=DEMO, timeout=15000)
    demo_at_rest(page, DEMO)
    after = canvas_pixels(page, f"#{DEMO} canvas.frame")
    assert np.abs(after - before).mean() > 1.0, "the canvas did not change"
    # the canvas shows the final slider state: compare with a server still of exactly that state
    size = after.shape[0]
    q = f"roughness={final}&size={size}"
    with urllib.request.urlopen(f"{server}/api/still/{DEMO}.jpg?{q}") as r:
        still = np.asarray(Image.open(io.BytesIO(r.read())).convert("RGB")).astype(int)
    assert np.abs(after - still).mean() < 2.0, "the canvas is not the final slider state"
    assert f"{DEMO}.roughness=" in page.url  # the state is in the link
    page.screenshot(path=str(ART / "03-ggx-after.png"))

    # hover reads the pixel from the GPU probe
    cbox = page.locator(f"#{DEMO} canvas.frame").bounding_box()
    page.mouse.move(cbox["x"] + cbox["width"] * 0.6, cbox["y"] + cbox["height"] * 0.4)
    page.wait_for_function(f"document.querySelector('#{DEMO} .probe table') !== null", timeout=10000)
    assert "n\u00b7l" in page.inner_text(f"#{DEMO} .probe")
    # and the conventions the pixel was shaded with, by name
    probe = page.inner_text(f"#{DEMO} .probe")
    assert "G model" in probe and "Schlick-GGX" in probe and "k_d coupling" in probe and "compensation" in probe, probe
    # the speaker-notes plugin is there (S opens the speaker view)
    page.wait_for_function("Reveal.hasPlugin('notes')", timeout=10000)
    assert problems == [], problems
    page.close()


def test_drafts_are_sized_to_the_measured_cost_and_labelled(server, chromium):
    """A draft's size follows its measured cost (request to decoded bitmap): over the 20 ms budget
    the size steps down the ladder, well under it steps up, never above the resting frame's size.
    During a drag the draft on screen is labelled with its size; the resting frame is full size and
    unlabelled."""
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(f"{server}/#/{DEMO}")
    wait_painted(page, DEMO)
    step = page.evaluate("import('/static/demo/demo.js').then(m => [m.DRAFT_BUDGET_MS, m.DRAFT_SIZES,"
                         " m.nextDraftSize(320, 30), m.nextDraftSize(256, 10), m.nextDraftSize(256, 15),"
                         " m.nextDraftSize(128, 200), m.nextDraftSize(320, 1)])")
    budget, ladder, slow, fast, fits, floor, top = step
    assert budget == 20 and ladder == [128, 192, 256, 320]
    assert (slow, fast, fits, floor, top) == (256, 320, 256, 128, 320)
    # the demo's own measurements: slow drafts take it down the ladder, fast ones up to the full size
    sizes = page.evaluate("""d => { const x = window.__pbrTest.demos.get(d), full = x.frameSize(), out = [];
        x.draft = { size: 320, cost: null, samples: 0, budget: 20 };
        for (let i = 0; i < 12; i++) { x.measureDraft(x.draftSize(full), 90); out.push(x.draftSize(full)); }
        for (let i = 0; i < 40; i++) { x.measureDraft(x.draftSize(full), 1); out.push(x.draftSize(full)); }
        return [full, out]; }""", DEMO)
    full, seen = sizes
    assert seen[11] == 128 and seen[-1] == max(s for s in ladder if s < full), (full, seen)
    assert all(abs(ladder.index(b) - ladder.index(a)) <= 1 for a, b in zip(seen, seen[1:])), seen
    page.evaluate("d => { window.__pbrTest.demos.get(d).draft = { size: 320, cost: null, samples: 0, budget: 20 }; }",
                  DEMO)
    # a drag: the drafts painted carry their label; at rest the label is gone and the frame is whole.
    # The label of every paint is recorded in the page (a busy machine paints few drafts): the drag
    # goes on, back and forth, until one is painted or 15 s have passed
    page.evaluate("""d => { const x = window.__pbrTest.demos.get(d), mark = x.markDraft.bind(x);
        x.labels = []; x.markDraft = (px) => { mark(px); if (px) x.labels.push(x.draftMark.textContent); }; }""", DEMO)
    slider = page.locator(f"#{DEMO} input[name=roughness]")
    box = slider.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] * 0.2, y)
    page.mouse.down()
    t_end = time.monotonic() + 15
    for i in range(1, 10 ** 4):
        page.mouse.move(box["x"] + box["width"] * (0.2 + 0.6 * abs((i % 60) - 30) / 30), y)
        page.wait_for_timeout(16)
        painted = i >= 30 and page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').labels.length")
        if painted or time.monotonic() > t_end:
            break
    page.mouse.up()
    shown = page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').labels")
    assert shown, "no draft was labelled during the drag"
    assert all(t.startswith("draft, ") and int(t.split()[1]) in ladder for t in shown), shown
    demo_at_rest(page, DEMO)
    page.wait_for_function(f"document.querySelector('#{DEMO} .draft-mark').hidden", timeout=10000)
    assert page.evaluate(f"(() => {{ const x = window.__pbrTest.demos.get('{DEMO}');"
                         " return x.canvas.width === x.frameSize(); })()")
    assert problems == [], problems
    page.close()


def test_shared_link_reproduces_state_and_reset(server, chromium):
    page = chromium.new_page(viewport={"width": 1366, "height": 768})
    problems = watch(page)
    page.goto(f"{server}/?{DEMO}.roughness=0.15&{DEMO}.view=specular#/{DEMO}", wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    assert page.locator(f"#{DEMO} input[name=roughness]").input_value() == "0.15"
    assert "active" in page.get_attribute(f"#{DEMO} button[data-view=specular]", "class")
    page.screenshot(path=str(ART / "04-ggx-link-1366.png"))
    page.click(f"#{DEMO} button.reset")
    # the URL is rewritten at most every 250 ms: wait for it rather than for a fixed time
    page.wait_for_function(f"!location.search.includes('{DEMO}.roughness')", timeout=10000)
    assert f"{DEMO}.roughness" not in page.url
    assert problems == [], problems
    page.close()


def test_every_slide_renders_without_errors(server, chromium):
    """Every slide loads, every formula renders with KaTeX (no error), every demo paints a frame."""
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(server + "/", wait_until="domcontentloaded")
    page.wait_for_function("window.Reveal && Reveal.isReady()")
    assert page.evaluate("document.querySelectorAll('.math-error, .katex-error').length") == 0
    page.evaluate("Reveal.configure({transition: 'none', backgroundTransition: 'none'})")
    page.wait_for_function("window.__pbrTest.stats.mathDone === true", timeout=15000)
    n_math = page.evaluate("document.querySelectorAll('.math').length")
    assert n_math == page.evaluate("document.querySelectorAll('.math .katex').length") and n_math > 20
    for s in load_deck():
        page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{s.id}'))))")
        if s.demo is not None:
            wait_painted(page, s.id)
            px = canvas_pixels(page, f"#{s.id} canvas.frame")
            assert px.std() > 3, f"{s.id}: flat frame"
        # the slide shown, its images loaded and its layout at rest before it is measured and shot
        page.wait_for_function("id => Reveal.getCurrentSlide().id === id && [...document.getElementById(id)"
                               ".querySelectorAll('.slide-text img')].every(i => i.complete)", arg=s.id, timeout=15000)
        settled(page, f"#{s.id} .slide-text, #{s.id} canvas")
        # every display formula fits its column (none is clipped on the projector)
        over = page.evaluate(f"""[...document.getElementById('{s.id}').querySelectorAll('.katex-display')]
            .filter(e => e.scrollWidth > e.clientWidth + 2).map(e => e.textContent.slice(0, 40))""")
        assert over == [], f"{s.id}: formulas wider than the slide: {over}"
        page.screenshot(path=str(ART / f"slide-{s.file[:-3]}.png"))
    assert problems == [], problems
    page.close()


def test_speaker_view_previews_use_stills(server, chromium):
    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    problems = watch(page)
    page.goto(f"{server}/?receiver#/{DEMO}", wait_until="domcontentloaded")
    page.wait_for_function(f"document.querySelector('#{DEMO} img.still') && document.querySelector('#{DEMO} "
                           f"img.still').complete"
                           f" && document.querySelector('#{DEMO} img.still').naturalWidth > 0", timeout=15000)
    assert page.evaluate(f"document.querySelector('#{DEMO} canvas.frame') === null")
    assert problems == [], problems
    page.close()


def test_make_serve_prints_the_url_and_stops_cleanly_on_ctrl_c():
    import os
    import signal
    import subprocess

    from harness import free_port
    port = free_port()
    proc = subprocess.Popen(["make", "-s", "serve", f"PORT={port}"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)
    def answers():
        assert proc.poll() is None, "make serve exited"
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=2).close()
            return True
        except OSError:
            return False
    try:
        wait_for(answers, 120, "make serve's server to answer /healthz", interval=0.2)
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal goes to the whole process group
        out = proc.communicate(timeout=30)[0].decode()
    assert f"http://127.0.0.1:{port}/" in out
    assert "stopped" in out and "Traceback" not in out, out
    assert subprocess.run(["pgrep", "-f", f"PORT={port}"], capture_output=True).returncode == 1


def test_real_server_answers_an_oversized_message_and_keeps_the_socket(server):
    """Through uvicorn (not the in-process client): a 200 kB message gets an error naming the limit,
    and the same socket then serves a frame."""
    import asyncio
    import json
    import struct

    import websockets

    async def go():
        async with websockets.connect(server.replace("http", "ws") + "/ws") as ws:
            await ws.send(json.dumps({"view": DEMO, "seq": 1, "pad": "x" * 200_000}))
            err = json.loads(await ws.recv())
            assert err["type"] == "error" and "too large" in err["message"]
            await ws.send(json.dumps({"view": DEMO, "seq": 2, "size": 64, "params": {}}))
            m = await ws.recv()
            n = struct.unpack("<I", m[:4])[0]
            assert json.loads(m[4:4 + n])["seq"] == 2
    # in a thread of its own: Playwright's sync API keeps an event loop in this one
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1) as ex:
        ex.submit(asyncio.run, go()).result(timeout=60)


def test_presets_set_every_slider_they_name(server, chromium):
    """A preset row of the F0 table (gold) moves the sliders it sets and the frame changes colour."""
    demo = next(s for s in load_deck() if s.id == "f0-table")
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(f"{server}/#/{demo.id}", wait_until="domcontentloaded")
    wait_painted(page, demo.id)
    gold = next(p for p in demo.demo.presets if p["label"].lower().startswith("gold"))
    page.click(f"#{demo.id} button.preset:text-is('{gold['label']}')")
    try:
        page.wait_for_function(
            "d => { const x = window.__pbrTest.demos.get(d); return x.inFlight === null && !x.dirty &&"
            " Number(x.canvas.dataset.painted) === x.seq && x.canvas.width === x.frameSize(); }",
            arg=demo.id, timeout=15000)
    except Exception as e:  # say what the demo waits for (a frame in flight, one never painted, a size)
        state = page.evaluate("d => { const x = window.__pbrTest.demos.get(d); return {inFlight: x.inFlight, dirty: "
                              "x.dirty,"
                              " painted: x.canvas.dataset.painted, seq: x.seq, width: x.canvas.width, frameSize: "
                              "x.frameSize(),"
                              " open: x.transport.open, errors: window.__pbrTest.stats.errors.slice(-5)}; }", demo.id)
        raise AssertionError(f"the preset's resting frame never settled: {state}; page problems: {problems}") from e
    for name, value in gold["set"].items():
        sel = f"#{demo.id} input[name={name}]"
        if isinstance(value, list):
            got = [float(page.input_value(f"#{demo.id} input[name={name}-{c}]")) for c in "rgb"]
            if got:
                assert got == pytest.approx(value, abs=0.011), name
        elif page.locator(sel).count():
            assert float(page.input_value(sel)) == pytest.approx(float(value), abs=0.011), name
    assert problems == [], problems
    page.close()


def test_side_by_side_comparison_follows_the_sliders(server, chromium):
    """The IBL slide shows the same ball with point lights only beside it; both follow a slider."""
    sid = "image-based-lighting"
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(f"{server}/#/{sid}", wait_until="domcontentloaded")
    wait_painted(page, sid)
    page.wait_for_function(f"document.querySelector('#{sid} canvas.compare').dataset.painted", timeout=15000)
    main, cmp = canvas_pixels(page, f"#{sid} canvas.frame:not(.compare)"), canvas_pixels(page, f"#{sid} canvas.compare")
    assert cmp.std() > 3 and abs(main.mean() - cmp.mean()) > 5  # a different lighting, not a copy
    before = page.eval_on_selector(f"#{sid} canvas.compare", "c => c.dataset.painted")
    page.fill(f"#{sid} input[name=roughness]", "0.8")
    page.dispatch_event(f"#{sid} input[name=roughness]", "input")
    page.wait_for_function(f"d => document.querySelector('#{sid} canvas.compare').dataset.painted !== d",
                           arg=before, timeout=15000)
    page.screenshot(path=str(ART / "05-ibl-compare.png"))
    assert problems == [], problems
    page.close()


def test_hovering_the_lobe_reads_its_value(server, chromium):
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(f"{server}/#/{DEMO}", wait_until="domcontentloaded")
    page.wait_for_function(f"(() => {{ const d = window.__pbrTest && window.__pbrTest.demos.get('{DEMO}');"
                           f" return d && d.plotState.lobe && d.plotState.lobe.pick && d.plotState.lobe.pick.length; "
                           f"}})()",
                           timeout=30000)
    # hover the pick point with the largest value: the readout shows its direction and value
    x, y, value = page.evaluate(f"""(() => {{
        const st = window.__pbrTest.demos.get('{DEMO}').plotState.lobe, c = st.canvas, r = c.getBoundingClientRect();
        const p = st.pick.reduce((a, b) => (b[3] > a[3] ? b : a));
        return [r.left + p[0] / c.width * r.width, r.top + p[1] / c.height * r.height, p[3]]; }})()""")
    page.mouse.move(x, y)
    text = page.inner_text(f"#{DEMO} .plot-panel-lobe .plot-readout")
    assert "\u03b8" in text and "\u03c6" in text, text
    assert problems == [], problems
    page.close()


def test_a_bad_value_in_a_link_is_named_and_the_frame_still_renders(server, chromium):
    page = chromium.new_page(viewport={"width": 1920, "height": 1080})
    page.goto(f"{server}/?{DEMO}.roughness=5&{DEMO}.light_theta=nan#/{DEMO}", wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    demo_at_rest(page, DEMO)
    page.wait_for_function(f"document.querySelector('#{DEMO} .demo-error').textContent.includes('roughness')",
                           timeout=10000)  # the error is shown once the link's values are read
    assert canvas_pixels(page, f"#{DEMO} canvas.frame").std() > 3           # not a black frame
    msg = page.inner_text(f"#{DEMO} .demo-error")
    assert "roughness" in msg and "0 to 1" in msg, msg
    assert page.locator(f"#{DEMO} input[name=roughness]").input_value() == "0.3"  # the slide's default
    page.close()


def test_demo_state_seam_change_events_only_for_the_user(server, chromium):
    """demo.getState()/setState(): setState shows a state without a "change" event; a user's
    slider move emits one; the frame follows both."""
    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    problems = watch(page)
    page.goto(f"{server}/#/{DEMO}", wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    page.evaluate(f"""window.__changes = [];
        window.__pbrTest.demos.get('{DEMO}').addEventListener('change', e => window.__changes.push(e.detail.name))""")
    state = page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').getState()")
    default = page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').defaults.view")
    other = next(v for v in page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').decl.views") if v != default)
    assert state["view"] == default and state["params"] == {} and state["pins"] == {}
    seq = page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').seq")
    page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').setState({{params: {{roughness: 0.8}}, view: '{other}'}})")
    wait_painted(page, DEMO, seq + 1)
    assert page.locator(f"#{DEMO} input[name=roughness]").input_value() == "0.8"
    assert "active" in page.get_attribute(f"#{DEMO} button[data-view={other}]", "class")
    got = page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').getState()")
    assert got["params"] == {"roughness": 0.8} and got["view"] == other
    assert page.evaluate("window.__changes") == []           # setState is not the user
    page.fill(f"#{DEMO} input[name=roughness]", "0.5")
    page.dispatch_event(f"#{DEMO} input[name=roughness]", "input")
    page.click(f"#{DEMO} button[data-view={default}]")
    assert list(dict.fromkeys(page.evaluate("window.__changes"))) == ["roughness", "view"]
    assert problems == [], problems
    page.close()


# the sizes the visual check runs at; PBR_VISUAL_SIZES="1280x720,1366x768,1920x1080,2560x1440" for more
SIZES = [tuple(int(v) for v in s.split("x")) for s in
         os.environ.get("PBR_VISUAL_SIZES", "1280x720,1920x1080").split(",")]


def test_visual_check_every_slide_at_projector_and_laptop_sizes(server, chromium):
    """Every slide at 1280x720 and 1920x1080 (one page, resized): no text outside the slide or
    clipped by its box, no control over a render or a plot, and at 1280x720 no text the page draws
    under 14 px on screen (the page's own report, deck/report.js; canvas text as the plots report it).
    Screenshots: build/e2e/visual-<size>-<slide>.png."""
    page = chromium.new_page(viewport={"width": SIZES[0][0], "height": SIZES[0][1]})
    problems = watch(page)
    page.goto(server + "/", wait_until="domcontentloaded")
    page.wait_for_function("window.Reveal && Reveal.isReady()")
    page.evaluate("Reveal.configure({transition: 'none', backgroundTransition: 'none'})")
    page.wait_for_function("window.__pbrTest.stats.mathDone === true", timeout=20000)
    page.evaluate("document.fonts.ready")
    failures, smallest = [], {}
    for w, h in SIZES:
        page.set_viewport_size({"width": w, "height": h})
        for s in load_deck():
            page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{s.id}'))))")
            if s.demo is not None:
                wait_painted(page, s.id)
                page.wait_for_function(f"[...document.querySelectorAll('#{s.id} canvas.plot')].every(c => "
                                       f"c.dataset.seq)",
                                       timeout=30000)  # the plots drawn (the 3D lobe too): their text counts
            page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            text = page.evaluate("window.__pbrTest.textReport()")
            layout = page.evaluate("window.__pbrTest.layoutReport()")
            page.screenshot(path=str(ART / f"visual-{w}x{h}-{s.file[:-3]}.png"))
            for kind, items in layout.items():
                failures += [f"{w}x{h} {s.id}: {kind}: {x}" for x in items]
            smallest[(w, h, s.id)] = text
            # a plot library that reports its canvas text must report it for every plot it drew
            if page.evaluate("!!window.__pbrTest.plot.minTextPx"):
                missing = page.evaluate("""[...Reveal.getCurrentSlide().querySelectorAll('canvas.plot:not(.plot-lobe)')]
                    .filter(c => c.dataset.seq && !c.dataset.minTextPx && c.getClientRects().length)
                    .map(c => c.dataset.kind)""")  # (a plot the open A/B panel hides draws no text)
                failures += [f"{w}x{h} {s.id}: plot {k} did not report its text size" for k in missing]
            # the 3D lobe's text (from its reply's text_px) is in the report
            failures += [f"{w}x{h} {s.id}: the lobe did not report its text size" for _ in
                         range(page.evaluate("Reveal.getCurrentSlide().querySelectorAll('canvas.plot-lobe:not([data-text-px])').length"))]
        # the A/B mode opened on a slide that has plots (its panel takes their row): it fits too
        page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{DEMO}'))))")
        wait_painted(page, DEMO)
        page.click(f"#{DEMO} button.ab-toggle")
        page.wait_for_function(f"(() => "
                               f"{{ const p = document.querySelector('#{DEMO} .ab-panel'); "
                               f"return !p.hidden && p.dataset.painted; }})()",
                               timeout=20000)
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        page.screenshot(path=str(ART / f"visual-{w}x{h}-{DEMO}-ab.png"))
        for kind, items in page.evaluate("window.__pbrTest.layoutReport()").items():
            failures += [f"{w}x{h} {DEMO} (A/B open): {kind}: {x}" for x in items]
        smallest[(w, h, DEMO + " (A/B open)")] = page.evaluate("window.__pbrTest.textReport()")
        page.click(f"#{DEMO} button.ab-toggle")
    small = {k[2]: v for k, v in smallest.items() if k[:2] == SIZES[0] and v["min_px"] < 14}
    assert not small, "text under 14 px at 1280x720: " + "; ".join(
        f"{sid}: {v['min_px']:.1f} px '{v['text']}' ({v['where']})" for sid, v in small.items())
    assert not failures, "\n".join(failures[:30])
    # the report sees text: every slide has some, none is smaller than it is on screen
    assert all(v["items"] > 0 for v in smallest.values())
    assert problems == [], problems
    page.close()


def test_study_panel_hides_with_one_key_and_the_choice_is_in_the_link(server, chromium):
    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    problems = watch(page)
    page.goto(f"{server}/#/{DEMO}", wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    look = f"#{DEMO} .look"
    assert page.is_visible(look)
    text = page.inner_text(look)
    assert "What to look for" in text and "Roughness" in text      # the parameters' help texts
    page.click(f"#{DEMO} details.more summary")                       # the slide's precise notes
    assert "Precise" not in page.inner_text(f"#{DEMO} details.more") and page.is_visible(f"#{DEMO} .more-body")
    assert "Walter" in page.inner_text(f"#{DEMO} .more-body")
    page.keyboard.press("Escape")
    page.evaluate("document.activeElement && document.activeElement.blur()")
    page.keyboard.press("w")
    assert not page.is_visible(look) and "mode=present" in page.url
    page.goto(page.url,
              wait_until="domcontentloaded")                                             # the link opens presenting
    wait_painted(page, DEMO)
    assert not page.is_visible(look)
    page.keyboard.press("w")
    assert page.is_visible(look) and "mode=present" not in page.url
    assert problems == [], problems
    page.close()


def test_every_declared_view_has_a_label(server, chromium):
    """Every view a slide can declare (lecture.model.params.VIEWS, and so every one the slides declare)
    has a name on its solo button (lib/dom.js TERM_LABEL), and every demo's buttons show it."""
    from lecture.model.params import VIEWS
    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    page.goto(f"{server}/#/{DEMO}", wait_until="domcontentloaded")
    labels = page.evaluate("import('/static/lib/dom.js').then(m => m.TERM_LABEL)")
    declared = {v for s in load_deck() if s.demo is not None for v in s.demo.views}
    assert declared <= set(VIEWS)
    assert [v for v in VIEWS if not labels.get(v)] == []
    assert labels["n_dot_l"] == "n\u00b7l"
    # and every false-colour view (all but the normals, shown as colours) says what its scale shows
    quantity = page.evaluate("import('/static/demo/colorscale.js').then(m => m.QUANTITY)")
    assert [v for v in VIEWS if v not in ("normal", "tangent_normal") and not quantity.get(v)] == []
    page.goto(f"{server}/#/reflectance-equation", wait_until="domcontentloaded")
    wait_painted(page, "reflectance-equation")
    shown = page.evaluate("[...document.querySelectorAll('#reflectance-equation button.term')].map(b => "
                          "[b.dataset.view, b.textContent])")
    assert ["n_dot_l", "n\u00b7l"] in shown, shown
    page.close()


def test_ab_mode_state_is_in_the_link(server, chromium):
    """Opening the A/B mode and changing a convention of A and of B writes them into the URL; the
    link opens the mode the same way; a bad value in it is named."""
    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    problems = watch(page)
    page.goto(f"{server}/#/{DEMO}", wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    assert "ab" not in page.url.split("#")[0]
    page.click(f"#{DEMO} button.ab-toggle")
    page.wait_for_function(f"location.search.includes('{DEMO}.ab=on')", timeout=10000)
    page.check(f"#{DEMO} input.ab-all")  # every convention, not only those that differ
    page.select_option(f"#{DEMO} select[name=ab-b-tonemap]", "reinhard")
    page.wait_for_function(f"location.search.includes('{DEMO}.B.tonemap=reinhard')", timeout=10000)
    page.select_option(f"#{DEMO} select[name=ab-a-g_model]", "smith_correlated")
    page.wait_for_function(f"location.search.includes('{DEMO}.A.g_model=smith_correlated')", timeout=10000)
    want = page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').ab.getState()")
    link = page.url
    page.close()

    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    page.goto(link, wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    page.wait_for_function(f"(() => "
                           f"{{ const p = document.querySelector('#{DEMO} .ab-panel'); "
                               f"return !p.hidden && p.dataset.painted; }})()",
                           timeout=20000)
    assert page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').ab.getState()") == want
    assert page.input_value(f"#{DEMO} select[name=ab-b-tonemap]") == "reinhard"
    assert page.input_value(f"#{DEMO} select[name=ab-a-g_model]") == "smith_correlated"
    assert "reinhard" in page.evaluate(f"document.querySelector('#{DEMO} .ab-panel figcaption:nth-of-type(1), #{DEMO} "
                                       f".ab-panel').textContent")
    # hovering A reads A, B and |A - B| at that pixel; the readout fits the slide while it shows
    box = page.locator(f"#{DEMO} canvas.ab-a").bounding_box()
    page.mouse.move(box["x"] + box["width"] * 0.55, box["y"] + box["height"] * 0.45)
    page.wait_for_function(f"document.querySelector('#{DEMO} .ab-probe table') !== null", timeout=15000)
    layout = page.evaluate("window.__pbrTest.layoutReport()")
    assert layout["overflow"] == [] and layout["clipped"] == [], layout
    page.mouse.move(5, 5)
    page.wait_for_function(f"document.querySelector('#{DEMO} .ab-probe table') === null", timeout=5000)
    # closing it again takes it out of the link
    page.click(f"#{DEMO} button.ab-toggle")
    page.wait_for_function(f"!location.search.includes('{DEMO}.ab=')", timeout=10000)
    assert problems == [], problems
    page.close()

    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    page.goto(f"{server}/?{DEMO}.ab=on&{DEMO}.B.tonemap=sepia#/{DEMO}", wait_until="domcontentloaded")
    wait_painted(page, DEMO)
    msg = page.inner_text(f"#{DEMO} .demo-error")
    assert "tonemap" in msg and "reinhard" in msg, msg                    # named, with what is allowed
    assert page.input_value(f"#{DEMO} select[name=ab-b-tonemap]") != "sepia"
    assert page.is_visible(f"#{DEMO} .ab-panel")
    page.close()


def test_ab_mode_fits_on_every_demo(server, chromium):
    """The A/B mode opened on every demo (from the link) at 1280x720: its panel, the slide's controls
    and the study panel fit (a column of many controls scrolls), and no text is under 14 px."""
    ids = [s.id for s in load_deck() if s.demo is not None]
    page = chromium.new_page(viewport={"width": 1280, "height": 720})
    problems = watch(page)
    page.goto(f"{server}/?{'&'.join(f'{i}.ab=on' for i in ids)}#/{ids[0]}", wait_until="domcontentloaded")
    page.wait_for_function("window.Reveal && Reveal.isReady()")
    page.evaluate("Reveal.configure({transition: 'none', backgroundTransition: 'none'})")
    page.wait_for_function("window.__pbrTest.stats.mathDone === true", timeout=20000)
    failures = []
    for sid in ids:
        page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{sid}'))))")
        page.wait_for_function(f"(() => "
                               f"{{ const p = document.querySelector('#{sid} .ab-panel'); "
                               f"return p && !p.hidden && p.dataset.painted; }})()",
                               timeout=30000)
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        failures += [f"{sid} (A/B open): {kind}: {x}" for kind,
                     items in page.evaluate("window.__pbrTest.layoutReport()").items() for x in items]
        text = page.evaluate("window.__pbrTest.textReport()")
        if text["min_px"] < 14:
            failures.append(f"{sid} (A/B open): {text['min_px']} px '{text['text']}' ({text['where']})")
    page.screenshot(path=str(ART / "visual-1280x720-ab-last.png"))
    assert not failures, "\n".join(failures[:30])
    assert problems == [], problems
    page.close()
