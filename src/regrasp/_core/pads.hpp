// The antipodal grasp predictor's per-grasp point tests (`regrasp.perception.antipodal`,
// `regrasp.grasps.pad_contact_points`): tens of thousands of candidate grasp frames, each
// against the thousands of points of a completed object or of the scene. In numpy they ran
// as chunked (grasps x points) arrays; here each grasp visits only the points of a uniform
// grid's cells that its boxes overlap, and stops at the first point that decides it.
//
// Frames are row-major: a (3,3) rotation R whose columns are the grasp axes (x along the
// fingers, y the closing axis, z across), or a (4,4) pose with that rotation and the origin
// in its last column. A point p's grasp-frame coordinate j is sum_i (p_i - o_i) R_ij, in
// the same order of operations as the numpy code it replaces.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace regrasp {

// Points bucketed in a dense uniform grid over their bounding box (at most ~64 cells a side).
struct PointGrid {
  const double* pts = nullptr;
  double lo[3] = {0, 0, 0};
  double cell = 1.0;
  int n[3] = {1, 1, 1};
  std::vector<int> start;  // (cells + 1) offsets into `order`
  std::vector<int> order;  // point indices, grouped by cell, ascending within a cell

  PointGrid(const double* p, int np, double cell_hint) : pts(p) {
    double hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::numeric_limits<double>::infinity();
      hi[a] = -lo[a];
    }
    for (int i = 0; i < np; ++i)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], p[3 * i + a]);
        hi[a] = std::max(hi[a], p[3 * i + a]);
      }
    if (np == 0)
      for (int a = 0; a < 3; ++a) lo[a] = hi[a] = 0.0;
    double extent = 0.0;
    for (int a = 0; a < 3; ++a) extent = std::max(extent, hi[a] - lo[a]);
    cell = std::max({cell_hint, extent / 64.0, 1e-6});
    for (int a = 0; a < 3; ++a) n[a] = static_cast<int>((hi[a] - lo[a]) / cell) + 1;
    const int cells = n[0] * n[1] * n[2];
    start.assign(cells + 1, 0);
    std::vector<int> key(np);
    for (int i = 0; i < np; ++i) {
      key[i] = index(coord(p[3 * i], 0), coord(p[3 * i + 1], 1), coord(p[3 * i + 2], 2));
      ++start[key[i] + 1];
    }
    for (int c = 0; c < cells; ++c) start[c + 1] += start[c];
    order.resize(np);
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < np; ++i) order[fill[key[i]]++] = i;
  }

  int coord(double v, int a) const {
    const int c = static_cast<int>(std::floor((v - lo[a]) / cell));
    return std::min(std::max(c, 0), n[a] - 1);
  }
  int index(int i, int j, int k) const { return (i * n[1] + j) * n[2] + k; }

  // Calls f(point index) for the points of every cell that overlaps the box (grasp frame:
  // centre c, half-extents h; rotation R row-major, columns the axes; origin o) until f returns
  // true; returns whether it did. A cell is skipped only when it lies wholly outside the box's
  // slab along one of the box's axes (every point lies within its own cell's cube).
  template <class F>
  bool any_in_box(const double* R, const double* o, const double* c, const double* h, double pad, F&& f) const {
    double wc[3], a[3], b[3];
    for (int i = 0; i < 3; ++i) {
      double reach = pad;
      wc[i] = o[i];
      for (int j = 0; j < 3; ++j) {
        wc[i] += R[3 * i + j] * c[j];
        reach += std::abs(R[3 * i + j]) * h[j];
      }
      a[i] = wc[i] - reach;
      b[i] = wc[i] + reach;
    }
    int c0[3], c1[3];
    for (int d = 0; d < 3; ++d) {
      if (b[d] < lo[d] || a[d] > lo[d] + n[d] * cell) return false;
      c0[d] = coord(a[d], d);
      c1[d] = coord(b[d], d);
    }
    double spread[3];  // a cell's half-width along each box axis
    for (int j = 0; j < 3; ++j)
      spread[j] = 0.5 * cell * (std::abs(R[j]) + std::abs(R[3 + j]) + std::abs(R[6 + j])) + pad;
    for (int i = c0[0]; i <= c1[0]; ++i)
      for (int j = c0[1]; j <= c1[1]; ++j)
        for (int k = c0[2]; k <= c1[2]; ++k) {
          const double d0 = lo[0] + (i + 0.5) * cell - wc[0], d1 = lo[1] + (j + 0.5) * cell - wc[1],
                       d2 = lo[2] + (k + 0.5) * cell - wc[2];
          bool out = false;
          for (int ax = 0; ax < 3 && !out; ++ax)
            out = std::abs(d0 * R[ax] + d1 * R[3 + ax] + d2 * R[6 + ax]) > h[ax] + spread[ax];
          if (out) continue;
          const int cc = index(i, j, k);
          for (int s = start[cc]; s < start[cc + 1]; ++s)
            if (f(order[s])) return true;
        }
    return false;
  }
};

