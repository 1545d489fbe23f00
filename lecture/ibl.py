"""Image-based lighting: environments and the split-sum precomputation (Karis 2013, "Real Shading
in Unreal Engine 4"), run once per environment on the Renderer's own GL context.

- environments: equirectangular float32 H x W x 3 radiance (W = 2 H, row 0 = the zenith,
  u = 1/2 + atan2(d.x, d.z) / (2 pi), v = acos(d.y) / pi: u = 1/2 is +z, behind the camera),
  generated (``sky``, ``furnace``) or read from a Radiance .hdr file;
- the cube map (an equirect -> cube pass), mipmapped;
- the diffuse irradiance: the clamped-cosine convolution done in 9 spherical harmonics
  (Ramamoorthi and Hanrahan 2001), projected here in float64: exact for a constant environment;
- the specular chain: level i holds the environment convolved with GGX at roughness
  i / (levels - 1) (n = v = r), by importance sampling on the GPU; level 0 is the environment;
- the BRDF table (A, B)(n.v, roughness), k = alpha / 2, computed in float64 with lecture.brdf.

GPU resources live in :class:`Environment`; :meth:`lecture.render.Renderer.environment` caches
one per (environment, face size).
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import brdf

FACE_SIZE = 128        # the demo's cube faces (llvmpipe: modest sizes)
LEVELS = 6             # prefiltered levels: roughness 0, 0.2, ..., 1
PREFILTER_SAMPLES = 64
LUT_SIZE = 64
LUT_SAMPLES = 1024
SUN_DIRECTION = np.array([-0.45, 0.55, 0.70]) / np.linalg.norm([-0.45, 0.55, 0.70])  # upper left, in front
SUN_RADIUS_DEG = 2.5
SUN_RADIANCE = np.array([1.0, 0.93, 0.82]) * 150.0
ENVIRONMENTS = ("sky", "furnace")


class IBLError(ValueError):
    pass


# -- environments -------------------------------------------------------------------------------
def equirect_directions(height: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (H, 2H, 3) of an equirect image's pixel centres and their solid angles."""
    w = 2 * height
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(height) + 0.5) / height
    phi = (u - 0.5) * 2 * np.pi
    theta = v * np.pi
    T, Ph = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(T) * np.sin(Ph), np.cos(T), np.sin(T) * np.cos(Ph)], axis=-1)
    omega = np.sin(T) * (np.pi / height) * (2 * np.pi / w)
    return d, omega


def sky(height: int = 256) -> np.ndarray:
    """A generated sky: blue zenith to a pale horizon, a sun (SUN_DIRECTION, a 2.5 degree disc of
    radiance 150: most of the sky's light, a sharp highlight on smooth balls) and a darker
    brownish ground below the horizon. Deterministic, float32 (H, 2H, 3)."""
    d, _ = equirect_directions(height)
    y = d[..., 1]
    t = np.clip(y, 0, 1) ** 0.5
    zenith, horizon = np.array([0.18, 0.35, 0.85]), np.array([0.85, 0.9, 1.0])
    sky_rgb = horizon * (1 - t[..., None]) + zenith * t[..., None]
    ground = np.array([0.22, 0.18, 0.13]) * (0.6 + 0.4 * np.clip(-y * 4, 0, 1))[..., None]
    # a tiled floor one unit below the eye (tiles of one unit): its squares come back curved in a
    # mirror ball, so a silver ball stands out from the flat floor seen behind it; the contrast
    # fades towards the horizon, where the tiles would be finer than a pixel
    below = np.minimum(y, -1e-6)
    fx, fz = d[..., 0] / -below, d[..., 2] / -below
    # the fractional part, smoothed over a tenth of a tile so the edges do not alias
    sx, sz = np.sin(np.pi * fx), np.sin(np.pi * fz)
    tile = np.clip(4.0 * sx * sz, -1.0, 1.0)
    ground = ground * (1.0 + 0.45 * tile * np.clip(-y * 3.0, 0.0, 1.0))[..., None]
    blend = np.clip(y * 40 + 0.5, 0, 1)[..., None]  # a soft horizon, ~1.5 degrees
    env = ground * (1 - blend) + sky_rgb * blend
    cos_sun = d @ SUN_DIRECTION
    halo = np.clip(cos_sun, 0, None) ** 64 * 1.5  # glow around the sun
    env = env + halo[..., None] * np.array([1.0, 0.9, 0.7])
    # the disc, anti-aliased over a pixel's angle
    ang = np.degrees(np.arccos(np.clip(cos_sun, -1, 1)))
    pix = 180.0 / height
    disc = np.clip((SUN_RADIUS_DEG - ang) / pix + 0.5, 0, 1)
    env = env + disc[..., None] * SUN_RADIANCE
    return env.astype(np.float32)


