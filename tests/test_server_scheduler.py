"""The render scheduler in the real app (TestClient, real render workers): render once and send
the same bytes to every waiter, the byte-bounded cache, the per-connection bound, fair turns, and
the HTTP side (HEAD, no API docs, origin check, texture memory)."""
from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from waiting import until, wait_for

from lecture.deck.slides import load_deck
from lecture.serve import scheduler as sched
from lecture.serve.app import create_app
from lecture.serve.net import unpack_reply

DEMO = "ggx"


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(render_workers=1, spares=0)) as c:
        yield c


def raw_frame(ws):
    while True:
        m = ws.receive()
        if m.get("bytes") is not None:
            return unpack_reply(m["bytes"])
        msg = json.loads(m["text"])
        if msg["type"] == "error":
            raise AssertionError(msg["message"])


def test_identical_requests_render_once_and_every_waiter_gets_the_same_bytes(client):
    s = client.app.state.scheduler
    before = s.rendered
    msg = {"type": "frame", "view": DEMO, "size": 256, "params": {"roughness": 0.4321}}
    with client.websocket_connect("/ws") as a, client.websocket_connect("/ws") as b, \
            client.websocket_connect("/ws") as c:
        for i, ws in enumerate((a, b, c)):
            ws.send_text(json.dumps({**msg, "seq": 10 + i}))
        got = [raw_frame(ws) for ws in (a, b, c)]
    assert [h["seq"] for h, _ in got] == [10, 11, 12]  # each its own seq ...
    assert got[0][1] == got[1][1] == got[2][1] and len(got[0][1]) > 1000  # ... the same JPEG bytes
    assert s.rendered - before == 1, f"{s.rendered - before} renders for one state"


def test_revisited_state_comes_from_the_cache_for_anyone(client):
    s = client.app.state.scheduler
    msg = {"type": "frame", "view": DEMO, "size": 128, "params": {"roughness": 0.777}}
    with client.websocket_connect("/ws") as a:
        a.send_text(json.dumps({**msg, "seq": 1}))
        _, first = raw_frame(a)
        a.send_text(json.dumps({**msg, "seq": 2, "params": {"roughness": 0.2}}))
        raw_frame(a)
    hits, before = s.cache.hits, s.rendered
    with client.websocket_connect("/ws") as b:  # another page, back to the first state
        b.send_text(json.dumps({**msg, "seq": 3}))
        h, again = raw_frame(b)
    assert h["seq"] == 3 and again == first
    assert s.rendered == before and s.cache.hits == hits + 1


def test_plots_are_shared_and_cached_too(client):
    s = client.app.state.scheduler
    msg = {"type": "plot", "view": DEMO, "plot": "curve_D", "params": {"roughness": 0.3579}}
    before = s.rendered
    with client.websocket_connect("/ws") as a, client.websocket_connect("/ws") as b:
        a.send_text(json.dumps({**msg, "seq": 1}))
        b.send_text(json.dumps({**msg, "seq": 2}))
        ra, rb = json.loads(a.receive_text()), json.loads(b.receive_text())
    assert ra["seq"] == 1 and rb["seq"] == 2 and ra["data"] == rb["data"] and ra["data"]["series"]
    assert s.rendered - before == 1


def test_byte_lru_is_bounded_by_bytes_not_entries():
    c = sched.ByteLRU(10_000, len)
    for i in range(100):
        c.put(i, b"x" * 1000)
    assert c.bytes <= 10_000 and len(c) < 10 and c.get(99) is not None and c.get(0) is None
    c.put("big", b"y" * 5000)  # over a quarter of the budget: not kept
    assert c.get("big") is None and c.bytes <= 10_000


