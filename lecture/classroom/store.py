"""Where the room's state lives, behind one interface (`ClassroomStore`): in this process
(`LocalClassroomStore`), or in Redis for several server processes behind nginx
(`RedisClassroomStore`, `make cluster`), with the same merge (lecture.classroom.state):

    current()          GET room:<name>:state (JSON), or the empty state
    apply(update)      WATCH room:<name>:state; GET; merge_update(); MULTI; SET; PUBLISH
                       room:<name>:updates <the new state's JSON>; EXEC (retry on a conflict)
    subscribe(cb)      one pub/sub listener task per process on room:<name>:updates, calling
                       cb(state) for each message, in this process's event loop
    set_member(id, s)  HSET room:<name>:members <process>:<id> <status> (and HDEL when s is
                       None); each process refreshes its members every few seconds with a TTL'd
                       key room:<name>:alive:<process>, so a crashed process's members expire
    counts()           HVALS room:<name>:members, counted by status (alive processes only)
    add_handin(e)      INCR room:<name>:handin_no (its number); HSET room:<name>:handins <n> <JSON>;
                       the oldest beyond MAX_HANDINS dropped (HDEL)
    handins()          HVALS room:<name>:handins, by number
    update_handin(n)   HGET, the fields over it, HSET (a dropped one stays dropped)

``store_from_env()``: in Redis when PBR_REDIS_URL is set, else in process.
"""
from __future__ import annotations

import abc
import asyncio
import json
import os
import socket
import uuid
from typing import Callable

import redis.asyncio as redis

from lecture.classroom.state import MAX_HANDINS, STATUSES, empty_state, merge_update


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

    @abc.abstractmethod
    async def add_handin(self, entry: dict) -> dict:
        """Keep a student's hand-in: ``entry`` with its number ``n`` (the room's next) and its label
        ("hand-in n"); at most MAX_HANDINS are kept, the oldest dropped. Returns the entry kept."""

    @abc.abstractmethod
    async def handins(self) -> list[dict]:
        """The hand-ins kept, oldest first."""

    @abc.abstractmethod
    async def update_handin(self, n: int, fields: dict) -> dict | None:
        """``fields`` over hand-in ``n`` (e.g. its check's verdict); None if it is no longer kept."""


def _numbered(entry: dict, n: int) -> dict:
    return {**entry, "n": n, "label": f"hand-in {n}"}


class LocalClassroomStore(ClassroomStore):
    """The state in this process: one server serves the room."""

    def __init__(self):
        self._state = empty_state()
        self._subscribers: list[Callable[[dict], None]] = []
        self._members: dict[str, str] = {}
        self._handins: dict[int, dict] = {}
        self._handin_no = 0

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

    async def add_handin(self, entry):
        self._handin_no += 1
        kept = self._handins
        kept[self._handin_no] = e = _numbered(entry, self._handin_no)
        for n in sorted(kept)[:-MAX_HANDINS]:
            del kept[n]
        return e

    async def handins(self):
        return [self._handins[n] for n in sorted(self._handins)]

    async def update_handin(self, n, fields):
        kept = self._handins
        if n not in kept:
            return None
        kept[n] = {**kept[n], **fields}
        return kept[n]


# -- in Redis ------------------------------------------------------------------------------------

ALIVE_S = 10  # a process that has not said it is alive for this long: its members stop counting


