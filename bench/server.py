"""`make bench`, server section: many page-like clients at once, a killed worker, exports during a
drag, a flood from one client; each beside a single-client baseline measured in the same run.

A client sends what the page sends during a 60 Hz drag on the GGX slide (lecture/web/demo/demo.js and
demo/plotpanes.js): one frame in flight (a draft while the slider moves, sized as the page sizes it
to its measured cost, the full 512 px frame when it rests), each 2D plot (curve_D, polar) of a
newer state in the same message as the frame request, the 3D lobe once the slider rests. Latency
is from an input to the arrival of the first frame whose parameters are at least that new (what
the page's slider_to_paint measures, less the decode).
Clients run in separate processes (4 at most), never in the server's, on the same machine.
"""
from __future__ import annotations

import asyncio
import json
import multiprocessing as mp
import os
import signal
import struct
import threading
import time
import urllib.request
from typing import Callable

import numpy as np
import websockets

from tests.harness import served

DEMO, PLOTS = "ggx", ("curve_D", "polar")
HZ, REST_SIZE = 60.0, 512
# the page's draft sizing (lecture/web/demo/demo.js: DRAFT_BUDGET_MS, DRAFT_SIZES, nextDraftSize,
# measureDraft), with the time from the request to the frame's arrival as the cost (no decode here)
DRAFT_BUDGET_MS, DRAFT_SIZES = 20.0, (128, 192, 256, 320)
# PBR_BENCH_DRAFT=N: every client's drafts at N px, not sized to their cost (to compare the two)
FIXED_DRAFT = int(os.environ.get("PBR_BENCH_DRAFT", "0"))
DRAFT_START = FIXED_DRAFT or 320


def next_draft_size(size: int, cost_ms: float) -> int:
    i = DRAFT_SIZES.index(size)
    if cost_ms > DRAFT_BUDGET_MS and i > 0:
        return DRAFT_SIZES[i - 1]
    if i + 1 < len(DRAFT_SIZES) and cost_ms * (DRAFT_SIZES[i + 1] / size) ** 2 < 0.8 * DRAFT_BUDGET_MS:
        return DRAFT_SIZES[i + 1]
    return size


class DraftSize:
    """demo.js's draft state: the size, an average of its last costs, samples since the last step."""

    def __init__(self):
        self.size, self.cost, self.samples, self.seen = DRAFT_START, None, 0, []

    def measure(self, size: int, ms: float):
        if FIXED_DRAFT or size != self.size:
            return
        self.cost = ms if self.cost is None else 0.7 * self.cost + 0.3 * ms
        self.samples += 1
        if self.samples >= 3:
            nxt = next_draft_size(self.size, self.cost)
            if nxt != self.size:
                self.cost *= (nxt / self.size) ** 2
                self.size, self.samples = nxt, 0


def _roughness(cid: int, i: int) -> float:
    # every client its own values (no help from the shared cache), 4 decimals
    return round(0.05 + 0.9 * (0.5 + 0.5 * np.sin(cid * 0.77 + i / 11)), 4)


