"""Classroom mode in-process: the state a room shares, who may change it, the token, latest wins."""
from __future__ import annotations

import asyncio
import json
import time

import pytest
from fastapi.testclient import TestClient

from lecture import classroom
from lecture.classroom import ClassroomError, LocalClassroomStore, Room, merge_update, validate_update
from lecture.net import unpack_reply
from lecture.server import create_app
from lecture.slides import load_deck

TOKEN = "s3cret-token-for-tests-only"
DEMO = "ggx"


@pytest.fixture(scope="module")
def room():
    return Room(TOKEN, "http://10.1.2.3:8000/", presenter_url=f"http://10.1.2.3:8000/#presenter={TOKEN}")


@pytest.fixture(scope="module")
def client(room):
    with TestClient(create_app(render_workers=1, warm=False, classroom=room)) as c:
        yield c


def recv(ws, kind):
    """The next message of this type (others, e.g. counts, are skipped)."""
    for _ in range(50):
        m = ws.receive()
        if m.get("text") is None:
            continue  # a pushed frame
        msg = json.loads(m["text"])
        if msg["type"] == kind:
            return msg
    raise AssertionError(f"no {kind} message")


def presenter(client):
    ws = client.websocket_connect("/classroom/ws").__enter__()
    recv(ws, "state")
    ws.send_text(json.dumps({"type": "hello", "token": TOKEN}))
    assert recv(ws, "hello")["role"] == "presenter"
    return ws


def test_without_classroom_nothing_changes():
    with TestClient(create_app(render_workers=1, warm=False)) as c:
        page = c.get("/").text
        assert "classroom.js" not in page and "pbrPresenterToken" not in page and "scrollActivationWidth" not in page
        assert c.get("/api/classroom").status_code == 404
        assert c.get("/api/classroom/qr.svg").status_code == 404
        with pytest.raises(Exception):
            with c.websocket_connect("/classroom/ws") as ws:
                ws.receive_text()


def test_audience_address_and_qr_code_without_the_token(client, room):
    info = client.get("/api/classroom").json()
    assert info["audience_url"] == "http://10.1.2.3:8000/" and "following" in info
    r = client.get("/api/classroom/qr.svg")
    assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml")
    assert b"<svg" in r.content and b"<path" in r.content
    page = client.get("/").text
    assert '<script type="module" src="/static/classroom.js">' in page and "pbrPresenterToken" in page
    for path in ("/", "/api/classroom", "/api/classroom/qr.svg", "/api/deck", "/static/deck.js"):
        assert TOKEN not in client.get(path).text, path


def test_qr_code_encodes_the_audience_address():
    import segno
    qr = segno.make("http://10.1.2.3:8000/", error="m")
    svg = classroom.qr_svg("http://10.1.2.3:8000/").decode()
    assert f'width="{(qr.symbol_size(scale=8, border=2))[0]}"' in svg  # the same symbol, scaled
    assert classroom.qr_svg("http://10.1.2.3:8001/") != classroom.qr_svg("http://10.1.2.3:8000/")


def test_presenter_update_reaches_followers_and_late_joiners(client):
    p = presenter(client)
    with client.websocket_connect("/classroom/ws") as f1:
        recv(f1, "state")
        p.send_text(json.dumps({"type": "update", "seq": 7, "slide": {"id": DEMO, "h": 9, "v": 0, "f": 1},
                                "demos": {DEMO: {"params": {"roughness": 0.21, "view": "D"}, "ui": {"compare": True}}}}))
        s = recv(f1, "state")
        assert s["slide"] == {"id": DEMO, "h": 9, "v": 0, "f": 1} and s["seq"] == 7
        assert s["demos"][DEMO]["params"] == {"roughness": 0.21, "view": "D"}
        assert s["demos"][DEMO]["ui"] == {"compare": True}
        # a later update of another part sends only what changed since the follower's version
        p.send_text(json.dumps({"type": "update", "pace": "student"}))
        s2 = recv(f1, "state")
        assert s2["pace"] == "student" and s2["base"] == s["version"] and DEMO not in s2["demos"]
        # a late joiner starts from the whole current state
        with client.websocket_connect("/classroom/ws") as late:
            s3 = recv(late, "state")
            assert s3["slide"]["id"] == DEMO and s3["demos"][DEMO]["params"]["roughness"] == 0.21
            assert s3["pace"] == "student" and s3["base"] == 0
    p.send_text(json.dumps({"type": "update", "pace": "lecturer"}))
    p.__exit__(None, None, None)


def recv_frame(ws, tries=50):
    """The next pushed frame on a classroom socket: (header, JPEG bytes); texts are skipped."""
    for _ in range(tries):
        m = ws.receive()
        if m.get("bytes") is not None:
            return unpack_reply(m["bytes"])
        msg = json.loads(m["text"])
        assert msg["type"] != "error", msg
    raise AssertionError("no pushed frame")


