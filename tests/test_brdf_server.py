"""A BRDF of one's own over the page's socket (lecture.serve.session): parsed in the server process,
compiled in a render worker, its compile errors sent back with their lines, its frames its own
socket's; a shader that never ends is stopped by the frame deadline, its worker replaced, and
another socket's frames go on meanwhile. Nothing it holds reaches a file."""
from __future__ import annotations

import io
import json
import struct
import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image
from waiting import receive, wait_for

from lecture.model import brdffile
from lecture.serve.app import create_app
from lecture.serve.session import BRDF_WAIT_S, LIVE_DEADLINE_S, USER_IBL_SIZE

EXERCISE = "your-shader"
OTHER = "ggx"


def brdf_text(body: str, params: str = "float roughness 0 1 .5\nfloat gain 0 4 1") -> str:
    return f"analytic\n::begin parameters\n{params}\n::end parameters\n::begin shader\n{body}\n::end shader\n"


LAMBERT = brdf_text("const float PI = 3.14159265;\n"
                    "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain / PI); }")
BAD = brdf_text("vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {\n"
                "    float q = gain * 2.0;\n"
                "    return vec3(q + undefined_name);\n"
                "}")
BAD_LINE = BAD.split("\n").index("    return vec3(q + undefined_name);") + 1  # 9
# A shader that never ends, in practice. llvmpipe ends every loop after 65535 iterations (gallivm's
# loop limiter) and LLVM may drop a loop with no effect, so a true endless loop ends there: this one
# does 100 dependent steps an iteration (a few seconds a 32 px frame on llvmpipe, the loop cut
# short) and 2e9 iterations where loops run to their end (hours on any GPU).
ENDLESS = brdf_text("#define STEP x = fract(x * 1.37 + 0.1);\n"
                    "#define STEP10 STEP STEP STEP STEP STEP STEP STEP STEP STEP STEP\n"
                    "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {\n"
                    "    float x = gain;\n"
                    "    for (int i = 0; i < 2000000000; i++) { STEP10 STEP10 STEP10 STEP10 STEP10 STEP10 STEP10 "
                    "STEP10 STEP10 STEP10 }\n"
                    "    return vec3(x);\n"
                    "}")


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(render_workers=2, spares=1)) as c:
        wait_for(lambda: c.get("/healthz").json()["warm"], 300, "every worker and spare started")
        yield c


def next_message(ws, timeout=60.0, what="a reply"):
    """(header, payload) of the next message: a binary frame's JSON header and decoded image, or a
    text message and None."""
    m = receive(ws, timeout, what)
    if m.get("bytes") is not None:
        data = m["bytes"]
        n = struct.unpack("<I", data[:4])[0]
        return json.loads(data[4:4 + n]), np.asarray(Image.open(io.BytesIO(data[4 + n:])).convert("RGB"))
    return json.loads(m["text"]), None


def reply_of(ws, kind, timeout=60.0):
    while True:
        h, payload = next_message(ws, timeout, f"a {kind} reply")
        if h["type"] == kind:
            return h, payload
        if h["type"] == "error":
            raise AssertionError(h["message"])


def send_brdf(ws, source, seq=1):
    ws.send_text(json.dumps({"type": "brdf", "view": EXERCISE, "seq": seq, "source": source}))
    return reply_of(ws, "brdf")[0]


def test_a_brdf_compiles_in_a_worker_and_its_frames_are_its_own(client):
    with client.websocket_connect("/ws") as ws:
        r = send_brdf(ws, LAMBERT)
        assert r["ok"] is True, r
        assert r["digest"] == brdffile.parse(LAMBERT).digest and r["compile_ms"] > 0
        assert [p["name"] for p in r["params"]] == ["brdf_gain"] and r["bound"] == ["roughness"]
        frames = {}
        for seq, gain in ((1, 1.0), (2, 3.0)):
            ws.send_text(json.dumps({"type": "frame", "view": EXERCISE, "seq": seq, "size": 64, "brdf": r["digest"],
                                     "params": {"view": "full", "brdf_gain": gain, "tonemap": "none",
                                                "encoding": "none", "light_intensity": 20}}))
            h, img = reply_of(ws, "frame")
            assert h["seq"] == seq
            frames[gain] = img.astype(float)
        # the gain is the BRDF's own uniform: three times the gain, three times the (unclipped) radiance
        lit = (frames[1.0][..., 0] > 45) & (frames[3.0][..., 0] < 250)  # brighter than the background (28)
        assert lit.sum() > 100
        ratio = frames[3.0][lit].sum(-1) / frames[1.0][lit].sum(-1)  # linear display (no tone map, no encoding)
        assert abs(np.median(ratio) - 3.0) < 0.1, np.median(ratio)
        # a digest this socket did not send is refused; so is a BRDF on a demo without an exercise
        ws.send_text(json.dumps({"type": "frame", "view": EXERCISE, "seq": 3, "brdf": "0" * 64, "params": {}}))
        h, _ = next_message(ws)
        assert h["type"] == "error" and "names no BRDF this page sent" in h["message"]
        ws.send_text(json.dumps({"type": "brdf", "view": OTHER, "seq": 4, "source": LAMBERT}))
        h, _ = next_message(ws)
        assert h["type"] == "error" and "takes no BRDF of your own" in h["message"]
    # another socket has none of the first one's BRDFs
    with client.websocket_connect("/ws") as other:
        other.send_text(json.dumps({"type": "frame", "view": EXERCISE, "seq": 1, "brdf": r["digest"], "params": {}}))
        h, _ = next_message(other)
        assert h["type"] == "error" and "names no BRDF this page sent" in h["message"]