async def page_client(url: str, cid: int, seconds: float, t_start: float, on_frame=None) -> dict:
    inputs: list[tuple[int, float]] = []   # (version, time)
    frames: list[tuple[int, float]] = []   # (version rendered, arrival)
    busy = 0
    draft = DraftSize()
    sent_at: dict[int, tuple[float, int | None]] = {}  # seq -> (time sent, draft size or None)
    async with websockets.connect(url.replace("http://", "ws://") + "/ws", max_size=None) as ws:
        version = 0
        state = {"frame": None, "dirty_frame": False, "seq": 0,
                 "plots": {k: [None, -1] for k in PLOTS}}  # [seq in flight, version]
        sent_version: dict[int, int] = {}
        final_version = None
        done = asyncio.Event()

        def params():
            return {"roughness": _roughness(cid, version)}

        async def send_frame(rest=False):
            state["seq"] += 1
            msg = {"type": "frame", "view": DEMO, "seq": state["seq"], "params": params(),
                   "size": REST_SIZE if rest else draft.size}
            seq = state["seq"]
            sent_at[seq] = (time.perf_counter(), None if rest else draft.size)
            if not rest:
                msg["draft"] = True
            # the 2D plots of a newer state ride in the frame's message, as the page sends them
            plots = []
            for kind, st in state["plots"].items():
                if st[1] != version:
                    state["seq"] += 1
                    st[0], st[1] = state["seq"], version
                    plots.append({"plot": kind, "options": {}, "seq": state["seq"]})
            if plots:
                msg["plots"] = plots
            sent_version[seq] = version
            state["frame"] = seq
            state["dirty_frame"] = False
            await ws.send(json.dumps(msg))

        async def receiver():
            nonlocal busy
            async for m in ws:
                now = time.perf_counter()
                if isinstance(m, bytes):
                    n = struct.unpack("<I", m[:4])[0]
                    h = json.loads(m[4:4 + n])
                    if h["type"] == "frame":
                        v = sent_version.pop(h["seq"], None)
                        t_sent, size = sent_at.pop(h["seq"], (None, None))
                        if size is not None:
                            draft.measure(size, (now - t_sent) * 1e3)
                            draft.seen.append(h.get("size", size))
                        if v is not None:
                            frames.append((v, now))
                            busy += bool(h.get("busy"))
                            if on_frame:
                                on_frame(cid, now)
                        if h["seq"] == state["frame"]:
                            state["frame"] = None
                            if state["dirty_frame"]:
                                await send_frame(rest=final_version is not None)
                            elif final_version is not None and v == final_version and h.get("size") == REST_SIZE:
                                done.set()
                    continue
                h = json.loads(m)
                if h["type"] == "plot":
                    st = state["plots"][h["plot"]]
                    if h["seq"] == st[0]:
                        st[0] = None
                elif h["type"] == "error":
                    if state["frame"] == h.get("seq"):
                        state["frame"] = None
                        if final_version is not None:
                            await send_frame(rest=True)

        rx = asyncio.create_task(receiver())
        await asyncio.sleep(max(0.0, t_start - time.time()))
        t0 = time.perf_counter()
        n = int(seconds * HZ)
        for i in range(n):
            version = i + 1
            inputs.append((version, time.perf_counter()))
            if state["frame"] is None:
                await send_frame()
            else:
                state["dirty_frame"] = True
            await asyncio.sleep(max(0.0, t0 + (i + 1) / HZ - time.perf_counter()))
        # the slider rests: the full-size frame of the final state (and the lobe) must arrive
        final_version = version
        t_final = time.perf_counter()
        await asyncio.sleep(0.13)
        if state["frame"] is None:
            await send_frame(rest=True)
        else:
            state["dirty_frame"] = True
        await ws.send(json.dumps({"type": "lobe", "view": DEMO, "seq": 10 ** 9, "params": params(),
                                  "options": {"size": 320}}))
        try:
            await asyncio.wait_for(done.wait(), 30)
            final_ms = (time.perf_counter() - t_final) * 1e3
        except asyncio.TimeoutError:
            final_ms = None
        rx.cancel()
    lat = []
    fi = 0
    for v, t in inputs:
        while fi < len(frames) and frames[fi][0] < v:
            fi += 1
        if fi < len(frames):
            lat.append((frames[fi][1] - t) * 1e3)
    drag_frames = [t for v, t in frames if v <= (final_version or 0) and t <= t0 + seconds + 0.05]
    during = [t for t in (x for _, x in frames) if t0 <= t <= t0 + seconds]
    gap = float(np.diff([t0] + during).max() * 1e3) if during else float("inf")
    return {"lat": lat, "fps": len(drag_frames) / seconds, "gap_ms": gap, "final_ms": final_ms, "busy": busy,
            "draft_sizes": draft.seen,
            "frames": len(frames), "arrivals": [t for _, t in frames]}


def _group(url, cids, seconds, t_start, q):
    async def run():
        return await asyncio.gather(*(page_client(url, c, seconds, t_start) for c in cids))
    q.put(asyncio.run(run()))


_next_cid = [0]


def run_clients(url: str, n: int, seconds: float = 4.0, processes: int | None = None,
                during: tuple[float, Callable] | None = None) -> list[dict]:
    """n page-like clients dragging at once for ``seconds``, spread over a few processes. Every
    client of every run has its own id, so its own slider values: no run is served from the
    frames an earlier one left in the server's cache. ``during`` = (s, fn): fn() s into the drag."""
    processes = processes or min(4, n)
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    t_start = time.time() + 3.0 + 0.05 * n  # every process connected before the drag starts
    first, _next_cid[0] = _next_cid[0], _next_cid[0] + n
    groups = [list(range(first + i, first + n, processes)) for i in range(processes)]
    procs = [ctx.Process(target=_group, args=(url, g, seconds, t_start, q), daemon=True) for g in groups if g]
    for p in procs:
        p.start()
    if during is not None:
        threading.Timer(max(0.0, t_start + during[0] - time.time()), during[1]).start()
    out = []
    for _ in procs:
        out.extend(q.get(timeout=seconds + 120))
    for p in procs:
        p.join(10)
    return out


