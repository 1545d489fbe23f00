"""The plots beside each demo (lecture/plotdata.py, 2D; lecture/gpu/lobe.py, the 3D lobe): physics they
must show, agreement with the GPU through the renderer's probe, headless rendering that is not
blank, and byte-identical vector export.

pyvista (VTK) and moderngl EGL contexts break each other in one process: every test that renders
a lobe runs it in a fresh interpreter (subprocess); in this process lecture.gpu.lobe is used only for
its numpy mesh, and a test checks that pyvista was never imported here."""
from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from lecture.gpu import lobe, plotfig
from lecture.model import brdf, plotdata
from lecture.model.display import luminance
from lecture.model.params import validate

ROOT = Path(__file__).resolve().parents[1]


def _run_py(code: str, timeout=120) -> str:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT, capture_output=True,
                         text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def _png(data: bytes) -> np.ndarray:
    from PIL import Image
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(float)


def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


# -- physics ------------------------------------------------------------------------------------
@pytest.mark.parametrize("theta", [10.0, 35.0, 60.0, 80.0])
@pytest.mark.parametrize("term", ["full", "specular", "D"])
def test_polar_peak_is_the_mirror_direction_at_low_roughness(theta, term):
    P = validate({"roughness": 0.05, "light_theta": theta, "light_phi": 30.0, "metalness": 1.0})
    d = plotdata.plot_data("polar", P, term=term)
    x = np.array(d["x"])
    y = np.array(d["series"][0]["y"])
    assert d["marks"]["mirror"] == -theta and d["marks"]["light"] == theta and d["marks"]["normal"] == 0
    assert abs(x[np.argmax(y)] - d["marks"]["mirror"]) < 0.05
    # a narrow peak: a few degrees away the lobe has fallen by orders of magnitude (D is a spike)
    far = np.abs(x - d["marks"]["mirror"]) > 5
    assert y[far].max() < 1e-2 * y.max()


def test_polar_lobe_widens_with_roughness():
    widths = []
    for r in (0.2, 0.4, 0.7):
        d = plotdata.plot_data("polar", validate({"roughness": r, "light_theta": 30.0}), term="D")
        x, y = np.array(d["x"]), np.array(d["series"][0]["y"])
        widths.append(np.ptp(x[y >= 0.5 * y.max()]))
    assert widths[0] < widths[1] < widths[2]


@pytest.mark.parametrize("theta,phi", [(20.0, 0.0), (45.0, 70.0), (70.0, -120.0)])
def test_lobe_peak_is_the_mirror_direction(theta, phi):
    P = validate({"roughness": 0.05, "light_theta": theta, "light_phi": phi, "metalness": 1.0})
    pts, faces, vals = lobe.lobe_mesh(P, term="specular")
    l = plotdata.light_dir(P)
    mirror = np.array([-l[0], -l[1], l[2]])
    assert _angle(pts[np.argmax(vals)], mirror) < 0.05
    assert np.linalg.norm(pts, axis=1).max() == pytest.approx(1.0)  # normalised: the lobe fits
    assert faces.min() == 0 and faces.max() == len(pts) - 1


@pytest.mark.parametrize("term", ["full", "specular", "D", "G", "F"])
def test_isotropic_lobe_is_symmetric_about_the_plane_of_incidence(term):
    P = validate({"roughness": 0.4, "light_theta": 40.0, "light_phi": 25.0, "metalness": 0.5})
    dirs, _, _ = lobe.directions(P, 64)
    vals = lobe.lobe_values(P, dirs, term=term)
    u, n = plotdata.plane_basis(P)
    p = np.cross(n, u)  # normal of the plane of incidence
    refl = dirs - 2 * (dirs @ p)[:, None] * p
    from scipy.spatial import cKDTree
    dist, idx = cKDTree(dirs).query(refl)
    assert dist.max() < 1e-9  # the mesh's meridians are symmetric
    assert np.allclose(vals[idx], vals, rtol=1e-9, atol=1e-12 * vals.max())
    assert np.ptp(vals) > 1e-3 * vals.max() or term == "G"  # a non-trivial lobe


