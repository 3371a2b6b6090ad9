"""The task MDP of "Multi-Modal Planning on Regrasping for Stable Manipulation".

The task planner does not reason about manifolds directly but about the configurations
where they meet (the ends of the intersection motions sampled by `regrasp.foliation`).
For an `IntersectionSet` with start placement p₀ and goal placement p*:

States (ids are dense ints, in this order):

- ``s0`` (INITIAL): `q_init`, on M_regrasp(p₀);
- PREGRASP(g, p) for every reachable item: on M_regrasp(p);
- GRASP(g, p) for every item: on M_regrasp(p) ∩ M_slide(g), and on M_transfer(g) when
  g is high-quality;
- LIFTED(g, p) for every liftable item: on M_transfer(g);
- FAILURE, absorbing (last id).

TARGET states are LIFTED(g, p*): the place and release after them are deterministic
Cartesian motions, so reaching one finishes the task. Targets and FAILURE are terminal.

Actions (one directed edge of `TaskMdp.graph` each; never two between the same states):

- between manifolds, initial success probability `between_probability` (1.0):
  approach PREGRASP(g,p)→GRASP(g,p), release GRASP(g,p)→PREGRASP(g,p),
  lift GRASP(g,p)→LIFTED(g,p);
- inside a manifold, initial probability `inside_probability` (0.5):
  transit PREGRASP(g,p)→PREGRASP(g',p) for g'≠g, and s0→PREGRASP(g,p₀) (M_regrasp(p));
  slide GRASP(g,p)→GRASP(g,p') for p'≠p (M_slide(g): the state entered from
  M_regrasp(p) to the one that leaves to M_regrasp(p') by release or to M_transfer(g)
  by lift; lifting from GRASP(g,p) itself needs no slide);
  transfer LIFTED(g,p)→LIFTED(g,p*) for p≠p* (M_transfer(g)).

Rewards: an action that succeeds earns ``r_a = R(s') + shaping(a)``, with
``R(s') = target_reward`` at a target and ``step_reward`` (< 0) elsewhere; one that fails
ends in FAILURE and earns ``-failure_penalty``. The Bellman backup itself lives in
`regrasp.task.value_iteration`.

The structure (states, actions, rewards, graph) is immutable; only the success
probabilities change, through `set_probabilities` / `mark_solved` (which
`regrasp.task.replanning` calls).
"""

from __future__ import annotations

import gc
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache, partial

import networkx as nx
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from ..deadline import Deadline
from ..errors import InvalidArgumentError
from ..foliation.records import GraspAtPlacement, IntersectionSet
from ..foliation.manifolds import ActionKind, Foliation, Manifold
from .elements import KIND_CODES, Action, State, StateKind
from .shaping import RewardShaping, SlideShaping, checked_shaping

log = logging.getLogger(__name__)

_INSIDE = frozenset(k for k in ActionKind if k.inside)

__all__ = [
    "MdpSettings", "TaskMdp", "build_mdp",
]


