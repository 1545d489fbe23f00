"""Classroom mode: the audience follows the lecturer live, demo state included.

`pbr-lecture serve --classroom` prints two addresses: the presenter's, carrying a secret token
(in the URL fragment, which browsers never send to a server, so it reaches no log), and the
audience's, without it. The state the room shares lives behind `ClassroomStore`:

    current slide (id, indices, fragment), pace (lecturer- or student-paced), per demo its
    parameters (the soloed term is the `view` parameter) and page state (`ui`: comparison shown,
    the probed pixel), and per demo its plot pins; each demo and pin set with the version it
    last changed

Only the socket that showed the token may change it (`apply`); every socket is told the newest
state (`subscribe`). The frames of the lecturer's current demo are pushed (below) through the
server's scheduler, which renders identical (params, size, quality) requests once and sends the
same bytes to every waiter, so a room costs one render per state and size however many follow;
any other frame a follower shows it asks for through the normal `/ws` frame path.

Latest wins per follower: each follower socket has one sender task that, when woken, sends the
difference between what that follower last received and the newest state; a follower whose
connection is slow simply skips the states it could not take (never a backlog), and the
presenter's `apply` never waits for any follower.

Pushed frames: a follower may ask for the lecturer's frames on its classroom socket
(``{type: "frames", size: N}``). Then the room itself asks the server for the frame of each new
state of the lecturer's current demo, once per size (a draft of at most DRAFT_SIZE px while the
state changes, the full size once it rests), and sends the same bytes to every following socket
of that size right after the state: one message per state per follower, and nothing to ask.

A Redis implementation for several server processes behind a load balancer (`make cluster`)
plugs in as another `ClassroomStore`, with the same merge (`merge_update`):

    current()          GET room:<name>:state (JSON), or the empty state
    apply(update)      WATCH room:<name>:state; GET; merge_update(); MULTI; SET; PUBLISH
                       room:<name>:updates <the new state's JSON>; EXEC (retry on a conflict)
                       (or one Lua script doing the same), then return the new state
    subscribe(cb)      one pub/sub listener task per process on room:<name>:updates, calling
                       cb(state) for each message, in this process's event loop
    set_member(id, s)  HSET room:<name>:members <process>:<id> <status> (and HDEL when s is
                       None); each process refreshes its members every few seconds with a TTL'd
                       key room:<name>:alive:<process>, so a crashed process's members expire
    counts()           HVALS room:<name>:members, counted by status (alive processes only)

`Room` (this process's sockets: the token check, the rate limit on wrong tokens, the per
follower senders) is the same whichever store holds the state: `Room(token, audience_url,
store=RedisClassroomStore(...))`.
"""
from __future__ import annotations

import abc
import asyncio
import copy
import hmac
import json
import secrets
import socket
import struct
import time
from typing import Any, Callable

from fastapi import WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse, Response

PACES = ("lecturer", "student")
STATUSES = ("following", "detached", "presenter")
MAX_UI_BYTES = 8 * 1024          # one demo's page state (comparison shown, probed pixel), as JSON
MAX_PINS_BYTES = 256 * 1024      # one demo's plot pins (plot data), as JSON
MAX_MESSAGE = 1024 * 1024        # one classroom message
COUNTS_EVERY_S = 0.25            # the presenter's follower counts are sent at most this often
PUSH_DRAG_S = 0.12               # states closer than this: the lecturer drags, pushed frames are drafts
PUSH_REST_S = 0.13               # this long after the last state, the full-size frame is pushed
PUSH_DRAFT_SIZE = 320            # a pushed draft's largest size (the page's drafts are this size too)
PUSH_SIZES = (64, 1024)          # the sizes a follower may ask for


class ClassroomError(ValueError):
    """A classroom message that cannot be applied; the text names what was wrong."""


def empty_state() -> dict:
    return {"version": 0, "seq": None, "pace": "lecturer", "slide": None, "demos": {}, "pins": {}}


# -- validation and merge (shared by every store) ---------------------------------------------------
def _int(v, name, lo, hi):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ClassroomError(f"{name}={str(v)[:20]!r} is not allowed: an integer from {lo} to {hi}")
    return v