def test_symmetry_test_can_fail():
    """The symmetry check above detects an asymmetric function on the same mesh."""
    P = validate({"light_theta": 40.0, "light_phi": 25.0})
    dirs, _, _ = lobe.directions(P, 64)
    u, n = plotdata.plane_basis(P)
    p = np.cross(n, u)
    vals = 1.0 + dirs @ p
    from scipy.spatial import cKDTree
    _, idx = cKDTree(dirs).query(dirs - 2 * (dirs @ p)[:, None] * p)
    assert not np.allclose(vals[idx], vals, rtol=1e-9)


@pytest.mark.parametrize("remap", [True, False])
def test_D_is_flat_at_alpha_one(remap):
    P = validate({"roughness": 1.0, "alpha_remap": remap, "light_theta": 50.0})
    d = plotdata.plot_data("curve_D", P)
    assert np.allclose(d["series"][0]["y"], 1 / np.pi, rtol=1e-12)
    _, _, vals = lobe.lobe_mesh(P, term="D")
    assert np.allclose(vals, 1 / np.pi, rtol=1e-12)
    polar = plotdata.plot_data("polar", P, term="D")
    assert np.allclose(polar["series"][0]["y"], 1 / np.pi, rtol=1e-12)
    # and not flat below alpha = 1
    d = plotdata.plot_data("curve_D", validate({"roughness": 0.9, "alpha_remap": remap}))
    assert np.ptp(d["series"][0]["y"]) > 1e-2


def test_curve_D_resolves_the_mirror_peak_and_marks_the_current_half_angle():
    P = validate({"roughness": 0.0, "light_theta": 50.0})
    d = plotdata.plot_data("curve_D", P)
    alpha = brdf.alphaFromRoughness(0.0)
    assert d["series"][0]["y"][0] == pytest.approx(1 / (np.pi * alpha ** 2))
    y = np.array(d["series"][0]["y"])
    assert d["x"][0] == 0.0 and (y >= 0.5 * y[0]).sum() >= 5  # sampled inside the 0.07 degree spike
    assert d["current"]["x"] == pytest.approx(25.0)  # v = n at the ball's centre: theta_h = theta_l / 2


def test_curve_G_and_F():
    P = validate({"roughness": 0.5, "light_theta": 60.0, "metalness": 1.0, "albedo": (1.0, 0.71, 0.29)})
    g = plotdata.plot_data("curve_G", P)
    y = np.array(g["series"][0]["y"])
    assert y[0] == pytest.approx(1.0) and y[-1] == pytest.approx(0.0, abs=1e-12) and (np.diff(y) <= 1e-15).all()
    pts = {p["label"]: p for p in g["current"]["points"]}
    assert pts["G1(n.l)"]["x"] == pytest.approx(60.0)
    k = brdf.k_Direct(0.5)
    assert pts["G1(n.l)"]["y"] == pytest.approx(0.5 / (0.5 * (1 - k) + k))
    f = plotdata.plot_data("curve_F", P)
    cur = [s for s in f["series"] if s["current"] and s.get("role") != "kd"]
    assert [s["channel"] for s in cur] == ["R", "G", "B"]
    assert [s["y"][0] for s in cur] == pytest.approx([1.0, 0.71, 0.29])
    assert all(s["y"][-1] == pytest.approx(1.0) for s in f["series"] if s.get("role") != "kd")  # F -> 1 at grazing
    mats = {s["material"]: s for s in f["series"] if not s["current"]}
    assert set(mats) == {m for m, _ in plotdata.MATERIALS}
    assert mats["water"]["y"][0] == pytest.approx(0.02)
    assert mats["plastic"]["y_lo"][0] == pytest.approx(0.03) and mats["plastic"]["y_hi"][0] == pytest.approx(0.05)
    assert mats["gold"]["rgb"][0] == pytest.approx([1.0, 0.71, 0.29])
    assert mats["diamond"]["y"][0] == pytest.approx(0.17)


