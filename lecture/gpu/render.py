"""Headless renderer: the demo programs on a moderngl EGL context, read back as bytes or floats.

A Renderer belongs to the thread (in practice, the process) that made it; see lecture.gpu.gl.
"""
from __future__ import annotations

import contextlib
import time
from collections import OrderedDict

import moderngl
import numpy as np

from lecture.gpu import gl, ibl
from lecture.gpu.shaders import source, source_with
from lecture.model import environment, shadows
from lecture.model.brdffile import BrdfCompileError, BrdfFile, compile_errors, describe
from lecture.model.dfg import dfg_tables, table_key
from lecture.model.display import exposureStops, nice_ceiling, resolve_display
from lecture.model.environment import level_lod, load_environment
from lecture.model.params import PARAMS, uniform_value
from lecture.model.scene import (
    NORMAL_MAP_SIZE,
    fillLight,
    keyIntensity,
    keyLight,
    material_textures,
    meshTangents,
    meshUV,
    occluderCentre,
)
from lecture.model.textures import decode_normals, load_image, normal_map

BACKGROUND = (0.11, 0.11, 0.12)  # display-referred dark grey: a black frame is never "the ball"
# The choices compiled into a program variant (shaders/scene.glsl, display.glsl, pixel.glsl under
# SPECIALISE: a `const` of the parameter's own name; its define is the name in capitals, its value
# the option's index, as uniform_value gives it), and what the renderer derives: DISPLAY (the
# resolved display mode), OUTPUT (pixel.glsl's u_output), FILL (a fill light shines), NORMAL_MAP (a
# map is on), EXPOSED (a colour display with an exposure other than 0). llvmpipe evaluates both
# sides of every branch on a uniform, so a pixel of a variant evaluates only its own frame's path.
SPEC_PARAMS = ("view", "lighting", "tonemap", "encoding", "log_scale", "alpha_remap", "roughness_clamp", "k_mode",
               "g_model", "diffuse_coupling", "energy_compensation", "spec_denominator", "material_maps",
               "normal_green", "occluder")
SPEC_NAMES = tuple(n.upper() for n in SPEC_PARAMS) + ("DISPLAY", "OUTPUT", "FILL", "NORMAL_MAP", "EXPOSED")
# The choices each view's value reads in scene.glsl (viewValue and what it calls), beyond the view,
# the normal map and the display: a choice a view does not read is compiled as 0, so changing it
# compiles nothing (the picture is the same). Only "full" reads the lighting (the term views show
# the key light's terms).
_ALPHA = ("alpha_remap", "roughness_clamp")              # alphaFromRoughness
_G = _ALPHA + ("g_model", "k_mode")                      # geometryTerms
_SPECULAR = _G + ("energy_compensation", "spec_denominator")
_VIEW_READS = {"full": _SPECULAR + ("diffuse_coupling", "lighting", "occluder"), "D": _ALPHA, "G1_l": _G,
               "G1_v": _G, "G": _G, "F": (), "specular": _SPECULAR,
               "diffuse": ("diffuse_coupling",), "kd": ("diffuse_coupling",), "normal": (), "tangent_normal": (),
               "n_dot_l": ()}
_SHADING_VIEWS = ("normal", "tangent_normal", "n_dot_l")  # read neither the BRDF nor the material
# texture units: 0 is left free (moderngl binds through it); each sampler type has its own unit
UNITS = {"u_normal_map": 1, "u_env_lo": 2, "u_env_hi": 3, "u_brdf_lut": 4, "u_env_sky": 5, "u_backdrop": 6,
         "u_dfg": 7, "u_dfg_avg": 8}
PROBE_TARGETS = ("n", "v", "l", "h", "DG", "F", "fr", "Lo")
MAX_SIZE = 4096
UNITS.update({"u_albedo_map": 9, "u_material_map": 10})  # material maps (scene.glsl materialAt)
UNITS["u_value"] = 11  # a numeric frame's luminance and coverage, read by numeric.frag
UNITS["u_lut_avg"] = 12  # the split sum's table's averages (scene.glsl lutAverage)
UNITS["u_dirs"] = 13  # the directions a user's BRDF is evaluated at (furnace.frag, mode 3)
UNITS["u_env_src"] = 14  # the environment itself, mipmapped: a user's BRDF's importance sampling (scene.glsl)
UNITS["u_shadow_map"] = 15  # the key light's shadow map (shape shadow_scene)
MAX_EVAL = 1 << 18  # directions of one brdf_eval


MAX_USER_PROGRAMS = 8  # compiled variants of users' BRDFs kept per renderer (least recently used go)


class RenderError(ValueError):
    pass


def variant(P: dict, mode: int, output: int) -> tuple:
    """The defines (SPEC_NAMES, in that order) of the program variant that draws P in display mode
    ``mode`` (lecture.model.display.resolve_display) to ``output``: every choice the frame's view
    reads, the others 0."""
    view = P["view"]
    reads = set(_VIEW_READS[view])
    if view in ("diffuse", "kd") and P["diffuse_coupling"] == "albedo_scaled":
        reads |= {*_ALPHA, "energy_compensation"}  # the lobe's albedo E(n.x, sqrt(alpha)), compensated or not
    if view not in _SHADING_VIEWS:
        reads.add("material_maps")
    if P["g_model"] != "schlick_ggx":
        reads.discard("k_mode")  # Smith's exact G1 uses alpha, not k
    reads.add("view")
    if P["normal_map"] != "off":
        reads.add("normal_green")
    if mode == 1:
        reads |= {"tonemap", "encoding"}
    if mode in (2, 3):
        reads.add("log_scale")
    values = tuple(uniform_value(PARAMS[n], P[n]) if n in reads else 0 for n in SPEC_PARAMS)
    fill = int(view == "full" and P["fill_intensity"] > 0 and P["lighting"] != "ibl")
    return values + (mode, output, fill, int(P["normal_map"] != "off"), int(mode == 1 and exposureStops(P) != 0))


