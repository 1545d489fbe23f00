"""`make bench`, classroom section: one presenter and N followers (non-browser WebSocket clients
that do what the follower page does) against the server started as `make classroom` starts it.

The presenter drags the GGX slide's roughness at 60 Hz: each input is one classroom update (and
its own draft frame request, as the presenter's page sends). Each follower holds the classroom
socket and asks there for the lecturer's frames at its size, as the page does: the room pushes
each state and then its frame (latest wins per follower).

- classroom_<N>_followers_ms_p95: from a presenter input to the first frame at least that new at
  the last of the N followers (p50 beside it), over the drag.
- classroom_renders_per_state: frame renders the server's workers ran during the drag (its
  /metrics) per distinct state delivered to anyone (every request here has the same size and
  quality); 1 when identical requests are rendered once and fanned out (below 1 where the frame
  cache serves a revisited state). Under load the server renders drafts smaller (0.6 of their size), so one
  state can reach some at 320 and others at 192: classroom_renders_per_state_and_size counts
  renders per distinct (state, size) delivered.
- classroom_<N>_followers_state_ms_p95: the same for the state alone (the classroom socket's
  part: presenter input to the newest state at the last follower, no frame).
- classroom_followers_max: the largest N of 30, 100, 300 whose p95 stays under 100 ms.
- classroom_apply_ms: in process (no server, no socket), the time per presenter update applied
  while one follower's send is blocked and another takes every state, one update per turn of
  the event loop as from a socket (the fast follower's send is in it). The room's apply never
  waits for a follower (tests/test_classroom.py shows that); this is what an apply costs.
"""
from __future__ import annotations

import asyncio
import json
import re
import struct
import time
import urllib.request

import numpy as np
import websockets

from lecture.classroom.room import Room
from lecture.classroom.store import LocalClassroomStore
from tests.harness import served

DEMO = "ggx"
DRAFT_SIZE = 320      # the presenter's draft size (where lecture/web/demo/demo.js starts, PUSH_DRAFT_SIZE)


def _pct(xs, q):
    return float(np.percentile(np.asarray(xs, float), q)) if xs else None


def frame_renders(url: str) -> float | None:
    """Frame renders the server's workers ran so far, from its Prometheus /metrics
    (``pbr_job_ms_count{kind="frame"}``: one per frame job run; None if it has no such metric)."""
    try:
        with urllib.request.urlopen(url + "/metrics", timeout=5) as r:
            text = r.read().decode()
    except OSError:
        return None
    for line in text.splitlines():
        m = re.match(r'^pbr_job_ms_count\{[^}]*kind="frame"[^}]*\}\s+([0-9.e+]+)$', line)
        if m:
            return float(m.group(1))
    return None


class Follower:
    """What the follower page does: the classroom socket, on which it asks for the lecturer's
    frames at its size (``{type: "frames", size}``); the room pushes each state and then its frame
    (rendered once for the room), newest first, nothing to ask per state."""

    def __init__(self, ws_base: str):
        self.ws_base = ws_base
        self.arrivals: list[tuple[int, float]] = []   # (frame's state seq, time)
        self.sizes: list[tuple[int, int]] = []        # (frame's state seq, frame size)
        self.state_times: list[tuple[int, float]] = []  # (state seq, time it arrived)
        self.states = 0
        self.ready = asyncio.Event()

    async def start(self):
        self.cls = await websockets.connect(self.ws_base + "/classroom/ws", max_size=1 << 22)
        await self.cls.send(json.dumps({"type": "frames", "size": DRAFT_SIZE}))
        self.tasks = [asyncio.create_task(self._read())]

    async def _read(self):
        async for data in self.cls:
            now = time.perf_counter()
            if isinstance(data, bytes):
                n = struct.unpack("<I", data[:4])[0]
                header = json.loads(data[4:4 + n])
                if header.get("seq") is not None:
                    self.arrivals.append((header["seq"], now))
                    self.sizes.append((header["seq"], header.get("size", 0)))
                continue
            msg = json.loads(data)
            if msg["type"] != "state":
                continue
            self.states += 1
            self.ready.set()
            if msg["seq"] is not None:
                self.state_times.append((msg["seq"], now))

    async def close(self):
        for t in self.tasks:
            t.cancel()
        await self.cls.close()


