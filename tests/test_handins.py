"""Hand-ins in classroom mode, in process: a student's page hands in its exercise's BRDF, the
presenter sees it (labelled "hand-in N", checked by the server) and shows it to the room, whose
pushed frames are then drawn with it; what is refused and why; a shown BRDF that hangs is taken off
the room and the room goes on. The store's hand-ins in process and in Redis (Debian's redis-server)."""
from __future__ import annotations

import asyncio
import contextlib
import io
import json
import shutil
import subprocess
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from harness import free_port
from PIL import Image
from test_brdf_check import LEARNOPENGL_D
from test_brdf_server import ENDLESS, brdf_text
from waiting import receive, wait_for

from lecture.classroom import room as room_module
from lecture.classroom.room import Room
from lecture.classroom.state import MAX_HANDINS
from lecture.classroom.store import LocalClassroomStore, RedisClassroomStore
from lecture.model.brdffile import MAX_EDITOR_BYTES
from lecture.serve.app import create_app
from lecture.serve.net import unpack_reply

TOKEN = "handin-token-for-tests-only"
VIEW = "your-shader"
SLIDE = {"id": VIEW, "h": 30, "v": 0, "f": -1}
# a constant white f_r: a ball far brighter than the lecture's
WHITE = brdf_text("vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain); }")
# fine at its defaults (so its check ends), a loop that does not end once `slow` is on
SLOW = brdf_text("#define STEP x = fract(x * 1.37 + 0.1);\n"
                 "#define STEP10 STEP STEP STEP STEP STEP STEP STEP STEP STEP STEP\n"
                 "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {\n"
                 "    float x = gain;\n"
                 "    int n = slow ? 2000000000 : 1;\n"
                 "    for (int i = 0; i < n; i++) { STEP10 STEP10 STEP10 STEP10 STEP10 STEP10 STEP10 "
                 "STEP10 STEP10 STEP10 }\n"
                 "    return vec3(x);\n"
                 "}", params="float roughness 0 1 .5\nfloat gain 0 4 1\nbool slow 0")


@pytest.fixture(scope="module")
def client():
    room = Room(TOKEN, "http://10.1.2.3:8000/")
    with TestClient(create_app(render_workers=1, spares=1, classroom=room)) as c:
        wait_for(lambda: c.get("/healthz").json()["warm"], 300, "the render worker and its spare started")
        yield c


@pytest.fixture(autouse=True)
def quick_handins(monkeypatch):
    monkeypatch.setattr(room_module, "HANDIN_EVERY_S", 0.3)


def recv(ws, kind, timeout=60.0, where=None):
    """The next text message of this type (pushed frames and other texts skipped); with ``where``,
    the next one for which where(msg) holds."""
    deadline = time.monotonic() + timeout
    while True:
        m = receive(ws, max(0.0, deadline - time.monotonic()), f"a {kind} message")
        if m.get("text") is None:
            continue
        msg = json.loads(m["text"])
        if msg["type"] == kind and (where is None or where(msg)):
            return msg


def frame(ws, where=lambda h: True, timeout=90.0):
    """The next pushed frame for which where(header) holds: (header, RGB pixels)."""
    deadline = time.monotonic() + timeout
    while True:
        m = receive(ws, max(0.0, deadline - time.monotonic()), "a pushed frame")
        if m.get("bytes") is not None:
            h, data = unpack_reply(m["bytes"])
            if where(h):
                return h, np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(float)


@contextlib.contextmanager
def sockets(client):
    """A presenter, a follower that takes pushed frames, and a student's socket."""
    with client.websocket_connect("/classroom/ws") as p, client.websocket_connect("/classroom/ws") as f, \
            client.websocket_connect("/classroom/ws") as s:
        p.send_text(json.dumps({"type": "hello", "token": TOKEN}))
        assert recv(p, "hello")["role"] == "presenter"
        f.send_text(json.dumps({"type": "frames", "size": 64}))
        yield p, f, s


def hand_in(ws, source, view=VIEW):
    time.sleep(0.35)  # the per-socket limit (0.3 s in these tests)
    ws.send_text(json.dumps({"type": "handin", "view": view, "source": source}))
    while True:
        m = receive(ws, 30, "the hand-in's answer")
        msg = json.loads(m["text"]) if m.get("text") is not None else {"type": "frame"}
        if msg["type"] in ("handin", "error"):
            return msg


def checked(p, n):
    """The presenter's list once hand-in n has its check's outcome."""
    return recv(p, "handins", 120, lambda m: any(e["n"] == n and e["status"] != "checking" for e in m["items"]))


