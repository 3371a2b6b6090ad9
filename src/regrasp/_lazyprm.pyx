# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# distutils: language = c++
"""Compiled core of regrasp: kinematic chain, Coal collision world (and the planner).

Every public method checks its arguments before any value reaches C++: real (not
complex, string or boolean) float64 arrays of the right shape, finite reals, rigid
transforms, integers that fit their C type and index ranges. Bad input raises
`regrasp.errors.InvalidArgumentError` (a ValueError; `IndexOutOfRangeError`, also an
IndexError, for indices) naming the argument, the value and what is allowed, and never
reads out of bounds. The per-state work (forward kinematics, broad phase, Coal narrow
phase, edge interpolation) never calls back into Python.
"""

from libc.stdint cimport int32_t
from libcpp cimport bool as cbool
from libcpp.vector cimport vector

import math
import numbers

import numpy as np
cimport numpy as cnp

from regrasp.errors import IndexOutOfRangeError, InvalidArgumentError
from regrasp.geometry import check_transform, real_array
from regrasp.trajectory import PathStatus

cnp.import_array()

cdef extern from "_core/world.hpp" namespace "regrasp" nogil:
    cdef cppclass World:
        World()
        World(const World& other)
        long long checks
        cbool use_covers
        cbool use_inner
        vector[char] finger
        vector[char] robot_env_skip
        double gripper
        cbool fingers_touch_object
        cbool object_touch_table
        int object_mode
        void add_joint(int parent, const double* placement, int type, const double* axis, int qidx, int gidx,
                       double travel) except +
        int num_bodies()
        int add_geom(int where, int body, const double* T, int kind, const double* params,
                     const double* vertices, int nv, const int32_t* triangles, int nt, cbool table) except +
        void clear_object()
        void set_object_static(const double* T)
        void set_object_attached(int body, const double* T) except +
        void release_object()
        void add_self_pair(int a, int b) except +
        int group_size(int where)
        int cover_nodes(int where, int idx, double* out, int max_nodes) except +
        cbool decided_on_hull(int where, int idx) except +
        int inner_balls_of(int where, int idx, double* out, int max_balls) except +
        void finalize()
        void compute_reach()
        void body_poses(const double* q, double* out)
        int list_contacts(const double* q, int* out, int max_out)
        cbool valid(const double* q)
        int edge_steps(const double* a, const double* b, double resolution_m) except +
        cbool edge_valid(const double* a, const double* b, double resolution_m, vector[double]& scratch) except +

ROBOT, ENV, OBJECT = 0, 1, 2
BOX, CYLINDER, SPHERE, MESH = 0, 1, 2, 3
KINDS = ("self", "robot-env", "robot-object", "object-env")


INT32_MAX = 2**31 - 1
UINT64_MAX = 2**64 - 1
MAX_TIME_LIMIT_S = 1e9
"""Longest time limit the planner keeps (s, ~31 years): a longer one, or infinity, means
"no practical limit" and is clamped here, so the nanosecond deadline in C++ cannot overflow."""


cdef cnp.ndarray _matrix(object T, str name):
    """A finite rigid 4x4 transform (`regrasp.geometry.check_transform`), contiguous."""
    return np.ascontiguousarray(check_transform(T, name))


cdef cnp.ndarray _joints(object q, int nq, str name):
    """`q` as a contiguous float64 vector of `nq` finite joint values, or an error naming it."""
    cdef cnp.ndarray arr = np.ascontiguousarray(real_array(q, name))
    if arr.ndim != 1 or arr.shape[0] != nq:
        raise InvalidArgumentError(name, f"expected {nq} joint values", value=np.shape(arr))
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or infinity", value=arr.tolist())
    return arr


def _integer(value, str name, lo, hi):
    """`value` as a Python int within [lo, hi] (its C type's range, or tighter)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InvalidArgumentError(name, f"must be an integer in [{lo}, {hi}]", value=value)
    v = int(value)
    if not lo <= v <= hi:
        raise InvalidArgumentError(name, f"must be an integer in [{lo}, {hi}]", value=v)
    return v


def _index(value, str name, int size):
    """An index into a group of `size` items (IndexOutOfRangeError when outside it)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InvalidArgumentError(name, f"must be an integer index in [0, {size})", value=value)
    v = int(value)
    if not 0 <= v < size:
        raise IndexOutOfRangeError(name, f"index out of range [0, {size})", value=v)
    return v


def _real(value, str name, lo=None, hi=None, bint lo_open=True):
    """`value` as a finite Python float within (lo, hi] (or [lo, hi] with lo_open=False)."""
    allowed = "a finite real number" + ("" if lo is None else f" {'>' if lo_open else '>='} {lo:g}") + (
        "" if hi is None else f" and <= {hi:g}")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InvalidArgumentError(name, f"must be {allowed}", value=value)
    try:
        v = float(value)
    except OverflowError:
        v = math.inf if value > 0 else -math.inf
    if not math.isfinite(v) or (lo is not None and not (v > lo if lo_open else v >= lo)) or (
            hi is not None and not v <= hi):
        raise InvalidArgumentError(name, f"must be {allowed}", value=value)
    return v


