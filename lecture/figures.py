"""Figure export: the figures the slides declare, rendered at high resolution, each with a sidecar.

A slide declares its figures in front matter (checked, with the slide file and the field named,
before anything renders):

    figures:
      - {name: ggx-d, kind: render, params: {view: D, roughness: 0.3}}
      - {name: ggx-sweep, kind: sweep, params: {view: D}, sweep: {roughness: [0, 0.25, 0.5, 1]}}
      - {name: terms, kind: grid, rows: {view: [D, G, F]}, cols: {roughness: [0.1, 0.5, 1]}}
      - {name: ggx-curve, kind: plot, plot: curve_D, params: {roughness: 0.3},
         overlay: [{roughness: 0.1}], log: true}

Fields: ``name`` (lower-case letters, digits, dashes; unique in the slide), ``kind`` (render,
sweep, grid, plot), ``params`` (validated by the slide's demo, Demo.validate, when it has one, else
by lecture.params.validate), optional ``size`` (render: the image; sweep / grid: one tile),
``supersample`` (1 to 4, default 2); sweep: ``sweep: {param: [values]}``; grid: ``rows`` and
``cols``, each ``{param: [values]}``; plot: ``plot`` (one of lecture.plots.PLOTS or ``lobe``),
optional ``term``, ``log``, ``cos_weighted``, ``overlay`` (a list of params, drawn dashed).

Outputs, under ``OUT/<slide id>/``: ``<name>.png`` (plots also ``.svg`` and ``.pdf``; the 3D lobe
PNG only) and ``<name>.json``: every parameter, the conventions in effect, the GL renderer, the
project version and the ``pbr-lecture render`` command line that reproduces each image.

Renders are supersampled: drawn at ``supersample`` times the size (at most the renderer's
MAX_SIZE) and box-filtered in linear light (the sRGB / gamma 2.2 encoding undone, averaged in
float, encoded again); numeric views (false colour, grey, normals) are averaged as they are
displayed. The same inputs give the same bytes.

This module imports neither moderngl nor pyvista at import time: render tasks run in processes
that own a Renderer (lecture.jobs), lobe tasks in processes that never create a GL context.
"""
from __future__ import annotations

import io
import json
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .params import MIN_ROUGHNESS, PARAMS, ParamError, alpha_of, validate

DEFAULT_SIZE = 2048
SUPERSAMPLE = 2
MAX_SIZE = 4096  # lecture.render.MAX_SIZE (not imported: no GL in this module's import)
KINDS = ("render", "sweep", "grid", "plot", "compare")
PLOT_KINDS = ("polar", "curve_D", "curve_G", "curve_F", "albedo", "lobe")
FIELDS = {
    "render": {"name", "kind", "params", "size", "supersample", "title"},
    "sweep": {"name", "kind", "params", "size", "supersample", "sweep", "title"},
    "grid": {"name", "kind", "params", "size", "supersample", "rows", "cols", "title"},
    "plot": {"name", "kind", "params", "plot", "term", "log", "cos_weighted", "overlay", "size", "title"},
    "compare": {"name", "kind", "params", "a", "b", "size", "title", "log"},  # lecture.compare
}
PLOT_FORMATS = ("svg", "pdf", "png")
_NAME = re.compile(r"^[a-z0-9][a-z0-9-]*$")
FONT_DIR = Path("/usr/share/fonts/truetype/dejavu")
LABEL_COLOR = (225, 225, 225)
GAP = 4  # pixels between tiles


class FigureError(ValueError):
    """Bad figure declarations; the message names each slide file and field."""


@dataclass
class Figure:
    slide: str                  # slide id
    file: str                   # slide file name
    index: int                  # position in the slide's figures list
    name: str
    kind: str
    P: dict                     # the base parameters (every one, validated)
    size: int = DEFAULT_SIZE    # render: the image; sweep / grid: one tile
    supersample: int = SUPERSAMPLE
    tiles: list = field(default_factory=list)   # sweep / grid: rows of [(label, P)]
    plot: str | None = None
    options: dict = field(default_factory=dict)  # plot: term, log, cos_weighted
    overlay: list = field(default_factory=list)  # plot: further parameter sets
    title: str = ""

    @property
    def id(self) -> str:
        return f"{self.slide}/{self.name}"

    def task(self, out: Path) -> dict:
        """What a worker process needs (picklable)."""
        return {"slide": self.slide, "file": self.file, "index": self.index, "name": self.name,
                "kind": self.kind, "P": self.P, "size": self.size, "supersample": self.supersample,
                "tiles": self.tiles, "plot": self.plot, "options": self.options,
                "overlay": self.overlay, "title": self.title, "out": str(out)}

    def cost(self) -> float:
        """Rough relative time, to start the long ones first."""
        if self.kind == "plot":
            return 1.5
        ss = effective_supersample(self.size, self.supersample)
        n = sum(len(r) for r in self.tiles) or 1
        return n * (self.size * ss / 2048) ** 2 + n * (self.size / 2048) ** 2


