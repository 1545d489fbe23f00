"""The plots as figures for slides (matplotlib): the same data the page plots
(lecture.model.plotdata.plot_data), drawn as PNG, SVG or PDF with overlays dashed, labelled by
the parameters that differ. The same inputs give the same bytes (fixed metadata, stable SVG ids).
"""
from __future__ import annotations

import io
import math
import re

import numpy as np

from lecture.model.display import LOG_DECADES, luminance, nice_ceiling
from lecture.model.plotdata import FORMATS, OVERLAY_COLORS, TONE_STOPS, PlotError, plot_data

# -- figures ------------------------------------------------------------------------------------
SVG_HASHSALT = "pbr-lecture"


_META = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
         "pdf": {"CreationDate": None, "ModDate": None, "Creator": None, "Producer": None}}


_DIFF_KEYS = {  # the parameters each plot depends on: an overlay is labelled by those that differ
    "polar": ("view", "roughness", "metalness", "albedo", "f0_dielectric", "alpha_remap", "k_mode",
              "light_theta", "light_phi", "g_model", "diffuse_coupling", "energy_compensation"),
    "curve_D": ("roughness", "alpha_remap"), "curve_G": ("roughness", "alpha_remap", "k_mode", "g_model"),
    "curve_F": ("metalness", "albedo", "f0_dielectric"),
    "curve_F_edge": ("albedo", "conductor_eta", "conductor_kappa", "f82_tint"),
    "albedo": ("roughness", "alpha_remap", "k_mode", "g_model", "metalness", "albedo", "f0_dielectric"),
    "tone_curve": ("exposure", "exposure_mode", "ev100", "tonemap", "encoding"),
}


def _diff_label(kind, P, Q):
    parts = []
    for k in _DIFF_KEYS[kind]:
        if P.get(k) != Q.get(k):
            v = Q[k]
            parts.append(f"{k}={','.join(f'{c:g}' for c in v) if isinstance(v, tuple) else v}")
    return ", ".join(parts) or "same parameters"


def figure(kind: str, P: dict, fmt: str = "png", *, overlay=(), size=(6.4, 4.8), dpi=200,
           term=None, cos_weighted=False, log=False, at=None, data=None) -> bytes:
    """The plot as PNG, SVG or PDF bytes (matplotlib, Agg, no pyplot). ``overlay``: further
    parameter sets drawn in other colours, labelled by what differs. ``data``: the plot's data made
    elsewhere (a BRDF of one's own: lecture.lab.brdfplots) instead of plot_data's. Same input, same bytes."""
    if fmt not in FORMATS:
        raise PlotError(f"fmt={fmt!r} is not a known format: allowed {', '.join(FORMATS)}")

    kw = dict(term=term, cos_weighted=cos_weighted, log=log)
    main = data if data is not None else plot_data(kind, P, at=at, **kw)
    others = [(plot_data(kind, Q, **kw), _diff_label(kind, P, Q)) for Q in overlay]
    rc = {"svg.hashsalt": SVG_HASHSALT, "svg.fonttype": "path", "pdf.compression": 6,
          "font.size": 9, "axes.titlesize": 10, "path.simplify": False}
    import matplotlib  # here: importing it takes 0.7 s, and a render worker that draws no figure never needs it
    from matplotlib.figure import Figure

    with matplotlib.rc_context(rc):
        fig = Figure(figsize=size, dpi=dpi, layout="constrained")
        if kind == "polar":
            _draw_polar(fig, main, others, log)
        elif kind == "albedo":
            _draw_albedo(fig, main, others)
        else:
            _draw_curve(fig, main, others, log)
        buf = io.BytesIO()
        extra = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}  # as lecture.gpu.still.PNG_LEVEL
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=_META[fmt], facecolor="white", **extra)
    data = buf.getvalue()
    if fmt == "svg":
        data = _stable_svg_ids(data)
    return data


def _stable_svg_ids(data: bytes) -> bytes:
    """matplotlib names clip paths by hashing, among other things, Python object ids (memory
    addresses), so the same figure can get other ids in another process: renumber them in order
    of appearance, which makes the SVG byte-identical for identical input."""
    ids: dict[bytes, bytes] = {}

    def sub(m):
        return ids.setdefault(m.group(0), b"clip%d" % len(ids))
    return re.sub(rb"\bp[0-9a-f]{10}\b", sub, data)


_MPL_MARKER = {"circle": "o", "square": "s", "triangle": "^", "diamond": "D", "cross": "x"}


def _line(s, lw):
    """A series' own line style and marker (lecture.model.plotdata._styled: the curves of a plot
    are told apart without colour) in matplotlib's terms, for a line of width lw."""
    out = {}
    if s.get("dash"):
        out["dashes"] = [v / lw for v in s["dash"]]  # px -> multiples of the line width
    if s.get("marker"):
        out.update(marker=_MPL_MARKER[s["marker"]], markevery=0.08, ms=4)
    return out


