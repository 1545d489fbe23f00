"""Everything that runs inside a worker process: the initialisers and the job functions, for the
server (lecture.serve.workers), the figures and the static copy (lecture.export.pool).

- a render worker owns one moderngl EGL context (lecture.gpu.render.Renderer, created in the
  worker's main thread and used only there): frames, probes, A/B pairs, 2D plot data (numpy),
  figures and the static copy's states;
- a lobe worker owns pyvista/VTK (its own process: VTK and moderngl EGL break each other);
- the heavy worker (exports) is a render worker at a lower CPU priority, so heavy work never
  delays a live frame.
"""
from __future__ import annotations

import io
import json
import math
import os
import shlex
import signal
import threading
import time
from pathlib import Path

import numpy as np
import simplejpeg
from PIL import Image

from lecture import __version__
from lecture.deck.figures import PLOT_FORMATS, _image_entry, _scale_note, compare_command
from lecture.deck.slides import SLIDES_DIR, load_deck
from lecture.gpu import gl, lobe, plotfig
from lecture.gpu.render import Renderer
from lecture.gpu.still import GAP, compose, effective_supersample, png_bytes, render_image
from lecture.lab import ab, brdfcheck, brdfplots
from lecture.lab.ab import Comparison, compare, frame_header, probe
from lecture.model import describe, plotdata, scene, textures
from lecture.model.conventions import conventions, jsonable
from lecture.model.display import resolve_display
from lecture.model.params import validate

_renderer = None
SIG_DIGITS = 5               # plot data: significant digits kept


def renderer():
    """This process's Renderer (made by :func:`init_render_worker`)."""
    return _renderer


