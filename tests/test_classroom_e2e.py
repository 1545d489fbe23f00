"""Classroom mode end to end: the real server as `make classroom` starts it, one presenter page
and follower pages in Debian's chromium, each in its own browser context (its own storage, as on
separate devices). One server and one browser serve every test here; screenshots in build/e2e/."""
from __future__ import annotations

import base64
import io
import json
import time
import urllib.request

import numpy as np
import pytest
from harness import ROOT, browser, served, watch
from PIL import Image
from waiting import DEMO_AT_REST, demo_state, page_wait, settled

pytestmark = pytest.mark.e2e
ART = ROOT / "build" / "e2e"
DEMO = "ggx"


@pytest.fixture(scope="module")
def room():
    ART.mkdir(parents=True, exist_ok=True)
    with served(classroom=True) as url, browser() as b:
        assert url.presenter and url.audience, "make classroom did not print both links"
        yield {"url": url, "browser": b, "pages": {}}


def pixels(page, demo=DEMO):
    data = page.evaluate(f"window.__pbrTest.demos.get('{demo}').canvas.toDataURL('image/png')")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(data.split(",", 1)[1]))).convert("RGB")).astype(float)


def open_page(room, name, url, **ctx):
    context = room["browser"].new_context(**({"viewport": {"width": 1280, "height": 720}} | ctx))
    page = context.new_page()
    problems = watch(page)
    page.goto(url, wait_until="domcontentloaded", timeout=60000)
    page.wait_for_function("window.Reveal && Reveal.isReady() && window.__pbrTest && window.__pbrTest.classroom "
                           "&& window.__pbrTest.classroom.ws && window.__pbrTest.classroom.ws.readyState === 1",
                           timeout=30000)
    room["pages"][name] = (page, problems)
    return page


def param(page, name, demo=DEMO):
    return page.evaluate(f"window.__pbrTest.demos.get('{demo}') && "
                         f"window.__pbrTest.demos.get('{demo}').value('{name}')")


def wait_param(page, name, value, demo=DEMO, timeout=10000):
    page.wait_for_function(f"() => {{ const d = window.__pbrTest.demos.get('{demo}'); return d && "
                           f"JSON.stringify(d.value('{name}')) === {json.dumps(json.dumps(value))}; }}",
                           timeout=timeout)


def wait_frame_after(page, demo=DEMO, timeout=15000):
    """Until the canvas shows a frame requested (or pushed) after this call, and that frame is the
    resting one of the demo's current state, not a drag's draft (waiting.DEMO_AT_REST)."""
    seq = page.evaluate(f"window.__pbrTest.demos.get('{demo}').seq")
    page_wait(page, f"([id, seq]) => Number(window.__pbrTest.demos.get(id).canvas.dataset.painted) >= Math.max(1, seq) "
              f"&& ({DEMO_AT_REST})(id)", [demo, seq], timeout / 1000,
              lambda: f"{demo}'s resting frame from seq {seq} on (at the end: {demo_state(page, demo)})")


def room_state(page) -> dict:
    """The room's current state as the server holds it: the first message of a fresh classroom
    socket opened from this page (a late joiner is sent the whole state)."""
    return page.evaluate("""() => new Promise((resolve, reject) => {
        const ws = new WebSocket(`ws://${location.host}/classroom/ws`);
        ws.onmessage = (e) => { const m = JSON.parse(e.data); if (m.type === 'state') { ws.close(); resolve(m); } };
        ws.onerror = () => reject(new Error('classroom socket failed'));
    })""")


def caught_up(page, state, timeout=10000):
    """Until this page's classroom client has had the room's state of that version (or newer)."""
    page.wait_for_function("v => window.__pbrTest.classroom.lecturer.version >= v", arg=state["version"],
                           timeout=timeout)


def set_slider(page, name, value, demo=DEMO):
    """Moves a slider as a user's input does (input events), for pages whose slider is not on screen."""
    page.evaluate(f"""() => {{
        const s = document.querySelector('#{demo} input[name={name}], #pbr-phone input[name={name}]');
        s.value = {value}; s.dispatchEvent(new Event('input', {{bubbles: true}})); }}""")


def drag(page, name, frac, demo=DEMO):
    """A mouse drag on the slider to a fraction of its track."""
    box = page.locator(f"#{demo} input[name={name}]").bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] * 0.5, y)
    page.mouse.down()
    for i in range(1, 11):
        page.mouse.move(box["x"] + box["width"] * (0.5 + (frac - 0.5) * i / 10), y)
    page.mouse.up()


