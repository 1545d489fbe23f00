"""A BRDF of one's own in the plots and under the environment, on the real EGL context: its values
at given directions (Renderer.brdf_eval) against the numpy reference of the lecture's terms; the
polar plot, the directional albedo and the 3D lobe of lecture.lab.brdfplots, where a right D lies
on the lecture's D and a wrong one does not; its image-based lighting (shaders/scene.glsl userIBL)
in the white furnace against its directional albedo, and under the sky against the brute-force
irradiance integral."""
from __future__ import annotations

import numpy as np
import pytest

from lecture.gpu import lobe
from lecture.lab import brdfplots
from lecture.model import brdffile, environment, plotdata, scene
from lecture.model.brdffile import BRDF_DIR
from lecture.model.display import luminance
from lecture.model.params import validate

WRONG_D = BRDF_DIR.joinpath("ggx_d.brdf").read_text().replace("float alpha = r * r;", "float alpha = r;")
LAMBERT = ("analytic\n::begin parameters\ncolor tint 1 1 1\n::end parameters\n::begin shader\n"
           "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return tint / 3.14159265358979; }\n::end shader\n")
EMITTER = LAMBERT.replace("tint / 3.14159265358979", "vec3(1.0)")  # E = pi: it makes light


def state(b, **kw):
    return validate({**b.defaults(), **kw}, b.declared())


def test_the_values_at_given_directions_are_the_lectures_terms(gl):
    b = brdffile.load(BRDF_DIR / "cook_torrance.brdf")
    rng = np.random.default_rng(3)
    for kw in (dict(roughness=0.4, light_theta=40.0), dict(roughness=0.1, metalness=1.0, light_theta=75.0,
                                                            light_phi=30.0, albedo=(1.0, 0.71, 0.29))):
        P = state(b, **kw)
        v = rng.normal(size=(3000, 3))
        v[:, 2] = np.abs(v[:, 2]) + 0.05
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        got = gl.brdf_eval(P, b, plotdata.light_dir(P), v)
        ref = plotdata.evaluate(P, v, term="full")
        assert got.shape == ref.shape
        assert np.allclose(got, ref, rtol=1e-4, atol=1e-6), np.abs(got - ref).max()
    # below the horizon a BRDF is 0, whatever its formula gives there
    below = gl.brdf_eval(P, b, plotdata.light_dir(P), [[0.3, 0.0, -0.95]])
    assert np.all(below == 0.0)


def test_the_polar_plot_puts_a_right_d_on_the_lectures_and_a_wrong_one_off_it(gl):
    right = brdffile.load(BRDF_DIR / "ggx_d.brdf")
    wrong = brdffile.parse(WRONG_D, "wrong D")
    for b, same in ((right, True), (wrong, False)):
        P = state(b, roughness=0.4, light_theta=40.0, view="D")
        d = brdfplots.plot_data(gl, "polar", P, b, term="D")
        yours, ours = d["series"]
        assert yours["label"].startswith("yours") and ours["label"] == "the lecture's D"
        y, o = np.array(yours["y"]), np.array(ours["y"])
        assert o.max() > 1.0
        assert np.allclose(y, o, rtol=1e-4, atol=1e-6) == same, np.abs(y - o).max()
        assert d["scale"]["top"] >= max(y.max(), o.max())
        assert yours["dash"] != ours["dash"]  # told apart without colour


