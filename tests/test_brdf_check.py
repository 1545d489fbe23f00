"""The check of a user's BRDF against the lecture's terms (lecture.lab.brdfcheck) and its command
line (`pbr-lecture brdf`, `pbr-lecture brdf check`): a wrong D fails and says where, a right D
passes (the lecture's own form and LearnOpenGL's), each of the lecture's .brdf files passes
against its term; a compile error names its line."""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from lecture.cli import main
from lecture.lab import brdfcheck
from lecture.model import brdffile
from lecture.model.brdffile import BRDF_DIR

# LearnOpenGL's DistributionGGX (de Vries, learnopengl.com/PBR/Lighting), the deck's formula as
# most students write it, returned as BRDF Explorer's files return a term
LEARNOPENGL_D = """analytic
::begin parameters
float roughness 0 1 0.5
::end parameters
::begin shader
const float PI = 3.14159265359;
vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y)
{
    vec3 H = normalize(V + L);
    float a = roughness*roughness;
    float a2 = a*a;
    float NdotH = max(dot(N, H), 0.0);
    float NdotH2 = NdotH*NdotH;
    float denom = (NdotH2 * (a2 - 1.0) + 1.0);
    denom = PI * denom * denom;
    return vec3(a2 / denom);
}
::end shader
"""
# the usual mistakes: alpha = roughness (no square), no 1/pi
WRONG_D = {"alpha = roughness": LEARNOPENGL_D.replace("float a = roughness*roughness;", "float a = roughness;"),
           "no 1/pi": LEARNOPENGL_D.replace("denom = PI * denom * denom;", "denom = denom * denom;")}


@pytest.fixture(scope="module")
def checked(renderer):
    return lambda text, term="D", **kw: brdfcheck.check(renderer, brdffile.parse(text, "mine.brdf"), term, 96, **kw)


def test_a_right_d_passes_in_the_lectures_form_and_in_learnopengls(checked):
    c = checked(LEARNOPENGL_D)
    assert c.passed, "\n".join(c.lines())
    # float32 rounding of the deck's form, not zero, and far below the tolerance that is stated
    assert 0 < c.worst.max_relative < brdfcheck.DEFAULT_TOLERANCE / 3
    assert c.verdict().startswith("PASS") and f"tolerance {brdfcheck.DEFAULT_TOLERANCE:g}" in c.verdict()
    assert json.loads(json.dumps(c.public()))["passed"] is True  # plain data, as the page's reply carries it
    exact = checked((BRDF_DIR / "ggx_d.brdf").read_text())
    assert exact.passed and exact.worst.max_relative == 0.0
    assert exact.furnace["yours"] == exact.furnace["lecture"]
    assert "furnace: int D (n.h) dh" in "\n".join(exact.lines())
    assert all(s.comparison.stats["pixels_over_one_code"] == 0 for s in exact.states)


@pytest.mark.parametrize("mistake", sorted(WRONG_D))
def test_a_wrong_d_fails_and_says_where(checked, mistake):
    c = checked(WRONG_D[mistake])
    assert not c.passed and c.verdict().startswith("FAIL")
    # the furnace of both: the lecture's D is normalised, the wrong one is not
    f = c.furnace
    assert f["what"] == "d_norm" and len(f["yours"]) == len(c.states)
    assert all(abs(a - 1) < 0.01 for a, r in zip(f["lecture"], f["roughness"]) if r >= 0.3)
    if mistake == "no 1/pi":  # pi times too much light: the furnace shows it
        assert all(abs(b / a - np.pi) < 1e-3 for a, b in zip(f["lecture"], f["yours"]))
    else:  # another GGX, normalised too: only the images tell it from the lecture's
        assert all(abs(b - 1) < 0.01 for b, r in zip(f["yours"], f["roughness"]) if r >= 0.3)
    json.dumps(c.public())  # plain data, as the page's reply carries it
    w = c.worst
    assert w.max_relative > 0.5  # off by a factor, not by rounding
    x, y = w.at["pixel"]
    # where it says, the lecture's value and the BRDF's are the read-backs' and differ by the error it reports
    a, b = w.comparison.a_linear[y, x], w.comparison.b_linear[y, x]
    assert np.isclose(np.abs(a - b).max(), w.comparison.difference[y, x], rtol=1e-5)
    assert np.isclose(w.at["a"], a.max(), rtol=1e-6) and w.at["NoL"] > brdfcheck.MIN_NOL
    assert any(s.comparison.stats["share_over_one_code"] > 0 for s in c.states)
    report = "\n".join(c.lines())
    assert f"pixel {x},{y}" in report and "FAIL" in report


def test_the_exercises_starting_code_fails_until_written(checked):
    c = checked((BRDF_DIR / "exercise_ggx_d.brdf").read_text())
    assert not c.passed and c.worst.max_relative == pytest.approx(1.0)


