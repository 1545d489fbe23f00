"""Hand-ins end to end: the real server as `make classroom` starts it, a presenter, a follower and
two students in Debian's chromium (each its own browser context). A student hands in a BRDF from the
exercise pane; the presenter sees it in the list and shows it to the room; the follower's editor
shows its text, read-only, and its ball is drawn with it (its pixels change); stopping gives the
follower its own text and the lecture's ball back. A refused hand-in names its line and disturbs
no one. Screenshots of both pages at 1280x720 and 1920x1080 in build/e2e/."""
from __future__ import annotations

import numpy as np
import pytest
from harness import ROOT, browser, served
from test_brdf_page import MARKER
from test_brdf_server import brdf_text
from test_classroom_e2e import goto_slide, open_page, pixels
from waiting import page_wait, settled

pytestmark = pytest.mark.e2e
ART = ROOT / "build" / "e2e"
VIEW = "your-shader"
SLIDE = f"#{VIEW}"
WHITE = brdf_text("vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain); }")


PANE = f"window.__pbrTest.demos.get('{VIEW}').exercise"  # demo/exercise.js's ExercisePane


def set_code(page, text):
    page.evaluate(f"(t) => {PANE}.setText(t)", text)


def code(page) -> str:
    """The exercise editor's text (CodeMirror's document)."""
    return page.evaluate(f"() => {PANE}.text()")


def read_only(page) -> bool:
    return page.evaluate(f"() => {{ const p = {PANE}; return !!p.view && p.view.state.readOnly; }}")


def status(page) -> str:
    return page.inner_text(f"{SLIDE} .ex-status")


def open_exercise(page):
    page_wait(page, "(s) => document.querySelector(s + ' button.ex-toggle')", SLIDE, 60, "the exercise's toggle")
    page.click(f"{SLIDE} button.ex-toggle")
    page_wait(page, "(s) => /compiled in/.test(document.querySelector(s + ' .ex-status').innerText)", SLIDE, 60,
              lambda: f"the starting code compiled (status: {status(page)!r})")


def pushed_with(page, n, timeout=60):
    """Until the follower's canvas shows a pushed frame drawn with hand-in n (None: the lecture's), of
    the lecturer's newest state of the demo and of the shown hand-in (or later)."""
    page_wait(page, "([id, n]) => { const d = window.__pbrTest.demos.get(id); const h = d && d.frameHeader;"
              " return h && h.push && (h.handin ?? null) === n && !h.draft"
              " && h.version >= Math.max(window.__pbrTest.classroom.applied[id] || 0,"
              " window.__pbrTest.classroom.lecturer.shownV || 0); }", [VIEW, n], timeout,
              lambda: f"a pushed frame with hand-in {n}")
    settled(page, f"{SLIDE} canvas")