def _time_limit(value):
    """A positive time limit (s); beyond `MAX_TIME_LIMIT_S` (infinity included) it is clamped."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InvalidArgumentError("time_limit_s", "must be a positive number of seconds", value=value)
    try:
        v = float(value)
    except OverflowError:
        v = math.inf if value > 0 else -math.inf
    if math.isnan(v) or not v > 0:
        raise InvalidArgumentError("time_limit_s", "must be a positive number of seconds", value=value)
    return min(v, MAX_TIME_LIMIT_S)


cdef class CollisionWorld:
    """Robot, environment and object geometry with exact Coal checks.

    Build it with `add_joint` (in Pinocchio's joint order), `add_geometry`, `add_self_pair`,
    then `finalize()`. `regrasp.collision` does this from a `RobotModel`; use that.
    """

    cdef World* w
    cdef int nq
    cdef vector[double] scratch
    cdef bint finalized

    def __cinit__(self):
        self.w = new World()
        self.nq = 0
        self.finalized = False

    def __dealloc__(self):
        del self.w

    # ------------------------------------------------------------------ building
    def add_joint(self, parent, placement, joint_type, axis, qidx=-1, gidx=-1, travel=0.0):
        """Append a joint (placement in its parent, revolute=0 / prismatic=1, unit axis)."""
        cdef int c_parent = _index(parent, "parent", self.w.num_bodies())
        cdef cnp.ndarray P = _matrix(placement, "placement")
        cdef cnp.ndarray a = np.ascontiguousarray(real_array(axis, "axis")).ravel()
        if a.shape[0] != 3 or not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 1e-9:
            raise InvalidArgumentError("axis", "expected a finite non-zero 3-vector", value=axis)
        cdef int c_type = _integer(joint_type, "joint_type", 0, 1)
        cdef int c_qidx = _integer(qidx, "qidx", -1, 4095)
        cdef int c_gidx = _integer(gidx, "gidx", -1, 0)
        cdef double c_travel = _real(travel, "travel", 0.0, None, False)
        self.w.add_joint(c_parent, <double*>P.data, c_type, <double*>a.data, c_qidx, c_gidx, c_travel)
        if c_qidx + 1 > self.nq:
            self.nq = c_qidx + 1

    def add_geometry(self, where, body, T, kind, params=(), vertices=None, triangles=None,
                     bint table=False):
        """Add a box (size), cylinder (radius, length), sphere (radius) or mesh (vertices, triangles).

        `where` is 0 robot (T in `body`), 1 environment (T in the world), 2 object (T in the
        object frame). Returns the geometry's index within its group.
        """
        cdef int c_where = _integer(where, "where", ROBOT, OBJECT)
        cdef int c_kind = _integer(kind, "kind", BOX, MESH)
        cdef int c_body = 0
        if c_where == ROBOT:
            c_body = _index(body, "body", self.w.num_bodies())
        else:
            c_body = _integer(body, "body", -INT32_MAX, INT32_MAX)
        cdef cnp.ndarray M = _matrix(T, "T")
        cdef cnp.ndarray p = np.ascontiguousarray(real_array(params, "params")).ravel()
        cdef cnp.ndarray V = np.zeros((1, 3), dtype=np.float64)
        cdef cnp.ndarray F = np.zeros((1, 3), dtype=np.int32)
        need = {BOX: 3, CYLINDER: 2, SPHERE: 1, MESH: 0}
        if c_kind != MESH:
            if p.shape[0] != need[c_kind] or not np.all(np.isfinite(p)) or np.any(p <= 0):
                raise InvalidArgumentError("params", f"expected {need[c_kind]} positive finite values", value=params)
        else:
            if vertices is None or triangles is None:
                raise InvalidArgumentError("vertices", "a mesh needs vertices (N, 3) and triangles (M, 3)")
            V = np.ascontiguousarray(real_array(vertices, "vertices"))
            Fi = real_array(triangles, "triangles")
            if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 3 or not np.all(np.isfinite(V)):
                raise InvalidArgumentError("vertices", "expected a finite (N>=3, 3) array", value=np.shape(V))
            if Fi.ndim != 2 or Fi.shape[1] != 3 or Fi.shape[0] < 1 or not np.all(Fi == np.round(Fi)):
                raise InvalidArgumentError("triangles", "expected an (M>=1, 3) integer array", value=np.shape(Fi))
            if Fi.min() < 0 or Fi.max() >= V.shape[0]:
                raise IndexOutOfRangeError("triangles", f"index vertices outside [0, {V.shape[0]})")
            F = np.ascontiguousarray(Fi, dtype=np.int32)
        return self.w.add_geom(c_where, c_body, <double*>M.data, c_kind, <double*>p.data if c_kind != MESH else NULL,
                               <double*>V.data, V.shape[0], <int32_t*>F.data, F.shape[0], table)

    def add_self_pair(self, a, b):
        """Check robot geometries `a` and `b` against each other."""
        n = <int>self.w.finger.size()
        self.w.add_self_pair(_index(a, "a", n), _index(b, "b", n))

    cdef (int, int) _geometry(self, where, index) except *:
        """`where` (0 robot, 1 environment, 2 object) and `index` checked against that group."""
        cdef int c_where = _integer(where, "where", ROBOT, OBJECT)
        return c_where, _index(index, "index", self.w.group_size(c_where))

    def sphere_cover(self, where, index):
        """The sphere cover of a geometry (`where` 0 robot, 1 environment, 2 object) as an
        (n, 6) array of tree nodes: centre (geometry frame), radius, left and right child
        rows (-1 at a leaf), row 0 the root; (0, 6) when the shape has none."""
        cdef int c_where, c_index
        c_where, c_index = self._geometry(where, index)
        cdef int n = self.w.cover_nodes(c_where, c_index, NULL, 0)
        cdef cnp.ndarray out = np.zeros((max(n, 1), 6), dtype=np.float64)
        self.w.cover_nodes(c_where, c_index, <double*>out.data, n)
        return out[:n]

    def decided_on_hull(self, where, index):
        """Whether a mesh geometry (`where` 0 robot, 1 environment, 2 object) is the closed,
        outward-wound surface of its convex hull, so that its contacts are decided on the hull
        (the solid it bounds) without its triangles' BVH; False for primitives and for any
        other mesh."""
        cdef int c_where, c_index
        c_where, c_index = self._geometry(where, index)
        return bool(self.w.decided_on_hull(c_where, c_index))

    def inner_balls(self, where, index):
        """The balls inside a mesh decided on its hull (`where` 0 robot, 1 environment,
        2 object) as an (n, 4) array: centre (geometry frame) and radius. One that reaches
        another solid proves a contact without GJK; (0, 4) for every other shape."""
        cdef int c_where, c_index
        c_where, c_index = self._geometry(where, index)
        cdef int n = self.w.inner_balls_of(c_where, c_index, NULL, 0)
        cdef cnp.ndarray out = np.zeros((max(n, 1), 4), dtype=np.float64)
        self.w.inner_balls_of(c_where, c_index, <double*>out.data, n)
        return out[:n]

    def set_finger(self, geom, bint is_finger):
        """Mark a robot geometry as a finger: it may touch the object when that is allowed."""
        cdef int g = _index(geom, "geom", <int>self.w.finger.size())
        self.w.finger[g] = is_finger

    def set_env_skip(self, geom, bint skip):
        """Never check this robot geometry against the environment (e.g. wheels on the floor)."""
        cdef int g = _index(geom, "geom", <int>self.w.robot_env_skip.size())
        self.w.robot_env_skip[g] = skip

    def finalize(self):
        self.w.finalize()
        self.finalized = True

    def clone(self):
        """An independent copy that shares the (immutable) geometry: no mesh is rebuilt."""
        self._require()
        cdef CollisionWorld other = CollisionWorld.__new__(CollisionWorld)
        del other.w
        other.w = new World(self.w[0])
        other.w.checks = 0
        other.nq = self.nq
        other.finalized = True
        return other

    # ------------------------------------------------------------------ situation
    property gripper_value:
        """Finger-joint value (m) used by every check."""
        def __get__(self):
            return self.w.gripper
        def __set__(self, v):
            self.w.gripper = _real(v, "gripper_value")
            self.w.compute_reach()

    property fingers_touch_object:
        def __get__(self):
            return self.w.fingers_touch_object
        def __set__(self, bint v):
            self.w.fingers_touch_object = v

    property object_touch_table:
        def __get__(self):
            return self.w.object_touch_table
        def __set__(self, bint v):
            self.w.object_touch_table = v

    property use_sphere_covers:
        """Whether a pair's sphere covers are tested before Coal (they only ever spare Coal a
        pair that is apart: the verdicts are the same either way)."""
        def __get__(self):
            return self.w.use_covers
        def __set__(self, bint v):
            self.w.use_covers = v

    property use_inner_balls:
        """Whether a pair's inner balls are tested before Coal (they only ever spare Coal a
        pair in contact: the verdicts are the same either way)."""
        def __get__(self):
            return self.w.use_inner
        def __set__(self, bint v):
            self.w.use_inner = v

    property checks:
        """State checks performed so far."""
        def __get__(self):
            return self.w.checks
        def __set__(self, long long v):
            self.w.checks = v

    property object_mode:
        def __get__(self):
            return self.w.object_mode

    property num_bodies:
        def __get__(self):
            return self.w.num_bodies()

    def clear_object(self):
        self.w.clear_object()

    def set_object_static(self, T_world_object):
        cdef cnp.ndarray M = _matrix(T_world_object, "T_world_object")
        self.w.set_object_static(<double*>M.data)

    def set_object_attached(self, body, T_body_object):
        cdef int c_body = _index(body, "body", self.w.num_bodies())
        cdef cnp.ndarray M = _matrix(T_body_object, "T_body_object")
        self.w.set_object_attached(c_body, <double*>M.data)

    def release_object(self):
        self.w.release_object()

    # ------------------------------------------------------------------ queries
    cdef cnp.ndarray _q(self, object q, str name):
        self._require()
        return _joints(q, self.nq, name)

    cdef _require(self):
        if not self.finalized:
            raise RuntimeError("CollisionWorld.finalize() has not been called")

    def is_valid(self, q):
        """True when the configuration is free of every checked contact."""
        cdef cnp.ndarray a = self._q(q, "q")
        return self.w.valid(<double*>a.data)

    def is_valid_batch(self, qs):
        """Validity of each row of an (N, nq) array, in one call."""
        self._require()
        cdef cnp.ndarray Q = np.ascontiguousarray(real_array(qs, "qs"))
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InvalidArgumentError("qs", f"expected shape (N, {self.nq})", value=np.shape(Q))
        if not np.all(np.isfinite(Q)):
            raise InvalidArgumentError("qs", "contains NaN or infinity")
        cdef cnp.ndarray out = np.zeros(Q.shape[0], dtype=np.uint8)
        cdef double* base = <double*>Q.data
        cdef unsigned char* o = <unsigned char*>out.data
        cdef Py_ssize_t i, n = Q.shape[0]
        cdef int nq = self.nq
        with nogil:
            for i in range(n):
                o[i] = self.w.valid(base + i * nq)
        return out.astype(bool)

    def edge_steps(self, q0, q1, resolution_m=0.01):
        """Checked states an edge needs at `resolution_m` (at most 2^24, else an error)."""
        cdef cnp.ndarray a = self._q(q0, "q0")
        cdef cnp.ndarray b = self._q(q1, "q1")
        cdef double res = _real(resolution_m, "resolution_m", 0.0)
        try:
            return self.w.edge_steps(<double*>a.data, <double*>b.data, res)
        except ValueError as exc:  # the C++ step bound
            raise InvalidArgumentError("resolution_m", str(exc), value=resolution_m) from None

    def is_edge_valid(self, q0, q1, resolution_m=0.01, bint check_ends=True):
        """True when the straight joint-space segment is free, checked so that no robot or
        held-object point moves more than `resolution_m` between two checked states."""
        cdef cnp.ndarray a = self._q(q0, "q0")
        cdef cnp.ndarray b = self._q(q1, "q1")
        cdef double res = _real(resolution_m, "resolution_m", 0.0)
        if check_ends and not (self.w.valid(<double*>a.data) and self.w.valid(<double*>b.data)):
            return False
        try:
            return self.w.edge_valid(<double*>a.data, <double*>b.data, res, self.scratch)
        except ValueError as exc:  # the C++ step bound
            raise InvalidArgumentError("resolution_m", str(exc), value=resolution_m) from None

    def contacts(self, q):
        """Every contact at `q` as (kind, a, b): kind in KINDS, indices within their groups."""
        cdef cnp.ndarray a = self._q(q, "q")
        cdef int cap = 4096
        cdef cnp.ndarray out = np.zeros((cap, 3), dtype=np.int32)
        cdef int n = self.w.list_contacts(<double*>a.data, <int*>out.data, cap)
        return [(KINDS[out[i, 0]], int(out[i, 1]), int(out[i, 2])) for i in range(min(n, cap))]

    def body_poses(self, q):
        """World pose (4x4) of every chain body at `q`: body 0 is the universe."""
        cdef cnp.ndarray a = self._q(q, "q")
        cdef cnp.ndarray out = np.zeros((self.w.num_bodies(), 4, 4), dtype=np.float64)
        self.w.body_poses(<double*>a.data, <double*>out.data)
        return out


# ====================================================================== planner

cdef extern from "_core/lazyprm.hpp" namespace "regrasp" nogil:
    ctypedef int (*UserConstraintFn)(void* ctx, const double* q, double* F, double* J)

    cdef cppclass Tf:
        pass

    cdef cppclass Constraint:
        int type
        int body
        double z0
        int user_dim
        UserConstraintFn user_fn
        void* user_ctx
        cbool support
        double support_cx, support_cy, support_ax, support_ay, support_hx, support_hy

    ctypedef struct PlannerSettings:
        double resolution_m
        double max_step
        double interp_step
        double stray_factor
        double tolerance
        int max_newton
        int k_neighbors
        double max_edge
        int batch
        int shortcut_rounds
        double tree_range
        double tree_range_constrained
        int tree_rounds
        double min_extension
        cbool partial_extension
        double batch_growth
        int lazy_routes_per_round
        double escape_distance_m
        double escape_step_m
        cbool lazy_trees
        double unknown_edge_factor
        double absorb_spacing
        double local_fraction
        cbool probe_midpoints
        double domain_factor

    cdef cppclass PlanStats:
        long long collision_checks
        long long clearance_certificates
        long long samples
        long long projections_failed
        int roadmap_nodes
        int roadmap_edges
        int searches
        double time_s
        double t_search, t_validate, t_trees, t_escape, t_grow, t_link
        int tree_meets, tree_nodes
        double t_shortcut
        long long c_ends, c_route_used, c_route_free, c_route_blocked, c_tree_states, c_grow, c_escape, c_shortcut

    ctypedef enum CorePathStatus "regrasp::PathStatus":
        PATH_SOLVED "regrasp::PATH_SOLVED"
        PATH_TIMEOUT "regrasp::PATH_TIMEOUT"
        PATH_INVALID_START "regrasp::PATH_INVALID_START"
        PATH_INVALID_GOAL "regrasp::PATH_INVALID_GOAL"

    cdef cppclass LazyPRMCore "regrasp::LazyPRM":
        LazyPRMCore(World* w, const double* lo, const double* hi, const PlannerSettings& s)
        Constraint constraint
        PlannerSettings settings
        int ee_body
        void clear()
        void clear_query()
        int num_vertices()
        double residual(const double* q)
        cbool project(double* q)
        double support_slack_at(const double* q)
        CorePathStatus plan(const double* start, const double* goal, double time_limit_s, unsigned long long seed,
                            vector[double]& path, PlanStats& st) except +

cdef extern from *:
    """
    #include "_core/lazyprm.hpp"
    static void regrasp_set_constraint_frame(regrasp::Constraint& c, const double* T, const double* u) {
      c.body_object = regrasp::tf_from_rowmajor(T);
      c.u = regrasp::Vec3(u[0], u[1], u[2]).normalized();
    }
    static void regrasp_set_support_com(regrasp::Constraint& c, const double* com) {
      c.com_object = regrasp::Vec3(com[0], com[1], com[2]);
    }
    static void regrasp_set_grasp_frame(regrasp::LazyPRM& p, int body, const double* T) {
      p.ee_body = body;
      p.body_grasp = regrasp::tf_from_rowmajor(T);
    }
    """
    void regrasp_set_constraint_frame(Constraint& c, const double* T, const double* u)
    void regrasp_set_grasp_frame(LazyPRMCore& p, int body, const double* T)
    void regrasp_set_support_com(Constraint& c, const double* com)


NONE, SLIDE, UPRIGHT, USER = 0, 1, 2, 3

_PATH_STATUS = {PATH_SOLVED: PathStatus.SOLVED, PATH_TIMEOUT: PathStatus.TIMEOUT,
                PATH_INVALID_START: PathStatus.INVALID_START, PATH_INVALID_GOAL: PathStatus.INVALID_GOAL}
"""The core's `regrasp::PathStatus`, member by member, as the library's `PathStatus`."""


cdef class CoreStats:
    """Counters of one core query, and where its time went (s), read from the core's PlanStats.

    `planning_time_s` is the core's whole query; the `t_*` fields split it (roadmap search,
    route validation, tree growth, escapes, roadmap densification, linking tree vertices),
    for profiling. `clearance_certificates` counts the distance certificates that spared
    collision checks (`regrasp/_core/clearance.hpp`). `tree_meets` counts the times the two trees met, `tree_nodes` their size.
    `t_shortcut` is the time spent shortcutting the found path; `checks_by_purpose` splits
    `collision_checks` by what they were for (they add up to it).
    """

    cdef readonly long long collision_checks, clearance_certificates, samples, projections_failed
    cdef readonly int roadmap_nodes, roadmap_edges, searches, tree_meets, tree_nodes
    cdef readonly double planning_time_s, t_search, t_validate, t_trees, t_escape, t_grow, t_link, t_shortcut
    cdef readonly dict checks_by_purpose

    def __repr__(self):
        return (f"CoreStats(collision_checks={self.collision_checks}, samples={self.samples}, "
                f"roadmap_nodes={self.roadmap_nodes}, searches={self.searches}, "
                f"planning_time_s={self.planning_time_s:.4f})")


cdef CoreStats _core_stats(const PlanStats& st):
    cdef CoreStats out = CoreStats.__new__(CoreStats)
    out.collision_checks, out.samples, out.projections_failed = st.collision_checks, st.samples, st.projections_failed
    out.clearance_certificates = st.clearance_certificates
    out.roadmap_nodes, out.roadmap_edges, out.searches = st.roadmap_nodes, st.roadmap_edges, st.searches
    out.tree_meets, out.tree_nodes, out.planning_time_s = st.tree_meets, st.tree_nodes, st.time_s
    out.t_search, out.t_validate, out.t_trees = st.t_search, st.t_validate, st.t_trees
    out.t_escape, out.t_grow, out.t_link, out.t_shortcut = st.t_escape, st.t_grow, st.t_link, st.t_shortcut
    out.checks_by_purpose = {"ends": st.c_ends, "route_used": st.c_route_used, "route_free": st.c_route_free, "route_blocked": st.c_route_blocked,
                             "tree_states": st.c_tree_states, "grow": st.c_grow, "escape": st.c_escape,
                             "shortcut": st.c_shortcut}
    return out


cdef class CoreResult:
    """What `LazyPRM.plan` answers: a `PathStatus`, the path (N, nq) (empty unless solved) and
    the query's `CoreStats`."""

    cdef readonly object status
    cdef readonly cnp.ndarray path
    cdef readonly CoreStats stats

    @property
    def solved(self):
        return self.status is PathStatus.SOLVED

    def __repr__(self):
        return f"CoreResult(status={self.status.value!r}, path=<{self.path.shape[0]} waypoints>, stats={self.stats!r})"


