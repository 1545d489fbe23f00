"""The web app in-process: pages, assets, and the WebSocket protocol with good and bad messages."""
from __future__ import annotations

import io
import json
import os
import re
import signal
import struct

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image
from waiting import wait_for

from lecture.deck.slides import load_deck
from lecture.serve.app import create_app
from lecture.serve.session import MAX_MESSAGE

DEMO = "ggx"


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(render_workers=1)) as c:
        yield c


def frame(ws):
    """The next binary frame: (header, RGB array)."""
    while True:
        m = ws.receive()
        if m.get("bytes") is not None:
            data = m["bytes"]
            n = struct.unpack("<I", data[:4])[0]
            header = json.loads(data[4:4 + n])
            return header, np.asarray(Image.open(io.BytesIO(data[4 + n:])).convert("RGB"))
        msg = json.loads(m["text"])
        if msg["type"] == "error":
            raise AssertionError(msg["message"])


def text(ws):
    return json.loads(ws.receive_text())


def test_page_has_every_slide_and_no_external_urls(client):
    r = client.get("/")
    assert r.status_code == 200
    for s in load_deck():
        assert f'id="{s.id}"' in r.text
    assert "http://" not in r.text and "https://" not in r.text  # offline: nothing from a CDN
    for asset in ("/vendor/reveal.js/reveal.js", "/vendor/reveal.js/plugin/notes.js", "/vendor/katex/katex.min.js",
                  "/vendor/katex/katex.min.css", "/static/deck/main.js", "/static/lib/plot.js", "/static/css/deck.css"):
        assert client.get(asset).status_code == 200, asset
    # the exercise's editor: CodeMirror bundled into one ES module at set-up, a module script's MIME type
    cm = client.get("/vendor/codemirror/codemirror.js")
    assert cm.status_code == 200 and "javascript" in cm.headers["content-type"], (cm.status_code, cm.headers)
    assert re.search(r"export\s*\{[^}]*\bEditorView\b", cm.text), "no EditorView among the bundle's exports"


def test_slide_images_load_when_shown_and_modules_are_kept_a_minute(client):
    """The title's stills and the inputs' texture maps must not compete with the first frame:
    every image in a slide's text is loading=lazy (the print view turns them eager); the page's
    modules may be kept by the browser for a minute, the pinned libraries for a day."""
    import re
    page = client.get("/").text
    imgs = re.findall(r"<img\b[^>]*>", page)
    assert len(imgs) >= 8 and all('loading="lazy"' in i for i in imgs), [i for i in imgs if "lazy" not in i][:3]
    assert client.get("/static/demo/demo.js").headers["cache-control"] == "public, max-age=60"
    assert client.get("/vendor/uplot/uPlot.iife.min.js").headers["cache-control"] == "public, max-age=86400"


def test_theme_fonts_are_files_the_page_preloads(client):
    """reveal.js's theme is served without its 575 kB of base64 fonts: each face it declares is a
    file (cached for good: its name is its content's hash), and the page preloads the faces a slide
    needs at its first layout (upright, italic, semibold)."""
    import re
    css = client.get("/vendor/reveal.js/theme/black.css")
    assert css.status_code == 200 and css.headers["content-type"].startswith("text/css")
    assert "base64" not in css.text and len(css.text) < 20000
    faces = re.findall(r"@font-face\{[^}]*url\((/vendor/theme-fonts/[\w.]+)\)[^}]*font-weight:(\d+);font-style:(\w+)",
                       css.text)
    assert len(faces) == 4, faces
    for url, weight, style in faces:
        r = client.get(url)
        assert r.status_code == 200 and r.headers["content-type"] == "font/woff" and r.content[:4] == b"wOFF", url
        assert "immutable" in r.headers["cache-control"]
    page = client.get("/").text
    preloaded = set(re.findall(r'<link rel="preload" as="font" type="font/woff" href="([^"]+)" crossorigin>', page))
    assert preloaded == {u for u, w, st in faces if w == "400" or st == "normal"}
    assert client.get("/vendor/theme-fonts/nope.woff").status_code == 404


