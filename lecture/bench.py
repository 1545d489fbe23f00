"""`make bench`: speed, measured over many runs, written to build/bench.json.

Each metric is a median (p50) or percentile over many runs on this machine. The machine is
shared and noisy, so each section also records a baseline measured in the same run.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def pct(xs, q):
    return float(np.percentile(np.asarray(xs, float), q))


def bench_render(results: dict, runs: int = 300):
    from .params import validate
    from .render import Renderer
    from . import gl
    r = Renderer()
    results["gl_renderer"] = gl.describe(r.ctx)["GL_RENDERER"]
    P = validate({"view": "full", "scale_max": 1.0})
    for size, n in ((512, runs), (1024, max(50, runs // 3))):
        for _ in range(10):
            r.render(P, size)  # warm-up: programs, framebuffers
        ts = []
        for i in range(n):
            P = validate({"view": "full", "roughness": (i % 100) / 100})
            t0 = time.perf_counter()
            r.render(P, size)
            ts.append((time.perf_counter() - t0) * 1e3)
        results[f"render_{size}_ms_p50"] = pct(ts, 50)
        results[f"render_{size}_ms_p95"] = pct(ts, 95)
    # baseline in the same run: a bare clear + readback of the same framebuffer size
    fbo = r._fbo(512, "u8")
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fbo.use(); fbo.clear(0.1, 0.1, 0.1, 1.0); fbo.read(components=4)
        ts.append((time.perf_counter() - t0) * 1e3)
    results["baseline_clear_readback_512_ms_p50"] = pct(ts, 50)


def bench_ibl(results: dict, runs: int = 300):
    """The IBL precomputation of a 512-per-face environment, and the IBL demo at 512 x 512."""
    from .params import validate
    from .render import Renderer
    from . import ibl
    r = Renderer()
    env = ibl.sky(1024)  # 2048 x 1024 equirect: texel density of 512-pixel faces
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        e = ibl.Environment(r.ctx, env, 512, restore=r.scratch_fbo())
        r.ctx.finish()
        ts.append(time.perf_counter() - t0)
        e.release()
    results["ibl_precompute_s"] = min(ts)
    P = validate({"lighting": "ibl", "view": "full"})
    for _ in range(10):
        r.render(P, 512)
    ts = []
    for i in range(runs):
        P = validate({"lighting": "ibl", "view": "full", "roughness": (i % 100) / 100})
        t0 = time.perf_counter()
        r.render(P, 512)
        ts.append((time.perf_counter() - t0) * 1e3)
    results["ibl_render_512_ms_p50"] = pct(ts, 50)
    results["ibl_render_512_ms_p95"] = pct(ts, 95)


def _plot_latencies(stats, kinds):
    """For each input event, the time until every plot in ``kinds`` has painted data at least that new."""
    paints = [p for p in stats.get("plotPaint", []) if p["kind"] in kinds and p["v"] is not None]
    out = []
    for inp in stats.get("inputs", []):
        worst = 0.0
        for k in kinds:
            ts = [p["t"] for p in paints if p["kind"] == k and p["v"] >= inp["v"] and p["t"] >= inp["t"]]
            if not ts:
                worst = None
                break
            worst = max(worst, min(ts) - inp["t"])
        if worst is not None:
            out.append(worst)
    return out


def _drive_slider(page, demo: str, events: int) -> dict:
    """Move a demo's roughness slider at 60 Hz in the page; returns the page's stats."""
    page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{demo}'))))")
    page.wait_for_function(f"window.__pbrDemos.get('{demo}') && window.__pbrDemos.get('{demo}').canvas.dataset.painted", timeout=30000)
    page.wait_for_timeout(1500)  # plots and lobe of this slide settle
    page.evaluate("window.__pbrStats.latencies = []; window.__pbrStats.inputs = []; window.__pbrStats.plotPaint = [];"
                  " if (window.PBRPlot && PBRPlot.drawMs) PBRPlot.drawMs.length = 0")
    page.evaluate("""async ([demo, n]) => {
        const s = document.querySelector(`#${demo} input[name=roughness]`);
        const t0 = performance.now();
        for (let i = 0; i < n; i++) {
          const x = 0.05 + 0.9 * (0.5 + 0.5 * Math.sin(i / 12));
          s.value = x.toFixed(2);
          s.dispatchEvent(new Event('input', {bubbles: true}));
          const next = t0 + (i + 1) * 1000 / 60;
          await new Promise(r => setTimeout(r, Math.max(0, next - performance.now())));
        }
    }""", [demo, events])
    page.wait_for_timeout(1500)
    return page.evaluate("window.__pbrStats")


def bench_browser(results: dict, events: int = 240, demo: str = "ggx", plain: str = "input-roughness",
                  navigations: int = 7):
    """Headless Debian chromium against the server started as the README does (make serve).

    first_frame_ms: navigation (page load with the demo slide's URL) to its first painted frame,
    median over repeated navigations (the first, with a cold browser cache, is reported apart).
    slider_to_paint_ms: input event to the first paint of a frame at least that new, on the GGX
    slide with its live plots; the same on a slide with no plots is reported beside it.
    plot_update_ms: input event to every 2D plot of the slide painted with data at least that new."""
    from .e2e import browser, served
    with served() as url, browser() as b:
        firsts = []
        for i in range(navigations):
            page = b.new_page(viewport={"width": 1920, "height": 1080})
            page.goto(f"{url}/?n={i}#/{demo}")
            page.wait_for_function(f"window.__pbrStats && window.__pbrStats.firstFrame['{demo}'] !== undefined", timeout=30000)
            firsts.append(page.evaluate(f"window.__pbrStats.firstFrame['{demo}']"))
            if i < navigations - 1:
                page.close()
        results["first_frame_ms"] = pct(firsts[1:], 50)
        results["first_frame_ms_cold_cache"] = firsts[0]
        # navigating to the demo slide from another slide of the open deck
        page.evaluate("Reveal.slide(0)")
        page.wait_for_timeout(500)
        page.evaluate(f"delete window.__pbrStats.firstFrame['{plain}']; window.__pbrDemos.get('{plain}').shownAt = undefined")
        page.evaluate(f"Reveal.slide(...Object.values(Reveal.getIndices(document.getElementById('{plain}'))))")
        page.wait_for_function(f"window.__pbrStats.firstFrame['{plain}'] !== undefined", timeout=30000)
        results["first_frame_slide_change_ms"] = page.evaluate(f"window.__pbrStats.firstFrame['{plain}']")

        stats = _drive_slider(page, demo, events)
        lat = stats["latencies"]
        results["slider_events"] = len(stats.get("inputs", []))
        results["slider_to_paint_ms_p50"] = pct(lat, 50)
        results["slider_to_paint_ms_p95"] = pct(lat, 95)
        kinds2d = sorted({p["kind"] for p in stats.get("plotPaint", [])} - {"lobe"})
        pl = _plot_latencies(stats, kinds2d)
        if pl:
            results["plot_update_ms_p50"] = pct(pl, 50)
            results["plot_update_ms_p95"] = pct(pl, 95)
        # of which drawing (plot.js: uPlot's setData for the line plots, the polar plot by hand)
        draws = page.evaluate("window.PBRPlot && PBRPlot.drawMs ? PBRPlot.drawMs.slice() : []")
        if draws:
            results["plot_draw_ms_p50"] = pct(draws, 50)
            results["plot_draw_ms_p95"] = pct(draws, 95)
        # the 3D lobe follows once the slider rests: time from the last input to its lobe
        last = max(stats.get("inputs", []), key=lambda i: i["v"], default=None)
        lobes = [p["t"] for p in stats.get("plotPaint", []) if p["kind"] == "lobe" and last and p["v"] is not None
                 and p["v"] >= last["v"] and p["t"] >= last["t"]]
        if lobes:
            results["lobe_after_slider_rests_ms"] = min(lobes) - last["t"]
        results["plot_kinds_measured"] = kinds2d
        stats = _drive_slider(page, plain, events)
        results["slider_to_paint_no_plots_ms_p50"] = pct(stats["latencies"], 50)
        results["slider_to_paint_no_plots_ms_p95"] = pct(stats["latencies"], 95)


def bench_figures(results: dict):
    """`pbr-lecture figures` for the whole deck at the default size (target: <= 60 s on 2 cores),
    once, into a temporary folder; with the number of figures and, as a baseline in the same run,
    one supersampled 2048 render and its PNG encoding in this process."""
    import tempfile
    from . import cli, figures
    from .params import validate
    from .render import Renderer
    from .slides import load_deck
    results["figures_count"] = len(figures.declared_figures(load_deck()))
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        rc = cli.main(["figures", "--out", d])
        results["figures_total_s"] = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"bench: pbr-lecture figures failed (exit {rc})")
    r = Renderer()
    P = validate({"view": "full"})
    figures.render_image(r, P, 64)
    t0 = time.perf_counter()
    figures.png_bytes(figures.render_image(r, P, figures.DEFAULT_SIZE))
    results["baseline_figure_2048_s"] = time.perf_counter() - t0


def bench_classroom(results: dict):
    """Classroom mode: presenter input to the frame at the last of N followers (lecture.bench_classroom)."""
    from .bench_classroom import bench_classroom as run
    run(results)


def bench_server(results: dict):
    from .bench_server import bench_server as run  # its own module (issue 13)
    run(results)


SECTIONS = {"render": bench_render, "ibl": bench_ibl, "browser": bench_browser, "figures": bench_figures, "classroom": bench_classroom,
            "server": bench_server}


def bench_offline(results: dict):
    """The whole deck's handout and static copy (lecture.bench_offline), after figures_total_s."""
    from .bench_offline import bench_offline as run
    run(results)


SECTIONS["offline"] = bench_offline


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m lecture.bench")
    ap.add_argument("--out", default="build/bench.json")
    ap.add_argument("--only", action="append", choices=sorted(SECTIONS))
    args = ap.parse_args(argv)
    out = Path(args.out)
    results = json.loads(out.read_text()) if out.exists() and args.only else {}
    for name, fn in SECTIONS.items():
        if args.only and name not in args.only:
            continue
        print(f"bench: {name} ...", flush=True)
        fn(results)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(json.dumps(results, indent=2, sort_keys=True))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
