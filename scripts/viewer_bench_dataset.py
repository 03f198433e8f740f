"""Write the viewer benchmark dataset of the demo site (a stand-in until the bake exists).

    .venv/bin/python scripts/viewer_bench_dataset.py OUT [--size small] [--face-size 512]
        [--keep 0.014] [--replicate 41]

Geometry: the demo site's real world (terrain, pond, present-day structures, hills)
and its lost palace, built with the same pure-numpy code as ``mrgrid demo-site``
(``operators.demo_site``; no bpy). The views are NOT the Cycles bake: each grid point's
colour and radial depth cube maps are rasterised with moderngl (EGL) from the full mesh
with vertex colours (terrain albedo, part colours) and a sun, "mr" with the palace and
"real" without, so that the dataset has the demo site's geometry, grid and sizes for
timing the viewer (paper Table II) and for looking at it. Written through the format
(``mrgrid.dataset.write_manifest``): ``mesh.glb`` = the real + virtual mesh simplified
to ``--keep`` of its triangles (fast-simplification, quadric decimation as in the paper,
1.4 % by default) and, beside the dataset, ``full_mesh.glb`` (the unsimplified mesh,
for ``mrgrid bench viewer --full-mesh``; the format has no field for it).

``--replicate N`` also writes ``OUT-NxN``: an N × N grid over the same site whose points
hard-link the files of the nearest original point (for the open-time and memory bench
of a large grid; the views do not match their positions).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mrgrid.conventions import cube_dirs, cube_face_axes, cube_to_strip  # noqa: E402
from mrgrid.dataset import (  # noqa: E402
    ColourEncoding,
    DepthEncoding,
    FileRef,
    Manifest,
    Mesh,
    PointEntry,
    Provenance,
    Site,
    SiteOrigin,
    StepRecord,
    VariantFiles,
    Views,
    ViewVariant,
    write_manifest,
)
from mrgrid.grid import GridSpec  # noqa: E402
from mrgrid.pointfiles import write_colour, write_depth  # noqa: E402

ENU_TO_GLTF = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
SUN = np.array([0.45, -0.35, 0.82]) / np.linalg.norm([0.45, -0.35, 0.82])
PART_COLOURS = {"wall": (0.62, 0.60, 0.55), "roof": (0.25, 0.26, 0.28), "trunk": (0.30, 0.22, 0.14),
                "crown": (0.16, 0.30, 0.12), "stone": (0.55, 0.53, 0.50), "vermilion": (0.62, 0.12, 0.06),
                "plaster": (0.80, 0.78, 0.70), "tile": (0.18, 0.19, 0.21), "ridge": (0.12, 0.12, 0.13),
                "gold": (0.70, 0.52, 0.18), "wood_dark": (0.20, 0.12, 0.07)}


def build_meshes(size: str):
    """(real (v, f, colours), virtual (v, f, colours), options) of the demo site ``size`` preset."""
    from operators.demo_site import flight, ground, palace, site_meshes, terrain
    from operators.demo_site.options import preset

    o = preset(size)
    reach = o.area_m / 2 + o.flight_margin_m
    layout = terrain.make_layout(o.seed, o.terrain_size_m, o.texture_size_m, reach, o.altitude_m, o.n_trees)
    tv, tf, tuv = site_meshes.terrain_mesh(layout, o.terrain_cell_m)
    albedo = ground.ground_albedo(layout, 1024, o.seed)
    px = np.clip((tuv * 1023).round().astype(int), 0, 1023)
    tcol = albedo[1023 - px[:, 1], px[:, 0]]
    mv, mf, _ = site_meshes.mountain_mesh(layout, o.altitude_m)
    wv, wf = site_meshes.water_mesh(layout)
    st = site_meshes.structures_mesh(layout, 0.5)
    parts = [(tv, tf, tcol), (mv, mf, np.full((len(mv), 3), (0.22, 0.30, 0.18))),
             (wv, wf, np.full((len(wv), 3), (0.10, 0.16, 0.20))), _coloured(st)]
    virtual = [_coloured(m, flight.rot_z(rot), (x, y, 0.0)) for _, m, rot, (x, y) in palace.buildings(o.palace_detail)]
    return _concat(parts), _concat(virtual), o


def _coloured(m, rot=None, offset=(0.0, 0.0, 0.0)):
    v = m.vertices if rot is None else m.vertices @ rot.T
    v = v + np.asarray(offset)
    base = np.array([PART_COLOURS.get(p, (0.5, 0.5, 0.5)) for p in m.parts])
    face_col = base[m.part]
    col = np.zeros((len(v), 3))
    col[m.faces.reshape(-1)] = np.repeat(face_col, 3, axis=0)
    if m.colors is not None:
        col = col * m.colors
    return v, m.faces, col


def _concat(meshes):
    vs, fs, cs, n = [], [], [], 0
    for v, f, c in meshes:
        vs.append(v)
        fs.append(f + n)
        cs.append(c)
        n += len(v)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(cs)


class CubeRenderer:
    """Rasterises colour + radial depth cube maps of a vertex-coloured mesh (EGL)."""

    VS = """#version 400
    in vec3 in_position; in vec3 in_colour; in vec3 in_normal;
    uniform mat4 u_mvp; uniform vec3 u_sun;
    out vec3 v_world; out vec3 v_colour;
    void main() { v_world = in_position;
        v_colour = in_colour * (0.30 + 0.70 * abs(dot(normalize(in_normal), u_sun)));
        gl_Position = u_mvp * vec4(in_position, 1.0); }"""
    FS = """#version 400
    in vec3 v_world; in vec3 v_colour; uniform vec3 u_eye;
    layout(location = 0) out vec4 f_colour; layout(location = 1) out float f_depth;
    void main() { f_colour = vec4(v_colour, 1.0); f_depth = length(v_world - u_eye); }"""

    def __init__(self, face_size: int):
        import moderngl

        self.ctx = moderngl.create_standalone_context(backend="egl")
        self.s = face_size
        self.prog = self.ctx.program(vertex_shader=self.VS, fragment_shader=self.FS)
        self.prog["u_sun"].value = tuple(SUN)
        self.colour = self.ctx.renderbuffer((face_size, face_size), 4, dtype="f4")
        self.depth = self.ctx.renderbuffer((face_size, face_size), 1, dtype="f4")
        self.fbo = self.ctx.framebuffer([self.colour, self.depth], self.ctx.depth_renderbuffer((face_size,) * 2))
        self.vaos = {}

    def upload(self, name, v, f, c):
        import trimesh

        n = trimesh.Trimesh(v, f, process=False).vertex_normals
        bufs = [self.ctx.buffer(np.asarray(a, "f4").tobytes()) for a in (v, c, n)]
        ibo = self.ctx.buffer(np.asarray(f, "u4").tobytes())
        self.vaos[name] = self.ctx.vertex_array(self.prog, [(bufs[0], "3f", "in_position"),
                                                            (bufs[1], "3f", "in_colour"),
                                                            (bufs[2], "3f", "in_normal")], ibo, 4)

    def cube(self, centre, names) -> tuple[np.ndarray, np.ndarray]:
        """(linear RGB (6, S, S, 3), radial depth (6, S, S)) at ``centre``; sky = +inf, sky colour."""
        sc, tc, ma = cube_face_axes()
        near, far = 0.5, 20000.0
        proj = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
                         [0, 0, -1, 0]], float)
        colours, depths = [], []
        self.prog["u_eye"].value = tuple(float(x) for x in centre)
        self.ctx.enable(self.ctx.DEPTH_TEST)
        for f in range(6):
            view = np.eye(4)
            view[:3, :3] = np.stack([sc[f], tc[f], -ma[f]])
            view[:3, 3] = -view[:3, :3] @ centre
            self.prog["u_mvp"].write(np.ascontiguousarray((proj @ view).T, dtype="f4").tobytes())
            self.fbo.use()
            self.fbo.clear(0, 0, 0, 0, depth=1.0)
            for name in names:
                self.vaos[name].render()
            rgb = np.frombuffer(self.fbo.read(components=4, attachment=0, dtype="f4"), "f4").reshape(self.s, self.s, 4)
            dep = np.frombuffer(self.fbo.read(components=1, attachment=1, dtype="f4"), "f4").reshape(self.s, self.s)
            colours.append(rgb[..., :3])
            depths.append(np.where(rgb[..., 3] > 0.5, dep, np.inf))
        colour, depth = np.stack(colours), np.stack(depths)
        sky = ~np.isfinite(depth)
        colour[sky] = sky_colour(cube_dirs(self.s)[sky])
        return colour, depth


def sky_colour(dirs: np.ndarray) -> np.ndarray:
    up = np.clip(dirs[..., 2], 0, 1)[..., None]
    sun = np.clip(dirs @ SUN, 0, 1)[..., None] ** 64
    return np.array([0.55, 0.68, 0.90]) * (1 - 0.5 * up) + np.array([0.25, 0.35, 0.55]) * up + 3.0 * sun


def write_glb(path: Path, v: np.ndarray, f: np.ndarray) -> None:
    import trimesh

    from mrgrid.atomic import write_bytes

    write_bytes(path, trimesh.Trimesh(v @ ENU_TO_GLTF.T, f, process=False).export(file_type="glb"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--size", default="small", choices=["tiny", "small", "paper"])
    ap.add_argument("--face-size", type=int, default=512)
    ap.add_argument("--keep", type=float, default=0.014, help="fraction of triangles kept in mesh.glb")
    ap.add_argument("--replicate", type=int, default=0, help="also write OUT-NxN with an N × N grid")
    a = ap.parse_args(argv)
    t0 = time.time()
    (rv, rf, rc), (vv, vf, vc), o = build_meshes(a.size)
    grid = GridSpec.centred((o.area_m, o.area_m), o.grid_spacing_m, o.altitude_m)
    print(f"meshes: real {len(rf)}, virtual {len(vf)} triangles ({time.time() - t0:.1f} s)", flush=True)
    import fast_simplification

    fv, ff = np.concatenate([rv, vv]), np.concatenate([rf, vf + len(rv)])
    sv, sf = fast_simplification.simplify(fv.astype("f4"), ff.astype("i4"), target_reduction=1 - a.keep)
    print(f"simplified to {len(sf)} triangles ({time.time() - t0:.1f} s)", flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    write_glb(a.out / "mesh.glb", sv, sf)
    write_glb(a.out.parent / f"{a.out.name}-full_mesh.glb", fv, ff)
    cr = CubeRenderer(a.face_size)
    cr.upload("real", rv, rf, rc)
    cr.upload("virtual", vv, vf, vc)
    points = []
    for index in range(grid.n_points):
        stem, files = f"points/p{index:04d}", {}
        colour, depth = cr.cube(grid.position(index), ["real", "virtual"])
        write_colour(a.out / f"{stem}.mr.colour.png", "png-srgb8", cube_to_strip(colour))
        write_depth(a.out / f"{stem}.depth.png", "png16-inverse", cube_to_strip(depth), {"near_m": 1.0})
        colour, depth = cr.cube(grid.position(index), ["real"])
        write_colour(a.out / f"{stem}.real.colour.png", "png-srgb8", cube_to_strip(colour))
        write_depth(a.out / f"{stem}.real.depth.png", "png16-inverse", cube_to_strip(depth), {"near_m": 1.0})
        files["mr"] = VariantFiles(FileRef.of(a.out, f"{stem}.mr.colour.png"))
        files["real"] = VariantFiles(FileRef.of(a.out, f"{stem}.real.colour.png"),
                                     FileRef.of(a.out, f"{stem}.real.depth.png"))
        points.append(PointEntry(index, grid.ijk(index), tuple(grid.position(index)), files,
                                 FileRef.of(a.out, f"{stem}.depth.png")))
        print(f"point {index + 1}/{grid.n_points} ({time.time() - t0:.1f} s)", flush=True)
    mesh = Mesh(FileRef.of(a.out, "mesh.glb"), int(len(sf)),
                f"demo site {a.size}: real + virtual, fast-simplification to {a.keep:.1%}")
    manifest = _manifest(grid, a.face_size, tuple(points), mesh, o, a)
    write_manifest(manifest, a.out)
    if a.replicate:
        from online_viewer.replicate import replicate_dataset

        big = replicate_dataset(a.out, a.out.parent / f"{a.out.name}-{a.replicate}x{a.replicate}",
                                (a.replicate, a.replicate))
        print(f"replicated {a.replicate}×{a.replicate} into {big.parent}")
    print(f"done in {time.time() - t0:.1f} s")
    return 0


def _manifest(grid, face_size, points, mesh, o, a) -> Manifest:
    return Manifest(
        site=Site(SiteOrigin(o.lat_deg, o.lon_deg, o.height_m)), grid=grid, face_size=face_size,
        colour=ColourEncoding(), depth=DepthEncoding(encoding="png16-inverse", params={"near_m": 1.0}),
        views=Views((ViewVariant("mr", "Mixed reality"), ViewVariant("real", "Real only")), "mr"),
        points=points, mesh=mesh,
        provenance=Provenance(steps=(StepRecord("viewer-bench-dataset", {"size": a.size, "face_size": face_size,
                                                                          "keep": a.keep}),)))


if __name__ == "__main__":
    sys.exit(main())

