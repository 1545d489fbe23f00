"""One room in this process: the presenter's token (in the URL fragment, which browsers never
send to a server, so it reaches no log) and the rate limit on wrong tokens, the members and
their pace, and one sender task per follower socket that sends the difference between what that
follower last received and the newest state (latest wins: a slow follower skips states, never a
backlog; the presenter's `apply` never waits for a follower).

Pushed frames: a follower may ask for the lecturer's frames (``{type: "frames", size: N}``); the
room asks the server for the frame of each new state of the lecturer's current demo, once per
size (a draft while the state changes, the full size once it rests), and sends the same bytes to
every following socket of that size: a room costs one render per state and size.

Hand-ins: a student's page hands in its exercise's BRDF (``{type: "handin", view, source}``): the
text is bounded and parsed here (pure text; a refused one gets the parser's message and line), at
most one hand-in per socket every HANDIN_EVERY_S, kept in the store (the last MAX_HANDINS of the
room) as "hand-in N" with its time, and checked against the lecture's term by the server
(``check_source``), never compiled in this process. The presenters are sent the list
(``{type: "handins"}``); a presenter shows one (``{type: "show", n, params}``, ``n: null`` stops):
it goes into the state (``shown``) and the pushed frames of its demo are drawn with it. A shown
BRDF whose frame fails or hangs (its worker is replaced) is taken off the room at once.
"""
from __future__ import annotations

import asyncio
import hmac
import io
import json
import secrets
import socket
import struct
import time
from typing import Callable

import segno

