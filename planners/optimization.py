"""Rolling plans solved directly: plane paths found by least squares under the rolling constraint.

The local-local planner (:mod:`planners.local`) is complete and has its a-priori bound, but its
loops are small quanta and its plans long (126 m for the paper's 1 m corridor).  Here a plan is
a chain of *pieces*, each from one waypoint's resting state to the next (the waypoints of the
collision-free configuration path): each piece's plane path is solved for directly, and all
pieces at once, since given the waypoints they are independent.

Decision variables (direct multiple shooting), per piece
---------------------------------------------------------
The plane path is a clamped cubic B-spline with ``K`` control points (the first and last are the
piece's start and goal contacts, fixed), sampled uniformly in its parameter into a polyline of
``chunks x segments`` segments: the polyline *is* the plan.  The rolling state ``(u, v, psi)``
at the start of every chunk but the first is a variable too, in a chart fixed for the solve.

Residuals, per piece: the *defects* (each chunk ends where the next starts, and the last at the
goal state: with the fixed goal contact, the full pose), and the violations ``min(0, g)`` of the
inequalities ``g >= 0``: the signed distance of every rolled sample (every integration step) to
the walls, the ceiling and the boxes (:meth:`planners.obstacles.Obstacles.signed_distances_batch`)
minus a margin, and every polyline vertex inside the workspace disk (the disk is convex, so the
whole polyline is).  They are driven towards zero by scipy's trust-region least squares
(``least_squares(method="trf")``, sparse block-diagonal Jacobian) until every piece is near
feasible, then to feasibility by the Newton projection of the shortening stage (below), one
QP per piece, elastic where a piece's linearisation has no feasible point.  Least squares
alone converges slowly there: its inexact steps stall near 1e-8 rad of defect, and it
approaches an active constraint from outside.  Measured side by side (first feasible plan,
same pieces and lengths): the corridor 12.2 -> 9.1 s; under a 30 cm ceiling 34.7 -> 7.4 s
(least squares alone missed the scenario's 30 s time limit); ``pad_reorient`` and six random
goals, median 16.3 -> 11.0 s, worst 23.3 -> 14.5 s.

Rolling and gradients: every chunk of every piece, and one perturbation of each variable it
depends on (its start state, the control points whose basis touches it), is a lane of one
fixed-step Runge--Kutta 4 integration (steps of at most ``MAX_STEP`` x the inner radius,
aligned to the polyline's vertices where the input jumps; a chunk's lanes switch chart
together): the forward differences are derivatives of one discrete map.  The solved path is
then rolled with the adaptive integrator of :mod:`drake_dxgrip.rolling` and checked at every
sample by the caller (:mod:`planners.direct`): the discrete model's error never reaches a
returned plan.  (Steps of 0.3 x the inner radius: on the corridor and the pad the rolled plan
ends 0.001--0.006 degrees from where the discrete model puts it.)

Shortening (:func:`shorten_pieces`)
-----------------------------------
Given feasible pieces, the length is minimised under the same residuals, by a sequence of
convex QPs (Clarabel through Drake's ``MathematicalProgram``): the length's exact gradient and
Hessian (:meth:`_PieceSet.length_model`), plus damping, subject to the linearised defects
(``= 0``) and the linearised inequalities that may become active in the trust region.  A
Newton projection (the same QP with the step's squared norm as the objective) then restores
exact feasibility; it converges quadratically.  A step is kept only if the result is feasible
and shorter.  The Jacobians are the lanes' forward differences, as for the solve: one
evaluation gives values and derivatives.  Measured, Clarabel's QP and the Jacobian's assembly
take about a fifth of a step; the rest is the evaluations.  scipy's SLSQP from a feasible point
diverged, SNOPT and IPOPT did not reach feasibility in minutes, and trust-constr shortened by
only 3-10 % in two minutes (``wip/short-plans`` branch, FINDINGS.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline
from scipy.optimize import least_squares
from scipy.sparse import block_diag, csr_array

from drake_dxgrip.geometry.charts import SWITCH_ELEVATION, best_chart
from drake_dxgrip.geometry.surfaces import Surface
from drake_dxgrip.rolling import _convert, _rates, change_chart, poses_from_states

#: Finite-difference step of the control points (in units of the length scale) and of the chunk
#: states (radians).
FD_STEP = 1e-6

#: Largest Runge--Kutta step along the plane path, as a fraction of the object's inner radius.
MAX_STEP = 0.3

#: A piece is solved when its defects are below this (radians) and no inequality is violated by
#: more than FEASIBLE_VIOLATION (in units of the length scale).
FEASIBLE_DEFECT = 1e-9
FEASIBLE_VIOLATION = 1e-10

#: The least squares hands the pieces to the Newton projection (:func:`restore`, quadratic)
#: once every one is this close to feasible.  Its inexact (lsmr) steps stall near 1e-8 rad of
#: defect, and it reaches an active constraint from outside (the hinge ``min(0, g)`` is flat on
#: the feasible side): under a 30 cm ceiling the corridor's pieces hovered there for about 100
#: evaluations (27 s) before all were below the thresholds above at once.
NEAR_DEFECT, NEAR_VIOLATION = 1e-3, 1e-2


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class PathShape:
    """The structure of the decision vector: ``control_points`` of the B-spline, ``chunks``
    of ``segments`` polyline segments each, ``substeps`` Runge--Kutta steps per segment."""

    control_points: int
    chunks: int
    segments: int
    substeps: int = 1
    #: Clamped splines joined end to end (continuous at the joints): ``control_points - 1``
    #: and ``chunks`` are then split evenly among them.
    pieces: int = 1

    def __post_init__(self):
        if (self.control_points - 1) % self.pieces or self.chunks % self.pieces:
            raise ValueError(f"{self.control_points} control points and {self.chunks} chunks "
                             f"cannot be split into {self.pieces} pieces")

    @property
    def vertices(self) -> int:
        return self.chunks * self.segments + 1

    def joined(self, pieces: int) -> PathShape:
        """``pieces`` of this (single-piece) shape joined end to end."""
        return PathShape((self.control_points - 1) * pieces + 1, self.chunks * pieces,
                         self.segments, self.substeps, pieces)

    def sampling_matrix(self) -> np.ndarray:
        """(vertices, control_points): polyline vertex ``i`` is ``B[i] @ c``."""
        P = self.pieces
        K, k = (self.control_points - 1) // P + 1, 3
        inner = np.linspace(0.0, 1.0, K - k + 1)
        t = np.concatenate([np.zeros(k), inner, np.ones(k)])
        n = (self.chunks // P) * self.segments
        s = np.linspace(0.0, 1.0, n + 1)
        B1 = BSpline.design_matrix(s, t, k).toarray()
        B1[-1] = 0.0
        B1[-1, -1] = 1.0
        B = np.zeros((self.vertices, self.control_points))
        for p in range(P):  # a joint's vertex is both pieces' end control point
            B[p * n: (p + 1) * n + 1, p * (K - 1): (p + 1) * (K - 1) + 1] = B1
        return B


def rolled_length(path) -> float:
    """Length of a polyline (n, 2), metres."""
    path = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


class _Lanes:
    """Rolling of many polylines at once with fixed RK4 steps (see the module docstring)."""

    def __init__(self, surface: Surface):
        self.surface = surface
        self.convert = _convert(surface)
        self.axes = np.array([c.polar_axis_O for c in surface.charts])

    def convert_groups(self, y, groups, from_charts, to_charts, group):
        """``y`` with the lanes of every group ``groups[j]`` (``group`` lanes each) moved
        from chart ``from_charts[j]`` to ``to_charts[j]``: one conversion per chart pair."""
        y = np.array(y)
        pairs = np.column_stack([from_charts, to_charts])
        for a, b in np.unique(pairs, axis=0):
            if a == b:
                continue
            sel = np.asarray(groups)[(pairs[:, 0] == a) & (pairs[:, 1] == b)]
            lanes = (sel[:, None] * group + np.arange(group)).ravel()
            y[lanes] = self.convert(y[lanes], lanes, int(a), int(b))
        return y

    def rates(self, chart_of_lane, y, d):
        jet = self.surface.surface_jet_in_charts(chart_of_lane, y[:, 0], y[:, 1])
        du, dv, dpsi = _rates(jet, y[:, 2], d[:, 0], d[:, 1], np)
        return np.column_stack([du, dv, dpsi])

    def roll(self, charts, y0, paths, group, substeps):
        """Roll lanes ``y0`` (L, 3) along ``paths`` (L, n + 1, 2); lanes come in groups of
        ``group`` sharing the chart ``charts`` (L // group,) of their first (nominal) lane;
        segment ``i`` is taken in ``substeps[i]`` equal steps.
        Returns the states ``Y`` (steps + 1, L, 3), the charts ``C`` (steps + 1, G) and the
        contact points ``X`` (steps + 1, L, 2)."""
        L, nv = paths.shape[0], paths.shape[1]
        charts = np.array(charts, dtype=int)
        y = np.array(y0, dtype=float)
        nominal = np.arange(0, L, group)
        Ys, Cs, Xs = [y.copy()], [charts.copy()], [paths[:, 0].copy()]
        for i in range(nv - 1):
            d = paths[:, i + 1] - paths[:, i]
            n_sub = int(substeps[i])
            h = 1.0 / n_sub
            for k in range(n_sub):
                lane_chart = np.repeat(charts, group)
                k1 = self.rates(lane_chart, y, d)
                k2 = self.rates(lane_chart, y + 0.5 * h * k1, d)
                k3 = self.rates(lane_chart, y + 0.5 * h * k2, d)
                k4 = self.rates(lane_chart, y + h * k3, d)
                y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                far = np.flatnonzero(np.abs(y[nominal, 1]) > SWITCH_ELEVATION)
                if far.size:
                    targets = np.empty(far.size, dtype=int)
                    for j, g in enumerate(far):
                        direction = self.surface.charts[int(charts[g])].direction(
                            y[nominal[g], 0], y[nominal[g], 1])
                        targets[j] = int(np.argmin(np.abs(self.axes @ direction)))
                    y = self.convert_groups(y, far, charts[far], targets, group)
                    charts[far] = targets
                Ys.append(y.copy())
                Cs.append(charts.copy())
                Xs.append(paths[:, i] + ((k + 1) * h) * d)
        return np.array(Ys), np.array(Cs), np.array(Xs)


def _choose_charts(surface, states):
    """The best chart at each state (the one where it is farthest from a pole)."""
    return [change_chart(surface, s, best_chart(surface.charts,
                                                surface.point(s.chart, s.u[0], s.u[1])))
            for s in states]


def _lane_layout(shape, B, n_ctrl):
    """Per chunk, the variables its perturbed lanes move: its start state (none for the
    first chunk) and the coordinates of the control points whose basis functions touch
    its vertices (a cubic B-spline's support is local)."""
    sh = shape
    seg = sh.segments
    cols = []
    for g in range(sh.chunks):
        rows = B[g * seg: (g + 1) * seg + 1, 1:-1]
        cps = np.flatnonzero(np.abs(rows).max(axis=0) > 0)
        state = [None] * 3 if g == 0 else list(n_ctrl + 3 * (g - 1) + np.arange(3))
        cols.append(state + [int(2 * j + a) for j in cps for a in (0, 1)])
    width = max(len(c) for c in cols)
    return [c + [None] * (width - len(c)) for c in cols]



class _PieceSet:
    """Many independent pieces (each from a fixed start state to a fixed goal state, with its
    own spline and chunk states) solved as one least-squares problem: every piece's chunks are
    lanes of the same integration, and the Jacobian is block-diagonal (sparse)."""

    def __init__(self, surface, obstacles, shape: PathShape, starts, goals, chunk_charts, *,
                 margin, scale, state_constraints=None, free_goal_psi=None):
        self.surface, self.obstacles, self.shape = surface, obstacles, shape
        self.lanes = _Lanes(surface)
        self.max_step = MAX_STEP * surface.inner_radius
        self.B = shape.sampling_matrix()
        self.starts, self.goals = list(starts), list(goals)
        self.P = len(self.starts)
        self.charts = np.array(chunk_charts, dtype=int).reshape(self.P, shape.chunks)
        self.margin, self.scale = margin, scale
        self.state_constraints = state_constraints
        # Per piece: whether its goal's psi is free (the goal is then the contact on the
        # object and on the plane, any turn about the plane's normal): its last defect is
        # not a residual.
        self.free_goal_psi = (np.zeros(self.P, bool) if free_goal_psi is None
                              else np.asarray(free_goal_psi, bool).reshape(self.P))
        self.n_ctrl = 2 * (shape.control_points - 2)
        self.n_piece = self.n_ctrl + 3 * (shape.chunks - 1)
        self.layout = _lane_layout(shape, self.B, self.n_ctrl)
        self._key = None
        self.evaluations = 0

    def control_points(self, zp, p):
        mid = zp[: self.n_ctrl].reshape(-1, 2) * self.scale
        return np.vstack([self.starts[p].x, mid, self.goals[p].x])

    def vertices(self, z):
        Z = z.reshape(self.P, self.n_piece)
        return [self.B @ self.control_points(Z[p], p) for p in range(self.P)]

    def pack(self, control_points, states):
        """``control_points`` (P, K, 2), ``states`` (P, chunks - 1, 3)."""
        return np.concatenate([np.concatenate([(np.asarray(C)[1:-1] / self.scale).ravel(),
                                               np.asarray(S, float).ravel()])
                               for C, S in zip(control_points, states)])

    def evaluate(self, z):
        key = z.tobytes()
        if key == self._key:
            return self._cache
        sh, P = self.shape, self.P
        G, seg = sh.chunks, sh.segments
        layout = self.layout
        m = 1 + len(layout[0])
        Z = z.reshape(P, self.n_piece)
        Vs = self.vertices(z)
        y0, paths, refs, tgt = [], [], [], []
        for p in range(P):
            S = np.vstack([np.r_[self.starts[p].u, self.starts[p].psi][None],
                           Z[p, self.n_ctrl:].reshape(-1, 3)])
            V = Vs[p]
            for g in range(G):
                y = np.repeat(S[g][None], m, axis=0)
                path = np.repeat(V[g * seg: (g + 1) * seg + 1][None], m, axis=0)
                for lane, col in enumerate(layout[g], start=1):
                    if col is None:
                        continue
                    if col >= self.n_ctrl:
                        y[lane, (col - self.n_ctrl) % 3] += FD_STEP
                    else:
                        cp, axis = divmod(col, 2)
                        path[lane, :, axis] += \
                            self.B[g * seg: (g + 1) * seg + 1, cp + 1] * FD_STEP * self.scale
                y0.append(y)
                paths.append(path)
            refs.append(np.vstack([S[1:], np.r_[self.goals[p].u, self.goals[p].psi][None]]))
            tgt.append(np.r_[self.charts[p, 1:], self.goals[p].chart])
        y0, paths = np.vstack(y0), np.concatenate(paths)
        refs, tgt = np.concatenate(refs), np.concatenate(tgt)  # (P * G, 3), (P * G,)
        # Steps of at most max_step, the same for every lane (the difference quotients are then
        # derivatives of one discrete map).
        seg_len = np.linalg.norm(np.diff(paths[::m], axis=1), axis=2).max(axis=0)
        substeps = np.maximum(sh.substeps, np.ceil(seg_len / self.max_step)).astype(int)
        Y, C, X = self.lanes.roll(self.charts.ravel(), y0, paths, m, substeps)
        n_steps = Y.shape[0]
        y_end = self.lanes.convert_groups(Y[-1], np.arange(P * G), C[-1], tgt, m)
        res = _wrap(y_end.reshape(P * G, m, 3) - refs[:, None, :])
        lane_charts = np.repeat(C, m, axis=1)
        R, pp = poses_from_states(self.surface, lane_charts.ravel(), Y[..., :2].reshape(-1, 2),
                                  X.reshape(-1, 2), Y[..., 2].ravel())
        names, sd = self.obstacles.signed_distances_batch(R, pp)
        if self.state_constraints is not None:  # the caller's, on every sample too
            more, values = self.state_constraints(R, pp, X.reshape(-1, 2))
            names = list(names) + list(more)
            sd = np.hstack([sd, np.asarray(values, dtype=float).reshape(len(R), -1)])
        self.constraint_names = names
        k = sd.shape[1]
        sd = sd.reshape(n_steps, P, G, m, k) / self.scale - self.margin / self.scale
        self._key, self.evaluations = key, self.evaluations + 1
        res = res.reshape(P, G, m, 3)
        res[self.free_goal_psi, -1, :, 2] = 0.0  # no defect (piece_residuals drops the row)
        self._cache = (res, sd)
        return self._cache

    def _workspace(self, z):
        """Per piece: (vertices,) values and (vertices, n_piece) Jacobian, or None."""
        ws = self.obstacles.workspace
        if ws is None:
            return None
        out = []
        Bi = self.B[:, 1:-1]
        for V in self.vertices(z):
            D = V - np.asarray(ws.center)
            J = np.zeros((len(V), self.n_piece))
            J[:, 0: self.n_ctrl: 2] = -2.0 * D[:, :1] * Bi / self.scale
            J[:, 1: self.n_ctrl: 2] = -2.0 * D[:, 1:] * Bi / self.scale
            reach = ws.radius - self.margin  # the margin inside the disk's edge too
            out.append(((reach**2 - (D * D).sum(1)) / self.scale**2, J))
        return out

    def piece_residuals(self, z):
        """Per piece: (defects (3G,), inequality values (n,)) ."""
        res, sd = self.evaluate(z)
        ws = self._workspace(z)
        out = []
        for p in range(self.P):
            ineq = sd[:, p, :, 0].ravel()
            if ws is not None:
                ineq = np.r_[ineq, ws[p][0]]
            d = res[p, :, 0].ravel()
            out.append((d[:-1] if self.free_goal_psi[p] else d, ineq))
        return out

    def residual(self, z):
        return np.concatenate([np.r_[d, np.minimum(i, 0.0)] for d, i in self.piece_residuals(z)])

    def jacobian(self, z):
        # block_diag stores a dense block's zeros: a sparse block per piece keeps only the
        # entries that are there (most of an inequality block is masked out).
        return block_diag([csr_array(np.vstack([Jd, Ji * (ineq < 0)[:, None]]))
                           for (_, ineq), (Jd, Ji) in zip(self.piece_residuals(z),
                                                          self.blocks(z))], format="csr")

    def blocks(self, z):
        """Per piece: the Jacobians (dense) of its defects and of all its inequalities."""
        res, sd = self.evaluate(z)
        ws = self._workspace(z)
        n_steps, _, G, m, k = sd.shape
        blocks = []
        for p in range(self.P):
            Jd = np.zeros((3 * G, self.n_piece))
            d_res = (res[p, :, 1:] - res[p, :, :1]) / FD_STEP
            dsd = (sd[:, p, :, 1:] - sd[:, p, :, :1]) / FD_STEP  # (steps, G, m - 1, k)
            Ji = np.zeros((n_steps, G, k, self.n_piece))
            for g in range(G):
                for lane, col in enumerate(self.layout[g]):
                    if col is None:
                        continue
                    Jd[3 * g: 3 * g + 3, col] += d_res[g, lane]
                    Ji[:, g, :, col] = dsd[:, g, lane]
                if g + 1 < G:
                    Jd[3 * g: 3 * g + 3, self.n_ctrl + 3 * g + np.arange(3)] -= np.eye(3)
            Ji = Ji.reshape(-1, self.n_piece)
            if ws is not None:
                Ji = np.vstack([Ji, ws[p][1]])
            blocks.append((Jd[:-1] if self.free_goal_psi[p] else Jd, Ji))
        return blocks

    def unpack(self, z):
        """Per piece: its control points (K, 2) and chunk states (chunks - 1, 3)."""
        Z = z.reshape(self.P, self.n_piece)
        return [(self.control_points(Z[p], p), Z[p, self.n_ctrl:].reshape(-1, 3))
                for p in range(self.P)]

    def lengths(self, z):
        """(P,): every piece's rolled length, metres."""
        return np.array([rolled_length(V) for V in self.vertices(z)])

    def length_model(self, z):
        """Per piece: its length (metres), and the length's gradient and Hessian with respect
        to the piece's variables (the Hessian of a segment's length ``|D|`` is
        ``(I - e e^T) / |D|``, ``e = D / |D|``; positive semi-definite)."""
        Dm = np.diff(self.B, axis=0)[:, 1:-1] * self.scale
        out = []
        for V in self.vertices(z):
            D = np.diff(V, axis=0)
            n = np.maximum(np.linalg.norm(D, axis=1), 1e-12 * self.scale)
            e = D / n[:, None]
            g = np.zeros(self.n_piece)
            g[0: self.n_ctrl: 2] = Dm.T @ e[:, 0]
            g[1: self.n_ctrl: 2] = Dm.T @ e[:, 1]
            H = np.zeros((self.n_piece, self.n_piece))
            for a in (0, 1):
                for b in (0, 1):
                    h = ((a == b) - e[:, a] * e[:, b]) / n
                    H[a: self.n_ctrl: 2, b: self.n_ctrl: 2] = Dm.T @ (h[:, None] * Dm)
            out.append((float(n.sum()), g, H))
        return out

    def rechart(self, z):
        """Move every chunk state farther than ``SWITCH_ELEVATION`` from its chart's equator
        to its best chart (in place: the charts are part of the problem); returns the new z."""
        z = np.array(z, dtype=float)
        Z = z.reshape(self.P, self.n_piece)
        for p in range(self.P):
            S = Z[p, self.n_ctrl:].reshape(-1, 3)
            for g in np.flatnonzero(np.abs(S[:, 1]) > SWITCH_ELEVATION):
                c = int(self.charts[p, g + 1])
                target = best_chart(self.surface.charts,
                                    self.surface.point(c, S[g, 0], S[g, 1]))
                if target != c:
                    S[g] = self.lanes.convert(S[g][None], None, c, target)[0]
                    self.charts[p, g + 1] = target
            Z[p, self.n_ctrl:] = S.ravel()
        self._key = None
        return Z.ravel()

    def blocking(self, z, p) -> str:
        """What keeps piece ``p`` from being feasible at ``z``, in words and numbers: its
        largest defect (the rolled chunk's end against the next chunk's state, or the goal's)
        and its deepest violated constraint (an obstacle, or the workspace disk)."""
        res, sd = self.evaluate(z)
        d = np.abs(res[p, :, 0])  # (G, 3)
        g, axis = np.unravel_index(int(np.argmax(d)), d.shape)
        G = self.shape.chunks
        where = "the goal state" if g == G - 1 else f"the start of chunk {g + 2}"
        text = (f"defect {d[g, axis]:.3g} rad in {('u', 'v', 'psi')[axis]} between the end "
                f"of chunk {g + 1} of {G} and {where}")
        nominal = sd[:, p, :, 0, :] * self.scale + self.margin  # metres, (steps, G, k)
        worst = []
        if nominal.size:
            k = int(np.argmin(nominal.min(axis=(0, 1))))
            worst.append((float(nominal[..., k].min()) - self.margin,
                          f"{self.constraint_names[k]}"))
        ws = self._workspace(z)
        if ws is not None:
            V = self.vertices(z)[p]
            reach = np.linalg.norm(V - np.asarray(self.obstacles.workspace.center), axis=1)
            worst.append((self.obstacles.workspace.radius - float(reach.max()),
                          f"the workspace disk (radius {self.obstacles.workspace.radius:.4g} m)"))
        violated = [(gap, name) for gap, name in worst if gap < 0.0]
        if violated:
            gap, name = min(violated)
            text += f"; deepest violation: {name}, by {-gap * 1e3:.3g} mm"
        else:
            text += "; no obstacle or workspace violation"
        return text

    def piece_feasible(self, z, defect=FEASIBLE_DEFECT, violation=FEASIBLE_VIOLATION):
        return np.array([np.abs(d).max() < defect and (i.min() if i.size else 0.0) > -violation
                         for d, i in self.piece_residuals(z)])


class _Solved(Exception):
    pass


def solve_pieces(pieces: _PieceSet, z0, *, max_evaluations: int = 80,
                 deadline: float = math.inf):
    """Drive every piece's residuals to zero: trust-region least squares on the whole set,
    handed to the Newton projection (:func:`restore`) once every piece is near feasible
    (``NEAR_DEFECT``, ``NEAR_VIOLATION``), and resumed with thresholds a hundred times
    tighter if that fails.  Each piece is kept as it was when first feasible (the pieces are
    independent).  Stops when all are, after ``max_evaluations`` (restorations included) or
    at the ``deadline`` (``time.perf_counter()`` seconds).  Returns ``(z, feasible (P,)
    bool)``."""
    z = np.array(z0, dtype=float)
    n = pieces.n_piece
    kept = {}

    def keep(z):
        for p in np.flatnonzero(pieces.piece_feasible(z)):
            kept.setdefault(int(p), z[p * n: (p + 1) * n].copy())

    first = pieces.evaluations
    near = (NEAR_DEFECT, NEAR_VIOLATION)
    while True:
        left = max_evaluations - (pieces.evaluations - first)
        if left <= 0 or time.perf_counter() > deadline:
            break
        z, close = _least_squares(pieces, z, left, deadline, near)
        keep(z)
        if len(kept) == pieces.P or not close:
            break
        restored, _ = restore(pieces, z, deadline=deadline, elastic=True)
        keep(restored)
        if len(kept) == pieces.P:
            break
        near = (1e-2 * near[0], 1e-2 * near[1])
    for p, block in kept.items():
        z[p * n: (p + 1) * n] = block
    return z, pieces.piece_feasible(z)


def _least_squares(pieces, z0, max_evaluations, deadline, near):
    """scipy's trf from ``z0`` until every piece is within ``near`` (defect, violation) of
    feasible, the evaluations are spent or the deadline passes; returns ``(z, every piece
    within near)``."""
    best = {"z": np.array(z0, dtype=float)}

    def residual(z):
        r = pieces.residual(z)
        best["z"] = z.copy()
        if pieces.piece_feasible(z, *near).all() or time.perf_counter() > deadline:
            raise _Solved
        return r

    try:
        sol = least_squares(residual, best["z"], jac=pieces.jacobian, method="trf",
                            tr_solver="lsmr", max_nfev=max_evaluations, xtol=1e-12,
                            ftol=1e-12, gtol=1e-12)
        best["z"] = sol.x
    except _Solved:
        pass
    return best["z"], bool(pieces.piece_feasible(best["z"], *near).all())


#: The shortening stage's trust region (in the variables' units: the length scale for control
#: points, radians for states): first, largest and smallest radius.
TRUST_START, TRUST_MAX, TRUST_MIN = 0.05, 0.5, 1e-4
#: Cost per unit of slack of an inequality in the elastic restoration QP (the step's squared
#: norm is the rest of its objective; both in the variables' units).
ELASTIC_PENALTY = 1e3
#: Newton iterations the restoration of one shortening step may take.
RESTORE_ITERATIONS = 6
#: A shortening stage stalls when its last STALL_STEPS kept steps shortened the path by less
#: than STALL_FRACTION of its length together.
STALL_STEPS, STALL_FRACTION = 3, 0.01
#: A stalled stage is refitted with COARSEN_BY fewer control points per piece, down to
#: COARSEST_CONTROL_POINTS.
COARSEN_BY, COARSEST_CONTROL_POINTS = 4, 8


def _qp_steps(pieces: _PieceSet, z, radius, *, shorten: bool, elastic: bool = False):
    """A step of every piece, each a convex QP solved by Clarabel (through Drake's
    MathematicalProgram) under the piece's linearised defects (``= -defects``) and the
    linearised inequalities that may become active inside the box ``|step| <= radius``.  With
    ``shorten`` the objective is the length's second-order model (:meth:`_PieceSet.
    length_model`) plus a little damping; without, the step's squared norm (a Gauss--Newton
    restoration of feasibility: the nearest point of the linearised feasible set).  Returns
    one step per piece, None where the piece's QP has no solution (the pieces are
    independent: one piece's empty linearisation does not stop the others)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    n = pieces.n_piece
    models = pieces.length_model(z) if shorten else [None] * pieces.P
    steps = []
    for (d, ineq), (Jd, Ji), model in zip(pieces.piece_residuals(z), pieces.blocks(z), models):
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(n)
        if shorten:
            _, g, H = model
            damping = 1e-2 * max(np.abs(np.diag(H)).max(), 1e-12) / radius
            prog.AddQuadraticCost(H + damping * np.eye(n), g, x, is_convex=True)
        else:
            prog.AddQuadraticCost(np.eye(n), np.zeros(n), x, is_convex=True)
        prog.AddLinearEqualityConstraint(Jd, -d, x)
        near = ineq - np.abs(Ji).sum(axis=1) * radius < 0.0
        if near.any():
            prog.AddLinearConstraint(Ji[near], -ineq[near], np.full(near.sum(), np.inf), x)
        prog.AddBoundingBoxConstraint(-radius, radius, x)
        result = ClarabelSolver().Solve(prog)
        if not result.is_success() and elastic and not shorten and near.any():
            # The linearised inequalities and defects have no common point in the box: the
            # elastic form (inequalities relaxed by penalised slacks) still moves the piece
            # towards feasibility, where the next linearisation may have one.
            slack = prog.NewContinuousVariables(int(near.sum()))
            prog.AddLinearCost(ELASTIC_PENALTY * np.ones(len(slack)), slack)
            prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
            for c in prog.linear_constraints():
                prog.RemoveConstraint(c)
            prog.AddLinearConstraint(np.hstack([Ji[near], np.eye(len(slack))]), -ineq[near],
                                     np.full(len(slack), np.inf), np.r_[x, slack])
            result = ClarabelSolver().Solve(prog)
        steps.append(result.GetSolution(x) if result.is_success() else None)
    return steps


def _qp_step(pieces: _PieceSet, z, radius, *, shorten: bool):
    """:func:`_qp_steps` as one step of all the pieces, or None if any piece's QP failed."""
    steps = _qp_steps(pieces, z, radius, shorten=shorten)
    return None if any(s is None for s in steps) else np.concatenate(steps)


def restore(pieces: _PieceSet, z, *, iterations: int = RESTORE_ITERATIONS,
            deadline: float = math.inf, elastic: bool = False):
    """Newton projection of ``z`` onto the feasible set (:func:`_qp_steps` without
    ``shorten``), for pieces already near it; a piece whose QP fails keeps its variables.
    Returns ``(z, every piece feasible)``."""
    n = pieces.n_piece
    z = np.array(z, dtype=float)
    for _ in range(iterations):
        todo = ~pieces.piece_feasible(z)
        if not todo.any() or time.perf_counter() > deadline:
            break
        moved = False
        for p, step in enumerate(_qp_steps(pieces, z, TRUST_MAX, shorten=False,
                                           elastic=elastic)):
            if todo[p] and step is not None:
                z[p * n: (p + 1) * n] += step
                moved = True
        if not moved:
            break
    return z, bool(pieces.piece_feasible(z).all())


def coarsen(pieces: _PieceSet, z, control_points: int):
    """The same path with ``control_points`` per piece (fewer than now): the new spline is
    the least-squares fit to the current polyline (its pieces' joints kept), the chunk states
    are kept (the chunks do not move).  Returns ``(pieces, z)``, near feasible, not on it."""
    sh = pieces.shape
    new_shape = PathShape(control_points, sh.chunks // sh.pieces, sh.segments,
                          sh.substeps).joined(sh.pieces)
    B = new_shape.sampling_matrix()
    n = (sh.chunks // sh.pieces) * sh.segments
    out_C, out_S = [], []
    for V, (_, S) in zip(pieces.vertices(z), pieces.unpack(z)):
        fixed = np.arange(sh.pieces + 1) * (control_points - 1)
        free = np.setdiff1d(np.arange(new_shape.control_points), fixed)
        C = np.zeros((new_shape.control_points, 2))
        C[fixed] = V[np.arange(sh.pieces + 1) * n]
        C[free] = np.linalg.lstsq(B[:, free], V - B[:, fixed] @ C[fixed], rcond=None)[0]
        out_C.append(C)
        out_S.append(S)
    new = _PieceSet(pieces.surface, pieces.obstacles, new_shape, pieces.starts, pieces.goals,
                    pieces.charts, margin=pieces.margin, scale=pieces.scale,
                    state_constraints=pieces.state_constraints,
                    free_goal_psi=pieces.free_goal_psi)
    return new, new.pack(out_C, out_S)


class _StepBudget:
    """The shortening steps left (every QP step tried counts), and the wall-clock deadline."""

    def __init__(self, deadline: float, steps: int | None):
        self.deadline = deadline
        self.left = math.inf if steps is None else int(steps)

    def take(self) -> bool:
        """Whether another step may be tried (and count it)."""
        if self.left <= 0 or time.perf_counter() >= self.deadline:
            return False
        self.left -= 1
        return True

    @property
    def spent(self) -> bool:
        return self.left <= 0 or time.perf_counter() >= self.deadline


def _shorten_stage(pieces: _PieceSet, z, budget: _StepBudget, on_step, best):
    """Shortening steps on one shape until they stall (the last ``STALL_STEPS`` kept steps
    shortened it by less than ``STALL_FRACTION`` together), the trust region collapses or
    the budget is spent; ``on_step`` is called for every new best length (``best``)."""
    deadline = budget.deadline
    length = pieces.lengths(z).sum()
    radius, kept = TRUST_START, [length]
    while radius > TRUST_MIN and budget.take():
        step = _qp_step(pieces, z, radius, shorten=True)
        if step is not None:
            z_new, ok = restore(pieces, z + step, deadline=deadline)
            new = pieces.lengths(z_new).sum()
            if ok and new < length:
                z, length = pieces.rechart(z_new), new
                radius = min(2.0 * radius, TRUST_MAX)
                kept.append(length)
                if length < best and on_step:
                    on_step(length)
                best = min(best, length)
                if (len(kept) > STALL_STEPS
                        and kept[-1 - STALL_STEPS] - length < STALL_FRACTION * length):
                    break
                continue
        radius *= 0.3
    return z, length


def shorten_pieces(pieces: _PieceSet, z, *, deadline: float, max_steps: int | None = None,
                   on_step=None, coarsest: int = COARSEST_CONTROL_POINTS):
    """Shorten feasible pieces (every one feasible at ``z``) until the ``deadline``
    (``time.perf_counter()`` seconds), after ``max_steps`` shortening steps (tried, kept or
    not; None: no limit), or until nothing shortens them.  Within the deadline, a step limit
    makes the result the same on every machine.

    A stage takes steps of the length's QP model (:func:`_qp_step`), each followed by the
    restoration of exact feasibility (:func:`restore`: defects below ``FEASIBLE_DEFECT``, no
    violation); a step is kept only if the result is feasible and shorter; the trust region
    grows on success and shrinks on failure.  When a stage stalls, the path is refitted with
    ``COARSEN_BY`` fewer control points per piece (:func:`coarsen`: fewer loops can remain),
    restored, and shortened again, down to ``coarsest`` per piece.  ``on_step(length)`` is
    called for every new shortest length.  Returns the shortest feasible ``(pieces, z)``
    (re-charted: its ``charts`` may differ from the input's)."""
    best = (pieces, z, pieces.lengths(z).sum())
    budget = _StepBudget(deadline, max_steps)
    while not budget.spent:
        z, length = _shorten_stage(pieces, z, budget, on_step, best[2])
        if length < best[2]:
            best = (pieces, z, length)
        per_piece = (pieces.shape.control_points - 1) // pieces.shape.pieces + 1
        if per_piece - COARSEN_BY < coarsest or budget.spent:
            break
        pieces, z = coarsen(*best[:2], per_piece - COARSEN_BY)
        z, ok = restore(pieces, z, iterations=2 * RESTORE_ITERATIONS, deadline=deadline)
        if not ok:
            break
    return best[0], best[1]