def _mc_albedo(roughness, NoV, k_mode, remap, n=400_000, seed=7, sampling="ggx"):
    """Independent Monte Carlo (pseudo-random, not the plot's stratified grid) from brdf.py."""
    rng = np.random.default_rng(seed)
    alpha = brdf.alphaFromRoughness(roughness, remap)
    k = brdf.k_Direct(roughness) if k_mode == "direct" else brdf.k_IBL(alpha)
    v = np.array([math.sqrt(1 - NoV ** 2), 0.0, NoV])
    u1, u2 = rng.random(n), rng.random(n)
    if sampling == "ggx":
        cos_h = np.sqrt((1 - u1) / (1 + (alpha ** 2 - 1) * u1))
        sin_h = np.sqrt(1 - cos_h ** 2)
        h = np.stack([sin_h * np.cos(2 * np.pi * u2), sin_h * np.sin(2 * np.pi * u2), cos_h], -1)
        HoV = h @ v
        l = 2 * HoV[:, None] * h - v
    else:  # uniform over the hemisphere: pdf 1 / (2 pi)
        z = u1
        s = np.sqrt(1 - z * z)
        l = np.stack([s * np.cos(2 * np.pi * u2), s * np.sin(2 * np.pi * u2), z], -1)
        h = l + v
        h /= np.linalg.norm(h, axis=1, keepdims=True)
        HoV = h @ v
    NoL, NoH = l[:, 2], h[:, 2]
    D = brdf.D_GGX(NoH, 1 - NoH ** 2, alpha)
    f = brdf.Specular_CookTorrance(D, np.ones(3), brdf.G_Smith(NoV, NoL, k), NoV, NoL)[:, 0]
    pdf = D * NoH / (4 * np.abs(HoV)) if sampling == "ggx" else np.full(n, 1 / (2 * np.pi))
    return float(np.mean(np.where(NoL > 0, f * np.maximum(NoL, 0) / pdf, 0.0)))


@pytest.mark.parametrize("k_mode,remap", [("direct", True), ("ibl", True), ("direct", False)])
def test_albedo_curve_matches_monte_carlo(k_mode, remap):
    """The albedo plot's Schlick-GGX curves (from the DFG tables the shader reads) against an
    independent pseudo-random Monte Carlo of lecture.model.brdf's terms, at several roughnesses."""
    label = "(r + 1)^2 / 8" if k_mode == "direct" else "alpha / 2"
    for r in (0.0, 0.5, 1.0):
        d = plotdata.plot_data("albedo", validate({"k_mode": k_mode, "alpha_remap": remap, "roughness": r}))
        x = np.array(d["x"])
        s = next(s for s in d["series"] if label in s["label"] and s["fresnel"] == "1" and not s["compensated"])
        for nv in (0.2, 0.5, 1.0):
            y = s["y"][int(np.argmin(np.abs(x - nv)))]
            assert y == pytest.approx(_mc_albedo(r, nv, k_mode, remap), abs=1e-2), (s["label"], r, nv)
        if r >= 0.5:  # a second, differently sampled estimator where uniform sampling converges
            y = s["y"][int(np.argmin(np.abs(x - 0.5)))]
            assert y == pytest.approx(_mc_albedo(r, 0.5, k_mode, remap, sampling="uniform"), abs=1e-2)


