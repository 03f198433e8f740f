// The desktop viewer's GLSL (online_viewer/shaders/), turned into GLSL ES 3.00 for WebGL2
// the way online_viewer/gl.py's shader_source does for GLSL 4.00: the stage and the
// #defines go right after the #version line, `#include "x.glsl"` is replaced by that file.
// Only the #version line and the precision statements differ, so a fix to the blend
// reaches both viewers.
import blend from "../../shaders/blend.glsl";
import depth from "../../shaders/depth.glsl";
import ibr from "../../shaders/ibr.glsl";
import live from "../../shaders/live.glsl";
import liveLight from "../../shaders/live_light.glsl";
import liveReceive from "../../shaders/live_receive.glsl";
import liveShadow from "../../shaders/live_shadow.glsl";
import sky from "../../shaders/sky.glsl";

const FILES = {
  "blend.glsl": blend, "depth.glsl": depth, "ibr.glsl": ibr, "sky.glsl": sky,
  "live.glsl": live, "live_light.glsl": liveLight, "live_receive.glsl": liveReceive, "live_shadow.glsl": liveShadow,
};
const PRECISION = "precision highp float;\nprecision highp int;\nprecision highp sampler2DArray;\nprecision highp sampler2DShadow;\n";
/** Fixed attribute locations, so one vertex array serves every program. */
const ATTRIBUTES = ["in_position", "in_normal", "in_uv"];

export function shaderSource(name, stage, defines = {}) {
  const text = FILES[`${name}.glsl`];
  if (text === undefined) throw new Error(`no shader ${name}`);
  const cut = text.indexOf("\n");
  if (!text.slice(0, cut).startsWith("#version")) throw new Error(`${name}.glsl: first line is not #version`);
  const extra = Object.entries(defines).map(([k, v]) => `#define ${k} ${v}\n`).join("");
  const body = text.slice(cut + 1).split("\n")
    .map((line) => (line.startsWith("#include ") ? FILES[line.split('"')[1]] : line)).join("\n");
  return `#version 300 es\n#define ${stage} 1\n${extra}${PRECISION}${body}`;
}

function compile(gl, type, src, label) {
  const sh = gl.createShader(type);
  gl.shaderSource(sh, src);
  gl.compileShader(sh);
  if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) {
    throw new Error(`${label}: ${gl.getShaderInfoLog(sh)}`);
  }
  return sh;
}

/** A linked program of shaders/<name>.glsl with `defines`, its uniform locations in `.u`. */
export function program(gl, name, defines = {}) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, shaderSource(name, "VERTEX_SHADER", defines), `${name} vertex`));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, shaderSource(name, "FRAGMENT_SHADER", defines), `${name} fragment`));
  ATTRIBUTES.forEach((name, i) => gl.bindAttribLocation(p, i, name));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`${name}: ${gl.getProgramInfoLog(p)}`);
  const u = {};
  const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const info = gl.getActiveUniform(p, i);
    const base = info.name.replace(/\[0\]$/, "");
    u[base] = gl.getUniformLocation(p, info.name);
  }
  return { glo: p, u };
}
