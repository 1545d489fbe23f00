"""A user's BRDF on the GPU (lecture.gpu.render with brdf=): the lecture's own terms written as .brdf
files (shaders/brdfs/) render equal to the built-in views on float read-backs; every .brdf file of
the repository loads and renders; a compile error names the file's line; the lecture's names and
the BRDF's never meet; the compiled variants are bounded."""
from __future__ import annotations

import numpy as np
import pytest

from lecture.gpu import render as render_mod
from lecture.gpu.render import RenderError
from lecture.model import brdffile
from lecture.model.brdffile import BRDF_DIR, BrdfCompileError
from lecture.model.params import validate

SIZE = 96
REL, ABS = 1e-4, 1e-6

# the built-in view each of the lecture's own .brdf files reproduces
LECTURE_TERMS = {"ggx_d.brdf": "D", "schlick_ggx_g.brdf": "G", "fresnel_schlick.brdf": "F",
                 "cook_torrance_specular.brdf": "specular", "cook_torrance.brdf": "full"}

STATES = [
    dict(roughness=0.5, light_theta=45, light_phi=45),
    dict(roughness=0.1, metalness=1.0, albedo=(1.0, 0.71, 0.29), light_theta=100, light_phi=-20),
    dict(roughness=0.0, metalness=0.3, light_theta=30, light_phi=120, f0_dielectric=0.1),
    dict(roughness=1.0, light_theta=80, light_phi=0, fill_intensity=80, fill_theta=120, fill_phi=180),
]


def brdf_text(body: str, params: str = "float gain 0 4 1") -> str:
    return f"analytic\n::begin parameters\n{params}\n::end parameters\n::begin shader\n{body}\n::end shader\n"


def state(b, **kw):
    return validate({**b.defaults(), **kw}, b.declared())


def test_the_lecture_files_are_the_lectures_terms():
    assert set(LECTURE_TERMS) <= {p.name for p in BRDF_DIR.glob("*.brdf")}


@pytest.mark.parametrize("case", range(len(STATES)))
@pytest.mark.parametrize("name", sorted(LECTURE_TERMS))
def test_the_lectures_terms_as_brdf_files_equal_the_built_in_views(gl, name, case):
    b = brdffile.load(BRDF_DIR / name)
    view = LECTURE_TERMS[name]
    P = state(b, view=view, **STATES[case])
    ours = gl.render(P, SIZE, raw=True, brdf=b)
    builtin = gl.render(P, SIZE, raw=True)
    inside = builtin[..., 3] >= 1.0
    assert np.array_equal(ours[..., 3] >= 1.0, inside) and inside.sum() > 0.6 * SIZE * SIZE
    a, ref = ours[..., :3][inside].astype(float), builtin[..., :3][inside].astype(float)
    err = np.abs(a - ref)
    worst = (err / np.maximum(np.abs(ref), ABS)).max()
    assert (err <= np.maximum(REL * np.abs(ref), ABS)).all(), f"{name} {STATES[case]}: worst relative {worst:.2e}"
    assert np.abs(ref).max() > 1e-3  # an informative state: the term is not zero everywhere


@pytest.mark.parametrize("path", sorted(BRDF_DIR.glob("*.brdf")), ids=lambda p: p.name)
def test_every_brdf_file_of_the_repository_loads_and_renders(gl, path):
    b = brdffile.load(path)
    for view in ("full", "D"):
        P = state(b, view=view)
        raw = gl.render(P, 32, raw=True, brdf=b)
        inside = raw[..., 3] >= 1.0
        assert np.isfinite(raw[inside]).all()
        img = gl.render(P, 32, brdf=b)
        assert img.shape == (32, 32, 4)


def test_a_compile_error_names_the_files_line_and_leaves_gl_clean(gl):
    text = brdf_text("float f(float x) { return x * 2.0; }\n"
                     "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {\n"
                     "    vec3 h = normalize(L + V);\n"
                     "    return vec3(f(dot(N, h)) * gain * missing);\n"
                     "}")
    line = text.split("\n").index("    return vec3(f(dot(N, h)) * gain * missing);") + 1
    b = brdffile.parse(text, "mine.brdf")
    with pytest.raises(BrdfCompileError) as e:
        gl.render(state(b, view="full"), 32, brdf=b)
    assert e.value.errors[0]["line"] == line
    assert "missing" in e.value.errors[0]["message"]
    assert str(e.value).startswith(f"mine.brdf, line {line}:") and brdffile.PREFIX not in str(e.value)
    # a type error in a call to the BRDF (it returns vec4) is caught by the compiler as well
    with pytest.raises(BrdfCompileError):
        b2 = brdffile.parse(brdf_text("vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec4(gain); }"))
        gl.render(state(b2, view="full"), 32, brdf=b2)