def furnace(height: int = 64, radiance: float = 1.0) -> np.ndarray:
    """The white furnace: the same radiance from every direction."""
    return np.full((height, 2 * height, 3), radiance, np.float32)


def generated(name: str, height: int) -> np.ndarray:
    if name == "sky":
        return sky(height)
    if name == "furnace":
        return furnace(height)
    raise IBLError(f"environment {name!r} is not generated: allowed {', '.join(ENVIRONMENTS)}")


def read_hdr(path) -> np.ndarray:
    """A Radiance RGBE (.hdr / .pic) file as float32 (H, W, 3) linear radiance, row 0 at the top.
    Reads flat and new-style run-length encoded scanlines, orientation -Y H +X W."""
    data = Path(path).read_bytes()
    pos = 0

    def line():
        nonlocal pos
        end = data.index(b"\n", pos)
        s = data[pos:end]
        pos = end + 1
        return s

    first = line()
    if not first.startswith(b"#?"):
        raise IBLError(f"{path}: not a Radiance .hdr file (no #? header)")
    fmt = None
    while True:
        s = line()
        if not s:
            break
        if s.startswith(b"FORMAT="):
            fmt = s[7:].strip()
    if fmt not in (None, b"32-bit_rle_rgbe"):
        raise IBLError(f"{path}: format {fmt.decode()} is not supported (only 32-bit_rle_rgbe)")
    res = line().split()
    if len(res) != 4 or res[0] != b"-Y" or res[2] != b"+X":
        raise IBLError(f"{path}: orientation {b' '.join(res).decode()} is not supported (only -Y H +X W)")
    h, w = int(res[1]), int(res[3])
    buf = np.frombuffer(data, np.uint8, offset=pos)
    out = np.empty((h, w, 4), np.uint8)
    i = 0
    for y in range(h):
        if 8 <= w < 32768 and buf[i] == 2 and buf[i + 1] == 2 and (buf[i + 2] << 8 | buf[i + 3]) == w:
            i += 4
            for c in range(4):
                x = 0
                row = out[y, :, c]
                while x < w:
                    n = int(buf[i]); i += 1
                    if n > 128:
                        n -= 128
                        row[x:x + n] = buf[i]; i += 1
                    else:
                        row[x:x + n] = buf[i:i + n]; i += n
                    x += n
        else:  # flat scanline
            out[y] = buf[i:i + 4 * w].reshape(w, 4)
            i += 4 * w
    e = out[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(1.0, e - 136), 0.0)  # mantissa / 256 * 2^(e - 128)
    return (out[..., :3] * scale[..., None]).astype(np.float32)


def write_hdr(path, img) -> None:
    """Write float (H, W, 3) radiance as a flat (uncompressed) Radiance RGBE file."""
    img = np.asarray(img, float)
    h, w = img.shape[:2]
    m = img.max(axis=-1)
    mant, e = np.frexp(m)
    scale = np.where(m > 1e-32, mant * 256.0 / np.where(m > 1e-32, m, 1.0), 0.0)
    rgbe = np.zeros((h, w, 4), np.uint8)
    rgbe[..., :3] = np.clip(img * scale[..., None], 0, 255).astype(np.uint8)
    rgbe[..., 3] = np.where(m > 1e-32, e + 128, 0).astype(np.uint8)
    head = f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n".encode()
    Path(path).write_bytes(head + rgbe.tobytes())