def _style(s, i_overlay, color):
    if i_overlay is None:
        return dict(color=s.get("color") or color, lw=1.8, **_line(s, 1.8))
    return dict(color=OVERLAY_COLORS[i_overlay % len(OVERLAY_COLORS)], lw=1.4, ls="--")


def _draw_polar(fig, main, others, log):
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(1)  # positive angles (the light's side) to the left
    ax.set_thetamin(-90)
    ax.set_thetamax(90)
    top = nice_ceiling(max(max(max(s["y"]) for s in d["series"]) for d in [main] + [o for o, _ in others]) or 1.0)
    dec = LOG_DECADES
    rad = (lambda y: np.clip(np.log10(np.maximum(np.asarray(y), 1e-300) / top) + dec, 0.0, dec)) if log \
        else (lambda y: np.asarray(y))  # noqa: E731
    rmax = dec if log else top
    for i, (d, lab) in enumerate([(main, None)] + others):
        a = np.radians(d["x"])
        for j, s in enumerate(d["series"]):
            st = _style(s, None if lab is None else i - 1, "#1f4e9a")
            if lab is not None and s["channel"]:
                st["ls"] = ("--", "-.", ":")[j % 3]
            ch = f" ({s['channel']})" if s["channel"] else ""
            ax.plot(a, rad(s["y"]), label=s["label"] if lab is None else lab + ch, **st)
    m = main["marks"]
    for ang, name, st in ((m["normal"], "n", dict(color="0.3", ls="-", lw=1.0)),
                          (m["light"], "l", dict(color="#e6a700", lw=2.2)),
                          (m["mirror"], "r", dict(color="#17becf", ls=":", lw=1.8))):
        if -90 <= ang <= 90:
            long = {"n": "normal n", "l": "light l", "r": "mirror direction r"}[name]
            ax.plot([math.radians(ang)] * 2, [0, rmax], label=f"{long} ({ang:g} deg)", **st)
            # the letter just outside the rim (never over a curve), clear of the 30-degree tick labels
            off = (ang + 15) % 30 - 15
            at = ang if abs(off) >= 7 else ang + (7 - abs(off)) * (1 if off >= 0 else -1)
            ax.text(math.radians(at), rmax * 1.07, name, color=st["color"], ha="center", va="center",
                    fontsize=11, fontweight="bold", clip_on=False)
    if m["light_below_horizon"]:
        ax.text(0.5, 0.08, "light below the horizon: nothing is reflected", transform=ax.transAxes,
                ha="center", fontsize=8)
    ax.set_rlim(0, rmax)
    if log:
        ticks = np.arange(0, dec + 1)
        ax.set_rticks(ticks)
        ax.set_yticklabels([f"{top * 10.0 ** (t - dec):.3g}" for t in ticks])
    else:  # a few radius ticks: their labels lie along the horizon and must not run into each other
        from matplotlib.ticker import MaxNLocator

        ax.yaxis.set_major_locator(MaxNLocator(4))
    ax.set_thetagrids(np.arange(-90, 91, 30))
    ax.set_title(main["title"] + (" (log radius)" if log else "") + "\nradius: " + main["y_label"])
    labels = ax.get_legend_handles_labels()[1]
    ncol = 1 if max(map(len, labels)) > 34 else 2 if max(map(len, labels)) > 20 else 3  # never wider than the figure
    fig.legend(loc="outside lower center", ncol=ncol, fontsize=7, framealpha=0.8)


def _casing(color, background="#ffffff"):
    """A thin outline in the background's opposite tone under a line whose colour is too near
    the background to be seen (e.g. silver on white): the material keeps its own colour."""
    lum = lambda h: float(luminance(np.array([int(h[i:i + 2], 16) / 255 for i in (1, 3, 5)])))  # noqa: E731
    if abs(lum(color) - lum(background)) > 0.35:
        return None
    import matplotlib.patheffects as pe

    return [pe.Stroke(linewidth=2.6, foreground="0.35"), pe.Normal()]


def _y_marks(ax, main, x_right=None):
    """y-valued marks (e.g. 1/pi on curve_D): horizontal lines, labelled in the legend (a label
    beside the line could lie over a curve)."""
    for name, m in main["marks"].items():
        if isinstance(m, dict) and isinstance(m.get("y"), (int, float)):
            ax.axhline(m["y"], color="0.45", lw=0.9, ls="--", zorder=1, label=m.get("label", name))


