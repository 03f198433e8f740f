// A camera's radial depth cube map, one face per draw: out = |p - centre| (metres).
#if defined VERTEX_SHADER
uniform mat4 u_clip_from_world;
in vec3 in_position;
out vec3 v_world;
void main()
{
    v_world = in_position;
    gl_Position = u_clip_from_world * vec4(in_position, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform vec3 u_camera;
in vec3 v_world;
layout(location = 0) out float out_depth;
void main()
{
    out_depth = length(v_world - u_camera);
}
#endif
