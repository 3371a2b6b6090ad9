// What crosses the binding: the settings the core plans with, one query's counters and
// how it ended, and the bounds that keep step counts and deadlines in range. Kept apart
// so that the binding (`_lazyprm.pyx`) mirrors one small header, not the planner.
#pragma once

#include <algorithm>
#include <chrono>

namespace regrasp {

// Most waypoints one straight edge (or Cartesian escape) is cut into: a step count is
// computed in double and compared with this before any cast to int.
constexpr double kMaxSegmentSteps = 16777216.0;  // 2^24
// Longest planning time limit kept (s, ~31 years): the binding clamps to it too.
constexpr double kMaxTimeLimitS = 1e9;

using Clock = std::chrono::steady_clock;
using TimePoint = Clock::time_point;

// Every planner setting, as the core uses it. It has no defaults of its own: the binding
// fills each field from `regrasp.motion.PlannerSettings` (the one definition of the
// defaults and their meaning) after checking it against `_lazyprm.SETTINGS` (the ranges
// this code's arithmetic stays within).
struct PlannerSettings {
  double resolution_m;            // collision-check resolution along edges (m of point travel)
  double max_step;                // largest change of any joint between path waypoints (rad or m)
  double interp_step;             // constrained interpolation step (joint-space norm)
  double stray_factor;            // reject a step longer than stray_factor * interp_step
  double tolerance;               // projection tolerance on |F| (m, or sine of tilt)
  int max_newton;                 // Newton iterations per projection
  int k_neighbors;                // roadmap connections per new vertex
  double max_edge;                // longest roadmap edge (joint-space norm)
  int batch;                      // samples added when the roadmap has no path
  int shortcut_rounds;            // shortcut attempts on a found path
  double tree_range;              // longest tree extension in free space (joint-space norm)
  double tree_range_constrained;  // longest tree extension on a manifold
  int tree_rounds;                // tree extensions per round before the roadmap grows
  double min_extension;           // shortest partial tree extension kept (joint-space norm)
  bool partial_extension;         // keep the free part of a blocked tree extension
  double batch_growth;            // factor on the densification batch after each round
  int lazy_routes_per_round;      // candidate roadmap routes validated per round
  double escape_distance_m;       // Cartesian escape from the query's ends (0: off)
  double escape_step_m;           // its step
  bool lazy_trees;                // tree edges are checked only when a route uses them
  double unknown_edge_factor;     // search cost of an unchecked edge, per unit length
  double absorb_spacing;          // a solved path enters the roadmap with a vertex this often (rad)
  double local_fraction;          // tree extensions from a random tree vertex toward a nearby sample
  bool probe_midpoints;           // a route's unchecked straight edges' midpoints first (Roadmap::probe_midpoints)
  double domain_factor;           // a tree vertex blocked once extends toward uniform samples only this many tree ranges away (0: off)
};

struct PlanStats {
  long long collision_checks = 0;
  long long clearance_certificates = 0;  // distance certificates computed (each spares checks)
  long long samples = 0;
  long long projections_failed = 0;
  int roadmap_nodes = 0;
  int roadmap_edges = 0;
  int searches = 0;
  double time_s = 0.0;
  // where the time went (s), for profiling: roadmap search, route validation, tree growth,
  // escapes, roadmap densification, linking tree vertices into the roadmap
  double t_search = 0.0, t_validate = 0.0, t_trees = 0.0, t_escape = 0.0, t_grow = 0.0, t_link = 0.0;
  int tree_meets = 0;     // times the two trees met
  int tree_nodes = 0;     // vertices in both trees at the end
  double t_shortcut = 0.0;  // shortcutting the found path (inside no other t_*)
  // where the collision checks went, by purpose (they add up to collision_checks): the
  // query's ends; route validation, split into the edges of the path returned, the other
  // vertices and edges found free, and those found in collision; tree states; densification samples; escapes; shortcutting
  long long c_ends = 0, c_route_used = 0, c_route_free = 0, c_route_blocked = 0, c_tree_states = 0, c_grow = 0, c_escape = 0,
            c_shortcut = 0;
};

// How one query ended: mirrored by regrasp.trajectory.PathStatus, which the binding maps
// each value to (and which plan files spell as "solved", "timeout", ...).
enum PathStatus : int { PATH_SOLVED = 0, PATH_TIMEOUT = 1, PATH_INVALID_START = 2, PATH_INVALID_GOAL = 3 };

// t0 + limit, without overflow: the limit is clamped to kMaxTimeLimitS (~31 years; NaN
// and infinity included) before it becomes integer clock ticks, and to what is left of
// the clock's range after t0, so a huge limit is a long one, never a past deadline.
inline TimePoint deadline_after(TimePoint t0, double limit_s) {
  if (!(limit_s > 0.0)) limit_s = 0.0;  // NaN or negative: already due
  if (!(limit_s < kMaxTimeLimitS)) limit_s = kMaxTimeLimitS;
  const auto wanted = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(limit_s));
  const auto room = TimePoint::max() - t0;
  return t0 + std::min(wanted, room);
}

// Adds the time since `since` to `acc` (s) and restarts `since`: a query's profile.
inline void lap(TimePoint& since, double& acc) {
  const auto now = Clock::now();
  acc += std::chrono::duration<double>(now - since).count();
  since = now;
}

}  // namespace regrasp
