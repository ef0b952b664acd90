"""The paper's local-local planner (section IV-B to IV-D) for an object rolling on a plane.

From ``p0 = (u0, x0, psi0)`` to a nearby ``p_goal = (u_g, x_g, psi_g)``:

1. roll along the geodesic from ``u0`` to ``u_g`` (one straight plane segment);
2. fix ``psi``: a geodesic quadrilateral at ``u_g`` whose holonomy is exactly
   ``(psi_g - psi) / N``, repeated ``N = ceil(|psi_g - psi| / h_max)`` times (the paper takes
   the integer part with a fixed loop and leaves a remainder below the tolerance; matching the
   loop's size makes the remainder vanish);
3. fix ``x``: products of two quadrilaterals with opposite holonomy (zero net holonomy) are pure
   translations ``v`` of the contact on the plane; integer combinations of two of them form a
   lattice, and the closest lattice vector to the needed translation (2-D closest-vector
   problem, exact on a Lagrange--Gauss-reduced basis) is rolled.  Lattices of smaller loops,
   finer by about ``8x`` each (the translation of a loop scales as ``rho^3``), take the residual
   in turn until it is within tolerance.

Every loop is based at ``u_g`` and no larger than ``rho_max``: the contact stays within
``rho_max`` of ``u_g`` on the object (the local-local property when ``rho_max`` is chosen
proportional to the distance to the goal), and the plan's number of elementary moves (plane
segments) has an a-priori bound from the lattice bases before any integer is chosen.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from drake_dxgrip.planners.loops import Loop, LoopFactory, plane_map

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry import geodesic_between
from drake_dxgrip.geometry.rotations import rot2, wrap_angle
from drake_dxgrip.geometry.surfaces import Surface
from drake_dxgrip.rolling import RollingState, change_chart

#: Loop sizes shrink by this factor from one translation lattice to the next.
LEVEL_RATIO = 0.5


@dataclass
class Move:
    """One elementary move: a straight plane segment ``start -> end`` (P, metres), and which
    step of the planner made it (1: geodesic, 2: holonomy, 3: translation)."""

    start: np.ndarray
    end: np.ndarray
    step: int


@dataclass
class LocalPlan:
    """The result of :func:`plan_local`.

    Attributes
    ----------
    start, goal : RollingState
    predicted : RollingState
        The state at the end, from the loops' exact effects (in the goal's base chart).
    moves : list of Move
    move_bound : int
        The a-priori bound on ``len(moves)`` for the requested tolerance.
    loop_sizes : list of float
        Sizes ``rho`` of the loops used (m).
    """

    start: RollingState
    goal: RollingState
    predicted: RollingState
    moves: list
    move_bound: int
    loop_sizes: list = field(default_factory=list)
    holonomy_loops: int = 0
    translation_quanta: int = 0
    #: Every loop execution: ``(loop, contact x (2,) at its start, psi at its start)``.
    executions: list = field(default_factory=list)
    #: The state after step 1 (at the base point, in the base chart).
    after_geodesic: RollingState | None = None

    @property
    def plane_path(self) -> np.ndarray:
        """(n, 2) contact points on the plane, from the start's contact."""
        if not self.moves:
            return self.start.x[None].copy()
        return np.vstack([self.moves[0].start] + [m.end for m in self.moves])

    @property
    def position_error(self) -> float:
        return float(np.linalg.norm(self.predicted.x - self.goal.x))

    @property
    def angle_error(self) -> float:
        return abs(wrap_angle(self.predicted.psi - self.goal.psi))


class _Executor:
    """Appends loops to a plan, tracking the state by the loops' exact effects."""

    def __init__(self, state: RollingState):
        self.x = state.x.copy()
        self.psi = state.psi
        self.moves: list[Move] = []
        self.executions: list[tuple[Loop, np.ndarray, float]] = []

    def segment(self, delta_P, step):
        end = self.x + delta_P
        self.moves.append(Move(self.x.copy(), end, step))
        self.x = end

    def loop(self, loop: Loop, step: int, times: int = 1):
        for _ in range(times):
            self.executions.append((loop, self.x.copy(), self.psi))
            A = plane_map(self.psi)
            for seg in loop.segments:
                self.segment(A @ seg, step)
            self.psi += loop.dpsi


def gauss_reduce(b1: np.ndarray, b2: np.ndarray):
    """Lagrange--Gauss reduction of a 2-D lattice basis; returns the reduced basis and the
    integer matrix ``U`` with ``[r1 r2] = [b1 b2] U``."""
    U = np.eye(2, dtype=int)
    B = np.column_stack([b1, b2]).astype(float)
    if B[:, 0] @ B[:, 0] < B[:, 1] @ B[:, 1]:
        B, U = B[:, ::-1], U[:, ::-1]
    for _ in range(200):
        mu = int(np.round(B[:, 0] @ B[:, 1] / (B[:, 1] @ B[:, 1])))
        B[:, 0] -= mu * B[:, 1]
        U[:, 0] -= mu * U[:, 1]
        if B[:, 0] @ B[:, 0] >= B[:, 1] @ B[:, 1]:
            break
        B, U = B[:, ::-1].copy(), U[:, ::-1].copy()
    return B, U