def _finite(name: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InvalidArgumentError(name, "must be a finite number", value=v)
    return float(v)


@dataclass(frozen=True, kw_only=True)
class MdpSettings:
    """Rewards and initial probabilities of the task MDP.

    gamma: discount in (0, 1]. The default 1 makes the MDP a stochastic shortest-path
        problem: a cycle of certain actions costs a step per turn, so no policy circles
        through them forever (with γ < 1 circling is worth only step/(1−γ)).
    step_reward: reward for reaching a non-target state (< 0; ≤ 0 allowed when γ < 1).
    target_reward: reward for reaching a target (> 0).
    failure_penalty: subtracted when an action fails (≥ 0); FAILURE is absorbing.
        Values are ≈ −F + P·(target_reward + F) − (steps, weighted by the chance of
        getting that far): the larger target_reward + F is against the steps, the
        more the planner maximizes the success probability P, and the longer it keeps
        trying long shots instead of preferring to fail quickly (risky cycles) — see
        `TaskPlanner`'s fallback.
    inside_probability: initial success probability of transit, slide and transfer.
    between_probability: initial success probability of approach, release and lift.
    shaping: added to each action's success reward (None: no shaping); see `SlideShaping`.
    """

    gamma: float = 1.0
    step_reward: float = -1.0
    target_reward: float = 100.0
    failure_penalty: float = 1000.0
    inside_probability: float = 0.5
    between_probability: float = 1.0
    shaping: RewardShaping | None = field(default_factory=SlideShaping)

    def __post_init__(self) -> None:
        gamma = _finite("gamma", self.gamma)
        if not 0.0 < gamma <= 1.0:
            raise InvalidArgumentError("gamma", "must be in (0, 1]", value=gamma)
        step = _finite("step_reward", self.step_reward)
        if step > 0 or (gamma == 1.0 and step == 0):
            raise InvalidArgumentError("step_reward", "must be < 0 (<= 0 when gamma < 1)", value=step)
        if _finite("target_reward", self.target_reward) <= 0:
            raise InvalidArgumentError("target_reward", "must be > 0", value=self.target_reward)
        if _finite("failure_penalty", self.failure_penalty) < 0:
            raise InvalidArgumentError("failure_penalty", "must be >= 0", value=self.failure_penalty)
        for name in ("inside_probability", "between_probability"):
            p = _finite(name, getattr(self, name))
            if not 0.0 < p <= 1.0:
                raise InvalidArgumentError(name, "must be in (0, 1]", value=p)
        if self.shaping is not None and not callable(self.shaping):
            raise InvalidArgumentError("shaping", "must be callable(action, intersections) -> float or None",
                                       value=self.shaping)


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


class TaskMdp:
    """States, actions, rewards and the current success probabilities.

    Build with `build_mdp`. Arrays are indexed by action id (`sources`, `targets_of`,
    `kinds`, `grasps`, `from_placements`, `to_placements`, `rewards`) or by state id
    (`configurations`); all are read-only views.
    """

    def __init__(self, *, settings: MdpSettings, intersections: IntersectionSet, states: tuple[State, ...],
                 actions: tuple[Action, ...], rewards: np.ndarray, shaping: np.ndarray,
                 items: dict[tuple[int, int], GraspAtPlacement], index: dict[tuple[StateKind, int, int], int]) -> None:
        self.settings = settings
        self.intersections = intersections
        self.states = states
        self.actions = actions
        self.start = 0
        self.failure = len(states) - 1
        self._items = items
        self._index = index
        n = len(actions)
        # the actions' fields as columns (one transposition in C, not a generator per field)
        _, kinds, src, dst, _, grasps, from_p, to_p, prob = zip(*actions) if n else ((),) * len(Action._fields)
        self._src = np.array(src, dtype=np.int64)
        self._dst = np.array(dst, dtype=np.int64)
        code = {k: i for i, k in enumerate(KIND_CODES)}
        self._kinds = np.array([code[k] for k in kinds], dtype=np.int8)
        self._grasps = np.array(grasps, dtype=np.int64)
        self._from_p = np.array(from_p, dtype=np.int64)
        self._to_p = np.array(to_p, dtype=np.int64)
        self._rewards = np.asarray(rewards, dtype=float)
        self._shaping = np.asarray(shaping, dtype=float)
        self._prob = np.array(prob, dtype=float)
        self._solved = np.zeros(n, dtype=bool)
        self._target_ids = np.array([s.id for s in states if s.is_target], dtype=np.int64)
        self._terminal = np.array([s.terminal for s in states], dtype=bool)
        nq = len(states[0].q)
        self._configs = np.full((len(states), nq), np.nan)
        for s in states:
            if s.q.size:
                self._configs[s.id] = s.q
        self.version = 0
        """Incremented whenever a probability changes (lets solvers cache)."""
        self._zero_version = 0
        self._live_cache: tuple[int, np.ndarray] | None = None
        indptr = np.arange(0, 2 * n + 1, 2, dtype=np.int64)
        indices = np.empty(2 * n, dtype=np.int64)
        indices[0::2] = self._dst
        indices[1::2] = self.failure
        self._matrix = sp.csr_matrix((np.empty(2 * n), indices, indptr), shape=(n, len(states)))
        self._matrix_version = -1
        self._edges = dict(zip(zip(src, dst), range(n)))
        self._graph: nx.DiGraph | None = None

    @property
    def graph(self) -> nx.DiGraph:
        """The structure as a networkx graph: nodes are state ids (attributes `kind`,
        `target`), edges are actions (attributes `action` = id, `kind`).

        Built on first use (the MDP planner's arithmetic does not need it) and shared:
        treat it as read-only.
        """
        if self._graph is None:
            g = nx.DiGraph()
            g.add_nodes_from((s.id, {"kind": s.kind.value, "target": s.is_target}) for s in self.states)
            g.add_edges_from((a.start, a.goal, {"action": a.id, "kind": a.kind.value}) for a in self.actions)
            self._graph = g
        return self._graph

    # --- sizes and look-ups -------------------------------------------------------------

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def target_states(self) -> np.ndarray:
        return _readonly(self._target_ids)

    @property
    def terminal(self) -> np.ndarray:
        """(N,) bool: targets and FAILURE."""
        return _readonly(self._terminal)

    @property
    def sources(self) -> np.ndarray:
        return _readonly(self._src)

    @property
    def targets_of(self) -> np.ndarray:
        """(A,) the state each action reaches when it succeeds."""
        return _readonly(self._dst)

    @property
    def kinds(self) -> np.ndarray:
        """(A,) index into `KIND_CODES`."""
        return _readonly(self._kinds)

    @property
    def grasps(self) -> np.ndarray:
        return _readonly(self._grasps)

    @property
    def from_placements(self) -> np.ndarray:
        return _readonly(self._from_p)

    @property
    def to_placements(self) -> np.ndarray:
        return _readonly(self._to_p)

    @property
    def rewards(self) -> np.ndarray:
        """(A,) the reward of each action when it succeeds: R(s') + shaping(a)."""
        return _readonly(self._rewards)

    @property
    def shaping_rewards(self) -> np.ndarray:
        """(A,) the part of `rewards` that came from `MdpSettings.shaping` (0 without shaping)."""
        return _readonly(self._shaping)

    @property
    def configurations(self) -> np.ndarray:
        """(N, nq) every state's configuration (NaN row for FAILURE)."""
        return _readonly(self._configs)

    def action(self, action: Action | int) -> Action:
        """The action with this id, or the given action after checking it belongs here."""
        if isinstance(action, Action):
            if not (0 <= action.id < len(self.actions)) or self.actions[action.id] != action:
                raise InvalidArgumentError("action", "is not an action of this MDP", value=action)
            return action
        if isinstance(action, bool) or not isinstance(action, (int, np.integer)) or not 0 <= action < len(self.actions):
            raise InvalidArgumentError("action", f"must be an Action or an id in [0, {len(self.actions)})",
                                       value=action)
        return self.actions[int(action)]

    def _state_id(self, kind: StateKind, grasp_id: int, placement_id: int) -> int:
        try:
            return self._index[(kind, int(grasp_id), int(placement_id))]
        except KeyError:
            raise InvalidArgumentError(f"{kind.value}({grasp_id}, {placement_id})", "no such state") from None

    def pregrasp(self, grasp_id: int, placement_id: int) -> int:
        return self._state_id(StateKind.PREGRASP, grasp_id, placement_id)

    def grasp(self, grasp_id: int, placement_id: int) -> int:
        return self._state_id(StateKind.GRASP, grasp_id, placement_id)

    def lifted(self, grasp_id: int, placement_id: int) -> int:
        return self._state_id(StateKind.LIFTED, grasp_id, placement_id)

    def item(self, grasp_id: int, placement_id: int) -> GraspAtPlacement:
        """The intersection record of a reachable pair (its approach and lift paths)."""
        try:
            return self._items[(int(grasp_id), int(placement_id))]
        except KeyError:
            raise InvalidArgumentError(f"item({grasp_id}, {placement_id})", "is not a reachable pair") from None

    def action_between(self, start: int, goal: int) -> Action:
        try:
            return self.actions[self._edges[(int(start), int(goal))]]
        except KeyError:
            raise InvalidArgumentError(f"action {start}->{goal}", "no such action") from None

    def actions_from(self, state: int) -> tuple[Action, ...]:
        """The actions that start at `state`, by id."""
        return tuple(self.actions[i] for i in np.flatnonzero(self._src == state))

    # --- probabilities ------------------------------------------------------------------

    @property
    def probabilities(self) -> np.ndarray:
        """(A,) current success probabilities (read-only; change them with `set_probabilities`)."""
        return _readonly(self._prob)

    @property
    def solved(self) -> np.ndarray:
        """(A,) True for actions the motion planner has solved: their probability stays 1."""
        return _readonly(self._solved)

    def probability(self, action: Action | int) -> float:
        return float(self._prob[self.action(action).id])

    def set_probabilities(self, ids: Sequence[int] | np.ndarray, values: float | Sequence[float] | np.ndarray) -> None:
        """Set success probabilities in [0, 1]. A solved action may only keep 1.0."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        vals = np.broadcast_to(np.asarray(values, dtype=float), ids.shape)
        if ids.size == 0:
            return
        if ids.min() < 0 or ids.max() >= len(self.actions):
            raise InvalidArgumentError("ids", f"action ids must be in [0, {len(self.actions)})", value=ids)
        if not np.all(np.isfinite(vals)) or vals.min() < 0 or vals.max() > 1:
            raise InvalidArgumentError("values", "probabilities must be in [0, 1]", value=vals)
        if np.any(self._solved[ids] & (vals != 1.0)):
            raise InvalidArgumentError("ids", "a solved action's probability stays 1.0",
                                       value=ids[self._solved[ids] & (vals != 1.0)])
        was_zero = self._prob[ids] == 0
        self._prob[ids] = vals
        if np.any(was_zero != (vals == 0)):
            self._zero_version += 1
        self.version += 1

    def mark_solved(self, ids: Sequence[int] | np.ndarray) -> None:
        """Record solved actions: probability 1.0, never lowered again."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        self.set_probabilities(ids, 1.0)
        self._solved[ids] = True

    # --- what the solvers need ------------------------------------------------------------

    def transition_matrix(self) -> sp.csr_matrix:
        """(A, N) P(s' | a): p_a at the action's goal, 1 − p_a at FAILURE.

        One matrix is kept and refreshed in place when probabilities change; treat it as
        read-only.
        """
        if self._matrix_version != self.version:
            self._matrix.data[0::2] = self._prob
            self._matrix.data[1::2] = 1.0 - self._prob
            self._matrix_version = self.version
        return self._matrix

    def expected_rewards(self) -> np.ndarray:
        """(A,) ρ_a = p_a·r_a − (1 − p_a)·failure_penalty."""
        p = self._prob
        return p * self._rewards - (1.0 - p) * self.settings.failure_penalty

    def live_states(self) -> np.ndarray:
        """(N,) True for states from which a target can be reached by actions with p > 0.

        The planner never plans into a dead state: reaching one is as bad as failing, but
        a greedy policy could prefer it to a long shot, so solvers prune actions into it.
        """
        if self._live_cache is not None and self._live_cache[0] == self._zero_version:
            return self._live_cache[1]
        n = len(self.states)
        live = np.zeros(n, dtype=bool)
        if self._target_ids.size:
            ok = self._prob > 0
            rows = np.concatenate([self._dst[ok], np.full(self._target_ids.size, n)])
            cols = np.concatenate([self._src[ok], self._target_ids])
            reverse = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n + 1, n + 1))
            reached = breadth_first_order(reverse, n, directed=True, return_predecessors=False)
            live[reached[reached < n]] = True
        live.setflags(write=False)
        self._live_cache = (self._zero_version, live)
        return live

    def usable_actions(self) -> np.ndarray:
        """(A,) actions a solver may choose: p > 0, from a live non-terminal state into a live one."""
        live = self.live_states()
        return (self._prob > 0) & live[self._src] & live[self._dst] & ~self._terminal[self._src]

    def __repr__(self) -> str:
        return f"TaskMdp({self.n_states} states, {self.n_actions} actions, {self._target_ids.size} targets)"