cdef int _user_trampoline(void* ctx, const double* q, double* F, double* J) noexcept with gil:
    """Calls a Python (residual, jacobian) pair: the slower path for user constraints."""
    cdef object fn = <object>ctx
    cdef int n = fn.nq, m = fn.dim, i
    try:
        qa = np.empty(n)
        for i in range(n):
            qa[i] = q[i]
        f = np.asarray(fn.residual(qa), dtype=np.float64).ravel()
        jac = np.asarray(fn.jacobian(qa), dtype=np.float64)
        if f.shape[0] != m or jac.shape != (m, n) or not (np.all(np.isfinite(f)) and np.all(np.isfinite(jac))):
            fn.error = ValueError(f"user constraint returned residual shape {f.shape} / jacobian {jac.shape}, "
                                  f"expected ({m},) / ({m}, {n}), finite")
            return 1
        for i in range(m):
            F[i] = f[i]
        flat = jac.ravel()
        for i in range(m * n):
            J[i] = flat[i]
        return 0
    except Exception as exc:  # reported after the planner returns
        fn.error = exc
        return 1


MAX_SEGMENT_STEPS = 2**24
"""Most waypoints one straight edge may be cut into (the C++ core refuses more)."""

SETTINGS = {
    # name: (kind, lower, upper, lower bound open)   kind: "real", "int" or "bool"
    "resolution_m": ("real", 1e-5, 10.0, False),
    "max_step": ("real", 1e-4, 10.0, False),
    "interp_step": ("real", 1e-4, 10.0, False),
    "stray_factor": ("real", 1.0, 1e3, False),
    "tolerance": ("real", 1e-12, 1.0, False),
    "max_newton": ("int", 1, 10_000, False),
    "k_neighbors": ("int", 1, 4096, False),
    "max_edge": ("real", 0.0, 1e3, True),
    "batch": ("int", 1, 4096, False),
    "shortcut_rounds": ("int", 0, 100_000, False),
    "tree_range": ("real", 0.0, 1e3, True),
    "tree_range_constrained": ("real", 0.0, 1e3, True),
    "tree_rounds": ("int", 1, 2**20, False),
    "min_extension": ("real", 0.0, 1e3, True),
    "partial_extension": ("bool", None, None, False),
    "batch_growth": ("real", 1.0, 1e3, False),
    "lazy_routes_per_round": ("int", 1, 10_000, False),
    "escape_distance_m": ("real", 0.0, 10.0, False),
    "escape_step_m": ("real", 1e-4, 10.0, False),
    "lazy_trees": ("bool", None, None, False),
    "unknown_edge_factor": ("real", 1.0, 1e6, False),
    "absorb_spacing": ("real", 1e-3, 1e3, False),
    "local_fraction": ("real", 0.0, 1.0, False),
    "probe_midpoints": ("bool", None, None, False),
    "domain_factor": ("real", 0.0, 1e3, False),
}
"""Every planner setting (a field of the core's `PlannerSettings`) and the range the core
accepts; the defaults are `regrasp.motion.PlannerSettings`'s. Integer caps keep the core's
`int` arithmetic from overflowing (tree rounds grow 64-fold, Newton loops count up to
the cap); lower bounds on steps keep every per-edge step count within 2^24."""


