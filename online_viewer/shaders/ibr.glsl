#version 400
// One-pass view blend (paper Eq. 6, Sec. 5 and 8) over a full-screen triangle.
// Reads the scene depth of the proxy mesh (drawn by depth.glsl), rebuilds each pixel's
// world point p and blends the u_count neighbouring views k with the CPU weights
// u_weight[k]: colour = sum w_k vis_k C_k(p - c_k) / sum w_k vis_k, where
// vis_k = |p - c_k| <= D_k(p - c_k) * (1 + u_rel_tol) + u_abs_tol (per-pixel visibility).
// If no neighbour sees p, the visibility-free blend sum w_k C_k is used. Pixels the mesh
// does not cover are sky/background: the neighbours' cubes sampled along the view ray.
// Views live in one sampler2DArray: view slot s = layers 6s..6s+5 (GL face order
// +X -X +Y -Y +Z -Z, GL 4.5 Table 8.19 orientation, see mrgrid/conventions/cube.py);
// RGB = sRGB codes, A = log depth (online_viewer/streaming.py encode_log_depth).

#if defined VERTEX_SHADER

out vec2 v_ndc;

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    v_ndc = p * 2.0 - 1.0;
    gl_Position = vec4(v_ndc, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#define MAX_VIEWS 8

in vec2 v_ndc;
out vec4 f_colour;

uniform sampler2D u_scene_depth;     // window-space depth of the proxy mesh, 1.0 = no geometry
uniform sampler2DArray u_views;      // the view slots
uniform mat4 u_world_from_clip;      // inverse(projection * view)
uniform int u_count;                 // neighbours to blend (weights > 0), <= MAX_VIEWS
uniform vec3 u_centre[MAX_VIEWS];    // grid point positions c_k (ENU metres)
uniform float u_weight[MAX_VIEWS];   // bilinear / trilinear weights, summing to 1
uniform float u_layer[MAX_VIEWS];    // first layer (6 * slot) of view k
uniform bool u_visibility;           // per-pixel visibility test on/off
uniform float u_rel_tol;
uniform float u_abs_tol;
uniform float u_log_near;            // log2(near) of the log depth
uniform float u_log_scale;           // log2(far / near) / 253

// Face layer (0..5) and (s, t) in [0, 1] of direction d; ties go to x, then y (as numpy).
vec3 cube_face_st(vec3 d) {
    vec3 a = abs(d);
    bool bx = a.x >= a.y && a.x >= a.z;
    bool by = !bx && a.y >= a.z;
    float ma = bx ? a.x : (by ? a.y : a.z);
    float major = bx ? d.x : (by ? d.y : d.z);
    float sg = major < 0.0 ? -1.0 : 1.0;
    float sc = bx ? -sg * d.z : (by ? d.x : sg * d.x);
    float tc = bx ? -d.y : (by ? sg * d.z : -d.y);
    float face = (bx ? 0.0 : (by ? 2.0 : 4.0)) + (major < 0.0 ? 1.0 : 0.0);
    return vec3(0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0), face);
}

vec3 srgb_to_linear(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

void main() {
    float z = texelFetch(u_scene_depth, ivec2(gl_FragCoord.xy), 0).r;
    vec4 far_h = u_world_from_clip * vec4(v_ndc, 1.0, 1.0);
    vec4 near_h = u_world_from_clip * vec4(v_ndc, -1.0, 1.0);
    vec3 linear = vec3(0.0);
    if (z >= 1.0) {
        // Sky / background: the same direction from every neighbour.
        vec3 st = cube_face_st(far_h.xyz / far_h.w - near_h.xyz / near_h.w);
        for (int k = 0; k < u_count; k++) {
            vec4 t = textureLod(u_views, vec3(st.xy, st.z + u_layer[k]), 0.0);
            linear += u_weight[k] * srgb_to_linear(t.rgb);
        }
    } else {
        vec4 ph = u_world_from_clip * vec4(v_ndc, 2.0 * z - 1.0, 1.0);
        vec3 p = ph.xyz / ph.w;
        vec3 seen = vec3(0.0);
        float seen_w = 0.0;
        for (int k = 0; k < u_count; k++) {
            vec3 d = p - u_centre[k];
            vec3 st = cube_face_st(d);
            vec4 t = textureLod(u_views, vec3(st.xy, st.z + u_layer[k]), 0.0);
            vec3 c = u_weight[k] * srgb_to_linear(t.rgb);
            linear += c;
            // A >= 253.5/255: beyond the far end of the log depth or sky: nothing in front.
            float code = t.a * 255.0;
            float depth = code >= 253.5 ? 3.0e38 : exp2(u_log_near + code * u_log_scale);
            bool vis = !u_visibility || length(d) <= depth * (1.0 + u_rel_tol) + u_abs_tol;
            seen += vis ? c : vec3(0.0);
            seen_w += vis ? u_weight[k] : 0.0;
        }
        if (seen_w > 0.0) {
            linear = seen / seen_w;
        }
    }
    f_colour = vec4(linear_to_srgb(linear), 1.0);
}

#endif