def test_followers_get_the_lecturers_frames_pushed_rendered_once(client):
    """A follower that asks for frames ({type: frames, size}) gets, after each state, the frame of
    the lecturer's current demo at its size (in steps of 64 px), the same bytes as every follower
    of that size; a detached one gets none; a bad size is named."""
    p = presenter(client)
    with client.websocket_connect("/classroom/ws") as f1, client.websocket_connect("/classroom/ws") as f2:
        recv(f1, "state"), recv(f2, "state")
        f1.send_text(json.dumps({"type": "frames", "size": 5000}))
        err = recv(f1, "error")
        assert "size=5000 is not allowed: an integer from 64 to 1024" in err["message"], err
        for f in (f1, f2):
            f.send_text(json.dumps({"type": "frames", "size": 300}))
        p.send_text(json.dumps({"type": "update", "seq": 41, "slide": {"id": DEMO, "h": 9, "v": 0, "f": -1},
                                "demos": {DEMO: {"params": {"roughness": 0.33, "view": "full"}}}}))
        (h1, jpg1), (h2, jpg2) = recv_frame(f1), recv_frame(f2)
        while h1["seq"] != 41:
            h1, jpg1 = recv_frame(f1)
        while h2["seq"] != 41:
            h2, jpg2 = recv_frame(f2)
        assert h1["type"] == "frame" and h1["view"] == DEMO and h1["push"] is True and h1["size"] == 320
        assert jpg1[:2] == b"\xff\xd8" and jpg1 == jpg2  # one render, the same bytes to both
        # a detached follower is on its own: the next state comes, its frame does not
        f2.send_text(json.dumps({"type": "status", "status": "detached"}))
        time.sleep(0.2)
        p.send_text(json.dumps({"type": "update", "seq": 42, "demos": {DEMO: {"params": {"roughness": 0.61, "view": "full"}}}}))
        h1, _ = recv_frame(f1)
        while h1["seq"] != 42:
            h1, _ = recv_frame(f1)
        s = recv(f2, "state")
        while s["seq"] != 42:
            s = recv(f2, "state")
        f2.send_text(json.dumps({"type": "frames", "size": None}))
        f2.send_text(json.dumps({"type": "status", "status": "following"}))
        time.sleep(0.5)
        p.send_text(json.dumps({"type": "update", "seq": 43, "demos": {DEMO: {"params": {"roughness": 0.7, "view": "full"}}}}))
        s = recv(f2, "state")
        while s["seq"] != 43:
            s = recv(f2, "state")
        assert s["demos"][DEMO]["params"]["roughness"] == 0.7  # states, and no frame asked for
    p.__exit__(None, None, None)


def test_audience_socket_cannot_change_the_state(client, room):
    before = json.dumps(room.state, sort_keys=True)
    with client.websocket_connect("/classroom/ws") as f:
        recv(f, "state")
        f.send_text(json.dumps({"type": "update", "demos": {DEMO: {"params": {"roughness": 0.9}}}}))
        err = recv(f, "error")
        assert err["refused"] and "only the presenter" in err["message"]
        # a forged role or a claimed status does not help
        f.send_text(json.dumps({"type": "update", "role": "presenter", "token": "guess"}))
        assert recv(f, "error")["refused"]
        f.send_text(json.dumps({"type": "status", "status": "presenter"}))
        assert "following or detached" in recv(f, "error")["message"]
    assert json.dumps(room.state, sort_keys=True) == before


def test_wrong_tokens_are_refused_clearly_and_slowed(client, room):
    room.wrong.fails.clear()
    with client.websocket_connect("/classroom/ws") as f:
        recv(f, "state")
        times = []
        for _ in range(3):
            t0 = time.monotonic()
            f.send_text(json.dumps({"type": "hello", "token": "not-the-token"}))
            err = recv(f, "error")
            times.append(time.monotonic() - t0)
            assert err["refused"] and "wrong presenter token" in err["message"]
            assert "not-the-token" not in err["message"]
        f.send_text(json.dumps({"type": "hello", "token": 12345}))
        assert recv(f, "error")["refused"]
        assert times[0] < 0.2 and times[1] >= 0.24 and times[2] >= 0.49, times
        f.send_text(json.dumps({"type": "update", "pace": "student"}))
        assert recv(f, "error")["refused"]
    room.wrong.fails.clear()