def test_albedo_shows_where_the_energy_goes():
    """The issue's numbers: with k = (r + 1)^2 / 8 a mirror returns 0.77 at n.v = 0.5 and 0.42 at
    0.2 (the remap's loss: exact Smith returns 1); at roughness 1, E(1) = 1 - ln 2 = 0.31 for
    every model (single scattering's loss); compensated with F = 1 it is 1."""
    def curves(**kw):
        d = plotdata.plot_data("albedo", validate(kw))
        x = np.array(d["x"])
        at = lambda s, nv: s["y"][int(np.argmin(np.abs(x - nv)))]  # noqa: E731
        return d, at, {(s["g_model"], s["k_mode"], s["compensated"], s["fresnel"]): s for s in d["series"]}
    d, at, c = curves(roughness=0.0)
    direct = c["schlick_ggx", "direct", False, "1"]
    assert round(at(direct, 0.5), 2) == 0.77 and round(at(direct, 0.2), 2) == 0.42
    assert min(c["smith_correlated", None, False, "1"]["y"][5:]) > 0.995
    assert all(y == pytest.approx(1.0, abs=1e-6) for y in c["schlick_ggx", "direct", True, "1"]["y"])
    assert at(c["smith_correlated", None, False, "F0"], 1.0) == pytest.approx(0.04, abs=1e-3)  # the slide's F0
    assert len(d["series"]) == 8 and all(len(s["y"]) == len(d["x"]) for s in d["series"])
    d, at, c = curves(roughness=1.0)
    for key in (("smith_correlated", None), ("schlick_ggx", "direct"), ("schlick_ggx", "ibl")):
        assert at(c[key + (False, "1")], 1.0) == pytest.approx(1 - np.log(2), abs=3e-3), key
        assert all(y <= 1.0 + 1e-3 for y in c[key + (False, "1")]["y"])  # never creates energy
    cur = d["current"]
    assert cur["x"] == 1.0 and cur["points"][0]["y"] == pytest.approx(at(c["smith_correlated", None, False, "1"], 1.0))
    # the roughness sweep: the loss grows with roughness, at every n.v
    e = [plotdata.directional_albedo(validate({"roughness": r}), np.array([0.3, 1.0]), "smith_correlated", "ibl")
         for r in np.linspace(0.3, 1.0, 8)]
    assert (np.diff(np.array(e), axis=0) < 0).all()


def test_the_albedo_plot_follows_the_compensation_model():
    """Both compensations return all the light with F = 1; for gold (F0 luminance, dashed) Kulla
    and Conty's lobe, filtered by F_ms at every further bounce, returns less than Filament's scale,
    which gives the missing energy F0's colour once; both more than single scattering."""
    gold = dict(roughness=1.0, metalness=1.0, albedo=(1.0, 0.71, 0.32), energy_compensation=True)
    got = {}
    for model in ("filament", "kulla_conty"):
        d = plotdata.plot_data("albedo", validate(dict(gold, compensation_model=model)))
        comp = {s["fresnel"]: s for s in d["series"] if s["compensated"]}
        assert all(y == pytest.approx(1.0, abs=2e-3) for y in comp["1"]["y"]), model
        assert ("Kulla-Conty" in comp["1"]["label"]) == (model == "kulla_conty")
        got[model] = np.array(comp["F0"]["y"])
        single = np.array(next(s for s in d["series"] if not s["compensated"] and s["fresnel"] == "F0"
                               and s["g_model"] == "schlick_ggx" and s["k_mode"] == "direct")["y"])
        assert (got[model][5:] > single[5:]).all(), model
    assert (got["kulla_conty"][5:] < got["filament"][5:]).all()


# -- one source of numbers: the GPU's values, through the renderer's probe ----------------------
SIZE = 129  # odd: the middle row's normals lie exactly in the plane y = 0