def load_environment(path) -> np.ndarray:
    """An environment file the user gives: Radiance .hdr (read here), or .exr (only where the
    OpenEXR or imageio package is installed; they are not dependencies of this project)."""
    path = Path(path)
    if not path.is_file():
        raise IBLError(f"environment file {str(path)!r} does not exist")
    ext = path.suffix.lower()
    if ext in (".hdr", ".pic", ".rgbe"):
        img = read_hdr(path)
    elif ext == ".exr":
        try:
            import imageio.v3 as iio  # type: ignore
            img = np.asarray(iio.imread(path), np.float32)[..., :3]
        except ImportError:
            raise IBLError(f"{path.name}: OpenEXR (.exr) is not supported here: install imageio with "
                           "an EXR plugin, or convert the file to Radiance .hdr") from None
    else:
        raise IBLError(f"{path.name}: unsupported environment format {ext!r}: allowed .hdr (or .exr "
                       "where imageio is installed)")
    if img.ndim != 3 or img.shape[1] < 8 or abs(img.shape[1] - 2 * img.shape[0]) > 1:
        raise IBLError(f"{path.name}: {img.shape[1]}x{img.shape[0]} is not an equirectangular "
                       "(2:1) panorama")
    if not np.isfinite(img).all() or (img < 0).any():
        raise IBLError(f"{path.name}: has negative or non-finite radiance")
    return np.ascontiguousarray(img, np.float32)


# -- diffuse: spherical harmonics ---------------------------------------------------------------
# The real SH basis up to l = 2 as polynomials of d = (x, y, z) (order of scene.irradianceSH), and
# the normalisation K_i of each: Y_i = K_i * poly_i.
SH_K = np.array([math.sqrt(1 / (4 * math.pi))] + [math.sqrt(3 / (4 * math.pi))] * 3
                + [math.sqrt(15 / (4 * math.pi))] * 2 + [math.sqrt(5 / (16 * math.pi))]
                + [math.sqrt(15 / (4 * math.pi)), math.sqrt(15 / (16 * math.pi))])
# The clamped cosine's SH coefficients A_l / pi (Ramamoorthi and Hanrahan 2001): pi, 2 pi / 3, pi / 4.
SH_A_OVER_PI = np.array([1.0] + [2.0 / 3.0] * 3 + [0.25] * 5)


def sh9_basis(d) -> np.ndarray:
    d = np.asarray(d, float)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], -1)


def sh9_irradiance(equirect) -> np.ndarray:
    """(9, 3) coefficients c_i with E(n) / pi = sum_i c_i poly_i(n): the environment projected on
    SH (solid-angle weights normalised to 4 pi, so a constant is exact) times A_l / pi, K_i^2."""
    env = np.asarray(equirect, float)
    d, omega = equirect_directions(env.shape[0])
    omega = omega * (4 * np.pi / omega.sum())
    B = sh9_basis(d)                                   # (H, W, 9)
    # sum L poly_i dOmega, with the mean taken out of the l >= 1 bands: their polynomials
    # integrate to exactly 0 over the sphere, which the pixel grid's quadrature only approximates,
    # so a constant environment gets exactly its constant and nothing else
    mean = np.einsum("hw,hwc->c", omega, env) / (4 * np.pi)
    proj = np.einsum("hwi,hw,hwc->ic", B, omega, env - mean)
    proj[0] = 4 * np.pi * mean
    return (SH_A_OVER_PI * SH_K ** 2)[:, None] * proj


# -- specular: the BRDF table and the prefilter samples -----------------------------------------
def hammersley(count: int) -> np.ndarray:
    i = np.arange(count, dtype=np.uint32)
    b = i.copy()
    b = ((b << 16) | (b >> 16)) & 0xFFFFFFFF
    b = ((b & 0x55555555) << 1) | ((b & 0xAAAAAAAA) >> 1)
    b = ((b & 0x33333333) << 2) | ((b & 0xCCCCCCCC) >> 2)
    b = ((b & 0x0F0F0F0F) << 4) | ((b & 0xF0F0F0F0) >> 4)
    b = ((b & 0x00FF00FF) << 8) | ((b & 0xFF00FF00) >> 8)
    return np.stack([(i + 0.5) / count, b.astype(np.float64) / 2.0 ** 32], axis=-1)


def importance_sample_GGX(xi, alpha):
    """Half vectors (tangent space, n = +z) distributed as D(h) (n.h): Karis 2013."""
    xi = np.asarray(xi, float)
    alpha = np.asarray(alpha, float)[..., None]
    phi = 2 * np.pi * xi[..., 0]
    cos_t = np.sqrt((1 - xi[..., 1]) / (1 + (alpha ** 2 - 1) * xi[..., 1]))
    sin_t = np.sqrt(1 - cos_t ** 2)
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)