def check_setting(str name, value):
    """One planner setting as the core's type, or `InvalidArgumentError` naming the range."""
    if name not in SETTINGS:
        raise InvalidArgumentError("settings", f"unknown planner setting {name!r}")
    kind, lo, hi, lo_open = SETTINGS[name]
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise InvalidArgumentError(name, "must be true or false", value=value)
        return bool(value)
    if kind == "int":
        return _integer(value, name, lo, hi)
    return _real(value, name, lo, hi, lo_open)


def check_settings(settings):
    """Every field of `SETTINGS`, read from the attributes of `settings` (a
    `regrasp.motion.PlannerSettings`) and checked by `check_setting`, as a dict of the core's
    types; `InvalidArgumentError` names a missing or out-of-range field."""
    values = {}
    for name in SETTINGS:
        try:
            value = getattr(settings, name)
        except AttributeError:
            raise InvalidArgumentError("settings", f"has no planner setting {name!r}",
                                       value=type(settings).__name__) from None
        values[name] = check_setting(name, value)
    return values


cdef PlannerSettings _core_settings(object settings, double joint_span) except *:
    """The core's one settings struct from `settings`, every field checked (`check_settings`),
    and `max_step` fine enough only as far as the widest joint range keeps an edge within
    `MAX_SEGMENT_STEPS` waypoints."""
    values = check_settings(settings)
    if joint_span / values["max_step"] > MAX_SEGMENT_STEPS:
        raise InvalidArgumentError("max_step", f"a joint range of {joint_span:g} needs more than "
                                   f"{MAX_SEGMENT_STEPS} waypoints per edge at this step", value=values["max_step"])
    cdef PlannerSettings out = values
    return out


def _support_rectangle(support):
    """(com (3,) contiguous, centre, unit axis, half sizes) from `support`, or an
    `InvalidArgumentError` naming the part of `support` that is wrong."""
    try:
        com_in_object, centre, axis, half = support
    except (TypeError, ValueError):
        raise InvalidArgumentError("support", "expected (com_in_object, (cx, cy), (ax, ay), (hx, hy))",
                                   value=support) from None
    com = np.ascontiguousarray(real_array(com_in_object, "support com_in_object"), dtype=np.float64).ravel()
    if com.shape[0] != 3 or not np.all(np.isfinite(com)):
        raise InvalidArgumentError("support com_in_object", "expected a finite 3-vector", value=com_in_object)
    out = [com]
    for name, value in (("centre", centre), ("axis", axis), ("half sizes", half)):
        v = np.asarray(real_array(value, f"support {name}"), dtype=np.float64).ravel()
        if v.shape[0] != 2 or not np.all(np.isfinite(v)):
            raise InvalidArgumentError(f"support {name}", "expected two finite numbers", value=value)
        out.append((float(v[0]), float(v[1])))
    ax, ay = out[2]
    if abs(math.hypot(ax, ay) - 1.0) > 1e-6:
        raise InvalidArgumentError("support axis", "must be a unit vector (to 1e-6)", value=(ax, ay))
    hx, hy = out[3]
    if not (hx > 0 and hy > 0):
        raise InvalidArgumentError("support half sizes", "must be positive (m)", value=(hx, hy))
    return out