class RedisClassroomStore(ClassroomStore):
    def __init__(self, url: str, room: str = "lecture", process: str | None = None):
        self._redis_mod = redis
        self.r = redis.from_url(url, decode_responses=True)
        self.room, self.process = room, process or f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self.key, self.channel = f"room:{room}:state", f"room:{room}:updates"
        self.members_key = f"room:{room}:members"
        self.handins_key, self.handin_no_key = f"room:{room}:handins", f"room:{room}:handin_no"
        self._subscribers: list = []
        self._tasks: list[asyncio.Task] = []

    def _alive_key(self, process: str) -> str:
        return f"room:{self.room}:alive:{process}"

    async def current(self) -> dict:
        raw = await self.r.get(self.key)
        return json.loads(raw) if raw else empty_state()

    async def apply(self, update: dict) -> dict:
        async with self.r.pipeline(transaction=True) as pipe:
            while True:
                try:
                    await pipe.watch(self.key)
                    raw = await pipe.get(self.key)
                    new = merge_update(json.loads(raw) if raw else empty_state(), update)
                    text = json.dumps(new)
                    pipe.multi()
                    pipe.set(self.key, text)
                    pipe.publish(self.channel, text)
                    await pipe.execute()
                    return new  # every process (this one too) hears it on the channel
                except self._redis_mod.WatchError:
                    continue  # another presenter socket changed it meanwhile: merge again

    def subscribe(self, callback):
        self._subscribers.append(callback)
        if not self._tasks:
            loop = asyncio.get_running_loop()
            self._tasks = [loop.create_task(self._listen()), loop.create_task(self._heartbeat())]
        return lambda: self._subscribers.remove(callback) if callback in self._subscribers else None

    async def _listen(self):
        while True:
            try:
                pubsub = self.r.pubsub()
                await pubsub.subscribe(self.channel)
                # a state published before we listened is fetched once the channel is ours
                state = await self.current()
                for cb in list(self._subscribers):
                    cb(state)
                async for msg in pubsub.listen():
                    if msg.get("type") == "message":
                        state = json.loads(msg["data"])
                        for cb in list(self._subscribers):
                            cb(state)
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - Redis went away: try again shortly
                await asyncio.sleep(0.5)

    async def _heartbeat(self):
        while True:
            try:
                await self.r.set(self._alive_key(self.process), "1", ex=ALIVE_S)
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001
                pass
            await asyncio.sleep(ALIVE_S / 3)

    async def set_member(self, member_id: str, status: str | None) -> None:
        field = f"{self.process}|{member_id}"
        if status is None:
            await self.r.hdel(self.members_key, field)
        else:
            await self.r.hset(self.members_key, field, status)
            await self.r.set(self._alive_key(self.process), "1", ex=ALIVE_S)

    async def counts(self) -> dict:
        members = await self.r.hgetall(self.members_key)
        processes = sorted({f.split("|", 1)[0] for f in members})
        alive = dict(zip(processes, await self.r.mget([self._alive_key(p) for p in processes]) if processes else []))
        out = {s: 0 for s in STATUSES}
        for f, status in members.items():
            if alive.get(f.split("|", 1)[0]) and status in out:
                out[status] += 1
        return out

    async def add_handin(self, entry):
        n = await self.r.incr(self.handin_no_key)
        e = _numbered(entry, n)
        await self.r.hset(self.handins_key, str(n), json.dumps(e))
        old = sorted(int(k) for k in await self.r.hkeys(self.handins_key))[:-MAX_HANDINS]
        if old:
            await self.r.hdel(self.handins_key, *map(str, old))
        return e

    async def handins(self):
        return sorted((json.loads(v) for v in await self.r.hvals(self.handins_key)), key=lambda e: e["n"])

    async def update_handin(self, n, fields):
        raw = await self.r.hget(self.handins_key, str(n))
        if raw is None:
            return None
        e = {**json.loads(raw), **fields}
        async with self.r.pipeline(transaction=True) as pipe:
            try:  # only if still kept: a hand-in dropped meanwhile stays dropped
                await pipe.watch(self.handins_key)
                if not await pipe.hexists(self.handins_key, str(n)):
                    return None
                pipe.multi()
                pipe.hset(self.handins_key, str(n), json.dumps(e))
                await pipe.execute()
            except self._redis_mod.WatchError:
                return await self.update_handin(n, fields)
        return e

    async def close(self):
        for t in self._tasks:
            t.cancel()
        await self.r.aclose()


def store_from_env():
    """The store `serve --classroom` uses: Redis when PBR_REDIS_URL is set, else in process."""
    url = os.environ.get("PBR_REDIS_URL")
    return RedisClassroomStore(url, os.environ.get("PBR_ROOM", "lecture")) if url else None
