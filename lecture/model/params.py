"""Parameter declarations: one per parameter, driving the slider, the validation and the uniform.

Every parameter's ``name`` is also the name of the GLSL uniform it sets (see shaders/scene.glsl)
and of the keyword the numpy mirror (lecture/model/scene.py) takes. A slide's front matter can narrow a
parameter (label, min, max, step, default, help) but never widen it beyond what is declared here,
so the server's validation and the CLI's are the same code.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from lecture.model.brdf import alphaFromRoughness

VIEWS = ("full", "D", "G1_l", "G1_v", "G", "F", "specular", "diffuse", "normal", "tangent_normal", "n_dot_l", "kd")
VIEW_HELP = {
    "full": "L_o: f_r * L_i * (n.l), summed over the lights, the deck's reflectance equation",
    "D": "Trowbridge-Reitz GGX normal distribution D(h)",
    "G1_l": "masking G1 towards the light (Schlick-GGX or Smith's exact, as g_model says)",
    "G1_v": "masking G1 towards the viewer (Schlick-GGX or Smith's exact, as g_model says)",
    "G": "Smith's G of g_model: G1(n.v) G1(n.l) (separable) or height-correlated",
    "F": "Fresnel-Schlick F(h.v)",
    "specular": "Cook-Torrance specular D F G / (4 (n.v)(n.l)) (zero where n.l <= 0)",
    "diffuse": "Lambert diffuse k_d albedo / pi, k_d as diffuse_coupling says (default (1 - F)(1 - metalness))",
    "normal": "the shading normal n as colour, n * 0.5 + 0.5 (the perturbed normal when a normal map is on)",
    "tangent_normal": "the normal map's tangent-space normal n_t (after strength) as colour, n_t * 0.5 + 0.5",
    "n_dot_l": "the cosine factor max(n.l, 0) of the reflectance equation, towards the key light",
    "kd": "k_d, the diffuse weight diffuse_coupling gives (what the specular leaves for the diffuse; 1 - F by default)",
}


class ParamError(ValueError):
    """A parameter value that is not allowed; the message names it and its allowed range."""


@dataclass(frozen=True)
class Param:
    name: str
    kind: str  # "float" | "color" | "choice" | "bool"
    default: Any
    label: str = ""
    min: float | None = None
    max: float | None = None
    step: float | None = None
    unit: str = ""
    help: str = ""
    options: tuple[str, ...] = ()

    def allowed(self) -> str:
        if self.kind == "float":
            return f"a number from {_fmt(self.min)} to {_fmt(self.max)}"
        if self.kind == "color":
            return f"three numbers r,g,b each from {_fmt(self.min)} to {_fmt(self.max)}"
        if self.kind == "choice":
            return "one of " + ", ".join(self.options)
        return "true or false"

    def check(self, value: Any) -> Any:
        """Return the value in canonical form or raise ParamError naming the parameter."""
        bad = lambda why: ParamError(f"{self.name}={_show(value)} {why}: allowed {self.allowed()}")  # noqa: E731
        if self.kind == "float":
            x = _number(value)
            if x is None:
                raise bad("is not a number")
            if not math.isfinite(x):
                raise bad("is not finite")
            if not (self.min <= x <= self.max):
                raise bad("is out of range")
            return x
        if self.kind == "color":
            parts = value.split(",") if isinstance(value, str) else value
            if not isinstance(parts, (list, tuple)) or len(parts) != 3:
                raise bad("is not three numbers")
            xs = [_number(p) for p in parts]
            if any(x is None for x in xs):
                raise bad("is not three numbers")
            if not all(math.isfinite(x) for x in xs):
                raise bad("is not finite")
            if not all(self.min <= x <= self.max for x in xs):
                raise bad("is out of range")
            return tuple(xs)
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.options:
                raise bad("is not a known option")
            return value
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "on", "yes", "false", "0", "off", "no"):
            return value.lower() in ("true", "1", "on", "yes")
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        raise bad("is not a boolean")

    def public(self) -> dict:
        """The declaration as the page sees it (slider generation)."""
        d = {"name": self.name, "kind": self.kind, "label": self.label or self.name,
             "default": list(self.default) if self.kind == "color" else self.default,
             "unit": self.unit, "help": self.help}
        if self.kind in ("float", "color"):
            d.update(min=self.min, max=self.max, step=self.step)
        if self.kind == "choice":
            d["options"] = list(self.options)
        return d

    def narrowed(self, **over: Any) -> "Param":
        """A copy with a slide's overrides, which must stay inside this declaration."""
        unknown = set(over) - {"label", "min", "max", "step", "default", "unit", "help", "options"}
        if unknown:
            raise ParamError(f"{self.name}: unknown field(s) {', '.join(sorted(unknown))}")
        p = replace(self, **{k: (tuple(v) if k in ("options", "default") and isinstance(v, list) else v)
                             for k, v in over.items()})
        if self.kind in ("float", "color"):
            for side in ("min", "max"):
                x = _number(getattr(p, side))
                if x is None or not (self.min <= x <= self.max):
                    raise ParamError(f"{self.name}: {side}={_show(getattr(p, side))} is outside "
                                     f"{_fmt(self.min)} to {_fmt(self.max)}")
            if p.min > p.max:
                raise ParamError(f"{self.name}: min {p.min} is above max {p.max}")
        if self.kind == "choice" and not set(p.options) <= set(self.options):
            raise ParamError(f"{self.name}: options must be among {', '.join(self.options)}")
        object.__setattr__(p, "default", p.check(p.default))
        return p


