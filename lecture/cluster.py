"""More than one server process: the classroom state in Redis, and `make cluster`.

`RedisClassroomStore` is lecture.classroom's `ClassroomStore` in Redis (the `redis` client's
asyncio API), as that module's docstring lays out: the state is one JSON key, an update is a
WATCH/MULTI transaction (merge_update, SET, PUBLISH; retried on a conflict), every process
listens on the room's pub/sub channel, members are one hash with a TTL'd "alive" key per process
so a crashed process's members stop counting.

`python -m lecture.cluster` (what `make cluster` runs) starts, on this machine, unprivileged and
on free ports: Debian's redis-server, two `pbr-lecture serve --classroom` processes (each with its
own render workers) sharing one room through Redis, and Debian's nginx in front of them, keeping
each client on one server (hash on a cookie that nginx sets on the first response, so a browser
stays where it started; a WebSocket is one connection and stays there anyway). Config files are
generated into build/cluster/. Ctrl-C (or SIGTERM) stops everything.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import uuid
from pathlib import Path

from .classroom import STATUSES, ClassroomStore, empty_state, merge_update

ROOT = Path(__file__).resolve().parent.parent
ALIVE_S = 10  # a process that has not said it is alive for this long: its members stop counting


class RedisClassroomStore(ClassroomStore):
    def __init__(self, url: str, room: str = "lecture", process: str | None = None):
        import redis.asyncio as redis
        self._redis_mod = redis
        self.r = redis.from_url(url, decode_responses=True)
        self.room, self.process = room, process or f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self.key, self.channel = f"room:{room}:state", f"room:{room}:updates"
        self.members_key = f"room:{room}:members"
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

    async def close(self):
        for t in self._tasks:
            t.cancel()
        await self.r.aclose()


def store_from_env():
    """The store `serve --classroom` uses: Redis when PBR_REDIS_URL is set, else in process."""
    url = os.environ.get("PBR_REDIS_URL")
    return RedisClassroomStore(url, os.environ.get("PBR_ROOM", "lecture")) if url else None


# -- make cluster ----------------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


NGINX = """# generated by lecture.cluster (make cluster): do not edit
worker_processes 1;
daemon off;
pid {dir}/nginx.pid;
error_log {dir}/nginx-error.log warn;
events {{ worker_connections 4096; }}
http {{
  access_log {dir}/nginx-access.log;
  client_body_temp_path {dir}/tmp/body;
  proxy_temp_path {dir}/tmp/proxy;
  fastcgi_temp_path {dir}/tmp/fastcgi;
  uwsgi_temp_path {dir}/tmp/uwsgi;
  scgi_temp_path {dir}/tmp/scgi;
  large_client_header_buffers 4 16k;
  # sticky: a browser keeps the server it started on (the cookie nginx sets on its first answer)
  map $cookie_pbr_route $pbr_route {{ "" $request_id; default $cookie_pbr_route; }}
  map $http_upgrade $connection_upgrade {{ default upgrade; "" close; }}
  upstream lecture {{
    hash $pbr_route consistent;
{servers}
  }}
  server {{
    listen {host}:{port};
    location / {{
      proxy_pass http://lecture;
      proxy_http_version 1.1;
      proxy_set_header Upgrade $http_upgrade;
      proxy_set_header Connection $connection_upgrade;
      proxy_set_header Host $http_host;          # the page's own origin, for the servers' origin check
      proxy_set_header X-Forwarded-For $remote_addr;
      proxy_read_timeout 1h;
      proxy_buffering off;
      add_header Set-Cookie "pbr_route=$pbr_route; Path=/; SameSite=Lax" always;
    }}
  }}
}}
"""


def write_configs(d: Path, host: str, port: int, backends: list[int], redis_port: int) -> dict:
    d.mkdir(parents=True, exist_ok=True)
    for t in ("body", "proxy", "fastcgi", "uwsgi", "scgi"):
        (d / "tmp" / t).mkdir(parents=True, exist_ok=True)
    servers = "\n".join(f"    server 127.0.0.1:{p} max_fails=0;" for p in backends)
    (d / "nginx.conf").write_text(NGINX.format(dir=d, host=host, port=port, servers=servers))
    (d / "redis.conf").write_text(
        f"# generated by lecture.cluster (make cluster)\nbind 127.0.0.1\nport {redis_port}\nprotected-mode yes\n"
        f"save \"\"\nappendonly no\ndir {d}\nlogfile {d}/redis.log\ndaemonize no\n")
    return {"nginx": d / "nginx.conf", "redis": d / "redis.conf"}


def _wait_http(url: str, timeout: float, proc=None):
    t0 = time.monotonic()
    while True:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"{proc.args[0]} exited with {proc.returncode} (see its log in build/cluster/)")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                return json.loads(r.read() or b"{}")
        except OSError:
            if time.monotonic() - t0 > timeout:
                raise TimeoutError(f"{url} did not answer within {timeout:.0f} s")
            time.sleep(0.2)


def _wait_port(port: int, timeout: float, proc):
    t0 = time.monotonic()
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"{proc.args[0]} exited with {proc.returncode}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            if time.monotonic() - t0 > timeout:
                raise TimeoutError(f"nothing listens on port {port} after {timeout:.0f} s")
            time.sleep(0.1)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m lecture.cluster",
                                 description="two servers, Redis and nginx on this machine (make cluster)")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8080, help="nginx's port (the address students open)")
    ap.add_argument("--servers", type=int, default=2)
    ap.add_argument("--dir", default=str(ROOT / "build" / "cluster"))
    args = ap.parse_args(argv)
    for exe in ("redis-server", "nginx"):
        if not shutil.which(exe) and not Path("/usr/sbin", exe).exists():
            print(f"cluster: {exe} is missing: run `make cluster` (it installs redis-server and nginx)", file=sys.stderr)
            return 1
    d = Path(args.dir).resolve()
    redis_port, backends = free_port(), [free_port() for _ in range(args.servers)]
    files = write_configs(d, args.host, args.port, backends, redis_port)
    token = secrets.token_urlsafe(24)
    public = f"http://{args.host}:{args.port}/"
    # each child in a session of its own: a Ctrl-C reaches this launcher only, which stops them
    # in order (nginx, the servers, then Redis), each with SIGTERM
    procs: list[subprocess.Popen] = []
    stopping = False

    def stop(*_):
        nonlocal stopping
        if stopping:
            return
        stopping = True
        for p in reversed(procs):
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGTERM)
                except OSError:
                    pass
        for p in reversed(procs):
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()

    # Ctrl-C and SIGTERM both stop the cluster, also when started in the background by a shell
    # that set SIGINT to ignored (then Python installs no KeyboardInterrupt handler of its own)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        procs.append(subprocess.Popen([shutil.which("redis-server") or "/usr/bin/redis-server", str(files["redis"])],
                                      stdout=subprocess.DEVNULL, stderr=open(d / "redis.err", "w"), start_new_session=True))
        _wait_port(redis_port, 20, procs[-1])
        env = {**os.environ, "PBR_REDIS_URL": f"redis://127.0.0.1:{redis_port}/0", "PBR_ROOM": "lecture",
               "PBR_CLASSROOM_TOKEN": token, "PBR_CLASSROOM_URL": public}
        exe = str(Path(sys.executable).with_name("pbr-lecture"))
        cmd = [exe] if Path(exe).exists() else [sys.executable, "-m", "lecture.cli"]
        for i, p in enumerate(backends):
            log = open(d / f"serve-{i}.log", "w")
            procs.append(subprocess.Popen(cmd + ["serve", "--classroom", "--host", "127.0.0.1", "--port", str(p)],
                                          env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        for i, p in enumerate(backends):
            _wait_http(f"http://127.0.0.1:{p}/healthz", 180, procs[1 + i])
        nginx = shutil.which("nginx") or "/usr/sbin/nginx"
        procs.append(subprocess.Popen([nginx, "-p", str(d), "-c", str(files["nginx"]), "-e", str(d / "nginx-error.log")],
                                      stdout=subprocess.DEVNULL, stderr=open(d / "nginx.err", "w"), start_new_session=True))
        _wait_http(f"http://127.0.0.1:{args.port}/healthz", 20, procs[-1])
        print(f"PBR Lecture cluster: {public}  (nginx -> {len(backends)} servers on ports "
              f"{', '.join(map(str, backends))}, Redis on {redis_port}; configs in {d}; Ctrl-C stops)", flush=True)
        print(f"  presenter (keep this link to yourself): {public}#presenter={token}", flush=True)
        print(f"  audience: {public}", flush=True)
        while all(p.poll() is None for p in procs):
            time.sleep(0.5)
        bad = [p for p in procs if p.poll() is not None]
        print(f"cluster: {bad[0].args[0]} exited with {bad[0].returncode}; stopping", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    except (RuntimeError, TimeoutError) as e:
        print(f"cluster: {e}", file=sys.stderr)
        return 1
    finally:
        stop()
        print("PBR Lecture cluster stopped.", flush=True)


if __name__ == "__main__":
    sys.exit(main())
