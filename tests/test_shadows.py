"""Visibility in a scene (shape shadow_scene, slides/133-shadow-map.md): the exact V(p, l) of
lecture.model.shadows on its primitives, and the GPU's shadow map against it on float read-backs,
pixel for pixel; the map's resolution shows in its agreement; the slide's numbers."""
from __future__ import annotations

import numpy as np
import pytest

from lecture.deck.slides import load_deck
from lecture.model import scene, shadows
from lecture.model.params import validate

SIZE = 128
DEMO = {s.id: s for s in load_deck()}["shadow-map"].demo


def state(**kw):
    return validate({**DEMO.defaults(), "fill_intensity": 0.0, "tonemap": "none", **kw})


def agreement(gl, P) -> float:
    """The share of the pixels facing the key light whose shadow (the GPU's frame with the map
    against the one without) is the exact test's."""
    p, n, covered = shadows.cameraHits(SIZE)
    L = scene.keyLight(P)
    facing = covered & ((n * (L - p)).sum(-1) > 0)
    on = gl.render(P, SIZE, raw=True)
    off = gl.render({**P, "shadow_map": False}, SIZE, raw=True)
    assert np.array_equal(on[..., 3] >= 1, covered)  # the meshes cover the primitives' pixels
    m = facing & (off[..., 0] > 1e-4)
    assert m.sum() > 0.95 * facing.sum()  # the GPU lights what faces the light
    exact = shadows.sceneVisibility(p[m], L) > 0.5
    return float(((on[..., 0] > 0.5 * off[..., 0])[m] == exact).mean())


def test_the_exact_visibility_of_the_scene():
    P = state()
    L = scene.keyLight(P)
    prims = shadows._primitives()
    ball_c, ball_r = prims[0][1], prims[0][2]
    to_light = (L - ball_c) / np.linalg.norm(L - ball_c)
    top = ball_c + to_light * ball_r  # the ball's point facing the light: lit
    behind = ball_c - to_light * ball_r * 1.5  # behind the ball, seen from the light: in its shadow
    assert list(shadows.sceneVisibility(np.array([top, behind]), L)) == [1.0, 0.0]
    share = shadows.shadowShare(P)
    assert 0.05 < share < 0.3


def test_the_shadow_map_agrees_with_the_exact_test_and_its_resolution_shows(gl):
    fine = agreement(gl, state(shadow_map_size="1024"))
    coarse = agreement(gl, state(shadow_map_size="64"))
    assert fine > 0.995 and coarse < fine and coarse > 0.97, (fine, coarse)
    # another light: the shadows move, the map follows
    assert agreement(gl, state(light_theta=45.0, light_phi=120.0)) > 0.99
    # without the map nothing is shadowed: the key light's L_o is n.l-weighted everywhere it faces
    off = gl.render(state(shadow_map=False), SIZE, raw=True)
    on = gl.render(state(), SIZE, raw=True)
    assert (on[..., 0] <= off[..., 0] + 1e-6).all() and (on[..., 0] < 0.5 * off[..., 0]).sum() > 100


def test_the_slides_numbers(gl):
    s = {x.id: x for x in load_deck()}["shadow-map"]
    body, notes = s.body, s.notes
    share = shadows.shadowShare(state())
    fine = agreement(gl, state(shadow_map_size="1024"))
    coarse = agreement(gl, state(shadow_map_size="64"))
    assert f"covers {round(100 * share)}% of the pixels facing it" in body
    assert f"the 1024-texel map agrees with an exact ray test on {100 * fine:.1f}%" in body
    assert f"the 64-texel map on {100 * coarse:.1f}%" in body
    assert f"{shadows.SHADOW_BIAS:g} (scene units)" in notes
    assert DEMO.compare["set"] == {"shadow_map": False}


@pytest.mark.parametrize("size", ["64", "1024"])
def test_a_view_without_visibility_draws_no_shadow(gl, size):
    P = state(view="n_dot_l", shadow_map_size=size)
    assert np.allclose(gl.render(P, 64, raw=True), gl.render({**P, "shadow_map": False}, 64, raw=True))
