// Constrained LazyPRM on one manifold: a query first follows routes proven by earlier
// queries, then searches the roadmap lazily, then grows trees from its ends (with
// Cartesian escapes when an end is shut in a pocket), and densifies the roadmap between
// rounds; the path found is shortcut on the manifold and absorbed for the next query.
//
// The jobs live in their own headers, each layer built on the one below it:
//   constraint.hpp  the manifold's equations and a slide's support rule
//   settings.hpp    what crosses the binding: settings, stats, status, time bounds
//   steering.hpp    projection, samples and the local planner between two states
//   roadmap.hpp     the roadmap kept across queries: lazy search and validation
//   trees.hpp       bidirectional trees from a query's ends
//   escapes.hpp     Cartesian escapes of the grasp frame out of a pocket
//   shortcut.hpp    shortcutting a found path on the manifold
// This header holds the query itself: plan() as a sequence of named steps.
//
// Everything per sample runs in C++: constraint residual and Jacobian, Newton projection,
// constrained interpolation, nearest neighbours, graph search and collision checks.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "escapes.hpp"
#include "settings.hpp"
#include "shortcut.hpp"

namespace regrasp {

class LazyPRM : public Escapes {
 public:
  using Escapes::Escapes;

  // One query: from start to goal within time_limit_s, every random draw from `seed`.
  // The status says how it ended; a solved query leaves its path in `path`.
  PathStatus plan(const double* start, const double* goal, double time_limit_s, unsigned long long seed,
                  std::vector<double>& path, PlanStats& st) {
    const auto t0 = Clock::now();
    Query q(start, t0, deadline_after(t0, time_limit_s), world->checks, clearance.certificates, path, st, settings);
    begin(q, seed);
    if (!world->valid(start) || !supported_at(start)) return finish(q, PATH_INVALID_START);
    if (!world->valid(goal) || !supported_at(goal)) return finish(q, PATH_INVALID_GOAL);
    q.st.c_ends = world->checks - q.checks0;
    place_ends(q, start, goal);
    if (follow_proven_route(q)) return solved(q, false);
    link_pending(q);
    while (Clock::now() < q.deadline) {
      q.lap_from = Clock::now();
      if (search_roadmap(q)) return solved(q, true);
      escape_pockets(q);
      if (grow_trees_round(q)) return solved(q, true);
      densify_roadmap(q);
    }
    return finish(q, PATH_TIMEOUT);
  }

 private:
  // What the steps of one query share.
  struct Query {
    const double* start;
    TimePoint t0, deadline;
    long long checks0;             // the world's check counter when the query began
    long long certificates0;       // and the clearance certificates' counter
    std::vector<double>& path;
    PlanStats& st;
    int s = -1, g = -1;            // the ends' roadmap vertices
    std::vector<int> route;        // the last route searched or met (s ... g)
    Tree ts, tg;                   // the trees rooted at s and g
    bool escaped = false;          // escapes are grown only when the roadmap cannot answer
    double batch;                  // samples of the next densification
    std::vector<char> linked;      // tree vertices already linked into the roadmap
    int tree_rounds;               // extensions of the next tree round
    int tree_round = 0;            // tree rounds grown so far
    TimePoint lap_from;            // where the step being timed began

    Query(const double* start_, TimePoint t0_, TimePoint deadline_, long long checks0_, long long certificates0_,
          std::vector<double>& path_, PlanStats& st_, const PlannerSettings& s)
        : start(start_), t0(t0_), deadline(deadline_), checks0(checks0_), certificates0(certificates0_), path(path_), st(st_),
          batch(s.batch), tree_rounds(s.tree_rounds) {}
  };

  // A new query on this roadmap: its number, the random stream seeded, the last query's
  // ends made ordinary vertices.
  void begin(Query& q, unsigned long long seed) {
    ++query_no_;
    invalidated_.clear();
    route_free_checks_ = route_blocked_checks_ = 0;
    rng.seed(seed);
    q.path.clear();
    q.st = PlanStats{};
    clear_query();
  }

  PathStatus finish(Query& q, PathStatus status) {
    q.st.collision_checks = world->checks - q.checks0;
    q.st.c_route_free = route_free_checks_ - q.st.c_route_used;
    q.st.c_route_blocked = route_blocked_checks_;
    q.st.clearance_certificates = clearance.certificates - q.certificates0;
    q.st.roadmap_nodes = num_vertices();
    q.st.roadmap_edges = (int)edges.size();
    q.st.time_s = std::chrono::duration<double>(Clock::now() - q.t0).count();
    return status;
  }

