"""The static copy (lecture/export/static.py, `pbr-lecture static`): built for a few slides with a few
steps, opened from the file system in Debian's chromium with no server running. A slider scrubs
through the precomputed frames (the picture changes, a value between steps shows the nearest
step's frame), the plots follow, the page says it is precomputed, and nothing is requested from
the network. The same inputs give the same bytes. The whole deck is built in `make bench`
(static_build_s, static_mb)."""
from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest
from harness import browser
from PIL import Image
from waiting import demo_at_rest

from lecture import cli
from lecture.deck.slides import demo_of
from lecture.export import static
from lecture.model.conventions import jsonable
from lecture.serve import jobs as worker_jobs

SLIDE, STEPS = "ggx", 5


@pytest.fixture(scope="module")
def copy(tmp_path_factory):
    out = tmp_path_factory.mktemp("static") / "copy"
    assert cli.main(["static", "--out", str(out), "--only", SLIDE, "--steps", str(STEPS), "--jobs", "1"]) == 0
    return out


def data_of(out, sid):
    t = (out / "data" / f"{sid}.js").read_text()
    return json.loads(t[t.index("= {") + 2:].rstrip().rstrip(";"))


def decode(b64) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB")).astype(int)


def test_states_cover_each_slider_views_presets_and_solo_terms():
    d = demo_of("metallicity")
    states = static.demo_states(d, 5)
    sets = [s["set"] for s in states]
    assert {} in sets, "the defaults"
    for v in d.views:
        assert any(s.get("view") == v for s in sets) or v == d.views[0], f"the term {v}"
    assert {"roughness": 1.0} in sets and {"roughness": 0.0} in sets, "a slider alone, min to max"
    assert {"albedo": [0.0, 0.3, 0.2]} in sets, "a colour: each channel alone"
    for pr in d.presets:
        expect = {k: v for k, v in pr["set"].items() if v != jsonable(d.defaults())[k]}
        assert expect in sets, pr["label"]
    assert len({json.dumps(s, sort_keys=True) for s in sets}) == len(sets), "no state twice"
    assert static.slider_values(d.params["roughness"], 5) == [0.0, 0.25, 0.35, 0.5, 0.75, 1.0], "steps and the default"


def open_copy(b, copy, sid):
    """A page of the static copy at slide sid, opened from the file system once its demo painted:
    (page, the URLs it requested, its errors, the JS expression of its demo)."""
    page = b.new_page(viewport={"width": 1280, "height": 720})
    requests, problems = [], []
    page.on("request", lambda r: requests.append(r.url))
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("console", lambda m: m.type == "error" and problems.append(m.text))
    page.goto((copy / "index.html").as_uri() + f"#/{sid}")
    demo = f"window.__pbrTest.demos.get('{sid}')"
    page.wait_for_function(f"{demo} && {demo}.canvas.dataset.painted", timeout=30000)
    return page, requests, problems, demo


def test_opens_from_the_file_system_scrubs_and_makes_no_network_request(copy):
    data = data_of(copy, SLIDE)
    assert data["steps"]["roughness"] == [0.0, 0.25, 0.3, 0.5, 0.75, 1.0]
    with browser() as b:
        page, requests, problems, demo = open_copy(b, copy, SLIDE)

        def frame():
            # the frame canvas shows its bitmap as it is (bitmaprenderer): read through a 2D copy
            b64 = page.evaluate(f"""() => {{ const c = {demo}.canvas, k = document.createElement('canvas');
                k.width = c.width; k.height = c.height; const g = k.getContext('2d'); g.drawImage(c, 0, 0);
                const px = g.getImageData(0, 0, c.width, c.height).data;
                let s = ''; for (let i = 0; i < px.length; i += 8192) s += String.fromCharCode(...px.subarray(i, i +
                8192));
                return btoa(s); }}""")
            return np.frombuffer(base64.b64decode(b64), np.uint8).reshape(512, 512, 4)[..., :3].astype(int)

        def scrub(x):
            seq = page.evaluate(f"{demo}.drawnSeq")
            page.evaluate(f"""() => {{ const s = document.querySelector('#{SLIDE} input[name=roughness]');
                s.value = {x}; s.dispatchEvent(new Event('input', {{bubbles: true}})); }}""")
            page.wait_for_function(f"{demo}.drawnSeq > {seq} && {demo}.inFlight === null", timeout=10000)
            demo_at_rest(page, SLIDE)  # the resting frame after the drag frame
            return frame()

        def expected(setting):
            st = next(s for s in data["states"] if s["set"] == setting)
            return decode(data["images"][st["f"]])
        base = frame()
        assert np.abs(base - expected({})).mean() < 2.0, "the defaults' precomputed frame is on the canvas"
        assert base.std() > 5, "not a blank frame"
        moved = scrub(0.9)   # between 0.75 and 1: the nearest step is 1
        assert np.abs(moved - base).mean() > 3, "scrubbing the slider changes the picture"
        assert np.abs(moved - expected({"roughness": 1.0})).mean() < 2.0, "0.9 shows the frame of the step 1.0"
        between = scrub(0.6)  # nearest 0.5
        assert np.abs(between - expected({"roughness": 0.5})).mean() < 2.0
        page.wait_for_function(f"document.querySelector('#{SLIDE} canvas.plot-curve_D').dataset.seq", timeout=10000)
        note = page.inner_text(f"#{SLIDE} .static-note")
        assert "Precomputed" in note and f"{STEPS} steps" in note and "nearest" in note
        # the speaker view's previews and the formulas work offline too
        page.wait_for_function("document.querySelectorAll('.math:not([data-done])').length === 0", timeout=20000)
        page.close()
    assert not problems, problems
    outside = [u for u in requests if not u.startswith(("file:", "data:", "blob:"))]
    assert not outside, f"network requests from the static copy: {outside}"
    assert any(u.endswith(f"data/{SLIDE}.js") for u in requests), "the slide's data script was loaded"