cdef class LazyPRM:
    """Constrained lazy PRM over one manifold; the roadmap persists across `plan` calls.

    `clear()` drops the roadmap; `clear_query()` turns the last query's start and goal into
    ordinary roadmap vertices (each `plan` does so first).
    """

    cdef LazyPRMCore* core
    cdef CollisionWorld world
    cdef int nq
    cdef object user  # keeps a user constraint alive while the core points at it
    cdef public object lower, upper

    def __cinit__(self, CollisionWorld world, lower, upper, settings):
        """`settings`: every planner setting, as the attributes of a
        `regrasp.motion.PlannerSettings` (each checked against `SETTINGS`)."""
        world._require()
        cdef cnp.ndarray lo = _joints(lower, world.nq, "lower")
        cdef cnp.ndarray hi = _joints(upper, world.nq, "upper")
        if not np.all(lo <= hi):
            raise InvalidArgumentError("lower", "must be <= upper in every joint", value=lo.tolist())
        cdef PlannerSettings s = _core_settings(settings, float(np.max(hi - lo)) if world.nq else 0.0)
        self.world = world
        self.nq = world.nq
        self.lower, self.upper = lo.copy(), hi.copy()
        self.core = new LazyPRMCore(world.w, <double*>lo.data, <double*>hi.data, s)
        self.user = None

    def __dealloc__(self):
        if self.core != NULL:
            del self.core

    def set_constraint(self, kind, body=0, T_body_object=None, z0=0.0, up_in_object=(0.0, 0.0, 1.0),
                       user=None, support=None):
        """Built-in constraint (NONE, SLIDE, UPRIGHT) on the object riding on `body`, or USER.

        For USER, `user` has attributes `nq`, `dim`, `residual(q)` and `jacobian(q)`.
        `support` (SLIDE only) is `(com_in_object, (cx, cy), (ax, ay), (hx, hy))`: every state
        the planner admits keeps the object-frame point `com_in_object` (the predicted centre
        of mass) over the world-xy rectangle of centre (cx, cy), first side along the unit
        (ax, ay) and half sizes (hx, hy) (the table top inset by a margin). None: no rule.
        Every argument is checked before anything changes; a refused call leaves the
        constraint and the roadmap as they were. Changing the constraint drops the roadmap
        (it belonged to another manifold).
        """
        cdef cnp.ndarray T = None
        cdef cnp.ndarray u = None
        cdef cnp.ndarray com = None
        cdef Constraint* c
        cdef int c_kind = _integer(kind, "kind", NONE, USER)
        cdef int c_body = 0
        cdef double c_z0 = 0.0
        rect = None
        if c_kind in (SLIDE, UPRIGHT):
            c_body = _index(body, "body", self.world.w.num_bodies())
            T = _matrix(T_body_object, "T_body_object")
            u = np.ascontiguousarray(real_array(up_in_object, "up_in_object"), dtype=np.float64).ravel()
            if u.shape[0] != 3 or not np.all(np.isfinite(u)) or np.linalg.norm(u) < 1e-9:
                raise InvalidArgumentError("up_in_object", "expected a finite non-zero 3-vector", value=up_in_object)
            c_z0 = _real(z0, "z0")
        elif c_kind == USER:
            if user is None or int(user.nq) != self.nq or int(user.dim) < 1 or int(user.dim) >= self.nq:
                raise InvalidArgumentError("user", f"a user constraint needs nq == {self.nq} and 1 <= dim < nq",
                                           value=None if user is None else (user.nq, user.dim))
        if support is not None:
            if c_kind != SLIDE:
                raise InvalidArgumentError("support", "applies to the SLIDE constraint only", value=f"kind {c_kind}")
            rect = _support_rectangle(support)
            com = rect[0]
        # every argument is good: now change the constraint
        self.core.clear()
        self.core.constraint.type = c_kind
        self.core.constraint.support = False
        self.user = None
        if c_kind in (SLIDE, UPRIGHT):
            self.core.constraint.body = c_body
            self.core.constraint.z0 = c_z0
            regrasp_set_constraint_frame(self.core.constraint, <double*>T.data, <double*>u.data)
        elif c_kind == USER:
            user.error = None
            self.user = user
            self.core.constraint.user_dim = int(user.dim)
            self.core.constraint.user_fn = _user_trampoline
            self.core.constraint.user_ctx = <void*>user
        if rect is not None:
            regrasp_set_support_com(self.core.constraint, <double*>com.data)
            c = &self.core.constraint
            c.support_cx, c.support_cy = rect[1]
            c.support_ax, c.support_ay = rect[2]
            c.support_hx, c.support_hy = rect[3]
            c.support = True

    def support_slack(self, q):
        """How far (m) inside the support rectangle the predicted centre of mass lies at `q`
        (negative: outside); +inf when the constraint has no support rule."""
        cdef cnp.ndarray a = self._q(q, "q")
        return self.core.support_slack_at(<double*>a.data)

    def set_grasp_frame(self, body, T_body_grasp):
        """The grasp frame (on chain `body`), for Cartesian escapes from the query's ends."""
        cdef int c_body = _index(body, "body", self.world.w.num_bodies())
        cdef cnp.ndarray T = _matrix(T_body_grasp, "T_body_grasp")
        regrasp_set_grasp_frame(self.core[0], c_body, <double*>T.data)

    def clear(self):
        """Drop the roadmap: every vertex and edge."""
        self.core.clear()

    def clear_query(self):
        """Keep the last query's start and goal as ordinary roadmap vertices (each `plan`
        does this first; nothing is dropped)."""
        self.core.clear_query()

    property roadmap_nodes:
        def __get__(self):
            return self.core.num_vertices()

    property settings:
        """The settings the core plans with, read back from its struct (a dict by field)."""
        def __get__(self):
            return self.core.settings

    cdef cnp.ndarray _q(self, object q, str name):
        return _joints(q, self.nq, name)

    def residual(self, q):
        """Norm of the constraint residual at `q` (0 for free motion)."""
        cdef cnp.ndarray a = self._q(q, "q")
        r = self.core.residual(<double*>a.data)
        self._raise_user()
        return r

    def project(self, q):
        """`q` projected onto the manifold within the joint limits, or None."""
        cdef cnp.ndarray a = self._q(q, "q").copy()
        ok = self.core.project(<double*>a.data)
        self._raise_user()
        return a if ok else None

    def _raise_user(self):
        if self.user is not None and self.user.error is not None:
            err, self.user.error = self.user.error, None
            raise err

    def plan(self, start, goal, time_limit_s, seed):
        """A `CoreResult`: status, path (N, nq) and stats. Start and goal are checked by the
        caller against limits and the manifold; here only shapes and finiteness. `seed` is an
        integer in [0, 2^64); a time limit above `MAX_TIME_LIMIT_S` s (or infinite) is
        clamped to it."""
        cdef cnp.ndarray a = self._q(start, "start")
        cdef cnp.ndarray b = self._q(goal, "goal")
        cdef double limit = _time_limit(time_limit_s)
        cdef unsigned long long c_seed = _integer(seed, "seed", 0, UINT64_MAX)
        cdef vector[double] path
        cdef PlanStats st
        cdef CorePathStatus status
        try:
            if self.user is None:
                with nogil:
                    status = self.core.plan(<double*>a.data, <double*>b.data, limit, c_seed, path, st)
            else:
                status = self.core.plan(<double*>a.data, <double*>b.data, limit, c_seed, path, st)
        except ValueError as exc:  # a C++ step bound (resolution or step too fine for an edge)
            self._raise_user()
            raise InvalidArgumentError("settings", str(exc)) from None
        self._raise_user()
        n = path.size() // self.nq
        cdef CoreResult out = CoreResult.__new__(CoreResult)
        out.status = _PATH_STATUS[status]
        out.path = np.array([path[i] for i in range(path.size())], dtype=np.float64).reshape(n, self.nq)
        out.stats = _core_stats(st)
        return out

# ------------------------------------------------------------------ inverse kinematics
# (speed, issue 15: the Newton iterations of regrasp.kinematics and regrasp.straight)

cdef extern from "_core/ik.hpp" namespace "regrasp" nogil:
    cdef cppclass IkParams:
        double tol_m, tol_rad, damping, max_step
        int max_iterations
    cdef cppclass FollowParams:
        int iterations, null_rounds
        double damping, pull, tol_m, tol_rad, max_newton_step, null_step
    cdef cppclass PoseIkCore "regrasp::PoseIk":
        PoseIkCore()
        int body
        vector[double] lower, upper
        vector[char] continuous
        int nq()
        cbool solve(const Tf& target, double* q, const IkParams& s)
        cbool follow(const Tf& target, const double* q_from, const double* q_ref, double* q, const FollowParams& f)
        int cartesian(const double* q0, const Tf& goal, double step_m, double step_rad, double max_joint_step,
                      const IkParams& s, vector[double]& out, double& where, int& step, int& steps)
        cbool follow_line(const double* q0, const double* q1, const Tf& T0, const Vec3& dp, double dyaw,
                          const Tf& object_frame, int steps, int max_bisect, double max_joint_step,
                          const FollowParams& f, vector[double]& out)

