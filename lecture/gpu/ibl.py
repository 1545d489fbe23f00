"""Image-based lighting on the GPU, once per environment on the Renderer's own GL context
(Karis 2013, "Real Shading in Unreal Engine 4"): the cube map (an equirect -> cube pass,
mipmapped), the specular chain prefiltered by importance sampling (n = v = r), the SH irradiance
and the BRDF table as textures. The numpy side is lecture.model.environment and lecture.model.dfg.

GPU resources live in :class:`Environment`; :meth:`lecture.gpu.render.Renderer.environment` caches
one per (environment, face size).
"""
from __future__ import annotations

import math

import numpy as np

from lecture.gpu import gl
from lecture.gpu.shaders import source
from lecture.model.dfg import LUT_SIZE, brdf_lut
from lecture.model.environment import (
    FACE_SIZE,
    GL_RGB9_E5,
    LEVELS,
    PREFILTER_SAMPLES,
    IBLError,
    level_roughness,
    prefilter_samples,
    sh9_irradiance,
)


# -- the GPU precomputation -----------------------------------------------------------------------
class Environment:
    """The split-sum inputs of one environment on one context:
    ``levels``: cube textures, level i the environment convolved with GGX at roughness
    i / (levels - 1), face size face_size >> i (level 0 is the environment itself): the
    prefiltered mip chain, one texture per level (see level_lod); ``level_data``: those levels as
    arrays (6, s, s, 3) as computed; ``sh`` (9, 3) for E / pi; ``lut``: the BRDF table texture
    (``lut_array``); ``source``: the environment cube with box-filtered mips (what a user's BRDF
    is importance sampled with, shaders/scene.glsl userIBL)."""

    def __init__(self, ctx, equirect: np.ndarray, face_size: int = FACE_SIZE, levels: int = LEVELS,
                 samples: int = PREFILTER_SAMPLES, lut_size: int = LUT_SIZE, restore=None):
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
        self.source = None  # the environment itself with box-filtered mips: the prefilter's and a user BRDF's source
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
            self.source, cube = cube, None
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
            for obj in (vao, fbo, color):
                obj.release()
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
        if self.source is not None:
            self.source.release()
        self.lut.release()