def goto_slide(page, slide_id):
    page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{slide_id}'))))")


def current(page):
    return page.evaluate("Reveal.getCurrentSlide().id")


def test_presenter_drives_followers_detach_and_snap_back(room):
    url = room["url"]
    presenter = open_page(room, "presenter", url.presenter, viewport={"width": 1920, "height": 1080})
    page_a = open_page(room, "a", url.audience)
    page_b = open_page(room, "b", url.audience)
    token = url.presenter.split("#presenter=")[1]
    presenter.wait_for_function("window.__pbrTest.classroom.role === 'presenter'", timeout=10000)
    assert token not in presenter.url, "the token stays in the presenter's address bar"
    for p in (page_a, page_b):
        assert p.evaluate("window.__pbrTest.classroom.role") == "follower"
        assert token not in p.content() and token not in p.url

    # the title slide shows the audience address and its QR code
    presenter.wait_for_function("document.querySelector('.classroom-join img').naturalWidth > 0")
    assert url.audience in presenter.inner_text(".classroom-join")
    presenter.screenshot(path=str(ART / "classroom-presenter-title.png"))

    # the presenter goes to the GGX slide: the followers follow
    goto_slide(presenter, DEMO)
    for p in (page_a, page_b):
        p.wait_for_function(f"Reveal.getCurrentSlide().id === '{DEMO}'", timeout=10000)
        wait_frame_after(p)
    before = pixels(page_a)
    assert before.std() > 5, "the follower's first frame is flat"

    # a slider on the presenter changes both followers' canvases
    drag(presenter, "roughness", 0.9)
    r = param(presenter, "roughness")
    assert r > 0.7
    for p in (page_a, page_b):
        wait_param(p, "roughness", r)
        wait_frame_after(p)
    wait_frame_after(presenter)
    # the room's frames reach each follower on its own socket: both show the resting one within seconds
    deadline = time.monotonic() + 10.0
    while True:
        after_a, after_b = pixels(page_a), pixels(page_b)
        if np.abs(after_a - after_b).mean() < 1.0 or time.monotonic() > deadline:
            break
        time.sleep(0.25)
    assert np.abs(after_a - before).mean() > 2, "the follower's canvas did not change"
    assert np.abs(after_a - after_b).mean() < 1.0, "two followers show different frames of one state"
    # the room pushed those frames (rendered once for the room): a follower asks for none itself
    for p in (page_a, page_b):
        assert p.evaluate("window.__pbrTest.classroom.stats.pushed") > 0, "no frame was pushed to a follower"
        assert p.evaluate(f"window.__pbrTest.demos.get('{DEMO}').pushed") is True
    presenter.screenshot(path=str(ART / "classroom-presenter-ggx.png"))
    presenter.set_viewport_size({"width": 1280, "height": 720})
    settled(presenter, f"#{DEMO} canvas")  # laid out and drawn again at the new size
    presenter.screenshot(path=str(ART / "classroom-presenter-ggx-1280.png"))
    presenter.set_viewport_size({"width": 1920, "height": 1080})
    page_a.screenshot(path=str(ART / "classroom-follower-ggx.png"))

    # follower A drags its own slider: A detaches; neither the presenter nor B changes
    drag(page_a, "roughness", 0.1)
    page_a.wait_for_function("window.__pbrTest.classroom.detached === true")
    ra = param(page_a, "roughness")
    assert ra < 0.3
    wait_frame_after(page_a)
    # the room still holds the presenter's value (A's drag changed nothing there), and B has had
    # the room's newest state
    now = room_state(page_b)
    assert now["demos"][DEMO]["params"]["roughness"] == r, now["demos"][DEMO]
    caught_up(page_b, now)
    assert param(presenter, "roughness") == r and param(page_b, "roughness") == r
    assert np.abs(pixels(page_b) - after_b).mean() < 0.5
    assert np.abs(pixels(page_a) - after_a).mean() > 2
    assert page_a.evaluate(f"window.__pbrTest.demos.get('{DEMO}').pushed") is False  # its own frames now
    assert page_a.is_visible(".classroom-rejoin")
    page_a.screenshot(path=str(ART / "classroom-follower-detached.png"))
    # the presenter's bar says how many follow and how many are on their own
    presenter.wait_for_function("(window.__pbrTest.classroom.counts || {}).detached === 1 && "
                                "window.__pbrTest.classroom.counts.following === 1",
                                timeout=10000)
    assert "1 following, 1 on their own" in presenter.inner_text(".classroom-bar")

    # the presenter goes on: B follows, detached A does not
    set_slider(presenter, "light_theta", "s.min")
    theta = param(presenter, "light_theta")
    wait_param(page_b, "light_theta", theta)
    # A has been sent that state too (it keeps the lecturer's state while detached) and did not apply it
    caught_up(page_a, room_state(page_b))
    assert param(page_a, "light_theta") != theta and param(page_a, "roughness") == ra

    # one key snaps A back to the lecturer's state
    page_a.keyboard.press("r")
    wait_param(page_a, "roughness", r)
    wait_param(page_a, "light_theta", theta)
    assert page_a.evaluate("window.__pbrTest.classroom.detached") is False
    wait_frame_after(page_a)
    wait_frame_after(page_b)
    assert np.abs(pixels(page_a) - pixels(page_b)).mean() < 1.0
    presenter.wait_for_function("(window.__pbrTest.classroom.counts || {}).following === 2", timeout=10000)

    # a plot pin on the presenter appears on the followers' plots
    presenter.click(f"#{DEMO} .plot-panel-curve_D button.pin")
    for p in (page_a, page_b):
        p.wait_for_function(f"(window.__pbrTest.demos.get('{DEMO}').plots.pins.curve_D || []).length === 1",
                            timeout=10000)
        assert p.inner_text(f"#{DEMO} .plot-panel-curve_D button.pin") == "Pin (1)"
    assert page_a.evaluate("window.__pbrTest.classroom.detached") is False

    # the pixel the lecturer hovers is read on the followers' pages too, and marked
    box = presenter.locator(f"#{DEMO} canvas.frame").bounding_box()
    presenter.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.45)
    page_b.wait_for_function(f"document.querySelector('#{DEMO} .probe table') !== null", timeout=10000)
    assert page_b.is_visible(f"#{DEMO} .classroom-probe")
    assert "n\u00b7l" in page_b.inner_text(f"#{DEMO} .probe")
    presenter.mouse.move(5, 5)
    page_b.wait_for_function(f"document.querySelector('#{DEMO} .classroom-probe').hidden", timeout=10000)

    # a late joiner lands on the current slide with the current state
    late = open_page(room, "late", url.audience)
    late.wait_for_function(f"Reveal.getCurrentSlide().id === '{DEMO}'", timeout=10000)
    wait_param(late, "roughness", r)
    wait_param(late, "light_theta", theta)
    wait_frame_after(late)
    assert np.abs(pixels(late) - pixels(page_b)).mean() < 1.0
    late.context.close()

    for name, (_, problems) in room["pages"].items():
        assert not problems, (name, problems)