def validate_update(update: Any, demos: dict, slide_ids: list[str]) -> dict:
    """A presenter's update, checked: {slide?, pace?, demos?: {id: {params, ui?}}, pins?: {id:
    {plot kind: [data]}}, seq?}.

    ``demos`` maps demo ids to lecture.slides.Demo (their params are validated by the slide's own
    declaration, the same check as a frame request); ``slide_ids`` are the deck's slide ids."""
    from .params import ParamError
    if not isinstance(update, dict):
        raise ClassroomError("update must be an object {slide, pace, demos}")
    unknown = set(update) - {"type", "slide", "pace", "demos", "pins", "seq"}
    if unknown:
        raise ClassroomError(f"update has unknown fields {', '.join(sorted(unknown))[:80]}: "
                             "allowed slide, pace, demos, pins, seq")
    out: dict = {}
    if "seq" in update:
        out["seq"] = _int(update["seq"], "seq", 0, 2 ** 53)
    if "pace" in update:
        if update["pace"] not in PACES:
            raise ClassroomError(f"pace={str(update['pace'])[:20]!r} is not allowed: one of {', '.join(PACES)}")
        out["pace"] = update["pace"]
    if "slide" in update:
        s = update["slide"]
        if not isinstance(s, dict) or s.get("id") not in slide_ids:
            raise ClassroomError("slide must be {id, h, v, f} with the id of a slide of this deck")
        out["slide"] = {"id": s["id"], "h": _int(s.get("h", 0), "slide.h", 0, 10_000),
                        "v": _int(s.get("v", 0), "slide.v", 0, 10_000),
                        "f": _int(s.get("f", -1), "slide.f", -1, 1000)}
    if "demos" in update:
        ds = update["demos"]
        if not isinstance(ds, dict):
            raise ClassroomError("demos must be an object {demo id: {params, ui}}")
        out["demos"] = {}
        for demo_id, entry in ds.items():
            if demo_id not in demos:
                raise ClassroomError(f"unknown demo {str(demo_id)[:40]!r}: allowed {', '.join(demos)}")
            if not isinstance(entry, dict) or not isinstance(entry.get("params", {}), dict):
                raise ClassroomError(f"demos.{demo_id} must be {{params: {{name: value}}, ui: {{...}}}}")
            params = entry.get("params", {})
            try:
                demos[demo_id].validate(params)
            except ParamError as e:
                raise ClassroomError(f"demos.{demo_id}: {e}") from None
            ui = entry.get("ui", {})
            if not isinstance(ui, dict) or len(json.dumps(ui)) > MAX_UI_BYTES:
                raise ClassroomError(f"demos.{demo_id}.ui must be an object of at most {MAX_UI_BYTES} bytes as JSON")
            out["demos"][demo_id] = {"params": params, "ui": ui}
    if "pins" in update:
        # plot pins change rarely and weigh more: apart from the demos, so a slider's 60 updates a
        # second do not carry them
        ps = update["pins"]
        if not isinstance(ps, dict):
            raise ClassroomError("pins must be an object {demo id: {plot kind: [plot data, ...]}}")
        out["pins"] = {}
        for demo_id, pins in ps.items():
            if demo_id not in demos:
                raise ClassroomError(f"unknown demo {str(demo_id)[:40]!r} in pins: allowed {', '.join(demos)}")
            if not isinstance(pins, dict) or not all(isinstance(v, list) for v in pins.values()):
                raise ClassroomError(f"pins.{demo_id} must be an object {{plot kind: [plot data, ...]}}")
            if len(json.dumps(pins)) > MAX_PINS_BYTES:
                raise ClassroomError(f"pins.{demo_id} must be at most {MAX_PINS_BYTES} bytes as JSON")
            out["pins"][demo_id] = pins
    return out


def merge_update(state: dict, update: dict) -> dict:
    """The next state: ``update`` (validated) over ``state``, one version later. Each demo named
    in the update is replaced whole and stamped with the new version (so a follower can be sent
    only the demos that changed since the version it has)."""
    new = copy.deepcopy(state)
    new["version"] = state["version"] + 1
    new["seq"] = update.get("seq")
    if "pace" in update:
        new["pace"] = update["pace"]
    if "slide" in update:
        new["slide"] = update["slide"]
    for demo_id, entry in update.get("demos", {}).items():
        new["demos"][demo_id] = {**entry, "v": new["version"]}
    new.setdefault("pins", {})
    for demo_id, pins in update.get("pins", {}).items():
        new["pins"][demo_id] = {"pins": pins, "v": new["version"]}
    return new


