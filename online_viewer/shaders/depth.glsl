#version 400
// Depth-only pass of the proxy mesh (ENU positions) for the view blend (ibr.glsl).

#if defined VERTEX_SHADER

in vec3 in_position;
uniform mat4 u_clip_from_world;

void main() {
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER

void main() {
}

#endif