def test_a_brdfs_plots_and_lobe_and_environment_over_the_socket(client):
    with client.websocket_connect("/ws") as ws:
        r = send_brdf(ws, LAMBERT)
        base = {"view": EXERCISE, "brdf": r["digest"], "params": {"brdf_gain": 2.0, "light_theta": 30}}
        # the polar plot: yours (gain / pi, flat) beside the lecture's D (the exercise's term)
        ws.send_text(json.dumps({**base, "type": "plot", "seq": 1, "plot": "polar"}))
        h, _ = reply_of(ws, "plot")
        yours, ours = h["data"]["series"]
        assert yours["label"].startswith("yours") and ours["label"] == "the lecture's D"
        y = np.array(yours["y"])
        assert np.allclose(y[np.array(h["data"]["x"]) < 89.0], 2.0 / np.pi, rtol=1e-4)
        # the directional albedo: E = gain for a Lambertian gain / pi, above 1: energy made, and said
        ws.send_text(json.dumps({**base, "type": "plot", "seq": 2, "plot": "albedo"}))
        h, _ = reply_of(ws, "plot")
        assert np.allclose(h["data"]["series"][0]["y"], 2.0, rtol=2e-3) and h["data"]["energy_made"] is True
        # the 3D lobe: its values from a render worker, drawn by the lobe worker; the readout's values are yours
        ws.send_text(json.dumps({**base, "type": "lobe", "seq": 3, "options": {"size": 128}}))
        h, img = reply_of(ws, "lobe")
        assert img.shape == (128, 128, 3) and img.std() > 5
        assert np.allclose([p[3] for p in h["pick"]], 2.0 / np.pi, rtol=1e-3)
        # the environment lights it: brighter with the sky than without
        frames = {}
        for seq, lighting in ((4, "point"), (5, "both")):
            ws.send_text(json.dumps({**base, "type": "frame", "seq": seq, "size": 64,
                                     "params": {**base["params"], "lighting": lighting, "brdf_gain": 0.5}}))
            frames[lighting] = reply_of(ws, "frame")[1].astype(float)
        assert frames["both"][24:40, 24:40].mean() > frames["point"][24:40, 24:40].mean() + 10
        # at most USER_IBL_SIZE under the environment (64 samples a pixel), any size with the point lights
        for seq, lighting, size in ((6, "ibl", USER_IBL_SIZE), (7, "point", 512)):
            ws.send_text(json.dumps({**base, "type": "frame", "seq": seq, "size": 512,
                                     "params": {**base["params"], "lighting": lighting}}))
            assert reply_of(ws, "frame")[1].shape[:2] == (size, size)
        # a plot the user's BRDF has no data for is refused by name
        ws.send_text(json.dumps({**base, "type": "plot", "seq": 8, "plot": "tone_curve"}))
        h, _ = next_message(ws)
        assert h["type"] == "error" and "not allowed here" in h["message"]


def test_a_compile_error_comes_back_with_its_line_and_the_drivers_message(client):
    with client.websocket_connect("/ws") as ws:
        r = send_brdf(ws, BAD)
        assert r["ok"] is False
        assert r["errors"][0]["line"] == BAD_LINE, r
        assert "undefined_name" in r["errors"][0]["message"] and "brdf_" not in r["message"]
        assert f"line {BAD_LINE}:" in r["message"]