def lut_coordinates(size: int):
    """The (n.v, roughness) each table column / row holds: i / (size - 1); n.v = 0 is evaluated at
    brdf.MIN_NOV (at exactly 0 the integrand is 0/0; the shader clamps n.v likewise)."""
    x = np.linspace(0.0, 1.0, size)
    return np.maximum(x, brdf.MIN_NOV), x


def brdf_lut(size: int = LUT_SIZE, samples: int = LUT_SAMPLES) -> np.ndarray:
    """The split sum's second factor: (size, size, 2) float32, rows = roughness 0..1, columns =
    n.v 0..1, channels (A, B) with  integral f_spec (n.l) dl = F0 A + B  for Schlick's F, GGX D
    and Smith-Schlick G with k = alpha / 2 (brdf.k_IBL). Importance sampled through D (Karis 2013):
    the estimator f (n.l) / pdf reduces to G (v.h) / ((n.h)(n.v)). :func:`dfg_table` gives the
    same table for any G."""
    return dfg_table("schlick_ggx", "ibl", True, size, samples).copy()


G_MODELS = ("schlick_ggx", "smith_separable", "smith_correlated")


def table_key(g_model: str, k_mode: str, alpha_remap: bool) -> tuple:
    """The (g_model, k_mode, alpha_remap) that determine a DFG table, the others dropped: exact
    Smith has no k; k = alpha / 2 does not depend on the remap (rows are sqrt(alpha)); only
    Schlick with the point lights' k = (roughness + 1)^2 / 8 depends on both."""
    if g_model not in G_MODELS:
        raise IBLError(f"g_model={g_model!r} is not known: allowed {', '.join(G_MODELS)}")
    if g_model != "schlick_ggx":
        return (g_model, None, None)
    if k_mode == "ibl":
        return (g_model, "ibl", None)
    return (g_model, "direct", bool(alpha_remap))


def dfg_table(g_model: str = "schlick_ggx", k_mode: str = "ibl", alpha_remap: bool = True,
              size: int = LUT_SIZE, samples: int = LUT_SAMPLES) -> np.ndarray:
    """(A, B)(n.v, roughness) of :func:`brdf_lut` for the G of g_model (scene.geometryTerms; for
    Schlick-GGX, k of k_mode), computed once per distinct table (read-only, cached). A + B is
    E_ss, the single-scattering albedo with F = 1 (Filament's DFG); rows are sqrt(alpha), so the
    point lights' k = (roughness + 1)^2 / 8 reads roughness = row (remap) or row^2 (no remap)."""
    return _dfg_table(*table_key(g_model, k_mode, alpha_remap), size, samples)


@lru_cache(maxsize=16)
def _dfg_table(g_model, k_mode, alpha_remap, size: int, samples: int) -> np.ndarray:
    from .scene import geometryTerms
    nv, rough = lut_coordinates(size)
    xi = hammersley(samples)
    out = np.zeros((size, size, 2))
    NoV = nv[None, :, None]                                            # (1, C, 1)
    V = np.stack([np.sqrt(1 - nv ** 2), np.zeros_like(nv), nv], -1)     # (C, 3)
    for r_i, r in enumerate(rough):
        alpha = float(brdf.alphaFromRoughness(r, True))
        slider = r if alpha_remap in (None, True) else r * r  # the roughness whose alpha is r^2
        k = brdf.k_Direct(slider) if k_mode == "direct" else brdf.k_IBL(alpha)
        H = importance_sample_GGX(xi, alpha)                            # (S, 3)
        VoH = V @ H.T                                                   # (C, S)
        L = 2 * VoH[..., None] * H[None] - V[:, None]                   # (C, S, 3)
        NoL = L[..., 2]
        NoH = H[None, :, 2]
        G = geometryTerms(g_model, NoV[0], NoL, alpha, k)[2]
        lit = (NoL > 0) & (VoH > 0)
        Gv = np.where(lit, G * VoH / (NoH * NoV[0]), 0.0)
        Fc = (1 - np.clip(VoH, 0, 1)) ** 5
        out[r_i, :, 0] = ((1 - Fc) * Gv).mean(-1)
        out[r_i, :, 1] = (Fc * Gv).mean(-1)
    out = out.astype(np.float32)
    out.setflags(write=False)
    return out


