// View blending shared by ibr.glsl (surfaces) and sky.glsl (background); paste after
// the uniforms' #defines. Views live in one sampler2DArray: view slot s = layers
// 6s..6s+5 in GL face order +X -X +Y -Y +Z -Z with the GL 4.5 Table 8.19 orientation
// (mrgrid/conventions/cube.py); RGB = sRGB codes, A = log depth
// (online_viewer/streaming.py encode_log_depth). N_VIEWS (1..8) is a compile-time
// constant so the loops unroll: the renderer keeps one program per neighbour count.
//
// Blend space: by default colours are blended after c -> c^2 and written back with
// sqrt, i.e. in gamma 2.0 (close to linear light, as sRGB ~ gamma 2.2); a single view
// (a grid point) round-trips exactly. EXACT_SRGB blends in linear light with the sRGB
// curve (its pow() calls cost about a third of the frame on llvmpipe).

uniform sampler2DArray u_views;
uniform vec3 u_centre[N_VIEWS];      // grid point positions c_k (ENU metres)
uniform float u_weight[N_VIEWS];     // bilinear / trilinear weights, summing to 1
uniform float u_layer[N_VIEWS];      // first layer (6 * slot) of view k

// Face layer (0..5) and (s, t) in [0, 1] of direction d; ties go to x, then y (as numpy).
// One reciprocal for both coordinates (within an ulp of sc / ma and tc / ma).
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
    float h = 0.5 / ma;
    return vec3(sc * h + 0.5, tc * h + 0.5, face);
}

vec4 view_texel(int k, vec3 st) {
    return textureLod(u_views, vec3(st.xy, st.z + u_layer[k]), 0.0);
}

#ifdef EXACT_SRGB
vec3 decode_colour(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}
vec3 encode_colour(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
#else
vec3 decode_colour(vec3 c) {
    return c * c;
}
vec3 encode_colour(vec3 c) {
    return sqrt(max(c, 0.0));
}
#endif
