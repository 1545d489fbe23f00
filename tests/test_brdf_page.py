"""The exercise on the page (demo/exercise.js), with the server as `make serve` starts it and Debian's
chromium: the closing slide's "Your BRDF" opens the editor (CodeMirror) on the exercise's starting
code, which compiles and fails the check; a compile error is shown with its line in the status and
marked at that line in the editor; "Start again" brings the starting code back; a right D compiles,
draws the ball, and passes the check with the verdict and its tolerance on screen. Typed into the
editor and compiled with Ctrl+Enter, a right D is drawn on the ball."""
from __future__ import annotations

import io

import pytest
from harness import ROOT, browser, served, watch
from PIL import Image
from test_brdf_check import LEARNOPENGL_D
from waiting import demo_at_rest, page_wait

pytestmark = pytest.mark.e2e
DEMO = "your-shader"
SLIDE = f"#{DEMO}"
PANE = f"window.__pbrTest.demos.get('{DEMO}').exercise"  # demo/exercise.js's ExercisePane; .view: its EditorView
STARTING_D = "    float D = 0.0;  // your D here"

# the editor's lint marker: the line number beside it, and the text its diagnostic underlines
MARKER = """(s) => { const root = document.querySelector(s + ' .cm-editor');
  const marker = root && root.querySelector('.cm-lint-marker-error');
  if (!marker) return null;
  const m = marker.getBoundingClientRect(), y = (m.top + m.bottom) / 2;
  const num = [...root.querySelectorAll('.cm-lineNumbers .cm-gutterElement')].find((e) => {
    const r = e.getBoundingClientRect(); return r.height > 0 && r.top <= y && y < r.bottom; });
  return { line: num ? num.textContent : null, visible: m.width > 0 && m.height > 0,
           underlined: [...root.querySelectorAll('.cm-lintRange-error')].map((e) => e.textContent).join('') }; }"""


def text(page) -> str:
    return page.evaluate(f"{PANE}.view.state.doc.toString()")


def set_code(page, source):
    page.evaluate(f"(t) => {{ const v = {PANE}.view; v.dispatch({{ changes: {{ from: 0, to: v.state.doc.length,"
                  f" insert: t }} }}); }}", source)


def status(page) -> str:
    return page.inner_text(f"{SLIDE} .ex-status")


def compiled(page, what):
    page_wait(page, "(s) => /compiled in/.test(document.querySelector(s + ' .ex-status').innerText)", SLIDE, 60,
              lambda: f"{what} compiled (status: {status(page)!r})")


def open_exercise(b, url):
    page = b.new_page(viewport={"width": 1920, "height": 1080})
    problems = watch(page)
    page.goto(url + f"/#/{DEMO}", wait_until="domcontentloaded", timeout=120000)
    page_wait(page, "(s) => document.querySelector(s + ' button.ex-toggle')", SLIDE, 120, "the exercise's toggle")
    page.click(f"{SLIDE} button.ex-toggle")
    page_wait(page, f"() => !!{PANE}.view", None, 60, "the editor (CodeMirror, /vendor/codemirror)")
    compiled(page, "the starting code")
    return page, problems


def ball_peak(page) -> int:
    """The render's brightest green: the backdrop's grey (about 35) and viridis's 0 (1) where D is 0
    everywhere, over 100 in a highlight."""
    png = page.evaluate_handle(f"() => window.__pbrTest.demos.get('{DEMO}').canvas").as_element().screenshot()
    return max(Image.open(io.BytesIO(png)).convert("RGB").getchannel("G").getdata())


