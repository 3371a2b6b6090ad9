// Conservative sphere covers: a cheap exact test before Coal's narrow phase.
//
// A cover is a binary tree of balls over a shape's convex hull. The hull is cut by
// axis-aligned boxes (in its principal frame), recursively; each piece (hull ∩ box) is a
// convex polytope and its node's ball contains every vertex of the piece, hence the piece;
// a node's children split its piece, and the leaves' pieces make up the hull. So a ball
// clear of an obstacle clears its whole subtree, and when every ball on some cut of the
// tree is clear, the hull (and the mesh inside it) is clear: exact, not approximate. A
// pair whose leaf balls touch is left to Coal, as before.
//
// The vertices of hull ∩ box are among: hull vertices in the box, box corners in the
// hull, hull edges crossing the box's faces, and box edges crossing hull facets. A
// ball over all those candidates (a superset only enlarges it) contains the piece. A
// piece is split again while its ball sticks out of the hull by more than kSlack.
#pragma once

#include <coal/shape/convex.h>
#include <coal/shape/geometric_shapes.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

namespace regrasp {

struct SphereNode {
  Eigen::Vector3d c;  // in the geometry's frame
  double r;
  int left = -1, right = -1;  // children, or -1 at a leaf (right == left: one child)
};

struct SphereTree {
  std::vector<SphereNode> nodes;  // nodes[0] is the root
  int leaves = 0;
};

class CoverBuilder {
 public:
  // How far (m) a leaf's ball may stick out of the hull; a bound on how close a pair's
  // hulls must come before Coal is asked at all.
  static constexpr double kSlack = 0.01;
  static constexpr int kMaxLeaves = 256;  // split towards at most this many leaves per shape
  static constexpr double kEps = 1e-9;    // m: inclusion tolerance of the candidate tests
  static constexpr double kGrow = 1e-6;   // m: added to every radius, far above rounding
  static constexpr size_t kKept = 256;    // covers remembered process-wide

  // The cover of the convex hull of `pts` (geometry frame), or null when the points span
  // no volume (flat or degenerate: the shape is checked with Coal alone). Kept process-wide
  // by the points (the last kKept shapes' covers): a robot built again, or an object set
  // again, reuses its covers instead of recomputing them.
  static std::shared_ptr<const SphereTree> build(const std::vector<Eigen::Vector3d>& pts) {
    static std::mutex lock;
    static std::map<std::vector<double>, std::shared_ptr<const SphereTree>> made;
    std::vector<double> key(3 * pts.size());
    for (size_t i = 0; i < pts.size(); ++i)
      for (int k = 0; k < 3; ++k) key[3 * i + k] = pts[i](k);
    {
      std::lock_guard<std::mutex> hold(lock);
      auto it = made.find(key);
      if (it != made.end()) return it->second;
    }
    auto tree = compute(pts);
    if (tree) {
      std::lock_guard<std::mutex> hold(lock);
      if (made.size() >= kKept) made.clear();  // shapes in use keep their own references
      made[key] = tree;
    }
    return tree;
  }

