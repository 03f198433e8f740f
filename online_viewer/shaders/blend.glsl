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

#ifdef CUBIC_VIEWS
// Catmull-Rom colour from the 4 x 4 texels around (texelFetch: exact weights in float, the
// same in every GL implementation, where folding taps into bilinear fetches would inherit
// each one's sub-texel rounding), clamped to [0, 1] against the kernel's overshoot; the
// depth (A) is the bilinear mix of the inner 2 x 2, so the visibility test is the same as
// without it. Taps beyond the face's edge repeat the edge texels, like the sampler's clamp.
// The weights are mrgrid.conventions.filter_taps("catmull-rom", f).
vec4 cubic_weights(float f) {
    return vec4(f * (-0.5 + f * (1.0 - 0.5 * f)), 1.0 + f * f * (-2.5 + 1.5 * f),
                f * (0.5 + f * (2.0 - 1.5 * f)), f * f * (-0.5 + 0.5 * f));
}

vec4 view_texel(int k, vec3 st) {
    ivec2 size = textureSize(u_views, 0).xy;
    int layer = int(st.z + u_layer[k] + 0.5);
    vec2 p = st.xy * vec2(size) - 0.5;
    vec2 p0 = floor(p);
    vec2 f = p - p0;
    vec4 wx = cubic_weights(f.x);
    vec4 wy = cubic_weights(f.y);
    ivec2 base = ivec2(p0) - 1;
    ivec4 xs = clamp(base.x + ivec4(0, 1, 2, 3), 0, size.x - 1);
    vec3 rgb = vec3(0.0);
    float depth = 0.0;
    for (int j = 0; j < 4; ++j) {
        int y = clamp(base.y + j, 0, size.y - 1);
        vec4 t0 = texelFetch(u_views, ivec3(xs.x, y, layer), 0);
        vec4 t1 = texelFetch(u_views, ivec3(xs.y, y, layer), 0);
        vec4 t2 = texelFetch(u_views, ivec3(xs.z, y, layer), 0);
        vec4 t3 = texelFetch(u_views, ivec3(xs.w, y, layer), 0);
        rgb += (t0.rgb * wx.x + t1.rgb * wx.y + t2.rgb * wx.z + t3.rgb * wx.w) * wy[j];
        if (j == 1 || j == 2) depth += mix(t1.a, t2.a, f.x) * (j == 1 ? 1.0 - f.y : f.y);
    }
    return vec4(clamp(rgb, 0.0, 1.0), depth);
}
#else
vec4 view_texel(int k, vec3 st) {
    return textureLod(u_views, vec3(st.xy, st.z + u_layer[k]), 0.0);
}
#endif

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
