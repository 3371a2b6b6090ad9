// Kinematic chain and collision world: the compiled hot path of regrasp.
//
// The chain mirrors a Pinocchio model joint by joint (placement, then the joint's own
// motion), so its body poses equal Pinocchio's oMi. The world holds Coal geometries for
// the robot, the static environment and the manipulated object, and answers "is this
// configuration valid" with an AABB prefilter before Coal's exact narrow phase.
#pragma once

#include <coal/BVH/BVH_model.h>
#include <coal/collision.h>
#include <coal/shape/geometric_shapes.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "spheres.hpp"

namespace regrasp {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

struct Tf {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
  Tf operator*(const Tf& o) const { return Tf{R * o.R, R * o.p + p}; }
  Tf inverse() const { return Tf{R.transpose(), -(R.transpose() * p)}; }
};

inline Tf tf_from_rowmajor(const double* m) {  // a 4x4 row-major homogeneous matrix
  Tf t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.R(r, c) = m[4 * r + c];
    t.p(r) = m[4 * r + 3];
  }
  return t;
}

inline void tf_to_rowmajor(const Tf& t, double* m) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m[4 * r + c] = t.R(r, c);
    m[4 * r + 3] = t.p(r);
  }
  m[12] = m[13] = m[14] = 0.0;
  m[15] = 1.0;
}

enum JointType : int { REVOLUTE = 0, PRISMATIC = 1 };

struct Joint {
  int parent = 0;
  Tf placement;
  int type = REVOLUTE;
  Vec3 axis = Vec3::UnitZ();
  int qidx = -1;  // index in the planning vector, or -1
  int gidx = -1;  // 0 for a finger joint driven by the gripper value, or -1
  double travel = 0.0;  // largest |value| a gripper joint takes (for reach bounds)
};

class Chain {
 public:
  std::vector<Joint> joints;  // joints[0] is the universe (identity)
  int nq = 0;

  void forward(const double* q, double g, std::vector<Tf>& out) const {
    out.resize(joints.size());
    out[0] = Tf();
    for (size_t j = 1; j < joints.size(); ++j) {
      const Joint& jt = joints[j];
      double v = jt.qidx >= 0 ? q[jt.qidx] : (jt.gidx >= 0 ? g : 0.0);
      Tf motion;
      if (jt.type == REVOLUTE) {
        motion.R = Eigen::AngleAxisd(v, jt.axis).toRotationMatrix();
      } else {
        motion.p = jt.axis * v;
      }
      out[j] = out[jt.parent] * jt.placement * motion;
    }
  }

  // 6 x nq world-aligned Jacobian of a point rigidly attached to `body` (at world
  // position `point`): rows 0-2 linear velocity of the point, rows 3-5 angular velocity.
  void point_jacobian(const std::vector<Tf>& bodies, int body, const Vec3& point,
                      double* J /* 6*nq row-major */) const {
    std::fill(J, J + 6 * nq, 0.0);
    int j = body;
    while (j > 0) {
      const Joint& jt = joints[j];
      if (jt.qidx >= 0) {
        // The joint axis in the world is the child frame's axis: oMi = parent*placement*motion,
        // and motion leaves its own axis fixed.
        Vec3 a = bodies[j].R * jt.axis;
        if (jt.type == REVOLUTE) {
          Vec3 lin = a.cross(point - bodies[j].p);
          for (int r = 0; r < 3; ++r) {
            J[r * nq + jt.qidx] += lin(r);
            J[(r + 3) * nq + jt.qidx] += a(r);
          }
        } else {
          for (int r = 0; r < 3; ++r) J[r * nq + jt.qidx] += a(r);
        }
      }
      j = jt.parent;
    }
  }

  bool is_ancestor(int anc, int body) const {
    while (body > 0) {
      if (body == anc) return true;
      body = joints[body].parent;
    }
    return anc == 0;
  }
};

struct Geom {
  int body = 0;  // robot: chain body; env: unused; object: unused
  Tf local;      // robot: in the body; env: in the world; object: in the object frame
  std::shared_ptr<coal::CollisionGeometry> shape;
  Vec3 c_local = Vec3::Zero();  // AABB centre and half extents in the geometry's frame
  Vec3 h_local = Vec3::Zero();
  double radius = 0.0;          // bounding-sphere radius about the geometry frame's origin
  std::shared_ptr<coal::CollisionGeometry> hull;  // convex hull of a mesh (contains it), or null
  std::shared_ptr<const SphereTree> cover;        // balls over the shape's hull (spheres.hpp), or null
  // A mesh that is the whole surface of its hull (closed, convex, wound outward): the solid
  // it bounds is its hull, so a contact with the hull is a contact with the mesh's solid.
  bool hull_is_solid = false;
  // Balls (centre in the geometry's frame, radius) inside such a mesh's solid: one that
  // reaches another solid proves a contact without GJK. Empty for every other shape.
  std::vector<Eigen::Vector4d> inner;
};