// `AntipodalGraspPredictor._clear_of_points` without the solid's lattice test: free[k] stays 1
// when no point lies strictly inside any of the nb boxes (grasp frame: centres C, half-extents
// H, (nb,3)) of candidate k (rotation R[k] (3,3), origin O[k]). A box separated from the convex
// hull `hull` (nh vertices, a convex set holding every point; nh = 0: none) along one of its
// axes is clear without a look at the points. Candidates with free[k] == 0 on entry are skipped.
inline void boxes_clear(const double* P, int np, const double* hull, int nh, const double* R, const double* O, int K,
                        const double* C, const double* H, int nb, double cell, std::uint8_t* free) {
  if (np == 0) return;
  PointGrid grid(P, np, cell);
  for (int k = 0; k < K; ++k) {
    if (!free[k]) continue;
    const double* r = R + 9 * k;
    const double* o = O + 3 * k;
    double hlo[3] = {0, 0, 0}, hhi[3] = {0, 0, 0};
    if (nh > 0) {  // the hull's extent along each grasp axis, relative to the origin
      double shift[3];
      for (int j = 0; j < 3; ++j) {
        shift[j] = o[0] * r[j] + o[1] * r[3 + j] + o[2] * r[6 + j];
        hlo[j] = std::numeric_limits<double>::infinity();
        hhi[j] = -hlo[j];
      }
      for (int v = 0; v < nh; ++v)
        for (int j = 0; j < 3; ++j) {
          const double p = hull[3 * v] * r[j] + hull[3 * v + 1] * r[3 + j] + hull[3 * v + 2] * r[6 + j];
          hlo[j] = std::min(hlo[j], p);
          hhi[j] = std::max(hhi[j], p);
        }
      for (int j = 0; j < 3; ++j) {
        hlo[j] -= shift[j];
        hhi[j] -= shift[j];
      }
    }
    for (int b = 0; b < nb && free[k]; ++b) {
      const double* c = C + 3 * b;
      const double* h = H + 3 * b;
      if (nh > 0) {
        bool apart = false;
        for (int j = 0; j < 3; ++j) apart |= (hlo[j] - c[j] >= h[j]) || (hhi[j] - c[j] <= -h[j]);
        if (apart) continue;
      }
      double wc[3];  // the box centre in the world
      for (int i = 0; i < 3; ++i) wc[i] = o[i] + r[3 * i] * c[0] + r[3 * i + 1] * c[1] + r[3 * i + 2] * c[2];
      const bool hit = grid.any_in_box(r, o, c, h, 1e-9, [&](int i) {
        const double d0 = P[3 * i] - wc[0], d1 = P[3 * i + 1] - wc[1], d2 = P[3 * i + 2] - wc[2];
        for (int j = 0; j < 3; ++j)
          if (!(std::abs(d0 * r[j] + d1 * r[3 + j] + d2 * r[6 + j]) < h[j])) return false;
        return true;
      });
      if (hit) free[k] = 0;
    }
  }
}