  // The route found becomes the path; with `link`, the trees' vertices not yet linked
  // are left for the next query on this manifold to link into the roadmap.
  PathStatus solved(Query& q, bool link) {
    emit(q);
    if (link) leave_links(q);
    return finish(q, PATH_SOLVED);
  }

  // The trees' unlinked vertices, kept for the next query (link_pending): linking them is
  // for that query's roadmap search only, and a query that is the last on its manifold
  // (every single-query plan) never needs it. They may take a tenth of this query's time,
  // as when they were linked here.
  void leave_links(Query& q) {
    pending_budget_s_ = 0.1 * std::chrono::duration<double>(Clock::now() - q.t0).count();
    q.linked.resize(num_vertices(), 0);
    pending_links_.clear();
    for (const Tree* t : {&q.ts, &q.tg})
      for (int v : t->nodes)
        if (!q.linked[v]) pending_links_.push_back(v);
  }

  // What the last solved query left unlinked, linked before this one searches the roadmap
  // (within the time left for it and this query's deadline; the rest stay reachable along
  // their tree edges).
  void link_pending(Query& q) {
    auto tp = Clock::now();
    const TimePoint until = std::min(q.deadline, deadline_after(tp, pending_budget_s_));
    int n = 0;
    for (int v : pending_links_) {
      if ((++n & 15) == 0 && Clock::now() > until) break;
      if (v < num_vertices()) connect(v);
    }
    pending_links_.clear();
    lap(tp, q.st.t_link);
  }

  // The ends as roadmap vertices, the direct connection as one more lazy edge (the search
  // tries it first, being the shortest, and only once per pair of ends), a tree at each.
  void place_ends(Query& q, const double* start, const double* goal) {
    q.s = query_end(start);
    q.g = query_end(goal);
    bool linked_sg = q.s == q.g;
    for (const Edge& e : adj[q.s]) linked_sg |= e.to == q.g;
    if (!linked_sg) add_lazy_edge(q.s, q.g);
    q.ts.add(q.s, -1, vertex(q.s), nq);
    q.tg.add(q.g, -1, vertex(q.g), nq);
  }

  // A route made only of edges proven by earlier queries (a repeated query, or ends an
  // earlier path passed through) is taken as it is: the weighted search, which also tries
  // unchecked edges, could prefer a shorter unchecked route and pay for it.
  bool follow_proven_route(Query& q) {
    auto tp = Clock::now();
    ++q.st.searches;
    const bool found = astar(q.s, q.g, q.route, q.deadline, true);
    lap(tp, q.st.t_search);
    return found && validate(q.route, q.deadline);
  }

  // 1. The roadmap (what earlier queries left), searched lazily: a bounded number of
  //    candidate routes per round, so invalid lazy edges cannot eat the whole budget.
  bool search_roadmap(Query& q) {
    for (int tries = 0; tries < settings.lazy_routes_per_round; ++tries) {
      if (Clock::now() > q.deadline) break;
      ++q.st.searches;
      const bool found = astar(q.s, q.g, q.route, q.deadline);
      lap(q.lap_from, q.st.t_search);
      if (!found) break;
      const bool ok = validate(q.route, q.deadline);
      lap(q.lap_from, q.st.t_validate);
      if (ok) return true;
    }
    return false;
  }

  // A first round of plain RRT-Connect answers the open queries; when it does not, an end
  // may sit in a pocket: escapes out of it (from an end whose tree is boxed in: most of
  // its extensions were blocked), once per query.
  void escape_pockets(Query& q) {
    if (q.escaped || q.tree_round == 0) return;
    const long long before = world->checks;
    if (2 * q.ts.grown < q.ts.tried) seed_escapes(q.ts, q.s, q.deadline);
    if (2 * q.tg.grown < q.tg.tried) seed_escapes(q.tg, q.g, q.deadline);
    q.escaped = true;
    q.st.c_escape += world->checks - before;
    lap(q.lap_from, q.st.t_escape);
  }

