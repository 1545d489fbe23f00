// scene.glsl: the demo scene. Uniform names are the parameter names of lecture/model/params.py;
// lecture/model/scene.py mirrors every function here.
#include "brdf.glsl"

uniform float roughness;
uniform float metalness;
uniform vec3 albedo;
uniform float f0_dielectric;
// The conventions and features (every choice and switch of lecture/model/params.py) are compiled in:
// lecture.gpu.render builds one program variant per combination a frame uses, on first use, with
// SPECIALISE and a define per choice (its parameter's name in capitals, its value the option's
// index), so each pixel evaluates only the path its frame shows; llvmpipe evaluates both sides of
// every branch on a uniform. Without SPECIALISE (the probe's program) they are uniforms of the
// parameter's own name. Continuous values stay uniforms.
#ifdef SPECIALISE
const bool alpha_remap = ALPHA_REMAP == 1;
const int k_mode = K_MODE;                      // 0 direct, 1 ibl
const int g_model = G_MODEL;                    // 0 schlick_ggx, 1 smith_separable, 2 smith_correlated
const int diffuse_coupling = DIFFUSE_COUPLING;  // 0 none, 1 one_minus_f, 2 albedo_scaled
const bool energy_compensation = ENERGY_COMPENSATION == 1;
const bool roughness_clamp = ROUGHNESS_CLAMP == 1;
const int spec_denominator = SPEC_DENOMINATOR;  // 0 clamp_nv (this lecture), 1 plus_epsilon (LearnOpenGL)
const bool occluder = OCCLUDER == 1;
#else
uniform bool occluder;
uniform bool alpha_remap;
uniform int k_mode;
uniform int g_model;
uniform int diffuse_coupling;
uniform bool energy_compensation;
uniform bool roughness_clamp;  // other shaders' conventions (lecture/lab/ab.py), see lecture/model/params.py
uniform int spec_denominator;
#endif
// The point lights' DFG table for the chosen G (lecture.model.environment.dfg_table; rows: sqrt(alpha) 0..1,
// columns: n.v 0..1; (A, B)) and its per-row averages 2 int (A, B, A c, B c) mu dmu, c = 1 / E_ss - 1
// (lecture.model.environment.dfg_average; a size x 1 texture).
uniform sampler2D u_dfg;
uniform sampler2D u_dfg_avg;
uniform float u_dfg_size;
// The lights' positions, lightPosition(theta, phi, distance) of lecture.model.scene (keyLight and
// fillLight there) for light_theta, light_phi, light_distance and fill_theta, fill_phi,
// fill_distance: computed once per frame by lecture.gpu.render, not per pixel (their sines and
// cosines were a tenth of a frame on llvmpipe).
uniform vec3 u_key_light;
uniform vec3 u_fill_light;
uniform vec3 u_occluder;       // the occluder's centre (lecture.model.scene.occluderCentre, once per frame)
uniform float occluder_radius;
uniform float light_intensity;
uniform float fill_intensity;
uniform float ambient;         // LearnOpenGL's constant ambient * albedo (a heuristic; 0 = none)
uniform int compensation_model;  // energy compensation: 0 filament (a scale), 1 kulla_conty (a lobe f_ms F_ms)
uniform int fresnel_model;     // the metal's F: 0 schlick (from the RGB F0), 1 f82_tint, 2 conductor
uniform vec3 f82_tint;         // F82-tint's tint at mu = 1/7 (1: Schlick's curve)
uniform vec3 conductor_eta;    // the metal's complex refractive index eta + i kappa, per channel
uniform vec3 conductor_kappa;
#ifdef SPECIALISE
const int view = VIEW;       // index into lecture.model.params.VIEWS
const bool HAS_FILL = FILL == 1;  // a fill light shines (fill_intensity > 0) on the point-lit full view
#else
const bool HAS_FILL = true;
uniform int view;
#endif