# --- construction ------------------------------------------------------------------------------


def _vector(name: str, q: object, nq: int | None) -> np.ndarray:
    try:
        arr = np.array(q, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, "must be a vector of numbers", value=q) from None
    if arr.ndim != 1 or arr.size == 0 or (nq is not None and arr.size != nq) or not np.all(np.isfinite(arr)):
        want = f"a finite vector of length {nq}" if nq is not None else "a non-empty finite vector"
        raise InvalidArgumentError(name, f"must be {want}", value=q)
    arr.setflags(write=False)
    return arr


def _check_intersections(inter: IntersectionSet) -> tuple[int, int, np.ndarray]:
    n_p = len(inter.placements)
    hq = np.asarray(inter.high_quality, dtype=bool).reshape(-1)
    n_g = hq.size
    if np.asarray(inter.grasps).shape[0] != n_g:
        raise InvalidArgumentError("intersections.grasps", f"must hold {n_g} grasps, one per high_quality flag",
                                   value=np.asarray(inter.grasps).shape)
    for name, p in (("start_placement", inter.start_placement), ("goal_placement", inter.goal_placement)):
        if not 0 <= p < n_p:
            raise InvalidArgumentError(f"intersections.{name}", f"must be in [0, {n_p})", value=p)
    seen: set[tuple[int, int]] = set()
    for i, it in enumerate(inter.items):
        where = f"intersections.items[{i}]"
        if not 0 <= it.grasp_id < n_g or not 0 <= it.placement_id < n_p:
            raise InvalidArgumentError(where, f"grasp id must be in [0, {n_g}), placement id in [0, {n_p})",
                                       value=(it.grasp_id, it.placement_id))
        if (it.grasp_id, it.placement_id) in seen:
            raise InvalidArgumentError(where, "duplicates a (grasp, placement) pair",
                                       value=(it.grasp_id, it.placement_id))
        seen.add((it.grasp_id, it.placement_id))
        if it.liftable and not hq[it.grasp_id]:
            raise InvalidArgumentError(where, f"has a lift, but grasp {it.grasp_id} is not high-quality")
    return n_p, n_g, hq