// Separating-axis test of two oriented boxes (centre, axes as columns, half extents).
// Conservative: true unless a separating axis is found.
inline bool obb_overlap(const Vec3& ca, const Mat3& Ra, const Vec3& ha, const Vec3& cb, const Mat3& Rb, const Vec3& hb) {
  const Mat3 R = Ra.transpose() * Rb;
  const Vec3 t = Ra.transpose() * (cb - ca);
  Mat3 A = R.cwiseAbs();
  A.array() += 1e-9;
  for (int i = 0; i < 3; ++i)
    if (std::abs(t(i)) > ha(i) + A.row(i).dot(hb)) return false;
  for (int j = 0; j < 3; ++j)
    if (std::abs(t.dot(R.col(j))) > A.col(j).dot(ha) + hb(j)) return false;
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = ha(i1) * A(i2, j) + ha(i2) * A(i1, j);
      const double rb = hb(j1) * A(i, j2) + hb(j2) * A(i, j1);
      if (std::abs(t(i2) * R(i1, j) - t(i1) * R(i2, j)) > ra + rb) return false;
    }
  }
  return true;
}

struct Aabb {
  Vec3 lo, hi;
  bool overlaps(const Aabb& o, double margin = 0.0) const {
    return (lo.array() <= o.hi.array() + margin).all() && (o.lo.array() <= hi.array() + margin).all();
  }
};

inline Aabb world_aabb(const Geom& g, const Tf& T) {
  Vec3 c = T.R * g.c_local + T.p;
  Vec3 h = T.R.cwiseAbs() * g.h_local;
  const double pad = 1e-9;
  return Aabb{c - h - Vec3::Constant(pad), c + h + Vec3::Constant(pad)};
}

// The shape's sphere cover: over its hull for a mesh, over a polytope that contains it
// for a box or cylinder; none for a shape without volume.
inline std::shared_ptr<const SphereTree> make_cover(const Geom& g) {
  const coal::CollisionGeometry& shape = *g.shape;
  switch (shape.getNodeType()) {
    case coal::GEOM_BOX:
      return CoverBuilder::build(CoverBuilder::box_points(static_cast<const coal::Box&>(shape).halfSide));
    case coal::GEOM_CYLINDER: {
      const auto& cyl = static_cast<const coal::Cylinder&>(shape);
      return CoverBuilder::build(CoverBuilder::cylinder_points(cyl.radius, cyl.halfLength));
    }
    case coal::GEOM_SPHERE:
      return CoverBuilder::single(static_cast<const coal::Sphere&>(shape).radius);
    default:
      break;
  }
  const auto* hull = dynamic_cast<const coal::ConvexBase*>(g.hull.get());
  if (hull == nullptr) return nullptr;  // a flat or degenerate mesh: Coal alone
  std::vector<Vec3> pts((*hull->points).begin(), (*hull->points).begin() + hull->num_points);
  return CoverBuilder::build(pts);
}

// Each non-degenerate triangle's plane: unit normal (its winding's), level through the
// triangle's centroid. A sliver spans no plane and has none.
inline std::vector<Eigen::Vector4d> triangle_planes(const coal::BVHModelBase& mesh) {
  const auto& v = *mesh.vertices;
  const auto& tris = *mesh.tri_indices;
  std::vector<Eigen::Vector4d> planes;
  planes.reserve(mesh.num_tris);
  for (unsigned t = 0; t < mesh.num_tris; ++t) {
    const Vec3& a = v[tris[t][0]];
    const Vec3& b = v[tris[t][1]];
    const Vec3& c = v[tris[t][2]];
    const Vec3 n = (b - a).cross(c - a);
    const double len = n.norm();
    if (len < 1e-18) continue;
    const Vec3 u = n / len;
    planes.emplace_back(u(0), u(1), u(2), u.dot((a + b + c) / 3.0));
  }
  return planes;
}

// Whether a mesh's triangles cover its convex hull's whole boundary, so that the solid the
// mesh bounds is that hull. Two tests, both exact up to `tol` (m):
//  - every triangle lies on a supporting plane of its vertex set, its normal outward (no
//    vertex beyond the triangle's own plane): the surface lies in the hull's boundary;
//  - every directed edge is matched by its reverse (vertices welded by position): the
//    surface is closed and consistently wound.
// A closed, outward-wound surface inside a convex body's boundary covers all of it. Any
// mesh that fails (a dent, a hole, an inward or inconsistent winding) keeps its BVH test.
// `planes` are the mesh's triangle_planes.
inline bool mesh_bounds_its_hull(const coal::BVHModelBase& mesh, const std::vector<Eigen::Vector4d>& planes,
                                 double tol = 1e-6) {
  if (!mesh.convex || mesh.num_tris == 0) return false;
  const auto& v = *mesh.vertices;
  const auto& tris = *mesh.tri_indices;
  const auto& hull = *mesh.convex;
  const std::vector<coal::Vec3s>& hp = *hull.points;
  const unsigned nh = hull.num_points;
  for (const auto& pl : planes)  // first: a dented mesh fails here, mostly at once
    for (unsigned h = 0; h < nh; ++h)
      if (pl.head<3>().dot(hp[h]) > pl(3) + tol) return false;
  // weld: the first vertex at each position (to 1 nm) stands for the others
  std::map<std::array<long long, 3>, int> first_at;
  std::vector<int> weld(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    const std::array<long long, 3> key{std::llround(v[i](0) * 1e9), std::llround(v[i](1) * 1e9),
                                       std::llround(v[i](2) * 1e9)};
    weld[i] = first_at.emplace(key, (int)i).first->second;
  }
  std::map<std::pair<int, int>, int> edge_balance;  // (i, j) with i < j: +1 per i->j, -1 per j->i
  for (unsigned t = 0; t < mesh.num_tris; ++t) {
    const int ring[3] = {weld[tris[t][0]], weld[tris[t][1]], weld[tris[t][2]]};
    for (int k = 0; k < 3; ++k) {  // a sliver's edges count too
      const int i = ring[k], j = ring[(k + 1) % 3];
      if (i == j) continue;
      edge_balance[{std::min(i, j), std::max(i, j)}] += i < j ? 1 : -1;
    }
  }
  for (const auto& e : edge_balance)
    if (e.second != 0) return false;
  return true;
}