def display_variant(P: dict, mode: int) -> tuple:
    """The defines of a program that reads only the display (backdrop.frag, numeric.frag): the
    tone map and encoding of a colour display, the log scale of a numeric one, the others 0."""
    reads = {"tonemap", "encoding"} if mode == 1 else {"log_scale"} if mode in (2, 3) else set()
    values = tuple(uniform_value(PARAMS[n], P[n]) if n in reads else 0 for n in SPEC_PARAMS)
    return values + (mode, 1, 0, 0, int(mode == 1 and exposureStops(P) != 0))


def _floor_key(P: dict) -> tuple:
    """What environment=floor's radiance depends on: the key light and the floor's albedo."""
    return (tuple(float(c) for c in keyLight(P)), keyIntensity(P), tuple(float(c) for c in P["floor_albedo"]))


def _is_mesh(P: dict, mesh=None) -> bool:
    """Whether the frame draws a mesh (depth-tested triangles) rather than the analytic ball."""
    return mesh is not None or P["shape"] != "sphere"


def _release_framebuffer(fbo) -> None:
    """A framebuffer and its attachments (moderngl releases only the framebuffer object)."""
    for a in fbo.color_attachments + ((fbo.depth_attachment,) if fbo.depth_attachment else ()):
        a.release()
    fbo.release()


def _mesh(shape: str):
    """Positions and smooth vertex normals of a trimesh shape, scaled into the unit ball."""
    import trimesh  # here: importing it takes 0.7 s (scipy), and most workers draw no mesh

    if shape == "icosphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    elif shape == "shadow_scene":
        return mesh_arrays(shadows.scene_mesh())
    elif shape == "torus":
        m = trimesh.creation.torus(major_radius=0.7, minor_radius=0.3)
        m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(60), [1, 0, 0]))
    else:
        raise RenderError(f"unknown mesh shape {shape!r}")
    return mesh_arrays(m)


def mesh_arrays(m):
    """Interleaved (position, normal, uv, tangent) float32 vertices (12 floats) of a
    trimesh.Trimesh, centred and scaled so its bounding sphere is the unit ball, one per face
    corner. UVs: the mesh's own (trimesh's v = 0 at the image's bottom, flipped to this project's
    v = 0 at the top) or else a spherical projection (lecture.model.scene.meshUV); tangents per vertex
    from the UV gradients (lecture.model.scene.meshTangents)."""
    v = np.asarray(m.vertices, float)
    c = (v.max(0) + v.min(0)) / 2
    r = np.linalg.norm(v - c, axis=1).max()
    p = (v - c) / r
    faces = np.asarray(m.faces)
    normals = np.asarray(m.vertex_normals, float)
    uv_own = getattr(getattr(m, "visual", None), "uv", None)
    if uv_own is not None and len(uv_own) == len(v):
        uv = (np.asarray(uv_own, float) * [1.0, -1.0] + [0.0, 1.0])[faces]
    else:
        uv = meshUV(p, faces)
    tangents = meshTangents(p, normals, faces, uv)
    return np.hstack([p[faces].reshape(-1, 3), normals[faces].reshape(-1, 3), uv.reshape(-1, 2),
                      tangents[faces].reshape(-1, 4)]).astype("f4")