# -- declarations ---------------------------------------------------------------------------------
def _where_field(prefix: str, e: Exception, names) -> str:
    """'figures[1].params.roughness=2 is out of range ...' from a ParamError 'roughness=2 ...'."""
    msg = str(e)
    for n in names:
        if msg.startswith(f"{n}="):
            return f"{prefix}.{msg}"
    return f"{prefix}: {msg}"


def _validator(slide):
    if slide.demo is not None:
        return slide.demo.validate
    return validate


def _int_field(raw, key, lo, hi, default, where):
    v = raw.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise FigureError(f"{where}.{key}={v!r} is not allowed: an integer from {lo} to {hi}")
    return v


def _axis(raw, key, where, base, check):
    """A sweep / rows / cols mapping {param: [values]} -> [(name, value, P)]."""
    ax = raw.get(key)
    if not isinstance(ax, dict) or len(ax) != 1:
        raise FigureError(f"{where}.{key} must be a mapping of one parameter to a list of values, "
                          f"e.g. {{roughness: [0, 0.5, 1]}}")
    (name, values), = ax.items()
    if name not in PARAMS:
        raise FigureError(f"{where}.{key}.{name}: unknown parameter: known are {', '.join(PARAMS)}")
    if not isinstance(values, list) or not values:
        raise FigureError(f"{where}.{key}.{name} must be a non-empty list of values")
    out = []
    for j, v in enumerate(values):
        try:
            P = check({**base, name: v})
        except ParamError as e:
            raise FigureError(f"{where}.{key}.{name}[{j}]: {e}") from None
        out.append((name, P[name], P))
    return out


def _label_value(v) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return ",".join(f"{c:g}" for c in v)
    return str(v)