// Up to kMaxInner balls inside a mesh that bounds its hull, largest first: centres on a
// grid over its box, each ball as large as the nearest triangle plane allows (every
// triangle of such a mesh lies on a supporting plane, wound outward, so the solid is the
// intersection of those half-spaces). A ball whose centre lies within half the radius of
// one already kept adds little and is skipped.
// `planes` are its triangle_planes (all outward).
inline std::vector<Eigen::Vector4d> inner_balls(const std::vector<Eigen::Vector4d>& planes, const Vec3& lo,
                                                const Vec3& hi) {
  constexpr int kGrid = 7, kMaxInner = 8;
  constexpr double kMinRadius = 0.005;  // m: a smaller ball proves few contacts
  std::vector<Eigen::Vector4d> candidates;
  for (int i = 0; i < kGrid; ++i)
    for (int j = 0; j < kGrid; ++j)
      for (int k = 0; k < kGrid; ++k) {
        const Vec3 f((i + 0.5) / kGrid, (j + 0.5) / kGrid, (k + 0.5) / kGrid);
        const Vec3 c = lo.array() + f.array() * (hi - lo).array();
        double r = std::numeric_limits<double>::infinity();
        for (const auto& pl : planes) r = std::min(r, pl(3) - pl.head<3>().dot(c));
        if (r >= kMinRadius) candidates.emplace_back(c(0), c(1), c(2), r - 1e-6);  // held back from rounding
      }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Eigen::Vector4d& x, const Eigen::Vector4d& y) { return x(3) > y(3); });
  std::vector<Eigen::Vector4d> kept;
  for (const auto& c : candidates) {
    bool novel = true;
    for (const auto& k : kept) novel &= (c.head<3>() - k.head<3>()).norm() >= 0.5 * k(3);
    if (novel) kept.push_back(c);
    if ((int)kept.size() == kMaxInner) break;
  }
  return kept;
}

// Distance from a point (in the primitive's frame) to a box, cylinder (axis z) or sphere:
// 0 inside. Infinite for any other shape, so that it never proves a contact.
inline double primitive_distance(const coal::CollisionGeometry& shape, const Vec3& p) {
  switch (shape.getNodeType()) {
    case coal::GEOM_BOX: {
      const Vec3& h = static_cast<const coal::Box&>(shape).halfSide;
      return (p.cwiseAbs() - h).cwiseMax(0.0).norm();
    }
    case coal::GEOM_CYLINDER: {
      const auto& cyl = static_cast<const coal::Cylinder&>(shape);
      const double dr = std::max(0.0, std::hypot(p(0), p(1)) - cyl.radius);
      const double dz = std::max(0.0, std::abs(p(2)) - cyl.halfLength);
      return std::hypot(dr, dz);
    }
    case coal::GEOM_SPHERE:
      return std::max(0.0, p.norm() - static_cast<const coal::Sphere&>(shape).radius);
    default:
      return std::numeric_limits<double>::infinity();
  }
}

inline void finish_geom(Geom& g, bool with_cover) {
  g.shape->computeLocalAABB();
  const coal::AABB& box = g.shape->aabb_local;
  g.c_local = (box.min_ + box.max_) * 0.5;
  g.h_local = (box.max_ - box.min_) * 0.5;
  // bounding radius about the frame origin: farthest AABB corner
  Vec3 far = g.c_local.cwiseAbs() + g.h_local;
  g.radius = far.norm();
  auto* bvh = dynamic_cast<coal::BVHModelBase*>(g.shape.get());
  if (bvh != nullptr && bvh->convex) {
    g.hull = bvh->convex;
    const std::vector<Eigen::Vector4d> planes = triangle_planes(*bvh);
    g.hull_is_solid = mesh_bounds_its_hull(*bvh, planes);
    if (g.hull_is_solid) g.inner = inner_balls(planes, box.min_, box.max_);
  }
  if (with_cover) g.cover = make_cover(g);
}

inline std::shared_ptr<coal::CollisionGeometry> make_primitive(int kind, const double* params) {
  switch (kind) {
    case 0: return std::make_shared<coal::Box>(params[0], params[1], params[2]);
    case 1: return std::make_shared<coal::Cylinder>(params[0], params[1]);  // radius, length
    case 2: return std::make_shared<coal::Sphere>(params[0]);
    default: throw std::invalid_argument("unknown primitive kind " + std::to_string(kind));
  }
}