def test_page_preloads_the_modules_its_entry_imports():
    """Every module the page's entry (deck/main.js) loads, and no other (the static copy's entry
    and the classroom's are not the page's); the early socket's modules before its boot."""
    import posixpath
    import re

    from lecture.serve.assets import WEB
    from lecture.serve.page import render_page
    page = render_page()
    pre = re.findall(r'<link rel="modulepreload" href="/static/([\w./-]+)">', page)
    assert {"deck/main.js", "demo/demo.js", "deck/transport.js", "demo/plotpanes.js", "demo/frames.js",
            "lib/plot.js"} <= set(pre)
    assert not {"modes/static-entry.js", "modes/static-source.js", "modes/classroom.js",
                "modes/classroom-entry.js"} & set(pre)
    for name in pre:  # and what each imports is preloaded too
        for dep in re.findall(r'^\s*import\b[^;"]*?(?:from\s+)?"(\.\.?/[\w./-]+\.js)"', (WEB / name).read_text(), re.M):
            assert posixpath.normpath(posixpath.join(posixpath.dirname(name), dep)) in pre, (name, dep)
    boot = page.index('<script type="module" async>')
    for name in ("deck/boot.js", "deck/url.js"):
        assert page.index(f'href="/static/{name}"') < boot, name
    assert page.index('id="pbr-page"') < boot  # the boot reads the page's data


def test_one_page_template_for_every_mode():
    """render_page's modes: the served page boots its socket and loads its entry module from
    /static/; the classroom page its own entry and stylesheet; the static copy relative paths, the
    bundle, no socket and no module. Every mode hands the modules its data in one JSON element."""
    import re

    from lecture.serve.page import PAGE_DATA_ID, render_page
    pages = {mode: render_page(mode, static={"version": "x", "steps": 3, "data": "data/", "demos": ["ggx"]})
             for mode in ("server", "classroom", "static")}

    def data(page):
        m = re.search(f'<script type="application/json" id="{PAGE_DATA_ID}">(.*?)</script>', page, re.S)
        return json.loads(m.group(1))
    ids = [s.id for s in load_deck() if s.demo is not None]
    for mode, page in pages.items():
        d = data(page)
        assert d["demos"] == ids and d["abConventions"]["params"], mode
        assert "window.__pbr" not in page, mode  # no globals: the modules read the JSON element
    assert data(pages["server"])["assetBase"] == "/" and "reveal" not in data(pages["server"])
    assert data(pages["classroom"])["reveal"] == {"scrollActivationWidth": None}
    assert data(pages["static"])["static"]["demos"] == ["ggx"] and data(pages["static"])["assetBase"] == ""
    server, classroom, static = pages["server"], pages["classroom"], pages["static"]
    assert '<script type="module" src="/static/deck/main.js"></script>' in server and "pbr-boot" in server
    assert "classroom" not in re.sub(r"<section.*</section>", "", server, flags=re.S)
    assert '<script type="module" src="/static/modes/classroom-entry.js"></script>' in classroom
    assert '<link rel="stylesheet" href="/static/css/classroom.css">' in classroom and "pbrPresenterToken" in classroom
    for page in (server, classroom):
        assert '<link rel="stylesheet" href="/static/css/ab.css">' in page and "print.css" not in page
    assert '<link rel="stylesheet" href="/static/css/print.css">' in render_page("server", print_view=True)
    assert '<link rel="stylesheet" href="static/css/print.css">' in static  # a file: ?print-pdf is not known
    assert '<html lang="en" class="pbr-static">' in static and '<script src="static/deck.bundle.js"></script>' in static
    assert 'type="module"' not in static and "pbr-boot" not in static and 'rel="preload"' not in static
    assert '<link rel="stylesheet" href="static/css/static.css">' in static and "static/css/ab.css" not in static
    assert not re.search(r'(?:src|href)="/',
                         re.sub(r"<section.*</section>", "", static, flags=re.S)), "relative paths only"
    # a slide's image sources go through image_src (the static copy's files)
    mapped = render_page("static", static={}, image_src=lambda src: "files/" + src.rsplit("/", 1)[-1])
    assert 'src="files/metallicity.jpg?' in mapped and 'src="/api/still/' not in mapped