// `regrasp.perception.antipodal.pads_seat` for K poses G (K,4,4) against surface points P and
// normals N (np,3), all in one frame: seat[k] = 1 when the grasp is held still (or not judged).
// Footprint: x in [x_lo, x_hi], |y| <= half_open, |z| <= half_z (grasp frame, inclusive).
inline void pads_seat(const double* G, int K, const double* P, const double* N, int np, double x_lo, double x_hi,
                      double half_z, double half_open, double compliance, double cos_cone, double cell,
                      std::uint8_t* seat) {
  PointGrid grid(P, np, cell);
  std::vector<int> idx;
  std::vector<double> loc;
  for (int k = 0; k < K; ++k) {
    const double* g = G + 16 * k;
    const double r[9] = {g[0], g[1], g[2], g[4], g[5], g[6], g[8], g[9], g[10]};
    const double o[3] = {g[3], g[7], g[11]};
    const double c[3] = {0.5 * (x_lo + x_hi), 0.0, 0.0};
    const double h[3] = {0.5 * (x_hi - x_lo), half_open, half_z};
    idx.clear();
    loc.clear();
    grid.any_in_box(r, o, c, h, 1e-9, [&](int i) {
      const double d0 = P[3 * i] - o[0], d1 = P[3 * i + 1] - o[1], d2 = P[3 * i + 2] - o[2];
      const double z = d0 * r[2] + d1 * r[5] + d2 * r[8];  // the thinnest extent first
      if (!(std::abs(z) <= half_z)) return false;
      const double x = d0 * r[0] + d1 * r[3] + d2 * r[6];
      if (!(x >= x_lo && x <= x_hi)) return false;
      const double y = d0 * r[1] + d1 * r[4] + d2 * r[7];
      if (!(std::abs(y) <= half_open)) return false;
      idx.push_back(i);
      loc.insert(loc.end(), {x, y, z});
      return false;
    });
    const int m = static_cast<int>(idx.size());
    double contact[2][3], normal[2][3];
    bool judged = m > 0;
    for (int side = 0; side < 2 && judged; ++side) {
      const double sign = side == 0 ? 1.0 : -1.0;
      double ymax = -std::numeric_limits<double>::infinity();
      for (int t = 0; t < m; ++t) ymax = std::max(ymax, sign * loc[3 * t + 1]);
      double sum[3] = {0, 0, 0}, nsum[3] = {0, 0, 0};
      int cnt = 0;
      for (int t = 0; t < m; ++t) {
        if (!(sign * loc[3 * t + 1] >= ymax - compliance)) continue;
        ++cnt;
        for (int a = 0; a < 3; ++a) {
          sum[a] += loc[3 * t + a];
          nsum[a] += N[3 * idx[t] + a];
        }
      }
      double len = 0.0;
      for (int j = 0; j < 3; ++j) {  // the mean normal in the grasp frame: R^T n
        normal[side][j] = r[j] * nsum[0] + r[3 + j] * nsum[1] + r[6 + j] * nsum[2];
        len += normal[side][j] * normal[side][j];
        contact[side][j] = sum[j] / cnt;
      }
      len = std::sqrt(len);
      if (!(len > 0.0) || !std::isfinite(len)) judged = false;
      for (int j = 0; j < 3; ++j) normal[side][j] /= len;
    }
    if (!judged) {
      seat[k] = 1;
      continue;
    }
    double u[3], len = 0.0;
    for (int j = 0; j < 3; ++j) {
      u[j] = contact[0][j] - contact[1][j];
      len += u[j] * u[j];
    }
    len = std::sqrt(len);
    if (!(len > 0.0)) {
      seat[k] = 1;
      continue;
    }
    double a0 = 0.0, a1 = 0.0;
    for (int j = 0; j < 3; ++j) {
      u[j] /= len;
      a0 += u[j] * normal[0][j];
      a1 += u[j] * normal[1][j];
    }
    seat[k] = (a0 >= cos_cone) && (-a1 >= cos_cone);
  }
}