inline std::shared_ptr<coal::CollisionGeometry> make_mesh(const double* vertices, int nv,
                                                          const int32_t* triangles, int nt) {
  auto mesh = std::make_shared<coal::BVHModel<coal::OBBRSS>>();
  std::vector<coal::Vec3s> pts(nv);
  for (int i = 0; i < nv; ++i) pts[i] = coal::Vec3s(vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2]);
  std::vector<coal::Triangle> tris(nt);
  for (int i = 0; i < nt; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (triangles[3 * i + k] < 0 || triangles[3 * i + k] >= nv)
        throw std::out_of_range("triangle index out of range");
    }
    tris[i] = coal::Triangle(triangles[3 * i], triangles[3 * i + 1], triangles[3 * i + 2]);
  }
  mesh->beginModel(nt, nv);
  mesh->addSubModel(pts, tris);
  mesh->endModel();
  // The hull is only a filter (collisions are decided on the mesh). Qhull needs a solid
  // point set: a flat or degenerate mesh (Coal 3.0.3 crashes on coplanar points) gets none.
  if (nv >= 4) {
    Vec3 mean = Vec3::Zero();
    for (const auto& p : pts) mean += p;
    mean /= nv;
    Mat3 cov = Mat3::Zero();
    for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Mat3> eig(cov / nv);
    const Vec3 ev = eig.eigenvalues();  // ascending
    if (ev(2) > 0.0 && ev(0) > 1e-10 * ev(2)) {
      try {
        mesh->buildConvexHull(false, "Qt");
      } catch (const std::exception&) {
        mesh->convex.reset();
      }
    }
  }
  return mesh;
}

// Why a configuration was rejected: kind 0 self (a, b robot geoms), 1 robot-env (a robot,
// b env), 2 robot-object (a robot, b object part), 3 object-env (a part, b env).
struct Contact {
  int kind, a, b;
};

enum ObjectMode : int { OBJECT_NONE = 0, OBJECT_STATIC = 1, OBJECT_ATTACHED = 2 };

class World {
 public:
  Chain chain;
  std::vector<Geom> robot, env, object;
  std::vector<std::pair<int, int>> self_pairs;
  std::vector<char> finger;       // per robot geom: may touch the object when allowed
  std::vector<char> env_is_table; // per env geom
  std::vector<char> robot_env_skip;  // per robot geom: never checked against env (e.g. base on the floor)
  int object_mode = OBJECT_NONE;
  Tf object_pose;          // static: world pose of the object frame
  int attach_body = 0;     // attached: body the object rides on
  Tf attach_local;         // attached: object frame in that body
  bool fingers_touch_object = false;
  bool object_touch_table = false;
  static constexpr double kLiftedTableClearance = 1e-3;  // m, object vs table while lifted
  double gripper = 0.0;    // finger-joint value
  long long checks = 0;    // state checks performed
  bool use_covers = true;  // the sphere covers' test before Coal's (off: Coal alone, the same verdicts)
  bool use_inner = true;   // inner balls' contact proof before Coal's (off: Coal alone, the same verdicts)


  // ---- plain-pointer facade for the Cython boundary (4x4 matrices row-major)
  void add_joint(int parent, const double* placement, int type, const double* axis, int qidx, int gidx,
                 double travel) {
    if (chain.joints.empty()) chain.joints.push_back(Joint{});  // universe
    if (parent < 0 || parent >= (int)chain.joints.size()) throw std::out_of_range("joint parent out of range");
    Joint j;
    j.parent = parent;
    j.placement = tf_from_rowmajor(placement);
    j.type = type;
    j.axis = Vec3(axis[0], axis[1], axis[2]).normalized();
    j.qidx = qidx;
    j.gidx = gidx;
    j.travel = travel;
    if (qidx >= chain.nq) chain.nq = qidx + 1;
    chain.joints.push_back(j);
  }
  int num_bodies() const { return chain.joints.empty() ? 1 : (int)chain.joints.size(); }