from lecture.classroom.state import (
    COUNTS_EVERY_S,
    HANDIN_EVERY_S,
    MAX_HANDINS,
    MAX_MESSAGE,
    PUSH_DRAFT_SIZE,
    PUSH_DRAG_S,
    PUSH_REST_S,
    PUSH_SIZES,
    ClassroomError,
    delta,
    empty_state,
    validate_update,
)
from lecture.classroom.store import ClassroomStore, LocalClassroomStore
from lecture.model import brdffile
from lecture.model.brdffile import BrdfError
from lecture.model.params import ParamError, validate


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
        self.handin_at = -1e9           # when it last handed in (monotonic)
        self.sent_handins = -1          # presenters: the version of the hand-ins list last sent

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
                h = self.room.handins_text
                if self.role == "presenter" and h is not None and h[0] != self.sent_handins:
                    self.sent_handins = h[0]
                    await self.send_text(h[1])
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
        # hand-ins: ``check_source(brdf, view, n)`` asks the server to check one (it calls
        # ``handin_checked`` later); the presenters' list; the shown hand-in's parsed BRDF
        self.check_source: Callable | None = None
        self.handins_text: tuple[int, str] | None = None
        self._handins_v = -1
        self.shown: dict | None = None
        self.shown_brdf = None
        self._shown_v = -1
        self._tasks: set[asyncio.Task] = set()
        self._handins_lock = asyncio.Lock()

    async def start(self):
        self.on_state(await self.store.current())  # the shown hand-in, the presenters' list
        self._unsubscribe = self.store.subscribe(self.on_state)

    def stop(self):
        if self._unsubscribe:
            self._unsubscribe()

    def _task(self, coro):
        t = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(t)  # kept until done (the loop holds tasks weakly)
        t.add_done_callback(self._tasks.discard)

    # the state, as followers get it
    def on_state(self, state: dict):
        self.state = state
        # an update of the hand-ins list alone changes no frame
        handins_only = state.get("handins") == state["version"] != (state.get("shown") or {}).get("v")
        if state.get("handins", 0) != self._handins_v:
            self._handins_v = state.get("handins", 0)
            self._task(self._send_handins())
        shown = state.get("shown") or {"handin": None, "v": 0}
        if shown["v"] != self._shown_v:
            was = self.shown["n"] if self.shown else None
            self._shown_v, self.shown = shown["v"], shown["handin"]
            if self.shown is None:
                self.shown_brdf = None
            elif self.shown_brdf is None or self.shown_brdf.digest != self.shown["digest"]:
                try:  # pure text, accepted at hand-in: parsed again in every process
                    self.shown_brdf = brdffile.parse(self.shown["source"], self.shown["label"])
                except BrdfError:
                    self.shown, self.shown_brdf = None, None
            if (self.shown["n"] if self.shown else None) != was:
                self._task(self._send_handins())  # the presenters' list says which is shown
        if self.frame_source is not None and not handins_only:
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
        params, brdf = entry["params"], None
        if self.shown is not None and self.shown_brdf is not None and self.shown["view"] == slide:
            # the shown hand-in as f_r, with its own parameters' values
            params, brdf = {**params, **self.shown["params"]}, self.shown_brdf
            info["handin"] = self.shown["n"]
        for size in (sizes if sizes is not None else self.push_sizes()):
            self.frame_source(slide, params, min(size, PUSH_DRAFT_SIZE) if draft else size, draft,
                              {**info, "for": size, "draft": draft}, brdf)

    def frame_ready(self, info: dict, meta: dict, data: bytes, busy: bool):
        """A pushed frame came back: one message for every follower of its size."""
        size = info["for"]
        cur = self.frames.get(size)
        stale = cur is not None and (cur[2] > info["version"] or
                                     (cur[2] == info["version"] and not cur[3] and info["draft"]))
        if stale:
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

    def frame_failed(self, info: dict, message: str):
        """A pushed frame of a shown hand-in failed (it did not compile, or hung and its worker was
        replaced): it is taken off the room, and marked so that it cannot be shown again."""
        n = info.get("handin")
        if n is None or self.shown is None or self.shown["n"] != n:
            return
        self.shown = None  # no more frames with it from this process meanwhile
        self._task(self._unshow(n, message))

    async def _unshow(self, n: int, message: str):
        await self.store.update_handin(n, {"status": "broken", "message": message[:300]})
        cur = await self.store.current()
        if (cur.get("shown") or {}).get("handin") and cur["shown"]["handin"]["n"] == n:
            await self.store.apply({"shown": None, "handins": True})
        else:
            await self.store.apply({"handins": True})

    def handin_checked(self, n: int, fields: dict):
        """The server's check of hand-in n: {status: passed|failed|broken, verdict?, message?}."""
        self._task(self._checked(n, fields))

    async def _checked(self, n: int, fields: dict):
        if await self.store.update_handin(n, fields) is not None:
            await self.store.apply({"handins": True})

    async def _send_handins(self):
        """The presenters' list: every hand-in kept, with its text, and which one is shown."""
        async with self._handins_lock:  # one at a time: the last one sent is the newest
            items = await self.store.handins()
            shown = self.shown
            text = json.dumps({"type": "handins", "items": items, "max": MAX_HANDINS,
                               "shown": shown["n"] if shown else None,
                               "shown_params": shown["params"] if shown else None})
            self.handins_text = ((self.handins_text or (0,))[0] + 1, text)
        for m in self.members.values():
            if m.role == "presenter":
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
        if kind == "handin":
            return await self._handin(m, msg, demos())
        if kind == "show":
            return await self._show(m, msg, demos())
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
        return {"type": "error",
                "message": f"type={str(kind)[:20]!r} is not allowed: one of hello, status, update, frames, "
                           "handin, show"}

    async def _handin(self, m: Member, msg: dict, demos: dict):
        """A student's BRDF for the lecturer: checked here as text, kept, then checked by the server."""
        def refused(message, errors=None):
            return {"type": "error", "request_type": "handin", "message": message,
                    "errors": errors or [{"line": None, "message": message}]}
        view, source = msg.get("view"), msg.get("source")
        demo = demos.get(view) if isinstance(view, str) else None
        if demo is None or demo.exercise is None:
            return refused("view must be the id of an exercise's demo: "
                           f"{', '.join(k for k, d in demos.items() if d.exercise is not None) or 'none'}")
        if not isinstance(source, str):
            return refused("source must be the text of a .brdf file")
        wait = m.handin_at + HANDIN_EVERY_S - time.monotonic()
        if wait > 0:
            return refused(f"too many hand-ins: at most one every {HANDIN_EVERY_S:g} s from one page; "
                           f"hand in again in {wait:.0f} s")
        m.handin_at = time.monotonic()
        size = len(source.encode("utf-8", "surrogatepass"))
        if size > brdffile.MAX_EDITOR_BYTES:
            return refused(f"your BRDF of {size} bytes is too large: at most {brdffile.MAX_EDITOR_BYTES} bytes")
        try:
            brdf = brdffile.parse(source, "your BRDF")
        except BrdfError as e:
            return refused(f"not handed in: {e}", [e.public()])
        entry = await self.store.add_handin({
            "view": view, "source": source, "digest": brdf.digest, "bytes": size, "t": round(time.time()),
            "status": "checking" if self.check_source else "unchecked", "verdict": None, "message": None})
        await self.store.apply({"handins": True})
        if self.check_source is not None:
            self.check_source(brdf, view, entry["n"])
        return {"type": "handin", "ok": True, "n": entry["n"], "label": entry["label"], "view": view}

    async def _show(self, m: Member, msg: dict, demos: dict):
        """The presenter shows hand-in n to the room (its BRDF's own values in params), or none."""
        if m.role != "presenter":
            return {"type": "error", "request_type": "show", "refused": True,
                    "message": "refused: only the presenter can show a hand-in to the room"}
        n = msg.get("n")
        if n is None:
            await self.store.apply({"shown": None})
            return None
        if isinstance(n, bool) or not isinstance(n, int):
            return {"type": "error", "request_type": "show",
                    "message": f"n={str(n)[:20]!r} is not allowed: the number of a hand-in, or null to stop"}
        if self.shown is not None and self.shown["n"] == n:
            entry = self.shown  # the one shown, its values moved: the store is not asked again
        else:
            entry = next((e for e in await self.store.handins() if e["n"] == n), None)
        if entry is None:
            return {"type": "error", "request_type": "show",
                    "message": f"hand-in {n} is not kept: the room keeps its last {MAX_HANDINS} hand-ins"}
        if entry.get("status") == "broken":
            return {"type": "error", "request_type": "show",
                    "message": f"{entry['label']} cannot be shown: {entry.get('message') or 'it failed'}"}
        try:
            brdf = self.shown_brdf if entry is self.shown and self.shown_brdf else \
                brdffile.parse(entry["source"], entry["label"])
            params = validate(msg.get("params") or {}, {p.name: p for p in brdf.params})
        except (BrdfError, ParamError) as e:
            return {"type": "error", "request_type": "show", "message": f"{entry['label']}: {e}"}
        await self.store.apply({"shown": {"n": n, "label": entry["label"], "view": entry["view"],
                                          "source": entry["source"], "digest": entry["digest"],
                                          "status": entry.get("status"), "params": params}})
        return None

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
        m.sent_handins = -1
        self._task(self._send_handins())  # the hand-ins list, with the shown one's current values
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

    buf = io.BytesIO()
    segno.make(url, error="m").save(buf, kind="svg", scale=8, border=2, dark="#000", light="#fff",
                                    xmldecl=False, svgclass="qr", lineclass=None)
    return buf.getvalue()