def dfg_average(table) -> np.ndarray:
    """(size, 4) float32 per roughness row: 2 int X(mu) mu dmu for X = A, B, A c, B c with
    c = 1 / E_ss - 1, the columns' values joined linearly (as the bilinear lookup joins them) and
    integrated exactly. Then E_avg = 2 int E mu dmu = F0 avg(A) + avg(B) and, with the energy
    compensation's factor 1 + F0 c, E_avg = F0 avg(A) + avg(B) + F0^2 avg(A c) + F0 avg(B c)."""
    return _dfg_average(table).copy()


def _dfg_average(table) -> np.ndarray:
    t = np.asarray(table, float)
    size = t.shape[1]
    A, B = t[..., 0], t[..., 1]
    c = 1.0 / np.maximum(A + B, 1e-4) - 1.0
    X = np.stack([A, B, A * c, B * c], -1)                              # (R, C, 4)
    x = np.linspace(0.0, 1.0, size)
    x0, x1 = x[:-1, None], x[1:, None]
    # int over [x0, x1] of the linear interpolant f times mu: h (f0 (2 x0 + x1) + f1 (x0 + 2 x1)) / 6
    seg = (x1 - x0) * (X[:, :-1] * (2 * x0 + x1) + X[:, 1:] * (x0 + 2 * x1)) / 6.0
    return (2.0 * seg.sum(axis=1)).astype(np.float32)


def dfg_tables(g_model: str, k_mode: str, alpha_remap: bool, size: int = LUT_SIZE,
               samples: int = LUT_SAMPLES):
    """(table, averages) for scene.py and the renderer: both read-only, computed once per key."""
    return _dfg_tables(*table_key(g_model, k_mode, alpha_remap), size, samples)


@lru_cache(maxsize=16)
def _dfg_tables(g_model, k_mode, alpha_remap, size, samples):
    table = _dfg_table(g_model, k_mode, alpha_remap, size, samples)
    avg = _dfg_average(table)
    avg.setflags(write=False)
    return table, avg


def lut_lookup(lut, NoV, rough):
    """Bilinear lookup of (A, B) as the shader's brdfLUT (texel centres hold i / (size - 1))."""
    from .scene import sampleBilinear
    size = lut.shape[0]
    NoV, rough = np.broadcast_arrays(np.asarray(NoV, float), np.asarray(rough, float))
    uv = np.stack([NoV, rough], -1) * ((size - 1) / size) + 0.5 / size
    return sampleBilinear(lut, uv)


def average_lookup(avg, rough):
    """Linear lookup of dfg_average's rows (a size x 1 texture) as the shader's dfgAverage."""
    from .scene import sampleBilinear
    size = avg.shape[0]
    rough = np.asarray(rough, float)
    uv = np.stack([rough * ((size - 1) / size) + 0.5 / size, np.full_like(rough, 0.5)], -1)
    return sampleBilinear(np.asarray(avg)[None], uv)


def prefilter_samples(roughness: float, count: int, source_face: int) -> np.ndarray:
    """(m, 4) float32: the light directions l (tangent frame, n = v = +z) of Hammersley samples
    through GGX at this roughness, those with n.l > 0, and the source mip level to read each from:
    0.5 log2(Omega_s / Omega_p) + 1 with Omega_s = 1 / (count pdf), pdf = D / 4 (n = v),
    Omega_p = 4 pi / (6 face^2) (Colbert and Krivanek 2007)."""
    alpha = float(brdf.alphaFromRoughness(roughness, True))
    H = importance_sample_GGX(hammersley(count), alpha)
    L = np.stack([2 * H[:, 2] * H[:, 0], 2 * H[:, 2] * H[:, 1], 2 * H[:, 2] ** 2 - 1], -1)
    keep = L[:, 2] > 0
    H, L = H[keep], L[keep]
    NoH = H[:, 2]
    D = brdf.D_GGX(NoH, 1 - NoH ** 2, alpha)
    pdf = D / 4.0
    omega_s = 1.0 / (count * pdf)
    omega_p = 4 * np.pi / (6 * source_face ** 2)
    lod = np.clip(0.5 * np.log2(omega_s / omega_p) + 1.0, 0.0, math.log2(source_face))
    return np.concatenate([L, lod[:, None]], -1).astype(np.float32)