  // Robot and object shapes get a sphere cover; the environment's stay without (a pair
  // is tested with the moving shape's cover against the obstacle itself).
  static Geom make(int body, const double* T, std::shared_ptr<coal::CollisionGeometry> shape, bool with_cover) {
    Geom g;
    g.body = body;
    g.local = tf_from_rowmajor(T);
    g.shape = std::move(shape);
    finish_geom(g, with_cover);
    return g;
  }
  int add_geom(int where, int body, const double* T, int kind, const double* params,
               const double* vertices, int nv, const int32_t* triangles, int nt, bool table) {
    auto shape = kind == 3 ? make_mesh(vertices, nv, triangles, nt) : make_primitive(kind, params);
    if (where == 0) {
      if (body < 0 || body >= num_bodies()) throw std::out_of_range("geometry body out of range");
      robot.push_back(make(body, T, shape, true));
      finger.push_back(0);
      robot_env_skip.push_back(0);
      return (int)robot.size() - 1;
    }
    if (where == 1) {
      env.push_back(make(0, T, shape, false));
      env_is_table.push_back(table ? 1 : 0);
      refresh_env();
      return (int)env.size() - 1;
    }
    object.push_back(make(0, T, shape, true));
    return (int)object.size() - 1;
  }
  void clear_object() { object.clear(); object_mode = OBJECT_NONE; compute_reach(); }
  void set_object_static(const double* T) { object_pose = tf_from_rowmajor(T); object_mode = OBJECT_STATIC; compute_reach(); }
  void set_object_attached(int body, const double* T) {
    if (body < 0 || body >= num_bodies()) throw std::out_of_range("attach body out of range");
    attach_body = body;
    attach_local = tf_from_rowmajor(T);
    object_mode = OBJECT_ATTACHED;
    compute_reach();
  }
  void release_object() { object_mode = OBJECT_NONE; compute_reach(); }
  // The sphere cover of geometry `idx` of group `where` (0 robot, 1 env, 2 object) as
  // rows (centre x y z, radius, left, right) in the geometry's frame; returns the node
  // count (0: no cover) and writes at most `max_nodes` rows.
  int group_size(int where) const { return (int)(where == 0 ? robot.size() : (where == 1 ? env.size() : object.size())); }
  const Geom& geom_at(int where, int idx) const {
    const std::vector<Geom>& group = where == 0 ? robot : (where == 1 ? env : object);
    if (idx < 0 || idx >= (int)group.size()) throw std::out_of_range("geometry index out of range");
    return group[idx];
  }
  int cover_nodes(int where, int idx, double* out, int max_nodes) const {
    const auto& cover = geom_at(where, idx).cover;
    if (!cover) return 0;
    const int n = (int)cover->nodes.size();
    for (int k = 0; k < std::min(n, max_nodes); ++k) {
      const SphereNode& s = cover->nodes[k];
      double* row = out + 6 * k;
      row[0] = s.c(0), row[1] = s.c(1), row[2] = s.c(2), row[3] = s.r;
      row[4] = s.left, row[5] = s.right;
    }
    return n;
  }
  // The inner balls of geometry `idx` of group `where` as rows (centre x y z, radius) in
  // the geometry's frame; returns their count and writes at most `max_balls` rows.
  int inner_balls_of(int where, int idx, double* out, int max_balls) const {
    const auto& balls = geom_at(where, idx).inner;
    for (int k = 0; k < std::min((int)balls.size(), max_balls); ++k)
      for (int i = 0; i < 4; ++i) out[4 * k + i] = balls[k](i);
    return (int)balls.size();
  }
  // Whether geometry `idx` of group `where` is decided on its hull (a closed convex mesh).
  bool decided_on_hull(int where, int idx) const {
    return geom_at(where, idx).hull_is_solid;
  }
  void add_self_pair(int a, int b) {
    if (a < 0 || b < 0 || a >= (int)robot.size() || b >= (int)robot.size()) throw std::out_of_range("self pair index");
    self_pairs.emplace_back(a, b);
  }
  void body_poses(const double* q, double* out) const {
    chain.forward(q, gripper, bodies);
    for (size_t b = 0; b < bodies.size(); ++b) tf_to_rowmajor(bodies[b], out + 16 * b);
  }
  int list_contacts(const double* q, int* out, int max_out) const {
    place(q);
    std::vector<Contact> all;
    collides(&all);
    const int n = std::min((int)all.size(), max_out);
    for (int i = 0; i < n; ++i) {
      out[3 * i] = all[i].kind;
      out[3 * i + 1] = all[i].a;
      out[3 * i + 2] = all[i].b;
    }
    return (int)all.size();
  }

  // ---- setup
  void finalize() {
    finger.resize(robot.size(), 0);
    robot_env_skip.resize(robot.size(), 0);
    env_is_table.resize(env.size(), 0);
    compute_reach();
  }

  // Upper bound (m/rad) of how far any robot or held-object point moves per unit of each
  // planning joint: the sum of link offsets from that joint down to the farthest geometry.
  std::vector<double> reach;
  void compute_reach() {
    const size_t nb = chain.joints.size();
    std::vector<double> body_extent(nb, 0.0);  // farthest geometry point from the body origin
    for (const Geom& g : robot) body_extent[g.body] = std::max(body_extent[g.body], g.local.p.norm() + g.radius);
    if (object_mode == OBJECT_ATTACHED) {
      for (const Geom& g : object) {
        Tf t = attach_local * g.local;
        body_extent[attach_body] = std::max(body_extent[attach_body], t.p.norm() + g.radius);
      }
    }
    reach.assign(chain.nq, 0.0);
    for (size_t j = 1; j < nb; ++j) {
      const Joint& jt = chain.joints[j];
      if (jt.qidx < 0) continue;
      if (jt.type == PRISMATIC) {
        reach[jt.qidx] = 1.0;
        continue;
      }
      double best = 0.0;
      for (size_t b = j; b < nb; ++b) {
        if (!chain.is_ancestor((int)j, (int)b)) continue;
        double path = 0.0;
        for (int k = (int)b; k != (int)j; k = chain.joints[k].parent)
          path += chain.joints[k].placement.p.norm() + std::abs(chain.joints[k].travel);
        best = std::max(best, path + body_extent[b]);
      }
      reach[jt.qidx] = best;
    }
  }

  // ---- queries
  mutable std::vector<char> visited_;
  mutable std::vector<Tf> bodies;
  mutable std::vector<Tf> robot_tf, object_tf;
  mutable std::vector<Aabb> robot_box, object_box;
  std::vector<Aabb> env_box;

  void refresh_env() {
    env_box.resize(env.size());
    for (size_t e = 0; e < env.size(); ++e) env_box[e] = world_aabb(env[e], env[e].local);
  }