DEADLINE_STRIDE = 2048
"""`build_mdp` looks at its deadline once per this many states or actions made."""
SHAPING_STRIDE = 64
"""... and once per this many calls of a shaping without `batch`."""


def build_mdp(intersections: IntersectionSet, q_init: Sequence[float] | np.ndarray,
              settings: MdpSettings | None = None, *, deadline: Deadline | None = None) -> TaskMdp:
    """The task MDP of an intersection set, starting at `q_init` (see the module docstring).

    Ids are independent of the order of `intersections.items` (items are sorted by
    placement, then grasp), so the same set always gives the same MDP.
    `deadline`: a big set makes tens of thousands of actions (and as many shaping
    calls); the build raises `DeadlineExceeded` at the first check past it.
    """
    # Hundreds of thousands of small tuples, none of them in a cycle: the cyclic collector's
    # passes over them cost about a third of the build.
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _build_mdp(intersections, q_init, settings, deadline)
    finally:
        if collecting:
            gc.enable()


def _build_mdp(intersections: IntersectionSet, q_init: Sequence[float] | np.ndarray, settings: MdpSettings | None,
               deadline: Deadline | None) -> TaskMdp:
    settings = settings if settings is not None else MdpSettings()
    if deadline is not None and not isinstance(deadline, Deadline):
        raise InvalidArgumentError("deadline", "must be a regrasp.Deadline", value=type(deadline).__name__)
    deadline = deadline if deadline is not None else Deadline()
    stage = "building the task MDP"
    deadline.check(stage)
    n_p, n_g, hq = _check_intersections(intersections)
    q0 = _vector("q_init", q_init, None)
    nq = q0.size
    p_start, p_goal = intersections.start_placement, intersections.goal_placement
    items = sorted(intersections.items, key=lambda it: (it.placement_id, it.grasp_id))
    item_map = {(it.grasp_id, it.placement_id): it for it in items}

    reg, sld, trf = (cache(partial(Manifold, f)) for f in (Foliation.REGRASP, Foliation.SLIDE, Foliation.TRANSFER))

    states: list[State] = [State(id=0, kind=StateKind.INITIAL, grasp_id=None, placement_id=p_start, q=q0,
                                 manifolds=(reg(p_start),))]
    index: dict[tuple[StateKind, int, int], int] = {}

    def add(kind: StateKind, it: GraspAtPlacement, q: object, manifolds: tuple[Manifold, ...],
            target: bool = False) -> None:
        sid = len(states)
        if sid % DEADLINE_STRIDE == 0:
            deadline.check(f"{stage} ({sid} states)")
        name = f"{kind.value}({it.grasp_id}, {it.placement_id}).q"
        states.append(State(id=sid, kind=kind, grasp_id=it.grasp_id, placement_id=it.placement_id,
                            q=_vector(name, q, nq), manifolds=manifolds, is_target=target))
        index[(kind, it.grasp_id, it.placement_id)] = sid

    for it in items:
        add(StateKind.PREGRASP, it, it.q_pregrasp, (reg(it.placement_id),))
    for it in items:
        ms = (reg(it.placement_id), sld(it.grasp_id)) + ((trf(it.grasp_id),) if hq[it.grasp_id] else ())
        add(StateKind.GRASP, it, it.q_grasp, ms)
    for it in items:
        if it.liftable:
            add(StateKind.LIFTED, it, it.q_lifted, (trf(it.grasp_id),), target=it.placement_id == p_goal)
    failure = len(states)
    states.append(State(id=failure, kind=StateKind.FAILURE, grasp_id=None, placement_id=None,
                        q=np.empty(0), manifolds=()))

    actions: list[Action] = []
    _actions(actions, items, index, p_start, p_goal, settings, (reg, sld, trf), deadline, stage)
    is_target = np.array([s.is_target for s in states], dtype=bool)
    dst = np.fromiter((a.goal for a in actions), dtype=np.int64, count=len(actions))
    shaping = np.zeros(len(actions))
    batch = getattr(settings.shaping, "batch", None)
    if settings.shaping is not None and callable(batch):
        deadline.check(f"{stage} (shaping {len(actions)} actions)")
        shaping = np.asarray(batch(actions, intersections), dtype=float)
        if shaping.shape != (len(actions),) or not np.all(np.isfinite(shaping)):
            raise InvalidArgumentError("shaping", f"batch must return {len(actions)} finite numbers",
                                       value=shaping.shape)
    elif settings.shaping is not None:
        for a in actions:  # a user's shaping may be slow: looked at more often
            if a.id % SHAPING_STRIDE == 0:
                deadline.check(f"{stage} (shaping, {a.id} of {len(actions)} actions)")
            shaping[a.id] = checked_shaping(settings.shaping(a, intersections), a)
    rewards = np.where(is_target[dst], settings.target_reward, settings.step_reward) + shaping
    if settings.shaping is not None:
        if settings.gamma == 1.0 and np.any(rewards[~is_target[dst]] >= 0):
            bad = int(np.flatnonzero(~is_target[dst] & (rewards >= 0))[0])
            raise InvalidArgumentError("shaping", "with gamma = 1 every non-target reward must stay < 0 "
                                       f"(a cycle would pay); action {bad} earns {rewards[bad]}")
    mdp = TaskMdp(settings=settings, intersections=intersections, states=tuple(states), actions=tuple(actions),
                  rewards=rewards, shaping=shaping, items=item_map, index=index)
    log.debug("built %r from %d items (%d placements, %d grasps)", mdp, len(items), n_p, n_g)
    return mdp