cdef extern from *:
    """
    #include "_core/ik.hpp"
    static void regrasp_ik_setup(regrasp::PoseIk& ik, const regrasp::World& w, int body, const double* T) {
      ik.chain = w.chain;
      ik.body = body;
      ik.body_frame = regrasp::tf_from_rowmajor(T);
    }
    static regrasp::Tf regrasp_ik_tf(const double* T) { return regrasp::tf_from_rowmajor(T); }
    static regrasp::Vec3 regrasp_ik_vec(const double* v) { return regrasp::Vec3(v[0], v[1], v[2]); }
    static void regrasp_ik_frame(const regrasp::PoseIk& ik, const double* q, double* out) {
      std::vector<regrasp::Tf> bodies;
      regrasp::tf_to_rowmajor(ik.frame(q, bodies), out);
    }
    """
    void regrasp_ik_setup(PoseIkCore& ik, const World& w, int body, const double* T)
    Tf regrasp_ik_tf(const double* T)
    cppclass Vec3 "regrasp::Vec3":
        pass
    Vec3 regrasp_ik_vec(const double* v)
    void regrasp_ik_frame(const PoseIkCore& ik, const double* q, double* out)

CARTESIAN_STATUS = ("ok", "no_ik", "jump")


cdef FollowParams _follow_params(iterations, damping, pull, null_rounds, tol_m, tol_rad, max_newton_step,
                                 null_step) except *:
    """The straight follower's settings, each checked and named."""
    cdef FollowParams f
    f.iterations = _integer(iterations, "iterations", 1, INT32_MAX)
    f.null_rounds = _integer(null_rounds, "null_rounds", 0, INT32_MAX)
    f.damping = _real(damping, "damping", 0.0, None, False)
    f.pull = _real(pull, "pull", 0.0, None, False)
    f.tol_m = _real(tol_m, "tol_m", 0.0)
    f.tol_rad = _real(tol_rad, "tol_rad", 0.0)
    f.max_newton_step = _real(max_newton_step, "max_newton_step", 0.0)
    f.null_step = _real(null_step, "null_step", 0.0)
    return f


cdef cnp.ndarray _target(object T, str name):
    """A finite 4x4 float64 target, contiguous: the cheap check of the IK's hot calls (their
    callers build targets from transforms `check_transform` has already passed)."""
    cdef cnp.ndarray arr = np.ascontiguousarray(T, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] != 4 or arr.shape[1] != 4:
        raise InvalidArgumentError(name, "must be a 4x4 homogeneous transform", value=np.shape(arr))
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "must be finite (a transform holds NaN or infinity)")
    return arr