// The camera looks down -z (orthographic), so v = +z everywhere; the ball is the unit sphere.
const vec3 VIEW_DIR = vec3(0.0, 0.0, 1.0);

// --- material maps: the generated brick-wall material (lecture.model.textures) on the ball ---
// material_maps (0 off, 1 albedo, 2 roughness, 3 metalness, 4 all) replaces the uniforms albedo,
// roughness and metalness by the maps' texels at the surface point: materialAt(uv) sets the
// material of this pixel, and from here on the names albedo, roughness and metalness mean it (the
// defines below), so every function that follows shades the textured material unchanged. Each
// entry point calls materialAt before shading (sphere.frag, mesh.frag). Mirrored by
// lecture.model.scene.materialAt. The maps: u_albedo_map rgb = linear albedo; u_material_map r =
// perceptual roughness, g = metalness (both data, linear); mipmapped, REPEAT.
#ifdef SPECIALISE
const int material_maps = MATERIAL_MAPS;
#else
uniform int material_maps;
#endif
uniform sampler2D u_albedo_map;
uniform sampler2D u_material_map;
vec3 materialAlbedo;
float materialRoughness;
float materialMetalness;
void materialAt(vec2 uv) {
    materialAlbedo = albedo;
    materialRoughness = roughness;
    materialMetalness = metalness;
    if (material_maps != 0) {  // sampled together, in uniform control flow (mip levels need it)
        vec3 a = texture(u_albedo_map, uv).rgb;
        vec2 rm = texture(u_material_map, uv).rg;
        if (material_maps == 1 || material_maps == 4) materialAlbedo = a;
        if (material_maps == 2 || material_maps == 4) materialRoughness = rm.r;
        if (material_maps == 3 || material_maps == 4) materialMetalness = rm.g;
    }
}
#define albedo materialAlbedo
#define roughness materialRoughness
#define metalness materialMetalness

// h = (l + v) / |l + v|; where l = -v there is no half vector and n stands in.
vec3 halfVector(vec3 l, vec3 v, vec3 n) {
    vec3 s = l + v;
    float len2 = dot(s, s);
    return len2 > 1e-12 ? s * inversesqrt(len2) : n;
}

// (A, B) of the point lights' table at (clamp(n.x, 0, 1), roughness); texel centres hold i / (size - 1).
vec2 dfgLUT(float NoX, float rough) {
    vec2 uv = vec2(clamp(NoX, 0.0, 1.0), rough) * ((u_dfg_size - 1.0) / u_dfg_size) + 0.5 / u_dfg_size;
    return textureLod(u_dfg, uv, 0.0).rg;
}

vec4 dfgAverage(float rough) {
    return textureLod(u_dfg_avg, vec2(rough * ((u_dfg_size - 1.0) / u_dfg_size) + 0.5 / u_dfg_size, 0.5), 0.0);
}

// k_d of the chosen diffuse_coupling: none (UE4), 1 - F(h.v) (LearnOpenGL's heuristic), or the
// albedo-scaled (1 - E(l))(1 - E(v)) / (1 - E_avg) (Kelemen and Szirmay-Kalos 2001; Kulla and
// Conty 2017), E the specular lobe's own albedo (compensated when energy_compensation is on).
vec3 diffuseWeight(vec3 F, vec3 F0, float NoL, vec2 ABv, float rough) {
    if (diffuse_coupling == 0) return kd_None(metalness);
    if (diffuse_coupling == 1) return kd_Metalness(F, metalness);
    vec2 ABl = dfgLUT(NoL, rough);
    vec3 E_v = SpecularAlbedo(F0, ABv), E_l = SpecularAlbedo(F0, ABl);
    vec4 a = dfgAverage(rough);
    vec3 E_avg = F0 * a.x + a.y;
    if (energy_compensation && compensation_model == 0) {
        E_v *= EnergyCompensation(F0, ABv.x + ABv.y);
        E_l *= EnergyCompensation(F0, ABl.x + ABl.y);
        E_avg += F0 * F0 * a.z + F0 * a.w;
    } else if (energy_compensation) {  // plus the lobe f_ms F_ms, whose albedo is (1 - E(x)) F_ms
        vec3 Fms = F_ms(F_avgSchlick(F0), a.x + a.y);
        E_v += (1.0 - (ABv.x + ABv.y)) * Fms;
        E_l += (1.0 - (ABl.x + ABl.y)) * Fms;
        E_avg += (1.0 - (a.x + a.y)) * Fms;
    }
    return kd_AlbedoScaled(E_l, E_v, E_avg, metalness);
}