def delta(state: dict, since: int) -> dict:
    """What a follower that has version ``since`` needs: everything but the unchanged demos."""
    return {"type": "state", "version": state["version"], "base": since, "seq": state["seq"],
            "pace": state["pace"], "slide": state["slide"],
            "demos": {k: v for k, v in state["demos"].items() if v["v"] > since},
            "pins": {k: v for k, v in state.get("pins", {}).items() if v["v"] > since}}


# -- where the state lives ----------------------------------------------------------------------
class ClassroomStore(abc.ABC):
    """One room's shared state. In process (`LocalClassroomStore`) or in Redis (see the module's
    docstring); `Room` works the same with either."""

    @abc.abstractmethod
    async def current(self) -> dict:
        """The whole current state (``empty_state()`` before the lecturer's first update)."""

    @abc.abstractmethod
    async def apply(self, update: dict) -> dict:
        """Merge a validated presenter update (``merge_update``), publish it, return the new state."""

    @abc.abstractmethod
    def subscribe(self, callback: Callable[[dict], None]) -> Callable[[], None]:
        """Call ``callback(state)`` after every applied update (from any process); returns the
        function that unsubscribes."""

    @abc.abstractmethod
    async def set_member(self, member_id: str, status: str | None) -> None:
        """Record one socket's status (``following``, ``detached``, ``presenter``); None drops it."""

    @abc.abstractmethod
    async def counts(self) -> dict:
        """How many sockets have each status, over every process serving the room."""


class LocalClassroomStore(ClassroomStore):
    """The state in this process: one server serves the room."""

    def __init__(self):
        self._state = empty_state()
        self._subscribers: list[Callable[[dict], None]] = []
        self._members: dict[str, str] = {}

    async def current(self) -> dict:
        return self._state

    async def apply(self, update: dict) -> dict:
        self._state = merge_update(self._state, update)
        for cb in list(self._subscribers):
            cb(self._state)
        return self._state

    def subscribe(self, callback):
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback) if callback in self._subscribers else None

    async def set_member(self, member_id, status):
        if status is None:
            self._members.pop(member_id, None)
        else:
            self._members[member_id] = status

    async def counts(self) -> dict:
        out = {s: 0 for s in STATUSES}
        for s in self._members.values():
            out[s] += 1
        return out


# -- this process's sockets -----------------------------------------------------------------------
class WrongTokens:
    """Repeated wrong tokens from one address are slowed: the n-th wrong try in a row waits
    0.25 * 2^(n-1) s (at most 8 s) before its answer, and tries from one address are answered one
    at a time. A right token clears the count."""

    def __init__(self, base_s: float = 0.25, max_s: float = 8.0, forget_s: float = 600.0):
        self.base_s, self.max_s, self.forget_s = base_s, max_s, forget_s
        self.fails: dict[str, tuple[int, float]] = {}
        self.locks: dict[str, asyncio.Lock] = {}

    def lock(self, addr: str) -> asyncio.Lock:
        return self.locks.setdefault(addr, asyncio.Lock())

    def delay(self, addr: str) -> float:
        n, t = self.fails.get(addr, (0, 0.0))
        if not n or time.monotonic() - t > self.forget_s:
            return 0.0
        return min(self.max_s, self.base_s * 2 ** (n - 1))

    def failed(self, addr: str):
        n, t = self.fails.get(addr, (0, 0.0))
        if time.monotonic() - t > self.forget_s:
            n = 0
        self.fails[addr] = (n + 1, time.monotonic())
        if len(self.fails) > 10_000:  # bounded: forget the oldest addresses
            for a, _ in sorted(self.fails.items(), key=lambda kv: kv[1][1])[:5000]:
                self.fails.pop(a, None)
                self.locks.pop(a, None)

    def succeeded(self, addr: str):
        self.fails.pop(addr, None)