def test_student_paced_and_back_to_the_lecturer(room):
    presenter, _ = room["pages"]["presenter"]
    page_a, _ = room["pages"]["a"]
    presenter.click(".classroom-pace")
    page_a.wait_for_function("window.__pbrTest.classroom.lecturer.pace === 'student'")
    page_a.keyboard.press("ArrowRight")     # a student roams: no detach while the students pace
    assert current(page_a) != DEMO
    assert page_a.evaluate("window.__pbrTest.classroom.detached") is False
    assert page_a.is_visible(".classroom-rejoin") and "the lecturer is on" in page_a.inner_text(".classroom-bar")
    page_a.click(".classroom-rejoin")
    assert current(page_a) == DEMO
    presenter.click(".classroom-pace")
    page_a.wait_for_function("window.__pbrTest.classroom.lecturer.pace === 'lecturer'")
    # while the lecturer paces, a follower's own slide change detaches it
    page_a.keyboard.press("ArrowRight")
    page_a.wait_for_function("window.__pbrTest.classroom.detached === true")
    page_a.keyboard.press("r")
    page_a.wait_for_function(f"Reveal.getCurrentSlide().id === '{DEMO}' && !window.__pbrTest.classroom.detached")


def test_fragments_follow(room):
    presenter, _ = room["pages"]["presenter"]
    followers = [room["pages"][k][0] for k in ("a", "b")]
    goto_slide(presenter, "inputs")
    shown = "document.querySelectorAll('#inputs .fragment.visible').length"
    for p in followers:
        p.wait_for_function("Reveal.getCurrentSlide().id === 'inputs'", timeout=10000)
    presenter.evaluate("Reveal.navigateFragment(-1)")  # every fragment hidden
    assert presenter.evaluate(shown) == 0
    for p in followers:
        p.wait_for_function(f"{shown} === 0", timeout=10000)
    presenter.evaluate("Reveal.nextFragment()")
    assert presenter.evaluate(shown) == 1
    for p in followers:
        p.wait_for_function(f"{shown} === 1", timeout=10000)
    goto_slide(presenter, DEMO)
    for p in followers:
        p.wait_for_function(f"Reveal.getCurrentSlide().id === '{DEMO}'", timeout=10000)