def test_static_files_are_answered_from_memory_and_follow_edits(tmp_path):
    """Files come from memory, with the same validators as from disk (304 on a matching ETag, a
    range still answered from the file), and an edited file is served as it is now."""
    from starlette.applications import Starlette
    from starlette.routing import Mount

    from lecture.serve.assets import CachedStaticFiles
    (tmp_path / "a.js").write_text("one")
    app = Starlette(routes=[Mount("/s", CachedStaticFiles(directory=tmp_path, max_age=60))])
    with TestClient(app) as c:
        r = c.get("/s/a.js")
        assert r.status_code == 200 and r.text == "one" and r.headers["cache-control"] == "public, max-age=60"
        assert c.get("/s/a.js", headers={"If-None-Match": r.headers["etag"]}).status_code == 304
        part = c.get("/s/a.js", headers={"Range": "bytes=1-2"})
        assert part.status_code == 206 and part.text == "ne"
        (tmp_path / "a.js").write_text("two, edited")
        r2 = c.get("/s/a.js")
        assert r2.text == "two, edited" and r2.headers["etag"] != r.headers["etag"]
        assert int(r2.headers["content-length"]) == len("two, edited")
        assert c.get("/s/missing.js").status_code == 404 and c.get("/s/../x").status_code == 404


def test_deck_api_declares_the_demos(client):
    deck = client.get("/api/deck").json()
    ggx = next(s for s in deck if s["id"] == DEMO)
    names = [p["name"] for p in ggx["demo"]["params"]]
    assert "roughness" in names
    rough = next(p for p in ggx["demo"]["params"] if p["name"] == "roughness")
    assert rough["min"] == 0 and rough["max"] == 1 and rough["help"]


def test_frame_over_websocket(client):
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "frame", "view": DEMO, "seq": 1, "size": 128, "params": {"roughness": 0.2}}))
        h, img = frame(ws)
        assert h["view"] == DEMO and h["seq"] == 1 and h["size"] == 128
        assert img.shape == (128, 128, 3) and img.std() > 5
        ws.send_text(json.dumps({"view": DEMO, "seq": 2, "size": 128, "params": {"roughness": 0.9}}))
        h2, img2 = frame(ws)
        assert h2["seq"] == 2 and np.abs(img2.astype(int) - img).mean() > 0.5  # the slider changed the frame


def test_latest_wins(client):
    with client.websocket_connect("/ws") as ws:
        for i in range(1, 61):
            ws.send_text(json.dumps({"view": DEMO, "seq": i, "size": 256, "params": {"roughness": i / 60}}))
        seqs = []
        while not seqs or seqs[-1] != 60:
            seqs.append(frame(ws)[0]["seq"])
        assert seqs == sorted(seqs) and seqs[-1] == 60
        assert len(seqs) < 40, f"{len(seqs)} of 60 requests rendered: stale requests were not dropped"


BAD = [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "JSON object"),
    (json.dumps({"view": "nope", "seq": 1}), "unknown view"),
    (json.dumps({"view": 3, "seq": 1}), "view must be a string"),
    (json.dumps({"view": DEMO, "seq": 1, "params": {"shininess": 2}}), "shininess"),
    (json.dumps({"view": DEMO, "seq": 1, "params": {"roughness": 7}}),
     "roughness=7 is out of range: allowed a number from 0 to 1"),
    ('{"view": "ggx", "seq": 1, "params": {"roughness": NaN}}', "roughness=nan is not finite"),
    (json.dumps({"view": DEMO, "seq": 1, "params": {"roughness": "rough"}}), "roughness=rough is not a number"),
    (json.dumps({"view": DEMO, "seq": 1, "params": {"view": "tangent_normal"}}), "not offered here"),
    (json.dumps({"view": DEMO, "seq": 1, "params": [1]}), "params must be an object"),
    (json.dumps({"view": DEMO, "seq": "x"}), "seq"),
    (json.dumps({"view": DEMO, "seq": 1, "size": 100000}), "size=100000"),
    (json.dumps({"type": "teleport", "view": DEMO, "seq": 1}), "type="),
    (json.dumps({"view": DEMO, "seq": 1, "draft": "yes"}), "draft='yes' is not allowed: true or false"),
    (json.dumps({"type": "probe", "view": DEMO, "seq": 1, "size": 64, "x": 64, "y": 0}), "x=64"),
    (json.dumps({"view": DEMO, "seq": 1, "pad": "x" * (MAX_MESSAGE + 10)}), "too large"),
]