 private:
  static std::shared_ptr<const SphereTree> compute(const std::vector<Eigen::Vector3d>& pts) {
    if (pts.size() < 4) return nullptr;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : pts) mean += p;
    mean /= (double)pts.size();
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov / (double)pts.size());
    const Eigen::Vector3d ev = eig.eigenvalues();
    if (!(ev(2) > 0.0) || !(ev(0) > 1e-10 * ev(2))) return nullptr;  // qhull needs a solid set
    const Eigen::Matrix3d R = eig.eigenvectors();  // principal frame: cuts follow the shape's axes
    auto local = std::make_shared<std::vector<coal::Vec3s>>();
    local->reserve(pts.size());
    for (const auto& p : pts) local->push_back(R.transpose() * (p - mean));
    std::unique_ptr<coal::ConvexBase> hull;
    try {
      hull.reset(coal::ConvexBase::convexHull(local, (unsigned)local->size(), true, "Qt"));
    } catch (const std::exception&) {
      return nullptr;
    }
    auto* tri = dynamic_cast<coal::Convex<coal::Triangle>*>(hull.get());
    if (tri == nullptr || tri->num_polygons < 4) return nullptr;
    CoverBuilder b(*tri);
    auto tree = b.run();
    for (SphereNode& n : tree->nodes) n.c = R * n.c + mean;  // back to the geometry frame
    return tree;
  }

 public:
  // The points whose hull is the shape (primitives: a polytope that contains them).
  static std::vector<Eigen::Vector3d> box_points(const Eigen::Vector3d& half) {
    std::vector<Eigen::Vector3d> out;
    for (int k = 0; k < 8; ++k)
      out.emplace_back((k & 1 ? 1 : -1) * half(0), (k & 2 ? 1 : -1) * half(1), (k & 4 ? 1 : -1) * half(2));
    return out;
  }
  // A prism whose polygon's edges are tangent to the cylinder's circle: it contains the cylinder.
  static std::vector<Eigen::Vector3d> cylinder_points(double radius, double half_length, int sides = 24) {
    const double R = radius / std::cos(M_PI / sides);
    std::vector<Eigen::Vector3d> out;
    for (int k = 0; k < sides; ++k) {
      const double a = 2.0 * M_PI * k / sides;
      out.emplace_back(R * std::cos(a), R * std::sin(a), -half_length);
      out.emplace_back(R * std::cos(a), R * std::sin(a), half_length);
    }
    return out;
  }
  static std::shared_ptr<const SphereTree> single(double radius) {
    auto tree = std::make_shared<SphereTree>();
    tree->nodes.push_back(SphereNode{Eigen::Vector3d::Zero(), radius + kGrow});
    tree->leaves = 1;
    return tree;
  }

 private:
  using V3 = Eigen::Vector3d;
  std::vector<V3> V_;                       // hull vertices
  std::vector<std::array<int, 2>> E_;       // hull edges (of the triangulation)
  std::vector<V3> n_;                       // facet outward normals
  std::vector<double> d_;                   // facet offsets: n.x <= d inside
  std::vector<V3> flo_, fhi_;               // facet bounding boxes
  std::vector<V3> dirs_;                    // directions a ball's overhang is sampled along

  struct Piece {
    V3 lo, hi;  // the candidates' bounding box (contains the piece)
    V3 c;
    double r, over;
    std::vector<int> v, e, f;  // the hull's vertices, edges and facets that can meet the box
    int node;
  };

  explicit CoverBuilder(const coal::Convex<coal::Triangle>& hull) {
    const auto& pts = *hull.points;
    for (unsigned i = 0; i < hull.num_points; ++i) V_.push_back(pts[i]);
    V3 centre = V3::Zero();
    for (const V3& p : V_) centre += p;
    centre /= (double)V_.size();
    const auto& polys = *hull.polygons;
    for (unsigned k = 0; k < hull.num_polygons; ++k) {
      const int a = (int)polys[k][0], b = (int)polys[k][1], c = (int)polys[k][2];
      V3 n = (V_[b] - V_[a]).cross(V_[c] - V_[a]);
      const double len = n.norm();
      if (!(len > 1e-15)) continue;  // a sliver's plane is its neighbours'
      n /= len;
      if (n.dot(centre - V_[a]) > 0.0) n = -n;  // outward
      n_.push_back(n);
      d_.push_back(n.dot(V_[a]));
      flo_.push_back(V_[a].cwiseMin(V_[b]).cwiseMin(V_[c]));
      fhi_.push_back(V_[a].cwiseMax(V_[b]).cwiseMax(V_[c]));
      for (auto [x, y] : {std::array<int, 2>{a, b}, {b, c}, {c, a}}) E_.push_back({std::min(x, y), std::max(x, y)});
    }
    std::sort(E_.begin(), E_.end());
    E_.erase(std::unique(E_.begin(), E_.end()), E_.end());
    const int nd = 64;  // Fibonacci sphere
    for (int k = 0; k < nd; ++k) {
      const double z = 1.0 - 2.0 * (k + 0.5) / nd, phi = (k + 0.5) * M_PI * (3.0 - std::sqrt(5.0));
      const double s = std::sqrt(1.0 - z * z);
      dirs_.emplace_back(s * std::cos(phi), s * std::sin(phi), z);
    }
  }

  bool in_box(const V3& x, const V3& lo, const V3& hi) const {
    return (x.array() >= lo.array() - kEps).all() && (x.array() <= hi.array() + kEps).all();
  }
  bool in_hull(const V3& x) const {
    for (size_t f = 0; f < n_.size(); ++f)
      if (n_[f].dot(x) > d_[f] + kEps) return false;
    return true;
  }
  // How far the ball sticks out of the hull: the largest facet-plane distance of points
  // sampled on it, over the facets near the ball (a heuristic for when to split; the
  // cover's soundness does not rest on it).
  double overhang(const V3& c, double r) const {
    near_.clear();
    const V3 lo = c.array() - r, hi = c.array() + r;
    for (size_t f = 0; f < n_.size(); ++f)
      if ((flo_[f].array() <= hi.array()).all() && (fhi_[f].array() >= lo.array()).all()) near_.push_back((int)f);
    double worst = 0.0;
    for (const V3& u : dirs_) {
      const V3 x = c + r * u;
      double out = -1e300;  // inside every near plane: no overhang there
      for (int f : near_) out = std::max(out, n_[f].dot(x) - d_[f]);
      worst = std::max(worst, out);
    }
    return worst;
  }

  // The piece hull ∩ [lo, hi], restricted to the parent's sets; false when it is empty.
  bool make(const V3& lo, const V3& hi, const Piece* parent, Piece& out) const {
    out.v.clear(), out.e.clear(), out.f.clear();
    const V3 lo_e = lo.array() - kEps, hi_e = hi.array() + kEps;
    auto each = [&](const std::vector<int>* from, size_t n, auto fn) {
      if (from) for (int i : *from) fn(i);
      else for (size_t i = 0; i < n; ++i) fn((int)i);
    };
    each(parent ? &parent->v : nullptr, V_.size(), [&](int i) { if (in_box(V_[i], lo, hi)) out.v.push_back(i); });
    each(parent ? &parent->e : nullptr, E_.size(), [&](int i) {
      const V3 a = V_[E_[i][0]].cwiseMin(V_[E_[i][1]]), b = V_[E_[i][0]].cwiseMax(V_[E_[i][1]]);
      if ((a.array() <= hi_e.array()).all() && (b.array() >= lo_e.array()).all()) out.e.push_back(i);
    });
    each(parent ? &parent->f : nullptr, n_.size(), [&](int i) {
      if ((flo_[i].array() <= hi_e.array()).all() && (fhi_[i].array() >= lo_e.array()).all()) out.f.push_back(i);
    });
    std::vector<V3>& cand = cand_;
    cand.clear();
    for (int i : out.v) cand.push_back(V_[i]);
    for (int k = 0; k < 8; ++k) {
      const V3 x((k & 1 ? hi : lo)(0), (k & 2 ? hi : lo)(1), (k & 4 ? hi : lo)(2));
      if (in_hull(x)) cand.push_back(x);
    }
    for (int i : out.e) {  // hull edges through the box's faces
      const V3& a = V_[E_[i][0]];
      const V3 d = V_[E_[i][1]] - a;
      for (int ax = 0; ax < 3; ++ax) {
        if (!(std::abs(d(ax)) > 1e-15)) continue;
        for (double plane : {lo(ax), hi(ax)}) {
          const double t = (plane - a(ax)) / d(ax);
          if (t < -kEps || t > 1.0 + kEps) continue;
          V3 x = a + t * d;
          x(ax) = plane;
          if (in_box(x, lo, hi)) cand.push_back(x);
        }
      }
    }
    for (int ax = 0; ax < 3; ++ax) {  // box edges through the hull's facets
      const int o1 = (ax + 1) % 3, o2 = (ax + 2) % 3;
      const double length = hi(ax) - lo(ax);
      for (double u : {lo(o1), hi(o1)}) {
        for (double w : {lo(o2), hi(o2)}) {
          V3 p;
          p(o1) = u, p(o2) = w, p(ax) = lo(ax);
          // the edge p + t length e_ax, t in [0, 1], clipped by the facets that can meet
          // the box: every facet's halfspace holds the whole hull, so the clip is exact
          // where a facet crosses the edge, and only longer (more candidates) elsewhere
          double t_in = 0.0, t_out = 1.0;
          bool misses = false;
          for (int f : out.f) {
            const double g = n_[f].dot(p) - d_[f], s = n_[f](ax) * length;
            if (std::abs(s) <= 1e-15) {
              if (g > kEps) misses = true;
              continue;
            }
            const double t = -g / s;
            if (s > 0) t_out = std::min(t_out, t);
            else t_in = std::max(t_in, t);
          }
          if (misses || t_in > t_out + kEps) continue;
          for (double t : {t_in, t_out}) {
            V3 x = p;
            x(ax) = lo(ax) + t * length;
            cand.push_back(x);
          }
        }
      }
    }
    if (cand.empty()) return false;
    out.lo = cand[0], out.hi = cand[0];
    for (const V3& x : cand) out.lo = out.lo.cwiseMin(x), out.hi = out.hi.cwiseMax(x);
    // a small ball over the candidates: Badoiu-Clarkson steps, then the exact radius
    V3 c = 0.5 * (out.lo + out.hi);
    for (int it = 1; it < 40; ++it) {
      size_t far = 0;
      double best = -1.0;
      for (size_t k = 0; k < cand.size(); ++k) {
        const double d2 = (cand[k] - c).squaredNorm();
        if (d2 > best) best = d2, far = k;
      }
      c += (cand[far] - c) / (it + 1.0);
    }
    double r2 = 0.0;
    for (const V3& x : cand) r2 = std::max(r2, (x - c).squaredNorm());
    out.c = c;
    out.r = std::sqrt(r2);
    out.over = overhang(c, out.r);
    return true;
  }

  std::shared_ptr<SphereTree> run() {
    auto tree = std::make_shared<SphereTree>();
    std::vector<Piece> open(1);  // the leaves, still to split or kept
    V3 lo = V_[0], hi = V_[0];
    for (const V3& p : V_) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    make(lo, hi, nullptr, open[0]);
    auto add_node = [&](Piece& p) {
      p.node = (int)tree->nodes.size();
      tree->nodes.push_back(SphereNode{p.c, p.r + kGrow});
    };
    add_node(open[0]);
    while ((int)open.size() < kMaxLeaves) {
      size_t worst = 0;  // split the piece that sticks out most, across its longest extent
      for (size_t k = 1; k < open.size(); ++k)
        if (open[k].over > open[worst].over) worst = k;
      Piece& w = open[worst];
      const V3 ext = w.hi - w.lo;
      int ax = 0;
      ext.maxCoeff(&ax);
      if (w.over <= kSlack || ext(ax) <= kSlack) break;
      const double mid = 0.5 * (w.lo(ax) + w.hi(ax));
      V3 hi_a = w.hi, lo_b = w.lo;
      hi_a(ax) = mid, lo_b(ax) = mid;
      Piece a, b;
      const bool has_a = make(w.lo, hi_a, &w, a), has_b = make(lo_b, w.hi, &w, b);
      const int parent = w.node;
      std::vector<Piece> kids;
      if (has_a) kids.push_back(std::move(a));
      if (has_b) kids.push_back(std::move(b));
      for (Piece& k : kids) add_node(k);
      if (!kids.empty()) {
        tree->nodes[parent].left = kids[0].node;
        tree->nodes[parent].right = kids.back().node;
      }
      open.erase(open.begin() + worst);
      for (Piece& k : kids) open.push_back(std::move(k));
      if (kids.empty()) break;  // cannot happen (the parent's piece is in one half); stop safely
    }
    tree->leaves = (int)open.size();
    return tree;
  }

  mutable std::vector<V3> cand_;
  mutable std::vector<int> near_;
};