  void place(const double* q) const {
    chain.forward(q, gripper, bodies);
    robot_tf.resize(robot.size());
    robot_box.resize(robot.size());
    for (size_t i = 0; i < robot.size(); ++i) {
      robot_tf[i] = bodies[robot[i].body] * robot[i].local;
      robot_box[i] = world_aabb(robot[i], robot_tf[i]);
    }
    object_tf.resize(object.size());
    object_box.resize(object.size());
    if (object_mode != OBJECT_NONE) {
      Tf base = object_mode == OBJECT_STATIC ? object_pose : bodies[attach_body] * attach_local;
      for (size_t i = 0; i < object.size(); ++i) {
        object_tf[i] = base * object[i].local;
        object_box[i] = world_aabb(object[i], object_tf[i]);
      }
    }
  }

  // Per checked pair, what its last narrow phase left. Where the last GJK run on its hulls
  // ended: successive states of a search are close, so that direction (and the support
  // vertices found along it) starts the next run a step or two from its answer. And the
  // mesh triangles of its last contact (-1: none, or not a mesh): tried first, a witness
  // that still touches proves the contact without the hull test or the mesh's BVH. Only
  // the work changes, not the verdict.
  struct PairMemo {
    coal::Vec3s ray{1.0, 0.0, 0.0};
    coal::support_func_guess_t hint = coal::support_func_guess_t::Zero();
    int tri_a = -1, tri_b = -1;
    // the direction to start from: a touching pair's last ray may be (nearly) zero
    coal::Vec3s guess() const { return ray.squaredNorm() > 1e-24 ? ray : coal::Vec3s(1.0, 0.0, 0.0); }
  };
  mutable std::vector<PairMemo> gjk_start_;  // by pair_slot()
  static constexpr double kGjkTolerance = 1e-6;  // Coal's default GJK tolerance (m)

  // Index of a pair in gjk_start_: robot-env, self, robot-object, object-env blocks.
  size_t pair_slot(int kind, int a, int b) const {
    const size_t nr = robot.size(), ne = env.size(), ns = self_pairs.size();
    switch (kind) {
      case 1: return (size_t)a * ne + b;
      case 0: return nr * ne + (size_t)a;  // a: the index in self_pairs
      case 2: return nr * ne + ns + (size_t)b * nr + a;
      default: return nr * ne + ns + object.size() * nr + (size_t)a * ne + b;
    }
  }
  PairMemo& gjk_start(int kind, int a, int b) const {
    const size_t need = robot.size() * env.size() + self_pairs.size() + object.size() * (robot.size() + env.size());
    if (gjk_start_.size() != need) gjk_start_.assign(need, PairMemo{});
    return gjk_start_[pair_slot(kind, a, b)];
  }

  // Whether the shapes' sphere covers prove them farther apart than `gap`: the moving
  // shape's cover against the other shape (analytically for a primitive, else against
  // its cover or its box).
  static bool covers_apart(const Geom& a, const Tf& ta, const Geom& b, const Tf& tb, double gap) {
    thread_local std::vector<std::pair<int, int>> stack;
    auto tree = [](const Geom& g) { return g.cover.get(); };
    const Geom* x = &a;
    const Geom* y = &b;
    const Tf* tx = &ta;
    const Tf* ty = &tb;
    if (!tree(a) || (tree(b) && is_primitive(*a.shape) && !is_primitive(*b.shape))) {
      std::swap(x, y);
      std::swap(tx, ty);
    }
    if (!tree(*x)) return false;
    const Mat3 R = ty->R.transpose() * tx->R;  // x's frame into y's
    const Vec3 t = ty->R.transpose() * (tx->p - ty->p);
    return cover_clear(*tree(*x), R, t, *y->shape, tree(*y), y->c_local, y->h_local, gap, stack);
  }

  // Exact contact test behind two conservative filters: oriented boxes, then convex
  // hulls (a mesh lies inside its hull, so disjoint hulls mean disjoint meshes).
  // With `margin` > 0, shapes closer than `margin` count as touching. A yes/no answer
  // needs no contact point or penetration depth (no EPA), and GJK may stop at the first
  // plane that separates the shapes by more than the margin.
  // Shape g as tested against a pair's witness: its hull when g is decided on it, its
  // triangle `tri` when g is any other mesh (null when it has none), the shape itself
  // otherwise.
  static const coal::CollisionGeometry* witness_part(const Geom& g, int tri, coal::TriangleP& store) {
    if (g.hull_is_solid) return g.hull.get();  // its solid, whole
    const auto* bvh = dynamic_cast<const coal::BVHModelBase*>(g.shape.get());
    if (bvh == nullptr) return g.shape.get();
    if (tri < 0 || tri >= (int)bvh->num_tris) return nullptr;
    const coal::Triangle& t = (*bvh->tri_indices)[tri];
    const auto& v = *bvh->vertices;
    store = coal::TriangleP(v[t[0]], v[t[1]], v[t[2]]);
    return &store;
  }

  // Whether the convex shape tested for g is g's whole solid: a primitive, or a mesh that
  // bounds its hull.
  static bool solid_is_hull(const Geom& g) { return g.hull ? g.hull_is_solid : is_primitive(*g.shape); }

