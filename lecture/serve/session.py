"""One page's socket: its messages parsed and checked (a bad one gets an error naming what is
wrong, on its own socket, and disturbs nothing else), each turned into a Job for the scheduler by
one builder per message type (``JOBS``), and the replies sent back as binary frames (a JSON
header, then the payload) in the order the page asked, the newest first.
"""
from __future__ import annotations

import asyncio
import json
import struct
import time
from collections import OrderedDict, deque

from fastapi import WebSocket, WebSocketDisconnect

from lecture.deck.slides import SLIDES_DIR, SlideError, load_deck
from lecture.gpu.lobe import text_px
from lecture.lab import ab, brdfplots
from lecture.model import brdffile
from lecture.model.brdffile import BrdfCompileError, BrdfError, BrdfFile
from lecture.model.params import VIEWS, ParamError, validate
from lecture.serve import jobs
from lecture.serve.metrics import Metrics
from lecture.serve.scheduler import Client, Job, Refused, Scheduler, busy_draft_size, params_key
from lecture.serve.workers import WorkerFailed

MAX_MESSAGE = 16 * 1024




class BadRequest(ValueError):
    pass


def _demos():
    deck = load_deck(SLIDES_DIR)  # the same tuple while no slide file changed: its dict is kept
    if _demos_of[0] is not deck:
        _demos_of[:] = [deck, {s.id: s.demo for s in deck if s.demo is not None}]
        _VALIDATED.clear()  # a slide changed: its declaration decides again
    return _demos_of[1]


def _demo(view) -> object:
    if not isinstance(view, str):
        raise BadRequest("view must be a string: the id of a demo slide")
    demos = _demos()
    if view not in demos:
        raise BadRequest(f"unknown view {view[:40]!r}: allowed {', '.join(demos)}")
    return demos[view]


def _int(msg, key, lo, hi, default=None):
    v = msg.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise BadRequest(f"{key}={v!r} is not allowed: an integer from {lo} to {hi}")
    return v


LIVE_DEADLINE_S = 3.0    # a frame, probe or plot job past this: its render worker is hung


LOBE_DEADLINE_S = 10.0


HEAVY_DEADLINE_S = 300.0


MAX_DIGITS = 20          # a JSON number longer than this is refused before it is converted


MAX_DEPTH = 16           # JSON nesting


MAX_BUNDLED = 4  # 2D plot requests one frame request may carry


class _TooLong(ValueError):
    pass


def _bounded_int(s: str):
    if len(s) > MAX_DIGITS:
        raise _TooLong(f"a number written with {len(s)} digits: at most {MAX_DIGITS} are allowed")
    return int(s)


def _bounded_float(s: str):
    if len(s) > 2 * MAX_DIGITS + 8:
        raise _TooLong(f"a number written with {len(s)} characters: at most {2 * MAX_DIGITS + 8} are allowed")
    return float(s)


def _depth(text: str) -> int:
    """The deepest nesting of [ and { outside strings."""
    depth = best = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth -= 1
    return best


def parse_message(text: str) -> dict:
    """A WebSocket message as a dict, or BadRequest naming what is wrong: too large, not UTF-8
    (the bad byte and its offset), nested too deeply, a number too long to convert, not JSON."""
    if len(text) > MAX_MESSAGE:
        raise BadRequest(f"message of {len(text)} bytes is too large: at most {MAX_MESSAGE}")
    if not text.isascii():
        try:
            text.encode("utf-8")
        except UnicodeEncodeError as e:
            bad = text[e.start]
            byte = ord(bad) - 0xDC00 if 0xDC80 <= ord(bad) <= 0xDCFF else None
            offset = len(text[:e.start].encode("utf-8", "surrogateescape"))
            what = f"byte 0x{byte:02X}" if byte is not None else f"character U+{ord(bad):04X}"
            raise BadRequest(f"message is not valid UTF-8: {what} at byte {offset}; send JSON text in UTF-8")
    if text.count("[") + text.count("{") > MAX_DEPTH:
        d = _depth(text)
        if d > MAX_DEPTH:
            raise BadRequest(f"message is nested too deeply: {d} levels of arrays/objects, at most {MAX_DEPTH}")
    try:
        msg = json.loads(text, parse_int=_bounded_int, parse_float=_bounded_float)
    except _TooLong as e:
        raise BadRequest(f"message has {e}") from None
    except RecursionError:
        raise BadRequest(f"message is nested too deeply: at most {MAX_DEPTH} levels") from None
    except json.JSONDecodeError as e:
        raise BadRequest(f"message is not valid JSON: {e.msg} at character {e.pos}") from None
    except ValueError as e:  # e.g. a number Python refuses
        raise BadRequest(f"message is not valid JSON: {str(e)[:80]}") from None
    if not isinstance(msg, dict):
        raise BadRequest("message must be a JSON object {type, view, seq, params}")
    return msg