def test_bad_presenter_updates_are_named(client, room):
    p = presenter(client)
    for update, words in [
        ({"demos": {"nope": {"params": {}}}}, "unknown demo 'nope'"),
        ({"demos": {DEMO: {"params": {"roughness": 7}}}}, "roughness"),
        ({"slide": {"id": "no-such-slide"}}, "slide must be"),
        ({"pace": "fast"}, "pace='fast' is not allowed"),
        ({"demos": {DEMO: {"params": {}, "ui": {"x": "y" * 9000}}}}, "at most 8192 bytes"),
        ({"colour": 1}, "unknown fields colour"),
    ]:
        v = room.state["version"]
        p.send_text(json.dumps({"type": "update", **update}))
        err = recv(p, "error")
        assert words in err["message"], (words, err)
        assert room.state["version"] == v
    p.send_text("{not json")
    assert "not valid JSON" in recv(p, "error")["message"]
    p.__exit__(None, None, None)


def test_presenter_sees_how_many_follow_and_detach(client):
    p = presenter(client)
    with client.websocket_connect("/classroom/ws") as a, client.websocket_connect("/classroom/ws") as b:
        recv(a, "state"); recv(b, "state")
        b.send_text(json.dumps({"type": "status", "status": "detached"}))
        for _ in range(20):
            c = recv(p, "counts")
            if c["following"] == 1 and c["detached"] == 1:
                break
        assert c["following"] == 1 and c["detached"] == 1 and c["presenter"] == 1
    p.__exit__(None, None, None)


def test_validate_and_merge_stamp_each_demo_with_its_version():
    demos = {s.id: s.demo for s in load_deck() if s.demo}
    ids = [s.id for s in load_deck()]
    s = classroom.empty_state()
    s = merge_update(s, validate_update({"demos": {DEMO: {"params": {"roughness": 0.5}}}}, demos, ids))
    s = merge_update(s, validate_update({"slide": {"id": ids[0]}}, demos, ids))
    assert s["version"] == 2 and s["demos"][DEMO]["v"] == 1 and s["slide"]["f"] == -1
    assert classroom.delta(s, 1)["demos"] == {} and DEMO in classroom.delta(s, 0)["demos"]
    s = merge_update(s, validate_update({"pins": {DEMO: {"curve_D": [{"x": [0, 1], "y": [1, 0]}]}}}, demos, ids))
    assert s["pins"][DEMO]["v"] == 3 and s["demos"][DEMO]["v"] == 1
    assert classroom.delta(s, 2)["pins"] == {DEMO: s["pins"][DEMO]} and classroom.delta(s, 2)["demos"] == {}
    with pytest.raises(ClassroomError, match="pins.ggx must be an object"):
        validate_update({"pins": {DEMO: [1]}}, demos, ids)
    with pytest.raises(ClassroomError, match="update must be an object"):
        validate_update([1], demos, ids)


def test_latest_wins_per_follower_no_backlog_and_no_wait_for_the_slow():
    """A follower whose sends block gets the newest state once it can take it, not every one; a
    fast follower beside it gets every update, and the presenter's apply never waits."""
    async def main():
        room = Room(TOKEN, "http://x/", LocalClassroomStore())
        gate = asyncio.Event()
        slow_got, fast_got = [], []

        async def slow_send(text):
            await gate.wait()
            slow_got.append(json.loads(text))

        async def fast_send(text):
            fast_got.append(json.loads(text))

        await room.join(slow_send, "1.1.1.1")
        await room.join(fast_send, "1.1.1.2")
        await asyncio.sleep(0.01)
        t0 = time.perf_counter()
        for i in range(100):
            await room.store.apply({"seq": i, "demos": {DEMO: {"params": {"roughness": 0.05 + i / 200}, "ui": {}}}})
            await asyncio.sleep(0)  # one update per turn of the loop, as from a socket
        apply_s = time.perf_counter() - t0
        await asyncio.sleep(0.01)
        gate.set()
        await asyncio.sleep(0.05)
        return slow_got, fast_got, apply_s

    slow_got, fast_got, apply_s = asyncio.run(main())
    assert apply_s < 0.5
    assert len(slow_got) <= 3, [m["version"] for m in slow_got]  # the first, then only the newest
    assert slow_got[-1]["version"] == 100 and slow_got[-1]["seq"] == 99
    assert slow_got[-1]["demos"][DEMO]["params"]["roughness"] == pytest.approx(0.05 + 99 / 200)
    assert len(fast_got) >= 90 and fast_got[-1]["version"] == 100


def test_make_room_links():
    r = classroom.make_room("0.0.0.0", 8123)
    assert "0.0.0.0" not in r.audience_url and r.audience_url.endswith(":8123/")
    assert r.token not in r.audience_url and r.presenter_url == f"{r.audience_url}#presenter={r.token}"
    assert len(r.token) >= 32 and classroom.make_room("0.0.0.0", 8123).token != r.token
    shared = classroom.make_room("127.0.0.1", 8001, token="t" * 32, audience_url="http://lb.example/")
    assert shared.presenter_url == "http://lb.example/#presenter=" + "t" * 32
    assert shared.token_ok("t" * 32) and not shared.token_ok("t" * 31) and not shared.token_ok(None)
