"""The page's assets, served locally (no CDN): lecture/web/ (the page's own modules and styles,
answered from memory), the front-end libraries from node_modules (or, in a wheel, from
lecture/vendor/), and the theme's fonts as cached files.
"""
from __future__ import annotations

import base64
import functools
import hashlib
import os
import re
import stat
from pathlib import Path

from fastapi import HTTPException
from fastapi.responses import Response
from fastapi.staticfiles import StaticFiles

ROOT = Path(__file__).resolve().parents[2]


WEB = Path(__file__).resolve().parents[1] / "web"


NODE_MODULES = Path(os.environ.get("PBR_NODE_MODULES", ROOT / "node_modules"))


VENDORED = Path(__file__).resolve().parents[1] / "vendor"  # in a wheel (make dist): <pkg>/ is that package's dist/


# served as /vendor/<name>: each one's dist/ in node_modules; CodeMirror's modules are bundled into one at
# set-up (`make setup`: bundles/codemirror.js, esbuild), in node_modules/.bundles/codemirror/
VENDOR = ("reveal.js", "katex", "uplot", "codemirror")
BUNDLED = ("codemirror",)


def _vendor_dir(pkg: str) -> Path:
    d = NODE_MODULES / ".bundles" / pkg if pkg in BUNDLED else NODE_MODULES / pkg / "dist"
    return d if d.is_dir() or not (VENDORED / pkg).is_dir() else VENDORED / pkg


class HeadAsGet:
    """HEAD is answered wherever GET is: routed as GET, the body left out (the headers, with
    the body's length, stay)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "HEAD":
            return await self.app(scope, receive, send)

        async def send_head(message):
            if message["type"] == "http.response.body":
                if not message.get("more_body", False):
                    await send({"type": "http.response.body", "body": b"", "more_body": False})
                return
            await send(message)
        await self.app({**scope, "method": "GET"}, receive, send_head)


@functools.lru_cache(maxsize=1)
def theme() -> tuple[str, dict[str, bytes]]:
    """reveal.js's black theme with its fonts as files: the npm build inlines four Source Sans Pro
    faces as base64 (575 kB of its 580), which the browser parses with the stylesheet on every
    page load, before any script runs; as files (named by their hash) they are fetched once and
    kept in the browser's cache."""
    css = (_vendor_dir("reveal.js") / "theme" / "black.css").read_text()
    fonts: dict[str, bytes] = {}

    def out(m):
        data = base64.b64decode(m.group(2))
        name = f"{hashlib.sha1(data).hexdigest()[:16]}.{m.group(1)}"
        fonts[name] = data
        return f"url(/vendor/theme-fonts/{name})"
    return re.sub(r"url\(data:font/(woff2?);base64,([A-Za-z0-9+/=]+)\)", out, css), fonts


def theme_preloads() -> str:
    """Preload links for the theme's upright and italic text face and its semibold headings: a slide
    needs them at its first layout, and a font found only then is fetched only then."""
    css, _ = theme()
    links = []
    for rule in re.findall(r"@font-face\{([^}]*)\}", css):
        url = re.search(r"url\((/vendor/theme-fonts/[\w]+\.(woff2?))\)", rule)
        weight, italic = re.search(r"font-weight:\s*(\d+)", rule), "italic" in rule
        if url and weight and (weight.group(1) == "400" or not italic):
            links.append(f'<link rel="preload" as="font" type="font/{url.group(2)}" href="{url.group(1)}" crossorigin>')
    return "\n".join(links)


class CachedStaticFiles(StaticFiles):
    """Front-end libraries are pinned by package-lock.json: the browser may keep them for a day.
    The page's own modules (``max_age=60``) are kept a minute: a reload or a new tab within it
    starts without asking for twenty files again, and an edited module is live a minute later.

    Files are answered from memory (read once, again when their size or mtime changes): Starlette's
    FileResponse streams each file through worker threads, four thread hops per file, and a first
    visit asks for some thirty at once while the same two cores parse the page."""

    MAX_FILE = 4 << 20  # larger files (none today) are streamed as before

    def __init__(self, *args, max_age: int = 86400, **kwargs):
        super().__init__(*args, **kwargs)
        self.max_age = max_age
        self._bytes: dict[str, tuple[tuple, bytes]] = {}

    async def get_response(self, path: str, scope) -> Response:
        if scope["method"] not in ("GET", "HEAD"):
            return await super().get_response(path, scope)
        try:
            full_path, st = self.lookup_path(path)  # a stat of a local file: no thread hop
        except (OSError, ValueError):
            raise HTTPException(status_code=404)
        if not (st and stat.S_ISREG(st.st_mode)):
            raise HTTPException(status_code=404)
        return self.file_response(full_path, st, scope)

    def file_response(self, full_path, stat_result, scope, status_code: int = 200) -> Response:
        response = super().file_response(full_path, stat_result, scope, status_code)
        response.headers["Cache-Control"] = f"public, max-age={self.max_age}"
        ranged = any(k == b"range" for k, _ in scope.get("headers", ()))
        if response.status_code == 304 or ranged or stat_result.st_size > self.MAX_FILE:
            return response  # as Starlette answers it (a range, from the file)
        key = (stat_result.st_mtime_ns, stat_result.st_size)
        cached = self._bytes.get(str(full_path))
        if cached is None or cached[0] != key:
            cached = self._bytes[str(full_path)] = (key, Path(full_path).read_bytes())
        headers = {k: v for k, v in response.headers.items() if k != "content-length"}
        return Response(cached[1], status_code=status_code, headers=headers)