class Session(Client):
    """One page's socket: validation, then its requests to the scheduler (latest wins per slot,
    at most MAX_OUTSTANDING at once), its replies through its own sender (latest wins per slot:
    a slow page gets the newest reply when it can take it, never a backlog, and never holds up
    another page), and a rate limit on what it may send."""

    def __init__(self, ws: WebSocket, scheduler: Scheduler, metrics: Metrics | None = None):
        super().__init__()
        self.ws, self.scheduler, self.metrics = ws, scheduler, metrics
        self.outbox: OrderedDict[tuple, tuple[bool, object]] = OrderedDict()
        self.errors: deque = deque(maxlen=16)
        self.wake = asyncio.Event()
        self.tokens, self.t_tokens = BURST, time.monotonic()
        self.dropped, self.deferred, self.limit_told = 0, None, 0.0
        # the page's own BRDFs, one per exercise demo, once compiled in a worker; they serve this
        # socket's frames only (their frames' keys carry the text's digest)
        self.brdfs: dict[str, BrdfFile] = {}
        self.brdf_wait_until = 0.0  # after a BRDF that hung or killed its worker: no new one before this
        scheduler.add(self)
        self.sender = asyncio.get_running_loop().create_task(self._send_loop())

    # -- replies -----------------------------------------------------------------------------------
    def error(self, message: str, msg: dict | None = None):
        out = {"type": "error", "message": message}
        if isinstance(msg, dict):
            for k in ("view", "seq", "type", "plot", "slot"):  # slot: whose frame (a pane's or the main one)
                if k in msg and isinstance(msg[k], (str, int)) and not isinstance(msg[k], bool):
                    out["request_" + k if k == "type" else k] = msg[k] if not isinstance(msg[k], str) else msg[k][:64]
        self.errors.append(json.dumps(out))
        self.wake.set()

    def _post(self, slot, binary: bool, payload):
        self.outbox.pop(slot, None)
        self.outbox[slot] = (binary, payload)
        self.wake.set()

    def _brdf_reply(self, info: dict, **fields):
        view, seq = info.get("view"), info.get("seq")
        view = view[:64] if isinstance(view, str) else None
        seq = seq if isinstance(seq, int) and not isinstance(seq, bool) else None
        self._post(("brdf", view), False, json.dumps({"type": "brdf", "view": view, "seq": seq, **fields}))

    def _brdf_failed(self, info: dict, error) -> bool:
        """A job of a user's BRDF that hung or killed its worker (WorkerFailed): the BRDF is
        dropped and this socket waits BRDF_WAIT_S before it may send another; True if so."""
        if isinstance(error, WorkerFailed):
            self.brdfs.pop(info["view"], None)
            self.brdf_wait_until = time.monotonic() + BRDF_WAIT_S
            return True
        return False

    def deliver(self, job: Job, result, error, busy: bool):
        info = job.info
        if info["type"] == "brdf":
            brdf = info["brdf"]
            if error is None:
                self.brdfs[info["view"]] = brdf
                return self._brdf_reply(info, ok=True, **brdf.public(), **result)
            if isinstance(error, BrdfCompileError):
                return self._brdf_reply(info, ok=False, errors=error.errors, message=str(error))
            if self._brdf_failed(info, error):
                message = (f"{brdf.name} did not finish a first frame within the deadline "
                           f"({LIVE_DEADLINE_S:g} s): a loop that never ends? Its worker was replaced; send "
                           f"another in {BRDF_WAIT_S:g} s")
            else:
                message = f"{brdf.name} failed: {type(error).__name__}: {str(error)[:200]}"
            return self._brdf_reply(info, ok=False, errors=[{"line": None, "message": message}], message=message)
        if error is not None and info.get("brdf") is not None and self._brdf_failed(info, error):
            return self.error(f"{info['type']} failed: {info['brdf'].name} did not finish within the deadline "
                              f"({LIVE_DEADLINE_S:g} s) and its worker was replaced; send it again (as type brdf) "
                              f"in {BRDF_WAIT_S:g} s", info)
        if error is not None:
            return self.error(f"{info['type']} failed: {type(error).__name__}: {error}", info)
        if info.get("stage") == "values":  # a user's BRDF's lobe: its values, now drawn by the lobe worker
            return self._lobe_of_values(job, result)
        base = {"type": info["type"], "view": info["view"], "seq": info["seq"]}
        if info["type"] == "frame":
            meta, data = result
            # server_ms: from the request's arrival to its reply queued (render_ms of it in the worker)
            h = json.dumps({**base, **meta, "slot": info["slot"], "busy": busy, "draft": job.draft,
                            "server_ms": round((time.monotonic() - job.t) * 1e3, 2)}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))
            if self.metrics is not None:
                self.metrics.frame_sent()
        elif info["type"] == "probe":
            self._post(job.slot, False, json.dumps({**base, **result}))
        elif info["type"] == "ab":  # lecture.lab.ab.job_ab: three JPEGs, their lengths in the header
            meta, data = result
            h = json.dumps({**base, **meta, "slot": "ab", "busy": busy}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))
        elif info["type"] == "brdf_check":  # lecture.serve.jobs.job_brdf_check: three JPEGs, the verdict
            meta, data = result
            h = json.dumps({**base, **meta, "slot": "brdf"}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))
        elif info["type"] == "ab_probe":
            self._post(job.slot, False, json.dumps({**base, **result, "slot": "ab"}))
        elif info["type"] == "plot":
            head = json.dumps({**base, "plot": info["plot"]})
            self._post(job.slot, False, head[:-1] + ', "data": ' + result + "}")
        else:
            data, pick = result
            h = json.dumps({**base, "pick": pick, "text_px": text_px(job.args[1].get("size", (512, 512)))}).encode()
            self._post(job.slot, True, (struct.pack("<I", len(h)) + h, data))

    def _lobe_of_values(self, job: Job, values: list):
        P, options, brdf = job.args
        info = {k: v for k, v in job.info.items() if k != "stage"}
        term = options.get("term") or _exercise_term(_demo(info["view"]))
        drawn = {**options, "values": values, "label": "yours", "overlay": (P,), "term": term}
        try:
            self.scheduler.submit(self, Job(job.slot, job.key + ("drawn",), "lobe", jobs.job_lobe, (P, drawn),
                                            kind="lobe", info=info))
        except Refused as e:
            self.error(str(e), info)

    async def _send_loop(self):
        try:
            while not self.closed:
                await self.wake.wait()
                self.wake.clear()
                while (self.errors or self.outbox) and not self.closed:
                    if self.errors:
                        await self.ws.send_text(self.errors.popleft())
                        continue
                    _, (binary, payload) = self.outbox.popitem(last=False)
                    if binary:
                        await self.ws.send_bytes(payload[0] + payload[1])
                    else:
                        await self.ws.send_text(payload)
        except (WebSocketDisconnect, RuntimeError, OSError):
            self.closed = True
        except asyncio.CancelledError:
            pass

    # -- requests ----------------------------------------------------------------------------------
    def _rate_ok(self) -> bool:
        now = time.monotonic()
        self.tokens = min(BURST, self.tokens + (now - self.t_tokens) * RATE)
        self.t_tokens = now
        if self.tokens >= 1:
            self.tokens -= 1
            return True
        return False

    async def on_message(self, text: str):
        if not self._rate_ok():
            # a flood: coalesced to its newest message, sent on when the limit allows
            if self.deferred is None:
                asyncio.get_running_loop().call_later(1.0 / RATE + 0.05, self._replay)
            self.deferred = text
            self.dropped += 1
            now = time.monotonic()
            if now - self.limit_told > 1.0:
                self.limit_told = now
                if self.metrics is not None:
                    self.metrics.refused.labels("rate").inc(self.dropped)
                self.error(f"too many messages: at most {RATE:g} a second per connection; "
                           f"{self.dropped} were coalesced (only the newest is served)")
                self.dropped = 0
            return
        try:
            msg = parse_message(text)
        except BadRequest as e:
            return self.error(str(e))
        try:
            job = self._job(msg)
            self.scheduler.submit(self, job)
            if job.info["type"] == "frame" and msg.get("plots") is not None:
                self._bundled_plots(msg, job)
        except BrdfError as e:
            return self._brdf_reply(msg, ok=False, errors=[e.public()], message=str(e))
        except Refused as e:
            if self.metrics is not None:
                self.metrics.refused.labels("outstanding").inc()
            return self.error(str(e), msg)
        except (BadRequest, ParamError, SlideError) as e:
            return self.error(str(e), msg)
        except Exception as e:  # noqa: BLE001 - never let one message take the socket down
            return self.error(f"bad message: {type(e).__name__}: {str(e)[:120]}", msg)

    def _bundled_plots(self, msg: dict, frame: Job):
        """A frame request may carry its page's 2D plot requests for the same state
        (``plots: [{plot, options, seq}]``, at most MAX_BUNDLED): each is queued as if sent on its
        own, with the frame's validated parameters; a bad one gets its own error."""
        plots = msg["plots"]
        if not isinstance(plots, list) or len(plots) > MAX_BUNDLED:
            return self.error(f"plots must be a list of at most {MAX_BUNDLED} plot requests "
                              "{plot, options, seq}", {"view": msg.get("view"), "type": "plot"})
        for p in plots:
            if not isinstance(p, dict):
                self.error("each of plots must be an object {plot, options, seq}",
                           {"view": msg.get("view"), "type": "plot"})
                continue
            sub = {**p, "type": "plot", "view": msg["view"]}
            if frame.info.get("brdf") is not None:
                sub["brdf"] = frame.info["brdf"].digest
            try:
                self.scheduler.submit(self, self._job(sub, P=frame.args[0], pk=frame.key[1]))
            except Refused as e:
                self.error(str(e), sub)
            except (BadRequest, ParamError, SlideError) as e:
                self.error(str(e), sub)

    def _replay(self):
        text, self.deferred = self.deferred, None
        if text is not None and not self.closed:
            self.tokens = max(self.tokens, 1.0)
            asyncio.get_running_loop().create_task(self.on_message(text))

    def _job(self, msg: dict, P: dict | None = None, pk: str | None = None) -> Job:
        """The job of a message; ``P`` and its key ``pk``: a bundled plot's frame's, validated once."""
        kind = msg.get("type", "frame")
        if kind not in JOBS:
            raise BadRequest(f"type={str(kind)[:20]!r} is not allowed: one of {', '.join(JOBS)}")
        demo = _demo(msg.get("view"))
        seq = _int(msg, "seq", 0, 2 ** 53)
        brdf = self._brdf_of(msg, demo, kind)
        if P is None or pk is None:
            if brdf is not None and P is None:
                P = _validated_brdf(demo, brdf, msg.get("params", {}))
                pk = params_key(P) + "|brdf " + brdf.digest  # a BRDF's frames are its own, whatever the values
            elif brdf is not None:
                pk = params_key(P) + "|brdf " + brdf.digest
            elif P is None:
                P, pk = _validated(demo, msg["view"], msg.get("params", {}))
            else:
                pk = params_key(P)
        info = {"type": kind, "view": msg["view"], "seq": seq, "brdf": brdf}
        return JOBS[kind](msg, demo, P, pk, info)

    def _brdf_of(self, msg: dict, demo, kind: str) -> BrdfFile | None:
        """The BRDF a message is about: for type brdf, its source, parsed here (pure text: it is
        compiled in a render worker); for a frame, probe or check with ``brdf: DIGEST``, the one
        this socket sent and a worker compiled. Only an exercise's demo takes a BRDF."""
        if kind == "brdf":
            if demo.exercise is None:
                raise BadRequest(f"view {msg['view']!r} takes no BRDF of your own: only an exercise's demo does")
            wait = self.brdf_wait_until - time.monotonic()
            if wait > 0:
                raise BadRequest(f"your last BRDF did not finish within the deadline: send another in {wait:.0f} s")
            source = msg.get("source")
            if not isinstance(source, str):
                raise BadRequest("source must be the text of a .brdf file")
            if len(source.encode("utf-8")) > brdffile.MAX_EDITOR_BYTES:
                raise BrdfError(f"is larger than {brdffile.MAX_EDITOR_BYTES // 1024} KiB: at most "
                                f"{brdffile.MAX_EDITOR_BYTES} bytes from the editor")
            return brdffile.parse(source, "your BRDF")
        digest = msg.get("brdf")
        if digest is None:
            return None
        if kind not in ("frame", "probe", "brdf_check", "plot", "lobe"):
            raise BadRequest(f"type={kind} is not available for a BRDF of your own: frame, probe, plot, lobe "
                             "or brdf_check")
        brdf = self.brdfs.get(msg["view"])
        if brdf is None or brdf.digest != digest:
            raise BadRequest("brdf names no BRDF this page sent: send its text first ({type: brdf, view, seq, "
                             "source}) and use the digest of the reply")
        return brdf

    def close(self):
        self.closed = True
        self.scheduler.remove(self)
        self.sender.cancel()