def closest_lattice_vector(B: np.ndarray, target: np.ndarray):
    """Integer ``c`` minimising ``|B c - target|`` for a reduced 2-D basis ``B`` (2, 2): Babai
    rounding then the 3x3 neighbourhood, which contains the optimum for a reduced basis."""
    c0 = np.round(np.linalg.solve(B, target)).astype(int)
    best, best_err = c0, np.inf
    for d in itertools.product((-1, 0, 1), repeat=2):
        c = c0 + np.array(d)
        err = np.linalg.norm(B @ c - target)
        if err < best_err - 1e-15:
            best, best_err = c, err
    return best, best_err


def interleave(n0: int, n1: int) -> list[int]:
    """An order of ``n0`` zeros and ``n1`` ones whose running proportions stay as even as
    possible: the next item is the one whose share is furthest behind."""
    order, a, b = [], 0, 0
    for _ in range(n0 + n1):
        if b >= n1 or (a < n0 and (a + 0.5) / n0 <= (b + 0.5) / n1):
            order.append(0)
            a += 1
        else:
            order.append(1)
            b += 1
    return order


@dataclass
class _Quantum:
    loop: Loop  # zero-holonomy loop (8 moves)
    v: np.ndarray  # translation in the base frame


def _translation_quanta(factory: LoopFactory, rho: float, match_tolerance: float):
    """Two zero-holonomy loops no larger than ``rho`` with independent translations: the
    quadrilateral at ``theta`` followed by the reversed one at ``theta + pi``, the one of the
    two with the larger holonomy shrunk so that the holonomies cancel exactly."""
    quanta = []
    for theta in (0.0, np.pi / 2):
        a = factory.quadrilateral(theta, rho)
        b = factory.quadrilateral(theta + np.pi, rho)
        if abs(b.dpsi) > abs(a.dpsi):
            b = factory.quadrilateral_with_holonomy(theta + np.pi, a.dpsi, rho,
                                                    match_tolerance, known=(rho, b.dpsi))
        else:
            a = factory.quadrilateral_with_holonomy(theta, b.dpsi, rho, match_tolerance,
                                                    known=(rho, a.dpsi))
        b_rev = b.reversed()
        effect = a.effect.then(b_rev.effect)
        loop = Loop(np.vstack([a.segments, b_rev.segments @ rot2(-a.dpsi).T]),
                    a.dpsi + b_rev.dpsi, np.vstack([a.vertices_O, b_rev.vertices_O]))
        quanta.append(_Quantum(loop, effect.w))
    return quanta