@pytest.mark.parametrize("params", [
    dict(roughness=0.35, metalness=0.3, light_theta=60.0, light_phi=0.0),
    dict(roughness=0.15, metalness=1.0, albedo=(0.95, 0.64, 0.54), light_theta=35.0, light_phi=0.0),
    dict(roughness=0.8, light_theta=100.0, light_phi=0.0, k_mode="ibl", alpha_remap=False),
])
def test_plot_values_equal_the_gpu_probe(gl, params):
    P = validate(params)
    row = SIZE // 2
    checked = 0
    for x in (20, 40, 64, 80, 100, 110, 116, 120):
        pr = gl.probe(P, SIZE, x, row)
        assert pr["on_surface"]
        if pr["NoL"] <= 0.02:
            continue  # unlit (the third case lights only part of the ball)
        # the plot's current value for the probed configuration, term by term
        for term in ("full", "D", "G", "G1_l", "G1_v", "F"):
            d = plotdata.plot_data("polar", P, term=term, at=pr)
            ref = pr["f_r"] if term == "full" else pr[term]
            assert d["current"]["value"] == pytest.approx(np.broadcast_to(ref, 3).tolist(), rel=1e-3, abs=1e-5), term
        cur = plotdata.plot_data("curve_D", P, at=pr)["current"]
        assert cur["y"] == pytest.approx(pr["D"],
                                         rel=1e-3) and math.cos(math.radians(cur["x"])) == pytest.approx(pr["NoH"],
                                                                                                         abs=1e-4)
        pts = {p["label"]: p["y"] for p in plotdata.plot_data("curve_G", P, at=pr)["current"]["points"]}
        assert pts["G1(n.l)"] == pytest.approx(pr["G1_l"], rel=1e-3) and pts["G1(n.v)"] == pytest.approx(pr["G1_v"],
                                                                                                         rel=1e-3)
        assert plotdata.plot_data("curve_F", P, at=pr)["current"]["y"] == pytest.approx(pr["F"], rel=1e-3)
        # the polar curve and the lobe at that configuration: v and l in the frame of n, the
        # plot's light set to l's angle, the value read at v's angle in the plane of incidence
        v_loc, l_loc = plotdata.to_local(pr["n"], pr["v"], pr["l"])
        assert abs(v_loc[1]) < 1e-4  # in the plane of incidence (middle row, light at phi = 0)
        Q = validate({**params, "light_theta": math.degrees(math.acos(l_loc[2])), "light_phi": 0.0})
        a = math.degrees(math.atan2(v_loc[0], v_loc[2]))
        polar_val = plotdata.evaluate(Q, plotdata.polar_directions(Q, [a]))[0]
        assert polar_val == pytest.approx(pr["f_r"], rel=1e-3, abs=1e-5)
        lobe_val = lobe.lobe_values(Q, v_loc[None], term="full")[0]
        assert lobe_val == pytest.approx(float(luminance(np.array(pr["f_r"]))), rel=1e-3, abs=1e-5)
        checked += 1
    assert checked >= 3
    assert "pyvista" not in sys.modules and "vtk" not in sys.modules


# -- data for the page --------------------------------------------------------------------------
@pytest.mark.parametrize("kind", plotdata.PLOTS)
def test_plot_data_is_json_for_the_page(kind):
    """Strict JSON (no NaN) with what the page draws; its speed is measured in `make bench`
    (plot_data_ms_p50/_p95), not here."""
    P = validate({"roughness": 0.3, "metalness": 1.0, "albedo": (1.0, 0.71, 0.29), "view": "specular"})
    d = plotdata.plot_data(kind, P, log=True)
    s = json.dumps(d, allow_nan=False)
    assert json.loads(s)["kind"] == kind
    assert all(len(ser["y"]) == len(d["x"]) for ser in d["series"])
    assert {"x_label", "y_label", "title", "marks", "current"} <= set(d)


def test_unknown_kind_and_term_are_errors():
    with pytest.raises(plotdata.PlotError, match="allowed polar"):
        plotdata.plot_data("nope", validate({}))
    with pytest.raises(plotdata.PlotError, match="allowed full"):
        plotdata.plot_data("polar", validate({}), term="nope")
    with pytest.raises(plotdata.PlotError, match="allowed png"):
        plotfig.figure("polar", validate({}), "gif")


# -- figures: headless, not blank, deterministic --------------------------------------------------
@pytest.mark.parametrize("kind", plotdata.PLOTS)
def test_figures_render_and_are_not_blank(kind, tmp_path):
    P = validate({"roughness": 0.3})
    png = plotfig.figure(kind, P, "png", overlay=[validate({"roughness": 0.6, "k_mode": "ibl"})], dpi=80)
    img = _png(png)
    assert img.shape == (round(4.8 * 80), round(6.4 * 80), 3)
    ink = (np.abs(img - 255).max(-1) > 40).mean()
    assert 0.02 < ink < 0.6, ink  # lines and text, on a white background
    coloured = (np.ptp(img, axis=-1) > 60).mean()
    assert coloured > 0.002  # the curves are coloured, not only black axes
    (tmp_path / f"{kind}.png").write_bytes(png)


