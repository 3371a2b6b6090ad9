// The finger-width test of `regrasp.foliation.constraints.object_widths_along` on a mesh:
// for each grasp, the extent along its closing axis (y) of the vertices inside the pads'
// swept slab (|x| <= half_length, |z| <= half_height about the grasp origin). Thousands of
// grasps against a perceived object's tens of thousands of vertices: plain loops here.
#pragma once

#include <cmath>
#include <limits>

namespace regrasp {

// V: (nv, 3) vertices; G: (ng, 4, 4) row-major grasp frames (same frame as V); lo/hi: (ng,)
// the extreme projections on each grasp's y axis (+inf / -inf: no vertex inside the slab).
inline void slab_extents(const double* V, int nv, const double* G, int ng, double half_length, double half_height,
                         double* lo, double* hi) {
  for (int k = 0; k < ng; ++k) {
    const double* g = G + 16 * k;
    const double ox = g[3], oy = g[7], oz = g[11];
    const double xx = g[0], xy = g[4], xz = g[8];    // column 0: along the fingers
    const double yx = g[1], yy = g[5], yz = g[9];    // column 1: the closing axis
    const double zx = g[2], zy = g[6], zz = g[10];   // column 2: across the fingers
    const double c = yx * ox + yy * oy + yz * oz;
    double l = std::numeric_limits<double>::infinity(), h = -l;
    for (int i = 0; i < nv; ++i) {
      const double dx = V[3 * i] - ox, dy = V[3 * i + 1] - oy, dz = V[3 * i + 2] - oz;
      if (std::abs(dx * xx + dy * xy + dz * xz) > half_length) continue;
      if (std::abs(dx * zx + dy * zy + dz * zz) > half_height) continue;
      const double p = dx * yx + dy * yy + dz * yz + c;
      if (p < l) l = p;
      if (p > h) h = p;
    }
    lo[k] = l;
    hi[k] = h;
  }
}

}  // namespace regrasp