def plan_local(
    surface: Surface,
    start: RollingState,
    goal: RollingState,
    *,
    position_tolerance: float,
    angle_tolerance: float,
    rho_max: float,
    max_moves: int = 100_000,
    max_levels: int = 8,
) -> LocalPlan:
    """Plan rolling from ``start`` to ``goal`` (contact on the object reached exactly, plane
    contact within ``position_tolerance`` m, ``psi`` within ``angle_tolerance`` rad).

    ``rho_max`` (m) bounds the size of every loop: the contact stays within ``rho_max`` of the
    goal's contact on the object.  Raises :class:`PlanningError` when the a-priori move bound
    exceeds ``max_moves`` or the tolerance needs more than ``max_levels`` lattices.
    """
    if not (position_tolerance > 0 and angle_tolerance > 0 and rho_max > 0):
        raise PlanningError(
            f"tolerances and loop size must be positive: position {position_tolerance} m, "
            f"angle {angle_tolerance} rad, rho_max {rho_max} m"
        )
    base = surface.locate(surface.point(goal.chart, *goal.u))
    goal_b = change_chart(surface, goal, base.chart)
    factory = LoopFactory(surface, base)
    ex = _Executor(start)

    # Step 1: the geodesic to the goal's contact.
    p0 = surface.point(start.chart, *start.u)
    if np.linalg.norm(p0 - factory.p_OB) > 1e-12:
        g = geodesic_between(surface, p0, factory.p_OB)
        geo0 = surface.local_geometry(start.chart, start.u[0], start.u[1])
        t = g.tangents_O[0]
        t_frame = np.array([t @ geo0.gauss_frame[:, 0], t @ geo0.gauss_frame[:, 1]])
        ex.segment(g.length * (plane_map(start.psi) @ t_frame), 1)
        # psi after a geodesic: the end tangent keeps its angle to the (transported) frame.
        geo_b = surface.local_geometry(base.chart, base.u[0], base.u[1])
        t_end = g.tangents_O[-1]
        heading_plane = np.arctan2(*(plane_map(start.psi) @ t_frame)[::-1])
        heading_obj = np.arctan2(t_end @ geo_b.gauss_frame[:, 1], t_end @ geo_b.gauss_frame[:, 0])
        # A(psi) maps the object heading a to the plane heading psi - a.
        ex.psi = heading_plane + heading_obj
    else:
        ex.psi = change_chart(surface, start, base.chart).psi

    after_geodesic = RollingState(base.chart, base.u, ex.x, ex.psi)

    # Step 2: psi by N quadrilaterals of matched holonomy.
    need = wrap_angle(goal_b.psi - ex.psi)
    h_max = abs(factory.holonomy(0.0, rho_max))
    n_loops = int(np.ceil(abs(need) / h_max - 1e-12)) if abs(need) > 0.25 * angle_tolerance else 0
    loop_sizes = []
    if n_loops:
        q = factory.quadrilateral_with_holonomy(0.0, need / n_loops, rho_max,
                                                0.05 * angle_tolerance / n_loops)
        ex.loop(q, 2, n_loops)
        loop_sizes.append(float(np.linalg.norm(q.segments[0])))
    holonomy_moves = 4 * n_loops

    # Step 3: x by translation lattices of shrinking loops.  A quantum's holonomies cancel to
    # match_tolerance: even a few hundred quanta then turn the object by far less than the
    # angle tolerance (the exact effects, residual included, are what is tracked).
    match_tolerance = 1e-4 * angle_tolerance
    residual = plane_map(goal_b.psi) @ (goal_b.x - ex.x)  # in the base frame
    levels, bound, rho = [], 1 + holonomy_moves, rho_max
    bound_target = np.linalg.norm(residual)
    quanta_count = 0
    while np.linalg.norm(residual) > 0.5 * position_tolerance:
        if len(levels) >= max_levels:
            raise PlanningError(
                f"position tolerance {position_tolerance * 1e3:.3g} mm needs more than "
                f"{max_levels} translation lattices (after them the residual is "
                f"{np.linalg.norm(residual) * 1e3:.3g} mm; smallest loop {rho * 1e3:.3g} mm)"
            )
        quanta = _translation_quanta(factory, rho, match_tolerance)
        B_q = np.column_stack([quanta[0].v, quanta[1].v])
        if abs(np.linalg.det(B_q)) < 1e-6 * np.linalg.norm(B_q) ** 2:
            raise PlanningError(
                f"the translation quanta of size {rho * 1e3:.3g} mm are parallel here "
                f"({quanta[0].v}, {quanta[1].v} m): no lattice"
            )
        B, U = gauss_reduce(quanta[0].v, quanta[1].v)
        # A priori, before choosing integers: the coefficients on the quanta are B_q^-1 r
        # (|r| <= what the previous lattice can leave) plus the rounding of the reduced ones.
        coef_bound = np.abs(np.linalg.inv(B_q)).sum() * bound_target + 1.5 * np.abs(U).sum()
        bound += 8 * int(np.ceil(coef_bound))
        if bound > max_moves:
            raise PlanningError(
                f"reaching the position tolerance {position_tolerance * 1e3:.3g} mm needs up to "
                f"{bound} elementary moves, over the budget of {max_moves} (residual "
                f"{np.linalg.norm(residual) * 1e3:.3g} mm, lattice spacing "
                f"{np.linalg.norm(B[:, 0]) * 1e3:.3g} mm)"
            )
        c_reduced, err = closest_lattice_vector(B, residual)
        c = U @ c_reduced  # coefficients on the original quanta
        loops = [q.loop if k >= 0 else q.loop.reversed() for k, q in zip(c, quanta)]
        # Quanta commute (zero holonomy); interleave them so that the contact follows the
        # straight line to its target instead of an L-shaped detour (a thinner tube).
        for i in interleave(abs(int(c[0])), abs(int(c[1]))):
            ex.loop(loops[i], 3)
        quanta_count += abs(int(c[0])) + abs(int(c[1]))
        residual = residual - (quanta[0].v * c[0] + quanta[1].v * c[1])
        levels.append(rho)
        loop_sizes.append(rho)
        bound_target = 0.5 * (np.linalg.norm(B[:, 0]) + np.linalg.norm(B[:, 1]))
        rho *= LEVEL_RATIO
    predicted = RollingState(base.chart, base.u, ex.x, ex.psi)
    return LocalPlan(start, goal_b, predicted, ex.moves, bound,
                     loop_sizes, n_loops, quanta_count, ex.executions, after_geodesic)