@pytest.mark.parametrize("kind", plotdata.PLOTS)
@pytest.mark.parametrize("fmt", ["svg", "pdf", "png"])
def test_figures_are_byte_identical(kind, fmt):
    P = validate({"roughness": 0.4, "light_theta": 50})
    kw = dict(overlay=[validate({"roughness": 0.2})], dpi=60, log=kind == "polar")
    a, b = plotfig.figure(kind, P, fmt, **kw), plotfig.figure(kind, P, fmt, **kw)
    assert a == b
    head = {"svg": b"<?xml", "pdf": b"%PDF", "png": b"\x89PNG"}[fmt]
    assert a.startswith(head)
    if fmt == "svg":
        assert b"<path" in a and b"Date" not in a
    # a different parameter set gives a different figure (the comparison can fail)
    assert plotfig.figure(kind, validate({"roughness": 0.7, "light_theta": 50, "k_mode": "ibl", "metalness": 1.0,
                                          "exposure": 1.0}), fmt, **kw) != a


def test_svg_is_identical_in_a_fresh_process():
    here = plotfig.figure("polar", validate({"roughness": 0.4}), "svg")
    out = _run_py("""
        import sys, hashlib
        from lecture.gpu import plotfig
        from lecture.model.params import validate
        print(hashlib.sha256(plotfig.figure("polar", validate({"roughness": 0.4}), "svg")).hexdigest())
        print("pyvista" in sys.modules, "moderngl" in sys.modules)
    """)
    import hashlib
    digest, flags = out.split("\n")[:2]
    assert digest == hashlib.sha256(here).hexdigest()
    assert flags == "False False"  # plotfig imports neither pyvista nor moderngl


# -- the 3D lobe, in its own process (never beside moderngl) --------------------------------------
def test_lobe_renders_headless_in_its_own_process(tmp_path):
    out = _run_py(f"""
        import sys, time, json
        from lecture.gpu import lobe
        from lecture.model.params import validate
        times = []
        P = validate({{"roughness": 0.3, "light_theta": 40}})
        for i, kw in enumerate([dict(), dict(term="D", log=True), dict(overlay=[validate({{"roughness": 0.6}})]),
                                dict(fmt="jpeg"), dict(), dict(), dict()]):
            t = time.perf_counter()
            data = lobe.render_lobe(P, **kw)
            times.append(time.perf_counter() - t)
            open("{tmp_path}/lobe%d.%s" % (i, kw.get("fmt", "png")), "wb").write(data)
        flat = lobe.render_lobe(validate({{"roughness": 1.0}}), term="D")
        open("{tmp_path}/flat.png", "wb").write(flat)
        print(json.dumps({{"times": times, "moderngl": "moderngl" in sys.modules,
                          "render": "lecture.gpu.render" in sys.modules}}))
    """)
    info = json.loads(out.strip().splitlines()[-1])
    assert not info["moderngl"] and not info["render"]
    bg = np.array(lobe.BACKGROUND) * 255
    for i in (0, 1, 2):
        img = _png((tmp_path / f"lobe{i}.png").read_bytes())
        assert img.shape == (512, 512, 3)
        fg = np.abs(img - bg).max(-1) > 20
        assert fg.mean() > 0.05, i  # lobe, arrows, horizon disc, scale bar
        assert img[fg].std() > 20  # colour-mapped, not one flat colour
    assert (tmp_path / "lobe3.jpeg").read_bytes()[:2] == b"\xff\xd8"
    # the lobe differs between terms and an overlay adds wires
    a, b, c = (_png((tmp_path / f"lobe{i}.png").read_bytes()) for i in (0, 1, 2))
    assert np.abs(a - b).mean() > 1 and np.abs(a - c).mean() > 0.5
    # a flat D is a hemisphere of one colour: few distinct hues on the lobe
    print("lobe render times (ms):", [round(t * 1e3, 1) for t in info["times"]])