def _summary(results: dict, name: str, clients: list[dict]):
    lat = [x for c in clients for x in c["lat"]]
    finals = [c["final_ms"] for c in clients]
    results[f"{name}_ms_p50"] = float(np.percentile(lat, 50))
    results[f"{name}_ms_p95"] = float(np.percentile(lat, 95))
    results[f"{name}_fps_min"] = float(min(c["fps"] for c in clients))
    results[f"{name}_fps_total"] = float(sum(c["fps"] for c in clients))
    results[f"{name}_final_frames_missing"] = sum(f is None for f in finals)
    ok = [f for f in finals if f is not None]
    if ok:
        results[f"{name}_final_frame_ms_p95"] = float(np.percentile(ok, 95))
    results[f"{name}_busy_frames"] = int(sum(c["busy"] for c in clients))
    sizes = [x for c in clients for x in c.get("draft_sizes", [])]
    if sizes:  # the drafts' sizes as rendered (the page's measured size, or the server's busy shrink)
        results[f"{name}_draft_px_p50"] = float(np.percentile(sizes, 50))


def _cpu_s(pids) -> float:
    """CPU seconds (user + system, every thread) the processes have used so far; 0 for one gone."""
    tick, total = os.sysconf("SC_CLK_TCK"), 0.0
    for pid in pids:
        try:
            f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
            total += (int(f[11]) + int(f[12])) / tick
        except (OSError, IndexError, ValueError):
            pass
    return total


def _server_pids(url) -> list[int]:
    h = _health(url)
    workers = [p for pids in h["workers"].values() for p in pids]
    return ([h["pid"]] if "pid" in h else []) + workers


def _capacity_child(q, sizes, runs):
    """In a process of its own, as a render worker: the CPU time of one frame (render and JPEG) at
    each size, and of one 2D plot, medians over ``runs`` new states."""
    from lecture.deck.slides import demo_of
    from lecture.serve import jobs

    jobs.init_offline_worker()
    demo = demo_of(DEMO)
    out = {}
    for size in sizes:
        ts = []
        for i in range(runs + 3):
            P = demo.validate({"roughness": 0.1 + 0.8 * i / (runs + 3)})
            t0 = time.process_time()
            jobs.job_frame(P, size, "jpeg", 75)
            ts.append((time.process_time() - t0) * 1e3)
        out[size] = float(np.median(ts[3:]))
    ts = []
    for i in range(runs):
        P = demo.validate({"roughness": 0.1 + 0.8 * i / runs})
        for kind in PLOTS:
            t0 = time.process_time()
            jobs.job_plot(kind, P, {})
            ts.append((time.process_time() - t0) * 1e3)
    out["plot"] = float(np.median(ts))
    q.put(out)


def capacity(results: dict, sizes=(128, 192, 256, 320, 512), runs: int = 40) -> dict:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=_capacity_child, args=(q, sizes, runs), daemon=True)
    proc.start()
    out = q.get(timeout=600)
    proc.join(30)
    for size in sizes:
        results[f"capacity_frame_cpu_ms_{size}"] = out[size]
    results["capacity_plot_cpu_ms"] = out["plot"]
    return out


def _health(url):
    with urllib.request.urlopen(url + "/healthz", timeout=10) as r:
        return json.loads(r.read())


def _wait_warm(url, timeout=120):
    t0 = time.monotonic()
    while not _health(url)["warm"] and time.monotonic() - t0 < timeout:
        time.sleep(0.2)


async def _kill_gap(url: str, kill: bool) -> float:
    """The longest gap between frames of one dragging client, a render worker SIGKILLed 1 s in."""
    pid = _health(url)["workers"]["render"][0]
    loop = asyncio.get_running_loop()
    if kill:
        loop.call_later(1.0, os.kill, pid, signal.SIGKILL)
    r = await page_client(url, 7, 2.5, time.time())
    arr = np.array(r["arrivals"])
    return float(np.diff(arr).max() * 1e3) if len(arr) > 1 else float("inf")


def _exports(url, n=2, size=4096):

    def one():
        with urllib.request.urlopen(f"{url}/api/export/{DEMO}.png?size={size}&roughness=0.3", timeout=600) as r:
            r.read()
    ts = [threading.Thread(target=one, daemon=True) for _ in range(n)]
    for t in ts:
        t.start()
    return ts