def face_directions(face: int, size: int) -> np.ndarray:
    """Unit directions (size, size, 3) of a cube face's texels, row 0 first (ibl_common.glsl)."""
    c = (np.arange(size) + 0.5) / size
    S, T = np.meshgrid(c, c)
    a, b = 2 * S - 1, 2 * T - 1
    one = np.ones_like(a)
    d = [np.stack([one, -b, -a], -1), np.stack([-one, -b, a], -1), np.stack([a, one, b], -1),
         np.stack([a, -one, -b], -1), np.stack([a, -b, one], -1), np.stack([-a, -b, -one], -1)][face]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def level_roughness(level: int, levels: int = LEVELS) -> float:
    return level / (levels - 1)


def level_lod(P, levels: int = LEVELS) -> tuple[float, float, float]:
    """The two levels of the prefiltered chain around P's roughness (level i is roughness
    i / (levels - 1)) and the mix between them. The roughness is uniform over the frame, so the
    renderer binds just those two (un-mipmapped) cube textures and the shader blends two bilinear
    reads: what trilinear filtering of a mip chain does, and on llvmpipe ~1 ms cheaper at 512^2."""
    rough = math.sqrt(float(brdf.alphaFromRoughness(P["roughness"], P["alpha_remap"])))
    lod = min(max(rough, 0.0), 1.0) * (levels - 1)
    lo = min(int(math.floor(lod)), levels - 1)
    hi = min(lo + 1, levels - 1)
    return float(lo), float(hi), float(lod - lo) if hi > lo else 0.0


GL_RGB9_E5 = 0x8C3D


