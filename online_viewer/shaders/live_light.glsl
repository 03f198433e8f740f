// Lighting of live objects (docs/live-objects.md), shared by live.glsl and ibr.glsl's
// LIVE_SHADOWS: the irradiance of the blended neighbour views (9 SH coefficients already
// multiplied by the cosine lobe, mrgrid/irradiance.py), the dataset's sun, and two sun
// shadow maps in one orthographic light frustum: the live objects and the proxy mesh.

uniform vec3 u_sh[9];                    // irradiance SH: L_lm * A_l (linear RGB)
uniform vec3 u_sun_rgb;                  // the sun's irradiance (0: no sun)
uniform vec3 u_sun_dir;                  // unit ENU vector towards the sun
uniform mat4 u_light_from_world;         // the sun's orthographic frustum (NDC)
uniform sampler2DShadow u_live_depth;    // live objects seen from the sun
uniform sampler2DShadow u_static_depth;  // the proxy mesh seen from the sun
uniform float u_shadow_texel_m;          // one shadow-map texel, metres

const float PI = 3.14159265358979;

vec3 sh_irradiance(vec3 n) {
    vec3 e = u_sh[0] * 0.282095
           + u_sh[1] * (0.488603 * n.y) + u_sh[2] * (0.488603 * n.z) + u_sh[3] * (0.488603 * n.x)
           + u_sh[4] * (1.092548 * n.x * n.y) + u_sh[5] * (1.092548 * n.y * n.z)
           + u_sh[6] * (0.315392 * (3.0 * n.z * n.z - 1.0))
           + u_sh[7] * (1.092548 * n.x * n.z) + u_sh[8] * (0.546274 * (n.x * n.x - n.y * n.y));
    return max(e, vec3(0.0));
}

// Fraction of the sun that map m lets reach p (normal n): 1 lit, 0 shadowed; the lookup
// point is pushed 2 texels along n (normal-offset shadows); one tap of a LINEAR-filtered
// comparison sampler is a 2 x 2 percentage-closer filter.
float sun_lit(sampler2DShadow m, vec3 p, vec3 n) {
    vec4 l = u_light_from_world * vec4(p + n * (2.0 * u_shadow_texel_m), 1.0);
    vec3 uvz = l.xyz * 0.5 + 0.5;
    if (any(lessThan(uvz, vec3(0.0))) || any(greaterThan(uvz, vec3(1.0)))) {
        return 1.0;
    }
    return texture(m, uvz);
}
