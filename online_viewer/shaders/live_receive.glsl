#version 400
// Live objects' shadows on the IBR frame (docs/live-objects.md): after the view blend, the
// proxy mesh is drawn again (depth test LEQUAL: the blend's own fragments) inside a scissor
// round one object's shadow, and multiplies the frame by what a shadow catcher keeps where
// the object blocks the sun and the proxy mesh does not: k = E_sky(n) / (E_sky(n) + E_sun n.s).
// Blending DST_COLOR x ZERO; the frame holds encode_colour(c), so the factor is written
// encoded: sqrt(k) for the default gamma-2 frame (exact), k^(1/2.4) for EXACT_SRGB (exact
// above the sRGB curve's linear toe).

#if defined VERTEX_SHADER

in vec3 in_position;
in vec3 in_normal;                   // the proxy's smooth vertex normal
uniform mat4 u_clip_from_world;
out vec3 v_world;
out vec3 v_normal;
invariant gl_Position;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "live_light.glsl"

in vec3 v_world;
in vec3 v_normal;
out vec4 f_colour;
uniform vec3 u_eye;

void main() {
    vec3 n = normalize(v_normal);
    n = dot(n, u_eye - v_world) < 0.0 ? -n : n;
    float cs = dot(n, u_sun_dir);
    vec3 keep = vec3(1.0);
    float blocked = cs > 0.0 ? 1.0 - sun_lit(u_live_depth, v_world, n) : 0.0;
    if (blocked > 0.0) {
        vec3 e = sh_irradiance(n);
        blocked *= sun_lit(u_static_depth, v_world, n);
        keep = mix(vec3(1.0), e / max(e + u_sun_rgb * cs, vec3(1.0e-6)), blocked);
    }
#ifdef EXACT_SRGB
    f_colour = vec4(pow(keep, vec3(1.0 / 2.4)), 1.0);
#else
    f_colour = vec4(sqrt(keep), 1.0);
#endif
}

#endif