// ---------------------------------------------------------------- tests
// A lower bound on the distance from point p (in b's frame) to shape b: exact for boxes,
// cylinders and spheres, the geometry's local bounding box for anything else.
inline double point_gap(const coal::CollisionGeometry& shape, const Eigen::Vector3d& c_local,
                        const Eigen::Vector3d& h_local, const Eigen::Vector3d& p) {
  switch (shape.getNodeType()) {
    case coal::GEOM_BOX: {
      const auto& box = static_cast<const coal::Box&>(shape);
      return (p.cwiseAbs() - box.halfSide).cwiseMax(0.0).norm() - box.getSweptSphereRadius();
    }
    case coal::GEOM_CYLINDER: {
      const auto& cyl = static_cast<const coal::Cylinder&>(shape);
      const double radial = std::max(std::hypot(p(0), p(1)) - cyl.radius, 0.0);
      const double axial = std::max(std::abs(p(2)) - cyl.halfLength, 0.0);
      return std::hypot(radial, axial) - cyl.getSweptSphereRadius();
    }
    case coal::GEOM_SPHERE: {
      const auto& sph = static_cast<const coal::Sphere&>(shape);
      return p.norm() - sph.radius - sph.getSweptSphereRadius();
    }
    default:
      return ((p - c_local).cwiseAbs() - h_local).cwiseMax(0.0).norm();
  }
}