def test_forged_presenter_messages_from_the_audience_are_refused(room):
    presenter, _ = room["pages"]["presenter"]
    page_b, _ = room["pages"]["b"]
    r = param(presenter, "roughness")
    # the follower page's own classroom socket, and a fresh socket from the same page
    page_b.evaluate("window.__pbrTest.classroom.send({type: 'update', demos: {ggx: {params: {roughness: 0.05}}}})")
    page_b.wait_for_function("window.__pbrTest.classroom.stats.refused.some(m => m.includes('only the presenter'))")
    reply = page_b.evaluate("""() => new Promise((resolve) => {
        const ws = new WebSocket(`ws://${location.host}/classroom/ws`);
        const got = [];
        ws.onmessage = (e) => { const m = JSON.parse(e.data); got.push(m);
          if (m.type === 'state') { ws.send(JSON.stringify({type: 'hello', token: 'guessed-token'}));
                                    ws.send(JSON.stringify({type: 'update', slide: {id: 'title'}, demos: {ggx: {params:
                                    {roughness: 0.05}}}})); }
          if (got.filter(x => x.type === 'error').length === 2) { ws.close(); resolve(got.filter(x => x.type ===
          'error')); } };
    })""")
    assert "wrong presenter token" in reply[0]["message"] and reply[0]["refused"]
    assert "only the presenter" in reply[1]["message"] and reply[1]["refused"]
    # the refused updates changed nothing in the room, and B has had its newest state
    now = room_state(page_b)
    assert now["demos"][DEMO]["params"]["roughness"] == r and now["slide"]["id"] == DEMO, now
    caught_up(page_b, now)
    assert param(page_b, "roughness") == r and current(page_b) == DEMO
    assert param(presenter, "roughness") == r
    # a wrong token in a presenter link: refused on the page, which follows like any other
    wrong = open_page(room, "wrong", room["url"].audience + "#presenter=not-the-token")
    wrong.wait_for_function("window.__pbrTest.classroom.stats.refused.some(m => m.includes('wrong presenter token'))",
                            timeout=10000)
    assert "wrong presenter token" in wrong.inner_text(".classroom-bar")
    assert wrong.evaluate("window.__pbrTest.classroom.role") == "follower"
    assert wrong.evaluate("sessionStorage.getItem('pbrPresenterToken')") is None and "not-the-token" not in wrong.url
    wrong.wait_for_function(f"Reveal.getCurrentSlide().id === '{DEMO}'", timeout=10000)
    wrong.context.close()
    del room["pages"]["wrong"]
    # the server's output has the token once: the presenter link it printed at start, nothing else
    token = room["url"].presenter.split("#presenter=")[1]
    port = room["url"].rsplit(":", 1)[1]
    log = (ROOT / "build" / f"serve-{port}.log").read_text()
    assert log.count(token) == 1, log[-2000:]
    # the audience's routes never show the token
    for path in ("/", "/api/classroom", "/api/classroom/qr.svg", "/static/modes/classroom.js"):
        with urllib.request.urlopen(room["url"] + path) as resp:
            assert token.encode() not in resp.read(), path