def parse_figure(slide, i: int, raw: Any, default_size: int = DEFAULT_SIZE) -> Figure:
    where = f"{slide.file}: figures[{i}]"
    if not isinstance(raw, dict):
        raise FigureError(f"{where} must be a mapping {{name, kind, params, ...}}")
    name = raw.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise FigureError(f"{where}.name={name!r} is not allowed: lower-case letters, digits and dashes")
    kind = raw.get("kind", "render")
    if kind not in KINDS:
        raise FigureError(f"{where}.kind={kind} is not a known kind: allowed {', '.join(KINDS)}")
    unknown = sorted(set(raw) - FIELDS[kind])
    if unknown:
        raise FigureError(f"{where}.{unknown[0]}: unknown field for kind {kind} "
                          f"(known: {', '.join(sorted(FIELDS[kind]))})")
    params = raw.get("params") or {}
    if not isinstance(params, dict):
        raise FigureError(f"{where}.params must be a mapping of parameter name to value")
    check = _validator(slide)
    title = raw.get("title", "")
    if not isinstance(title, str):
        raise FigureError(f"{where}.title must be a string")
    if kind == "plot":
        plot = raw.get("plot")
        if plot not in PLOT_KINDS:
            raise FigureError(f"{where}.plot={plot} is not a known plot kind: allowed {', '.join(PLOT_KINDS)}")
        # a plot is not a render of the demo: its term is an option, so the view is not restricted
        try:
            P = validate({**(slide.demo.fixed if slide.demo else {}), **params},
                         slide.demo.decl if slide.demo else None)
        except ParamError as e:
            raise FigureError(_where_field(f"{where}.params", e, PARAMS)) from None
        options = {}
        term = raw.get("term")
        if term is not None:
            from .plots import TERMS
            if term not in TERMS:
                raise FigureError(f"{where}.term={term} is not a known term: allowed {', '.join(TERMS)}")
            options["term"] = term
        for k in ("log", "cos_weighted"):
            if k in raw:
                if not isinstance(raw[k], bool):
                    raise FigureError(f"{where}.{k}={raw[k]!r} must be true or false")
                options[k] = raw[k]
        overlay = raw.get("overlay") or []
        if not isinstance(overlay, list):
            raise FigureError(f"{where}.overlay must be a list of parameter mappings")
        Qs = []
        for j, o in enumerate(overlay):
            if not isinstance(o, dict):
                raise FigureError(f"{where}.overlay[{j}] must be a mapping of parameter name to value")
            try:
                Qs.append(validate({**P, **o}, slide.demo.decl if slide.demo else None))
            except ParamError as e:
                raise FigureError(_where_field(f"{where}.overlay[{j}]", e, PARAMS)) from None
        size = _int_field(raw, "size", 64, MAX_SIZE, min(1024, default_size), where)
        return Figure(slide.id, slide.file, i, name, kind, P, size=size, plot=plot, options=options,
                      overlay=Qs, title=title)
    try:
        P = check(params)
    except ParamError as e:
        raise FigureError(_where_field(f"{where}.params", e, PARAMS)) from None
    if kind == "compare":
        return _parse_compare(slide, i, raw, params, check, where, default_size, title)
    ss = _int_field(raw, "supersample", 1, 4, SUPERSAMPLE, where)
    if kind == "render":
        size = _int_field(raw, "size", 16, MAX_SIZE, default_size, where)
        return Figure(slide.id, slide.file, i, name, kind, P, size=size, supersample=ss, title=title)
    tile = _int_field(raw, "size", 16, MAX_SIZE, max(16, default_size // 4), where)
    if kind == "sweep":
        cells = _axis(raw, "sweep", where, params, check)
        tiles = [[(_label_value(v) if n == "view" else f"{n} {_label_value(v)}", Q) for n, v, Q in cells]]
    else:
        rows = _axis(raw, "rows", where, params, check)
        cols = _axis(raw, "cols", where, params, check)
        if rows[0][0] == cols[0][0]:
            raise FigureError(f"{where}.cols: {cols[0][0]} is already the rows' parameter")
        tiles = []
        for rn, rv, _ in rows:
            line = []
            for j, (cn, cv, _) in enumerate(cols):
                vals = {**params, rn: rv, cn: cv}
                try:
                    Q = check(vals)
                except ParamError as e:
                    raise FigureError(_where_field(f"{where}.cols.{cn}[{j}]", e, PARAMS)) from None
                rl = _label_value(rv) if rn == "view" else f"{rn} {_label_value(rv)}"
                cl = _label_value(cv) if cn == "view" else f"{cn} {_label_value(cv)}"
                line.append((f"{rl}, {cl}", Q))
            tiles.append(line)
    return Figure(slide.id, slide.file, i, name, kind, P, size=tile, supersample=ss, tiles=tiles,
                  title=title)


def _parse_compare(slide, i, raw, params, check, where, default_size, title) -> Figure:
    """kind compare: ``a`` and ``b``, each {label, set: {name: value}} (set may use
    preset: lecture / learnopengl), over the shared ``params``; ``size`` is one image's."""
    from .compare import MAX_SIZE as CMP_MAX, expand
    tiles = []
    for side in ("a", "b"):
        entry = raw.get(side)
        if not isinstance(entry, dict) or not isinstance(entry.get("set"), dict):
            raise FigureError(f"{where}.{side} must be {{label: ..., set: {{name: value}}}}")
        unknown = sorted(set(entry) - {"label", "set"})
        if unknown:
            raise FigureError(f"{where}.{side}.{unknown[0]}: unknown field (known: label, set)")
        try:
            Q = check({**params, **expand(entry["set"])})
        except ParamError as e:
            raise FigureError(_where_field(f"{where}.{side}.set", e, PARAMS)) from None
        tiles.append((str(entry.get("label", "")), Q))
    if tiles[0][1]["view"] != tiles[1][1]["view"]:
        raise FigureError(f"{where}: a and b show different views: a comparison shows one term (set view in params)")
    size = _int_field(raw, "size", 16, CMP_MAX, min(CMP_MAX, max(16, default_size // 2)), where)
    log = raw.get("log", False)
    if not isinstance(log, bool):
        raise FigureError(f"{where}.log={log!r} must be true or false (the difference on a log10 scale)")
    return Figure(slide.id, slide.file, i, raw["name"], "compare", tiles[0][1], size=size, supersample=1,
                  tiles=[tiles], title=title, options={"log": log})


def declared_figures(deck, only: list[str] | None = None, default_size: int = DEFAULT_SIZE) -> list[Figure]:
    """Every figure the deck declares (or those of the slides in ``only``), all checked first:
    a FigureError lists every bad declaration, with the slide file and the field."""
    errors, out = [], []
    ids = {s.id for s in deck}
    for sid in only or ():
        if sid not in ids:
            errors.append(f"--only {sid}: unknown slide id: known are {', '.join(s.id for s in deck)}")
    for s in deck:
        raw = s.meta.get("figures")
        if raw is None:
            if only and s.id in only:
                errors.append(f"{s.file}: --only {s.id}: this slide declares no figures")
            continue
        if not isinstance(raw, list):
            errors.append(f"{s.file}: figures must be a list of figure declarations")
            continue
        names = {}
        for i, r in enumerate(raw):
            try:
                f = parse_figure(s, i, r, default_size)
            except FigureError as e:
                errors.append(str(e))
                continue
            if f.name in names:
                errors.append(f"{s.file}: figures[{i}].name={f.name} is also figures[{names[f.name]}]'s name")
                continue
            names[f.name] = i
            if not only or s.id in only:
                out.append(f)
    if errors:
        raise FigureError("\n".join(errors))
    return out


# -- supersampled rendering -------------------------------------------------------------------------
def effective_supersample(size: int, ss: int = SUPERSAMPLE) -> int:
    """The factor actually used: the render (size * factor) must fit the renderer's MAX_SIZE."""
    return max(1, min(int(ss), MAX_SIZE // int(size)))


def _decode_lut(encoding: str) -> np.ndarray:
    c = np.arange(256, dtype=np.float64) / 255.0
    if encoding == "srgb":
        lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    else:  # gamma22
        lin = c ** 2.2
    return lin.astype(np.float32)


def _encode(x: np.ndarray, encoding: str) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    if encoding == "srgb":
        return np.where(x >= np.float32(0.0031308),
                        np.float32(1.055) * np.power(x, np.float32(1 / 2.4)) - np.float32(0.055),
                        np.float32(12.92) * x)
    return np.power(x, np.float32(1 / 2.2))


def linear_light(P: dict) -> str | None:
    """The encoding to undo before averaging: only colour images with a non-linear encoding."""
    from .display import resolve_display
    if resolve_display(P) == 1 and P["encoding"] in ("srgb", "gamma22"):
        return P["encoding"]
    return None


def downsample(img: np.ndarray, ss: int, encoding: str | None) -> np.ndarray:
    """Box filter ss x ss of a display image (uint8 H x W x 3+), in linear light when ``encoding``
    names the curve to undo; uint8 H/ss x W/ss x 3, rounded half up. Deterministic."""
    rgb = img[..., :3]
    if ss == 1:
        return np.ascontiguousarray(rgb)
    h, w = rgb.shape[0] // ss, rgb.shape[1] // ss
    x = _decode_lut(encoding)[rgb] if encoding else rgb.astype(np.float32) / np.float32(255.0)
    x = x[:h * ss, :w * ss].reshape(h, ss, w, ss, 3).mean(axis=(1, 3), dtype=np.float32)
    if encoding:
        x = _encode(x, encoding)
    return np.floor(np.clip(x, 0.0, 1.0) * np.float32(255.0) + np.float32(0.5)).astype(np.uint8)


def render_image(renderer, P: dict, size: int, supersample: int = SUPERSAMPLE) -> np.ndarray:
    """The display image of P at size x size (uint8 RGB), supersampled: the one path behind
    figures, the page's Export button and ``pbr-lecture render --supersample``."""
    ss = effective_supersample(size, supersample)
    img = renderer.render(P, size * ss)
    return downsample(img, ss, linear_light(P))


def png_bytes(img: np.ndarray) -> bytes:
    """Deterministic PNG (lecture.export.save_png's encoding), as bytes."""
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img[..., :3])).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


# -- sidecars -------------------------------------------------------------------------------------
def _set_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return ",".join(repr(float(c)) for c in v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def command(P: dict, size: int, supersample: int, out: str) -> list[str]:
    """The ``pbr-lecture render`` argv that reproduces this image: every parameter set."""
    argv = ["pbr-lecture", "render", P["view"], "--size", str(size), "--supersample", str(supersample)]
    for k, v in P.items():
        if k != "view":
            argv += ["--set", f"{k}={_set_value(v)}"]
    return argv + ["--out", out]


def compare_command(cmp, a_label: str, b_label: str, title: str, out: str) -> list[str]:
    """The ``pbr-lecture compare`` argv that reproduces a comparison figure."""
    argv = ["pbr-lecture", "compare", cmp.A["view"], "--size", str(cmp.size)]
    for k, v in cmp.A.items():
        if k == "view":
            continue
        if cmp.B[k] == v:
            argv += ["--set", f"{k}={_set_value(v)}"]
        else:
            argv += ["--a", f"{k}={_set_value(v)}", "--b", f"{k}={_set_value(cmp.B[k])}"]
    for flag, text in (("--a-label", a_label), ("--b-label", b_label), ("--title", title)):
        if text:
            argv += [flag, text]
    return argv + (["--diff-log"] if cmp.log else []) + ["--out", out]


def jsonable(P: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in P.items()}


def conventions(P: dict) -> dict:
    from .display import resolve_display, resolve_scale
    mode = resolve_display(P)
    name = {1: "color", 2: "grey", 3: "false", 4: "direct"}[mode]
    return {
        "alpha_remap": P["alpha_remap"],
        "alpha": "roughness^2" if P["alpha_remap"] else "roughness",
        "alpha_value": alpha_of(P),
        "k_mode": P["k_mode"],
        "k": "(roughness + 1)^2 / 8" if P["k_mode"] == "direct" else "alpha / 2",
        "MIN_ROUGHNESS": MIN_ROUGHNESS,
        "display": name,
        "scale_max": resolve_scale(P) if mode in (2, 3) else None,
        "log_scale": P["log_scale"],
        "exposure": P["exposure"],
        "tonemap": P["tonemap"],
        "encoding": P["encoding"],
        "D": "GGX / Trowbridge-Reitz", "G": "Smith, Schlick-GGX G1", "F": "Schlick",
        "diffuse": "Lambert, k_d = (1 - F)(1 - metalness)",
        "light": "point lights, radiance intensity / distance^2" if P["lighting"] == "point"
                 else f"{P['lighting']}: split-sum image-based lighting",
    }


def _image_entry(P, size, ss, out_name):
    ssx = effective_supersample(size, ss)
    argv = command(P, size, ss, out_name)
    enc = linear_light(P)
    return {"params": jsonable(P), "size": size, "supersample": ssx, "render_size": size * ssx,
            "downsample": (f"{ssx}x{ssx} box filter in linear light ({enc} decoded, averaged in float32, "
                           f"encoded again)") if enc and ssx > 1 else
                          (f"{ssx}x{ssx} box filter of the displayed values in float32" if ssx > 1 else "none"),
            "conventions": conventions(P), "command": shlex.join(argv), "argv": argv}


def _sidecar(task, gl_renderer, files) -> dict:
    return {"figure": task["name"], "slide": task["slide"], "file": f"slides/{task['file']}",
            "index": task["index"], "kind": task["kind"], "title": task["title"],
            "version": __version__, "gl_renderer": gl_renderer, "files": files}


def _write(path: Path, data: bytes):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)


def _write_json(path: Path, obj):
    _write(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


# -- composing sweeps and grids ---------------------------------------------------------------------
def _font(px: int):
    from PIL import ImageFont
    f = FONT_DIR / "DejaVuSans.ttf"
    if f.exists():
        return ImageFont.truetype(str(f), px)
    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def compose(tiles: list[list[np.ndarray]], labels: list[list[str]], title: str = "") -> tuple[np.ndarray, list]:
    """Tiles (uint8 s x s x 3) in rows, each with its label (one or two lines) under it, on the
    demo's background; a title above when given. Returns the image and each tile's box
    [x, y, width, height] (rows of them)."""
    from PIL import Image, ImageDraw
    from .render import BACKGROUND
    s = tiles[0][0].shape[0]
    line = max(12, s // 14)
    font = _font(max(9, int(line * 0.8)))
    lines = max(len(lb.split("\n")) for row in labels for lb in row)
    band = line * lines + line // 2
    head = 2 * line if title else 0
    nr, nc = len(tiles), max(len(r) for r in tiles)
    W = nc * s + (nc + 1) * GAP
    H = head + nr * (s + band) + (nr + 1) * GAP
    bg = tuple(int(round(c * 255)) for c in BACKGROUND)
    canvas = Image.new("RGB", (W, H), bg)
    draw = ImageDraw.Draw(canvas)
    boxes = []
    if title:
        draw.text((W / 2, GAP + head / 2), title, fill=LABEL_COLOR, font=_font(max(10, line)), anchor="mm")
    for r, row in enumerate(tiles):
        boxes.append([])
        for c, t in enumerate(row):
            x = GAP + c * (s + GAP)
            y = head + GAP + r * (s + band + GAP)
            boxes[-1].append([x, y, s, s])
            canvas.paste(Image.fromarray(np.ascontiguousarray(t[..., :3])), (x, y))
            for k, text in enumerate(labels[r][c].split("\n")):
                while draw.textlength(text, font=font) > s and len(text) > 4:
                    text = text[:-2] + "…"  # drop the last character (and the previous ellipsis)
                draw.text((x + s / 2, y + s + line * (k + 0.75)), text, fill=LABEL_COLOR if k == 0 else
                          (160, 160, 160), font=font, anchor="mm")
    return np.asarray(canvas), boxes


def _scale_note(P) -> str:
    from .display import resolve_display, resolve_scale
    mode = resolve_display(P)
    if mode in (2, 3):
        return f"\nscale 0 to {resolve_scale(P):g}{' (log)' if P['log_scale'] else ''}"
    return ""


# -- tasks (run in worker processes) ----------------------------------------------------------------
def run_render_task(renderer, task: dict) -> dict:
    """A render, sweep or grid figure: PNG and sidecar written; returns what was written."""
    from . import gl
    out = Path(task["out"]) / task["slide"]
    name = task["name"]
    png = out / f"{name}.png"
    gl_renderer = gl.describe(renderer.ctx)["GL_RENDERER"]
    size, ss = task["size"], task["supersample"]
    side = _sidecar(task, gl_renderer, [png.name, f"{name}.json"])
    if task["kind"] == "compare":
        from . import compare
        (la, A), (lb, B) = task["tiles"][0]
        cmp = compare.compare(renderer, A, B, size, log=task["options"].get("log", False))
        img, layout = compare.figure(cmp, la, lb, task["title"])
        side.update({"layout": layout, **compare.sidecar(cmp, la, lb),
                     "reproduce": shlex.join(compare_command(cmp, la, lb, task["title"], png.name))})
    elif task["kind"] == "render":
        img = render_image(renderer, task["P"], size, ss)
        side.update(_image_entry(task["P"], size, ss, png.name))
    else:
        imgs, labels, entries = [], [], []
        for r, row in enumerate(task["tiles"]):
            imgs.append([]), labels.append([])
            for c, (label, P) in enumerate(row):
                imgs[-1].append(render_image(renderer, P, size, ss))
                labels[-1].append(label + _scale_note(P))
                e = _image_entry(P, size, ss, f"{name}-r{r}c{c}.png")
                entries.append({"row": r, "col": c, "label": labels[-1][-1], **e})
        img, boxes = compose(imgs, labels, task["title"])
        for e in entries:
            e["box"] = boxes[e["row"]][e["col"]]
        side.update({"params": jsonable(task["P"]), "tile_size": size,
                     "layout": {"rows": len(imgs), "cols": max(len(x) for x in imgs),
                                "gap": GAP, "label": "under each tile"},
                     "conventions": conventions(task["P"]), "tiles": entries})
    _write(png, png_bytes(img))
    side["image_size"] = [int(img.shape[1]), int(img.shape[0])]
    _write_json(out / f"{name}.json", side)
    return {"id": f"{task['slide']}/{name}", "files": [str(png), str(out / f"{name}.json")]}


def run_plot_task(task: dict) -> dict:
    """A 2D plot (SVG, PDF, PNG through lecture.plots.figure) or, for plot=lobe, the 3D lobe
    (PNG through lecture.lobe, pyvista: call this only in a process without a GL context)."""
    out = Path(task["out"]) / task["slide"]
    name, P, kind = task["name"], task["P"], task["plot"]
    files = []
    if kind == "lobe":
        from . import lobe
        s = task["size"]
        data = lobe.render_lobe(P, size=(s, s), overlay=task["overlay"], fmt="png", **task["options"])
        _write(out / f"{name}.png", data)
        files.append(f"{name}.png")
        how = {"module": "lecture.lobe.render_lobe", "size": [s, s]}
    else:
        from . import plots
        dpi = 200
        for fmt in PLOT_FORMATS:
            data = plots.figure(kind, P, fmt, overlay=task["overlay"], dpi=dpi, **task["options"])
            _write(out / f"{name}.{fmt}", data)
            files.append(f"{name}.{fmt}")
        how = {"module": "lecture.plots.figure", "figsize_in": [6.4, 4.8], "dpi": dpi}
    side = _sidecar(task, None, files + [f"{name}.json"])
    side.update({"plot": kind, "options": task["options"], **how, "params": jsonable(P),
                 "overlay": [jsonable(Q) for Q in task["overlay"]], "conventions": conventions(P),
                 "reproduce": (f"python -c \"from lecture import plots, params; import json,sys; "
                               f"P = params.validate(json.load(open('{name}.json'))['params']); "
                               f"sys.stdout.buffer.write(plots.figure('{kind}', P, 'svg'))\"")
                 if kind != "lobe" else None})
    _write_json(out / f"{name}.json", side)
    return {"id": f"{task['slide']}/{name}", "files": [str(out / f) for f in files + [f"{name}.json"]]}


def job_export(P: dict, size: int) -> bytes:
    """The page's Export button: the supersampled figure render, as PNG bytes (in the server's
    heavy worker, lecture.jobs.init_heavy_worker)."""
    from . import jobs
    return png_bytes(render_image(jobs.renderer(), P, size))


def job_figure(task: dict) -> dict:
    """One figure (render, sweep, grid, or a 2D plot) in a render worker (lecture.jobs)."""
    from . import jobs
    if task["kind"] == "plot":
        if task["plot"] == "lobe":
            raise RuntimeError("a lobe figure must run in a lobe worker (no GL context): job_figure_lobe")
        return run_plot_task(task)
    return run_render_task(jobs.renderer(), task)


def job_figure_lobe(task: dict) -> dict:
    """A lobe figure, in a lobe worker (pyvista; this process never creates a moderngl context)."""
    return run_plot_task(task)


# -- the batch ------------------------------------------------------------------------------------
class Progress:
    """A text progress bar on stderr."""

    def __init__(self, total: int, stream=None, width: int = 30):
        import sys
        self.total, self.done, self.width = total, 0, width
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()

    def step(self, label: str):
        self.done += 1
        n = int(self.width * self.done / max(1, self.total))
        line = f"figures [{'#' * n}{'.' * (self.width - n)}] {self.done}/{self.total} {label}"
        if self.tty:
            self.stream.write("\r\033[K" + line + ("\n" if self.done == self.total else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def export(figures: list[Figure], out: Path, jobs: int | None = None, progress: Progress | None = None) -> list[dict]:
    """Render every figure in parallel: render / sweep / grid / 2D plots in spawned processes
    that each own one Renderer, lobes in a separate pool that never creates a GL context."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from . import jobs as workers  # the worker side only (lecture.jobs imports neither this module nor lecture.workers)
    out = Path(out)
    jobs = jobs or max(1, min(os.cpu_count() or 1, 4))
    order = sorted(figures, key=lambda f: -f.cost())
    lobes = [f for f in order if f.kind == "plot" and f.plot == "lobe"]
    rest = [f for f in order if f not in lobes]
    ctx = mp.get_context("spawn")
    progress = progress or Progress(len(figures))
    results, errors = [], []
    pools = []
    try:
        futs = {}
        if rest:
            rp = ProcessPoolExecutor(min(jobs, len(rest)), mp_context=ctx, initializer=workers.init_render_worker)
            pools.append(rp)
            futs.update({rp.submit(job_figure, f.task(out)): f for f in rest})
        if lobes:
            lp = ProcessPoolExecutor(1, mp_context=ctx, initializer=workers.init_lobe_worker)
            pools.append(lp)
            futs.update({lp.submit(job_figure_lobe, f.task(out)): f for f in lobes})
        for fut in as_completed(futs):
            f = futs[fut]
            try:
                results.append(fut.result())
                progress.step(f.id)
            except Exception as e:  # noqa: BLE001 - report every failure, with its figure
                errors.append(f"{f.file}: figures[{f.index}] ({f.name}): {type(e).__name__}: {e}")
                progress.step(f.id + " FAILED")
    finally:
        for p in pools:
            p.shutdown(wait=True, cancel_futures=True)
    if errors:
        raise FigureError("\n".join(errors))
    return sorted(results, key=lambda r: r["id"])