// The specular with the energy compensation of compensation_model: Filament's scale of the lobe, or
// Kulla and Conty's multiple-scattering lobe f_ms F_ms added where l and v are above the horizon.
vec3 compensatedSpecular(vec3 specular, vec3 F0, float NoL, float NoV, vec2 ABv, float rough) {
    if (compensation_model == 0) return specular * EnergyCompensation(F0, ABv.x + ABv.y);
    if (NoL <= 0.0 || NoV <= 0.0) return specular;
    vec2 ABl = dfgLUT(NoL, rough);
    vec4 a = dfgAverage(rough);
    return specular + f_ms(ABl.x + ABl.y, ABv.x + ABv.y, a.x + a.y) * F_ms(F_avgSchlick(F0), a.x + a.y);
}

// F of fresnel_model: Schlick's from F0 (the deck's), or for the metal part (metalness) the F82-tint
// curve from the albedo and f82_tint, or the exact conductor Fresnel of (conductor_eta,
// conductor_kappa); the dielectric part stays Schlick's from f0_dielectric. Schlick's F is linear
// in F0, so at fresnel_model 0 the mix is F_Schlick(HoV, F0) itself.
vec3 fresnelTerm(float HoV, vec3 F0) {
    if (fresnel_model == 0) return F_Schlick(HoV, F0);
    vec3 metal = fresnel_model == 1 ? F_F82Tint(HoV, albedo, f82_tint)
                                    : F_Conductor(HoV, conductor_eta, conductor_kappa);
    return mix(F_Schlick(HoV, vec3(f0_dielectric)), metal, metalness);
}

// The sphere's tangent frame (its equirectangular parameterisation, sphereUV below): T = dp/du /
// |dp/du| (east), B = n x T = -dp/dv / |dp/dv| (north, the map's +y, the image's top). At the
// poles (never facing the camera) T is undefined; +x stands in.
void sphereTangents(vec3 n, out vec3 T, out vec3 B) {
    float s = length(n.xz);
    T = s > 1e-6 ? vec3(n.z, 0.0, -n.x) / s : vec3(1.0, 0.0, 0.0);
    B = cross(n, T);
}

#ifdef USER_BRDF
// A BRDF of one's own (lecture/model/brdffile.py: a .brdf file or the page's editor). Its code comes
// before this file, every global of it prefixed brdf_, so nothing here is visible to it nor it to
// this; brdf_BRDF(L, V, N, X, Y) replaces f_r under the same lights. X, Y: the tangent frame of
// BRDF Explorer's lit sphere (tangent = normalize(cross(+y, n)), bitangent = n x tangent), which is
// sphereTangents' T and B.
vec3 userBRDF(vec3 l, vec3 v, vec3 n) {
    vec3 X, Y;
    sphereTangents(n, X, Y);
    return brdf_BRDF(l, v, n, X, Y);
}
#endif

struct Terms {
    vec3 l, h;
    float NoL, NoV, NoH, HoV, alpha, k;
    float D, G1_l, G1_v, G;
    vec3 F, kd, specular, diffuse, f_r;
    vec3 Li;           // the irradiance from the light on a surface facing it, intensity / distance^2 (the deck's L_i)
};