inline bool is_primitive(const coal::CollisionGeometry& shape) {
  const auto t = shape.getNodeType();
  return t == coal::GEOM_BOX || t == coal::GEOM_CYLINDER || t == coal::GEOM_SPHERE;
}

// Whether the balls of `a` (a cover, its frame mapped into b's by `rel`) are all farther
// than `gap` from shape b: b itself when it is a primitive, else b's own cover when it has
// one, else b's bounding box. True proves the shapes apart by more than `gap`.
inline bool cover_clear(const SphereTree& a, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                        const coal::CollisionGeometry& b_shape, const SphereTree* b_cover,
                        const Eigen::Vector3d& b_c, const Eigen::Vector3d& b_h, double gap,
                        std::vector<std::pair<int, int>>& stack) {
  stack.clear();
  if (b_cover == nullptr || is_primitive(b_shape)) {
    stack.emplace_back(0, 0);
    while (!stack.empty()) {
      const int i = stack.back().first;
      stack.pop_back();
      const SphereNode& n = a.nodes[i];
      if (point_gap(b_shape, b_c, b_h, R * n.c + t) > n.r + gap) continue;
      if (n.left < 0) return false;  // a leaf that may touch: Coal decides
      stack.emplace_back(n.left, 0);
      if (n.right != n.left) stack.emplace_back(n.right, 0);
    }
    return true;
  }
  stack.emplace_back(0, 0);
  while (!stack.empty()) {
    const auto [i, j] = stack.back();
    stack.pop_back();
    const SphereNode& na = a.nodes[i];
    const SphereNode& nb = b_cover->nodes[j];
    const double reach = na.r + nb.r + gap;
    if ((R * na.c + t - nb.c).squaredNorm() > reach * reach) continue;
    const bool a_leaf = na.left < 0, b_leaf = nb.left < 0;
    if (a_leaf && b_leaf) return false;
    if (a_leaf || (!b_leaf && nb.r > na.r)) {
      stack.emplace_back(i, nb.left);
      if (nb.right != nb.left) stack.emplace_back(i, nb.right);
    } else {
      stack.emplace_back(na.left, j);
      if (na.right != na.left) stack.emplace_back(na.right, j);
    }
  }
  return true;
}

}  // namespace regrasp
