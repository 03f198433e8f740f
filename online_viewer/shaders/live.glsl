#version 400
// Live objects (docs/live-objects.md): posed glTF triangles drawn after the view blend
// with depth test LESS against the proxy mesh's depth, so the IBR's walls hide them.
// Lambertian: colour = albedo / pi * (E_env(n) + E_sun max(0, n.s) V_sun), V_sun from the
// proxy mesh's and the live objects' sun shadow maps. Compiled with N_VIEWS 1 for
// blend.glsl's colour encoding (its view uniforms go unused).

#if defined VERTEX_SHADER

in vec3 in_position;                     // model space (skinned on the CPU)
in vec3 in_normal;
in vec2 in_uv;
uniform mat4 u_clip_from_world;
uniform mat4 u_world_from_model;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;

void main() {
    vec4 w = u_world_from_model * vec4(in_position, 1.0);
    v_world = w.xyz;
    v_normal = mat3(u_world_from_model) * in_normal;
    v_uv = in_uv;
    gl_Position = u_clip_from_world * w;
}

#elif defined FRAGMENT_SHADER

#include "blend.glsl"
#include "live_light.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
out vec4 f_colour;
uniform vec4 u_base_colour;              // glTF baseColorFactor (linear)
uniform bool u_has_texture;
uniform sampler2D u_texture;             // glTF baseColorTexture (sRGB)

vec3 srgb_decode(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}

void main() {
    vec3 n = normalize(v_normal);
    n = gl_FrontFacing ? n : -n;
    vec3 albedo = u_base_colour.rgb * (u_has_texture ? srgb_decode(texture(u_texture, v_uv).rgb) : vec3(1.0));
#ifdef LIVE_FLAT
    vec3 e = u_sh[0] * 0.282095;   // the irradiance averaged over all normals
    float cs = 0.0;
#else
    vec3 e = sh_irradiance(n);
    float cs = dot(n, u_sun_dir);
#endif
    if (cs > 0.0) {
        e += u_sun_rgb * cs * sun_lit(u_static_depth, v_world, n) * sun_lit(u_live_depth, v_world, n);
    }
    f_colour = vec4(encode_colour(albedo * e / PI), 1.0);
}

#endif