#ifdef SHADOW_MAP
// The key light's shadow map (shape shadow_scene; lecture.gpu.render draws it, shaders/shadow.frag):
// the distance from the light to the nearest surface through each texel. p is shadowed where it lies
// further from the light than that, by more than a bias (the map's texels are finite, the surface
// between their centres is not where the texel's distance was taken). Nearest texel, no filtering:
// its edges show the map's resolution. Off the map (outside the light's view): lit.
uniform sampler2D u_shadow_map;
uniform mat4 u_light_vp;
uniform vec3 u_shadow_light;   // the key light's position, as the pass that drew the map had it
uniform float u_shadow_bias;   // lecture.model.shadows.SHADOW_BIAS
float shadowMapVisibility(vec3 p) {
    vec4 c = u_light_vp * vec4(p, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    if (c.w <= 0.0 || any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    float stored = texture(u_shadow_map, uv).r;
    return length(p - u_shadow_light) - u_shadow_bias > stored ? 0.0 : 1.0;
}
#endif

// V(p, l): 1 where the segment from p to the light misses the occluding sphere, 0 where it hits it
// (with a shadow map: the key light's, from the map; the fill light is not shadowed).
float visibility(vec3 p, vec3 lightPos) {
#ifdef SHADOW_MAP
    return lightPos == u_shadow_light ? shadowMapVisibility(p) : 1.0;
#endif
    if (!occluder) return 1.0;
    vec3 d = lightPos - p;
    float len = length(d);
    d /= len;
    vec3 oc = p - u_occluder;
    float b = dot(oc, d);
    float disc = b * b - (dot(oc, oc) - occluder_radius * occluder_radius);
    float s = -b - sqrt(max(disc, 0.0));
    return (disc > 0.0 && s > 0.0 && s < len) ? 0.0 : 1.0;
}

Terms evalLight(vec3 n, vec3 v, vec3 p, vec3 lightPos, float intensity) {
    Terms t;
    vec3 toLight = lightPos - p;
    float dist2 = dot(toLight, toLight);
    float invDist = inversesqrt(dist2);
    t.l = toLight * invDist;
    t.h = halfVector(t.l, v, n);
    t.NoL = dot(n, t.l);
    t.NoV = dot(n, v);
    t.NoH = dot(n, t.h);
    t.HoV = dot(t.h, v);
#ifdef USER_BRDF
    // the lecture's own terms are not evaluated: the user's f_r is all there is
    t.alpha = 0.0; t.k = 0.0; t.D = 0.0; t.G1_l = 0.0; t.G1_v = 0.0; t.G = 0.0;
    t.F = vec3(0.0); t.kd = vec3(0.0); t.diffuse = vec3(0.0);
    t.f_r = userBRDF(t.l, v, n);
    t.specular = t.f_r;
    t.Li = vec3(intensity / dist2 * visibility(p, lightPos));
    return t;
#else
    t.alpha = alphaFromRoughness(roughness, alpha_remap, roughness_clamp);
    t.k = k_mode == 0 ? k_Direct(roughness, roughness_clamp) : k_IBL(t.alpha);
    vec3 nxh = cross(n, t.h);
    t.D = D_GGX(t.NoH, dot(nxh, nxh), t.alpha);
    if (t.alpha <= 0.0) t.D = 0.0;  // unclamped roughness 0: a delta no pixel samples (not 0/0)
    geometryTerms(g_model, t.NoV, t.NoL, t.alpha, t.k, t.G1_l, t.G1_v, t.G);
    vec3 F0 = F0_Metalness(albedo, metalness, f0_dielectric);
    t.F = fresnelTerm(t.HoV, F0);
    t.specular = spec_denominator == 0 ? Specular_CookTorrance(t.D, t.F, t.G, t.NoV, t.NoL)
                                       : Specular_CookTorranceEpsilon(t.D, t.F, t.G, t.NoV, t.NoL);
    float rough = sqrt(t.alpha);  // the tables' row
    vec2 ABv = vec2(0.0);
    if (energy_compensation || diffuse_coupling == 2) ABv = dfgLUT(t.NoV, rough);
    if (energy_compensation) t.specular = compensatedSpecular(t.specular, F0, t.NoL, t.NoV, ABv, rough);
    t.kd = diffuseWeight(t.F, F0, t.NoL, ABv, rough);
    t.diffuse = t.kd * Fd_Lambert(albedo);
    t.f_r = BRDF_CookTorrance(t.kd, albedo, t.specular);
    t.Li = vec3(intensity * (invDist * invDist) * visibility(p, lightPos));  // I / dist2, no division of its own
    return t;
#endif
}

// The reflectance equation for point lights: the integral becomes a sum of f_r L_i (n.l).
vec3 outgoingRadiance(Terms key, vec3 n, vec3 v, vec3 p) {
    vec3 Lo = key.f_r * key.Li * max(key.NoL, 0.0);
    if (HAS_FILL && fill_intensity > 0.0) {
        Terms fill = evalLight(n, v, p, u_fill_light, fill_intensity);
        Lo += fill.f_r * fill.Li * max(fill.NoL, 0.0);
    }
    return Lo + ambient * albedo;
}

// The value of the soloed view; the term views use the key light.
vec3 viewValue(Terms t, vec3 Lo, vec3 n, vec3 nt) {
    if (view == 0) return Lo;
#ifdef USER_BRDF
    // a term's view shows the user's BRDF at the key light: the term it implements
    if ((view >= 1 && view <= 7) || view == 11) return t.f_r;
#endif
    if (view == 1) return vec3(t.D);
    if (view == 2) return vec3(t.G1_l);
    if (view == 3) return vec3(t.G1_v);
    if (view == 4) return vec3(t.G);
    if (view == 5) return t.F;
    if (view == 6) return t.specular;
    if (view == 7) return t.diffuse;
    if (view == 8) return n * 0.5 + 0.5;
    if (view == 10) return vec3(max(t.NoL, 0.0));  // n_dot_l: the reflectance equation's cosine
    if (view == 11) return t.kd;
    return nt * 0.5 + 0.5;
}

// --- normal maps and image-based lighting ---
// A normal map perturbs the shading normal only, in the tangent frame (T, B, n) of the surface:
// the geometry, the silhouette and the point p stay as they were. Mirrored by lecture/model/scene.py.
uniform float normal_strength;
uniform float normal_tiling;
uniform int specular_aa;      // normal map filtering: 0 mipmap, 1 none (level 0 only), 2 toksvig
uniform float env_rotation;   // degrees about the vertical (y) axis
uniform float env_intensity;
#ifdef SPECIALISE
const int normal_green = NORMAL_GREEN;  // 0 +y (OpenGL: green = up), 1 -y (DirectX: green = down)
const bool HAS_NORMAL_MAP = NORMAL_MAP == 1;
const int lighting = LIGHTING;   // 0 point, 1 ibl, 2 both
#else
uniform int normal_green;
uniform int normal_map;          // 0 off; otherwise the bound texture is the chosen map
uniform int lighting;
#define HAS_NORMAL_MAP (normal_map != 0)
#endif
// The map decoded once on upload (lecture.model.textures.decode_normals): unit n_t, not colour, so a
// flat map is exactly (0, 0, 1) at every filtering level. REPEAT wrapping, mipmapped.
uniform sampler2D u_normal_map;

// Specular anti-aliasing (specular_aa toksvig; Toksvig 2005, "Mipmapping Normal Maps"): a mip level
// stores the average N_a of the unit normals its texels cover, shorter than 1 where they disagree;
// Toksvig reads their spread from its length, s^2 = (1 - |N_a|) / |N_a|, here scaled by the normal
// strength squared (the slopes scale with it) and added to the lobe's slope variance, alpha^2 / 2
// (Beckmann's, taken for GGX: a heuristic): alpha'^2 = alpha^2 + 2 s^2. Returns the perceptual
// roughness of alpha' (alpha = roughness^2 under alpha_remap), at most 1.
float toksvigRoughness(float rough, float lenNa, float strength, bool remap) {
    float a = remap ? rough * rough : rough;
    float s2 = strength * strength * (1.0 - min(lenNa, 1.0)) / max(lenNa, 1e-4);
    float a2 = min(a * a + 2.0 * s2, 1.0);
    return remap ? sqrt(sqrt(a2)) : sqrt(a2);
}

// The stored n_t with its tangential part scaled by normal_strength, renormalised.
vec3 tangentNormal(vec3 stored, float strength) {
    vec3 t = vec3(stored.xy * strength, stored.z);
    if (normal_green == 1) t.y = -t.y;  // a -y (DirectX) map read as this lecture's +y
    float len2 = dot(t, t);
    return len2 > 1e-20 ? t * inversesqrt(len2) : vec3(0.0, 0.0, 1.0);
}

// n' = normalize(n_t.x T + n_t.y B + n_t.z n). A flat texel returns n itself, bit for bit
// (renormalising a unit vector could move it by an ulp), so "map on, flat map" == "map off".
vec3 perturbNormal(vec3 n, vec3 T, vec3 B, vec3 nt) {
    if (nt.x == 0.0 && nt.y == 0.0) return n;
    return normalize(T * nt.x + B * nt.y + n * nt.z);
}

// The sphere's equirectangular parameterisation: u = 1/2 + atan(n.x, n.z) / (2 pi) (u = 1/2 faces
// the camera), v = acos(n.y) / pi (v = 0 at the top pole, the image's row 0).
vec2 sphereUV(vec3 n) {
    return vec2(0.5 + atan(n.x, n.z) * (0.5 / PI), acos(clamp(n.y, -1.0, 1.0)) * (1.0 / PI));
}

// The map's u repeats twice as often as v on the sphere (u spans 360 degrees, v 180).
vec2 sphereMapUV(vec3 n) {
    return sphereUV(n) * vec2(2.0, 1.0) * normal_tiling;
}

// Image-based lighting: the split sum (Karis 2013, "Real Shading in Unreal Engine 4").
// L_o = env_intensity (k_d albedo E(n)/pi + prefiltered(r, roughness) (F0 A + B)), where A, B
// come from the BRDF table at (n.v, roughness) for the chosen G, with k = alpha / 2 for
// Schlick-GGX whatever k_mode says (k_mode is the point lights' choice); with energy_compensation
// the specular is scaled by 1 + F0 (1 / (A + B) - 1). lecture/model/environment.py builds every input.
// The GGX-prefiltered chain (level i: roughness i / (levels - 1)): the roughness is uniform, so
// the two levels around it are bound and blended here (lecture.model.environment.level_lod says why).
uniform samplerCube u_env_lo;
uniform samplerCube u_env_hi;
uniform samplerCube u_env_sky;  // the environment itself (prefiltered level 0), seen behind the ball
uniform float u_env_mix;
uniform vec2 u_env_cs;          // cos, sin of env_rotation (computed once per frame)
uniform sampler2D u_brdf_lut;   // rows: roughness 0..1, columns: n.v 0..1; (A, B)
uniform sampler2D u_lut_avg;    // its rows' averages 2 int (A, B, A c, B c) mu dmu (as u_dfg_avg)
uniform float u_lut_size;
uniform vec3 u_env_sh[9];       // E(n)/pi in the order of lecture.model.environment.sh9_basis, constants baked in

// The environment rotated by env_rotation about y: look up R_y(-env_rotation) d.
vec3 envDirection(vec3 d) {
    float c = u_env_cs.x, s = u_env_cs.y;  // cos, sin of radians(env_rotation)
    return vec3(c * d.x - s * d.z, d.y, s * d.x + c * d.z);
}

// Ramamoorthi and Hanrahan 2001, "An Efficient Representation for Irradiance Environment Maps":
// the cosine convolution of the environment kept in 9 spherical harmonics; returns E(n) / pi,
// the radiance a white Lambertian surface reflects.
vec3 irradianceSH(vec3 d) {
    // nine coefficients ring where the environment changes abruptly (a floor's horizon): never below 0
    return max(vec3(0.0), u_env_sh[0] + u_env_sh[1] * d.y + u_env_sh[2] * d.z + u_env_sh[3] * d.x
         + u_env_sh[4] * (d.x * d.y) + u_env_sh[5] * (d.y * d.z) + u_env_sh[6] * (3.0 * d.z * d.z - 1.0)
         + u_env_sh[7] * (d.x * d.z) + u_env_sh[8] * (d.x * d.x - d.y * d.y));
}

#if defined(USER_BRDF) && defined(USER_IBL)
// A BRDF of one's own under the environment (USER_IBL: only in the programs of frames it lights): no split sum (its tables are the lecture's BRDF's),
// the reflectance equation itself by Monte Carlo, L_o = int f L (n.l) dl ~ 1/N sum f L (n.l) / p:
// USER_IBL_SAMPLES Hammersley points, half cosine-weighted (p_c = n.l / pi), half through GGX's D at
// the lecture's roughness (p_g = D (n.h) / (4 v.h); the user's lobe is unknown, the slider's is a
// guess), combined by the balance heuristic (Veach 1997: p = (p_c + p_g) / 2, unbiased for any BRDF:
// the cosine half covers the hemisphere). Each sample reads the environment's mip whose texel
// matches its solid angle, 1 / (N p) (filtered importance sampling, Colbert and Krivanek 2007), so
// the few samples give a smooth, slightly blurred result instead of noise. The same points at every
// pixel: the frame is deterministic.
const int USER_IBL_SAMPLES = 64;
uniform samplerCube u_env_src;  // the environment itself, box-filtered mips
uniform float u_env_src_size;   // its face size

float radicalInverse(uint b) {
    b = (b << 16u) | (b >> 16u);
    b = ((b & 0x55555555u) << 1u) | ((b & 0xAAAAAAAAu) >> 1u);
    b = ((b & 0x33333333u) << 2u) | ((b & 0xCCCCCCCCu) >> 2u);
    b = ((b & 0x0F0F0F0Fu) << 4u) | ((b & 0xF0F0F0F0u) >> 4u);
    b = ((b & 0x00FF00FFu) << 8u) | ((b & 0xFF00FF00u) >> 8u);
    return float(b) * 2.3283064365386963e-10;
}

vec3 userIBL(vec3 n, vec3 v) {
    vec3 T, B;
    sphereTangents(n, T, B);
    float a = max(alphaFromRoughness(roughness, alpha_remap), 0.02);
    float NoV = max(dot(n, v), MIN_NOV);
    const int HALF = USER_IBL_SAMPLES / 2;
    float omegaP = 4.0 * PI / (6.0 * u_env_src_size * u_env_src_size);
    float maxLod = log2(u_env_src_size);
    vec3 sum = vec3(0.0);
    for (int i = 0; i < USER_IBL_SAMPLES; i++) {
        int j = i / 2;
        float u1 = (float(j) + 0.5) / float(HALF), u2 = radicalInverse(uint(j));
        float phi = 2.0 * PI * u2;
        vec3 l;
        if (i % 2 == 0) {  // cosine-weighted
            float r = sqrt(u1);
            l = T * (r * cos(phi)) + B * (r * sin(phi)) + n * sqrt(max(1.0 - u1, 0.0));
        } else {           // the half vector through GGX's D, reflected about it
            float c = sqrt((1.0 - u1) / (1.0 + (a * a - 1.0) * u1)), st = sqrt(max(1.0 - c * c, 0.0));
            vec3 h = T * (st * cos(phi)) + B * (st * sin(phi)) + n * c;
            l = reflect(-v, h);
        }
        float NoL = dot(n, l);
        if (NoL <= 0.0) continue;
        vec3 h = normalize(l + v);
        float NoH = max(dot(n, h), 0.0), VoH = max(dot(v, h), 1e-4);
        float pdf = 0.5 * (NoL / PI + D_GGX(NoH, max(1.0 - NoH * NoH, 0.0), a) * NoH / (4.0 * VoH));
        float lod = clamp(0.5 * log2(1.0 / (float(USER_IBL_SAMPLES) * pdf * omegaP)), 0.0, maxLod);
        vec3 Li = textureLod(u_env_src, envDirection(l), lod).rgb;
        sum += userBRDF(l, v, n) * Li * (NoL / pdf);
    }
    return env_intensity * sum / float(USER_IBL_SAMPLES);
}
#endif

vec2 brdfLUT(float NoV, float rough) {
    // row / column i holds the value at i / (size - 1): texel centres
    vec2 uv = vec2(NoV, rough) * ((u_lut_size - 1.0) / u_lut_size) + 0.5 / u_lut_size;
    return textureLod(u_brdf_lut, uv, 0.0).rg;
}

vec4 lutAverage(float rough) {
    return textureLod(u_lut_avg, vec2(rough * ((u_lut_size - 1.0) / u_lut_size) + 0.5 / u_lut_size, 0.5), 0.0);
}

vec3 iblRadiance(vec3 n, vec3 v, out vec3 diffuse, out vec3 specular) {
#ifdef USER_BRDF
    diffuse = vec3(0.0);
#ifdef USER_IBL
    specular = userIBL(n, v);
#else
    specular = vec3(0.0);  // not lit by the environment (lighting point): never reached
#endif
    return specular;
#endif
    float NoV = max(dot(n, v), MIN_NOV);
    vec3 r = reflect(-v, n);
    float rough = sqrt(alphaFromRoughness(roughness, alpha_remap));  // the table's roughness
    vec2 AB = brdfLUT(NoV, rough);
    vec3 F0 = F0_Metalness(albedo, metalness, f0_dielectric);
    vec3 specAlbedo = SpecularAlbedo(F0, AB);
    // kulla_conty: the multiple-scattering lobe's albedo (1 - E(v)) F_ms, lit by the irradiance (it is
    // nearly diffuse; Fdez-Aguera 2019)
    vec3 msAlbedo = vec3(0.0);
    if (energy_compensation && compensation_model == 0) specAlbedo *= EnergyCompensation(F0, AB.x + AB.y);
    else if (energy_compensation) {
        vec4 a = lutAverage(rough);
        msAlbedo = (1.0 - (AB.x + AB.y)) * F_ms(F_avgSchlick(F0), a.x + a.y);
    }
    vec3 rr = envDirection(r);
    vec3 pre = textureLod(u_env_lo, rr, 0.0).rgb;
    if (u_env_mix > 0.0) pre = mix(pre, textureLod(u_env_hi, rr, 0.0).rgb, u_env_mix);
    vec3 irradiance = irradianceSH(envDirection(n));
    specular = env_intensity * (pre * specAlbedo + msAlbedo * irradiance);
    // what the specular lobe reflects is not diffused: k_d = 1 - (F0 A + B) for one_minus_f and
    // albedo_scaled (in the furnace, a white dielectric is then exactly 1: the albedo-scaled
    // coupling's (1 - E(v)), exact for a uniform environment); none: 1 - metalness (UE4)
    vec3 kd = diffuse_coupling == 0 ? kd_None(metalness) : (1.0 - specAlbedo - msAlbedo) * (1.0 - metalness);
    diffuse = env_intensity * kd * albedo * irradiance;
    return diffuse + specular;
}