# -- the GPU precomputation -----------------------------------------------------------------------
class Environment:
    """The split-sum inputs of one environment on one context:
    ``levels``: cube textures, level i the environment convolved with GGX at roughness
    i / (levels - 1), face size face_size >> i (level 0 is the environment itself): the
    prefiltered mip chain, one texture per level (see level_lod); ``level_data``: those levels as
    arrays (6, s, s, 3) as computed; ``sh`` (9, 3) for E / pi; ``lut``: the BRDF table texture
    (``lut_array``)."""

    def __init__(self, ctx, equirect: np.ndarray, face_size: int = FACE_SIZE, levels: int = LEVELS,
                 samples: int = PREFILTER_SAMPLES, lut_size: int = LUT_SIZE, restore=None):
        from . import gl
        from .shaders import source
        gl.checked(ctx)
        if face_size >> (levels - 1) < 1:
            raise IBLError(f"face size {face_size} is too small for {levels} levels")
        self.ctx, self.face_size, self.n_levels = ctx, face_size, levels
        # moderngl rebinds "the current framebuffer" when it creates the next one: binding a
        # released one is GL_INVALID_OPERATION, so each pass ends on this live framebuffer
        self._restore = restore or ctx.framebuffer([ctx.renderbuffer((1, 1), 4)])
        ctx.enable_direct(0x884F)  # GL_TEXTURE_CUBE_MAP_SEAMLESS: filter across face edges
        equirect = np.ascontiguousarray(equirect, np.float32)
        self.sh = sh9_irradiance(equirect)
        h, w = equirect.shape[:2]
        src = ctx.texture((w, h), 3, equirect.tobytes(), dtype="f4")
        src.repeat_y = False
        src.build_mipmaps()
        src.filter = (ctx.LINEAR_MIPMAP_LINEAR, ctx.LINEAR)
        vs = source("fullscreen.vert")
        to_cube = ctx.program(vertex_shader=vs, fragment_shader=source("ibl_cube.frag"))
        prefilter = ctx.program(vertex_shader=vs, fragment_shader=source("ibl_prefilter.frag"))
        cube = None
        self.levels, self.level_data = [], []
        try:
            src.use(0)
            to_cube["u_equirect"] = 0
            to_cube["u_lod"] = max(0.0, math.log2(w / (4.0 * face_size)))
            level0 = self._render_faces(to_cube, face_size)
            self._add_level(level0)
            # the prefilter's source: the environment with box-filtered mips, for the reads whose
            # source texel matches the sample's solid angle
            cube = ctx.texture_cube((face_size, face_size), 3, level0.tobytes(), dtype="f4")
            cube.build_mipmaps()
            cube.filter = (ctx.LINEAR_MIPMAP_LINEAR, ctx.LINEAR)
            prefilter["u_source"] = 0
            for i in range(1, levels):
                smp = prefilter_samples(level_roughness(i, levels), samples, face_size)
                buf = np.zeros((128, 4), np.float32)
                buf[:len(smp)] = smp[:128]
                prefilter["u_samples"].write(buf.tobytes())
                prefilter["u_count"] = min(len(smp), 128)
                cube.use(0)
                self._add_level(self._render_faces(prefilter, face_size >> i))
        finally:
            for obj in (src, to_cube, prefilter, cube):
                if obj is not None:
                    obj.release()
        self.lut_array = brdf_lut(lut_size)
        self.lut = ctx.texture((lut_size, lut_size), 2, self.lut_array.tobytes(), dtype="f4")
        self.lut.repeat_x = self.lut.repeat_y = False
        self.lut.filter = (ctx.LINEAR, ctx.LINEAR)
        gl.checked(ctx)

    def _render_faces(self, prog, size: int) -> np.ndarray:
        """Run prog over the six faces of a size x size cube: float32 (6, size, size, 3)."""
        ctx = self.ctx
        color = ctx.renderbuffer((size, size), 4, dtype="f4")
        fbo = ctx.framebuffer([color])
        vao = ctx.vertex_array(prog, [])
        out = np.empty((6, size, size, 3), np.float32)
        try:
            fbo.use()
            ctx.viewport = (0, 0, size, size)
            prog["u_face_size"] = (size, size)
            for face in range(6):
                prog["u_face"] = face
                vao.render(vertices=3)
                out[face] = np.frombuffer(fbo.read(components=3, dtype="f4"), np.float32).reshape(size, size, 3)
        finally:
            self._restore.use()
            vao.release(); fbo.release(); color.release()
        return out

    def read_level(self, level: int) -> np.ndarray:
        """Level ``level`` of the prefiltered chain, float32 (6, s, s, 3), faces in GL order."""
        return self.level_data[level]

    def _add_level(self, data: np.ndarray) -> None:
        s = data.shape[1]
        # stored as GL_RGB9_E5 (shared-exponent HDR: 9-bit mantissas, ~0.2% of a texel's largest
        # channel): llvmpipe filters it ~0.4 ms per 512^2 frame faster than RGB32F; level_data
        # keeps the float32 values
        tex = self.ctx.texture_cube((s, s), 3, data.tobytes(), dtype="f4", internal_format=GL_RGB9_E5)
        tex.filter = (self.ctx.LINEAR, self.ctx.LINEAR)
        self.levels.append(tex)
        self.level_data.append(data)

    def release(self):
        for tex in self.levels:
            tex.release()
        self.lut.release()


# -- what the furnace shows -----------------------------------------------------------------------
def furnace_energy(roughness, size: int = 96, lut=None, g_model: str = "schlick_ggx",
                   energy_compensation: bool = False) -> np.ndarray:
    """The mean reflected radiance of a white metal sphere (albedo 1, metalness 1) in the white
    furnace, over the ball's image, for each roughness: F0 = 1, so L_o = A + B at every pixel
    (the split-sum table of g_model; Schlick-GGX with k = alpha / 2), and 1 - that is the energy
    the model loses: to single scattering (the light that would leave after bouncing between
    microfacets is dropped; Kulla and Conty 2017) and, with Schlick-GGX, to its approximation of
    Smith's G. With energy_compensation, A + B is scaled by 1 / (A + B): 1."""
    from .scene import sphere_pixels
    lut = dfg_table(g_model, "ibl", True) if lut is None else lut
    n, cov = sphere_pixels(size)
    NoV = np.maximum(n[cov >= 1][:, 2], brdf.MIN_NOV)
    out = []
    for r in np.atleast_1d(roughness):
        rough = math.sqrt(float(brdf.alphaFromRoughness(r, True)))
        ab = lut_lookup(lut, NoV, np.full_like(NoV, rough))
        e = ab[:, 0] + ab[:, 1]
        if energy_compensation:
            e = e * brdf.EnergyCompensation(np.ones(3), e)[:, 0]
        out.append(float(e.mean()))
    return np.array(out)