def _exit_with_parent():
    """Workers end when the server does, even if it was killed without a chance to stop them.
    Ctrl-C and SIGTERM go to the whole process group (a terminal, `docker stop`, systemd): the
    server handles them and stops its workers, which ignore both themselves (no traceback from
    each of them, no pool broken under the server while it shuts down)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(0)
    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def init_render_worker():
    """A live render worker: an offline one, and every program variant the slides open with
    compiled up front (warm_up)."""
    init_offline_worker()
    warm_up(_renderer)


def opening_states(demo) -> tuple[list[dict], list[tuple[dict, dict]]]:
    """What a slide's demo shows when it opens: each view's state, the comparison beside it, and
    the A/B sides (A, B) where the slide opens in the A/B mode. A worker compiles these states'
    program variants before its first request; every other state's, the A/B mode's opened by a
    click included, are compiled on first use."""
    states = [demo.validate({"view": view}) for view in demo.views]
    if demo.compare:
        states.append(demo.validate(dict(demo.compare["set"])))
    sides = []
    if demo.ab and demo.ab.get("open"):
        sides.append(tuple(demo.validate(dict(demo.ab[side]["set"])) for side in ("a", "b")))
    return states, sides


def warm_up(renderer) -> int:
    """Compile every program variant the slides open with (opening_states) by drawing each state
    at 16 px: the first frame of a slide must not wait for a shader compile (100-300 ms a variant
    on llvmpipe without Mesa's shader cache); the renderer keeps each program once. Returns how
    many programs were compiled."""
    before = len(renderer.compiled)
    for s in load_deck(SLIDES_DIR):
        if s.demo is None:
            continue
        try:
            states, sides = opening_states(s.demo)
            for P in states:
                renderer.render(P, 16)
            for A, B in sides:
                compare(renderer, A, B, 16)
        except Exception:  # noqa: BLE001 - a warm-up failure shows up on the real request
            pass
    return len(renderer.compiled) - before


def init_heavy_worker():
    """A render worker that runs only when the cores are otherwise idle (Linux SCHED_IDLE: a CFS
    weight of 3 against a live worker's 1024; nice 10, a weight of 110, where SCHED_IDLE is not
    available), so exports and figures never take the cores from live frames; they finish in the
    gaps and once a drag rests."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(10)
    os.environ.setdefault("LP_NUM_THREADS", "1")  # llvmpipe: one thread, one core at most
    init_render_worker()


def init_texture_worker():
    """Textures are numpy only: no GL context, a light start; nice 5 (about a quarter of a live
    worker's share of a core under contention: the page's texture images still come quickly,
    a 1024 px set never takes the cores from frames)."""
    _exit_with_parent()
    os.nice(5)


def init_lobe_worker():
    _exit_with_parent()
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    # VTK renders on llvmpipe too: one thread, so a lobe never takes both cores from the frames
    os.environ.setdefault("LP_NUM_THREADS", "1")
    lobe.render_lobe(validate({}), size=(64, 64))  # import VTK and build the plotter now


def _jpeg(img, quality=88) -> bytes:
    # 4:2:0 chroma halves the bytes to encode, send and decode; the ball's shading is smooth
    return simplejpeg.encode_jpeg(img, quality=quality, colorspace="RGBX", colorsubsampling="420")


def job_frame(P: dict, size: int, fmt: str = "jpeg", quality: int = 90, brdf=None) -> tuple[dict, bytes]:
    """A frame of P; ``brdf``: a user's BRDF (lecture.model.brdffile.BrdfFile) as f_r."""
    t0 = time.perf_counter()
    img = _renderer.render(P, size, brdf=brdf)
    mode = resolve_display(P)
    meta = {"display": mode, "scale_max": _renderer.last_scale if mode in (2, 3) else None,
            "log_scale": P["log_scale"], "size": size,
            # the pixel of the key light's highlight: where the page's text alternative reads the ball
            "highlight": scene.highlight_pixel(P, size)}
    if fmt == "png":

        buf = io.BytesIO()
        Image.fromarray(img[..., :3].copy()).save(buf, format="PNG")
        data = buf.getvalue()
    else:
        data = _jpeg(img, quality)
    meta["render_ms"] = (time.perf_counter() - t0) * 1e3
    return meta, data


def job_probe(P: dict, size: int, x: int, y: int, brdf=None) -> dict:
    return _renderer.probe(P, size, x, y, brdf=brdf)


def job_brdf_compile(brdf, P: dict, size: int = 32) -> dict:
    """A user's BRDF compiled (the variant of P's view) and a first small frame drawn with it, so
    that a shader that never ends is found here, within the pool's deadline; a compile error is a
    BrdfCompileError with the file's lines. Returns the times."""
    t0 = time.perf_counter()
    _renderer.render(P, size, brdf=brdf)
    return {"compile_ms": (time.perf_counter() - t0) * 1e3}


def job_plot(kind: str, P: dict, options: dict, brdf=None) -> str:
    """The plot's data, already as JSON text: the server sends the same text to every waiter. With
    a user's BRDF, its values from the GPU beside the lecture's term (lecture.lab.brdfplots)."""
    if brdf is not None:
        return json.dumps(brdfplots.plot_data(_renderer, kind, P, brdf, **options), separators=(",", ":"))
    return json.dumps(plotdata.plot_data(kind, P, **options), separators=(",", ":"))


def job_brdf_lobe_values(P: dict, options: dict, brdf) -> list:
    """A render worker's half of a user's BRDF's 3D lobe: its values at the lobe's directions (the
    lobe worker, which has no GL context, draws them: job_lobe with options values)."""
    return brdfplots.lobe_values(_renderer, P, brdf, cos_weighted=bool(options.get("cos_weighted"))).tolist()


def job_lobe(P: dict, options: dict) -> tuple[bytes, list]:
    """The lobe image, and its pick points for the readout under the cursor."""
    return lobe.render_lobe(P, **options), lobe.last_pick()


TEXTURES = ("albedo", "roughness", "metalness", "normal", "height")


def job_textures(size: int) -> dict[str, bytes]:
    """Every map of the procedural brick wall at one size, as PNG bytes (the server keeps them in
    its byte-bounded cache). The generator's own caches are emptied afterwards: one 1024 px
    material is about 80 MB of float arrays, and this process must not keep one per size."""

    out = {}
    for name in TEXTURES:
        buf = io.BytesIO()
        Image.fromarray(textures.to_uint8(textures.generate(name, size))).save(buf, format="PNG")
        out[name] = buf.getvalue()
    for f in (getattr(textures, n, None) for n in ("_material", "_normal_map", "_bricks", "_grid")):
        if hasattr(f, "cache_clear"):
            f.cache_clear()
    return out


def job_pid() -> int:
    return os.getpid()


def job_sleep(seconds: float) -> int:
    """For tests of the deadline: a job that takes as long as asked."""
    time.sleep(seconds)
    return os.getpid()


# -- the A/B lab (lecture.lab.ab) -------------------------------------------------------------------

def _worker_renderer():
    """This render worker's Renderer (lecture.serve.jobs)."""
    return renderer()


def _key(P: dict) -> tuple:
    return tuple(sorted((k, repr(v)) for k, v in P.items()))


def cached(renderer, A: dict, B: dict, size: int) -> Comparison:
    """The comparison of A and B at size, kept for the probe that follows it (the last two)."""
    key = (_key(A), _key(B), int(size))
    if key not in _CACHE:
        if len(_CACHE) >= 2:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = compare(renderer, A, B, size)
    return _CACHE[key]


def job_ab(A: dict, B: dict, size: int, quality: int = 90) -> tuple[dict, bytes]:
    """A, B and the difference as three JPEGs one after the other; the header says each one's
    length (``parts``), the statistics, the difference's scale and unit."""

    t0 = time.perf_counter()
    cmp = cached(_worker_renderer(), A, B, size)
    parts = [simplejpeg.encode_jpeg(np.ascontiguousarray(img), quality=quality, colorspace="RGB",
                                    colorsubsampling="420")
             for img in (cmp.a_display, cmp.b_display, cmp.difference_image())]
    meta = {**frame_header(cmp), "size": int(size), "parts": [len(p) for p in parts],
            "render_ms": (time.perf_counter() - t0) * 1e3}
    return meta, b"".join(parts)


def job_brdf_check(brdf, term: str, tolerance: float, size: int, quality: int = 90) -> tuple[dict, bytes]:
    """The check of a user's BRDF against the lecture's term (lecture.lab.brdfcheck): the verdict and
    every state's numbers in the header, and A, B and the difference of the state with the largest
    error as three JPEGs one after the other (``parts``: their lengths), as job_ab sends them."""
    t0 = time.perf_counter()
    c = brdfcheck.check(_worker_renderer(), brdf, term, size, tolerance)
    w = c.worst.comparison
    parts = [simplejpeg.encode_jpeg(np.ascontiguousarray(img), quality=quality, colorspace="RGB",
                                    colorsubsampling="420")
             for img in (w.a_display, w.b_display, w.difference_image())]
    meta = {"check": c.public(), "shown": c.states.index(c.worst), "scale_max": w.top, "a_scale_max": w.A["scale_max"],
            "unit": w.unit, "size": int(size), "parts": [len(p) for p in parts],
            "render_ms": (time.perf_counter() - t0) * 1e3}
    return meta, b"".join(parts)


def job_ab_probe(A: dict, B: dict, size: int, x: int, y: int) -> dict:
    r = _worker_renderer()
    return probe(r, cached(r, A, B, size), x, y)


# -- figures (lecture.export.figures) ----------------------------------------------------------------

def _sidecar(task, gl_renderer, files) -> dict:
    return {"figure": task["name"], "slide": task["slide"], "file": f"slides/{task['file']}",
            "index": task["index"], "kind": task["kind"], "title": task["title"],
            "version": __version__, "gl_renderer": gl_renderer, "files": files}


# -- tasks (run in worker processes) ----------------------------------------------------------------
def with_scale(renderer, P: dict, size: int) -> dict:
    """P with its automatic numeric scale (grey, false colour) made explicit, from the GPU at the
    size the figure renders (Renderer.auto_scale), so the image, its label and its sidecar agree."""
    if P["scale_max"] == 0 and resolve_display(P) in (2, 3):
        return {**P, "scale_max": renderer.auto_scale(P, size)}
    return P


def run_render_task(renderer, task: dict) -> dict:
    """A render, sweep or grid figure: PNG and sidecar written; returns what was written."""
    out = Path(task["out"]) / task["slide"]
    name = task["name"]
    png = out / f"{name}.png"
    gl_renderer = gl.describe(renderer.ctx)["GL_RENDERER"]
    size, ss = task["size"], task["supersample"]
    side = _sidecar(task, gl_renderer, [png.name, f"{name}.json"])
    if task["kind"] == "compare":
        (la, A), (lb, B) = task["tiles"][0]
        cmp = ab.compare(renderer, A, B, size, log=task["options"].get("log", False))
        img, layout = ab.figure(cmp, la, lb, task["title"])
        side.update({"layout": layout, **ab.sidecar(cmp, la, lb),
                     "description": describe.compare(task["title"], la or ab.side_label(cmp.A, cmp.B),
                                                     lb or ab.side_label(cmp.B, cmp.A), cmp.stats, cmp.unit),
                     "reproduce": shlex.join(compare_command(cmp, la, lb, task["title"], png.name))})
    elif task["kind"] == "render":
        P = with_scale(renderer, task["P"], size * effective_supersample(size, ss))
        img = render_image(renderer, P, size, ss)
        side.update(_image_entry(P, size, ss, png.name))
        side["description"] = describe.render(task["title"], P, P["scale_max"] or None)
    else:
        imgs, labels, entries = [], [], []
        for r, row in enumerate(task["tiles"]):
            imgs.append([]), labels.append([])
            for c, (label, P) in enumerate(row):
                P = with_scale(renderer, P, size * effective_supersample(size, ss))
                imgs[-1].append(render_image(renderer, P, size, ss))
                labels[-1].append(label + _scale_note(P))
                e = _image_entry(P, size, ss, f"{name}-r{r}c{c}.png")
                entries.append({"row": r, "col": c, "label": labels[-1][-1], **e})
        img, boxes = compose(imgs, labels, task["title"])
        for e in entries:
            e["box"] = boxes[e["row"]][e["col"]]
        side.update({"params": jsonable(task["P"]), "tile_size": size,
                     "description": describe.tiles(task["title"], labels, task["P"]),
                     "layout": {"rows": len(imgs), "cols": max(len(x) for x in imgs),
                                "gap": GAP, "label": "under each tile"},
                     "conventions": conventions(task["P"]), "tiles": entries})
    _write(png, png_bytes(img))
    side["image_size"] = [int(img.shape[1]), int(img.shape[0])]
    _write_json(out / f"{name}.json", side)
    return {"id": f"{task['slide']}/{name}", "files": [str(png), str(out / f"{name}.json")]}


def run_plot_task(task: dict) -> dict:
    """A 2D plot (SVG, PDF, PNG through lecture.model.plotdata.figure) or, for plot=lobe, the 3D lobe
    (PNG through lecture.gpu.lobe, pyvista: call this only in a process without a GL context)."""
    out = Path(task["out"]) / task["slide"]
    name, P, kind = task["name"], task["P"], task["plot"]
    files = []
    if kind == "lobe":
        s = task["size"]
        data = lobe.render_lobe(P, size=(s, s), overlay=task["overlay"], fmt="png", **task["options"])
        _write(out / f"{name}.png", data)
        files.append(f"{name}.png")
        how = {"module": "lecture.gpu.lobe.render_lobe", "size": [s, s]}
    else:
        dpi = 200
        for fmt in PLOT_FORMATS:
            data = plotfig.figure(kind, P, fmt, overlay=task["overlay"], dpi=dpi, **task["options"])
            _write(out / f"{name}.{fmt}", data)
            files.append(f"{name}.{fmt}")
        how = {"module": "lecture.gpu.plotfig.figure", "figsize_in": [6.4, 4.8], "dpi": dpi}
    side = _sidecar(task, None, files + [f"{name}.json"])
    side.update({"plot": kind, "options": task["options"], **how, "params": jsonable(P),
                 "description": describe.lobe(P) if kind == "lobe" else
                 describe.plot(plotdata.plot_data(kind, P, **task["options"])),
                 "overlay": [jsonable(Q) for Q in task["overlay"]], "conventions": conventions(P),
                 "reproduce": (f"python -c \"from lecture.gpu import plotfig; from lecture.model import params; "
                               f"import json,sys; "
                               f"P = params.validate(json.load(open('{name}.json'))['params']); "
                               f"sys.stdout.buffer.write(plotfig.figure('{kind}', P, 'svg'))\"")
                 if kind != "lobe" else None})
    _write_json(out / f"{name}.json", side)
    return {"id": f"{task['slide']}/{name}", "files": [str(out / f) for f in files + [f"{name}.json"]]}


def job_export(P: dict, size: int) -> bytes:
    """The page's Export button: the supersampled figure render, as PNG bytes (in the server's
    heavy worker, lecture.serve.jobs.init_heavy_worker)."""
    return png_bytes(render_image(renderer(), P, size))


def job_figure(task: dict) -> dict:
    """One figure (render, sweep, grid, or a 2D plot) in a render worker (lecture.serve.jobs)."""
    if task["kind"] == "plot":
        if task["plot"] == "lobe":
            raise RuntimeError("a lobe figure must run in a lobe worker (no GL context): job_figure_lobe")
        return run_plot_task(task)
    return run_render_task(renderer(), task)


def job_figure_lobe(task: dict) -> dict:
    """A lobe figure, in a lobe worker (pyvista; this process never creates a moderngl context)."""
    return run_plot_task(task)


# -- the static copy (lecture.export.static) ---------------------------------------------------------
def init_offline_worker():
    """A render worker for offline work (figures, the static copy) without the server's warm-up of
    every program variant: a build compiles only the variants it renders."""
    global _renderer
    _exit_with_parent()
    _renderer = Renderer()
    if os.environ.get("PBR_ENV_FILE"):
        _renderer.load_environment(os.environ["PBR_ENV_FILE"])
    if os.environ.get("PBR_NORMAL_MAP_FILE"):
        _renderer.load_normal_map(os.environ["PBR_NORMAL_MAP_FILE"])
    plotdata.warm()


def _frame(P, size):
    meta, data = job_frame(P, size, "jpeg", QUALITY)
    meta.pop("render_ms", None)  # a timing: not part of a deterministic copy
    return meta, data


def job_states(tasks: list) -> list:
    """In a render worker: [(index, P, compare P or None, [plot kinds])] -> frames and plot data."""
    out = []
    for i, P, C, kinds in tasks:
        meta, data = _frame(P, FRAME_SIZE)
        r = {"i": i, "h": meta, "b": data}
        if C is not None:
            cm, cd = _frame(C, COMPARE_SIZE)
            r["ch"], r["cb"] = cm, cd
        # JSON text from the job, to fewer digits here (in parallel, not in the main process)
        r["plots"] = {k: rounded(json.loads(job_plot(k, P, {}))) for k in kinds}
        out.append(r)
    return out


def job_lobes(tasks: list) -> list:
    """In the lobe worker: [(index, P)] -> JPEG lobe and a subset of its pick points."""

    out = []
    for i, P in tasks:
        img = lobe.render_lobe(P, **LOBE_OPTIONS, fmt="rgb")  # the server's lobe job, its pixels unencoded
        pick = lobe.last_pick()
        data = simplejpeg.encode_jpeg(img, quality=QUALITY, colorspace="RGB", colorsubsampling="420")
        if len(pick) > PICK_POINTS:
            pick = [pick[int(k * (len(pick) - 1) / (PICK_POINTS - 1))] for k in range(PICK_POINTS)]
        # [x, y, depth, value, theta, phi]: pixels to 0.1, the rest to 4 significant digits
        pick = [[round(q[0], 1), round(q[1], 1)] + [float(f"{v:.4g}") for v in q[2:]] for q in pick]
        out.append({"i": i, "b": data, "pick": pick})
    return out


def job_still(view: str, P: dict, size: int) -> bytes:
    return _frame(P, size)[1]


FRAME_SIZE, COMPARE_SIZE, QUALITY = 512, 320, 85


LOBE_OPTIONS = {"azimuth": 30.0, "elevation": 25.0, "size": (320, 320)}  # the page's default camera


PICK_POINTS = 100            # lobe hover readout: a subset of the server's pick points


# -- plot data: fewer digits, repeated parts once ----------------------------------------------------
def _round(v: float):
    return float(f"{v:.{SIG_DIGITS}g}") if math.isfinite(v) else None


def _round_floats(vals: list) -> list:
    """_round of each, in numpy (a curve's values: 15 times faster than one by one): scaled to
    SIG_DIGITS digits, rounded, scaled back; the non-finite and the extreme ones one by one."""
    x = np.asarray(vals, float)
    with np.errstate(invalid="ignore", over="ignore"):
        ax = np.abs(x)
        plain = np.isfinite(x) & (ax > 1e-200) & (ax < 1e200)
        scale = 10.0 ** (SIG_DIGITS - 1 - np.floor(np.log10(np.where(plain, ax, 1.0))))
        out = np.where(plain | (x == 0), np.round(x * scale) / scale, 0.0).tolist()
    for i in np.nonzero(~(plain | (x == 0)))[0]:
        out[i] = _round(vals[i])
    return out


def rounded(o):
    if isinstance(o, float):
        return _round(o)
    if isinstance(o, dict):
        return {k: rounded(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        if o and all(type(v) is float for v in o):  # the common case: a curve's values
            return _round_floats(o)
        return [rounded(v) for v in o]
    return o


def _write(path: Path, data: bytes):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)


def _write_json(path: Path, obj):
    _write(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


_CACHE: dict = {}