def _draw_curve(fig, main, others, log):
    ax = fig.add_subplot()
    kind = main["kind"]
    for i, (d, lab) in enumerate([(main, None)] + others):
        for s in d["series"]:
            if lab is not None and s.get("current") is False:
                continue  # reference curves (the materials, no tone map) are the same for every parameter set
            st = _style(s, None if lab is None else i - 1, "#1f4e9a")
            if lab is None and kind == "curve_F" and not s.get("current"):
                st = dict(color=s["color"], lw=1.3, path_effects=_casing(s["color"]), **_line(s, 1.3))
                if s.get("y_lo"):
                    ax.fill_between(d["x"], s["y_lo"], s["y_hi"], color="0.55", alpha=0.25, lw=0)
            elif lab is None and kind == "curve_F":
                st = dict(color=s["color"] or "k", lw=2.2, **_line(s, 2.2))
            ax.plot(d["x"], s["y"], label=s["label"] if lab is None else f"{lab}: {s['label']}", **st)
    cur = main["current"]
    pts = cur.get("points") or [{"label": "current" + (" (luminance)" if isinstance(cur["y"], list) else ""),
                                 "x": cur["x"],
                                 "y": cur["y"] if not isinstance(cur["y"], list) else float(luminance(cur["y"]))}]
    unit = " stops" if kind == "tone_curve" else " deg"
    for p, marker in zip(pts, "osD^v"):  # labelled in the legend, never over a curve
        ax.plot([p["x"]], [p["y"]], marker, color="k", ms=5, zorder=5, ls="none", clip_on=False,
                label=f"{p['label']}: {p['x']:.1f}{unit}, {p['y']:.4g}")
    ax.axvline(cur["x"], color="0.5", lw=0.8, ls=":")
    _y_marks(ax, main, TONE_STOPS if kind == "tone_curve" else 90)
    if log:
        ax.set_yscale("log")
    elif kind in ("curve_G", "curve_F", "curve_F_edge", "tone_curve"):
        ax.set_ylim(0, 1.05)
    else:  # room above the highest curve or mark for the mark's label
        ys = [max(s["y"]) for d in [main] + [o for o, _ in others] for s in d["series"]]
        ys += [m["y"] for m in main["marks"].values() if isinstance(m, dict) and "y" in m]
        ax.set_ylim(0, 1.15 * max(ys + [1e-12]))
    ax.set_xlim(*((-TONE_STOPS, TONE_STOPS) if kind == "tone_curve" else (0, 90)))
    ax.set_xticks(np.arange(-TONE_STOPS, TONE_STOPS + 1, 2) if kind == "tone_curve" else np.arange(0, 91, 15))
    ax.set_xlabel(main["x_label"])
    ax.set_ylabel(main["y_label"])
    ax.set_title(main["title"])
    ax.grid(True, lw=0.4, alpha=0.5)
    if kind == "curve_F":
        fig.legend(loc="outside right upper", ncol=1, fontsize=6.5, framealpha=0.8,
                   title="F0: current, deck's materials", title_fontsize=6.5)
    else:
        fig.legend(fontsize=7, framealpha=0.8, loc="outside lower center", ncol=2)  # never over a curve


def _draw_albedo(fig, main, others):
    ax = fig.add_subplot()
    x = np.asarray(main["x"])
    for s in main["series"]:
        lw = 1.3 if s.get("dash") else 1.8
        st = dict(color=s["color"], lw=lw, **_line(s, lw))
        ax.plot(x, s["y"], label=s["label"], **st)
    first = np.asarray(main["series"][0]["y"])
    ax.fill_between(x, first, 1.0, color="#fdae6b", alpha=0.35, lw=0,
                    label=f"lost by single scattering ({main['series'][0]['label']})")
    for i, (d, lab) in enumerate(others):
        for j, s in enumerate(d["series"]):
            if s.get("dash"):
                continue
            ax.plot(x, s["y"], color=OVERLAY_COLORS[i % len(OVERLAY_COLORS)], lw=1.2, ls=("-.", ":")[j % 2],
                    label=f"{lab}, {s['label']}")
    _y_marks(ax, main, 1.0)  # E = 1, the furnace line: horizontal
    ax.axvline(main["current"]["x"], color="0.5", lw=0.8, ls=":")
    for p in main["current"]["points"]:
        ax.plot([p["x"]], [p["y"]], "o", color="k", ms=4, zorder=5)
        ax.annotate(f"{p['y']:.3f}", (p["x"], p["y"]), textcoords="offset points", xytext=(-28, -10), fontsize=7)
    pr = main["params"]
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.08)
    ax.set_xlabel(main["x_label"])
    ax.set_ylabel(main["y_label"])
    remap = "alpha = roughness^2" if pr["alpha_remap"] else "alpha = roughness"
    ax.set_title(main["title"] + f"\n{remap}, alpha = {pr['alpha']:.3g}", fontsize=8)
    ax.grid(True, lw=0.4, alpha=0.5)
    fig.legend(fontsize=6, loc="outside lower center", ncol=2, framealpha=0.8)  # never over a curve