TEXTURES = jobs.TEXTURES


_VALIDATED_MAX = 512                    # followers ask for the same state, each validated once


def _validated(demo, view: str, params) -> tuple[dict, str]:
    """``demo.validate(params)`` and its canonical key, remembered for recent identical params
    (dozens of followers send the same state at once; the key's text costs more than the check)."""
    try:
        # the type too: true and 1 are equal in Python but not the same request
        memo = (view, tuple(sorted((k, type(v).__name__, tuple(v) if isinstance(v, list) else v)
                                   for k, v in params.items())))
        hash(memo)
    except (AttributeError, TypeError):  # not an object of plain values: validate says what is wrong
        memo = None
    if memo is not None and memo in _VALIDATED:
        _VALIDATED.move_to_end(memo)
        P, pk = _VALIDATED[memo]
        return dict(P), pk
    P = demo.validate(params)
    pk = params_key(P)
    if memo is not None:
        _VALIDATED[memo] = (dict(P), pk)
        while len(_VALIDATED) > _VALIDATED_MAX:
            _VALIDATED.popitem(last=False)
    return P, pk


def _validated_brdf(demo, brdf: BrdfFile, params) -> dict:
    """A demo's state with a user's BRDF: its declarations beside the demo's, its defaults first."""
    if not isinstance(params, dict):
        raise ParamError("params must be an object of name: value")
    P = validate({**demo.fixed, "view": demo.views[0], **brdf.defaults(), **params}, brdf.declared(demo.decl))
    if P["view"] not in demo.views:
        raise ParamError(f"view={P['view']} is not offered here: allowed one of {', '.join(demo.views)}")
    return P


