#version 400
// Sun shadow maps (docs/live-objects.md): depth only, in the sun's orthographic frustum;
// the proxy mesh with an identity u_world_from_model, live objects with their placement.

#if defined VERTEX_SHADER

in vec3 in_position;
uniform mat4 u_light_from_world;
uniform mat4 u_world_from_model;

void main() {
    gl_Position = u_light_from_world * (u_world_from_model * vec4(in_position, 1.0));
}

#elif defined FRAGMENT_SHADER

void main() {
}

#endif