def _number(v: Any) -> float | None:
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        try:
            return float(v.strip())
        except ValueError:
            return None
    return None


def _fmt(x: float | None) -> str:
    return f"{x:g}"


def _show(v: Any) -> str:
    s = repr(v) if not isinstance(v, str) else v
    return s if len(s) <= 40 else s[:37] + "..."


def _p(name, kind, default, **kw) -> Param:
    return Param(name=name, kind=kind, default=default, **kw)


# Perceptual roughness below this is clamped (Filament's MIN_PERCEPTUAL_ROUGHNESS for highp
# floats): alpha = 0.045^2 ~ 0.002 keeps D finite in float32, and the peak stays below ~8e4.
MIN_ROUGHNESS = 0.045

PARAMS: dict[str, Param] = {p.name: p for p in [
    _p("roughness", "float", 0.5, label="Roughness", min=0.0, max=1.0, step=0.01,
       help=f"Perceptual roughness; values below {MIN_ROUGHNESS} are clamped to it."),
    _p("metalness", "float", 0.0, label="Metalness", min=0.0, max=1.0, step=0.01,
       help="0 = dielectric (F0 from f0_dielectric, albedo is diffuse), 1 = metal (F0 = albedo, no diffuse)."),
    _p("albedo", "color", (0.8, 0.3, 0.2), label="Albedo", min=0.0, max=1.0, step=0.01,
       help="Linear base colour: diffuse albedo for dielectrics, F0 for metals."),
    _p("f0_dielectric", "float", 0.04, label="Dielectric F0", min=0.0, max=0.2, step=0.005,
       help="F0 of the non-metal part; 0.04 is the usual constant (a refractive index eta = 1.5: "
            "((eta - 1) / (eta + 1))^2)."),
    _p("alpha_remap", "bool", True, label="alpha = roughness^2",
       help="On: alpha = roughness^2 (Burley 2012, UE4, Filament). Off: the deck's formula taken literally, alpha = "
            "roughness."),
    _p("k_mode", "choice", "direct", label="k for G1", options=("direct", "ibl"),
       help="direct: k = (roughness + 1)^2 / 8 (Karis 2013, point lights); ibl: k = alpha / 2."),
    _p("g_model", "choice", "schlick_ggx", label="G model",
       options=("schlick_ggx", "smith_separable", "smith_correlated"),
       help="schlick_ggx: Schlick's approximation G1 = n.x / (n.x (1 - k) + k) with k from k_mode "
            "(Karis 2013), the deck's; smith_separable: Smith's exact G1 for GGX, 2 n.x / (n.x + "
            "sqrt(alpha^2 + (1 - alpha^2)(n.x)^2)), G = G1(l) G1(v); smith_correlated: the "
            "height-correlated G = 1 / (1 + Lambda(v) + Lambda(l)) (Heitz 2014; Filament's "
            "V_SmithGGXCorrelated), always >= the separable. The exact forms use alpha, not k."),
    _p("diffuse_coupling", "choice", "one_minus_f", label="Diffuse coupling",
       options=("none", "one_minus_f", "albedo_scaled"),
       help="How much light the diffuse gets after the specular. none: k_d = 1 - metalness (UE4's "
            "Lambert; a white dielectric returns a little more than 1); one_minus_f: k_d = "
            "(1 - F(h.v))(1 - metalness), LearnOpenGL's heuristic (F(h.v) belongs to the facets "
            "that mirror l into v, not to all the light entering the surface); albedo_scaled: "
            "k_d = (1 - E(l))(1 - E(v)) / (1 - E_avg) (1 - metalness), E the specular's directional "
            "albedo (Kelemen and Szirmay-Kalos 2001; Kulla and Conty 2017): reciprocal, and a white "
            "surface returns exactly 1. Image-based lighting uses 1 - (F0 A + B) except for none."),
    _p("energy_compensation", "bool", False, label="Energy compensation",
       help="Multiple scattering, approximated: the specular scaled by 1 + F0 (1 / E_ss - 1), E_ss the "
            "single-scattering albedo with F = 1 from the DFG table of the chosen G, Filament's form "
            "(Filament documentation, section 4.7.2) of Kulla and Conty 2017's idea; Fdez-Aguera 2019's "
            "factor has F_avg where this has F0. A white metal then returns all the light at every "
            "roughness; off, single scattering loses up to 69% (roughness 1, n.v = 1)."),
    _p("compensation_model", "choice", "filament", label="Compensation", options=("filament", "kulla_conty"),
       help="What energy compensation adds, when it is on. filament: the specular scaled by 1 + F0 (1 / E_ss - 1) "
            "(Filament's form): the light of further bounces gets F0's colour once. kulla_conty: Kulla and "
            "Conty 2017's multiple-scattering lobe f_ms = (1 - E(l))(1 - E(v)) / (pi (1 - E_avg)) times its "
            "colour F_ms = F_avg^2 E_avg / (1 - F_avg (1 - E_avg)), F_avg = F0 + (1 - F0) / 21 (Schlick's F "
            "averaged): each bounce filters again, so a coloured metal's rough lobe is more saturated. Both "
            "return all the light of a white metal. Under the environment the lobe is lit by the irradiance "
            "(Fdez-Aguera 2019's approximation)."),
    _p("fresnel_model", "choice", "schlick", label="Metal Fresnel", options=("schlick", "f82_tint", "conductor"),
       help="The metal part's F(h.v): schlick: Schlick 1994 from the RGB F0 (the albedo), the deck's; "
            "f82_tint: Schlick's curve bent to f82_tint times itself at cos = 1/7, about 82 degrees "
            "(Hoffman 2019; Kutz et al. 2021, OpenPBR); conductor: the exact Fresnel equations of the "
            "complex index conductor_eta + i conductor_kappa per channel (pbrt-v4, section 9.3). The "
            "dielectric part stays Schlick's from f0_dielectric; the split sum and the energy "
            "compensation keep Schlick's F0 A + B."),
    _p("f82_tint", "color", (1.0, 1.0, 1.0), label="F82 tint", min=0.0, max=2.0, step=0.001,
       help="F82-tint's tint: the metal's F at cos = 1/7 over Schlick's there (1, 1, 1: Schlick's curve)."),
    _p("conductor_eta", "color", (1.5, 1.0, 0.6), label="Conductor eta", min=0.01, max=5.0, step=0.001,
       help="The real part eta of the metal's complex refractive index, per channel (fresnel_model conductor)."),
    _p("conductor_kappa", "color", (7.6, 6.5, 5.3), label="Conductor kappa", min=0.0, max=20.0, step=0.001,
       help="The extinction coefficient kappa of the metal's complex refractive index, per channel."),
    _p("light_theta", "float", 45.0, label="Light angle from view", min=0.0, max=180.0, step=1.0, unit="deg",
       help="Angle between the light and the viewing direction: 0 = behind the camera, 90 = side, 180 = behind the "
            "ball."),
    _p("light_phi", "float", 45.0, label="Light azimuth", min=-180.0, max=180.0, step=1.0, unit="deg",
       help="Rotation of the light around the view axis: 0 = from the right, 90 = from above."),
    _p("light_distance", "float", 5.0, label="Light distance", min=1.5, max=20.0, step=0.1, unit="radii",
       help="Distance of the point light from the centre of the ball, in ball radii."),
    _p("light_intensity", "float", 60.0, label="Light intensity", min=0.0, max=500.0, step=1.0,
       help="Radiant intensity I (W/sr); I / |p - position|^2 is the irradiance at p on a surface facing the light "
            "(the deck calls it L_i), not a radiance."),
    _p("illuminance", "float", 0.0, label="Illuminance", min=0.0, max=120000.0, step=10.0, unit="lx",
       help="0: the light is light_intensity's. Above 0, the key light in photometric units: its intensity "
            "I = E d^2 (cd) gives the illuminance E (lux) at the ball's centre, d the light distance (a radius "
            "of 1 m), and the frame's values are luminances in cd/m^2."),
    _p("occluder", "bool", False, label="Occluder",
       help="A sphere between the key light and the ball (not drawn: the camera looks past it), which "
            "shadows the ball: the light's L_i is multiplied by the visibility V(p, l), 1 where the segment "
            "from p to the light misses it, 0 where it hits (exact for a point light; the environment is not "
            "shadowed)."),
    _p("occluder_radius", "float", 0.4, label="Occluder radius", min=0.05, max=1.5, step=0.01, unit="radii",
       help="The occluding sphere's radius, in ball radii."),
    _p("occluder_offset", "float", 0.3, label="Occluder offset", min=-1.5, max=1.5, step=0.01, unit="radii",
       help="How far the occluder sits beside the line from the ball's centre to the light (halfway along "
            "it from the ball's surface), in ball radii: 0 centres its shadow on the point facing the light."),
    _p("fill_theta", "float", 70.0, label="Fill light angle", min=0.0, max=180.0, step=1.0, unit="deg",
       help="Second point light: angle from the view direction."),
    _p("fill_phi", "float", -150.0, label="Fill light azimuth", min=-180.0, max=180.0, step=1.0, unit="deg",
       help="Second point light: rotation around the view axis."),
    _p("fill_distance", "float", 5.0, label="Fill light distance", min=1.5, max=20.0, step=0.1, unit="radii",
       help="Second point light: distance from the centre of the ball."),
    _p("fill_intensity", "float", 0.0, label="Fill light intensity", min=0.0, max=500.0, step=1.0,
       help="Second point light: intensity (0 = off). L_o sums over both lights."),
    _p("shape", "choice", "sphere", label="Shape", options=("sphere", "icosphere", "torus", "shadow_scene"),
       help="sphere: the analytic ball, exact per pixel; icosphere, torus: trimesh meshes, rasterised; "
            "shadow_scene: a ball on a ground slab beside a box (trimesh meshes), shadowed by a shadow map."),
    _p("shadow_map", "bool", True, label="Shadow map",
       help="shadow_scene: the key light's visibility V(p, l) from a shadow map (Williams 1978): the scene's "
            "distance from the light rendered once from the light, and a point is in shadow where it lies "
            "further than that; off: V = 1 (the reflectance equation without visibility)."),
    _p("shadow_map_size", "choice", "1024", label="Shadow map texels", options=("64", "256", "1024"),
       help="The shadow map's width and height in texels: fewer texels, blockier shadow edges (each texel "
            "covers more of the scene)."),
    _p("view", "choice", "full", label="Term", options=VIEWS,
       help="Which term to show: " + "; ".join(f"{k}: {v}" for k, v in VIEW_HELP.items())),
    _p("display", "choice", "auto", label="Display", options=("auto", "color", "grey", "false"),
       help="color: exposure, tone map and encoding; grey / false: the value on a numeric scale; auto: color for "
            "full, false colour for a term."),
    _p("scale_max", "float", 0.0, label="Scale max", min=0.0, max=1e5, step=0.01,
       help="Value at the top of the grey / false-colour scale; 0 = automatic (the largest value in the frame)."),
    _p("log_scale", "bool", False, label="Log scale",
       help="Grey / false colour on a log10 scale spanning three decades below the scale max."),
    _p("exposure", "float", 0.0, label="Exposure", min=-10.0, max=10.0, step=0.1, unit="EV",
       help="Multiply radiance by 2^exposure before tone mapping."),
    _p("exposure_mode", "choice", "stops", label="Exposure from", options=("stops", "camera"),
       help="stops: radiance times 2^exposure; camera: a camera's exposure at ISO 100, H = 1 / (1.2 2^EV100) "
            "(Lagarde and de Rousiers 2014, the saturation-based sensitivity: 1.2 = 78 / (0.65 x 100)), so the "
            "luminance 1.2 2^EV100 is the brightest that does not clip."),
    _p("ev100", "float", 15.0, label="EV100", min=-2.0, max=18.0, step=0.1,
       help="The camera's exposure value at ISO 100, log2(N^2 / t) for aperture N and shutter time t (s): about "
            "15 in sunlight (the sunny 16 rule: f/16 at 1/100 s), 7 to 9 indoors."),
    _p("tonemap", "choice", "aces", label="Tone map", options=("none", "reinhard", "aces", "neutral"),
       help="none: clip at 1; reinhard: x / (1 + x); aces: Narkowicz 2015 fit of ACES; neutral: Khronos PBR Neutral."),
    _p("encoding", "choice", "srgb", label="Encoding", options=("none", "gamma22", "srgb"),
       help="none: linear values sent to the display (too dark); gamma22: x^(1/2.2); srgb: the exact IEC 61966-2-1 "
            "curve."),
    # --- normal maps and image-based lighting ---
    _p("normal_map", "choice", "off", label="Normal map", options=("off", "bricks", "bumps", "noise", "image"),
       help="A tangent-space normal map perturbing the shading normal only (not the geometry, not the "
            "silhouette): bricks, bumps, noise are generated (lecture.model.textures); image: the file loaded "
            "with Renderer.load_normal_map."),
    _p("material_maps", "choice", "off", label="Material maps",
       options=("off", "albedo", "roughness", "metalness", "all"),
       help="The brick wall's generated maps (lecture.model.textures) applied to the ball: albedo, roughness "
            "or metalness read per pixel instead of its slider, or all three (a textured material), at "
            "the normal map's tiling. Image-based lighting keeps its prefiltered reflection at the "
            "roughness slider's value (the chain is chosen per frame)."),
    _p("specular_aa", "choice", "mipmap", label="Normal map filtering", options=("mipmap", "none", "toksvig"),
       help="How a minified normal map is read. mipmap: the map's mip levels, whose averaged normals are "
            "renormalised (smooth, but a distant bumpy surface shines like a smooth one); none: level 0 only "
            "(each pixel picks one texel's normal: sparkles that flicker as anything moves, aliasing); toksvig: "
            "the mip levels, with the spread of the normals a texel averages added to the roughness (Toksvig "
            "2005): alpha'^2 = alpha^2 + 2 s^2 (1 - |N_a|) / |N_a|, |N_a| the averaged normal's length, s the "
            "normal strength."),
    _p("normal_strength", "float", 1.0, label="Normal strength", min=0.0, max=2.0, step=0.01,
       help="Scales the map's tangential part (n_t.xy) before renormalising; 0 = flat, 1 = as stored."),
    _p("normal_tiling", "float", 4.0, label="Normal tiling", min=1.0, max=16.0, step=1.0,
       help="Repeats of the map across the surface (the sphere's equirectangular u gets twice as many, "
            "so tiles stay square at the equator)."),
    _p("lighting", "choice", "point", label="Lighting", options=("point", "ibl", "both"),
       help="point: the point lights; ibl: the environment (split sum, Karis 2013); both: their sum."),
    _p("environment", "choice", "sky", label="Environment", options=("sky", "furnace", "file", "floor"),
       help="sky: generated sky, sun and ground; furnace: uniform white (radiance 1), where a perfect "
            "reflector would vanish; file: the .hdr loaded with Renderer.load_environment; floor: a "
            "Lambertian floor of floor_albedo under the ball, lit by the key light, and nothing else: the "
            "light of one bounce (lecture.model.environment.floor)."),
    _p("floor_albedo", "color", (0.8, 0.12, 0.08), label="Floor albedo", min=0.0, max=1.0, step=0.01,
       help="The floor's diffuse albedo (environment floor): the colour its bounce gives the ball."),
    _p("env_rotation", "float", 0.0, label="Environment rotation", min=-180.0, max=180.0, step=1.0, unit="deg",
       help="Rotation of the environment about the vertical axis."),
    _p("env_intensity", "float", 1.0, label="Environment intensity", min=0.0, max=4.0, step=0.01,
       help="Multiplies the environment's radiance."),
    # --- other shaders' conventions, for A/B comparisons (lecture/lab/ab.py) ---
    _p("normal_green", "choice", "+y", label="Normal map green", options=("+y", "-y"),
       help="What the normal map's green channel means: +y = up, towards the texture's top (OpenGL, "
            "glTF, Blender, LearnOpenGL); -y = down (DirectX, Unreal): the shader flips n_t.y. The "
            "generated maps are stored +y, so -y shows a map read with the other convention: every "
            "bump lit from the wrong side vertically."),
    _p("roughness_clamp", "bool", True, label="Clamp roughness",
       help=f"On: perceptual roughness below {MIN_ROUGHNESS} is clamped to it (Filament), so D stays "
            "finite. Off: used as given, as LearnOpenGL's PBR chapter does: at roughness 0 the "
            "highlight vanishes (D = 0 everywhere but the exact mirror direction)."),
    _p("spec_denominator", "choice", "clamp_nv", label="Specular denominator",
       options=("clamp_nv", "plus_epsilon"),
       help="clamp_nv: D F G / (4 max(n.v, 1e-4) (n.l)), zero where n.l <= 0 (this lecture, as "
            "Filament clamps n.v); plus_epsilon: D F G / (4 max(n.v, 0) max(n.l, 0) + 0.0001) "
            "(LearnOpenGL), which dims the specular wherever 4 (n.v)(n.l) is not large against 1e-4."),
    _p("ambient", "float", 0.0, label="Ambient", min=0.0, max=1.0, step=0.01,
       help="A constant ambient ambient * albedo added to L_o (LearnOpenGL's vec3(0.03) * albedo * ao "
            "with ao = 1): a heuristic stand-in for the missing indirect light, not physically based; "
            "0 = none."),
]}


