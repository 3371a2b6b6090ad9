// Shortcutting a found path: a stretch between two random waypoints is replaced by a
// direct local path on the manifold when that is shorter. It draws from the planner's
// random stream, so it runs where the query places it and nowhere else.
#pragma once

#include <algorithm>
#include <random>
#include <vector>

#include "steering.hpp"

namespace regrasp {

inline void shortcut_path(Steering& m, std::vector<double>& path, int rounds, const TimePoint& deadline) {
  std::vector<double> buf;
  for (int round = 0; round < rounds; ++round) {
    const int n = (int)path.size() / m.nq;
    if (n < 3 || Clock::now() > deadline) return;
    std::uniform_int_distribution<int> U(0, n - 1);
    int i = U(m.rng), j = U(m.rng);
    if (i > j) std::swap(i, j);
    if (j - i < 2) continue;
    double old_len = 0.0;
    for (int k = i; k < j; ++k) old_len += m.dist(&path[(size_t)k * m.nq], &path[(size_t)(k + 1) * m.nq]);
    const double direct = m.dist(&path[(size_t)i * m.nq], &path[(size_t)j * m.nq]);
    if (direct > 0.95 * old_len) continue;
    if (!m.steer(&path[(size_t)i * m.nq], &path[(size_t)j * m.nq], buf, deadline)) continue;
    double new_len = 0.0;
    const double* prev = &path[(size_t)i * m.nq];
    for (size_t k = 0; k < buf.size() / m.nq; ++k) {
      new_len += m.dist(prev, &buf[k * m.nq]);
      prev = &buf[k * m.nq];
    }
    if (new_len >= old_len) continue;
    std::vector<double> out(path.begin(), path.begin() + (size_t)(i + 1) * m.nq);
    out.insert(out.end(), buf.begin(), buf.end());
    out.insert(out.end(), path.begin() + (size_t)(j + 1) * m.nq, path.end());
    path.swap(out);
  }
}

}  // namespace regrasp