  // Whether an inner ball of one shape reaches the other's solid (closer than `margin`): a
  // contact, proven without GJK. Only for a mesh decided on its hull against a primitive
  // or another such mesh; false (not proven) otherwise.
  static bool inner_touch(const Geom& a, const Tf& ta, const Geom& b, const Tf& tb, double margin) {
    const Geom* x = &a;
    const Geom* y = &b;
    const Tf* tx = &ta;
    const Tf* ty = &tb;
    if (x->inner.empty()) {
      std::swap(x, y);
      std::swap(tx, ty);
    }
    if (x->inner.empty()) return false;
    const Mat3 R = ty->R.transpose() * tx->R;  // x's frame into y's
    const Vec3 t = ty->R.transpose() * (tx->p - ty->p);
    if (!y->inner.empty()) {
      for (const auto& bx : x->inner) {
        const Vec3 c = R * bx.head<3>() + t;
        for (const auto& by : y->inner)
          if ((c - by.head<3>()).norm() < bx(3) + by(3) + margin) return true;
      }
      return false;
    }
    if (!is_primitive(*y->shape)) return false;
    for (const auto& bx : x->inner)
      if (primitive_distance(*y->shape, R * bx.head<3>() + t) < bx(3) + margin) return true;
    return false;
  }

  bool exact(const Geom& a, const Tf& ta, const Geom& b, const Tf& tb, double margin = 0.0,
             PairMemo* start = nullptr) const {
    const Vec3 grown = a.h_local.array() + margin;
    if (!obb_overlap(ta.R * a.c_local + ta.p, ta.R, grown, tb.R * b.c_local + tb.p, tb.R, b.h_local)) return false;
    if (use_covers && covers_apart(a, ta, b, tb, margin + kGjkTolerance)) return false;
    if (use_inner && inner_touch(a, ta, b, tb, margin)) return true;
    coal::CollisionRequest req;
    req.enable_contact = false;
    req.security_margin = margin;
    req.distance_upper_bound = margin + kGjkTolerance;  // beyond it Coal's own answer is "apart" too
    coal::CollisionResult res;
    coal::Transform3s t1(ta.R, ta.p), t2(tb.R, tb.p);
    if (start != nullptr && (start->tri_a >= 0 || start->tri_b >= 0)) {
      coal::TriangleP wa, wb;
      const coal::CollisionGeometry* xa = witness_part(a, start->tri_a, wa);
      const coal::CollisionGeometry* xb = witness_part(b, start->tri_b, wb);
      if (xa != nullptr && xb != nullptr && coal::collide(xa, t1, xb, t2, req, res) > 0) return true;
      res.clear();
    }
    if (a.hull || b.hull) {
      const coal::CollisionGeometry* ga = a.hull ? a.hull.get() : a.shape.get();
      const coal::CollisionGeometry* gb = b.hull ? b.hull.get() : b.shape.get();
      if (start != nullptr) {
        req.gjk_initial_guess = coal::GJKInitialGuess::CachedGuess;
        req.cached_gjk_guess = start->guess();
        req.cached_support_func_guess = start->hint;
      }
      const bool touch = coal::collide(ga, t1, gb, t2, req, res) > 0;
      if (start != nullptr) {
        start->ray = res.cached_gjk_guess;
        start->hint = res.cached_support_func_guess;
      }
      if (!touch) return false;
      // Hulls that are the shapes' solids (or a primitive, its own) have decided it.
      if (solid_is_hull(a) && solid_is_hull(b)) return true;
      res.clear();
      req.gjk_initial_guess = coal::GJKInitialGuess::DefaultGuess;
    }
    // A mesh decided on its hull meets the other mesh's triangles as the solid it bounds.
    const coal::CollisionGeometry* sa = a.hull_is_solid ? a.hull.get() : a.shape.get();
    const coal::CollisionGeometry* sb = b.hull_is_solid ? b.hull.get() : b.shape.get();
    const bool hit = coal::collide(sa, t1, sb, t2, req, res) > 0;
    if (hit && start != nullptr && res.numContacts() > 0) {
      start->tri_a = res.getContact(0).b1;
      start->tri_b = res.getContact(0).b2;
    }
    return hit;
  }

  // Checks the pose last set by place(); stops at the first contact unless `all` is given.
  bool collides(std::vector<Contact>* all) const {
    bool hit = false;
    auto report = [&](int kind, int a, int b) {
      hit = true;
      last_hit_ = Contact{kind, a, b};
      if (all) all->push_back(Contact{kind, a, b});
      return all == nullptr;  // true: stop now
    };
    for (size_t i = 0; i < robot.size(); ++i) {
      if (robot_env_skip[i]) continue;
      for (size_t e = 0; e < env.size(); ++e) {
        if (robot_box[i].overlaps(env_box[e]) &&
            exact(robot[i], robot_tf[i], env[e], env[e].local, 0.0, &gjk_start(1, (int)i, (int)e)))
          if (report(1, (int)i, (int)e)) return true;
      }
    }
    for (size_t s = 0; s < self_pairs.size(); ++s) {
      const auto& pr = self_pairs[s];
      if (robot_box[pr.first].overlaps(robot_box[pr.second]) &&
          exact(robot[pr.first], robot_tf[pr.first], robot[pr.second], robot_tf[pr.second], 0.0,
                &gjk_start(0, (int)s, 0)))
        if (report(0, pr.first, pr.second)) return true;
    }
    if (object_mode != OBJECT_NONE) {
      for (size_t k = 0; k < object.size(); ++k) {
        for (size_t i = 0; i < robot.size(); ++i) {
          if (fingers_touch_object && finger[i]) continue;
          if (robot_box[i].overlaps(object_box[k]) &&
              exact(robot[i], robot_tf[i], object[k], object_tf[k], 0.0, &gjk_start(2, (int)i, (int)k)))
            if (report(2, (int)i, (int)k)) return true;
        }
        for (size_t e = 0; e < env.size(); ++e) {
          if (object_touch_table && env_is_table[e]) continue;
          // a lifted object keeps a clearance above the table, so that no checker's
          // contact tolerance reads a near miss as the object resting on it
          const double margin = env_is_table[e] ? kLiftedTableClearance : 0.0;
          if (object_box[k].overlaps(env_box[e], margin) &&
              exact(object[k], object_tf[k], env[e], env[e].local, margin, &gjk_start(3, (int)k, (int)e)))
            if (report(3, (int)k, (int)e)) return true;
        }
      }
    }
    return hit;
  }