def test_the_exercise_in_the_browser():
    (ROOT / "build" / "e2e").mkdir(parents=True, exist_ok=True)
    with served() as url, browser() as b:
        page, problems = open_exercise(b, url)
        assert "Implement GGX D" in page.inner_text(f"{SLIDE} .ex-head")
        start = page.evaluate(f"{PANE}.ex.code")
        assert text(page) == start and STARTING_D in start.split("\n")
        content = page.locator(f"{SLIDE} .cm-editor .cm-content")
        assert content.get_attribute("aria-label") == "Implement GGX D: the BRDF's text"
        help_id = content.get_attribute("aria-describedby")
        assert "Escape then Tab" in page.inner_text(f"#{help_id}")
        assert page.inner_text(f"{SLIDE} .ex-bytes") == f"{len(start.encode())} / 12288 bytes"
        assert "it reads the lecture's roughness" in status(page)
        # the starting code returns 0: the check fails, and says so with its tolerance
        page.click(f"{SLIDE} button.ex-check")
        page_wait(page, "(s) => document.querySelector(s + ' .ex-panel').dataset.checked === 'false'", SLIDE, 60,
                  "the check of the starting code")
        verdict = page.inner_text(f"{SLIDE} .ex-verdict")
        assert verdict.startswith("FAIL") and "tolerance 0.01" in verdict, verdict
        # a compile error: its line in the status, and in the editor a marker beside that line's number
        bad = LEARNOPENGL_D.replace("float a2 = a*a;", "float a2 = a*b;")
        line = bad.split("\n").index("    float a2 = a*b;") + 1
        set_code(page, bad)
        assert page.inner_text(f"{SLIDE} .ex-bytes") == f"{len(bad.encode())} / 12288 bytes"
        assert page.evaluate(MARKER, SLIDE) is None
        page.click(f"{SLIDE} button.ex-compile")
        page_wait(page, "(s) => document.querySelector(s + ' .ex-status.bad .ex-error')", SLIDE, 60,
                  lambda: f"the compile error (status: {status(page)!r})")
        assert status(page).startswith(f"line {line}:") and "b" in status(page), status(page)
        page_wait(page, MARKER, SLIDE, 10, "the error's marker in the editor")
        marker = page.evaluate(MARKER, SLIDE)
        assert marker == {"line": str(line), "visible": True, "underlined": "    float a2 = a*b;"}, marker
        page.screenshot(path=str(ROOT / "build" / "e2e" / "exercise-error.png"))
        # the status's "line N" selects that line in the editor, on this slide
        page.click(f"{SLIDE} .ex-status button.ex-line")
        sel = page.evaluate(f"() => {{ const v = {PANE}.view, s = v.state.selection.main;"
                            " return [v.state.sliceDoc(s.from, s.to), v.hasFocus]; }")
        assert sel == ["    float a2 = a*b;", True], sel
        assert page.evaluate("Reveal.getCurrentSlide().id") == DEMO
        # Start again: the starting code, no marker, compiled
        page.click(f"{SLIDE} button.ex-restart")
        assert text(page) == start
        compiled(page, "the starting code again")
        assert page.evaluate(MARKER, SLIDE) is None
        # a right D: compiled, drawn on the ball, and it passes
        set_code(page, LEARNOPENGL_D)
        page.click(f"{SLIDE} button.ex-compile")
        page_wait(page, "(s) => /compiled in/.test(document.querySelector(s + ' .ex-status').innerText) &&"
                  " !document.querySelector(s + ' .ex-check').disabled", SLIDE, 60,
                  lambda: f"the right D compiled (status: {status(page)!r})")
        page.click(f"{SLIDE} button.ex-check")
        page_wait(page, "(s) => document.querySelector(s + ' .ex-panel').dataset.checked === 'true'", SLIDE, 60,
                  lambda: f"the check of the right D (verdict: {page.inner_text(SLIDE + ' .ex-verdict')!r})")
        verdict = page.inner_text(f"{SLIDE} .ex-verdict")
        assert verdict.startswith("PASS") and "tolerance 0.01" in verdict, verdict
        assert len(page.query_selector_all(f"{SLIDE} .ex-report li.pass")) == 4
        page.screenshot(path=str(ROOT / "build" / "e2e" / "exercise.png"))
        assert problems == [], problems


def test_a_d_typed_into_the_editor_and_compiled_with_ctrl_enter_is_drawn():
    """The starting code's D = 0 draws a dark ball (the D view); GGX's D typed in its place and
    Ctrl+Enter, with the editor keeping focus and the deck its slide, draws the highlight."""
    with served() as url, browser() as b:
        page, problems = open_exercise(b, url)
        demo_at_rest(page, DEMO, 90)
        assert page.evaluate(f"window.__pbrTest.demos.get('{DEMO}').params.view") == "D"
        before = ball_peak(page)
        assert before < 60, f"the starting code (D = 0) draws a highlight (green up to {before})"
        digest = page.evaluate(f"{PANE}.digest")
        n = text(page).split("\n").index(STARTING_D) + 1
        # the pointer in the editor, the starting D's 0.0 selected, then typed over key by key
        page.click(f"{SLIDE} .cm-content")
        page.evaluate(f"(n) => {{ const v = {PANE}.view, l = v.state.doc.line(n), at = l.from + l.text.indexOf('0.0');"
                      " v.dispatch({ selection: { anchor: at, head: at + 3 } }); }", n)
        ggx = "alpha * alpha / (PI * pow(NdotH * NdotH * (alpha * alpha - 1.0) + 1.0, 2.0))"
        page.keyboard.type(ggx)  # each ( closes itself (closeBrackets), each ) typed steps over it
        assert text(page).split("\n")[n - 1] == STARTING_D.replace("0.0", ggx)
        lines = text(page).count("\n")
        page.keyboard.press("Control+Enter")
        page_wait(page, f"(d) => {PANE}.digest !== null && {PANE}.digest !== d", digest, 60,
                  lambda: f"the typed D compiled (status: {status(page)!r})")
        assert text(page).count("\n") == lines, "Ctrl+Enter also inserted a line"
        assert page.evaluate(f"{PANE}.view.hasFocus") and page.evaluate("Reveal.getCurrentSlide().id") == DEMO
        demo_at_rest(page, DEMO, 90)
        after = ball_peak(page)
        assert after > 100, f"the typed D draws no highlight (green up to {after}; {before} before)"
        assert problems == [], problems