def declared(overrides: dict[str, dict] | None = None) -> dict[str, Param]:
    """The catalogue with a slide's narrowed declarations applied."""
    out = dict(PARAMS)
    for name, over in (overrides or {}).items():
        if name not in PARAMS:
            raise ParamError(f"unknown parameter {name!r}: known are {', '.join(PARAMS)}")
        out[name] = PARAMS[name].narrowed(**(over or {}))
    return out


def validate(values: dict[str, Any], decl: dict[str, Param] | None = None) -> dict[str, Any]:
    """Every parameter in effect: the defaults of ``decl`` overridden by checked ``values``."""
    decl = decl or PARAMS
    if not isinstance(values, dict):
        raise ParamError("params must be an object of name: value")
    unknown = [k for k in values if k not in decl]
    if unknown:
        raise ParamError(f"unknown parameter {unknown[0]!r}: known are {', '.join(decl)}")
    out = {name: p.default for name, p in decl.items()}
    for name, v in values.items():
        out[name] = decl[name].check(v)
    return out


def parse_sets(pairs: list[str], flag: str = "--set") -> dict[str, str]:
    """CLI ``--set name=value`` pairs into a dict (values are checked by :func:`validate`)."""
    out = {}
    for s in pairs:
        if "=" not in s:
            raise ParamError(f"{flag} {s!r} is not name=value")
        k, v = s.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def alpha_of(params: dict) -> float:
    """alpha as the shader computes it (lecture.model.brdf.alphaFromRoughness)."""
    return float(alphaFromRoughness(params["roughness"], params["alpha_remap"], params.get("roughness_clamp", True)))


def uniform_value(p: Param, v: Any):
    """The value a uniform of this parameter receives: choices as their index, bools as 0/1."""
    if p.kind == "choice":
        return PARAMS[p.name].options.index(v)
    if p.kind == "bool":
        return int(bool(v))
    return v