def test_the_albedo_plot_is_the_white_furnace_of_both(gl):
    b = brdffile.load(BRDF_DIR / "cook_torrance_specular.brdf")
    P = state(b, roughness=0.5, metalness=1.0, albedo=(1.0, 1.0, 1.0))
    d = brdfplots.plot_data(gl, "albedo", P, b, term="specular")
    yours, ours = (np.array(s["y"]) for s in d["series"])
    x = np.array(d["x"])
    assert np.all(np.diff(x) > 0) and 0 < x[0] and x[-1] < 1
    assert np.allclose(yours, ours, rtol=1e-5)
    # a white metal's single-scattering GGX loses energy: below 1, most at grazing and high roughness
    assert yours.max() < 1.0 and yours[0] < yours[-1] and not d["energy_made"]
    # the lecture's numpy albedo (its DFG table) agrees with the GPU's integral
    AB = plotdata.albedo_AB(P, x, "schlick_ggx", "direct")
    assert np.allclose(yours, AB.sum(-1), atol=0.02), np.abs(yours - AB.sum(-1)).max()
    # a BRDF that returns 1 /sr makes light: E = pi, and the plot says so
    e = brdffile.parse(EMITTER, "emitter")
    d = brdfplots.plot_data(gl, "albedo", state(e), e)
    assert np.allclose(d["series"][0]["y"], np.pi, rtol=1e-3) and d["energy_made"]
    assert d["scale"]["top"] >= np.pi


def test_the_lobes_values_are_the_lectures_for_its_own_d(gl):
    b = brdffile.load(BRDF_DIR / "ggx_d.brdf")
    P = state(b, roughness=0.3, light_theta=50.0, view="D")
    got = brdfplots.lobe_values(gl, P, b)
    ref = lobe.lobe_values(P, lobe.directions(P, 64)[0], term="D")
    assert np.allclose(got, ref, rtol=1e-4, atol=1e-6)
    with pytest.raises(plotdata.PlotError, match="directions"):
        lobe.render_lobe(P, values=got[:-1], size=(64, 64))


def _ball(size):
    n, coverage = scene.sphere_pixels(size)
    return n, coverage >= 1.0


def test_under_the_white_furnace_the_ball_returns_its_directional_albedo(gl):
    b = brdffile.load(BRDF_DIR / "cook_torrance.brdf")
    n, inside = _ball(96)
    nov = np.clip(n @ scene.VIEW_DIR, 0.0, 1.0)
    for rough in (0.2, 0.6):
        P = state(b, roughness=rough, metalness=1.0, albedo=(1.0, 1.0, 1.0), lighting="ibl", environment="furnace")
        raw = gl.render(P, 96, raw=True, brdf=b)
        E = gl.brdf_integrals(P, b, "albedo", 64)[:, 0]
        ref = np.interp(np.degrees(np.arccos(nov)), (np.arange(64) + 0.5) / 64 * 90.0, E)
        m = inside & (nov > 0.1)
        rel = np.abs(raw[..., 0] - ref)[m] / ref[m]
        assert rel.mean() < 0.015 and np.percentile(rel, 95) < 0.04, (rel.mean(), rel.max())


def test_under_the_sky_a_lambertian_brdf_gets_the_irradiance(gl):
    b = brdffile.parse(LAMBERT, "lambert")
    size = 64
    P = state(b, lighting="ibl", environment="sky")
    raw = gl.render(P, size, raw=True, brdf=b)[..., :3]
    n, inside = _ball(size)
    eq = environment.generated("sky", 256)
    d, omega = environment.equirect_directions(256)
    ys, xs = np.nonzero(inside)
    pick = np.linspace(0, len(ys) - 1, 40).astype(int)
    got, ref = [], []
    for i in pick:
        nn = n[ys[i], xs[i]]
        E = np.einsum("hw,hwc->c", omega * np.maximum((d * nn).sum(-1), 0.0), eq) / np.pi
        ref.append(luminance(E))
        got.append(luminance(raw[ys[i], xs[i]]))
    got, ref = np.array(got), np.array(ref)
    # filtered importance sampling (64 samples) of a sky whose sun is most of its light: a heuristic,
    # within a few percent over the ball and ~10% at a pixel
    assert abs(got.sum() / ref.sum() - 1.0) < 0.06, got.sum() / ref.sum()
    assert np.median(np.abs(got - ref) / ref) < 0.12
    # the point lights and the environment add: lighting=both is their sum
    both = gl.render(state(b, lighting="both", environment="sky"), size, raw=True, brdf=b)[..., :3]
    point = gl.render(state(b, lighting="point"), size, raw=True, brdf=b)[..., :3]
    assert np.allclose(both[inside], (point + raw)[inside], rtol=1e-4, atol=1e-5)
