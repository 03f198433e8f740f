#version 400
// "Simple" rendering of paper Sec. 6.2: the untextured mesh with OpenGL-style smooth
// (Gouraud) shading: per-vertex Lambert lighting from a sun plus ambient, interpolated.

#if defined VERTEX_SHADER

in vec3 in_position;
in vec3 in_normal;
uniform mat4 u_clip_from_world;
uniform vec3 u_sun;          // unit direction towards the sun (ENU)
uniform vec3 u_albedo;       // linear albedo
out vec3 v_colour;

void main() {
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
    float lambert = max(dot(normalize(in_normal), u_sun), 0.0);
    vec3 c = u_albedo * (0.25 + 0.75 * lambert);
    v_colour = pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2));
}

#elif defined FRAGMENT_SHADER

in vec3 v_colour;
out vec4 f_colour;

void main() {
    f_colour = vec4(v_colour, 1.0);
}

#endif