def _plot_options(o, P) -> dict:
    if not isinstance(o, dict):
        raise BadRequest("options must be an object")
    out = {}
    for k in ("cos_weighted", "log"):
        if k in o:
            if not isinstance(o[k], bool):
                raise BadRequest(f"options.{k} must be true or false")
            out[k] = o[k]
    if o.get("term") is not None:
        if o["term"] not in VIEWS:
            raise BadRequest(f"options.term is not allowed: one of {', '.join(VIEWS)}")
        out["term"] = o["term"]
    return out


def _lobe_options(o, P) -> dict:
    if not isinstance(o, dict):
        raise BadRequest("options must be an object")
    out = {}
    for k, lo, hi in (("azimuth", -360.0, 360.0), ("elevation", -89.0, 89.0)):
        if k in o:
            v = o[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise BadRequest(f"options.{k}={v!r} is not allowed: a number from {lo:g} to {hi:g}")
            out[k] = float(v)
    if "size" in o:
        v = o["size"]
        if isinstance(v, bool) or not isinstance(v, int) or not 64 <= v <= 1024:
            raise BadRequest("options.size is not allowed: an integer from 64 to 1024")
        out["size"] = (v, v)
    if o.get("term") is not None:
        if o["term"] not in VIEWS:
            raise BadRequest(f"options.term is not allowed: one of {', '.join(VIEWS)}")
        out["term"] = o["term"]
    return out


MIN_SIZE, MAX_SIZE, MAX_EXPORT = 32, 1024, 4096


FRAME_QUALITY, DRAFT_QUALITY = 90, 75  # JPEG quality of a frame at rest and while a slider moves


_demos_of: list = [None, {}]


RATE, BURST = 400.0, 400.0  # messages per second per socket (token bucket); more are coalesced


USER_IBL_SIZE = 384  # the largest frame of a user's BRDF under the environment (about 0.3 s on llvmpipe)
BRDF_WAIT_S = 10.0  # after a BRDF of a socket's hung (or killed) its worker: that socket's next BRDF waits this


_VALIDATED: OrderedDict = OrderedDict()  # (view, the request's own params) -> (P, its key): a room's


# -- one builder per message type: the message (checked field by field) -> the Job ------------------
def _frame_job(msg, demo, P, pk, info) -> Job:
    size = _int(msg, "size", MIN_SIZE, MAX_SIZE, 512)
    draft = msg.get("draft", False)
    if not isinstance(draft, bool):
        raise BadRequest(f"draft={str(draft)[:20]!r} is not allowed: true or false")
    quality = DRAFT_QUALITY if draft else FRAME_QUALITY
    slot = msg.get("slot", "main")
    if slot not in ("main", "compare"):
        raise BadRequest(f"slot={str(slot)[:20]!r} is not allowed: main or compare")
    info["slot"] = slot

    brdf = info["brdf"]
    if brdf is not None and P["lighting"] != "point":
        # a user's BRDF under the environment: 64 samples a pixel (scene.glsl userIBL), so its frames
        # stay within the deadline on a busy CPU at this size; the page scales it to its canvas
        size = min(size, USER_IBL_SIZE)

    def frame_job(size):
        return Job(("frame", info["view"], slot), ("frame", pk, size, "jpeg", quality), "render",
                   jobs.job_frame, (P, size, "jpeg", quality, brdf), kind="frame", draft=draft, info=info,
                   shrink=lambda j: frame_job(busy_draft_size(size)), retry=brdf is None)
    return frame_job(size)


def _brdf_job(msg, demo, P, pk, info) -> Job:
    """{type: brdf, view, seq, source}: the text parsed (Session._brdf_of), then compiled and a first
    frame drawn in a render worker, never retried (a shader that never ends would take the spare
    too); the reply is {type: brdf, ok, digest, params, ...} or the errors with their lines."""
    brdf = info["brdf"]
    return Job(("brdf", info["view"]), ("brdf", pk), "render", jobs.job_brdf_compile, (brdf, P, 32),
               kind="frame", info=info, retry=False)


def _ab_job(msg, demo, P, pk, info) -> Job:
    """The A/B mode (lecture.lab.ab): {params, a, b}, checked by the demo; ab_probe adds x, y."""
    A, B = ab.parse_ab(msg, demo)
    size = _int(msg, "size", MIN_SIZE, ab.MAX_SIZE, 320)
    info["slot"] = "ab"
    ka, kb = params_key(A), params_key(B)
    if info["type"] == "ab":
        quality = DRAFT_QUALITY if msg.get("draft") is True else FRAME_QUALITY
        return Job(("ab", info["view"]), ("ab", ka, kb, size, quality), "render", jobs.job_ab,
                   (A, B, size, quality), kind="frame", draft=msg.get("draft") is True, info=info)
    x, y = _int(msg, "x", 0, size - 1), _int(msg, "y", 0, size - 1)
    return Job(("ab_probe", info["view"]), ("ab_probe", ka, kb, size, x, y), "render",
               jobs.job_ab_probe, (A, B, size, x, y), kind="probe", info=info)


def _probe_job(msg, demo, P, pk, info) -> Job:
    size = _int(msg, "size", MIN_SIZE, MAX_SIZE, 512)
    x, y = _int(msg, "x", 0, size - 1), _int(msg, "y", 0, size - 1)
    return Job(("probe", info["view"]), ("probe", pk, size, x, y), "render", jobs.job_probe,
               (P, size, x, y, info["brdf"]), kind="probe", info=info, retry=info["brdf"] is None)


def _plot_job(msg, demo, P, pk, info) -> Job:
    plot = msg.get("plot")
    if plot not in demo.plots or plot == "lobe":
        raise BadRequest(f"plot={str(plot)[:20]!r} is not allowed here: one of "
                         f"{', '.join(p for p in demo.plots if p != 'lobe') or 'none'}")
    info["plot"] = plot
    options = _plot_options(msg.get("options", {}), P)
    brdf = info["brdf"]
    if brdf is not None:
        if plot not in brdfplots.PLOTS:
            raise BadRequest(f"plot={plot} is not available for a BRDF of your own: one of "
                             f"{', '.join(brdfplots.PLOTS)}")
        options.setdefault("term", _exercise_term(demo))
    return Job(("plot", info["view"], plot), ("plot", plot, pk, json.dumps(options, sort_keys=True)),
               "render", jobs.job_plot, (plot, P, options, brdf), kind="plot", info=info, retry=brdf is None)


def _exercise_term(demo) -> str | None:
    """The lecture's term a BRDF of one's own is plotted against: its exercise's (D, G, F, specular)."""
    return (demo.exercise or {}).get("term")


def _lobe_job(msg, demo, P, pk, info) -> Job:
    options = _lobe_options(msg.get("options", {}), P)
    if info["brdf"] is not None:  # its values on the GPU first (a render worker), then drawn (_lobe_of_values)
        info["stage"] = "values"
        return Job(("lobe", info["view"]), ("lobe", pk, json.dumps(options, sort_keys=True)), "render",
                   jobs.job_brdf_lobe_values, (P, options, info["brdf"]), kind="lobe", info=info, retry=False)
    return Job(("lobe", info["view"]), ("lobe", pk, json.dumps(options, sort_keys=True)), "lobe",
               jobs.job_lobe, (P, options), kind="lobe", info=info)


CHECK_SIZE = 128  # the check's images: four states, four renders each, within the frame deadline


def _brdf_check_job(msg, demo, P, pk, info) -> Job:
    """{type: brdf_check, view, seq, brdf: DIGEST}: the exercise's check (its term and tolerance, the
    slide's) of the BRDF this socket sent, in a render worker, never retried."""
    brdf = info["brdf"]
    if brdf is None:
        raise BadRequest("brdf_check needs brdf: the digest of a BRDF this page sent ({type: brdf})")
    ex = demo.exercise
    info["slot"] = "brdf"
    return Job(("brdf_check", info["view"]), ("brdf_check", brdf.digest, ex["term"], ex["tolerance"], CHECK_SIZE),
               "render", jobs.job_brdf_check, (brdf, ex["term"], ex["tolerance"], CHECK_SIZE, FRAME_QUALITY),
               kind="frame", info=info, retry=False)


JOBS = {"frame": _frame_job, "probe": _probe_job, "plot": _plot_job, "lobe": _lobe_job, "ab": _ab_job,
        "ab_probe": _ab_job, "brdf": _brdf_job, "brdf_check": _brdf_check_job}
