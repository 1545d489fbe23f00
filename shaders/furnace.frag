// furnace.frag: integrals (and the image slice) of a BRDF of the user's (lecture/model/brdffile.py: brdf_BRDF, compiled in
// before this file) over the hemisphere around n = +z, on a midpoint grid in (theta, phi) with the
// solid angle sin(theta) dtheta dphi of each cell; one output pixel per view angle. Used by
// lecture.gpu.render.Renderer.brdf_integrals (the white furnace of lecture.lab.brdfcheck).
//   u_mode 0, the directional albedo: E(v) = int f(l, v) (n.l) dl, v at theta_v = (x + 1/2) / width
//     * 90 degrees (phi_v = 0): in a white furnace (radiance 1 from every direction) what the
//     surface returns towards v, at most 1 where energy is conserved;
//   u_mode 1, a D's normalization: int f(l, v = n) (n.h) dh with l = 2 (n.h) h - n (the mirror of n
//     about h, so h is the half vector of l and v): 1 for a normalised D (Walter et al. 2007, eq. 4).
// Each row of the output integrates one band of u_grid.x / rows theta cells (the rows are summed by
// the caller): a fragment's loops stay short (llvmpipe ends a fragment's loops after 65535
// iterations in all) and the bands run in parallel.
uniform vec2 u_size;
uniform int u_mode;
uniform ivec2 u_grid;   // cells in theta (0 to 90 degrees) and in phi (0 to 360 degrees)
uniform sampler2D u_dirs;  // u_mode 3: pixel (x, y) reads l at texel (x, y), v at (x, y + height)
out vec4 frag;

const float HALF_PI = 1.57079632679490;
const float TWO_PI = 6.28318530717959;

// u_mode 2, BRDF Explorer's image slice (Burley 2012, "Physically-Based Shading at Disney", after
// Rusinkiewicz 1998): no integral; pixel (x, y) is f at theta_h = (x + 1/2) / width * 90 degrees
// (x from the left) and theta_d = (y + 1/2) / height * 90 degrees (y from the image's top, row 0
// of the read-back), phi_d = 90 degrees: h = (sin theta_h, 0, cos theta_h), l and v the directions
// at theta_d either side of h in the plane across it; alpha 1 where both are above the horizon.
vec4 imageSlice(vec3 N, vec3 X, vec3 Y) {
    float th = (floor(gl_FragCoord.x) + 0.5) / u_size.x * HALF_PI;
    float td = (floor(gl_FragCoord.y) + 0.5) / u_size.y * HALF_PI;
    vec3 L = vec3(cos(td) * sin(th), sin(td), cos(td) * cos(th));
    vec3 V = vec3(cos(td) * sin(th), -sin(td), cos(td) * cos(th));
    if (L.z <= 0.0) return vec4(0.0);
    return vec4(brdf_BRDF(L, V, N, X, Y), 1.0);
}

void main() {
    vec3 N = vec3(0.0, 0.0, 1.0), X = vec3(1.0, 0.0, 0.0), Y = vec3(0.0, 1.0, 0.0);
    if (u_mode == 2) { frag = imageSlice(N, X, Y); return; }
    if (u_mode == 3) {
        // u_mode 3: the BRDF at given directions (the plots of lecture.lab.brdfplots): f(l, v), l and
        // v read from u_dirs; alpha 1 where both are above the horizon, f = 0 (and alpha 0) where not
        // (a BRDF is defined over the upper hemispheres; Nicodemus et al. 1977)
        ivec2 at = ivec2(gl_FragCoord.xy);
        vec3 L = texelFetch(u_dirs, at, 0).xyz;
        vec3 V = texelFetch(u_dirs, at + ivec2(0, int(u_size.y)), 0).xyz;
        frag = (L.z > 0.0 && V.z > 0.0) ? vec4(brdf_BRDF(L, V, N, X, Y), 1.0) : vec4(0.0);
        return;
    }
    float tv = (floor(gl_FragCoord.x) + 0.5) / u_size.x * HALF_PI;
    vec3 V = u_mode == 0 ? vec3(sin(tv), 0.0, cos(tv)) : N;
    float dt = HALF_PI / float(u_grid.x), dp = TWO_PI / float(u_grid.y);
    int band = u_grid.x / int(u_size.y), first = int(floor(gl_FragCoord.y)) * band;
    // E(v): phi measured from the mirror direction of v (phi = pi), through phi = pi + pi sinh(c s) /
    // sinh(c) with the cells uniform in s from -1 to 1: about seven times as many cells across a
    // smooth lobe's peak as a uniform grid, a little fewer opposite it (dphi = pi c cosh(c s) /
    // sinh(c) ds). A D's normalization peaks at the pole, where phi does not matter: uniform there.
    const float C = 4.0;
    float ds = 2.0 / float(u_grid.y);
    vec3 sum = vec3(0.0);
    for (int j = first; j < first + band; j++) {
        float t = (float(j) + 0.5) * dt;
        float st = sin(t), ct = cos(t);
        vec3 row = vec3(0.0);
        for (int k = 0; k < u_grid.y; k++) {
            float p, w_phi;
            if (u_mode == 0) {
                float sk = -1.0 + (float(k) + 0.5) * ds;
                p = 3.14159265358979 * (1.0 + sinh(C * sk) / sinh(C));
                w_phi = 3.14159265358979 * C * cosh(C * sk) / sinh(C) * ds;
            } else {
                p = (float(k) + 0.5) * dp;
                w_phi = dp;
            }
            vec3 w = vec3(st * cos(p), st * sin(p), ct);
            if (u_mode == 0) row += brdf_BRDF(w, V, N, X, Y) * (ct * w_phi);
            else row += brdf_BRDF(2.0 * ct * w - N, V, N, X, Y) * (ct * w_phi);
        }
        sum += row * st;
    }
    frag = vec4(sum * dt, 1.0);
}
