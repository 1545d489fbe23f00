// brdf.glsl: the terms of the deck's Cook-Torrance BRDF, one small function per model.
// Mirrored name for name and argument for argument by lecture/brdf.py; tests/test_gpu_vs_numpy.py
// holds the two together. Arguments are dot products (NoH, NoV, NoL, HoV) as in Filament's brdf.fs.

const float PI = 3.14159265358979;

// Perceptual roughness below this is clamped: Filament's MIN_PERCEPTUAL_ROUGHNESS for highp.
// With alpha = roughness^2 that is alpha ~ 0.002, where D's peak (1 / (pi alpha^2)) is ~8e4.
const float MIN_ROUGHNESS = 0.045;

// Burley 2012, "Physically-Based Shading at Disney": alpha = roughness^2 makes the slider
// perceptually linear. remap = false takes the deck's formula literally (alpha = roughness).
float alphaFromRoughness(float roughness, bool remap) {
    float r = max(roughness, MIN_ROUGHNESS);
    return remap ? r * r : r;
}

// Walter et al. 2007, "Microfacet Models for Refraction through Rough Surfaces" (GGX);
// Trowbridge and Reitz 1975. The deck's alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2), rewritten
// with (n.h)^2 (alpha^2 - 1) + 1 = (1 - (n.h)^2) + (n.h alpha)^2, where 1 - (n.h)^2 = |n x h|^2 is
// passed in: computed from the cross product it keeps float32 precision at the peak (Filament).
float D_GGX(float NoH, float oneMinusNoHSquared, float alpha) {
    float a = NoH * alpha;
    float k = alpha / (oneMinusNoHSquared + a * a);
    return k * k * (1.0 / PI);
}

// Karis 2013, "Real Shading in Unreal Engine 4": k for analytic (point) lights, (r + 1)^2 / 8,
// the "hotness" remap of Burley's; it uses the perceptual roughness, not alpha.
float k_Direct(float roughness) {
    float r = max(roughness, MIN_ROUGHNESS) + 1.0;
    return r * r / 8.0;
}

// Karis 2013: k = alpha / 2 for image-based lighting (matches Smith-GGX better there).
float k_IBL(float alpha) {
    return alpha / 2.0;
}

// Schlick 1994, "An Inexpensive BRDF Model for Physically-based Rendering", fitted to GGX by
// Karis 2013. NoX <= 0 (facing away) masks completely.
float G1_SchlickGGX(float NoX, float k) {
    float x = max(NoX, 0.0);
    return x / (x * (1.0 - k) + k);
}

// Smith 1967, "Geometrical shadowing of a random rough surface": the separable form,
// masking towards the viewer times shadowing towards the light.
float G_Smith(float NoV, float NoL, float k) {
    return G1_SchlickGGX(NoV, k) * G1_SchlickGGX(NoL, k);
}

// Schlick 1994. F0 is the reflectance at normal incidence; HoV is clamped to [0, 1].
vec3 F_Schlick(float HoV, vec3 F0) {
    float m = 1.0 - clamp(HoV, 0.0, 1.0);
    float m2 = m * m;
    return F0 + (1.0 - F0) * (m2 * m2 * m);
}

// The deck's F0 = mix(0.04, albedo, metalness); 0.04 is f0_dielectric here.
vec3 F0_Metalness(vec3 albedo, float metalness, float f0_dielectric) {
    return mix(vec3(f0_dielectric), albedo, metalness);
}

// Lambert: a perfectly diffuse surface reflects albedo / pi (the 1/pi normalises it).
vec3 Fd_Lambert(vec3 albedo) {
    return albedo * (1.0 / PI);
}

// The smallest n.v used in 4 (n.v)(n.l): at the silhouette n.v -> 0 (Filament clamps NoV likewise).
const float MIN_NOV = 1e-4;

// Cook and Torrance 1982: D F G / (4 (n.v)(n.l)); zero where the light is below the horizon.
vec3 Specular_CookTorrance(float D, vec3 F, float G, float NoV, float NoL) {
    if (NoL <= 0.0) return vec3(0.0);
    return D * F * G / (4.0 * max(NoV, MIN_NOV) * NoL);
}

// The deck's f_r = kd albedo / pi + ks f_spec with ks = F (already inside the specular term, so
// not multiplied again) and kd = (1 - F)(1 - metalness): what is reflected is not refracted,
// and metals refract nothing.
vec3 kd_Metalness(vec3 F, float metalness) {
    return (1.0 - F) * (1.0 - metalness);
}

vec3 BRDF_CookTorrance(vec3 kd, vec3 albedo, vec3 specular) {
    return kd * Fd_Lambert(albedo) + specular;
}

// --- other shaders' conventions, for the A/B comparisons (lecture/compare.py) ---
// The roughness clamp as a switch (roughness_clamp): off uses the perceptual roughness as given,
// as LearnOpenGL's PBR chapter does.
float alphaFromRoughness(float roughness, bool remap, bool clampRoughness) {
    float r = clampRoughness ? max(roughness, MIN_ROUGHNESS) : roughness;
    return remap ? r * r : r;
}

float k_Direct(float roughness, bool clampRoughness) {
    float r = (clampRoughness ? max(roughness, MIN_ROUGHNESS) : roughness) + 1.0;
    return r * r / 8.0;
}

// de Vries, LearnOpenGL "PBR / Lighting" (2016): the specular denominator
// 4 max(n.v, 0) max(n.l, 0) + 0.0001 instead of clamping n.v; below the horizon G is 0.
const float SPEC_EPSILON = 0.0001;
vec3 Specular_CookTorranceEpsilon(float D, vec3 F, float G, float NoV, float NoL) {
    return D * F * G / (4.0 * max(NoV, 0.0) * max(NoL, 0.0) + SPEC_EPSILON);
}