@pytest.mark.parametrize("source, words", [
    (brdf_text('#include "/etc/passwd"\nvec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain); }'),
     ["#include is not allowed"]),
    (brdf_text("// " + "x" * 20000 + "\nvec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(0); }"),
     ["message of", "too large"]),
    (brdf_text("// " + "x" * 13000 + "\nvec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(0); }"),
     ["larger than 12 KiB"]),
    ("measured\n", ["first line must be 'analytic'"]),
])
def test_what_a_brdf_may_not_hold_is_refused_before_any_worker(client, source, words):
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "brdf", "view": EXERCISE, "seq": 7, "source": source}))
        h, _ = next_message(ws)
        text = h.get("message", "")
        assert h["type"] in ("brdf", "error") and h.get("ok") is not True
        for w in words:
            assert w in text, text


def test_an_endless_loop_is_stopped_by_the_deadline_and_others_are_served_meanwhile(client):
    before = client.get("/healthz").json()
    served, stop, failures = [], threading.Event(), []

    def other_page():
        """Another socket's frames of another demo, one in flight at a time, all along."""
        try:
            with client.websocket_connect("/ws") as ws:
                seq = 0
                while not stop.is_set():
                    seq += 1
                    ws.send_text(json.dumps({"type": "frame", "view": OTHER, "seq": seq, "size": 64,
                                             "params": {"roughness": 0.2 + 0.001 * (seq % 500)}}))
                    h, _ = reply_of(ws, "frame", timeout=4 * LIVE_DEADLINE_S)
                    served.append(h["seq"])
                    stop.wait(0.01)  # a page's pace (the server refuses more than 400 messages a second)
        except Exception as e:  # noqa: BLE001 - reported by the test below
            failures.append(e)

    t = threading.Thread(target=other_page, daemon=True)
    t.start()
    try:
        wait_for(lambda: len(served) >= 2 or failures, 60, "the other page's first frames")
        with client.websocket_connect("/ws") as ws:
            n0 = len(served)
            r = send_brdf(ws, ENDLESS)
            assert r["ok"] is False and "did not finish a first frame within the deadline" in r["message"], r
            during = len(served) - n0
            # the next BRDF from this socket waits; the endless one was never kept
            ws.send_text(json.dumps({"type": "brdf", "view": EXERCISE, "seq": 2, "source": LAMBERT}))
            h, _ = next_message(ws)
            assert h["type"] == "error" and "send another in" in h["message"] and BRDF_WAIT_S >= 5
        wait_for(lambda: len(served) >= n0 + during + 3 or failures, 60, "the other page's frames after the loop")
    finally:
        stop.set()
        t.join(30)
    assert not failures, failures
    after = client.get("/healthz").json()
    assert after["render_restarts"] >= before["render_restarts"] + 1  # the hung worker was replaced
    assert during >= 1  # the other page was served while the loop ran
    assert served == list(range(1, len(served) + 1))  # every frame it asked for, in order


def test_the_exercises_check_over_the_socket(client):
    """{type: brdf_check}: the slide's term and tolerance, A, B and |A - B| of the worst state as three
    JPEGs, the verdict in the header; a wrong D fails, the lecture's own passes."""
    from lecture.model.brdffile import BRDF_DIR
    with client.websocket_connect("/ws") as ws:
        for seq, (name, text, passed) in enumerate((
                ("right", (BRDF_DIR / "ggx_d.brdf").read_text(), True),
                ("wrong", (BRDF_DIR / "ggx_d.brdf").read_text().replace("float alpha = r * r;", "float alpha = r;"),
                 False)), start=1):
            r = send_brdf(ws, text, seq)
            assert r["ok"], (name, r)
            ws.send_text(json.dumps({"type": "brdf_check", "view": EXERCISE, "seq": seq, "brdf": r["digest"]}))
            m = receive(ws, 60, "the check's reply")
            data = m["bytes"]
            n = struct.unpack("<I", data[:4])[0]
            h = json.loads(data[4:4 + n])
            assert h["type"] == "brdf_check" and h["seq"] == seq
            c = h["check"]
            assert c["term"] == "D" and c["tolerance"] == 0.01 and c["passed"] is passed, c["verdict"]
            assert c["verdict"].startswith("PASS" if passed else "FAIL") and len(c["states"]) == 4
            images = []
            at = 4 + n
            for k in h["parts"]:
                images.append(np.asarray(Image.open(io.BytesIO(data[at:at + k])).convert("RGB")))
                at += k
            assert len(images) == 3 and all(i.shape == (h["size"], h["size"], 3) for i in images)
        # a check without a BRDF of this page's is refused
        ws.send_text(json.dumps({"type": "brdf_check", "view": EXERCISE, "seq": 9}))
        h, _ = next_message(ws)
        assert h["type"] == "error" and "brdf_check needs brdf" in h["message"]