def test_one_socket_holds_at_most_a_few_requests_and_is_told_so(client):
    """A flood over every demo and both slots: the socket gets 'too many requests' errors, never
    more than MAX_OUTSTANDING of its requests are queued or in flight, and it still gets frames."""
    s = client.app.state.scheduler
    demos = [d.id for d in load_deck() if d.demo is not None]
    seen = []
    orig = s.submit

    def spy(c, job):
        orig(c, job)
        seen.append(c.outstanding())
    s.submit = spy
    try:
        with client.websocket_connect("/ws") as ws:
            for i in range(60):
                ws.send_text(json.dumps({"type": "frame", "view": demos[i % len(demos)], "seq": i, "size": 512,
                                         "slot": ("main", "compare")[i % 2], "params": {}}))
            # some were taken, and every job taken has been rendered and sent
            wait_for(lambda: len(seen) >= sched.MAX_OUTSTANDING and not any(
                c.outstanding() or getattr(c, "outbox", None) for c in list(s.clients)), 60,
                lambda: f"the socket's jobs done and sent ({len(seen)} submitted)")
            ws.send_text("[]")  # answered after everything before it has been sent
            errors, frames = [], 0
            while True:
                m = ws.receive()
                if m.get("bytes") is not None:
                    frames += 1
                    continue
                e = json.loads(m["text"])
                if "JSON object" in e["message"]:
                    break
                errors.append(e)
    finally:
        s.submit = orig
    assert max(seen) <= sched.MAX_OUTSTANDING
    assert errors and all("too many requests" in e["message"] for e in errors), errors[:2]
    assert errors[0]["seq"] >= sched.MAX_OUTSTANDING  # the refused ones are named by their seq
    assert frames >= sched.MAX_OUTSTANDING


def test_http_head_docs_and_metrics(client):
    with client.websocket_connect("/ws") as ws:
        for i in range(3):
            ws.send_text(json.dumps({"view": DEMO, "seq": i, "size": 64, "params": {"roughness": 0.11 + i / 100}}))
            raw_frame(ws)
    for path in ("/", "/api/deck", "/healthz", f"/api/still/{DEMO}.jpg?size=64", "/static/css/deck.css"):
        g, h = client.get(path), client.head(path)
        assert h.status_code == g.status_code == 200, path
        assert h.content == b"" and h.headers["content-type"] == g.headers["content-type"], path
    for path in ("/docs", "/redoc", "/openapi.json"):
        assert client.get(path).status_code == 404, path
    m = client.get("/metrics")
    assert m.status_code == 200 and m.headers["content-type"].startswith("text/plain")
    for name in ("pbr_clients", "pbr_frames_sent_total", "pbr_frames_per_second", "pbr_job_ms_bucket",
                 "pbr_queue_depth", "pbr_worker_restarts_total", "pbr_cache_hits_total"):
        assert name in m.text, name
    frames = [float(line.split()[-1]) for line in m.text.splitlines() if line.startswith("pbr_frames_sent_total")]
    assert frames and frames[0] >= 3  # the frames the tests above were sent


def test_no_file_outside_the_packaged_assets(client):
    for path in ("/static/../server.py", "/static/%2e%2e/server.py", "/static/..%2fserver.py",
                 "/vendor/katex/../../package.json", "/vendor/reveal.js/%2e%2e/%2e%2e/%2e%2e/pyproject.toml",
                 "/static//etc/passwd", "/static/%2fetc%2fpasswd"):
        r = client.get(path)
        assert r.status_code == 404, (path, r.status_code)
        assert b"[project]" not in r.content and b"root:" not in r.content