def test_tone_curve_is_the_display_mirror():
    """The tone curve plots what the shader does: Reinhard maps 1 to 1/2, then sRGB encodes it;
    without a tone map the display clips from 1 up; every curve is monotone and within [0, 1]."""
    d = plotdata.plot_data("tone_curve", validate({"tonemap": "reinhard", "encoding": "srgb", "exposure": 0.0}))
    x = np.array(d["x"])
    y, clip = (np.array(s["y"]) for s in d["series"])
    i1 = int(np.argmin(np.abs(x)))
    assert x[i1] == 0.0
    assert y[i1] == pytest.approx(1.055 * 0.5 ** (1 / 2.4) - 0.055, rel=1e-9)
    assert np.all(clip[x >= 0.05] >= 1 - 1e-9) and np.all(clip[x < -0.05] < 1)
    assert np.all(np.diff(y) >= -1e-12) and y.max() < 1 and y.min() > 0
    brighter = plotdata.plot_data("tone_curve", validate({"tonemap": "reinhard", "exposure": 2.0}))
    assert np.array(brighter["series"][0]["y"])[i1] > y[i1]  # exposure shifts the curve left


def test_lobe_pick_points_land_on_the_lobe():
    """The points the page reads the lobe's value from are projected onto the rendered lobe: inside
    the image, on pixels that are not background, the largest value among them that of the lobe."""
    out = _run_py("""
        import io, json
        import numpy as np
        from PIL import Image
        from lecture.gpu import lobe
        from lecture.model.params import validate
        P = validate({"roughness": 0.3, "view": "specular"})
        img = np.asarray(Image.open(io.BytesIO(lobe.render_lobe(P, size=(256, 256), azimuth=30,
        elevation=25))).convert("RGB"))
        pick = np.array(lobe.last_pick())
        _, _, values = lobe.lobe_mesh(P)
        bg = np.array(lobe.BACKGROUND) * 255 if max(lobe.BACKGROUND) <= 1 else np.array(lobe.BACKGROUND)
        xs, ys = pick[:, 0].astype(int), pick[:, 1].astype(int)
        inside = (xs >= 0) & (xs < 256) & (ys >= 0) & (ys < 256)
        on = np.abs(img[ys[inside], xs[inside]].astype(float) - bg).max(axis=1) > 20
        print(json.dumps({"n": len(pick), "inside": float(inside.mean()), "on": float(on.mean()),
                          "top": float(pick[:, 3].max() / values.max())}))
    """)
    r = __import__("json").loads(out.strip().splitlines()[-1])
    assert r["n"] > 200 and r["inside"] == 1.0
    assert r["on"] > 0.8      # most land on the lobe, not the background
    assert r["top"] > 0.9     # the peak is among them


# -- drawn right: marks, labels, the materials' own colours ----------------------------------------
def test_y_valued_marks_are_y_values():
    """1/pi on curve_D and the furnace line E = 1 are values of y (horizontal lines), not angles."""
    d = plotdata.plot_data("curve_D", validate({"roughness": 0.5}))
    assert d["marks"]["uniform"]["y"] == pytest.approx(1 / np.pi) and "x" not in d["marks"]["uniform"]
    assert d["marks"]["uniform"]["label"]
    a = plotdata.plot_data("albedo", validate({"roughness": 0.5}))
    assert a["marks"]["furnace"]["y"] == 1.0 and "x" not in a["marks"]["furnace"]
    assert a["marks"]["current"] == 1.0  # an x value (n.v at the ball's centre) stays a number