class Renderer:
    def __init__(self):
        self.ctx = gl.create_context()
        self._programs = {}
        self._fbos = {}
        self._meshes = {}
        self._empty_vaos = {}
        self._normal_textures = {}
        self._environments = {}
        self._env_file = None
        self._scratch = None
        self._dfg = {}
        self._numeric_targets = {}
        self._scale_guess = {}
        self.last_scale = 1.0
        # every program compiled, with the seconds its GLSL took to compile and link (llvmpipe
        # generates a variant's machine code at its first draw, which is not in these)
        self.compiled = []
        self._reads = {}  # program -> (its parameters, every member's name)
        # False: every frame is drawn by the generic programs, each choice a uniform (what the
        # variants are held against in tests/test_variants.py; slower on llvmpipe)
        self.specialise = True
        self._brdf: BrdfFile | None = None  # the user's BRDF of the frame being drawn (using_brdf)
        self._brdf_ibl = False  # and whether that frame is lit by the environment
        self._shadow = None  # (key, texture, framebuffer) of the shadow scene's shadow map
        self._shadow_prog = self._shadow_vao = None
        self._user_programs: OrderedDict = OrderedDict()

    # -- programs -------------------------------------------------------------------------------
    def program(self, kind: str, probe: bool = False, spec: tuple = (), extra: tuple = ()):
        """The program for a shape (sphere, mesh) or a pass (backdrop, numeric); ``spec`` (variant,
        display_variant) compiles those choices in as constants: a variant per combination, built
        on first use and kept, so each frame's shader does only the work its frame shows;
        ``extra``: further defines. The probe uses the generic program (no spec: uniforms)."""
        if self._brdf is not None and kind in ("sphere", "mesh"):
            # its environment's sampling loop only in the programs of frames lit by the environment
            return self._user_program(kind, probe, spec, extra + (("USER_IBL",) if self._brdf_ibl else ()), self._brdf)
        key = (kind, probe, spec, extra)
        if key not in self._programs:
            t0 = time.perf_counter()
            defines = ("PROBE",) if probe else ()
            if spec:
                defines += ("SPECIALISE",) + tuple(f"{n} {v}" for n, v in zip(SPEC_NAMES, spec, strict=True))
            defines += tuple(extra)
            if kind == "sphere":
                vs, fs = source("sphere.vert"), source("sphere.frag", defines)
            elif kind in ("backdrop", "numeric"):
                vs, fs = source("fullscreen.vert"), source(f"{kind}.frag", defines)
            else:
                vs, fs = source("mesh.vert", defines), source("mesh.frag", defines)
            self._programs[key] = self._registered(self.ctx.program(vertex_shader=vs, fragment_shader=fs))
            self.compiled.append((key, time.perf_counter() - t0))
        return self._programs[key]

    def _registered(self, prog):
        """A program just linked, with the set of its members' names (``name in prog`` walks every
        member), the parameters and frame values it reads (a variant reads fewer) and its samplers'
        units, which never change (distinct units even when unused: GL refuses a draw where two
        sampler types share a unit)."""
        names = frozenset(prog)
        self._reads[prog] = (tuple((n, p) for n, p in PARAMS.items() if n in names), names)
        for name, unit in UNITS.items():
            if name in names:
                prog[name].value = unit
        return prog

    def _user_program(self, kind: str, probe: bool, spec: tuple, extra: tuple, brdf: BrdfFile):
        """The variant of a shape's program in which the user's BRDF is f_r (USER_BRDF in
        shaders/scene.glsl): the BRDF's code goes in after the defines, before the lecture's. A
        compile error is a BrdfCompileError naming the file's lines. The last MAX_USER_PROGRAMS
        variants are kept; older ones are released with their vertex arrays."""
        key = (brdf.digest, kind, probe, spec, extra)
        prog = self._user_programs.get(key)
        if prog is not None:
            self._user_programs.move_to_end(key)
            return prog
        defines = ("PROBE",) if probe else ()
        if spec:
            defines += ("SPECIALISE",) + tuple(f"{n} {v}" for n, v in zip(SPEC_NAMES, spec, strict=True))
        defines += tuple(extra) + ("USER_BRDF",)
        name = {"sphere": "sphere.frag", "mesh": "mesh.frag", "furnace": "furnace.frag"}[kind]
        fs, offset = source_with(name, defines, brdf.code)
        vs = source("sphere.vert") if kind == "sphere" else source("mesh.vert", defines) if kind == "mesh" else \
            source("fullscreen.vert")
        try:
            prog = self._registered(self.ctx.program(vertex_shader=vs, fragment_shader=fs))
        except moderngl.Error as e:
            errors = compile_errors(str(e), brdf, offset)
            raise BrdfCompileError(describe(errors, brdf), [x.public() for x in errors]) from None
        self._user_programs[key] = prog
        while len(self._user_programs) > MAX_USER_PROGRAMS:
            _, old = self._user_programs.popitem(last=False)
            self._reads.pop(old, None)
            vao = self._empty_vaos.pop(old, None)
            if vao is not None:
                vao.release()
            for k in [k for k in self._meshes if k[1] is old]:
                self._meshes.pop(k)[0].release()
            old.release()
        return prog

    def _furnace(self, P: dict, brdf: BrdfFile, mode: int, size: tuple[int, int], grid: tuple[int, int]):
        """shaders/furnace.frag compiled with the user's BRDF, its uniforms set for one pass of
        ``mode`` (0 albedo, 1 a D's normalization, 2 the image slice, 3 values at directions)."""
        prog = self._user_program("furnace", False, (), (), brdf)
        for name, value in (("u_size", (float(size[0]), float(size[1]))), ("u_mode", mode),
                            ("u_grid", tuple(int(g) for g in grid)), *brdf.uniforms(P).items()):
            if name in prog:
                prog[name].value = value
        return prog

    def brdf_integrals(self, P: dict, brdf: BrdfFile, mode: str = "albedo", n: int = 16,
                       grid: tuple[int, int] = (512, 255)) -> np.ndarray:
        """Integrals of a user's BRDF over the hemisphere on the GPU (shaders/furnace.frag), its
        parameters as P has them: mode "albedo", the directional albedo E(theta_v) = int f (n.l) dl at
        n view angles theta_v = (i + 1/2) / n * 90 degrees, (n, 3); mode "d_norm", int f(l, n) (n.h) dh
        for l the mirror of n about h (a D's normalization, 1 for a normalised D), at n identical
        points, (n, 3). ``grid``: cells in theta and phi (a midpoint rule; for E(v) the phi cells
        crowd around the mirror direction of v, where a smooth lobe's peak is: furnace.frag)."""
        if mode not in ("albedo", "d_norm"):
            raise RenderError(f"mode={mode} is not an integral: allowed albedo, d_norm")
        if not (1 <= n <= 256 and 1 <= grid[0] <= 4096 and 1 <= grid[1] <= 4096):
            raise RenderError(f"n={n}, grid={grid} out of range: n 1 to 256, each grid side 1 to 4096")
        rows = next(r for r in range(1, grid[0] + 1) if grid[0] % r == 0 and grid[0] // r * grid[1] <= 16384)
        gl.checked(self.ctx)
        prog = self._furnace(P, brdf, 0 if mode == "albedo" else 1, (n, rows), grid)
        key = ("furnace", n, rows)
        if key not in self._fbos:
            self.scratch_fbo().use()
            self._fbos[key] = self.ctx.framebuffer([self.ctx.renderbuffer((n, rows), 4, dtype="f4")])
        fbo = self._fbos[key]
        fbo.use()
        self.ctx.viewport = (0, 0, n, rows)
        self._fullscreen(prog)
        bands = np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(rows, n, 4)[..., :3]
        out = bands.astype(float).sum(axis=0)  # the theta bands of each view angle
        gl.checked(self.ctx)
        return out

    def brdf_slice(self, P: dict, brdf: BrdfFile, size: int = 256) -> np.ndarray:
        """BRDF Explorer's image slice of a user's BRDF (shaders/furnace.frag, mode 2): f at theta_h
        (columns, 0 to 90 degrees from the left) against theta_d (rows, 0 to 90 degrees from the top),
        phi_d = 90 degrees; (size, size, 4) float32, alpha 1 where l and v are above the horizon."""
        if not (2 <= size <= 1024):
            raise RenderError(f"size={size} is out of range for an image slice: allowed 2 to 1024")
        gl.checked(self.ctx)
        prog = self._furnace(P, brdf, 2, (size, size), (1, 1))
        fbo = self._fbo(size, "f4")
        fbo.use()
        self.ctx.viewport = (0, 0, size, size)
        self._fullscreen(prog)
        out = np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(size, size, 4).copy()
        gl.checked(self.ctx)
        return out

    def brdf_eval(self, P: dict, brdf: BrdfFile, l, v) -> np.ndarray:
        """A user's BRDF at given directions on the GPU (shaders/furnace.frag, mode 3): f(l_i, v_i) in
        the frame n = +z, X = +x, Y = +y, its parameters as P has them; l and v (m, 3) or (3,) each
        (broadcast), unit vectors. Returns (m, 3) float64: 0 where l or v is below the horizon."""
        l, v = np.broadcast_arrays(np.atleast_2d(np.asarray(l, np.float32)), np.atleast_2d(np.asarray(v, np.float32)))
        m = l.shape[0]
        if not (1 <= m <= MAX_EVAL) or l.shape[1] != 3:
            raise RenderError(f"{m} directions of shape {l.shape}: allowed 1 to {MAX_EVAL} directions (m, 3)")
        w = 1024  # fixed: a read-back target per row count, not per count of directions
        rows = -(-m // w)
        dirs = np.zeros((2 * rows, w, 4), np.float32)
        dirs[:rows].reshape(-1, 4)[:m, :3] = l
        dirs[rows:].reshape(-1, 4)[:m, :3] = v
        gl.checked(self.ctx)
        prog = self._furnace(P, brdf, 3, (w, rows), (1, 1))
        tex = self.ctx.texture((w, 2 * rows), 4, dirs.tobytes(), dtype="f4")
        tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
        key = ("eval", w, rows)
        if key not in self._fbos:
            self.scratch_fbo().use()
            self._fbos[key] = self.ctx.framebuffer([self.ctx.renderbuffer((w, rows), 4, dtype="f4")])
        fbo = self._fbos[key]
        try:
            tex.use(UNITS["u_dirs"])
            fbo.use()
            self.ctx.viewport = (0, 0, w, rows)
            self._fullscreen(prog)
            out = np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(-1, 4)[:m, :3]
        finally:
            self.scratch_fbo().use()
            tex.release()
        gl.checked(self.ctx)
        return out.astype(np.float64)

    @contextlib.contextmanager
    def using_brdf(self, brdf: BrdfFile | None, P: dict):
        """Draw with the user's BRDF as f_r (None: the lecture's own) until the block ends. It is lit
        by the point lights and the environment (importance sampled: scene.glsl userIBL); the
        material maps are the lecture's BRDF's."""
        if brdf is not None:
            if P.get("material_maps", "off") != "off":
                raise RenderError(f"material_maps={P['material_maps']} is not available for {brdf.name}: its "
                                  "parameters are its sliders (material_maps=off)")
        old, self._brdf = self._brdf, brdf
        old_ibl, self._brdf_ibl = self._brdf_ibl, P["lighting"] != "point"
        try:
            yield
        finally:
            self._brdf, self._brdf_ibl = old, old_ibl

    def _vao(self, P, prog, mesh=None):
        if P["shape"] == "sphere" and mesh is None:
            if prog not in self._empty_vaos:
                self._empty_vaos[prog] = self.ctx.vertex_array(prog, [])
            return self._empty_vaos[prog], 18  # sphere.vert's octagon: six triangles
        key = (P["shape"] if mesh is None else id(mesh), prog)
        if key not in self._meshes:
            data = _mesh(P["shape"]) if mesh is None else mesh
            vbo = self.ctx.buffer(np.ascontiguousarray(data, "f4").tobytes())
            layout = (("in_position", 3), ("in_normal", 3), ("in_uv", 2), ("in_tangent", 4))
            if data.shape[1] == 6:
                if "in_uv" in prog:
                    raise RenderError("this mesh has no UVs and tangents: build it with lecture.gpu.render.mesh_arrays")
                layout = layout[:2]
            # attributes a variant does not read (the compiler drops them) are skipped as padding
            parts, names = [], []
            for name, n in layout:
                parts.append(f"{n}f" if name in prog else f"{4 * n}x")
                names += [name] if name in prog else []
            fmt = (vbo, " ".join(parts), *names)
            self._meshes[key] = (self.ctx.vertex_array(prog, [fmt]), len(data))
        return self._meshes[key]

    def _fbo(self, size: int, kind: str, depth: bool = True):
        """A framebuffer of a size and kind, made on first use: u8 (the display image), f4 (the
        float read-back), probe (the eight float targets); with a depth buffer for a mesh, without
        one for the ball (which tests no depth: on llvmpipe a bound depth buffer costs a frame at
        1024 px ~1.8 ms even untested and uncleared). Kept least recently used first, so making
        one never releases the one the current frame already holds."""
        key = (size, kind, depth)
        if key in self._fbos:
            self._fbos[key] = self._fbos.pop(key)  # most recently used last
        else:
            if len(self._fbos) > 8:  # sizes come and go (figures, probes): keep a few
                # moderngl rebinds "the current framebuffer" after creating one; if that was
                # released, GL_INVALID_OPERATION: bind a live one first
                self.scratch_fbo().use()
                for k in list(self._fbos)[:4]:
                    _release_framebuffer(self._fbos.pop(k))
            ctx = self.ctx
            n, dtype = {"u8": (1, "f1"), "f4": (1, "f4"), "probe": (len(PROBE_TARGETS), "f4")}[kind]
            colors = [ctx.renderbuffer((size, size), 4, dtype=dtype) for _ in range(n)]
            self._fbos[key] = ctx.framebuffer(colors, ctx.depth_renderbuffer((size, size)) if depth else None)
        return self._fbos[key]

    def _numeric_target(self, size: int, depth: bool = True) -> dict:
        """The target of a numeric frame with an automatic top, one per size and depth (see _fbo;
        the last two kept): "frame" writes the display image (u8) and, at location 1, the
        luminance of the view and the coverage (a float RG texture, "value"); "display" is a
        framebuffer of the image alone (numeric.frag writes it while it reads the texture)."""
        key = (size, depth)
        t = self._numeric_targets.pop(key, None)
        if t is None:
            if len(self._numeric_targets) >= 2:
                self.scratch_fbo().use()  # see _fbo
                old = self._numeric_targets.pop(next(iter(self._numeric_targets)))
                old["display"].release()
                _release_framebuffer(old["frame"])
            ctx = self.ctx
            image = ctx.renderbuffer((size, size), 4)
            value = ctx.texture((size, size), 2, dtype="f4")
            value.filter = (ctx.NEAREST, ctx.NEAREST)
            value.repeat_x = value.repeat_y = False
            t = {"frame": ctx.framebuffer([image, value], ctx.depth_renderbuffer((size, size)) if depth else None),
                 "display": ctx.framebuffer([image]), "value": value}
        self._numeric_targets[key] = t  # most recently used last
        return t

    # -- drawing --------------------------------------------------------------------------------
    def _draw(self, P, size: int, fbo, probe: bool, output: int, mesh=None, scale=None):
        """Draw a frame of P into fbo; returns the framebuffer that holds the image (fbo, or for a
        numeric display with an automatic top, its own target: _draw_auto)."""
        if not (1 <= size <= MAX_SIZE):
            raise RenderError(f"size={size} is out of range: allowed 1 to {MAX_SIZE}")
        mode = resolve_display(P)
        if scale is None and not probe and output == 1 and mode in (2, 3) and P["scale_max"] <= 0:
            return self._draw_auto(P, size, mode, mesh)
        if scale is None:  # only a numeric scale (grey, false colour) needs its top: the declared one
            scale = float(P["scale_max"]) if mode in (2, 3) and P["scale_max"] > 0 else 1.0
        if output == 1:
            self.last_scale = scale  # what the frame's numeric scale shows
        self._shade(P, size, fbo, probe, output, mode, scale, mesh)
        return fbo

    def _shade(self, P, size: int, fbo, probe: bool, output: int, mode: int, scale: float, mesh=None,
               target=None):
        """One pass of the demo program over the frame. output 0: linear value and coverage; 1: the
        display image; 2 (into a _numeric_target, ``target``): the display image and the
        luminance and coverage beside it."""
        is_mesh = _is_mesh(P, mesh)
        spec, extra = (), ()
        if not probe and self.specialise:
            spec = variant(P, mode, output)
        elif not probe and output == 2:
            extra = ("NUMERIC_OUT",)  # what OUTPUT 2 defines in a variant
        shadowed = mesh is None and P["shape"] == "shadow_scene" and P["shadow_map"]
        if shadowed:
            extra = extra + ("SHADOW_MAP",)
        prog = self.program("mesh" if is_mesh else "sphere", probe, spec, extra)
        self._set_uniforms(prog, P, size, output, mode, scale)
        self._bind_textures(P, prog)
        if shadowed:
            self._shadow_map(P, prog)
        backdrop = None
        if not probe and output in (1, 2) and P["lighting"] != "point" and P["view"] == "full":
            backdrop = self._backdrop(P, size, display_variant(P, mode) if self.specialise else (), mode, scale)
            if "u_backdrop" in self._reads[prog][1]:
                backdrop.use(UNITS["u_backdrop"])
        vao, count = self._vao(P, prog, mesh)
        fbo.use()
        self.ctx.viewport = (0, 0, size, size)
        # the ball (sphere.vert's octagon) and a mesh shade only their own pixels: the rest of the
        # frame is what emitBackground writes there, cleared or copied in first
        if target is not None:
            # the image's background, and luminance and coverage 0 beside it (a clear colour per
            # attachment through the colour mask: a clear of another framebuffer costs llvmpipe
            # ~3 ms at 512 px)
            on, off = (True,) * 4, (False,) * 4
            fbo.color_mask = (on, off)
            fbo.clear(*BACKGROUND, 1.0, depth=1.0)
            fbo.color_mask = (off, on)
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            fbo.color_mask = (on, on)
        elif output == 0 or probe:
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        else:
            fbo.clear(*BACKGROUND, 1.0, depth=1.0)
        if backdrop is not None:  # the environment goes in behind the surface
            self.ctx.copy_framebuffer(fbo if target is None else target["display"], self._backdrop_cache[2])
            fbo.use()
        if is_mesh:
            self.ctx.enable(self.ctx.DEPTH_TEST)
        vao.render(vertices=count)
        self.ctx.disable(self.ctx.DEPTH_TEST)

    def _shadow_map(self, P, prog) -> None:
        """The key light's shadow map of the shadow scene (shaders/shadow.vert, shadow.frag: the
        distance to the nearest back face through each texel), drawn when the light or the map's
        size changes, bound for prog with the light's view-projection."""
        size = int(P["shadow_map_size"])
        light = tuple(float(c) for c in keyLight(P))
        vp = shadows.lightViewProjection(P).astype("f4")
        key = (light, size)
        cached = self._shadow
        if cached is None or cached[0] != key:
            if self._shadow_prog is None:
                self._shadow_prog = self.ctx.program(vertex_shader=source("shadow.vert"),
                                                     fragment_shader=source("shadow.frag"))
                data = _mesh("shadow_scene")
                self._shadow_vao = self.ctx.vertex_array(
                    self._shadow_prog, [(self.ctx.buffer(data.tobytes()), "3f 36x", "in_position")])
            if cached is not None and cached[1].size != (size, size):
                self.scratch_fbo().use()
                _release_framebuffer(cached[2])
                cached = None
            if cached is None:
                tex = self.ctx.texture((size, size), 1, dtype="f4")
                tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
                tex.repeat_x = tex.repeat_y = False
                fbo = self.ctx.framebuffer([tex], self.ctx.depth_renderbuffer((size, size)))
            else:
                tex, fbo = cached[1], cached[2]
            sp = self._shadow_prog
            sp["u_light_vp"].write(vp.T.tobytes())  # column-major
            sp["u_light_pos"].value = light
            fbo.use()
            self.ctx.viewport = (0, 0, size, size)
            fbo.clear(1e30, 0.0, 0.0, 0.0, depth=1.0)
            self.ctx.enable(self.ctx.DEPTH_TEST | self.ctx.CULL_FACE)
            self.ctx.cull_face = "front"
            self._shadow_vao.render()
            self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.CULL_FACE)
            self.ctx.cull_face = "back"
            self._shadow = (key, tex, fbo)
        names = self._reads[prog][1]
        if "u_light_vp" not in names:  # a view that reads no visibility (n_dot_l, a term)
            return
        self._shadow[1].use(UNITS["u_shadow_map"])
        prog["u_light_vp"].write(vp.T.tobytes())
        prog["u_shadow_light"].value = light
        prog["u_shadow_bias"].value = shadows.SHADOW_BIAS

    # what the top of the last frame is remembered by: a drag of any other parameter keeps it
    _GUESS_KEYS = ("view", "display", "log_scale", "shape", "lighting", "environment", "normal_map",
                   "material_maps")

    def _draw_auto(self, P, size: int, mode: int, mesh=None):
        """A grey or false-colour frame whose top is the frame's own, with the same lighting, mesh,
        normal map and environment at the frame's size: one pass (output 2) draws the image on the
        top this view had last time and writes each pixel's luminance and coverage beside it; the
        top is the nice_ceiling of the largest covered luminance (_peak_of). Where that differs
        from the one drawn with, numeric.frag redraws the image from the luminances (no second
        shading). No numpy reference is shaded. Returns the framebuffer of the image; the top is
        last_scale."""
        t = self._numeric_target(size, _is_mesh(P, mesh))
        key = (size, mesh is not None, self._brdf and self._brdf.digest) + tuple(P[k] for k in self._GUESS_KEYS)
        guess = self._scale_guess.get(key, 1.0)
        self._shade(P, size, t["frame"], False, 2, mode, guess, mesh, target=t)
        scale = nice_ceiling(self._peak_of(t))
        if scale != guess:
            self._numeric_pass(P, size, mode, scale, t)
        if len(self._scale_guess) > 64:
            self._scale_guess.clear()
        self._scale_guess[key] = self.last_scale = scale
        return t["display"]

    def _numeric_pass(self, P, size: int, mode: int, scale: float, t: dict) -> None:
        """The image of a numeric frame from its luminances and coverage (numeric.frag), on the top
        ``scale``: the pixels pixel.glsl writes at that top, over the same background."""
        backdrop = None
        if P["lighting"] != "point" and P["view"] == "full":
            backdrop = self._backdrop(P, size, display_variant(P, mode) if self.specialise else (), mode, scale)
        # the display mode, log scale and backdrop compiled in (llvmpipe pays for every branch of a
        # uniform choice); grey and false colour read no tone map or encoding: eight variants in all
        prog = self.program("numeric", False, display_variant(P, mode) if self.specialise else (),
                            (f"BACKDROP {int(backdrop is not None)}",))
        self._set_uniforms(prog, P, size, 1, mode, scale)
        t["value"].use(UNITS["u_value"])
        if backdrop is not None:
            backdrop.use(UNITS["u_backdrop"])
        t["display"].use()
        self.ctx.viewport = (0, 0, size, size)
        self._fullscreen(prog)

    def _peak_of(self, t: dict) -> float:
        """The largest luminance of the covered pixels of a numeric target (0 if none is covered),
        from the luminances the GPU wrote: those are 0 off the surface, so the largest float of
        the read-back is the peak (on llvmpipe reading 1 MiB back and taking its max costs a
        quarter of a reduction pass that samples it). Non-finite values are left out."""
        a = np.frombuffer(t["frame"].read(components=1, attachment=1, dtype="f4"), "f4")
        m = float(a.max(initial=0.0))
        if not np.isfinite(m):
            m = float(a[np.isfinite(a)].max(initial=0.0))
        return m

    def _fullscreen(self, prog):
        if prog not in self._empty_vaos:
            self._empty_vaos[prog] = self.ctx.vertex_array(prog, [])
        self._empty_vaos[prog].render(vertices=3)

    def peak(self, P: dict, size: int = 512, mesh=None, brdf: BrdfFile | None = None) -> float:
        """The largest luminance of the view over the covered pixels of a size x size frame of P,
        from the GPU (0 if nothing is covered)."""
        gl.checked(self.ctx)
        t = self._numeric_target(size, _is_mesh(P, mesh))
        with self.using_brdf(brdf, P):
            self._shade(P, size, t["frame"], False, 2, resolve_display(P), 1.0, mesh, target=t)
        out = self._peak_of(t)
        gl.checked(self.ctx)
        return out

    def auto_scale(self, P: dict, size: int = 512, mesh=None, brdf: BrdfFile | None = None) -> float:
        """The top of the numeric scale (grey, false colour) that a size x size frame of P shows:
        the declared scale_max, or for 0 the nice_ceiling of the frame's largest covered
        luminance (peak): right for every lighting, mesh and normal map."""
        if P["scale_max"] > 0:
            return float(P["scale_max"])
        return nice_ceiling(self.peak(P, size, mesh, brdf))

    # -- normal maps and image-based lighting ---------------------------------------------------
    def load_normal_map(self, image) -> None:
        """The map normal_map=image uses: a file path (any image Pillow reads) or a float array
        H x W x 3 of colours in 0..1 (row 0 at the top)."""
        img = load_image(image) if isinstance(image, (str, bytes)) or hasattr(image, "__fspath__") else image
        img = np.asarray(img, np.float32)
        if img.ndim != 3 or img.shape[2] < 3 or min(img.shape[:2]) < 1:
            raise RenderError(f"a normal map must be H x W x 3, not {img.shape}")
        old = self._normal_textures.pop("image", None)
        if old is not None:
            old.release()
        self._normal_textures["image"] = self._normal_texture(img[..., :3])

    def _normal_texture(self, rgb):
        n = decode_normals(rgb)
        tex = self.ctx.texture((n.shape[1], n.shape[0]), 3, n.tobytes(), dtype="f4")
        tex.build_mipmaps()
        tex.filter = (self.ctx.LINEAR_MIPMAP_LINEAR, self.ctx.LINEAR)
        return tex

    def normal_texture(self, kind: str):
        if kind not in self._normal_textures:
            if kind == "image":
                raise RenderError("normal_map=image needs an image: Renderer.load_normal_map(path)")
            self._normal_textures[kind] = self._normal_texture(normal_map(kind, NORMAL_MAP_SIZE))
        return self._normal_textures[kind]

    def material_textures(self):
        """The brick wall's maps as float textures (lecture.model.textures, NORMAL_MAP_SIZE): albedo (rgb,
        linear) and (roughness, metalness, 0); mipmapped, REPEAT, made once."""
        if getattr(self, "_material_textures", None) is None:
            out = []
            for img in material_textures():
                tex = self.ctx.texture((img.shape[1], img.shape[0]), 3, np.ascontiguousarray(img, "f4").tobytes(),
                                       dtype="f4")
                tex.build_mipmaps()
                tex.filter = (self.ctx.LINEAR_MIPMAP_LINEAR, self.ctx.LINEAR)
                out.append(tex)
            self._material_textures = tuple(out)
        return self._material_textures

    def load_environment(self, env) -> None:
        """The environment environment=file uses: a .hdr path (lecture.model.environment.load_environment) or an
        equirectangular float array (H, 2H, 3) of radiance."""
        img = load_environment(env) if isinstance(env, (str, bytes)) or hasattr(env, "__fspath__") else env
        self._env_file = np.ascontiguousarray(img, np.float32)
        for key in [k for k in self._environments if k[0] == "file"]:
            self._environments.pop(key).release()

    def environment(self, name: str, face_size: int | None = None, P: dict | None = None):
        """The split-sum inputs of an environment (lecture.model.environment.Environment), precomputed on this
        renderer's context on first use and cached. ``floor`` depends on P's key light and floor albedo."""
        face_size = face_size or environment.FACE_SIZE
        key = (name, face_size) + (_floor_key(P) if name == "floor" else ())
        if key not in self._environments:
            if name == "file":
                if self._env_file is None:
                    raise RenderError("environment=file needs a file: Renderer.load_environment(path)")
                equirect = self._env_file
            elif name == "floor":
                if P is None:
                    raise RenderError("environment=floor needs the parameters of its light and floor")
                equirect = environment.floor(64, keyLight(P), keyIntensity(P), P["floor_albedo"])
            else:
                equirect = environment.generated(name, max(64, 2 * face_size) if name == "sky" else 32)
            if len(self._environments) >= 4:
                self._environments.pop(next(iter(self._environments))).release()
            self._environments[key] = ibl.Environment(self.ctx, equirect, face_size, restore=self.scratch_fbo())
        return self._environments[key]

    def dfg_textures(self, g_model: str, k_mode: str, alpha_remap: bool):
        """The DFG table of a G (lecture.model.environment.dfg_tables) and its averages as float textures,
        uploaded once per distinct table: (table texture, averages texture, size)."""
        key = table_key(g_model, k_mode, alpha_remap)
        if key not in self._dfg:
            table, avg = dfg_tables(*key)
            size = table.shape[0]
            tex = self.ctx.texture((size, size), 2, np.ascontiguousarray(table).tobytes(), dtype="f4")
            tex_avg = self.ctx.texture((size, 1), 4, np.ascontiguousarray(avg).tobytes(), dtype="f4")
            for t in (tex, tex_avg):
                t.repeat_x = t.repeat_y = False
                t.filter = (self.ctx.LINEAR, self.ctx.LINEAR)
            self._dfg[key] = (tex, tex_avg, size)
        return self._dfg[key]

    def scratch_fbo(self):
        """A 1x1 framebuffer that is never released: what to bind before releasing others."""
        if self._scratch is None:
            self._scratch = self.ctx.framebuffer([self.ctx.renderbuffer((1, 1), 4)])
        return self._scratch

    def _set_uniforms(self, prog, P, size, output, mode, scale):
        """Every parameter's uniform of the same name, and the frame's own."""
        params, names = self._reads[prog]
        for name, p in params:
            prog[name].value = uniform_value(p, P[name])
        for name, value in (("display", mode), ("scale_max", scale), ("u_size", (size, size)),
                            ("u_pixel", (2.0 / size, 2.0 / size)), ("u_output", output), ("u_background", BACKGROUND)):
            if name in names:
                prog[name].value = value
        for name, light in (("u_key_light", keyLight), ("u_fill_light", fillLight), ("u_occluder", occluderCentre)):
            if name in names:
                prog[name].value = tuple(float(c) for c in light(P))
        # values of the frame derived from parameters: the key light's intensity (an illuminance in
        # lux gives it) and the display's exposure in stops (a camera's EV100 gives it)
        for name, value in (("light_intensity", keyIntensity(P)), ("exposure", exposureStops(P))):
            if name in names:
                prog[name].value = value
        if self._brdf is not None:
            for name, value in self._brdf.uniforms(P).items():
                if name in names:  # a parameter the BRDF never reads is dropped by the compiler
                    prog[name].value = value

    _BACKDROP_KEYS = ("environment", "env_rotation", "env_intensity", "exposure", "exposure_mode", "ev100", "tonemap",
                      "encoding", "log_scale")

    def _backdrop(self, P, size, spec, mode, scale):
        """The environment behind the ball (backdrop.frag), drawn when the environment or the
        display settings change, not per frame: dragging roughness costs nothing extra."""
        key = (size, mode, scale, id(self._env_file)) + tuple(P[k] for k in self._BACKDROP_KEYS) + \
            (_floor_key(P) if P["environment"] == "floor" else ())
        cached = getattr(self, "_backdrop_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        if cached is not None:
            cached[2].release()
            cached[1].release()
        tex = self.ctx.texture((size, size), 4)
        fbo = self.ctx.framebuffer([tex])
        prog = self.program("backdrop", False, spec)
        self._set_uniforms(prog, P, size, 1, mode, scale)
        self._bind_textures(P, prog)
        fbo.use()
        self.ctx.viewport = (0, 0, size, size)
        self._fullscreen(prog)
        self._backdrop_cache = (key, tex, fbo)
        return tex

    def _bind_textures(self, P, prog):
        """The textures the frame's program samples, on their units (set in program)."""
        prog_names = self._reads[prog][1]
        if P["normal_map"] != "off" and "u_normal_map" in prog_names:
            self.normal_texture(P["normal_map"]).use(UNITS["u_normal_map"])
        if P.get("material_maps", "off") != "off" and "u_albedo_map" in prog_names:
            albedo_tex, material_tex = self.material_textures()
            albedo_tex.use(UNITS["u_albedo_map"])
            material_tex.use(UNITS["u_material_map"])
        if (P["energy_compensation"] or P["diffuse_coupling"] == "albedo_scaled") and "u_dfg" in prog_names:
            tex, tex_avg, size = self.dfg_textures(P["g_model"], P["k_mode"], P["alpha_remap"])
            tex.use(UNITS["u_dfg"])
            tex_avg.use(UNITS["u_dfg_avg"])
            prog["u_dfg_size"].value = float(size)
        if P["lighting"] != "point" and not prog_names.isdisjoint(("u_env_lo", "u_env_sky", "u_env_src")):
            env = self.environment(P["environment"], P=P)
            lo, hi, mix = level_lod(P, env.n_levels)
            env.levels[int(lo)].use(UNITS["u_env_lo"])
            env.levels[int(hi)].use(UNITS["u_env_hi"])
            lut, lut_avg, lut_size = self.dfg_textures(P["g_model"], "ibl", P["alpha_remap"])  # k = alpha / 2
            lut.use(UNITS["u_brdf_lut"])
            if "u_lut_avg" in prog_names:
                lut_avg.use(UNITS["u_lut_avg"])
            env.levels[0].use(UNITS["u_env_sky"])  # level 0 is the environment itself: the backdrop
            a = np.radians(P["env_rotation"])
            for name, value in (("u_env_mix", mix), ("u_env_cs", (float(np.cos(a)), float(np.sin(a)))),
                                ("u_lut_size", float(lut_size))):
                if name in prog_names:  # a variant may not read one of them (the compiler drops it)
                    prog[name].value = value
            if "u_env_sh" in prog_names:
                prog["u_env_sh"].write(env.sh.astype("f4").tobytes())
            if "u_env_src" in prog_names:  # a user's BRDF, importance sampled (scene.glsl userIBL)
                env.source.use(UNITS["u_env_src"])
                prog["u_env_src_size"].value = float(env.face_size)

    def render(self, P: dict, size: int = 512, raw: bool = False, mesh=None, brdf: BrdfFile | None = None):
        """The display image (uint8, H x W x 4 RGBX, row 0 at the top) or, with raw=True, the linear
        float32 value of the view and the coverage (H x W x 4). P comes from params.validate. After
        a display image, last_scale is the top of its numeric scale (grey, false colour): the
        declared scale_max, or for 0 the frame's own (_draw_auto). ``brdf``: a BRDF of the user's
        (lecture.model.brdffile) as f_r, P validated by its declarations (BrdfFile.declared)."""
        gl.checked(self.ctx)
        fbo = self._fbo(size, "f4" if raw else "u8", _is_mesh(P, mesh))
        with self.using_brdf(brdf, P):
            fbo = self._draw(P, size, fbo, probe=False, output=0 if raw else 1, mesh=mesh)
        if raw:
            out = np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(size, size, 4)
        else:
            # RGBA reads back ~3x faster than RGB on Mesa; JPEG encodes RGBX directly
            out = np.frombuffer(fbo.read(components=4), np.uint8).reshape(size, size, 4)
        gl.checked(self.ctx)
        return out

    def probe(self, P: dict, size: int, x: int, y: int, mesh=None, brdf: BrdfFile | None = None) -> dict:
        """Everything the shader computed at pixel (x, y) (column, row from the top left), read back
        from float render targets. With a user's ``brdf`` its f_r and L_o (the lecture's terms are
        not evaluated)."""
        if not (0 <= x < size and 0 <= y < size):
            raise RenderError(f"--at {x},{y} is outside the {size}x{size} image: allowed 0 to {size - 1}")
        gl.checked(self.ctx)
        fbo = self._fbo(size, "probe", _is_mesh(P, mesh))
        fbo.scissor = (x, y, 1, 1)  # shade one pixel (moderngl keeps the scissor per framebuffer)
        try:
            with self.using_brdf(brdf, P):
                self._draw(P, size, fbo, probe=True, output=0, mesh=mesh, scale=1.0)
        finally:
            fbo.scissor = None
        vals = {name: np.frombuffer(fbo.read(viewport=(x, y, 1, 1), components=4, attachment=i, dtype="f4"),
                                    "f4").astype(float)
                for i, name in enumerate(PROBE_TARGETS)}
        gl.checked(self.ctx)
        cov = vals["n"][3]
        out = {"pixel": [x, y], "size": size, "on_surface": bool(cov > 0), "coverage": float(cov)}
        if cov <= 0:
            out["message"] = f"pixel {x},{y} is off the {'ball' if P['shape'] == 'sphere' else 'mesh'}"
            return out
        v3 = lambda a: [float(c) for c in a[:3]]  # noqa: E731
        out.update({
            "alpha": vals["fr"][3], "k": vals["Lo"][3], "g_model": P["g_model"],
            "diffuse_coupling": P["diffuse_coupling"], "energy_compensation": bool(P["energy_compensation"]),
            "n": v3(vals["n"]), "v": v3(vals["v"]), "l": v3(vals["l"]), "h": v3(vals["h"]),
            "NoL": vals["l"][3], "NoV": vals["v"][3], "NoH": vals["h"][3], "HoV": vals["F"][3],
            "D": vals["DG"][0], "G": vals["DG"][1], "G1_l": vals["DG"][2], "G1_v": vals["DG"][3],
            "F": v3(vals["F"]), "f_r": v3(vals["fr"]), "L_o": v3(vals["Lo"]),
        })
        if brdf is not None:
            for k in ("alpha", "k", "g_model", "diffuse_coupling", "energy_compensation", "D", "G", "G1_l", "G1_v",
                      "F"):
                out.pop(k)
            out["brdf"] = brdf.name
        return {k: (float(v) if isinstance(v, (np.floating, float)) else v) for k, v in out.items()}
