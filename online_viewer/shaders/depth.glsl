#version 400
// Depth-only pre-pass of the proxy mesh (ENU positions) before the view blend (ibr.glsl).

#if defined VERTEX_SHADER

in vec3 in_position;
uniform mat4 u_clip_from_world;
invariant gl_Position;

void main() {
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER

void main() {
}

#endif