@pytest.mark.parametrize("name, term", [("ggx_d.brdf", "D"), ("schlick_ggx_g.brdf", "G"), ("fresnel_schlick.brdf", "F"),
                                        ("cook_torrance_specular.brdf", "specular")])
def test_each_lecture_file_passes_against_its_term_and_not_another(checked, name, term):
    text = (BRDF_DIR / name).read_text()
    assert checked(text, term).passed
    other = {"D": "G", "G": "F", "F": "D", "specular": "D"}[term]
    assert not checked(text, other).passed


def test_the_check_refuses_what_it_cannot_compare(renderer):
    b = brdffile.load(BRDF_DIR / "ggx_d.brdf")
    with pytest.raises(brdfcheck.CheckError, match="allowed D, G, F, specular"):
        brdfcheck.check(renderer, b, "diffuse")
    with pytest.raises(ValueError, match="lighting is set by the check"):
        brdfcheck.check(renderer, b, "D", sets={"lighting": "ibl"})


# -- the command line ------------------------------------------------------------------------------
def test_brdf_check_prints_the_verdict_and_exits_non_zero_on_failure(tmp_path, capsys):
    right, wrong = tmp_path / "right.brdf", tmp_path / "wrong.brdf"
    right.write_text(LEARNOPENGL_D)
    wrong.write_text(WRONG_D["alpha = roughness"])
    assert main(["brdf", "check", str(right), "--against", "D", "--size", "64"]) == 0
    out = capsys.readouterr().out
    assert out.strip().splitlines()[-1].startswith("PASS: right.brdf against the lecture's D")
    fig = tmp_path / "wrong.png"
    assert main(["brdf", "check", str(wrong), "--against", "D", "--size", "64", "--out", str(fig)]) == 1
    out = capsys.readouterr().out
    assert "FAIL: wrong.brdf against the lecture's D" in out and "tolerance 0.01" in out
    side = json.loads(fig.with_suffix(".json").read_text())
    assert side["check"]["passed"] is False and side["command"].startswith("pbr-lecture brdf check ")
    assert Image.open(fig).size == tuple(side["image_size"])


def test_brdf_renders_a_file_with_its_sidecar(tmp_path, capsys):
    out = tmp_path / "ct.png"
    assert main(["brdf", str(BRDF_DIR / "cook_torrance.brdf"), "--set", "roughness=0.3", "--size", "64",
                 "--out", str(out), "--slice", str(tmp_path / "slice.png")]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert Image.open(tmp_path / "slice.png").size == (256, 256) and side["image_slice"]["file"] == "slice.png"
    E = np.asarray(side["directional_albedo"]["rgb"])
    assert E.shape == (9, 3) and (E > 0).all() and (E < 1).all()  # a dielectric returns some light, not all
    assert side["params"]["roughness"] == 0.3 and side["brdf"]["sha256"] == brdffile.load(
        BRDF_DIR / "cook_torrance.brdf").digest
    assert Image.open(out).size == (64, 64)
    # the file's own parameters by their names in the file
    own = tmp_path / "own.brdf"
    own.write_text("analytic\n::begin parameters\nfloat gain 0 4 1\n::end parameters\n::begin shader\n"
                   "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) { return vec3(gain); }\n::end shader\n")
    assert main(["brdf", str(own), "--set", "gain=2", "--size", "32", "--out", str(tmp_path / "own.png"),
                 "--plot", str(tmp_path / "polar.png")]) == 0
    side = json.loads((tmp_path / "own.json").read_text())
    assert side["params"]["brdf_gain"] == 2.0
    # the polar plot: the file's BRDF (2 /sr, flat) beside the lecture's full f_r, as a figure
    yours, ours = side["polar_plot"]["series"][:2]
    assert yours["label"].startswith("yours") and ours["label"].startswith("the lecture's f_r")
    assert np.allclose(np.asarray(yours["y"])[np.abs(side["polar_plot"]["x_deg"]) < 89], 2.0, rtol=1e-5)
    assert Image.open(tmp_path / "polar.png").size[0] >= 800


def test_a_compile_error_and_a_refused_file_name_their_line(tmp_path, capsys):
    bad = tmp_path / "bad.brdf"
    bad.write_text("analytic\n::begin parameters\nfloat gain 0 4 1\n::end parameters\n::begin shader\n"
                   "vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y) {\n    return vec3(gain * nope);\n}\n"
                   "::end shader\n")
    assert main(["brdf", str(bad), "--out", str(tmp_path / "bad.png"), "--size", "32"]) == 2
    err = capsys.readouterr().err
    assert "bad.brdf, line 7:" in err and "nope" in err
    inc = tmp_path / "inc.brdf"
    inc.write_text("analytic\n::begin shader\n#include \"/etc/passwd\"\n::end shader\n")
    assert main(["brdf", "check", str(inc), "--against", "D"]) == 2
    assert "inc.brdf, line 3: #include is not allowed" in capsys.readouterr().err