class Member:
    """One classroom socket: a follower (the default) or, once it showed the token, a presenter."""

    def __init__(self, room: "Room", send_text: Callable, addr: str, send_bytes: Callable | None = None):
        self.room, self.send_text, self.addr, self.send_bytes = room, send_text, addr, send_bytes
        self.id = secrets.token_hex(8)
        self.role = "follower"
        self.status = "following"
        self.sent_version = -1          # -1: nothing sent yet (a late joiner gets everything)
        self.push: int | None = None    # the size of the pushed frames it asked for (None: none)
        self.sent_frame = -1            # the number of the last pushed frame it was sent
        self.wake = asyncio.Event()
        self.closed = False
        self.task: asyncio.Task | None = None

    async def run_sender(self):
        """Latest wins: send the newest state whenever woken; states that came while a send was
        under way are folded into the next one."""
        try:
            while not self.closed:
                await self.wake.wait()
                self.wake.clear()
                state = self.room.state
                # presenters send the state; they are sent only the counts
                if self.role != "presenter" and state["version"] > self.sent_version:
                    text = self.room.delta_text(max(self.sent_version, 0))
                    self.sent_version = state["version"]
                    await self.send_text(text)
                # then the newest pushed frame of its size, if newer than the one it has
                if self.push and self.role != "presenter" and self.status == "following":
                    f = self.room.frames.get(self.push)
                    if f is not None and f[0] > self.sent_frame:
                        self.sent_frame = f[0]
                        await self.send_bytes(f[1])
                if self.role == "presenter" and self.room.counts_text is not None:
                    await self.send_text(self.room.counts_text)
        except Exception:  # noqa: BLE001 - the socket went away; the endpoint closes the member
            self.closed = True


