// Offline VDTM, shared GLSL (paper Eq. 5; docs/conventions.md 3.3). Pasted after mrgrid/glsl/cube.glsl.
// Defines set by operators/resample/gl.py: VDTM_MAX_K (array size = the k best cameras).
// Camera i of the current grid point: centre u_centre[i] (ENU metres), rotation
// u_pano_from_world[i] (= R_i^T of poses.json), layer u_slot[i] of both texture arrays:
//   u_images      sampler2DArray, layer = slot: the capture's equirect as it lies in the file
//                 (row 0 = top), RGB linear, A = validity code (1 = any ray, 0.5 = sky rays
//                 only, 0 = none: the vehicle's mask), bilinear, repeat in x.
//   u_depth_maps  sampler2DArray R32F, layer = 6 * slot + face: the camera's radial depth
//                 cube map in the cube layout of mrgrid.conventions, VDTM_NO_HIT where the
//                 camera sees no mesh.

const float VDTM_NO_HIT = 1.0e30;

uniform int u_count;
uniform vec3 u_centre[VDTM_MAX_K];
uniform mat3 u_pano_from_world[VDTM_MAX_K];
uniform int u_slot[VDTM_MAX_K];
uniform sampler2DArray u_images;
uniform sampler2DArray u_depth_maps;
uniform int u_depth_size;
uniform vec3 u_grid_point;
uniform float u_epsilon;

// Texel (col, row, face) of a world direction in an S x S cube: cube_texel_from_dirs
// (largest |d_i|, ties to x then y; GL Table 8.19 sc/tc), floored and clamped.
ivec3 vdtm_cube_texel(vec3 d, int size)
{
    vec3 a = abs(d);
    int face;
    float sc, tc, ma;
    if (a.x >= a.y && a.x >= a.z) {
        ma = a.x;
        if (d.x >= 0.0) { face = 0; sc = -d.z; tc = -d.y; } else { face = 1; sc = d.z; tc = -d.y; }
    } else if (a.y >= a.z) {
        ma = a.y;
        if (d.y >= 0.0) { face = 2; sc = d.x; tc = d.z; } else { face = 3; sc = d.x; tc = -d.z; }
    } else {
        ma = a.z;
        if (d.z >= 0.0) { face = 4; sc = d.x; tc = -d.y; } else { face = 5; sc = -d.x; tc = -d.y; }
    }
    ma = max(ma, 1.0e-30);
    float half_size = 0.5 * float(size);
    int col = clamp(int(floor((sc / ma + 1.0) * half_size)), 0, size - 1);
    int row = clamp(int(floor((tc / ma + 1.0) * half_size)), 0, size - 1);
    return ivec3(col, row, face);
}

// Radial depth camera i's depth map holds along world direction v (from its centre).
float vdtm_camera_depth(int i, vec3 v)
{
    ivec3 t = vdtm_cube_texel(v, u_depth_size);
    return texelFetch(u_depth_maps, ivec3(t.x, t.y, 6 * u_slot[i] + t.z), 0).r;
}

#if defined VDTM_CUBIC_CAPTURES
// Texel (col, row) of capture slot `layer`, the column wrapped (longitude), the row clamped.
vec3 vdtm_capture_texel(int col, int row, int layer, ivec2 size)
{
    col = col < 0 ? col + size.x : (col >= size.x ? col - size.x : col);
    return texelFetch(u_images, ivec3(col, clamp(row, 0, size.y - 1), layer), 0).rgb;
}

// Catmull-Rom weights of the taps at offsets -1, 0, 1, 2 from the texel below, f in [0, 1)
// (mrgrid.conventions.filter_taps("catmull-rom", f)).
vec4 vdtm_cubic_weights(float f)
{
    return vec4(f * (-0.5 + f * (1.0 - 0.5 * f)), 1.0 + f * f * (-2.5 + 1.5 * f),
                f * (0.5 + f * (2.0 - 1.5 * f)), f * f * (-0.5 + 0.5 * f));
}
#endif

// Camera i's capture along world direction v (from its centre): rgb linear, a = validity code.
// VDTM_CUBIC_CAPTURES: the colour is Catmull-Rom from the 4 x 4 texels around
// (mrgrid.conventions.filter_taps), clamped to the range of the inner 2 x 2 so that the
// kernel never rings next to the sun's disc (sample_equirect(..., "catmull-rom", clamp=True));
// the validity code stays bilinear.
vec4 vdtm_capture(int i, vec3 v)
{
    vec2 uv = mrgrid_equirect_uv(u_pano_from_world[i] * v);
    vec4 bilinear = textureLod(u_images, vec3(uv, float(u_slot[i])), 0.0);
#if defined VDTM_CUBIC_CAPTURES
    ivec2 size = textureSize(u_images, 0).xy;
    vec2 p = uv * vec2(size) - 0.5;
    vec2 p0 = floor(p);
    vec2 f = p - p0;
    vec4 wx = vdtm_cubic_weights(f.x);
    vec4 wy = vdtm_cubic_weights(f.y);
    ivec2 base = ivec2(p0) - 1;
    vec3 rgb = vec3(0.0);
    vec3 lo = vec3(1.0e30);
    vec3 hi = vec3(-1.0e30);
    for (int j = 0; j < 4; ++j) {
        vec3 row = vec3(0.0);
        for (int k = 0; k < 4; ++k) {
            vec3 t = vdtm_capture_texel(base.x + k, base.y + j, u_slot[i], size);
            row += wx[k] * t;
            if ((j == 1 || j == 2) && (k == 1 || k == 2)) {
                lo = min(lo, t);
                hi = max(hi, t);
            }
        }
        rgb += wy[j] * row;
    }
    return vec4(clamp(rgb, lo, hi), bilinear.a);
#else
    return bilinear;
#endif
}

// Eq. 5: 1 / (distance from camera i's centre to the half-line from the grid point along r + eps).
float vdtm_weight(int i, vec3 r)
{
    vec3 w = u_centre[i] - u_grid_point;
    float t = max(dot(w, r), 0.0);
    return 1.0 / (length(w - t * r) + u_epsilon);
}
