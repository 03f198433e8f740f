// The grid of viewpoints and the blend weights (paper Eq. 6, §8), exactly as the desktop's
// mrgrid.grid.GridSpec.cell and online_viewer.dataset.ViewerDataset.blend compute them.
export class Grid {
  constructor(g) {
    this.origin = g.origin;
    this.spacing = g.spacing;
    this.counts = g.counts;
    this.levels = g.levels ?? [50];
    this.nx = g.counts[0];
    this.ny = g.counts[1];
    this.nz = this.levels.length;
    this.is3d = this.nz > 1;
    this.nPoints = this.nx * this.ny * this.nz;
  }

  index(i, j, k = 0) { return i + this.nx * (j + this.ny * k); }

  ijk(index) {
    const i = index % this.nx;
    const j = Math.floor(index / this.nx) % this.ny;
    return [i, j, Math.floor(index / (this.nx * this.ny))];
  }

  position(index) {
    const [i, j, k] = this.ijk(index);
    return [this.origin[0] + i * this.spacing[0], this.origin[1] + j * this.spacing[1], this.levels[k]];
  }

  bounds() {
    const lo = [this.origin[0], this.origin[1], this.levels[0]];
    const hi = [this.origin[0] + (this.nx - 1) * this.spacing[0], this.origin[1] + (this.ny - 1) * this.spacing[1],
      this.levels[this.nz - 1]];
    return [lo, hi];
  }

  clamp(p) {
    const [lo, hi] = this.bounds();
    const q = [p[0], p[1], this.is3d ? p[2] : this.levels[0]];
    return q.map((v, c) => Math.min(Math.max(v, lo[c]), hi[c]));
  }

  /** {base: [i0, j0, k0], frac, indices, weights} of the cell holding p (clamped). */
  cell(p) {
    const q = this.clamp(p);
    const [i0, fx] = axisCell(q[0], this.origin[0], this.spacing[0], this.nx);
    const [j0, fy] = axisCell(q[1], this.origin[1], this.spacing[1], this.ny);
    const [k0, fz] = levelCell(q[2], this.levels);
    const indices = [];
    const weights = [];
    for (const dz of this.is3d ? [0, 1] : [0]) {
      for (const dy of [0, 1]) {
        for (const dx of [0, 1]) {
          const i = Math.min(i0 + dx, this.nx - 1);
          const j = Math.min(j0 + dy, this.ny - 1);
          const k = Math.min(k0 + dz, this.nz - 1);
          let w = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
          if (this.is3d) w *= dz ? fz : 1 - fz;
          indices.push(this.index(i, j, k));
          weights.push(w);
        }
      }
    }
    return { base: [i0, j0, k0], frac: [fx, fy, fz], indices, weights };
  }

  /**
   * [[index, weight], …] to blend at p: corners for which ok(index) fails are dropped and
   * the rest renormalised, sorted by decreasing weight; when none is left, the nearest
   * point (among `candidates`) for which ok holds, with weight 1.
   */
  blend(p, ok, candidates = null) {
    const c = this.cell(p);
    const acc = new Map();
    c.indices.forEach((i, n) => {
      if (c.weights[n] > 0 && ok(i)) acc.set(i, (acc.get(i) ?? 0) + c.weights[n]);
    });
    let total = 0;
    for (const w of acc.values()) total += w;
    if (total <= 0) {
      const nearest = this.nearest(p, ok, candidates);
      return nearest === null ? [] : [[nearest, 1]];
    }
    return [...acc.entries()].map(([i, w]) => [i, w / total]).sort((a, b) => b[1] - a[1] || a[0] - b[0]);
  }

  nearest(p, ok, candidates = null) {
    const q = this.clamp(p);
    let best = null;
    let bestD = Infinity;
    for (const i of candidates ?? Array.from({ length: this.nPoints }, (_, n) => n)) {
      if (!ok(i)) continue;
      const c = this.position(i);
      const d = Math.hypot(c[0] - q[0], c[1] - q[1], c[2] - q[2]);
      if (d < bestD) { bestD = d; best = i; }
    }
    return best;
  }
}

function axisCell(x, x0, dx, n) {
  if (n === 1) return [0, 0];
  let u = (x - x0) / dx;
  if (Math.abs(u - Math.round(u)) < 1e-9) u = Math.round(u); // a grid point blends itself alone
  const i0 = Math.min(Math.max(Math.floor(u), 0), n - 2);
  return [i0, Math.min(Math.max(u - i0, 0), 1)];
}

function levelCell(z, levels) {
  if (levels.length === 1) return [0, 0];
  let k0 = 0;
  while (k0 + 1 < levels.length && levels[k0 + 1] <= z) k0++;
  k0 = Math.min(Math.max(k0, 0), levels.length - 2);
  const f = (z - levels[k0]) / (levels[k0 + 1] - levels[k0]);
  return [k0, Math.min(Math.max(f, 0), 1)];
}