async def _drive(url: str, token: str, n: int, events: int, run: int = 0) -> dict:
    """One drag with ``n`` followers. Each run sets its own light azimuth, so no state of an
    earlier run is in the server's frame cache (revisits within the drag may be)."""
    base = url.replace("http://", "ws://")
    followers = [Follower(base) for _ in range(n)]
    for i in range(0, n, 50):  # a room joining: 50 at a time
        await asyncio.gather(*(f.start() for f in followers[i:i + 50]))
    await asyncio.wait_for(asyncio.gather(*(f.ready.wait() for f in followers)), 30)
    p = await websockets.connect(base + "/classroom/ws")
    await p.send(json.dumps({"type": "hello", "token": token}))
    while True:
        msg = json.loads(await p.recv())
        if msg["type"] == "hello":
            assert msg["role"] == "presenter", msg
            break
        if msg["type"] == "error":
            raise SystemExit(f"bench: the presenter token was refused: {msg['message']}")
    pframes = await websockets.connect(base + "/ws", max_size=1 << 22)

    presenter_frames: list[tuple[int, int]] = []   # (seq, size)

    async def drain(ws, seqs=None):
        async for data in ws:
            if seqs is not None and not isinstance(data, str):
                n = struct.unpack("<I", data[:4])[0]
                hd = json.loads(data[4:4 + n])
                seqs.append((hd["seq"], hd.get("size", 0)))
    drains = [asyncio.create_task(drain(p)), asyncio.create_task(drain(pframes, presenter_frames))]
    # warm-up: a few states, so the first frames' set-up is not timed
    for i in range(5):
        await p.send(json.dumps({"type": "update", "seq": i, "slide": {"id": DEMO},
                                 "demos": {DEMO: {"params": {"roughness": 0.5 + i / 100,
                                                             "light_phi": -170.0 + 13 * run}}}}))
        await asyncio.sleep(0.1)
    await asyncio.sleep(0.5)
    renders0 = frame_renders(url)
    sent: dict[int, float] = {}
    states: dict[int, str] = {}   # seq -> the state (parameters) it carried
    t0 = time.perf_counter()
    for i in range(events):
        seq = 1000 + i
        params = {"roughness": round(0.05 + 0.9 * (0.5 + 0.5 * np.sin(i / 12)), 2), "light_phi": -170.0 + 13 * run}
        states[seq] = json.dumps(params, sort_keys=True)
        sent[seq] = time.perf_counter()
        await p.send(json.dumps({"type": "update", "seq": seq, "demos": {DEMO: {"params": params}}}))
        await pframes.send(json.dumps({"type": "frame", "view": DEMO, "seq": seq, "size": DRAFT_SIZE,
                                       "draft": True, "params": params}))
        await asyncio.sleep(max(0.0, t0 + (i + 1) / 60 - time.perf_counter()))
    await asyncio.sleep(1.5)
    renders1 = frame_renders(url)
    lat, missed = [], 0
    arrivals = [sorted(f.arrivals) for f in followers]
    for seq, t in sent.items():
        worst = 0.0
        for arr in arrivals:
            ts = [ta for (s, ta) in arr if s >= seq and ta >= t]
            if not ts:
                worst = None
                break
            worst = max(worst, min(ts) - t)
        if worst is None:
            missed += 1
        else:
            lat.append(worst * 1e3)
    # the distinct states that reached anyone (a state every socket skipped, latest wins, is
    # rendered for nobody)
    got = presenter_frames + [x for f in followers for x in f.sizes]
    delivered = {states[s] for s, _ in got if s in states}
    delivered_sized = {(states[s], size) for s, size in got if s in states}
    # the state alone: presenter input to the newest state at the last follower (no frame)
    state_lat = []
    for seq, t in sent.items():
        worst = 0.0
        for f in followers:
            ts = [ta for (s, ta) in f.state_times if s >= seq and ta >= t]
            if not ts:
                worst = None
                break
            worst = max(worst, min(ts) - t)
        if worst is not None:
            state_lat.append(worst * 1e3)
    out = {"p50": _pct(lat, 50), "p95": _pct(lat, 95), "missed": missed, "inputs": len(sent),
           "state_p95": _pct(state_lat, 95),
           "frames_per_follower": float(np.mean([len(a) for a in arrivals])),
           "states_per_follower": float(np.mean([f.states for f in followers]))}
    if renders0 is not None and renders1 is not None:
        out["renders_per_state"] = (renders1 - renders0) / max(1, len(delivered))
        out["renders_per_state_and_size"] = (renders1 - renders0) / max(1, len(delivered_sized))
    for t in drains:
        t.cancel()
    await p.close()
    await pframes.close()
    await asyncio.gather(*(f.close() for f in followers), return_exceptions=True)
    return out


async def _applies_beside_a_blocked_follower(n: int) -> float:
    """ms per update applied (the memory store) with one follower blocked and one taking each state."""
    room = Room("t" * 32, "http://127.0.0.1/", LocalClassroomStore())
    gate = asyncio.Event()

    async def blocked(text):
        await gate.wait()

    async def fast(text):
        pass
    await room.join(blocked, "10.0.0.1")
    await room.join(fast, "10.0.0.2")
    t0 = time.perf_counter()
    for i in range(n):
        await room.store.apply({"seq": i, "demos": {DEMO: {"params": {"roughness": 0.05 + (i % 180) / 200}, "ui": {}}}})
        await asyncio.sleep(0)  # one update per turn of the loop, as from a socket
    ms = (time.perf_counter() - t0) * 1e3 / n
    gate.set()
    return ms


def bench_classroom(results: dict, events: int = 240, counts=(30, 100, 300)):
    results["classroom_apply_ms"] = asyncio.run(_applies_beside_a_blocked_follower(2000))
    with served(classroom=True) as url:
        if not url.presenter:
            raise SystemExit("bench: the server did not print a presenter link")
        token = url.presenter.split("#presenter=", 1)[1]
        # baseline in the same run: one presenter and a single follower
        one = asyncio.run(_drive(url, token, 1, events, run=0))
        results["classroom_1_follower_ms_p95"] = one["p95"]
        best = 0
        for k, n in enumerate(counts):
            r = asyncio.run(_drive(url, token, n, events, run=k + 1))
            results[f"classroom_{n}_followers_ms_p50"] = r["p50"]
            results[f"classroom_{n}_followers_ms_p95"] = r["p95"]
            results[f"classroom_{n}_followers_missed"] = r["missed"]
            results[f"classroom_{n}_followers_state_ms_p95"] = r["state_p95"]
            results[f"classroom_{n}_followers_frames_each"] = r["frames_per_follower"]
            if n == 30:
                results["classroom_renders_per_state"] = r.get("renders_per_state")
                results["classroom_renders_per_state_and_size"] = r.get("renders_per_state_and_size")
            # every size is tried (how it degrades is worth seeing); the max is the largest of an
            # unbroken run of passes from the smallest
            if r["p95"] is not None and r["p95"] < 100 and not r["missed"] and best == (counts[k - 1] if k else 0):
                best = n
        results["classroom_followers_max"] = best


if __name__ == "__main__":
    res: dict = {}
    bench_classroom(res)
    print(json.dumps(res, indent=2))
