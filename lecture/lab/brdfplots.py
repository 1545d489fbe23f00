"""The plots of a BRDF of one's own, beside the lecture's term: the polar plot, the directional
albedo with its white furnace and the values of the 3D lobe, its values from the GPU (the BRDF is
GLSL: lecture.gpu.render.Renderer.brdf_eval and brdf_integrals evaluate it where the lecture's
terms are evaluated by numpy), in the same data as lecture.model.plotdata makes for the lecture's
terms, so the page draws them alike.

- polar: f(l, v) of yours for v across the plane of incidence, the lecture's ``term`` at the same
  state beside it (dashed); the same grid as the lecture's polar plot (plotdata.polar_angles).
- albedo: E(n.v) = int f (n.l) dl of yours and of the lecture's ``term`` taken as a BRDF (its own
  .brdf file, LECTURE_FILES, integrated alike), with the white furnace's E = 1: what the BRDF
  returns of uniform light; above 1 it makes energy.
- lobe: f of yours at the 3D lobe's directions (lecture.gpu.lobe.directions), which the lobe worker
  draws, the lecture's term as a wireframe over it.
"""
from __future__ import annotations

import numpy as np

from lecture.gpu import lobe
from lecture.model import plotdata
from lecture.model.brdffile import BRDF_DIR, BrdfFile, load
from lecture.model.display import luminance
from lecture.model.params import validate

PLOTS = ("polar", "albedo")
ALBEDO_ANGLES = 16          # view angles of E(v): theta_v = (i + 1/2) / 16 * 90 degrees
YOURS = None                # your curve: the foreground's colour (the page's, a figure's), solid
LECTURE = plotdata.OVERLAY_COLORS[3]  # the lecture's, dashed: a pink, apart in hue from the foreground and the marks
# the lecture's terms as .brdf files (shaders/brdfs; tested equal to the built-in views): what the
# albedo plot integrates beside yours; any other term: cook_torrance.brdf, the full f_r
LECTURE_FILES = {"D": "ggx_d.brdf", "G": "schlick_ggx_g.brdf", "F": "fresnel_schlick.brdf",
                 "specular": "cook_torrance_specular.brdf"}
TERM_NAMES = {"D": "D", "G": "G", "F": "F", "specular": "f_spec"}


def _mine(brdf: BrdfFile) -> str:
    return "yours" if brdf.name in ("your BRDF", "") else f"yours ({brdf.name})"


def plot_data(renderer, kind: str, P: dict, brdf: BrdfFile, *, term: str | None = None, cos_weighted=False,
              log=False, at: dict | None = None) -> dict:
    """The data of plot ``kind`` (PLOTS) for the user's BRDF at P, the lecture's ``term`` beside it."""
    if kind not in PLOTS:
        raise plotdata.PlotError(f"kind={kind!r} is not available for a BRDF of your own: allowed {', '.join(PLOTS)}")
    if kind == "polar":
        return _polar(renderer, P, brdf, term, bool(cos_weighted), bool(log), at)
    return _albedo(renderer, P, brdf, term)


def _polar(renderer, P, brdf, term, cos_weighted, log, at) -> dict:
    data = plotdata.plot_data("polar", P, term=term, cos_weighted=cos_weighted, log=log, at=at)
    x = np.asarray(data["x"], float)
    v = plotdata.polar_directions(P, x)
    l = plotdata.light_dir(P)
    mine = renderer.brdf_eval(P, brdf, l, v)
    if cos_weighted:
        mine = mine * max(float(l[2]), 0.0)
    name = _mine(brdf) + (" (n.l)" if cos_weighted else "")
    ours = data["series"]
    for s in ours:
        s["label"] = f"the lecture's {s['label']}"
        s["dash"] = list(plotdata.DASHES[1])
        if s.get("channel") is None:
            s["color"] = LECTURE
    yours = plotdata._series(name, mine, YOURS)
    for s in yours:
        s["dash"] = []
    top = max(float(np.max(mine, initial=0.0)), data["scale"]["top"] if data["series"] else 0.0)
    data.update(series=yours + ours, scale=plotdata._scale(np.array([top]), log), brdf=brdf.digest,
                title=f"{name} against the lecture's {data['y_label'].split(' (')[0]}, plane of incidence, "
                      f"light at {float(P['light_theta']):g} deg")
    return plotdata._styled(data)


def lecture_file(term: str | None) -> BrdfFile:
    return load(BRDF_DIR / LECTURE_FILES.get(term or "", "cook_torrance.brdf"))


def _albedo(renderer, P, brdf, term) -> dict:
    theta = (np.arange(ALBEDO_ANGLES) + 0.5) / ALBEDO_ANGLES * (np.pi / 2)
    nov = np.cos(theta)[::-1]  # ascending n.v
    mine = renderer.brdf_integrals(P, brdf, "albedo", ALBEDO_ANGLES)[::-1]
    ref = lecture_file(term)
    L = validate({**ref.defaults(), **{k: P[k] for k, _ in ref.bound}}, ref.declared())
    ours = renderer.brdf_integrals(L, ref, "albedo", ALBEDO_ANGLES)[::-1]
    grey = lambda e: e[:, 0] if float(np.ptp(e)) <= 1e-9 * max(1.0, float(np.abs(e).max())) else luminance(e)  # noqa: E731
    e_mine, e_ours = grey(mine), grey(ours)
    what = TERM_NAMES.get(term or "", "f_r")
    series = [dict(label=f"{_mine(brdf)}: E(n.v)", y=plotdata._lists(e_mine), channel=None, color=YOURS, dash=[]),
              dict(label=f"the lecture's {what}: E(n.v)", y=plotdata._lists(e_ours), channel=None,
                   color=LECTURE, dash=list(plotdata.DASHES[1]))]
    worst = int(np.argmax(e_mine))
    top = max(1.0, float(np.max(e_mine)), float(np.max(e_ours)))
    return plotdata._styled({
        "kind": "albedo", "term": "full", "x": plotdata._lists(nov), "brdf": brdf.digest,
        "x_label": "n.v (cosine of the view angle)",
        "y_label": "E(n.v) (unitless)",
        "title": f"White furnace: {_mine(brdf)} returns at most {float(e_mine[worst]):.3g} of uniform light "
                 f"(at n.v = {float(nov[worst]):.2g}); the lecture's {what} dashed",
        "series": series, "marks": {"furnace": {"y": 1.0, "label": "E = 1: nothing lost, nothing made"}},
        "current": {"x": float(nov[worst]), "y": float(e_mine[worst]), "NoV": float(nov[worst]),
                    "value": float(e_mine[worst]), "points": []},
        "scale": {"log": False, "top": plotdata.nice_ceiling(top), "bottom": 0.0, "decades": plotdata.LOG_DECADES},
        "params": plotdata._params_summary(P), "energy_made": bool(np.max(e_mine) > 1.0 + 1e-3)})


def lobe_values(renderer, P: dict, brdf: BrdfFile, *, resolution: int = 64, cos_weighted=False) -> np.ndarray:
    """f of the user's BRDF (its luminance) at the 3D lobe's directions for P (lecture.gpu.lobe)."""
    dirs, _, _ = lobe.directions(P, resolution)
    l = plotdata.light_dir(P)
    f = renderer.brdf_eval(P, brdf, l, dirs)
    if cos_weighted:
        f = f * max(float(l[2]), 0.0)
    return luminance(f)