class Room:
    """The classroom of this server process: the token, the audience address, the members."""

    def __init__(self, token: str, audience_url: str, store: ClassroomStore | None = None,
                 presenter_url: str | None = None):
        self.token = token
        self.audience_url = audience_url
        self.presenter_url = presenter_url
        self.store = store or LocalClassroomStore()
        self.state = empty_state()
        self.members: dict[str, Member] = {}
        self.wrong = WrongTokens()
        self._delta_cache: tuple[int, dict[int, str]] = (-1, {})
        self.counts_text: str | None = None
        self._counts_task: asyncio.Task | None = None
        self._unsubscribe = None
        # pushed frames: ``frame_source(view, params, size, draft, info)`` asks the server for a
        # frame (latest wins per size) and later calls ``frame_ready(info, meta, data, busy)``
        self.frame_source: Callable | None = None
        self.frames: dict[int, tuple[int, bytes, int, bool]] = {}  # size -> (number, message, version, draft)
        self._frame_no = 0
        self._last_state_t = -1e9
        self._rest = None

    async def start(self):
        self.state = await self.store.current()
        self._unsubscribe = self.store.subscribe(self.on_state)

    def stop(self):
        if self._unsubscribe:
            self._unsubscribe()

    # the state, as followers get it
    def on_state(self, state: dict):
        self.state = state
        if self.frame_source is not None:
            now = time.monotonic()
            moving, self._last_state_t = now - self._last_state_t < PUSH_DRAG_S, now
            self.push_frames(draft=moving)
            if self._rest is not None:
                self._rest.cancel()
            if moving:  # the lecturer drags: the full-size frame once the state rests
                self._rest = asyncio.get_running_loop().call_later(PUSH_REST_S, self.push_frames, False)
        for m in self.members.values():
            m.wake.set()

    # pushed frames
    def push_sizes(self) -> set[int]:
        return {m.push for m in self.members.values()
                if m.push and m.role != "presenter" and m.status == "following"}

    def push_frames(self, draft: bool = False, sizes=None):
        """Ask for the frame of the lecturer's current demo in the current state, for every size
        a following socket asked for (or only ``sizes``)."""
        slide = (self.state.get("slide") or {}).get("id")
        entry = self.state["demos"].get(slide) if slide else None
        if entry is None or self.frame_source is None:
            return
        info = {"type": "frame", "view": slide, "seq": self.state["seq"], "version": self.state["version"],
                "slot": "main", "push": True}
        for size in (sizes if sizes is not None else self.push_sizes()):
            self.frame_source(slide, entry["params"], min(size, PUSH_DRAFT_SIZE) if draft else size, draft,
                              {**info, "for": size, "draft": draft})

    def frame_ready(self, info: dict, meta: dict, data: bytes, busy: bool):
        """A pushed frame came back: one message for every follower of its size."""
        size = info["for"]
        cur = self.frames.get(size)
        if cur is not None and (cur[2] > info["version"] or (cur[2] == info["version"] and not cur[3] and info["draft"])):
            return  # an older state's frame, or a draft after its state's resting frame
        h = json.dumps({**info, **meta, "busy": busy}, separators=(",", ":")).encode()
        self._frame_no += 1
        self.frames[size] = (self._frame_no, struct.pack("<I", len(h)) + h + data, info["version"], info["draft"])
        wanted = self.push_sizes()
        for k in [k for k in self.frames if k not in wanted]:
            del self.frames[k]  # nobody takes that size any more
        for m in self.members.values():
            if m.push == size:
                m.wake.set()

    def delta_text(self, since: int) -> str:
        """One JSON text per (version, since): followers that keep up share one serialisation."""
        version, texts = self._delta_cache
        if version != self.state["version"]:
            self._delta_cache = (self.state["version"], texts := {})
        if since not in texts:
            texts[since] = json.dumps(delta(self.state, since), separators=(",", ":"))
        return texts[since]

    # the token
    def token_ok(self, given) -> bool:
        return isinstance(given, str) and hmac.compare_digest(given.encode(), self.token.encode())

    # members
    async def join(self, send_text: Callable, addr: str, send_bytes: Callable | None = None) -> Member:
        if self._unsubscribe is None:
            await self.start()
        m = Member(self, send_text, addr, send_bytes)
        self.members[m.id] = m
        await self.store.set_member(m.id, m.status)
        m.task = asyncio.create_task(m.run_sender())
        m.wake.set()  # a late joiner starts from the current state
        self.counts_changed()
        return m

    async def leave(self, m: Member):
        m.closed = True
        m.wake.set()
        self.members.pop(m.id, None)
        await self.store.set_member(m.id, None)
        if m.task:
            m.task.cancel()
        self.counts_changed()

    def counts_changed(self):
        """The presenters' counts, at most every COUNTS_EVERY_S (a room joining at once is one message)."""
        if self._counts_task is None or self._counts_task.done():
            self._counts_task = asyncio.create_task(self._send_counts())

    async def _send_counts(self):
        await asyncio.sleep(COUNTS_EVERY_S)
        c = await self.store.counts()
        self.counts_text = json.dumps({"type": "counts", **c})
        for m in self.members.values():
            if m.role == "presenter":
                m.wake.set()

    async def on_message(self, m: Member, text: str, demos: Callable[[], dict], slide_ids: Callable[[], list]):
        """One message from a classroom socket. Returns the reply to send on it, or None."""
        if len(text) > MAX_MESSAGE:
            return {"type": "error", "message": f"message of {len(text)} bytes is too large: at most {MAX_MESSAGE}"}
        try:
            msg = json.loads(text)
        except (ValueError, RecursionError):
            return {"type": "error", "message": "message is not valid JSON"}
        if not isinstance(msg, dict):
            return {"type": "error", "message": "message must be a JSON object with a type"}
        kind = msg.get("type")
        if kind == "hello":
            return await self._hello(m, msg)
        if kind == "status":
            if m.role == "presenter":
                return {"type": "error", "message": "the presenter has no follower status"}
            if msg.get("status") not in ("following", "detached"):
                return {"type": "error", "message": "status must be following or detached"}
            if msg["status"] != m.status:
                m.status = msg["status"]
                await self.store.set_member(m.id, m.status)
                self.counts_changed()
                if m.status == "following" and m.push:
                    self._push_to(m)
            return None
        if kind == "frames":
            size = msg.get("size")
            if size is not None and (isinstance(size, bool) or not isinstance(size, int)
                                     or not PUSH_SIZES[0] <= size <= PUSH_SIZES[1]):
                return {"type": "error", "request_type": "frames",
                        "message": f"size={json.dumps(size)[:20]} is not allowed: an integer from {PUSH_SIZES[0]} "
                                   f"to {PUSH_SIZES[1]}, or null for no pushed frames"}
            if m.send_bytes is None:
                return {"type": "error", "request_type": "frames", "message": "this socket cannot take frames"}
            # a few sizes only (multiples of 64): each size is one render per state for the room
            m.push = min(PUSH_SIZES[1], -(-size // 64) * 64) if size else None
            if m.push:
                self._push_to(m)
            return None
        if kind == "update":
            if m.role != "presenter":
                return {"type": "error", "request_type": "update", "refused": True,
                        "message": "refused: only the presenter (who opened the presenter link with "
                                   "its token) can change the classroom state"}
            try:
                update = validate_update(msg, demos(), slide_ids())
            except ClassroomError as e:
                return {"type": "error", "request_type": "update", "message": str(e)}
            await self.store.apply(update)
            return None
        return {"type": "error", "message": f"type={str(kind)[:20]!r} is not allowed: one of hello, status, update, frames"}

    def _push_to(self, m: Member):
        """A follower that starts taking frames gets the current one at once (a late joiner)."""
        m.sent_frame = -1
        f = self.frames.get(m.push)
        if f is not None and f[2] == self.state["version"]:
            m.wake.set()
        else:
            self.push_frames(sizes=[m.push])

    async def _hello(self, m: Member, msg: dict):
        if "token" not in msg:
            return {"type": "hello", "role": m.role}
        async with self.wrong.lock(m.addr):
            wait = self.wrong.delay(m.addr)
            if wait:
                await asyncio.sleep(wait)
            if not self.token_ok(msg["token"]):
                self.wrong.failed(m.addr)
                return {"type": "error", "request_type": "hello", "refused": True,
                        "message": "wrong presenter token: this socket stays a follower "
                                   "(repeated wrong tokens from one address are answered more slowly)"}
            self.wrong.succeeded(m.addr)
        m.role, m.status = "presenter", "presenter"
        await self.store.set_member(m.id, m.status)
        self.counts_changed()
        return {"type": "hello", "role": "presenter"}


# -- set-up -------------------------------------------------------------------------------------------
def lan_address() -> str:
    """This machine's address on its network (no packet is sent: a UDP socket is only connected)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))
            return s.getsockname()[0]
        except OSError:
            return "127.0.0.1"


def make_room(host: str, port: int, store: ClassroomStore | None = None, token: str | None = None,
              audience_url: str | None = None) -> Room:
    """A room with a fresh token (or the one given: several processes serving one room share it);
    the audience's address is the one given (e.g. the load balancer's), else this server's, with
    this machine's network address when the server listens on every interface."""
    if audience_url is None:
        shown = lan_address() if host in ("0.0.0.0", "::", "") else host
        if ":" in shown:
            shown = f"[{shown}]"
        audience_url = f"http://{shown}:{port}/"
    token = token or secrets.token_urlsafe(24)
    return Room(token, audience_url, store, presenter_url=f"{audience_url}#presenter={token}")


def qr_svg(url: str) -> bytes:
    """The audience address as a QR code (segno), an SVG that scales to any size."""
    import segno
    import io
    buf = io.BytesIO()
    segno.make(url, error="m").save(buf, kind="svg", scale=8, border=2, dark="#000", light="#fff",
                                    xmldecl=False, svgclass="qr", lineclass=None)
    return buf.getvalue()


def mount(app, room: Room, demos: Callable[[], dict], slide_ids: Callable[[], list],
          origin_ok: Callable | None = None):
    """The classroom's routes on the app: /classroom/ws (state sync), /api/classroom (the
    audience address and counts; public) and /api/classroom/qr.svg. No route ever shows the token."""

    @app.get("/api/classroom")
    async def classroom_info():
        return JSONResponse({"audience_url": room.audience_url, "qr": "/api/classroom/qr.svg",
                             **(await room.store.counts())}, headers={"Cache-Control": "no-store"})

    svg = qr_svg(room.audience_url)

    @app.get("/api/classroom/qr.svg")
    async def classroom_qr():
        return Response(svg, media_type="image/svg+xml")

    @app.websocket("/classroom/ws")
    async def classroom_ws(ws: WebSocket):
        if not _same_origin(ws) and not (origin_ok and origin_ok(ws)):
            await ws.close(code=1008, reason="cross-origin classroom socket refused")
            return
        await ws.accept()
        addr = ws.client.host if ws.client else "?"
        m = await room.join(ws.send_text, addr, ws.send_bytes)
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                if message.get("text") is None:
                    reply = {"type": "error", "message": "binary messages are not accepted: send JSON text"}
                else:
                    reply = await room.on_message(m, message["text"], demos, slide_ids)
                if reply is not None:
                    await ws.send_text(json.dumps(reply))
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            await room.leave(m)

    return app


def _same_origin(ws) -> bool:
    origin = ws.headers.get("origin")
    if origin is None:          # not a browser (the bench's followers, curl): no page can be behind it
        return True
    host = ws.headers.get("host", "")
    return origin.split("://", 1)[-1].rstrip("/") == host
