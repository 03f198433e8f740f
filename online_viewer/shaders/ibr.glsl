#version 400
// The view blend on the proxy mesh (paper Eq. 6, Sec. 5 and 8), drawn after a depth-only
// pre-pass (depth.glsl) with depth test LEQUAL, so each pixel is shaded once. For the
// world point p of a fragment and each neighbour k: d = p - c_k; visible iff
// |d| <= D_k(d) * (1 + u_rel_tol) + u_abs_tol; colour = sum w_k vis_k C_k(d) / sum w_k vis_k;
// if no neighbour sees p, the visibility-free blend sum w_k C_k (the weights sum to 1).

#if defined VERTEX_SHADER

in vec3 in_position;
uniform mat4 u_clip_from_world;
out vec3 v_world;
invariant gl_Position;

void main() {
    v_world = in_position;
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "blend.glsl"

in vec3 v_world;
out vec4 f_colour;

uniform bool u_visibility;           // per-pixel visibility test on/off
uniform float u_rel_tol;
uniform float u_abs_tol;
uniform float u_log_near;            // log2(near) of the log depth
uniform float u_log_scale;           // log2(far / near) / 253

void main() {
    vec3 all_c = vec3(0.0);
    vec3 seen_c = vec3(0.0);
    float seen_w = 0.0;
    for (int k = 0; k < N_VIEWS; k++) {
        vec3 d = v_world - u_centre[k];
        vec4 t = view_texel(k, cube_face_st(d));
        vec3 c = u_weight[k] * decode_colour(t.rgb);
        // Codes >= 253.5 / 255 lie beyond the log depth's far end, or are sky: nothing in front.
        // Compared squared (no sqrt): |d|^2 <= limit^2 with limit > 0.
        float code = t.a * 255.0;
        float limit = code >= 253.5 ? 1.0e18
                    : exp2(u_log_near + code * u_log_scale) * (1.0 + u_rel_tol) + u_abs_tol;
        bool vis = !u_visibility || dot(d, d) <= limit * limit;
        all_c += c;
        seen_c += vis ? c : vec3(0.0);
        seen_w += vis ? u_weight[k] : 0.0;
    }
    vec3 colour = seen_w > 0.0 ? seen_c / seen_w : all_c;
    f_colour = vec4(encode_colour(colour), 1.0);
}

#endif