def bench_server(results: dict):
    with served() as url:
        _wait_warm(url)
        results["server_machine_note"] = ("clients run on the same 2-core machine as the server; the machine "
                                          "was shared with other work while measured")
        run_clients(url, 1, 1.0)  # warm the page path
        _summary(results, "server_1_client", run_clients(url, 1, 4.0))
        # each crowd with the server's side of it (its event loop and its workers): the cores it used
        # over the 4 s drag (it idles while the clients connect) and its CPU per frame delivered
        pids = _server_pids(url)
        for n in (20, 40):
            cpu0 = _cpu_s(pids)
            crowd = run_clients(url, n, 4.0)
            cpu = _cpu_s(pids) - cpu0
            _summary(results, f"server_{n}_clients", crowd)
            results[f"server_{n}_clients_server_cores"] = cpu / 4.0
            results[f"server_{n}_clients_server_cpu_ms_per_frame"] = cpu * 1e3 / max(1, sum(c["frames"] for c in crowd))
        results["worker_kill_gap_40_clients_baseline_ms"] = float(max(c["gap_ms"] for c in crowd))
        _summary(results, "server_1_client_after", run_clients(url, 1, 4.0))
        # a worker killed mid-drag: the longest gap between frames, and the same drag without a kill
        results["worker_kill_gap_baseline_ms"] = asyncio.run(_kill_gap(url, kill=False))
        gaps = []
        for _ in range(3):
            gaps.append(asyncio.run(_kill_gap(url, kill=True)))
            _wait_warm(url)
        results["worker_kill_gap_ms"] = float(np.median(gaps))
        results["worker_kill_gap_ms_max"] = float(max(gaps))
        # the same under the 40 clients' load: each client's longest gap between frames during its
        # drag, with a render worker SIGKILLed (or SIGSTOPped: hung until its deadline) 1.5 s in
        _wait_warm(url)
        for name, sig in (("kill", signal.SIGKILL), ("stop", signal.SIGSTOP)):
            pid = _health(url)["workers"]["render"][0]
            crowd = run_clients(url, 40, 4.0, during=(1.5, lambda pid=pid, sig=sig: os.kill(pid, sig)))
            g = [c["gap_ms"] for c in crowd]
            results[f"worker_{name}_gap_40_clients_ms"] = float(max(g))
            results[f"worker_{name}_gap_40_clients_ms_p50"] = float(np.median(g))
            results[f"worker_{name}_gap_40_clients_final_frames_missing"] = sum(c["final_ms"] is None for c in crowd)
            # what the fault added to the longest gap the same load has without it
            results[f"worker_{name}_gap_40_clients_added_ms"] = (results[f"worker_{name}_gap_40_clients_ms"]
                                                                 - results["worker_kill_gap_40_clients_baseline_ms"])
            _wait_warm(url)
        # the capacity model (docs/speed.md): a frame's CPU at each draft size in a worker, and what the
        # 40 clients' run spent per frame beyond its render: frames per core-second at each size, and
        # the students one core serves at 10 frames/s each
        cap = capacity(results)
        draft = results.get("server_40_clients_draft_px_p50", 128)
        near = min((s for s in cap if s != "plot"), key=lambda s: abs(s - draft))
        overhead = max(0.0, results["server_40_clients_server_cpu_ms_per_frame"] - cap[near])
        results["capacity_overhead_cpu_ms_per_frame"] = overhead
        for size in (s for s in cap if s != "plot"):
            fpcs = 1e3 / (cap[size] + overhead)
            results[f"capacity_frames_per_core_s_{size}"] = fpcs
            results[f"capacity_students_per_core_{size}"] = fpcs / 10.0
        # the model's check on the other crowd: its frames/s from the cores its server used
        d20 = results.get("server_20_clients_draft_px_p50", 128)
        s20 = min((s for s in cap if s != "plot"), key=lambda s: abs(s - d20))
        results["capacity_20_clients_fps_predicted"] = (results["server_20_clients_server_cores"]
                                                        * results[f"capacity_frames_per_core_s_{s20}"])
        # two 4096 px exports during a drag (they run in the heavy worker, SCHED_IDLE)
        threads = _exports(url)
        time.sleep(1.0)
        _summary(results, "server_1_client_during_exports", run_clients(url, 1, 4.0))
        for t in threads:
            t.join(600)
        _summary(results, "server_1_client_after_exports", run_clients(url, 1, 4.0))