  // The pair found in contact last, tried first: consecutive states of a search collide
  // mostly where the last one did. The answer is the same as without it.
  mutable Contact last_hit_{-1, 0, 0};

  // Whether that pair, when the current rules still check it, is in contact at the pose
  // last set by place().
  bool last_hit_collides() const {
    const Contact& c = last_hit_;
    const int nr = (int)robot.size(), ne = (int)env.size(), no = (int)object.size();
    switch (c.kind) {
      case 0:
        for (size_t s = 0; s < self_pairs.size(); ++s)
          if (self_pairs[s].first == c.a && self_pairs[s].second == c.b)
            return robot_box[c.a].overlaps(robot_box[c.b]) &&
                   exact(robot[c.a], robot_tf[c.a], robot[c.b], robot_tf[c.b], 0.0, &gjk_start(0, (int)s, 0));
        return false;
      case 1:
        if (c.a >= nr || c.b >= ne || robot_env_skip[c.a]) return false;
        return robot_box[c.a].overlaps(env_box[c.b]) &&
               exact(robot[c.a], robot_tf[c.a], env[c.b], env[c.b].local, 0.0, &gjk_start(1, c.a, c.b));
      case 2:
        if (object_mode == OBJECT_NONE || c.a >= nr || c.b >= no || (fingers_touch_object && finger[c.a])) return false;
        return robot_box[c.a].overlaps(object_box[c.b]) &&
               exact(robot[c.a], robot_tf[c.a], object[c.b], object_tf[c.b], 0.0, &gjk_start(2, c.a, c.b));
      case 3: {
        if (object_mode == OBJECT_NONE || c.a >= no || c.b >= ne || (object_touch_table && env_is_table[c.b])) return false;
        const double margin = env_is_table[c.b] ? kLiftedTableClearance : 0.0;
        return object_box[c.a].overlaps(env_box[c.b], margin) &&
               exact(object[c.a], object_tf[c.a], env[c.b], env[c.b].local, margin, &gjk_start(3, c.a, c.b));
      }
      default:
        return false;
    }
  }

  bool valid(const double* q) const {
    ++const_cast<World*>(this)->checks;
    place(q);
    if (last_hit_.kind >= 0 && last_hit_collides()) return false;
    return !collides(nullptr);
  }

  // Number of interior checks an edge needs so that no point moves more than `resolution_m`
  // between two consecutive checked states.
  static constexpr double kMaxEdgeSteps = 16777216.0;  // 2^24: far beyond any edge within joint limits

  int edge_steps(const double* a, const double* b, double resolution_m) const {
    double travel = 0.0;
    for (int i = 0; i < chain.nq; ++i) travel += std::abs(b[i] - a[i]) * reach[i];
    const double steps = std::ceil(travel / resolution_m);
    if (!(steps <= kMaxEdgeSteps))
      throw std::invalid_argument("edge needs " + std::to_string(steps) +
                                  " collision checks at this resolution (limit 2^24): resolution too fine or edge too long");
    return std::max(1, (int)steps);
  }

  // Interior states of the straight segment a->b, checked in bisection order so that a
  // collision in the middle is found early. Endpoints are the caller's to check.
  bool edge_valid(const double* a, const double* b, double resolution_m, std::vector<double>& scratch) const {
    const int n = edge_steps(a, b, resolution_m);
    if (n <= 1) return true;
    scratch.resize(chain.nq);
    // bit-reversed (van der Corput) order over the interior steps 1..n-1
    int levels = 1;
    while ((1 << levels) < n) ++levels;
    const int denom = 1 << levels;
    visited_.assign(n, 0);
    for (int k = 1; k < denom; ++k) {
      int rev = 0;
      for (int bit = 0; bit < levels; ++bit)
        if (k & (1 << bit)) rev |= 1 << (levels - 1 - bit);
      const long long idx = ((long long)rev * n + denom / 2) / denom;
      if (idx <= 0 || idx >= n || visited_[idx]) continue;
      visited_[idx] = 1;
      const double t = (double)idx / n;
      for (int i = 0; i < chain.nq; ++i) scratch[i] = a[i] + t * (b[i] - a[i]);
      if (!valid(scratch.data())) return false;
    }
    return true;
  }
};

}  // namespace regrasp
