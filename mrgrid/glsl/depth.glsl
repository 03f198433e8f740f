// mrgrid dataset format 1.1: decoding of the integer depth encodings (docs/dataset-format.md).
//
// Include after the #version line (GLSL 3.30+, or GLSL ES 3.00 with highp floats).
// Input `v` is the normalized value sampled from an R16 (png16-*) or R8 (png8-*)
// UNORM texture, i.e. v = code / 65535 or code / 255, with NEAREST filtering (never
// filter depth codes). A viewer holding integer codes (R16UI) passes float(code) / N.
// webp-log12 (N = 4095) and webp-log16 (N = 65535) store code = R + 256 * G of a lossless
// RGB WebP: compute the code from the RGBA8 texel (r + 256 g of the 0…255 values) and call
// mrgrid_depth_webp_log12(code, …) / mrgrid_depth_webp_log16(code, …), or pass
// v = code / N to mrgrid_decode_depth.
// Output: radial distance in metres from the grid point along the texel's direction;
// sky/background decodes to MRGRID_DEPTH_SKY (test with mrgrid_depth_is_sky).
// The encoding ids match mrgrid.encodings.DEPTH_CODECS[...].glsl_id.
// Define MRGRID_DEPTH_NO_UNIFORMS before including to use only the explicit-parameter
// functions.

const float MRGRID_DEPTH_SKY = 1.0e30;
const int MRGRID_DEPTH_PNG16_INVERSE = 1;
const int MRGRID_DEPTH_PNG16_LINEAR = 2;
const int MRGRID_DEPTH_PNG8_LINEAR = 3;
const int MRGRID_DEPTH_WEBP_LOG12 = 4;
const int MRGRID_DEPTH_WEBP_LOG16 = 5;

// The stored integer code of a normalized sample (exact for UNORM textures).
float mrgrid_depth_code(float v, float max_code) {
    return floor(v * max_code + 0.5);
}

// png16-inverse: code 0 = sky, else d = 65535 * near_m / code.
float mrgrid_depth_png16_inverse(float v, float near_m) {
    float code = mrgrid_depth_code(v, 65535.0);
    return code < 0.5 ? MRGRID_DEPTH_SKY : near_m * (65535.0 / code);
}

// Linear encodings: code max_code = sky, else d = near + code * (far - near) / (max_code - 1).
float mrgrid_depth_linear(float v, float max_code, float near_m, float far_m) {
    float code = mrgrid_depth_code(v, max_code);
    if (code > max_code - 0.5) {
        return MRGRID_DEPTH_SKY;
    }
    return near_m + code * ((far_m - near_m) / (max_code - 1.0));
}

float mrgrid_depth_png16_linear(float v, float near_m, float far_m) {
    return mrgrid_depth_linear(v, 65535.0, near_m, far_m);
}

float mrgrid_depth_png8_linear(float v, float near_m, float far_m) {
    return mrgrid_depth_linear(v, 255.0, near_m, far_m);
}

// Log encodings: the integer code 0…max_code (as a float; R + 256 * G of the texel),
// max_code = sky, else d = near_m * (far_m / near_m)^(code / (max_code - 1)).
float mrgrid_depth_log(float code, float max_code, float near_m, float far_m) {
    float c = floor(code + 0.5);
    if (c > max_code - 0.5) {
        return MRGRID_DEPTH_SKY;
    }
    return near_m * exp2((c / (max_code - 1.0)) * log2(far_m / near_m));
}

// webp-log12: code 0…4095, 4095 = sky, else d = near_m * (far_m / near_m)^(code / 4094).
float mrgrid_depth_webp_log12(float code, float near_m, float far_m) {
    return mrgrid_depth_log(code, 4095.0, near_m, far_m);
}

// webp-log16: code 0…65535, 65535 = sky, else d = near_m * (far_m / near_m)^(code / 65534).
float mrgrid_depth_webp_log16(float code, float near_m, float far_m) {
    return mrgrid_depth_log(code, 65535.0, near_m, far_m);
}

bool mrgrid_depth_is_sky(float d) {
    return d >= 0.5 * MRGRID_DEPTH_SKY;
}

#ifndef MRGRID_DEPTH_NO_UNIFORMS
uniform int u_depth_encoding;   // glsl_id of the manifest's depth.encoding
uniform float u_depth_near_m;   // depth.params.near_m
uniform float u_depth_far_m;    // depth.params.far_m (linear and log encodings)

// Decode with the manifest's encoding and parameters set as uniforms
// (v = code / N: N = 65535 png16-* and webp-log16, 255 png8-linear, 4095 webp-log12).
float mrgrid_decode_depth(float v) {
    if (u_depth_encoding == MRGRID_DEPTH_PNG16_INVERSE) {
        return mrgrid_depth_png16_inverse(v, u_depth_near_m);
    }
    if (u_depth_encoding == MRGRID_DEPTH_PNG16_LINEAR) {
        return mrgrid_depth_png16_linear(v, u_depth_near_m, u_depth_far_m);
    }
    if (u_depth_encoding == MRGRID_DEPTH_WEBP_LOG12) {
        return mrgrid_depth_webp_log12(mrgrid_depth_code(v, 4095.0), u_depth_near_m, u_depth_far_m);
    }
    if (u_depth_encoding == MRGRID_DEPTH_WEBP_LOG16) {
        return mrgrid_depth_webp_log16(mrgrid_depth_code(v, 65535.0), u_depth_near_m, u_depth_far_m);
    }
    return mrgrid_depth_png8_linear(v, u_depth_near_m, u_depth_far_m);
}
#endif