def test_bad_messages_get_clear_errors_and_the_socket_lives(client):
    with client.websocket_connect("/ws") as ws, client.websocket_connect("/ws") as other:
        for raw, words in BAD:
            ws.send_text(raw)
            err = text(ws)
            assert err["type"] == "error" and words in err["message"], (raw[:60], err)
        ws.send_bytes(b"\x00\x01")
        assert "binary" in text(ws)["message"]
        # an error names whose frame it was (a pane's frames have seq numbers of their own)
        ws.send_text(json.dumps({"type": "frame", "view": DEMO, "seq": 7, "slot": "compare",
                                 "params": {"roughness": 9}}))
        err = text(ws)
        assert (err["request_type"], err["seq"], err["slot"]) == ("frame", 7, "compare"), err
        # the same socket still serves, and so does another page's
        for sock in (ws, other):
            sock.send_text(json.dumps({"view": DEMO, "seq": 99, "size": 64, "params": {}}))
            assert frame(sock)[0]["seq"] == 99


def test_probe_over_websocket_matches_the_cli_reference(client):
    from lecture.deck.slides import demo_of
    from lecture.model import scene
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "probe", "view": DEMO, "seq": 5, "size": 128, "x": 80, "y": 40,
                                 "params": {"roughness": 0.4}}))
        p = text(ws)
    assert p["type"] == "probe" and p["seq"] == 5 and p["on_surface"], p
    P = demo_of(DEMO).validate({"roughness": 0.4})
    n, _ = scene.sphere_pixels(128)
    t, Lo = scene.shade(n[40, 80][None], n[40, 80][None], P)
    assert p["D"] == pytest.approx(float(t.D[0]), rel=1e-3)
    assert p["L_o"] == pytest.approx(list(Lo[0]), rel=1e-3)


def test_plot_data_over_websocket(client):
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "plot", "view": DEMO, "seq": 3, "plot": "curve_D",
                                 "params": {"roughness": 1.0}}))
        m = text(ws)
    assert m["type"] == "plot" and m["plot"] == "curve_D"
    y = np.array(m["data"]["series"][0]["y"], float)
    assert np.allclose(y, 1 / np.pi, rtol=1e-6)  # alpha = 1: D is flat


def test_killed_render_worker_is_replaced(client):
    pool = client.app.state.render_pool
    pid = pool.warm()[0]
    os.kill(pid, signal.SIGKILL)

    def dead():
        try:  # gone, or a zombie not yet reaped
            return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z"
        except OSError:
            return True
    wait_for(dead, 10, f"the killed render worker {pid} dead")  # the next job cannot reach it
    with client.websocket_connect("/ws") as ws:  # parameters not rendered before: not from the cache
        ws.send_text(json.dumps({"view": DEMO, "seq": 1, "size": 64, "params": {"roughness": 0.123}}))
        h, img = frame(ws)
    assert h["seq"] == 1 and img.std() > 3
    assert pool.restarts >= 1
    assert pool.warm()[0] != pid


def test_http_still_and_export_validate(client):
    r = client.get(f"/api/still/{DEMO}.jpg", params={"roughness": 0.3, "size": 128})
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    assert np.asarray(Image.open(io.BytesIO(r.content))).std() > 5
    r = client.get(f"/api/still/{DEMO}.jpg", params={"roughness": 3})
    assert r.status_code == 400 and "roughness=3" in r.json()["detail"]
    assert client.get("/api/still/nope.jpg").status_code == 400


def test_textures(client):
    for name in ("albedo", "roughness", "metalness", "normal"):
        r = client.get(f"/api/texture/{name}.png", params={"size": 64})
        assert r.status_code == 200
        img = np.asarray(Image.open(io.BytesIO(r.content)))
        assert img.shape[:2] == (64, 64) and img.std() > 1, name
    assert client.get("/api/texture/nope.png").status_code == 404
