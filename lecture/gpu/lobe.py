"""The 3D lobe: a surface over the hemisphere of outgoing directions v whose radius is the value
of a term for the current light, colour-mapped with a scale bar, with arrows for the normal n,
the light l and the mirror direction r; rendered headless by pyvista (VTK).

VTK's and moderngl's EGL contexts break each other inside one process, so this module never
imports moderngl, lecture.gpu.gl or lecture.gpu.render: run it in its own (plot worker) process. The
values come from lecture.model.plotdata.evaluate, the same path as the 2D plots (scene.evalLight).
pyvista is imported on first render only, so lobe_mesh is plain numpy.
"""
from __future__ import annotations

import io
import math
import os

import numpy as np
import simplejpeg
from PIL import Image

from lecture.model import brdf, plotdata
from lecture.model.display import LOG_DECADES, luminance, nice_ceiling
from lecture.model.params import validate

FORMATS = ("png", "jpeg")
ARROWS = {"n": (0.85, 0.85, 0.85), "l": (1.0, 0.78, 0.0), "r": (0.09, 0.75, 0.81)}
BACKGROUND = (0.11, 0.11, 0.12)  # the demo's background (lecture.gpu.render.BACKGROUND)
OVERLAY_RESOLUTION = 20


def directions(P, resolution):
    """Unit directions on the upper hemisphere: a pole and rings of constant theta, with extra
    rings and meridians across the mirror direction (a near-mirror lobe is a fraction of a
    degree wide). The meridians are symmetric about the plane of incidence."""
    res = max(8, int(resolution))
    alpha = float(brdf.alphaFromRoughness(P["roughness"], P["alpha_remap"]))
    w = plotdata.lobe_width(alpha)
    th_m = math.radians(P["light_theta"])
    steps = plotdata._LOBE_STEPS
    th = np.linspace(0.0, math.pi / 2, res // 2 + 1)[1:]
    dense = th_m + w * steps
    th = np.unique(np.concatenate([th, dense[(dense > 1e-4) & (dense <= math.pi / 2)]]))
    base = 2.0 * math.pi * np.arange(-(res // 2), res - res // 2) / res
    wphi = min(w / max(math.sin(th_m), 1e-3), math.pi / 4)
    dphi = wphi * steps
    ph = np.unique(np.concatenate([base, dphi[np.abs(dphi) < math.pi * (1 - 1.0 / res)]]))
    ph = ph + math.radians(P["light_phi"]) + math.pi  # centred on the mirror direction's azimuth
    st, ct = np.sin(th)[:, None], np.cos(th)[:, None]
    d = np.stack([st * np.cos(ph), st * np.sin(ph), np.broadcast_to(ct, (th.size, ph.size))], -1)
    return np.vstack([[0.0, 0.0, 1.0], d.reshape(-1, 3)]), th.size, ph.size


def _faces(nth, nph):
    j = np.arange(nph)
    jn = (j + 1) % nph
    fan = np.stack([np.zeros(nph, int), 1 + j, 1 + jn], -1)
    i = np.arange(nth - 1)[:, None]
    a, b = 1 + i * nph + j, 1 + i * nph + jn
    c, d = b + nph, a + nph
    quads = np.concatenate([np.stack([a, d, c], -1), np.stack([a, c, b], -1)], 0).reshape(-1, 3)
    return np.vstack([fan, quads])


def lobe_values(P, dirs, *, term=None, cos_weighted=False):
    """The plotted scalar for each direction: the term's luminance (its value for a grey term)."""
    return luminance(plotdata.evaluate(P, dirs, term=term, cos_weighted=cos_weighted))


def radius(values, top, log=False):
    values = np.asarray(values, float)
    if log:
        return np.clip(np.log10(np.maximum(values, 1e-300) / top) + LOG_DECADES, 0.0, LOG_DECADES) / LOG_DECADES
    return values / top


def lobe_mesh(P, *, term=None, resolution=64, cos_weighted=False, log=False, scale=None):
    """(points (N, 3), faces (M, 3) triangle indices, values (N,)) in the local frame n = +z.
    A point is its direction v times the radius value / top, top = ``scale`` or the largest
    value (so the lobe fits the unit ball; log: 3 decades below the top map to 0..1)."""
    dirs, nth, nph = directions(P, resolution)
    values = lobe_values(P, dirs, term=term, cos_weighted=cos_weighted)
    top = float(scale) if scale else float(values.max(initial=0.0))
    top = top if top > 0 else 1.0
    return dirs * radius(values, top, log)[:, None], _faces(nth, nph), values


# -- rendering ----------------------------------------------------------------------------------
_STATE: dict = {}


def _pv():
    if "pv" not in _STATE:
        if not os.environ.get("DISPLAY"):  # headless: go straight to EGL, not X first (a warning)
            os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
        import pyvista as pv  # here, not at the top: VTK stays out of every process that renders with moderngl
        pv.OFF_SCREEN = True
        _STATE["pv"] = pv
    return _STATE["pv"]


def _polydata(points, faces, values=None):
    pv = _pv()
    f = np.hstack([np.full((len(faces), 1), 3), faces]).ravel()
    mesh = pv.PolyData(np.ascontiguousarray(points), f)
    if values is not None:
        mesh.point_data["value"] = values
    return mesh


def _plotter(size):
    """One Plotter per process, reused: actors are created once and their data swapped."""
    pv = _pv()
    st = _STATE.get("plotter")
    if st is None:
        pl = pv.Plotter(off_screen=True, window_size=list(size))
        pl.set_background(BACKGROUND)
        dummy = _polydata(*lobe_mesh(plots_default(), resolution=16))
        st = {"pl": pl}
        tp = text_px(size)
        st["lobe"] = pl.add_mesh(dummy, scalars="value", cmap="viridis", smooth_shading=True,
                                 show_scalar_bar=True, scalar_bar_args=dict(
                                     title="value", vertical=False, position_x=0.2, position_y=0.02,
                                     height=0.27, width=0.6, n_labels=3, fmt="%.2g", title_font_size=tp,
                                     label_font_size=tp, color="white", unconstrained_font_size=True))
        st["bar"] = next(iter(pl.scalar_bars.values()))
        st["bar"].SetVerticalTitleSeparation(int(tp * 0.4))  # the bar's title clear of its labels
        st["disc"] = pl.add_mesh(pv.Disc(inner=0.0, outer=1.15, r_res=1, c_res=64), color=(0.5, 0.5, 0.55),
                                 opacity=0.35, show_scalar_bar=False)
        st["arrows"] = {k: pl.add_mesh(pv.Arrow(), color=c, show_scalar_bar=False) for k, c in ARROWS.items()}
        st["overlays"] = []
        st["text"] = pl.add_text("", position="upper_left", font_size=tp, color="white")
        st["tp"] = tp
        _STATE["plotter"] = st
    if tuple(st["pl"].window_size) != tuple(size):
        st["pl"].window_size = list(size)
    tp = text_px(size)
    if st.get("tp") != tp:  # the text follows the image's size
        st["tp"] = tp
        st["text"].GetTextProperty().SetFontSize(tp)
        for prop in (st["bar"].GetTitleTextProperty(), st["bar"].GetLabelTextProperty()):
            prop.SetFontSize(tp)
        st["bar"].SetVerticalTitleSeparation(int(tp * 0.4))
    return st


# The page shows a lobe image of N pixels in a box of 300 slide px, which reveal.js scales to
# about 195 screen px at 1280x720: text TEXT_FRACTION of the image's height is then >= 14 px on screen.
TEXT_FRACTION = 0.075


def text_px(size) -> int:
    """The lobe's text height (title, colour-bar title and labels) in image pixels."""
    return max(12, round(TEXT_FRACTION * int(size[1])))


def plots_default():
    return validate({})


_ARROWS: dict = {}


def _arrow(direction, start=0.0, end=1.3):
    """An arrow's mesh; the same arrow again is the same (unchanged) mesh, made once."""
    key = (tuple(float(c) for c in direction), float(start), float(end))
    if key not in _ARROWS:
        if len(_ARROWS) > 256:
            _ARROWS.clear()
        _ARROWS[key] = _make_arrow(direction, start, end)
    return _ARROWS[key]


def _make_arrow(direction, start=0.0, end=1.3):
    d = np.asarray(direction, float)
    L = end - start
    return _pv().Arrow(start=tuple(d * start), direction=tuple(d), tip_length=0.12 * 1.3 / L,
                       tip_radius=0.035 * 1.3 / L, shaft_radius=0.012 * 1.3 / L, scale=L)


def _camera(pl, P, azimuth, elevation):
    """Looking at the plane of incidence face on (azimuth 0, light on the left as in the polar
    plot), from ``elevation`` degrees above the surface."""
    ph = math.radians(P["light_phi"] + azimuth)
    el = math.radians(elevation)
    p = np.array([-math.sin(ph), math.cos(ph), 0.0])  # the plane of incidence's normal n x u
    focal = np.array([0.0, 0.0, 0.35])
    pos = focal + 4.8 * (math.cos(el) * p + math.sin(el) * np.array([0.0, 0.0, 1.0]))
    pl.camera_position = [tuple(pos), tuple(focal), (0.0, 0.0, 1.0)]
    pl.camera.view_angle = 30.0


def render_lobe(P, *, size=(512, 512), term=None, overlay=(), azimuth=0.0, elevation=20.0, fmt="png",
                cos_weighted=False, log=False, resolution=64, values=None, label=None) -> bytes:
    """The lobe of ``term`` (default P['view']; 'full' = f_r) as PNG or JPEG bytes. ``overlay``:
    further parameter sets drawn as wireframes in other colours, on the same radial scale.
    ``values``: the lobe's values at directions(P, resolution) computed elsewhere (a BRDF of one's
    own, on the GPU: lecture.lab.brdfplots.lobe_values), named ``label``; the overlays then show
    the lecture's ``term``."""
    if fmt not in FORMATS and fmt != "rgb":  # rgb: the pixels themselves (the static copy encodes them)
        raise plotdata.PlotError(f"fmt={fmt!r} is not a known format: allowed {', '.join(FORMATS)}")
    size = (int(size[0]), int(size[1]))
    name = plotdata.resolve_term(P, term)
    dirs, nth, nph = directions(P, resolution)
    own = values is not None
    if not own:
        values = lobe_values(P, dirs, term=name, cos_weighted=cos_weighted)
    else:
        values = np.asarray(values, float)
        if values.shape != (dirs.shape[0],):
            raise plotdata.PlotError(f"values of shape {values.shape}: the lobe has {dirs.shape[0]} directions")
    st = _plotter(size)
    pl = st["pl"]
    extra = []
    for Q in overlay:
        d2, t2, p2 = directions(Q, OVERLAY_RESOLUTION)
        extra.append((d2, _faces(t2, p2), lobe_values(Q, d2, term=term, cos_weighted=cos_weighted)))
    top = max([float(values.max(initial=0.0))] + [float(e[2].max(initial=0.0)) for e in extra])
    top = top if top > 0 else 1.0
    mesh = _polydata(dirs * radius(values, top, log)[:, None], _faces(nth, nph), values)
    lobe = st["lobe"]
    lobe.mapper.dataset = mesh
    lut = lobe.mapper.lookup_table
    cmax = nice_ceiling(top)
    if log:
        lut.log_scale = True
        lobe.mapper.scalar_range = (cmax * 10.0 ** -LOG_DECADES, cmax)
    else:
        lut.log_scale = False
        lobe.mapper.scalar_range = (0.0, cmax)
    sym, _, unit = plotdata.TERM_LABEL[name]
    label = (label or sym) + (" (n.l)" if cos_weighted else "") + (f" in {unit}" if unit else " (unitless)")
    st["bar"].SetTitle(label)  # quantity and unit, centred over the bar at the bottom
    # arrows: n, l and the mirror direction r = 2 (n.l) n - l
    l = plotdata.light_dir(P)
    r = np.array([-l[0], -l[1], l[2]])
    # the mirror arrow starts beyond the lobe's tip (radius <= 1) so a mirror-like needle shows
    for key, d, a, b in (("n", (0.0, 0.0, 1.0), 0.0, 1.3), ("l", l, 0.0, 1.3), ("r", r, 1.04, 1.4)):
        st["arrows"][key].mapper.dataset = _arrow(d, a, b)
        st["arrows"][key].visibility = bool(key == "n" or l[2] > 0.0)
    # overlays: wireframes, created on demand and hidden when unused
    for i, (d2, f2, v2) in enumerate(extra):
        if i >= len(st["overlays"]):
            col = plotdata.OVERLAY_COLORS[i % len(plotdata.OVERLAY_COLORS)]
            st["overlays"].append(pl.add_mesh(_polydata(d2, f2), style="wireframe", color=col, line_width=1.0,
                                              show_scalar_bar=False))
        act = st["overlays"][i]
        act.mapper.dataset = _polydata(d2 * radius(v2, top, log)[:, None], f2)
        act.visibility = True
    for act in st["overlays"][len(extra):]:
        act.visibility = False
    alpha = float(brdf.alphaFromRoughness(P["roughness"], P["alpha_remap"]))
    # short lines: at a readable size (text_px) the image holds about 20 characters a line
    st["text"].SetText(2, f"light {P['light_theta']:g} deg\nalpha {alpha:.2g}"
                        + ("\nradius: log, 3 decades" if log else "")
                        + (f"\nwire: lecture's {plotdata.TERM_LABEL[name][0]}" if own and extra else
                           f"\n+ {len(extra)} overlay(s)" if extra else ""))
    _camera(pl, P, azimuth, elevation)
    pl.render()
    img = pl.screenshot(return_img=True)
    st["pick"] = _pick_points(pl, mesh.points, dirs, values, size)
    return np.ascontiguousarray(img[..., :3]) if fmt == "rgb" else encode(img, fmt)


def last_pick() -> list:
    """For the lobe just rendered in this process: [x, y, depth, value, theta, phi] of a subset of
    its vertices in image pixels (row 0 at the top), so the page can read the value under the
    cursor (the nearest, frontmost vertex)."""
    st = _STATE.get("plotter")
    return st.get("pick", []) if st else []


def _pick_points(pl, points, dirs, values, size, most: int = 1500) -> list:
    w, h = size
    m = pl.camera.GetCompositeProjectionTransformMatrix(w / h, -1, 1)
    M = np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])
    pts_all = np.asarray(points)
    rad = np.linalg.norm(pts_all, axis=1)
    visible = np.nonzero(rad > 0.03 * max(float(rad.max(initial=0.0)), 1e-12))[0]  # not the collapsed base
    idx = visible[np.linspace(0, len(visible) - 1, min(most, len(visible))).astype(int)] if len(visible) else visible
    pts = pts_all[idx]
    clip = np.c_[pts, np.ones(len(pts))] @ M.T
    ndc = clip[:, :3] / clip[:, 3:4]
    x, y = (ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h
    d = np.asarray(dirs)[idx]
    theta = np.degrees(np.arccos(np.clip(d[:, 2], -1, 1)))
    phi = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    # the screen position to 4 decimals, the value and the direction to 6 (rounded in numpy)
    out = np.c_[np.round(np.c_[x, y, ndc[:, 2]], 4), np.round(np.c_[np.asarray(values)[idx], theta, phi], 6)]
    return out.tolist()


def encode(img, fmt="png") -> bytes:
    img = np.ascontiguousarray(img[..., :3])
    if fmt == "jpeg":
        return simplejpeg.encode_jpeg(img, quality=90, colorspace="RGB")
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def close():
    """Release this process's Plotter (a worker calls this before it exits)."""
    st = _STATE.pop("plotter", None)
    if st is not None:
        st["pl"].close()
