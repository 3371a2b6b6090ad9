// Nearest neighbours in joint space: an insert-only k-d tree with buckets. The trees'
// nearest-vertex search and the roadmap's k-nearest linking were linear scans, which the
// profiles showed costing as much as the collision checks once a tree holds thousands of
// vertices (every extension scans the whole tree).
//
// Exact, and the same answer as the scans it replaces: distances are summed in the same
// order, and ties go to the point inserted first (the scans' order). Points are never
// moved or removed; a caller that drops points (a pruned tree) filters them with `keep`
// and rebuilds when most are gone.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

namespace regrasp {

class NearIndex {
 public:
  // Points a leaf holds before it splits: a scan of a few points beats descending further.
  static constexpr int kBucket = 16;

  void clear() {
    pts_.clear();
    ids_.clear();
    nodes_.clear();
  }

  size_t size() const { return ids_.size(); }

  // Adds point `x` (dim values) under the caller's `id`.
  void insert(int id, const double* x, int dim) {
    if (nodes_.empty()) {
      dim_ = dim;
      nodes_.emplace_back();
    }
    const int slot = (int)ids_.size();
    ids_.push_back(id);
    pts_.insert(pts_.end(), x, x + dim_);
    int n = 0;
    while (nodes_[n].dim >= 0) n = x[nodes_[n].dim] < nodes_[n].split ? nodes_[n].left : nodes_[n].right;
    nodes_[n].slots.push_back(slot);
    if ((int)nodes_[n].slots.size() > kBucket) split(n);
  }

  // The id of the nearest point that `keep(id)` accepts (-1 when none), its squared
  // distance in `d2_out`.
  template <class Keep>
  int nearest(const double* q, Keep keep, double* d2_out = nullptr) const {
    Best best;
    if (!nodes_.empty()) {
      off_.assign(dim_, 0.0);
      nearest_at(0, q, keep, best, 0.0, off_.data());
    }
    if (d2_out) *d2_out = best.d2;
    return best.slot < 0 ? -1 : ids_[best.slot];
  }

  // The k nearest points `keep` accepts within `radius`, as (distance, id), nearest first,
  // ties by insertion order: what sorting every point's (sqrt of summed squares, id) gives.
  template <class Keep>
  void nearest_k(const double* q, int k, double radius, Keep keep, std::vector<std::pair<double, int>>& out) const {
    out.clear();
    if (k <= 0 || nodes_.empty()) return;
    heap_.clear();
    off_.assign(dim_, 0.0);
    knn_at(0, q, k, radius, keep, heap_, 0.0, off_.data());
    std::sort(heap_.begin(), heap_.end());
    for (const auto& h : heap_) out.emplace_back(h.first.first, ids_[h.second]);
  }

 private:
  struct Node {
    int dim = -1;  // split dimension; -1: a leaf
    double split = 0.0;
    int left = -1, right = -1;
    std::vector<int> slots;  // a leaf's points, in insertion order
  };
  struct Best {
    double d2 = std::numeric_limits<double>::infinity();
    int slot = -1;
  };

  const double* point(int slot) const { return pts_.data() + (size_t)slot * dim_; }

  double d2_to(int slot, const double* q) const {
    const double* x = point(slot);
    double s = 0.0;
    for (int i = 0; i < dim_; ++i) {
      const double d = x[i] - q[i];
      s += d * d;
    }
    return s;
  }

