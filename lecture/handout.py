"""`pbr-lecture handout`: the lecture as a PDF, one page per slide, with no live demo left empty.

The PDF is reveal.js's own print view (``?print-pdf``, reveal.js's PrintView) printed by Debian's
chromium through Playwright's page.pdf(). The page's print mode (lecture/web/print.js) replaces
every live demo by stills the server renders in the slide's default state: the render at print
resolution (1024 px), the side-by-side comparison, each plot as an image, the parameters stated
under the render; the controls are left out. ``--notes`` adds each slide's speaker notes under it
(the page is taller by the notes' band); ``--fragments`` gives each fragment state of a slide its
own page (reveal.js's pdfSeparateFragments), otherwise every fragment is shown on the one page.

By default the server is started the way the README starts it (lecture.e2e.served: `make serve`)
and stopped afterwards; ``--url`` prints from a server that is already running.
"""
from __future__ import annotations

import contextlib
import re
import time
from pathlib import Path

READY_TIMEOUT_S = 240.0


class HandoutError(RuntimeError):
    pass


def print_url(base: str, notes: bool = False, fragments: bool = False, only: list[str] | None = None) -> str:
    q = "print-pdf" + ("&notes" if notes else "") + ("&fragments" if fragments else "")
    if only:
        q += "&only=" + ",".join(only)
    return f"{base.rstrip('/')}/?{q}"


# where each still lies on its page, in CSS pixels of the page (for checks of the printed pages)
_BOXES = """() => [...document.querySelectorAll('.pdf-page')].map((pg, i) => {
  const r0 = pg.getBoundingClientRect();
  return {page: i, width: r0.width, height: r0.height, slide: (pg.querySelector('section') || {}).id,
    stills: [...pg.querySelectorAll('img[data-print]')].map((im) => { const r = im.getBoundingClientRect();
      return {slot: im.dataset.print, box: [r.left - r0.left, r.top - r0.top, r.width, r.height]}; })};
})"""


def pdf_pages(data: bytes) -> int:
    """The number of pages of a PDF chromium wrote (its page objects)."""
    return len(re.findall(rb"/Type\s*/Page(?![s\w])", data))


def print_pdf(page, url: str, out: Path, timeout_s: float = READY_TIMEOUT_S) -> dict:
    """Open ``url`` (a print view) in a Playwright page, wait until every still is in, print it."""
    page.goto(url, wait_until="domcontentloaded", timeout=timeout_s * 1e3)  # ready is the page's own signal
    try:
        page.wait_for_function("window.__pbrPrint && window.__pbrPrint.ready === true", timeout=timeout_s * 1e3)
    except Exception as e:  # noqa: BLE001 - say what was still missing
        state = page.evaluate("window.__pbrPrint || null")
        raise HandoutError(f"the print view of {url} was not ready within {timeout_s:.0f} s: {state}") from e
    status = page.evaluate("window.__pbrPrint")
    if status["errors"]:
        raise HandoutError("stills that could not be rendered: " + "; ".join(status["errors"]))
    status["pages"] = page.evaluate(_BOXES)
    out.parent.mkdir(parents=True, exist_ok=True)
    page.pdf(path=str(out), prefer_css_page_size=True, print_background=True)
    return status


def build(out: Path | str = "build/handout.pdf", notes: bool = False, fragments: bool = False,
          url: str | None = None, only: list[str] | None = None, timeout_s: float = READY_TIMEOUT_S) -> dict:
    """Write the handout PDF; returns {"pages", "slides", "demos", "bytes", "seconds", "layout"}
    (layout: per printed page, its slide and where each still lies, in CSS pixels of the page;
    legends: per line plot, the rows of its legend drawn into its image)."""
    from .e2e import browser, served
    from .slides import load_deck
    t0 = time.perf_counter()
    out = Path(out)
    server = contextlib.nullcontext(url) if url else served()
    with server as base, browser() as b:
        page = b.new_page(viewport={"width": 1920, "height": 1080})
        problems = []
        page.on("pageerror", lambda e: problems.append(str(e)))
        status = print_pdf(page, print_url(base, notes, fragments, only), out, timeout_s)
        if problems:
            raise HandoutError("the print view had page errors: " + "; ".join(problems))
        page.close()
    data = out.read_bytes()
    deck = [s for s in load_deck() if not only or s.id in only]
    return {"pages": pdf_pages(data), "slides": len(deck), "demos": status["demos"], "bytes": len(data),
            "seconds": time.perf_counter() - t0, "layout": status["pages"], "legends": status.get("legends", {})}