// `regrasp.grasps.pad_contact_points`: per pose G[k] (4,4), the midpoint of the two pads'
// patch centroids projected on the grasp's y = 0 plane, in the points' frame; NaN where a pad
// touches nothing. The footprint is x in [x_lo, x_hi], |z| <= half_z (unbounded along y).
inline void pad_contacts(const double* G, int K, const double* P, int np, double x_lo, double x_hi, double half_z,
                         double band, double* out) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> loc;
  for (int k = 0; k < K; ++k) {
    const double* g = G + 16 * k;
    const double r[9] = {g[0], g[1], g[2], g[4], g[5], g[6], g[8], g[9], g[10]};
    const double o[3] = {g[3], g[7], g[11]};
    double shift[3];
    for (int j = 0; j < 3; ++j) shift[j] = o[0] * r[j] + o[1] * r[3 + j] + o[2] * r[6 + j];
    loc.clear();
    for (int i = 0; i < np; ++i) {
      const double* p = P + 3 * i;
      const double x = p[0] * r[0] + p[1] * r[3] + p[2] * r[6] - shift[0];
      const double z = p[0] * r[2] + p[1] * r[5] + p[2] * r[8] - shift[2];
      if (!(x >= x_lo && x <= x_hi && std::abs(z) <= half_z)) continue;
      const double y = p[0] * r[1] + p[1] * r[4] + p[2] * r[7] - shift[1];
      loc.insert(loc.end(), {x, y, z});
    }
    const int m = static_cast<int>(loc.size() / 3);
    if (m == 0) {
      for (int j = 0; j < 3; ++j) out[3 * k + j] = nan;
      continue;
    }
    double cx[2], cz[2];
    for (int side = 0; side < 2; ++side) {
      const double sign = side == 0 ? 1.0 : -1.0;
      double outer = -std::numeric_limits<double>::infinity();
      for (int t = 0; t < m; ++t) outer = std::max(outer, sign * loc[3 * t + 1]);
      double sx = 0.0, sz = 0.0;
      int cnt = 0;
      for (int t = 0; t < m; ++t) {
        if (!(sign * loc[3 * t + 1] >= outer - band)) continue;
        ++cnt;
        sx += loc[3 * t];
        sz += loc[3 * t + 2];
      }
      cx[side] = sx / cnt;
      cz[side] = sz / cnt;
    }
    const double xz[2] = {0.5 * (cx[0] + cx[1]), 0.5 * (cz[0] + cz[1])};
    for (int i = 0; i < 3; ++i) out[3 * k + i] = r[3 * i] * xz[0] + r[3 * i + 2] * xz[1] + o[i];
  }
}

// The lattice half of `_clear_of_points`: free[k] is cleared when one of the nl grasp-frame
// points L (nl,3) of candidate k (rotation R[k], origin O[k]) lies inside a completed shape
// (`CompletedShape.contains`: grid frame F (4,4) row-major, cells cx x cy, heights (nx, ny)).
inline void lattice_clear(const double* R, const double* O, int K, const double* L, int nl, const double* F, double cx,
                          double cy, const double* heights, int nx, int ny, std::uint8_t* free) {
  for (int k = 0; k < K; ++k) {
    if (!free[k]) continue;
    const double* r = R + 9 * k;
    const double* o = O + 3 * k;
    for (int l = 0; l < nl; ++l) {
      const double* p = L + 3 * l;
      double w[3];
      for (int i = 0; i < 3; ++i) w[i] = o[i] + (p[0] * r[3 * i] + p[1] * r[3 * i + 1] + p[2] * r[3 * i + 2]);
      const double d0 = w[0] - F[3], d1 = w[1] - F[7], d2 = w[2] - F[11];
      const double x = d0 * F[0] + d1 * F[4] + d2 * F[8];
      const double y = d0 * F[1] + d1 * F[5] + d2 * F[9];
      const double z = d0 * F[2] + d1 * F[6] + d2 * F[10];
      const double fi = std::floor(x / cx), fj = std::floor(y / cy);
      if (!(fi >= 0 && fi < nx && fj >= 0 && fj < ny && z >= 0)) continue;
      if (z < heights[static_cast<long>(fi) * ny + static_cast<long>(fj)]) {
        free[k] = 0;
        break;
      }
    }
  }
}

}  // namespace regrasp