def test_speaker_view_shows_the_audience_address_and_counts(room):
    presenter, _ = room["pages"]["presenter"]
    presenter.wait_for_function("window.RevealNotes !== undefined", timeout=15000)
    with presenter.context.expect_page() as popup:
        presenter.keyboard.press("s")
    speaker = popup.value
    speaker.set_viewport_size({"width": 1280, "height": 720})
    speaker.wait_for_function("document.body.innerText.includes('following')", timeout=15000)
    text = speaker.evaluate("document.body.innerText")
    assert room["url"].audience in text and "2 following, 0 on their own" in text, text[:400]
    speaker.wait_for_function("[...document.images].some(i => i.alt.startsWith('QR code') && i.naturalWidth > 0)")
    speaker.screenshot(path=str(ART / "classroom-speaker-view.png"))
    speaker.close()


def test_phone_follower_portrait_and_landscape(room):
    url = room["url"]
    phone = open_page(room, "phone", url.audience, viewport={"width": 390, "height": 844}, device_scale_factor=3,
                      is_mobile=True, has_touch=True)
    phone.wait_for_function(f"Reveal.getCurrentSlide().id === '{DEMO}' && "
                            f"document.documentElement.classList.contains('pbr-phone')",
                            timeout=10000)
    wait_frame_after(phone)
    phone.wait_for_function("document.querySelectorAll('#pbr-phone .katex').length > 0", timeout=10000)
    m = phone.evaluate("""() => {
        const el = document.getElementById('pbr-phone'), c = el.querySelector('canvas.frame').getBoundingClientRect();
        const small = [];
        for (const t of el.querySelectorAll('h1, h2, h3, p, li, label, output, button, figcaption, .probe, td, th')) {
          const r = t.getBoundingClientRect(), fs = parseFloat(getComputedStyle(t).fontSize);
          if (r.width > 0 && r.height > 0 && t.textContent.trim() && fs < 14) small.push([t.tagName,
          t.textContent.slice(0, 30), fs]);
        }
        return {scrollWidth: document.documentElement.scrollWidth, canvas: c.width, canvasLeft: c.left, canvasTop:
        c.top,
                title: (el.querySelector('h1, h2') || {}).textContent, small,
                values: (el.querySelector('.classroom-values') || {}).textContent || '',
                revealShown: getComputedStyle(document.querySelector('.reveal')).display !== 'none'};
    }""")
    assert m["scrollWidth"] <= 390, m
    assert m["canvas"] >= 0.9 * 390 and m["canvasLeft"] >= 0, m
    assert m["canvasTop"] < 0.6 * 844, m  # the live render in the first screen, under the title and formulas
    assert m["title"] and not m["revealShown"], m
    assert not m["small"], m["small"]
    r = param(room["pages"]["presenter"][0], "roughness")
    assert "Roughness" in m["values"] or "roughness" in m["values"].lower(), m["values"]
    assert f"{r:g}"[:3] in m["values"], (r, m["values"])
    assert pixels(phone).std() > 5
    phone.screenshot(path=str(ART / "classroom-phone-portrait.png"))   # what the screen shows
    phone.screenshot(path=str(ART / "classroom-phone-portrait-page.png"), full_page=True)

    # a touch drag on a slider detaches the phone as a mouse drag does
    phone.locator("#pbr-phone input[name=roughness]").scroll_into_view_if_needed()
    box = phone.locator("#pbr-phone input[name=roughness]").bounding_box()
    cdp = phone.context.new_cdp_session(phone)
    y = box["y"] + box["height"] / 2
    x0 = box["x"] + box["width"] * r
    cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{"x": x0, "y": y}]})
    for i in range(1, 8):
        cdp.send("Input.dispatchTouchEvent",
                 {"type": "touchMove", "touchPoints": [{"x": x0 - box["width"] * 0.08 * i, "y": y}]})
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    phone.wait_for_function("window.__pbrTest.classroom.detached === true", timeout=5000)
    assert param(phone, "roughness") < r
    phone.click(".classroom-rejoin")
    wait_param(phone, "roughness", r)

    # turned: the slide itself
    phone.set_viewport_size({"width": 844, "height": 390})
    phone.wait_for_function("!document.documentElement.classList.contains('pbr-phone')")
    wait_frame_after(phone)
    settled(phone, f"#{DEMO} canvas")  # the frame and the plots, drawn again for their new size
    assert phone.evaluate("getComputedStyle(document.querySelector('.reveal')).display") != "none"
    assert phone.evaluate(f"document.getElementById('{DEMO}').querySelector('.demo-host canvas.frame') !== null")
    phone.screenshot(path=str(ART / "classroom-phone-landscape.png"))
    _, problems = room["pages"]["phone"]
    assert not problems, problems