def test_a_handin_is_listed_for_the_presenter_and_shown_to_the_room(client):
    with sockets(client) as (p, f, s):
        r = hand_in(s, WHITE)
        assert r["type"] == "handin" and r["ok"] and r["label"] == f"hand-in {r['n']}", r
        items = checked(p, r["n"])["items"]
        e = next(e for e in items if e["n"] == r["n"])
        # labelled without anything of the student's: a number, the time, the check's outcome
        assert set(e) == {"n", "label", "view", "source", "digest", "bytes", "t", "status", "verdict", "message"}
        assert e["source"] == WHITE and e["status"] == "failed" and e["verdict"].startswith("FAIL")
        assert abs(e["t"] - time.time()) < 120
        good = hand_in(s, LEARNOPENGL_D)
        assert next(x for x in checked(p, good["n"])["items"] if x["n"] == good["n"])["status"] == "passed"
        # the room on the exercise's slide: its frames with the lecture's f_r first
        p.send_text(json.dumps({"type": "update", "seq": 1, "slide": SLIDE,
                                "demos": {VIEW: {"params": {"view": "full", "roughness": 0.4}}}}))
        _, lecture = frame(f, lambda h: h["seq"] == 1 and "handin" not in h and not h["draft"])
        # shown: the follower gets its text, and its frames are drawn with it, with its own values
        p.send_text(json.dumps({"type": "show", "n": r["n"], "params": {"brdf_gain": 0.8}}))
        st = recv(f, "state", where=lambda m: "shown" in m)
        assert st["shown"]["handin"]["source"] == WHITE and st["shown"]["handin"]["params"]["brdf_gain"] == 0.8
        assert st["shown"]["handin"]["label"] == r["label"]
        h, shown = frame(f, lambda h: h.get("handin") == r["n"])
        assert np.abs(shown - lecture).mean() > 10, "the ball did not change with the shown BRDF"
        assert shown.mean() > lecture.mean() + 10
        assert recv(p, "handins", where=lambda m: m["shown"] == r["n"])["shown_params"]["brdf_gain"] == 0.8
        # its own values: another gain, another ball
        p.send_text(json.dumps({"type": "show", "n": r["n"], "params": {"brdf_gain": 0.1}}))
        _, dim = frame(f, lambda h: h.get("handin") == r["n"] and h["version"] > st["version"])
        assert dim.mean() < shown.mean() - 10
        # a student cannot show one, nor a bad value
        s.send_text(json.dumps({"type": "show", "n": r["n"]}))
        assert recv(s, "error")["refused"] is True
        p.send_text(json.dumps({"type": "show", "n": r["n"], "params": {"brdf_gain": 9}}))
        assert "brdf_gain" in recv(p, "error")["message"]
        p.send_text(json.dumps({"type": "show", "n": r["n"], "params": {"roughness": 0.2}}))
        assert "unknown parameter 'roughness'" in recv(p, "error")["message"]
        p.send_text(json.dumps({"type": "show", "n": 10 ** 6}))
        assert f"keeps its last {MAX_HANDINS}" in recv(p, "error")["message"]
        # stopped: the lecture's f_r again
        p.send_text(json.dumps({"type": "show", "n": None}))
        assert recv(f, "state", where=lambda m: "shown" in m)["shown"]["handin"] is None
        p.send_text(json.dumps({"type": "update", "seq": 2, "demos": {VIEW: {"params": {"view": "full",
                                                                                      "roughness": 0.4}}}}))
        h, again = frame(f, lambda h: h["seq"] == 2 and not h["draft"])
        assert "handin" not in h and np.abs(again - lecture).mean() < 1


def test_refused_handins_name_what_is_wrong(client):
    with sockets(client) as (p, f, s):
        bad = LEARNOPENGL_D.replace("float roughness 0 1 0.5", "float roughness 0 1 7")
        r = hand_in(s, bad)
        assert r["type"] == "error" and r["request_type"] == "handin", r
        assert r["errors"][0]["line"] == 3 and "outside min 0 to max 1" in r["message"], r
        r = hand_in(s, LEARNOPENGL_D + "#" * MAX_EDITOR_BYTES)
        assert f"at most {MAX_EDITOR_BYTES} bytes" in r["message"], r
        r = hand_in(s, WHITE, view="ggx")
        assert "exercise's demo" in r["message"] and VIEW in r["message"], r
        # one socket, one hand-in per HANDIN_EVERY_S
        assert hand_in(s, WHITE)["type"] == "handin"
        s.send_text(json.dumps({"type": "handin", "view": VIEW, "source": WHITE}))
        r = recv(s, "error")
        assert "at most one every 0.3 s" in r["message"], r
        # another socket is not held up by it
        assert hand_in(f, WHITE)["type"] == "handin"