  // A full leaf splits at the median of its widest dimension (a tie-free split: the points
  // equal to the median go right, as `insert` sends them).
  void split(int n) {
    std::vector<int> slots = std::move(nodes_[n].slots);
    int best_dim = 0;
    double best_spread = -1.0;
    for (int i = 0; i < dim_; ++i) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int s : slots) {
        lo = std::min(lo, point(s)[i]);
        hi = std::max(hi, point(s)[i]);
      }
      if (hi - lo > best_spread) { best_spread = hi - lo; best_dim = i; }
    }
    std::vector<double> vals;
    for (int s : slots) vals.push_back(point(s)[best_dim]);
    std::nth_element(vals.begin(), vals.begin() + vals.size() / 2, vals.end());
    const double cut = vals[vals.size() / 2];
    Node left, right;
    for (int s : slots) (point(s)[best_dim] < cut ? left : right).slots.push_back(s);
    if (left.slots.empty() || right.slots.empty()) {  // all equal along it: stay a (bigger) leaf
      nodes_[n].slots = std::move(slots);
      return;
    }
    const int l = (int)nodes_.size();
    nodes_.push_back(std::move(left));
    nodes_.push_back(std::move(right));
    nodes_[n].dim = best_dim;
    nodes_[n].split = cut;
    nodes_[n].left = l;
    nodes_[n].right = l + 1;
  }

  // The searches descend near side first and visit a far side only when the distance from
  // q to its cell (summed over the split dimensions crossed on the way: `off` holds q's
  // offset per dimension, `rd` their squares' sum) can still beat the best found. The
  // bound is a lower bound up to rounding: a relative margin keeps ties visited.
  static constexpr double kMargin = 1.0 + 1e-9;

  template <class Keep>
  void nearest_at(int n, const double* q, Keep& keep, Best& best, double rd, double* off) const {
    const Node& nd = nodes_[n];
    if (nd.dim < 0) {
      for (int s : nd.slots) {
        const double d2 = d2_to(s, q);
        if ((d2 < best.d2 || (d2 == best.d2 && s < best.slot)) && keep(ids_[s])) { best.d2 = d2; best.slot = s; }
      }
      return;
    }
    const double diff = q[nd.dim] - nd.split;
    const int near = diff < 0.0 ? nd.left : nd.right, far = diff < 0.0 ? nd.right : nd.left;
    nearest_at(near, q, keep, best, rd, off);
    const double old = off[nd.dim];
    const double far_rd = rd - old * old + diff * diff;
    if (far_rd <= best.d2 * kMargin) {
      off[nd.dim] = diff;
      nearest_at(far, q, keep, best, far_rd, off);
      off[nd.dim] = old;
    }
  }

  using Entry = std::pair<std::pair<double, int>, int>;  // ((distance, slot), slot)

  template <class Keep>
  void knn_at(int n, const double* q, int k, double radius, Keep& keep, std::vector<Entry>& heap, double rd,
              double* off) const {
    const Node& nd = nodes_[n];
    if (nd.dim < 0) {
      for (int s : nd.slots) {
        const double d = std::sqrt(d2_to(s, q));
        if (!(d <= radius)) continue;
        const std::pair<double, int> key(d, s);
        if ((int)heap.size() == k && !(key < heap.front().first)) continue;
        if (!keep(ids_[s])) continue;
        if ((int)heap.size() == k) {
          std::pop_heap(heap.begin(), heap.end());
          heap.pop_back();
        }
        heap.emplace_back(key, s);
        std::push_heap(heap.begin(), heap.end());
      }
      return;
    }
    const double diff = q[nd.dim] - nd.split;
    const int near = diff < 0.0 ? nd.left : nd.right, far = diff < 0.0 ? nd.right : nd.left;
    knn_at(near, q, k, radius, keep, heap, rd, off);
    const double bound = (int)heap.size() == k ? std::min(radius, heap.front().first.first) : radius;
    const double old = off[nd.dim];
    const double far_rd = rd - old * old + diff * diff;
    if (far_rd <= bound * bound * kMargin) {
      off[nd.dim] = diff;
      knn_at(far, q, k, radius, keep, heap, far_rd, off);
      off[nd.dim] = old;
    }
  }

  int dim_ = 0;
  std::vector<double> pts_;  // flattened, by slot
  std::vector<int> ids_;     // the caller's id of each slot
  std::vector<Node> nodes_;  // nodes_[0] is the root
  mutable std::vector<Entry> heap_;
  mutable std::vector<double> off_;
};

}  // namespace regrasp

namespace regrasp {

// The index's answers for the binding's tests: points P (n x dim) inserted in order with
// ids 0..n-1, those with keep[i] = 0 filtered out; per query row of Q (m x dim), the
// nearest id (-1: none) and the k nearest within `radius` (-1 past the last one).
inline void nearest_points(const double* P, int n, int dim, const unsigned char* keep, const double* Q, int m, int k,
                           double radius, int* nearest, int* knn) {
  NearIndex index;
  for (int i = 0; i < n; ++i) index.insert(i, P + (size_t)i * dim, dim);
  auto kept = [&](int i) { return keep[i] != 0; };
  std::vector<std::pair<double, int>> out;
  for (int j = 0; j < m; ++j) {
    const double* q = Q + (size_t)j * dim;
    nearest[j] = index.nearest(q, kept);
    index.nearest_k(q, k, radius, kept, out);
    for (int c = 0; c < k; ++c) knn[(size_t)j * k + c] = c < (int)out.size() ? out[c].second : -1;
  }
}

}  // namespace regrasp