cdef class PoseIk:
    """IK of one frame (`body`'s pose times `T_body_frame`) on a `CollisionWorld`'s chain
    (copied: the world may go), within the joint limits `lower`/`upper`; `continuous`
    joints wrap instead. `regrasp.kinematics` builds one per robot; use that."""

    cdef PoseIkCore core
    cdef int nq

    def __init__(self, CollisionWorld world, body, T_body_frame, lower, upper, continuous):
        cdef int c_body = _index(body, "body", world.w.num_bodies())
        cdef cnp.ndarray M = _matrix(T_body_frame, "T_body_frame")
        regrasp_ik_setup(self.core, world.w[0], c_body, <double*>M.data)
        self.nq = self.core.nq()
        lo = _joints(lower, self.nq, "lower")
        hi = _joints(upper, self.nq, "upper")
        cont = np.asarray(continuous, dtype=bool).ravel()
        if cont.shape[0] != self.nq:
            raise InvalidArgumentError("continuous", f"must have {self.nq} entries", value=cont.shape[0])
        if np.any(lo > hi):
            raise InvalidArgumentError("lower", "must not exceed upper")
        self.core.lower = [float(v) for v in lo]
        self.core.upper = [float(v) for v in hi]
        self.core.continuous = [1 if v else 0 for v in cont]

    property nq:
        def __get__(self):
            return self.nq

    cdef IkParams _params(self, tol_m, tol_rad, damping, max_step, max_iterations):
        cdef IkParams p
        p.tol_m = _real(tol_m, "tol_m", 0.0)
        p.tol_rad = _real(tol_rad, "tol_rad", 0.0)
        p.damping = _real(damping, "damping", 0.0, None, False)
        p.max_step = _real(max_step, "max_step", 0.0)
        p.max_iterations = _integer(max_iterations, "max_iterations", 1, INT32_MAX)
        return p

    def frame(self, q):
        """The frame's world pose (4x4) at `q`."""
        cdef cnp.ndarray a = _joints(q, self.nq, "q")
        cdef cnp.ndarray out = np.empty((4, 4), dtype=np.float64)
        regrasp_ik_frame(self.core, <double*>a.data, <double*>out.data)
        return out

    def frames(self, qs):
        """The frame's world poses (N, 4, 4) at the configurations `qs` (N, nq)."""
        cdef cnp.ndarray Q = np.ascontiguousarray(real_array(qs, "qs"), dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.nq or not np.all(np.isfinite(Q)):
            raise InvalidArgumentError("qs", f"must be a finite (N, {self.nq}) array", value=np.shape(Q))
        cdef cnp.ndarray out = np.empty((Q.shape[0], 4, 4), dtype=np.float64)
        cdef double* qb = <double*>Q.data
        cdef double* ob = <double*>out.data
        cdef Py_ssize_t i, n = Q.shape[0]
        for i in range(n):
            regrasp_ik_frame(self.core, qb + i * self.nq, ob + 16 * i)
        return out

    def solve(self, target, q0, tol_m, tol_rad, damping, max_step, max_iterations):
        """The joint vector damped least squares reaches from `q0`, or None."""
        cdef cnp.ndarray M = _target(target, "target")
        cdef cnp.ndarray q = _joints(q0, self.nq, "q0").copy()
        cdef IkParams p = self._params(tol_m, tol_rad, damping, max_step, max_iterations)
        cdef Tf T = regrasp_ik_tf(<double*>M.data)
        cdef cbool ok
        with nogil:
            ok = self.core.solve(T, <double*>q.data, p)
        return q if ok else None

    def follow(self, target, q_from, q_ref, iterations, damping, pull, null_rounds, tol_m, tol_rad,
               max_newton_step, null_step):
        """`regrasp.straight`'s follower: the joint vector near `q_from` holding `target`,
        pulled toward `q_ref` in the null space, or None."""
        cdef cnp.ndarray M = _target(target, "target")
        cdef cnp.ndarray a = _joints(q_from, self.nq, "q_from")
        cdef cnp.ndarray r = _joints(q_ref, self.nq, "q_ref")
        cdef cnp.ndarray q = np.empty(self.nq, dtype=np.float64)
        cdef Tf T = regrasp_ik_tf(<double*>M.data)
        cdef FollowParams f = _follow_params(iterations, damping, pull, null_rounds, tol_m, tol_rad,
                                             max_newton_step, null_step)
        cdef cbool ok
        with nogil:
            ok = self.core.follow(T, <double*>a.data, <double*>r.data, <double*>q.data, f)
        return q if ok else None

    def follow_line(self, q0, q1, T0_object, dp, dyaw, object_frame, steps, max_bisect, max_joint_step, iterations,
                    damping, pull, null_rounds, tol_m, tol_rad, max_newton_step, null_step):
        """`regrasp.straight._follow` in one call: the waypoints (N, nq) from `q0` to `q1` that
        carry the object from `T0_object` by `dp` (m, world) turning by `dyaw` (rad, about
        world z) uniformly, the frame at `object_frame` in the object's frame; None where
        the follower or the joint-step rule fails."""
        cdef cnp.ndarray a = _joints(q0, self.nq, "q0")
        cdef cnp.ndarray b = _joints(q1, self.nq, "q1")
        cdef cnp.ndarray M0 = _target(T0_object, "T0_object")
        cdef cnp.ndarray F = _target(object_frame, "object_frame")
        cdef cnp.ndarray d = np.ascontiguousarray(real_array(dp, "dp"), dtype=np.float64).ravel()
        if d.shape[0] != 3 or not np.all(np.isfinite(d)):
            raise InvalidArgumentError("dp", "must be a finite 3-vector (m)", value=np.shape(d))
        cdef double c_yaw = _real(dyaw, "dyaw")
        cdef int c_steps = _integer(steps, "steps", 1, INT32_MAX)
        cdef int c_bisect = _integer(max_bisect, "max_bisect", 0, 30)
        cdef double c_mj = _real(max_joint_step, "max_joint_step", 0.0)
        cdef FollowParams f = _follow_params(iterations, damping, pull, null_rounds, tol_m, tol_rad,
                                             max_newton_step, null_step)
        cdef Tf T0 = regrasp_ik_tf(<double*>M0.data)
        cdef Tf Tg = regrasp_ik_tf(<double*>F.data)
        cdef Vec3 v = regrasp_ik_vec(<double*>d.data)
        cdef vector[double] out
        cdef cbool ok
        with nogil:
            ok = self.core.follow_line(<double*>a.data, <double*>b.data, T0, v, c_yaw, Tg, c_steps, c_bisect, c_mj,
                                       f, out)
        if not ok:
            return None
        return np.asarray(<double[:out.size()]>out.data()).copy().reshape(-1, self.nq)

    def cartesian(self, q0, goal, step_m, step_rad, max_joint_step, tol_m, tol_rad, damping, max_step,
                  max_iterations):
        """(status, waypoints (N, nq) from `q0`, where, step, steps) of the straight line from
        the frame's pose at `q0` to `goal`: status "ok", "no_ik" (`where` = the fraction of
        the way) or "jump" (`where` = the joint jump), at step `step` of `steps`."""
        cdef cnp.ndarray M = _matrix(goal, "goal")
        cdef cnp.ndarray a = _joints(q0, self.nq, "q0")
        cdef IkParams p = self._params(tol_m, tol_rad, damping, max_step, max_iterations)
        cdef double c_sm = _real(step_m, "step_m", 0.0)
        cdef double c_sr = _real(step_rad, "step_rad", 0.0)
        cdef double c_mj = _real(max_joint_step, "max_joint_step", 0.0)
        cdef Tf T = regrasp_ik_tf(<double*>M.data)
        cdef vector[double] out
        cdef double where = 0.0
        cdef int step = 0, steps = 0, status
        with nogil:
            status = self.core.cartesian(<double*>a.data, T, c_sm, c_sr, c_mj, p, out, where, step, steps)
        n = out.size() // self.nq
        path = np.asarray(<double[:out.size()]>out.data()).copy().reshape(n, self.nq) if out.size() else \
            np.zeros((0, self.nq))
        return CARTESIAN_STATUS[status], path, where, step, steps


cdef extern from "_core/slab.hpp" namespace "regrasp" nogil:
    void slab_extents_core "regrasp::slab_extents"(const double* V, int nv, const double* G, int ng,
                                                   double half_length, double half_height, double* lo, double* hi)


def slab_extents(vertices, grasps, half_length_m, half_height_m):
    """(lo, hi), each (K,): per grasp (K, 4, 4), the extreme projections on its closing axis
    (y) of the `vertices` (N, 3) inside the pads' slab (|x| <= half_length_m, |z| <=
    half_height_m about the grasp origin); +inf / -inf where none is inside."""
    cdef cnp.ndarray V = np.ascontiguousarray(real_array(vertices, "vertices"))
    cdef cnp.ndarray G = np.ascontiguousarray(real_array(grasps, "grasps"))
    if V.ndim != 2 or V.shape[1] != 3:
        raise InvalidArgumentError("vertices", "must be (N, 3)", value=np.shape(V))
    if G.ndim != 3 or G.shape[1] != 4 or G.shape[2] != 4:
        raise InvalidArgumentError("grasps", "must be (K, 4, 4)", value=np.shape(G))
    if not (np.all(np.isfinite(V)) and np.all(np.isfinite(G))):
        raise InvalidArgumentError("vertices", "vertices and grasps must be finite")
    cdef double L = _real(half_length_m, "half_length_m", 0.0, None, False)
    cdef double H = _real(half_height_m, "half_height_m", 0.0, None, False)
    cdef int nv = <int>V.shape[0], ng = <int>G.shape[0]
    cdef cnp.ndarray lo = np.empty(ng, dtype=np.float64)
    cdef cnp.ndarray hi = np.empty(ng, dtype=np.float64)
    with nogil:
        slab_extents_core(<double*>V.data, nv, <double*>G.data, ng, L, H, <double*>lo.data, <double*>hi.data)
    return lo, hi


# ------------------------------------------------------------------ nearest neighbours
# (speed, issue 15: the k-d tree behind the trees' nearest vertex and the roadmap's links)

cdef extern from "_core/nn.hpp" namespace "regrasp" nogil:
    void nearest_points_core "regrasp::nearest_points"(const double* P, int n, int dim, const unsigned char* keep,
                                                       const double* Q, int m, int k, double radius, int* nearest,
                                                       int* knn)


def nearest_neighbours(points, queries, k, radius, keep=None):
    """(nearest (M,), knn (M, k)): the planner's k-d tree over `points` (N, D), asked per row
    of `queries` (M, D) for the nearest point and the `k` nearest within `radius` (nearest
    first, ties by index, -1 past the last), points with `keep` (N,) bool False left out.
    It exists so that tests can hold the index to a brute-force scan."""
    cdef cnp.ndarray P = np.ascontiguousarray(real_array(points, "points"), dtype=np.float64)
    cdef cnp.ndarray Q = np.ascontiguousarray(real_array(queries, "queries"), dtype=np.float64)
    if P.ndim != 2 or P.shape[1] < 1:
        raise InvalidArgumentError("points", "must be (N, D) with D >= 1", value=np.shape(P))
    if Q.ndim != 2 or Q.shape[1] != P.shape[1]:
        raise InvalidArgumentError("queries", f"must be (M, {P.shape[1]}), as points", value=np.shape(Q))
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Q))):
        raise InvalidArgumentError("points", "points and queries must be finite")
    if P.shape[0] > 10_000_000 or Q.shape[0] > 10_000_000:
        raise InvalidArgumentError("points", "at most 10,000,000 points and queries", value=(P.shape[0], Q.shape[0]))
    cdef int kk = _integer(k, "k", 0, 1024)
    cdef double r = _real(radius, "radius", 0.0, None, False)
    if Q.shape[0] * kk > 100_000_000:
        raise InvalidArgumentError("k", "queries x k must stay within 100,000,000", value=(Q.shape[0], kk))
    if keep is None:
        keep = np.ones(P.shape[0], dtype=np.bool_)
    if not (isinstance(keep, np.ndarray) and keep.dtype == np.bool_ and np.shape(keep) == (P.shape[0],)):
        raise InvalidArgumentError("keep", f"must be a bool array of shape ({P.shape[0]},)", value=np.shape(keep))
    cdef cnp.ndarray K = np.ascontiguousarray(keep).view(np.uint8)
    cdef int n = <int>P.shape[0], m = <int>Q.shape[0], d = <int>P.shape[1]
    cdef cnp.ndarray nearest = np.empty(m, dtype=np.intc)
    cdef cnp.ndarray knn = np.empty((m, kk), dtype=np.intc)
    with nogil:
        nearest_points_core(<double*>P.data, n, d, <unsigned char*>K.data, <double*>Q.data, m, kk, r,
                            <int*>nearest.data, <int*>knn.data)
    return nearest.astype(np.int64), knn.astype(np.int64)


# ------------------------------------------------------------------ grasp point tests
# (speed, issue 15: the antipodal predictor's box and pad tests, regrasp.perception.antipodal)