def test_a_student_hands_in_and_the_lecturer_shows_it_to_the_room():
    ART.mkdir(parents=True, exist_ok=True)
    with served(classroom=True) as url, browser() as b:
        room = {"browser": b, "pages": {}}
        presenter = open_page(room, "presenter", url.presenter, viewport={"width": 1920, "height": 1080})
        follower = open_page(room, "follower", url.audience)
        student = open_page(room, "student", url.audience)
        other = open_page(room, "other", url.audience)
        presenter.wait_for_function("window.__pbrTest.classroom.role === 'presenter'", timeout=10000)
        goto_slide(presenter, VIEW)
        for p in (follower, student, other):
            p.wait_for_function(f"Reveal.getCurrentSlide().id === '{VIEW}'", timeout=20000)
        # the presenter opens its exercise: the room's ball shows the exercise's term, D
        presenter.click(f"{SLIDE} button.ex-toggle")
        follower.wait_for_function(f"window.__pbrTest.demos.get('{VIEW}').value('view') === 'D'", timeout=20000)
        pushed_with(follower, None)
        lecture = pixels(follower, VIEW)
        # the hand-in button is the students', not the presenter's
        assert presenter.locator(f"{SLIDE} .ex-handin").is_hidden()

        # a student writes a BRDF and hands it in
        open_exercise(student)
        assert student.is_visible(f"{SLIDE} .ex-handin")
        set_code(student, WHITE)
        student.screenshot(path=str(ART / "handin-student-1280.png"))
        student.click(f"{SLIDE} .ex-handin", timeout=5000)
        page_wait(student, "(s) => /handed in as hand-in \\d+/.test("
                  "document.querySelector(s + ' .ex-status').innerText)", SLIDE, 30,
                  lambda: f"the hand-in's answer (status: {status(student)!r})")
        label = status(student).split("handed in as ", 1)[1].split(":")[0]
        n = int(label.split()[-1])

        # another student's file the parser refuses: the line and what is wrong, on that page only
        open_exercise(other)
        set_code(other, WHITE.replace("float gain 0 4 1", "float gain 0 4 9"))
        other.click(f"{SLIDE} .ex-handin")
        page_wait(other, "(s) => document.querySelector(s + ' .ex-status.bad .ex-error')", SLIDE, 30,
                  lambda: f"the refused hand-in's error (status: {status(other)!r})")
        assert status(other).startswith("line 4:") and "outside min 0 to max 4" in status(other), status(other)
        marker = page_wait(other, MARKER, SLIDE, 30, "the refused line's marker in the editor").json_value()
        assert marker["line"] == "4" and marker["visible"], marker

        # the presenter's list: the one hand-in, checked by the server, labelled without a name
        item = f"{SLIDE} .ex-handins li[data-n='{n}']"
        page_wait(presenter, "(s) => { const li = document.querySelector(s); "
                  "return li && !li.classList.contains('checking'); }", item, 90,
                  "the hand-in checked in the presenter's list")
        text = presenter.inner_text(item)
        assert text.startswith(f"hand-in {n} \u00b7") and "fails the check" in text, text
        assert presenter.locator(f"{SLIDE} .ex-handins li").count() == 1  # the refused one is not listed
        presenter.click(f"{item} button.ex-show")

        # the follower: its text in the editor, read-only, and its ball drawn with it
        page_wait(follower, f"() => {{ const p = {PANE}; return !!p.view && p.view.state.readOnly; }}",
                  SLIDE, 30, "the shown hand-in in the follower's editor")
        assert code(follower) == WHITE
        assert f"hand-in {n}" in follower.inner_text(f"{SLIDE} .ex-shown-note")
        pushed_with(follower, n)
        shown = pixels(follower, VIEW)
        assert np.abs(shown - lecture).mean() > 5 and shown.mean() > lecture.mean() + 5, \
            "the follower's ball did not change to the shown BRDF"
        # the presenter's own ball too (the room looks at it)
        page_wait(presenter, "(s) => /compiled in/.test(document.querySelector(s + ' .ex-status').innerText)",
                  SLIDE, 60, "the presenter's page compiled the shown hand-in")
        assert code(presenter) == WHITE
        assert "shown to the room" in presenter.inner_text(item)

        # the presenter moves the hand-in's own slider (gain): the room's ball follows
        presenter.evaluate("""() => { const s = document.querySelector('#your-shader .ex-sliders input[type=range]');
            s.value = 0.2; s.dispatchEvent(new Event('input', {bubbles: true})); }""")
        follower.wait_for_function("(window.__pbrTest.classroom.lecturer.shown || {params: {}})"
                                   ".params.brdf_gain === 0.2", timeout=20000)
        pushed_with(follower, n)
        dim = pixels(follower, VIEW)
        assert dim.mean() < shown.mean() - 5, "the follower's ball did not follow the hand-in's own slider"
        presenter.evaluate("""() => { const s = document.querySelector('#your-shader .ex-sliders input[type=range]');
            s.value = 1; s.dispatchEvent(new Event('input', {bubbles: true})); }""")

        # the students who handed in keep their own work (they are on their own)
        assert code(student) == WHITE and not read_only(student)
        assert code(other) != WHITE

        for page, name in ((presenter, "presenter"), (follower, "follower")):
            for w, h in ((1920, 1080), (1280, 720)):
                page.set_viewport_size({"width": w, "height": h})
                settled(page, f"{SLIDE} canvas")
                page.screenshot(path=str(ART / f"handin-{name}-{w}.png"))

        # stopped: the follower's own text, editable, and the lecture's ball
        presenter.click(f"{SLIDE} .ex-unshow")
        page_wait(follower, f"() => !{PANE}.view.state.readOnly", SLIDE, 30,
                  "the follower's editor back")
        assert code(follower) != WHITE
        pushed_with(follower, None)
        assert np.abs(pixels(follower, VIEW) - lecture).mean() < 3
        for name, (_, problems) in room["pages"].items():
            assert problems == [], (name, problems)
