#version 400
// Sky / background: a full-screen triangle at the far plane (depth 1.0) drawn with depth
// test LEQUAL after the mesh, so it covers exactly the pixels the mesh left empty. The
// view ray's direction is the same from every neighbour: one face lookup, N_VIEWS taps.

#if defined VERTEX_SHADER

uniform mat4 u_world_from_clip;      // inverse(projection * view)
uniform vec3 u_eye;
out vec3 v_dir;

void main() {
    vec2 ndc = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
    vec4 far_point = u_world_from_clip * vec4(ndc, 1.0, 1.0);
    v_dir = far_point.xyz / far_point.w - u_eye;
    gl_Position = vec4(ndc, 1.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "blend.glsl"

in vec3 v_dir;
out vec4 f_colour;

void main() {
    vec3 st = cube_face_st(v_dir);
    vec3 colour = vec3(0.0);
    for (int k = 0; k < N_VIEWS; k++) {
        colour += u_weight[k] * decode_colour(view_texel(k, st).rgb);
    }
    f_colour = vec4(encode_colour(colour), 1.0);
}

#endif