def test_the_lectures_names_and_the_brdfs_never_meet(gl):
    """A BRDF may define what the lecture's program defines (PI, D_GGX, evalLight, Terms, its
    uniforms' names) and read the lecture's material by name; each side sees only its own."""
    text = brdf_text("const float PI = 3.0;\n"
                     "struct Terms { float D; };\n"
                     "float D_GGX(float x) { return x; }\n"
                     "float evalLight = 2.0;\n"
                     "float light_intensity = 1.0;\n"
                     "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {\n"
                     "    Terms t; t.D = D_GGX(gain);\n"
                     "    return vec3(t.D * PI * evalLight) * albedo;\n"
                     "}", params="float gain 0 4 1\ncolor albedo 0.5 0.5 0.5")
    b = brdffile.parse(text)
    P = state(b, view="D", albedo=(0.25, 0.5, 1.0), brdf_gain=0.5)
    raw = gl.render(P, 16, raw=True, brdf=b)
    inside = raw[..., 3] >= 1.0
    # the BRDF's PI is 3, its evalLight 2: f_r = 0.5 * 3 * 2 * albedo, the lecture's albedo slider
    assert np.allclose(raw[..., :3][inside], [0.75, 1.5, 3.0], rtol=1e-6)
    # and the lecture's own program is untouched beside it
    lecture = gl.render(validate({"view": "D"}), 16, raw=True)
    assert lecture[..., :3][inside].max() < 10 and not np.allclose(lecture[..., :3][inside], raw[..., :3][inside])


def test_a_brdf_takes_no_material_maps(gl):
    b = brdffile.load(BRDF_DIR / "ggx_d.brdf")
    with pytest.raises(RenderError, match="material_maps=off"):
        gl.render(state(b, material_maps="albedo"), 16, brdf=b)


def test_compiled_variants_of_users_brdfs_are_bounded(gl):
    n = render_mod.MAX_USER_PROGRAMS + 3
    for i in range(n):
        b = brdffile.parse(brdf_text(f"vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {{ return vec3({i}.0); }}"))
        raw = gl.render(state(b, view="D"), 8, raw=True, brdf=b)
        assert raw[4, 4, 0] == float(i)
    assert len(gl._user_programs) == render_mod.MAX_USER_PROGRAMS


def test_the_white_furnace_of_a_brdf_on_the_gpu(gl):
    """Renderer.brdf_integrals: the lecture's specular loaded as a .brdf file, a white metal (F = 1),
    returns the directional albedo the numpy estimator finds (lecture.model.plotdata.specular_albedo,
    GGX importance sampling: another method), and the lecture's D is normalised; a D without its
    1/pi integrates to pi."""
    from lecture.model import plotdata
    spec = brdffile.load(BRDF_DIR / "cook_torrance_specular.brdf")
    theta = (np.arange(9) + 0.5) / 9 * np.pi / 2
    for rough in (0.15, 0.5, 1.0):
        P = state(spec, roughness=rough, metalness=1.0, albedo=(1.0, 1.0, 1.0))
        E = gl.brdf_integrals(P, spec, "albedo", 9)
        assert np.allclose(E, E[:, :1], rtol=1e-6)  # grey: F = 1 in every channel
        ref = plotdata.specular_albedo(rough, np.cos(theta))[0]
        assert np.allclose(E[:8, 0], ref[:8], rtol=0.01, atol=2e-3), (rough, E[:, 0], ref)
        assert (E[:, 0] <= 1.0 + 1e-3).all()
    d = brdffile.load(BRDF_DIR / "ggx_d.brdf")
    for rough in (0.3, 0.6, 1.0):
        assert abs(gl.brdf_integrals(state(d, roughness=rough), d, "d_norm", 1)[0, 0] - 1.0) < 1e-3
    no_pi = brdffile.parse((BRDF_DIR / "ggx_d.brdf").read_text().replace("k * k * (1.0 / PI)", "k * k"))
    assert abs(gl.brdf_integrals(state(no_pi, roughness=0.5), no_pi, "d_norm", 1)[0, 0] - np.pi) < 1e-2


def test_the_image_slice_of_a_brdf(gl):
    """Renderer.brdf_slice (BRDF Explorer's theta_h against theta_d view): a D depends on theta_h
    alone, so each column is one value, the lecture's D at that theta_h; a Lambertian BRDF is one
    value everywhere."""
    d = brdffile.load(BRDF_DIR / "ggx_d.brdf")
    s = gl.brdf_slice(state(d, roughness=0.3), d, 32)
    assert (s[..., 3] == 1).all() and np.allclose(s[..., 0], s[:1, :, 0], rtol=1e-5)
    alpha = 0.3 ** 2
    th = (np.arange(32) + 0.5) / 32 * np.pi / 2
    ref = alpha ** 2 / (np.pi * (np.cos(th) ** 2 * (alpha ** 2 - 1) + 1) ** 2)
    assert np.allclose(s[0, :, 0], ref, rtol=1e-4)
    lam = brdffile.parse(brdf_text("vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain / 3.0); }"))
    s = gl.brdf_slice(state(lam, brdf_gain=1.5), lam, 16)
    assert np.allclose(s[..., :3], 0.5)