  // 2. Grow trees from both ends into the roadmap; where they meet, check the route (true:
  //    a validated route between the trees). After the first round, part of the
  //    extensions grow from inside the trees (local growth out of a pocket).
  bool grow_trees_round(Query& q) {
    const double validated_before = q.st.t_validate;
    const long long before = world->checks, routes_before = route_free_checks_ + route_blocked_checks_;
    const bool met = grow_trees(q.ts, q.tg, q.s, q.g, q.tree_rounds, q.deadline, q.st, q.route,
                                q.tree_round > 0 ? settings.local_fraction : 0.0);
    ++q.tree_round;
    q.st.c_tree_states += world->checks - before - (route_free_checks_ + route_blocked_checks_ - routes_before);
    // each round the roadmap did not answer, the trees get twice as many extensions
    // before it is searched and densified again: its search and linking grow with its
    // size, and a query the roadmap cannot answer is one for the trees
    q.tree_rounds = std::min(2 * q.tree_rounds, 64 * settings.tree_rounds);
    lap(q.lap_from, q.st.t_trees);
    q.st.t_trees -= q.st.t_validate - validated_before;  // meetings validated in there count apart
    if (met) route_was_known_ = false;  // a new route between the trees, even if checked as it grew
    return met;
  }

  // 3. Densify the roadmap, and link the new tree vertices into it.
  void densify_roadmap(Query& q) {
    const long long before = world->checks;
    grow((int)q.batch, q.deadline, q.st);
    q.st.c_grow += world->checks - before;
    lap(q.lap_from, q.st.t_grow);
    link_trees(q);
    lap(q.lap_from, q.st.t_link);
    q.batch = std::min(q.batch * settings.batch_growth, 4096.0);
  }

  // The route as a path from the start: its edges' waypoints, without the repeated
  // waypoint where the trees met; then shortcut and absorbed into the roadmap.
  void emit(Query& q) {
    const std::vector<int>& r = q.route;
    std::vector<double>& path = q.path;
    path.assign(q.start, q.start + nq);
    for (size_t k = 0; k + 1 < r.size(); ++k) append_edge(r[k], r[k + 1], path);
    // drop repeated waypoints (where the two trees met)
    std::vector<double> unique(path.begin(), path.begin() + nq);
    for (size_t k = 1; k < path.size() / nq; ++k)
      if (dist(&path[k * nq], &unique[unique.size() - nq]) > 1e-12)
        unique.insert(unique.end(), path.begin() + k * nq, path.begin() + (k + 1) * nq);
    path.swap(unique);
    // the stretches proven by earlier queries were shortcut and absorbed then: shortcut
    // in proportion to the part of the route this query added
    double fresh = 0.0, total = 0.0;
    for (size_t k = 0; k + 1 < r.size(); ++k) {
      const int id = edge_between(r[k], r[k + 1]);
      const double c = dist(vertex(r[k]), vertex(r[k + 1]));
      total += c;
      if (id >= 0 && edges[id].proven == query_no_) fresh += c;
    }
    for (size_t k = 0; k + 1 < r.size(); ++k) {
      const int id = edge_between(r[k], r[k + 1]);
      if (id >= 0 && edges[id].proven == query_no_) q.st.c_route_used += edges[id].checks;
    }
    if (!route_was_known_ && fresh > 0.0) {
      const int rounds = (int)std::ceil(settings.shortcut_rounds * std::min(1.0, fresh / std::max(total, 1e-12)));
      auto tp = Clock::now();
      const long long before = world->checks;
      shortcut_path(*this, path, rounds, q.deadline);
      q.st.c_shortcut += world->checks - before;
      lap(tp, q.st.t_shortcut);
      absorb(path, q.s, q.g);
    }
  }

  // Tree vertices into the roadmap (connect), for this query's next search.
  void link_trees(Query& q) {
    // each link is a scan of the whole roadmap: between rounds, a big tree is linked
    // through an even sample of its new vertices (the others stay reachable along
    // their tree edges), about as many as the densification adds
    q.linked.resize(num_vertices(), 0);
    std::vector<int> fresh;
    for (const Tree* t : {&q.ts, &q.tg})
      for (int v : t->nodes)
        if (!q.linked[v]) fresh.push_back(v);
    const size_t cap = (size_t)std::max(4.0 * q.batch, 256.0);
    const double stride = fresh.size() > cap ? (double)fresh.size() / cap : 1.0;
    int n = 0;
    for (double x = 0.0; x < (double)fresh.size(); x += stride) {
      const int v = fresh[(size_t)x];
      if ((++n & 15) == 0 && Clock::now() > q.deadline) return;
      q.linked[v] = 1;
      connect(v);
    }
    for (int v : fresh) q.linked[v] = 1;  // the rest are not linked later either
  }
};

}  // namespace regrasp