def test_a_handin_that_does_not_compile_or_hangs_is_marked_and_cannot_be_shown(client):
    with sockets(client) as (p, f, s):
        r = hand_in(s, WHITE.replace("vec3(gain)", "vec3(gain + nothing)"))
        e = next(e for e in checked(p, r["n"])["items"] if e["n"] == r["n"])
        assert e["status"] == "broken" and "does not compile" in e["message"] and "nothing" in e["message"], e
        p.send_text(json.dumps({"type": "show", "n": r["n"]}))
        assert "cannot be shown" in recv(p, "error")["message"]
        # one whose check does not end: its worker is replaced, it is marked, the room goes on
        r = hand_in(s, ENDLESS)
        e = next(e for e in checked(p, r["n"])["items"] if e["n"] == r["n"])
        assert e["status"] == "broken" and "deadline" in e["message"], e
        p.send_text(json.dumps({"type": "update", "seq": 3, "slide": SLIDE,
                                "demos": {VIEW: {"params": {"view": "full", "roughness": 0.45}}}}))
        assert "handin" not in frame(f, lambda h: h["seq"] == 3, timeout=120)[0]


def test_a_shown_handin_that_hangs_is_taken_off_and_the_room_goes_on(client):
    with sockets(client) as (p, f, s):
        r = hand_in(s, SLOW)
        assert next(e for e in checked(p, r["n"])["items"] if e["n"] == r["n"])["status"] != "broken"
        p.send_text(json.dumps({"type": "update", "seq": 5, "slide": SLIDE,
                                "demos": {VIEW: {"params": {"view": "full", "roughness": 0.5}}}}))
        frame(f, lambda h: h["seq"] == 5)
        p.send_text(json.dumps({"type": "show", "n": r["n"], "params": {"brdf_slow": True}}))
        recv(f, "state", where=lambda m: "shown" in m and m["shown"]["handin"])
        # the frame does not end: the room's shown hand-in goes, the list says why
        st = recv(f, "state", 90, where=lambda m: "shown" in m and m["shown"]["handin"] is None)
        e = next(e for e in recv(p, "handins", where=lambda m: m["shown"] is None)["items"] if e["n"] == r["n"])
        assert e["status"] == "broken" and "deadline" in e["message"], e
        # the room's frame without it follows at once
        h, _ = frame(f, lambda h: h["version"] >= st["version"], timeout=120)
        assert "handin" not in h
        # the room goes on: the lecturer's next state, its frame
        p.send_text(json.dumps({"type": "update", "seq": 6, "demos": {VIEW: {"params": {"view": "full",
                                                                                      "roughness": 0.6}}}}))
        h, _ = frame(f, lambda h: h["seq"] == 6, timeout=120)
        assert "handin" not in h and h["version"] > st["version"]


# -- the store ---------------------------------------------------------------------------------------
async def _store_keeps_the_last(store):
    first = await store.add_handin({"view": VIEW, "source": "a", "status": "checking"})
    for i in range(MAX_HANDINS + 2):
        last = await store.add_handin({"view": VIEW, "source": f"s{i}", "status": "checking"})
    kept = await store.handins()
    assert len(kept) == MAX_HANDINS and [e["n"] for e in kept] == list(range(last["n"] - MAX_HANDINS + 1,
                                                                           last["n"] + 1))
    assert kept[-1]["label"] == f"hand-in {last['n']}" and kept[-1]["source"] == f"s{MAX_HANDINS + 1}"
    assert await store.update_handin(first["n"], {"status": "passed"}) is None  # dropped: stays dropped
    assert first["n"] not in [e["n"] for e in await store.handins()]
    assert (await store.update_handin(last["n"], {"status": "passed"}))["status"] == "passed"
    assert (await store.handins())[-1]["status"] == "passed"


def test_the_local_store_keeps_the_last_handins():
    asyncio.run(_store_keeps_the_last(LocalClassroomStore()))


@pytest.mark.skipif(not shutil.which("redis-server"), reason="redis-server is not installed (make system-cluster)")
def test_the_redis_store_keeps_the_last_handins_for_every_process():
    port = free_port()
    proc = subprocess.Popen(["redis-server", "--port", str(port), "--save", "", "--appendonly", "no"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"redis://127.0.0.1:{port}/0"

    async def run():
        a, b = RedisClassroomStore(url, "t"), RedisClassroomStore(url, "t")
        try:
            await _store_keeps_the_last(a)
            # the other process sees the same hand-ins, and numbers on from them
            assert [e["n"] for e in await b.handins()] == [e["n"] for e in await a.handins()]
            e = await b.add_handin({"view": VIEW, "source": "b"})
            assert e["n"] == (await a.handins())[-1]["n"] and len(await a.handins()) == MAX_HANDINS
            # a shown hand-in travels in the state
            await a.apply({"shown": {"n": e["n"], "source": "b"}})
            assert (await b.current())["shown"]["handin"]["n"] == e["n"]
        finally:
            await a.close()
            await b.close()
    try:
        wait_for(lambda: subprocess.run(["redis-cli", "-p", str(port), "ping"], capture_output=True).stdout
                 .strip() == b"PONG", 20, "redis-server up")
        asyncio.run(run())
    finally:
        proc.terminate()
        proc.wait(10)