def test_same_inputs_give_identical_bytes(tmp_path):
    """Byte-identical on a rerun, with a different number of processes (results come back in
    another order): a slide with a comparison and a plot, and the title's stills."""
    for run, jobs in (("a", 1), ("b", 2)):
        static.build(tmp_path / run, ["tonemap"], 3, jobs=jobs, progress=False)
    a = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    b = sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*") if p.is_file())
    assert a == b and any(str(p).startswith("stills/") for p in a)
    for rel in a:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), f"{rel} differs on a rerun"


def test_bad_arguments_are_named(capsys):
    assert cli.main(["static", "--only", "no-such-slide", "--out", "/tmp/x-never"]) == 2
    assert "--only no-such-slide: unknown slide id" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["static", "--steps", "1"])
    assert "--steps 1 is out of range: allowed 2 to 101" in capsys.readouterr().err


def test_plot_data_shares_repeated_parts_and_resolves_back():
    """share(): a long sub-value that occurs in several states is stored once and referenced;
    resolving the references gives the values back exactly; short or unique parts stay inline."""
    curve = [round(0.001 * i, 5) for i in range(200)]           # long (> SHARED_MIN characters)
    values = [{"curve_D": {"x": curve, "series": [{"y": [float(i), 2.5], "label": "D"}]}} for i in range(3)]
    values.append({"curve_D": {"x": [1.0, 2.0], "series": []}})
    out, table = static.share(values)
    assert out[0]["curve_D"]["x"] == {"$ref": 0} == out[2]["curve_D"]["x"] and len(table) == 1
    assert out[3]["curve_D"]["x"] == [1.0, 2.0] and out[1]["curve_D"]["series"][0]["y"] == [1.0, 2.5]

    def resolve(o):
        if isinstance(o, dict):
            return resolve(table[o["$ref"]]) if set(o) == {"$ref"} else {k: resolve(v) for k, v in o.items()}
        return [resolve(v) for v in o] if isinstance(o, list) else o
    assert [resolve(v) for v in out] == values
    memo = {}
    assert static._texts(values[0], memo) == json.dumps(values[0], sort_keys=True)
    assert worker_jobs.rounded({"a": [0.123456789, float("nan"), 3], "b": (1.0000049,)}) == {"a": [0.12346, None, 3],
                                                                                             "b": [1.0]}


def test_the_closing_slide_has_no_exercise_without_a_server(tmp_path):
    """No server compiles a BRDF in the static copy: the closing slide keeps its demo without the
    exercise's "Your BRDF" toggle, and the copy neither carries nor asks for the editor (CodeMirror)."""
    out, sid = tmp_path / "copy", "your-shader"
    assert cli.main(["static", "--out", str(out), "--only", sid, "--steps", "2", "--jobs", "1"]) == 0
    assert not (out / "vendor" / "codemirror").exists()
    with browser() as b:
        page, requests, problems, demo = open_copy(b, out, sid)
        assert page.evaluate(f"{demo}.exercise") is None
        assert page.locator(f"#{sid} .ex-toggle, #{sid} .ex-panel, #{sid} .cm-editor").count() == 0
        assert page.locator(f"#{sid} .tools button").count() > 0, "the demo's own tools are there"
        page.close()
    assert not problems, problems
    assert not [u for u in requests if "codemirror" in u], requests