def test_curve_F_draws_kd_beside_F():
    """The deck's k_d = (1 - F)(1 - metalness) beside F: at metalness 0 they add up to 1 at every
    angle; a metal's k_d is 0; another coupling draws none (it is not 1 - F)."""
    f = plotdata.plot_data("curve_F", validate({"metalness": 0.0}))
    F = next(s for s in f["series"] if s["current"] and s.get("role") != "kd")
    kd = [s for s in f["series"] if s.get("role") == "kd"]
    assert len(kd) == 1 and kd[0]["dash"] and np.allclose(np.add(F["y"], kd[0]["y"]), 1.0)
    assert np.ptp(kd[0]["y"]) > 0.9  # from 1 - F0 head-on to 0 at grazing
    metal = plotdata.plot_data("curve_F", validate({"metalness": 1.0}))
    assert all(np.allclose(s["y"], 0.0) for s in metal["series"] if s.get("role") == "kd")
    none = plotdata.plot_data("curve_F", validate({"diffuse_coupling": "none"}))
    assert not [s for s in none["series"] if s.get("role") == "kd"]


def test_every_material_curve_is_labelled_in_its_own_colour():
    from lecture.model.display import encode_sRGB
    f = plotdata.plot_data("curve_F", validate({"metalness": 0.0}))
    labels = [s["label"] for s in f["series"]]
    assert all(labels) and len(set(labels)) == len(labels)
    mats = [s for s in f["series"] if not s["current"]]
    assert [s["material"] for s in mats] == [m for m, _ in plotdata.MATERIALS]  # aluminium and silver too
    for s in mats:
        want = np.round(encode_sRGB(np.asarray(s["f0"])) * 255)
        got = [int(s["color"][i:i + 2], 16) for i in (1, 3, 5)]
        assert got == pytest.approx(want, abs=0.5), s["material"]
        assert s["material"] in s["label"]
        assert ("luminance" in s["label"]) == (len(set(s["f0"])) > 1), s["label"]  # says when it is L(F0)
    # alike colours get different line styles; the check itself can tell alike from unlike
    rgb = {s["material"]: np.array([int(s["color"][i:i + 2], 16) / 255 for i in (1, 3, 5)]) for s in mats}
    style = {s["material"]: tuple(s["dash"]) for s in mats}
    alike = [(a, b) for a in rgb for b in rgb if a < b and np.linalg.norm(rgb[a] - rgb[b]) < plotdata.ALIKE]
    assert ("aluminium", "silver") in alike and ("gold", "water") not in alike
    for a, b in alike:
        assert style[a] != style[b], (a, b)


def test_lobe_text_is_readable_and_not_clipped(tmp_path):
    """The lobe's title and colour-bar text are TEXT_FRACTION of the image's height (>= 14 px on
    screen as the page shows a 320 px lobe at 1280x720), and the colour bar's title ('quantity in
    unit') lies inside the image: no text touches its left or right edge."""
    _run_py(f"""
        from lecture.gpu import lobe
        from lecture.model.params import validate
        P = validate({{"roughness": 0.3, "light_theta": 45, "view": "specular"}})
        open("{tmp_path}/l320.png", "wb").write(lobe.render_lobe(P, size=(320, 320), azimuth=30, elevation=25))
        open("{tmp_path}/l768.png", "wb").write(lobe.render_lobe(P, size=(768, 768), azimuth=30, elevation=25))
    """)
    for n in (320, 768):
        img = _png((tmp_path / f"l{n}.png").read_bytes())
        white = (img > 200).all(-1)  # text is white; the n arrow (light grey, in the middle) is kept out below
        corner = white[: int(0.3 * n), : int(0.2 * n)]
        rows = np.nonzero(corner.any(1))[0]
        assert rows.size, n
        first = rows[: np.argmax(np.diff(np.r_[rows, 10 ** 6]) > 1) + 1]  # the first line of the title
        assert first.size >= 0.045 * n, (n, first.size)  # cap height of ~0.075 n text; was ~0.02 n (9 pt)
        bottom = white[int(0.7 * n):]
        assert bottom.any(), n  # the colour bar's title and labels
        assert not bottom[:, :2].any() and not bottom[:, -2:].any(), n  # nothing clipped at the sides
    assert lobe.text_px((320, 320)) == round(lobe.TEXT_FRACTION * 320)
