"""`make cluster`: two servers, Debian's redis-server and nginx on this machine. A presenter on one
server process and a follower on the other: the follower still follows, and its frames come
through nginx too."""
from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import urllib.request

import pytest
import websockets
from harness import ROOT, free_port
from waiting import wait_for

HAVE_SERVERS = shutil.which("redis-server") and (shutil.which("nginx") or os.path.exists("/usr/sbin/nginx"))
pytestmark = pytest.mark.skipif(not HAVE_SERVERS,
                                reason="redis-server and nginx are not installed: run `make test` (it installs them)")


def _get(url, cookie=None):
    req = urllib.request.Request(url, headers={"Cookie": f"pbr_route={cookie}"} if cookie else {})
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.loads(r.read()), r.headers.get("Set-Cookie", "")


@pytest.fixture(scope="module")
def cluster():
    port = free_port()
    d = ROOT / "build" / f"cluster-test-{port}"
    out = open(ROOT / "build" / f"cluster-{port}.log", "w") if (ROOT / "build").is_dir() else None
    (ROOT / "build").mkdir(exist_ok=True)
    out = out or open(ROOT / "build" / f"cluster-{port}.log", "w")
    # one render worker and no spares per server: the test is about the topology, and starts faster
    env = {**os.environ, "PBR_RENDER_WORKERS": "1", "PBR_SPARES": "0"}
    proc = subprocess.Popen(["make", "-s", "cluster", f"PORT={port}", f"CLUSTER_DIR={d}"], cwd=ROOT, env=env,
                            stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    log = ROOT / "build" / f"cluster-{port}.log"

    def presenter_link():
        assert proc.poll() is None, f"make cluster exited: {log.read_text()[-3000:]}"
        return re.search(r"#presenter=(\S+)", log.read_text())
    try:
        m = wait_for(presenter_link, 240,
                     lambda: f"make cluster to print its presenter link: {log.read_text()[-3000:]}",
                     interval=0.3)
        yield url, m.group(1), proc, d
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        shutil.rmtree(d, ignore_errors=True)


async def _recv(ws, kind, timeout=20):
    while True:
        m = await asyncio.wait_for(ws.recv(), timeout)
        if isinstance(m, bytes):
            n = struct.unpack("<I", m[:4])[0]
            h = json.loads(m[4:4 + n])
            if h["type"] == kind:
                return h
            continue
        msg = json.loads(m)
        if msg["type"] == kind:
            return msg
        assert msg["type"] != "error", msg


def test_presenter_on_one_server_and_follower_on_another_still_follow(cluster):
    url, token, proc, d = cluster
    # nginx keeps a browser on one server by its cookie: find two that land on different ones
    first, cookie = _get(url + "/healthz")
    route = re.search(r"pbr_route=([^;]+)", cookie).group(1)
    assert _get(url + "/healthz", route)[0]["pid"] == _get(url + "/healthz", route)[0]["pid"]  # sticky
    routes = {}
    for i in range(40):
        pid = _get(url + "/healthz", f"r{i}")[0]["pid"]
        routes.setdefault(pid, f"r{i}")
        if len(routes) == 2:
            break
    assert len(routes) == 2, f"every route went to one server: {routes}"
    (pid_a, route_a), (pid_b, route_b) = routes.items()
    wsurl = url.replace("http://", "ws://")

    async def run():
        async with websockets.connect(wsurl + "/classroom/ws",
                                      additional_headers={"Cookie": f"pbr_route={route_a}"}) as p, \
                websockets.connect(wsurl + "/classroom/ws",
                                   additional_headers={"Cookie": f"pbr_route={route_b}"}) as f, \
                websockets.connect(wsurl + "/ws", additional_headers={"Cookie": f"pbr_route={route_b}"},
                                   max_size=None) as fw:
            await _recv(p, "state")
            await _recv(f, "state")
            await p.send(json.dumps({"type": "hello", "token": token}))
            assert (await _recv(p, "hello"))["role"] == "presenter"
            await p.send(json.dumps({"type": "update", "seq": 3, "slide": {"id": "ggx", "h": 9, "v": 0, "f": -1},
                                     "demos": {"ggx": {"params": {"roughness": 0.37}, "ui": {}}}}))
            s = await _recv(f, "state")
            while "ggx" not in s["demos"]:
                s = await _recv(f, "state")
            assert s["slide"]["id"] == "ggx" and s["demos"]["ggx"]["params"]["roughness"] == 0.37
            # the follower renders the presenter's state through nginx on its own server
            await fw.send(json.dumps({"type": "frame", "view": "ggx", "seq": 1, "size": 128,
                                      "params": s["demos"]["ggx"]["params"]}))
            assert (await _recv(fw, "frame"))["seq"] == 1
            # a late joiner on the presenter's server starts from the current state
            async with websockets.connect(wsurl + "/classroom/ws",
                                          additional_headers={"Cookie": f"pbr_route={route_a}"}) as late:
                s2 = await _recv(late, "state")
                assert s2["demos"]["ggx"]["params"]["roughness"] == 0.37
            # an audience socket cannot change the room, whichever server it is on
            await f.send(json.dumps({"type": "update", "pace": "student"}))
            err = await _recv(f, "error")
            assert err.get("refused")
    asyncio.run(run())
    # the two servers really are two processes, each with its own render workers
    assert pid_a != pid_b
    for log in ("serve-0.log", "serve-1.log"):
        assert "Traceback" not in (d / log).read_text()


def _two_routes(url):
    """Two nginx route cookies that land on different server processes."""
    routes = {}
    for i in range(40):
        routes.setdefault(_get(url + "/healthz", f"r{i}")[0]["pid"], f"r{i}")
        if len(routes) == 2:
            return list(routes.values())
    raise AssertionError(f"every route went to one server: {routes}")


HANDIN = ("analytic\n::begin parameters\nfloat gain 0 4 1\n::end parameters\n::begin shader\n"
          "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain); }\n::end shader\n")


def test_a_handin_on_one_server_is_shown_by_a_presenter_on_the_other(cluster):
    """A student's hand-in reaches the presenter on the other server (the store in Redis); shown
    there, the followers on the student's server get its text and their pushed frames drawn with it."""
    url, token, proc, d = cluster
    route_a, route_b = _two_routes(url)
    wsurl = url.replace("http://", "ws://") + "/classroom/ws"

    def connect(route):
        return websockets.connect(wsurl, additional_headers={"Cookie": f"pbr_route={route}"}, max_size=None)

    async def frame(ws, where, timeout=120):
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while True:
            m = await asyncio.wait_for(ws.recv(), max(0.1, deadline - loop.time()))
            if isinstance(m, bytes):
                n = struct.unpack("<I", m[:4])[0]
                h = json.loads(m[4:4 + n])
                if where(h):
                    return h

    async def run():
        async with connect(route_a) as p, connect(route_b) as s, connect(route_b) as f:
            await p.send(json.dumps({"type": "hello", "token": token}))
            assert (await _recv(p, "hello"))["role"] == "presenter"
            await f.send(json.dumps({"type": "frames", "size": 64}))
            await p.send(json.dumps({"type": "update", "seq": 9, "slide": {"id": "your-shader", "h": 30, "v": 0,
                                                                           "f": -1},
                                     "demos": {"your-shader": {"params": {"view": "full"}}}}))
            await frame(f, lambda h: h["seq"] == 9)
            await s.send(json.dumps({"type": "handin", "view": "your-shader", "source": HANDIN}))
            r = await _recv(s, "handin")
            while True:  # the presenter's list, on the other server, once the check is done
                items = (await _recv(p, "handins", timeout=120))["items"]
                e = next((e for e in items if e["n"] == r["n"]), None)
                if e and e["status"] != "checking":
                    break
            assert e["label"] == r["label"] and e["source"] == HANDIN and e["status"] == "failed", e
            await p.send(json.dumps({"type": "show", "n": r["n"], "params": {"brdf_gain": 2.0}}))
            st = await _recv(f, "state")
            while not st.get("shown"):
                st = await _recv(f, "state")
            assert st["shown"]["handin"]["source"] == HANDIN and st["shown"]["handin"]["params"]["brdf_gain"] == 2.0
            h = await frame(f, lambda h: h.get("handin") == r["n"])
            assert h["version"] >= st["version"]
            await p.send(json.dumps({"type": "show", "n": None}))
            await frame(f, lambda h: "handin" not in h and h["version"] > st["version"])
    asyncio.run(run())
    for log in ("serve-0.log", "serve-1.log"):
        assert "Traceback" not in (d / log).read_text()


def test_cluster_stops_cleanly(cluster):
    url, token, proc, d = cluster
    pids = [int(p.read_text()) for p in [d / "nginx.pid"] if p.exists()]
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(90)  # each process gets 10 s after SIGTERM; a loaded machine needs them

    def gone(pid):
        try:  # or a zombie not yet reaped
            return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z"
        except OSError:
            return True
    wait_for(lambda: all(gone(p) for p in pids), 15, f"nginx (pids {pids}) gone")
    with pytest.raises(OSError):
        urllib.request.urlopen(url + "/healthz", timeout=2)
    for log in ("serve-0.log", "serve-1.log"):
        text = (d / log).read_text()
        assert "Traceback" not in text and "PBR Lecture stopped." in text, text[-2000:]