cdef extern from "_core/pads.hpp" namespace "regrasp" nogil:
    void boxes_clear_core "regrasp::boxes_clear"(const double* P, int n_pts, const double* hull, int nh,
                                                 const double* R, const double* O, int K, const double* C,
                                                 const double* H, int nb, double cell, unsigned char* clear)
    void pads_seat_core "regrasp::pads_seat"(const double* G, int K, const double* P, const double* N, int n_pts,
                                             double x_lo, double x_hi, double half_z, double half_open,
                                             double compliance, double cos_cone, double cell,
                                             unsigned char* seat)
    void lattice_clear_core "regrasp::lattice_clear"(const double* R, const double* O, int K, const double* L, int nl,
                                                     const double* F, double cx, double cy, const double* heights,
                                                     int nx, int ny, unsigned char* clear)
    void pad_contacts_core "regrasp::pad_contacts"(const double* G, int K, const double* P, int n_pts, double x_lo,
                                                   double x_hi, double half_z, double band, double* out)


cdef cnp.ndarray _finite_rows(object a, str name, tuple tail):
    """A finite contiguous float64 array of shape (N,) + `tail`."""
    cdef cnp.ndarray arr = np.ascontiguousarray(real_array(a, name), dtype=np.float64)
    if arr.ndim != 1 + len(tail) or tuple(np.shape(arr)[1:]) != tail:
        raise InvalidArgumentError(name, f"must have shape (N, {', '.join(str(t) for t in tail)})",
                                   value=np.shape(arr))
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "must be finite")
    return arr


cdef cnp.ndarray _free_mask(object free, Py_ssize_t k):
    if not (isinstance(free, np.ndarray) and free.dtype == np.bool_ and np.shape(free) == (k,)
            and free.flags.c_contiguous):
        raise InvalidArgumentError("free", f"must be a contiguous bool array of shape ({k},)", value=np.shape(free))
    return free


def boxes_clear(points, hull, rotations, origins, centres, half_extents, cell_m, free):
    """Clears `free` (K,) bool in place where a point (N, 3) lies strictly inside one of the
    boxes (grasp frame: `centres`, `half_extents` (B, 3)) of candidate k (`rotations` (K, 3, 3),
    columns the grasp axes, `origins` (K, 3)); `hull` (H, 3): a convex set's vertices holding
    every point (H = 0: none); candidates already False are skipped."""
    cdef cnp.ndarray P = _finite_rows(points, "points", (3,))
    cdef cnp.ndarray V = _finite_rows(np.asarray(hull, dtype=np.float64).reshape(-1, 3), "hull", (3,))
    cdef cnp.ndarray R = _finite_rows(rotations, "rotations", (3, 3))
    cdef cnp.ndarray O = _finite_rows(origins, "origins", (3,))
    cdef cnp.ndarray C = _finite_rows(centres, "centres", (3,))
    cdef cnp.ndarray H = _finite_rows(half_extents, "half_extents", (3,))
    if O.shape[0] != R.shape[0] or H.shape[0] != C.shape[0]:
        raise InvalidArgumentError("origins", "needs one row per rotation (and half_extents one per centre)",
                                   value=(O.shape[0], R.shape[0], H.shape[0], C.shape[0]))
    cdef cnp.ndarray F = _free_mask(free, R.shape[0])
    cdef double cell = _real(cell_m, "cell_m", 0.0)
    cdef int n_p = <int>P.shape[0], nh = <int>V.shape[0], K = <int>R.shape[0], nb = <int>C.shape[0]
    with nogil:
        boxes_clear_core(<double*>P.data, n_p, <double*>V.data, nh, <double*>R.data, <double*>O.data, K,
                         <double*>C.data, <double*>H.data, nb, cell, <unsigned char*>F.data)
    return F


def lattice_clear(rotations, origins, lattice, frame, cell_m, heights, free):
    """Clears `free` (K,) bool in place where a grasp-frame `lattice` point (L, 3) of candidate
    k (`rotations` (K, 3, 3), `origins` (K, 3)) lies inside the completed shape of grid `frame`
    (4, 4), cells `cell_m` (2,) and `heights` (nx, ny) (`CompletedShape.contains`)."""
    cdef cnp.ndarray R = _finite_rows(rotations, "rotations", (3, 3))
    cdef cnp.ndarray O = _finite_rows(origins, "origins", (3,))
    cdef cnp.ndarray L = _finite_rows(lattice, "lattice", (3,))
    cdef cnp.ndarray M = _matrix(frame, "frame")
    cdef cnp.ndarray Hm = np.ascontiguousarray(real_array(heights, "heights"), dtype=np.float64)
    if Hm.ndim != 2 or not np.all(np.isfinite(Hm)):
        raise InvalidArgumentError("heights", "must be a finite (nx, ny) array", value=np.shape(Hm))
    cells = np.asarray(real_array(cell_m, "cell_m"), dtype=np.float64).ravel()
    if cells.shape[0] != 2:
        raise InvalidArgumentError("cell_m", "must hold two cell sizes (m)", value=np.shape(cells))
    cdef double cx = _real(cells[0], "cell_m[0]", 0.0), cy = _real(cells[1], "cell_m[1]", 0.0)
    if O.shape[0] != R.shape[0]:
        raise InvalidArgumentError("origins", "needs one row per rotation", value=(O.shape[0], R.shape[0]))
    cdef cnp.ndarray F = _free_mask(free, R.shape[0])
    cdef int K = <int>R.shape[0], nl = <int>L.shape[0], nx = <int>Hm.shape[0], ny = <int>Hm.shape[1]
    with nogil:
        lattice_clear_core(<double*>R.data, <double*>O.data, K, <double*>L.data, nl, <double*>M.data, cx, cy,
                           <double*>Hm.data, nx, ny, <unsigned char*>F.data)
    return F


def pads_seat(poses, points, normals, x_lo, x_hi, half_z, half_open, compliance, cos_cone, cell_m):
    """(K,) bool: `regrasp.perception.antipodal.pads_seat`'s verdict for `poses` (K, 4, 4)
    against surface `points` and `normals` (N, 3) in the same frame; `cell_m`: the point
    grid's cell (m)."""
    cdef cnp.ndarray G = _finite_rows(poses, "poses", (4, 4))
    cdef cnp.ndarray P = _finite_rows(points, "points", (3,))
    cdef cnp.ndarray N = _finite_rows(normals, "normals", (3,))
    if N.shape[0] != P.shape[0]:
        raise InvalidArgumentError("normals", f"must have one row per point ({P.shape[0]})", value=N.shape[0])
    cdef double a = _real(x_lo, "x_lo"), b = _real(x_hi, "x_hi"), hz = _real(half_z, "half_z", 0.0, None, False)
    cdef double ho = _real(half_open, "half_open", 0.0, None, False)
    cdef double comp = _real(compliance, "compliance", 0.0, None, False), cc = _real(cos_cone, "cos_cone")
    cdef double cell = _real(cell_m, "cell_m", 0.0)
    cdef int K = <int>G.shape[0], n_p = <int>P.shape[0]
    cdef cnp.ndarray out = np.ones(K, dtype=np.bool_)
    with nogil:
        pads_seat_core(<double*>G.data, K, <double*>P.data, <double*>N.data, n_p, a, b, hz, ho, comp, cc, cell,
                       <unsigned char*>out.data)
    return out


def pad_contacts(poses, points, x_lo, x_hi, half_z, band):
    """(K, 3): `regrasp.grasps.pad_contact_points` for `poses` (K, 4, 4) on `points` (N, 3)."""
    cdef cnp.ndarray G = _finite_rows(poses, "poses", (4, 4))
    cdef cnp.ndarray P = _finite_rows(points, "points", (3,))
    cdef double a = _real(x_lo, "x_lo"), b = _real(x_hi, "x_hi"), hz = _real(half_z, "half_z", 0.0, None, False)
    cdef double bd = _real(band, "band", 0.0, None, False)
    cdef int K = <int>G.shape[0], n_p = <int>P.shape[0]
    cdef cnp.ndarray out = np.empty((K, 3), dtype=np.float64)
    with nogil:
        pad_contacts_core(<double*>G.data, K, <double*>P.data, n_p, a, b, hz, bd, <double*>out.data)
    return out
