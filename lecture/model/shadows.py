"""The shadow scene (shape shadow_scene, slides/133-shadow-map.md): the ball on a ground slab beside
a box, tilted towards the camera so the ground is seen from above; trimesh meshes of it for the GPU,
which shadows them with a shadow map (shaders/scene.glsl shadowMapVisibility, lecture.gpu.render),
and the same primitives analytically here, for the exact visibility the shadow map approximates.

Scene space is the meshes' space after lecture.gpu.render.mesh_arrays: centred, scaled into the unit
ball, seen by the orthographic camera of shaders/mesh.vert (looking down -z, x right, y up); the
lights sit where lecture.model.scene.keyLight puts them.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from lecture.model.scene import keyLight

if TYPE_CHECKING:  # trimesh is imported where a mesh is made: importing it takes 0.7 s (scipy)
    import trimesh

TILT_DEG = 35.0  # the scene turned about x, its top towards the camera
TURN_DEG = -30.0  # and first about y
# (kind, ...) in the scene's own frame, y up: the ball, the ground slab it rests on, a box beside it
PRIMITIVES = (("sphere", (0.0, 0.0, 0.0), 0.5),
              ("box", (-1.3, -0.56, -1.0), (1.3, -0.5, 1.0)),
              ("box", (0.68, -0.5, -0.25), (1.08, 0.4, 0.15)))
SHADOW_BIAS = 0.012  # scene units: a point is shadowed only this much behind the stored distance
NEAR_FAR_MARGIN = 0.05


def _tilt() -> np.ndarray:
    """Scene frame -> scene space: turned TURN_DEG about y (the box shows two faces), then tilted
    TILT_DEG about x (the ground seen from above)."""
    import trimesh

    tilt = trimesh.transformations.rotation_matrix(math.radians(TILT_DEG), [1.0, 0.0, 0.0])[:3, :3]
    turn = trimesh.transformations.rotation_matrix(math.radians(TURN_DEG), [0.0, 1.0, 0.0])[:3, :3]
    return tilt @ turn


def _normalisation() -> tuple[np.ndarray, float]:
    """(centre, radius) that mesh_arrays divides out: the tilted meshes' bounding-box centre and the
    largest distance of a vertex from it."""
    v = np.asarray(scene_mesh(normalised=False).vertices, float)
    c = (v.max(0) + v.min(0)) / 2
    return c, float(np.linalg.norm(v - c, axis=1).max())


def scene_mesh(normalised: bool = True) -> trimesh.Trimesh:
    """The scene as one trimesh mesh (an icosphere for the ball, boxes), tilted; normalised into the
    unit ball as the renderer draws it (or not)."""
    import trimesh

    parts = []
    for prim in PRIMITIVES:
        if prim[0] == "sphere":
            m = trimesh.creation.icosphere(subdivisions=4, radius=prim[2])
            m.apply_translation(prim[1])
        else:
            lo, hi = np.asarray(prim[1]), np.asarray(prim[2])
            m = trimesh.creation.box(extents=hi - lo)
            m.apply_translation((hi + lo) / 2)
            m.unmerge_vertices()  # a vertex per face corner: flat faces (shared corners would average their normals)
        parts.append(m)
    m = trimesh.util.concatenate(parts)
    R = np.eye(4)
    R[:3, :3] = _tilt()
    m.apply_transform(R)
    if normalised:
        c, r = _normalisation()
        m.apply_translation(-c)
        m.apply_scale(1.0 / r)
    return m


def lightViewProjection(P) -> np.ndarray:
    """The key light's view-projection (4x4, OpenGL's conventions, for column vectors): a
    perspective camera at keyLight(P) looking at the scene's centre, its field of view and depth
    range just holding the unit ball (the shader's u_light_vp)."""
    L = np.asarray(keyLight(P), float)
    d = float(np.linalg.norm(L))
    f = -L / d
    up = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ L
    half = math.asin(min(1.0 / d, 0.999)) * 1.02
    near, far = max(d - 1.0 - NEAR_FAR_MARGIN, 1e-3), d + 1.0 + NEAR_FAR_MARGIN
    t = 1.0 / math.tan(half)
    proj = np.zeros((4, 4))
    proj[0, 0] = proj[1, 1] = t
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj @ view


def _primitives():
    """The primitives in scene space: ("sphere", centre, radius) or ("box", lo, hi, R) with R the
    rotation from the box's frame to scene space, and the scale 1 / r and centre c of mesh_arrays."""
    c, r = _normalisation()
    R = _tilt()
    out = []
    for prim in PRIMITIVES:
        if prim[0] == "sphere":
            out.append(("sphere", (R @ np.asarray(prim[1]) - c) / r, prim[2] / r))
        else:
            out.append(("box", np.asarray(prim[1]) / r, np.asarray(prim[2]) / r, R, -c / r))
    return out


def _hit(o, d, prim):
    """Ray parameter t of the first hit of o + t d (d unit) with a primitive (inf where none), and
    for boxes and spheres alike, only t > 0."""
    if prim[0] == "sphere":
        _, c, rad = prim
        oc = o - c
        b = (oc * d).sum(-1)
        disc = b * b - ((oc * oc).sum(-1) - rad * rad)
        sq = np.sqrt(np.maximum(disc, 0.0))
        t0, t1 = -b - sq, -b + sq
        t = np.where(t0 > 1e-9, t0, np.where(t1 > 1e-9, t1, np.inf))
        return np.where(disc > 0, t, np.inf)
    _, lo, hi, R, shift = prim
    ol = (o - shift) @ R          # into the box's frame (R orthonormal: R^T x)
    dl = d @ R
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dl
        ta, tb = (lo - ol) * inv, (hi - ol) * inv
    tmin = np.nanmax(np.minimum(ta, tb), axis=-1)
    tmax = np.nanmin(np.maximum(ta, tb), axis=-1)
    t = np.where(tmin > 1e-9, tmin, tmax)
    return np.where((tmax >= tmin) & (tmax > 1e-9), t, np.inf)


def sceneVisibility(p, lightPos) -> np.ndarray:
    """V(p, l), exact for the scene's primitives: 1 where the segment from p (just off the surface
    towards the light) to the light misses them all, 0 where it hits one (the shadow map's target)."""
    p = np.asarray(p, float)
    to = np.asarray(lightPos, float) - p
    dist = np.linalg.norm(to, axis=-1)
    d = to / dist[..., None]
    o = p + d * 1e-4
    t = np.min([_hit(o, d, prim) for prim in _primitives()], axis=0)
    return np.where(t < dist - 1e-4, 0.0, 1.0)


def _normal(p, prim):
    if prim[0] == "sphere":
        n = p - prim[1]
        return n / np.linalg.norm(n, axis=-1, keepdims=True)
    _, lo, hi, R, shift = prim
    q = (p - shift) @ R
    scale = (hi - lo) / 2
    rel = (q - (hi + lo) / 2) / scale          # -1 or 1 on the face the point lies on
    axis = np.argmax(np.abs(rel), axis=-1)
    nl = np.zeros_like(q)
    np.put_along_axis(nl, axis[..., None], np.sign(np.take_along_axis(rel, axis[..., None], -1)), -1)
    return nl @ R.T


def cameraHits(size: int, fill: float = 0.9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points (size, size, 3), normals, covered (size, size)) where the orthographic camera's ray
    through each pixel centre (row 0 at the top, shaders/mesh.vert's SPHERE_FILL) first meets the
    scene's primitives."""
    xs = ((np.arange(size) + 0.5) / size * 2.0 - 1.0) / fill
    X, Y = np.meshgrid(xs, -xs)
    o = np.stack([X, Y, np.full_like(X, 3.0)], -1)
    d = np.broadcast_to([0.0, 0.0, -1.0], o.shape)
    prims = _primitives()
    ts = np.array([_hit(o, d, prim) for prim in prims])
    first = np.argmin(ts, axis=0)
    t = np.min(ts, axis=0)
    covered = np.isfinite(t)
    p = o + d * np.where(covered, t, 0.0)[..., None]
    n = np.zeros_like(p)
    for i, prim in enumerate(prims):
        m = covered & (first == i)
        n[m] = _normal(p[m], prim)
    return p, n, covered


def shadowShare(P, size: int = 128) -> float:
    """The share of the scene's pixels facing the key light (n.l > 0) that its light does not reach
    (V = 0, exact): what the slide's shadow covers."""
    p, n, covered = cameraHits(size)
    L = np.asarray(keyLight(P), float)
    facing = covered & ((n * (L - p)).sum(-1) > 0)
    return float((facing & (sceneVisibility(p, L) == 0)).sum() / facing.sum())