def test_websocket_from_another_origin_is_refused(client):
    from starlette.websockets import WebSocketDisconnect
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect("/ws", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_text()
    with client.websocket_connect("/ws", headers={"origin": "http://testserver"}) as ws:  # its own page
        ws.send_text(json.dumps({"view": DEMO, "seq": 1, "size": 64, "params": {}}))
        assert raw_frame(ws)[0]["seq"] == 1
    app = create_app(render_workers=1, spares=0, warm=False, allow_origins=["http://evil.example"])
    with TestClient(app) as c2, c2.websocket_connect("/ws", headers={"origin": "http://evil.example"}) as ws:
        ws.send_text("[]")  # accepted: the flag allows that origin
        assert json.loads(ws.receive_text())["type"] == "error"


def test_under_load_drafts_are_lighter_and_say_busy_but_resting_frames_are_whole(client):
    """More queued renders than BUSY_FACTOR per worker: drafts come at BUSY_DRAFT_SCALE of their
    size (320 -> 192) with busy: true in the header; a resting (non-draft) frame keeps its size."""
    n = sched.BUSY_FACTOR * client.app.state.render_pool.workers + 4
    socks = [client.websocket_connect("/ws") for _ in range(n)]
    try:
        for s in socks:
            s.__enter__()
        for i, s in enumerate(socks):
            s.send_text(json.dumps({"type": "frame", "view": DEMO, "seq": 1, "size": 320, "draft": True,
                                    "params": {"roughness": 0.5 + i / 1000}}))
        heads = [raw_frame(s)[0] for s in socks]
        assert sched.busy_draft_size(320) == 192 and sched.busy_draft_size(192) == 128
        small = [h for h in heads if h["size"] == sched.busy_draft_size(320)]
        assert small and all(h["busy"] for h in small), [(h["size"], h["busy"]) for h in heads]
        assert all(h["size"] == 320 for h in heads if not h["busy"])
        for i, s in enumerate(socks):
            s.send_text(json.dumps({"type": "frame", "view": DEMO, "seq": 2, "size": 320,
                                    "params": {"roughness": 0.6 + i / 1000}}))
        assert all(raw_frame(s)[0]["size"] == 320 for s in socks)  # the final state: never shrunk
    finally:
        for s in socks:
            s.__exit__(None, None, None)


def test_a_pages_plots_run_one_at_a_time_so_its_next_frame_finds_a_worker():
    """Two workers, one page: its frame first, then its two plots one after another (never both
    workers on plots), and a frame that comes while a plot runs starts at once on the other."""
    import asyncio

    class Pool:
        workers = 2

        def __init__(self):
            self.running, self.gates, self.log = [], {}, []

        async def run(self, fn, *args):
            name = args[0]
            self.running.append(name)
            self.log.append(("start", name, tuple(self.running)))
            gate = self.gates[name] = asyncio.Event()
            await gate.wait()
            self.running.remove(name)
            return name

    class Page(sched.Client):
        def __init__(self):
            super().__init__()
            self.got = []

        def deliver(self, job, result, error, busy):
            self.got.append(result)

    async def run():
        pool = Pool()
        s = sched.Scheduler({"render": pool})
        page = Page()
        s.add(page)

        def job(name, kind):
            return sched.Job((kind, name), None, "render", None, (name,), kind=kind)
        def started(*names):
            return lambda: all(any(e[0] == "start" and e[1] == n for e in pool.log) for n in names)

        def a_plot_started(after):
            return lambda: any(e[1].startswith("plot") for e in pool.log[after:])
        s.submit(page, job("frame1", "frame"))
        s.submit(page, job("plotD", "plot"))
        s.submit(page, job("plotP", "plot"))
        await until(started("frame1"), message="frame1 started")
        assert pool.running == ["frame1"]  # the frame first; its plots wait for it
        n = len(pool.log)
        pool.gates["frame1"].set()
        await until(a_plot_started(n), message="a plot started after frame1")
        assert len(pool.running) == 1 and pool.running[0].startswith("plot")  # one plot, one worker free
        s.submit(page, job("frame2", "frame"))
        await until(started("frame2"), message="frame2 started")
        assert "frame2" in pool.running and len(pool.running) == 2  # the next frame did not wait
        n = len(pool.log)
        for name in ("frame2", pool.running[0]):
            pool.gates[name].set()
        await until(a_plot_started(n), message="the other plot started")
        assert len(pool.running) == 1 and pool.running[0].startswith("plot")  # the other plot, after
        pool.gates[pool.running[0]].set()
        await until(lambda: len(page.got) == 4, message=lambda: f"four results delivered (got {page.got})")
        assert sorted(page.got) == ["frame1", "frame2", "plotD", "plotP"]
        assert max(sum(n.startswith("plot") for n in r) for _, _, r in pool.log) == 1
    asyncio.run(run())