def _actions(actions: list[Action], items: list[GraspAtPlacement], index: dict[tuple[StateKind, int, int], int],
             p_start: int, p_goal: int, settings: MdpSettings, manifolds: tuple, deadline: Deadline,
             stage: str) -> None:
    """Append every action of the module docstring to `actions`, ids in order.

    Tens of thousands on a big level: each is made as a plain tuple (`Action` is a
    NamedTuple) in the loops themselves, and the deadline is looked at once per group."""
    reg, sld, trf = manifolds
    prob = {k: settings.inside_probability if k in _INSIDE else settings.between_probability for k in ActionKind}
    new, append = tuple.__new__, actions.append
    by_placement: dict[int, list[int]] = {}
    by_grasp: dict[int, list[int]] = {}
    for it in items:
        by_placement.setdefault(it.placement_id, []).append(it.grasp_id)
        by_grasp.setdefault(it.grasp_id, []).append(it.placement_id)

    def check() -> None:
        deadline.check(f"{stage} ({len(actions)} actions)")

    pre, grs, lft = StateKind.PREGRASP, StateKind.GRASP, StateKind.LIFTED
    kind, pr = ActionKind.TRANSIT, prob[ActionKind.TRANSIT]
    for g in by_placement.get(p_start, []):
        append(new(Action, (len(actions), kind, 0, index[(pre, g, p_start)], (reg(p_start),), g, p_start, p_start,
                            pr)))
    for p, grasps in sorted(by_placement.items()):
        m = (reg(p),)
        ids = [index[(pre, g, p)] for g in grasps]
        for g, sg in zip(grasps, ids):
            check()
            for g2, sg2 in zip(grasps, ids):
                if g2 != g:
                    append(new(Action, (len(actions), kind, sg, sg2, m, g2, p, p, pr)))
    check()
    for kind, src, dst, pair in ((ActionKind.APPROACH, pre, grs, lambda g, p: (reg(p), sld(g))),
                                 (ActionKind.RELEASE, grs, pre, lambda g, p: (sld(g), reg(p))),
                                 (ActionKind.LIFT, grs, lft, lambda g, p: (sld(g), trf(g)))):
        pr = prob[kind]
        for it in items:
            if kind is ActionKind.LIFT and not it.liftable:
                continue
            g, p = it.grasp_id, it.placement_id
            append(new(Action, (len(actions), kind, index[(src, g, p)], index[(dst, g, p)], pair(g, p), g, p, p, pr)))
        check()
    kind, pr = ActionKind.SLIDE, prob[ActionKind.SLIDE]
    for g, placements in sorted(by_grasp.items()):
        m = (sld(g),)
        ids = [index[(grs, g, p)] for p in placements]
        for p, sp_ in zip(placements, ids):
            check()
            for p2, sp2 in zip(placements, ids):
                if p2 != p:
                    append(new(Action, (len(actions), kind, sp_, sp2, m, g, p, p2, pr)))
    kind, pr = ActionKind.TRANSFER, prob[ActionKind.TRANSFER]
    for g, placements in sorted(by_grasp.items()):
        if (lft, g, p_goal) not in index:
            continue
        goal, m = index[(lft, g, p_goal)], (trf(g),)
        for p in placements:
            if p != p_goal and (lft, g, p) in index:
                append(new(Action, (len(actions), kind, index[(lft, g, p)], goal, m, g, p, p_goal, pr)))
