"""Exploration by rolling (MATH.md section 2): estimate the object's motion from the contacts
and the pads' motion, and map the contacts into the object's body frame.

While the jaws hold a grasp force that prevents slip, the pads roll the object.  At each
update :class:`ShapeReconstructor` reads the two contact points ``c1`` (upper pad) and ``c2``
(lower pad) and the pads' material velocities there, ``v_k = v_pad_k(c_k)`` (no slip: the
object's material velocity at ``c_k``).  ``v2 - v1 = w x (c2 - c1)`` gives the object's angular
velocity ``w`` perpendicular to ``c2 - c1``; the soft-finger (lower) pad fixes the rest: the
object does not spin relative to it about its normal ``n``, ``w . n = w_lower_pad . n``.  The
estimated pose ``(o, R)`` is integrated with ``do/dt = v_k + w x (o - c_k)`` (averaged over
``k``) and ``R <- exp([w]x dt) R``, and the contacts go to a sink in the estimated body frame
``E``: ``p_E = R^T (c_k - o)``.  Between two updates ``w`` and ``v_k`` are the averages over
the interval: each pad's motion from one update to the next, a constant twist (its rotation's
logarithm and its origin's displacement, over the interval), evaluated at the midpoint of the
contact's two positions.  That is exact for the plant's discrete steps however many of them
an update spans (``q_k = q_(k-1) + h N v_k``: each step's velocity is its average), to second
order in the interval.

The estimate starts in an arbitrary but fixed frame (``R = I``, ``o`` the contacts' midpoint at
the first grasped update), or at a pose given with
:meth:`ShapeReconstructor.set_initial_estimate`; aligning ``E`` with the object's own frame is
the evaluation's business (it knows the true initial pose: ``X_OE = X_WO(t0)^-1 X_WE(t0)``).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from drake_dxgrip.errors import ExplorationError, ReconstructionError
from drake_dxgrip.geometry.harmonics import real_spherical_harmonics
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.rotations import cross3, exp_so3, log_so3
from drake_dxgrip.gripper import SIDES, dxgrip_geometry
from drake_dxgrip.reconstruction import OnlineSphericalHarmonicFit, check_weighting
from drake_dxgrip.rolling import solve_angular_velocity

# Layout of the "estimate" discrete-state group.
_INIT, _O, _R, _COUNT, _PTS, _W = 0, slice(1, 4), slice(4, 13), 13, slice(14, 20), slice(20, 23)
# The estimate's start: time, and X_WE there (o, R column-major); the estimate's own time.
_T0, _O0, _R0, _T = 23, slice(24, 27), slice(27, 36), 36
# Per pad: the contact point's height above the contact surface's centroid along the pad's
# normal at the last full update (m; NaN before), and the updates since the last sampling.
_DEPTH, _SINCE = slice(37, 39), 39
# At the last update that saw both contacts: its time (NaN before), the pads' origins (upper,
# lower) and rotations (column-major) in W, and the contact points: the pads' motion from
# there to the next update is the average velocity the estimate is propagated with.
_LAST_T, _PAD_P, _PAD_R, _LAST_C = 40, slice(41, 47), slice(47, 65), slice(65, 71)
_NX = 71

#: The centre correction (``centre_correction``): its reference fit is solved again every
#: this many samples, and it corrects once there are this many, at contacts where the
#: reference's standard deviation of the radius is below CORRECTION_MAX_STD (m) at both.
CORRECTION_REFRESH = 20
CORRECTION_MIN_SAMPLES = 300
CORRECTION_MAX_STD = 2e-4


def deepest_contact_point(surface, n_W, line_tolerance: float | None = None,
                          spacing: float = 0.0):
    """The contact point of a pad--object hydroelastic contact surface, metres in W.

    The surface's centroid lies inside a convex object by about half the patch's depth (the
    patch is curved with the object: 0.3-0.5 mm for a 25 mm object at 5 N on the 1 MPa pads),
    which biases the shape samples inwards and, through the shortened contact--contact
    distance, scales the estimated rolling rate.  The object's point that touches, its support
    point along the pad's normal, is the patch's deepest point into the pad: the centroid is
    moved along the pad's outward normal ``n_W`` (towards the object) to the plane of the
    patch's deepest vertex.  (For a rigid object the patch's vertices lie on the object's
    surface mesh, within its chordal sag of the true surface.)

    With ``line_tolerance`` (metres) it also returns the patch's vertices within that depth of
    the deepest, (k, 3): where the object touches along a line or a flat (a cone's generator)
    they all lie on its surface, and are more samples of it.  They are thinned to be at least
    ``spacing`` (m) from each other and from the contact point, so that a flat patch's many
    vertices do not outweigh the rest of the object in the least-squares fit.
    """
    mesh = surface.tri_mesh_W() if surface.is_triangle() else surface.poly_mesh_W()
    n = np.asarray(n_W, float)
    vertices = np.array(list(map(mesh.vertex, range(mesh.num_vertices()))),
                        dtype=float).reshape(-1, 3)
    heights = vertices @ n
    depth = float(heights.min())
    c = np.array(surface.centroid(), dtype=float).ravel()
    point = c + n * (depth - c @ n)
    if line_tolerance is None:
        return point
    return point, thin_points(point, vertices[heights <= depth + line_tolerance], spacing)


def thin_points(first, candidates, spacing: float) -> np.ndarray:
    """The ``candidates`` (m, 3) kept, in order, by a greedy pass: each is kept when it is at
    least ``spacing`` from ``first`` (3,) and from every candidate kept before it.  Returns
    (k, 3).  The distances are computed at once; the greedy pass loops once per point kept."""
    candidates = np.asarray(candidates, dtype=float).reshape(-1, 3)
    d = candidates - np.asarray(first, dtype=float)
    far = candidates[np.einsum("ij,ij->i", d, d) >= spacing * spacing]
    if len(far) <= 1:  # a point contact's vertices all lie within spacing of it: no pairs
        return far
    near = np.linalg.norm(far[:, None] - far[None], axis=2) < spacing
    # The greedy pass, one iteration per point kept: the first left is kept (nothing kept
    # before it is near it) and every point near it is dropped.
    left = np.ones(len(far), dtype=bool)
    kept = []
    while left.any():
        i = int(np.argmax(left))
        kept.append(i)
        left &= ~near[i]
    return far[kept]


class ShapeReconstructor(LeafSystem):
    """Object-pose estimation by no-slip rolling and body-frame contact sampling.

    .. pydrake_system::

        name: ShapeReconstructor
        input_ports:
        - state
        - contact_results
        - upper_centroid_S
        - lower_centroid_S
        - upper_normal_force
        - lower_normal_force
        - normal_force
        output_ports:
        - estimated_pose
        - initial_estimate
        - sample_count
        - coverage
        - points_E
        - angular_velocity_W
        - coefficients

    ``state``: the plant's state vector (the station's ``plant.state``).  ``contact_results``:
    the plant's ``ContactResults`` (``plant.contact_results``; declared unless
    ``use_tactile``): the contact point on a pad is the pad--object hydroelastic surface's
    centroid moved to the plane of its deepest point (:func:`deepest_contact_point`), or the
    point-pair contact point.
    ``{upper,lower}_centroid_S`` (3,): the tactile centroids in the sensor frames
    (``{s}_tactile.centroid_S``, NaN when not in contact), declared instead when
    ``use_tactile``, with ``{upper,lower}_normal_force`` (1,) N (``{s}_tactile.normal_force``)
    for the indentation correction: a tactile point lies on the undeformed pad surface, the
    object's touching point ``sqrt(F h / (pi E R))`` deeper.
    ``normal_force`` (1,) N, optional: the grasp force (``lower_tactile.normal_force``); if
    unconnected, the normal component of the lower pad's contact force from the contact
    results (and, with tactile input only, the presence of both contacts).

    ``estimated_pose``: ``RigidTransform`` ``X_WE`` of the estimated body frame ``E``
    (identity until initialised); ``initial_estimate``: ``X_WE`` at the estimate's start
    (its time: :meth:`initial_time`), which the evaluation aligns with the true initial pose.
    ``sample_count`` (1,): contact points handed to the sink.
    ``coverage`` (1,): fraction of a Fibonacci set of directions (in ``E``, from its origin)
    within ``coverage_angle`` of some sample.  ``points_E`` (6,): the latest upper and lower
    contact points in ``E``, metres (NaN before the first sample).  ``angular_velocity_W``
    (3,): the latest estimate of ``w``, rad/s.  ``coefficients`` ((degree + 1)^2,): the online
    spherical-harmonic fit of the samples in ``E`` (:class:`OnlineSphericalHarmonicFit`,
    solved with ``regularization`` when evaluated; NaN while it cannot be, e.g. too little
    coverage: :meth:`get_fit` gives the accumulator itself, whose ``solve`` says why).

    If the plant has sampled output ports, its contact results (and the reaction forces
    behind the tactile inputs) are those of its last step, computed from the state before
    that step: the reconstructor then keeps that state and estimates on it, one step behind
    the Context (:meth:`estimate_time`); read against the newer state they bias the samples
    (0.82 % rms became 1.23 % on the explore scenario's ellipsoid).

    All of that lives in the Context (discrete and abstract state, changed by a periodic
    unrestricted update at ``period``).  The optional sink is outside it (e.g. a recorder of
    the raw samples): a Context copied and re-simulated hands its samples to the sink again.

    Parameters
    ----------
    plant : MultibodyPlant
        The station's plant (finalized): its pads' kinematics are evaluated in a scratch
        context of this system's own, set from ``state`` at each update.
    sink : object with ``add(points_E)``, optional
        Receives each update's samples, a (k, 3) float array in ``E`` (metres): the two contact
        points first, then any near-deepest contact-surface vertices.
    degree, smoothness_order : int
        Of the online fit (``degree=None``: no fit, no ``coefficients`` port).
    regularization : float or "gcv"
        Of the ``coefficients`` output.
    weighting : {"samples", "directions"}
        Of the ``coefficients`` output (see :mod:`drake_dxgrip.reconstruction`).
    period : float
        Update period, seconds (the station's plant step, 3 ms, by default): with a discrete
        plant, a whole number of its steps; the estimate is propagated over each period by
        the pads' average motion over it (module docstring).
    use_tactile : bool
        Read the contacts from tactile centroids instead of contact results.
    min_normal_force : float
        Sample only while the grasp force is at least this, newtons.
    start_time : float
        No estimation or sampling before this time, seconds.
    line_tolerance : float
        With contact results, the contact surface's vertices within this depth (m) of its
        deepest point are samples too (a line or flat contact: all on the object), thinned to
        ``sample_spacing`` (m) apart.
    pad_modulus, pad_field_depth : float, optional
        The pads' hydroelastic modulus (Pa) and pressure-field depth (m), for the tactile
        points' indentation correction (:meth:`indentation`); by default the model's
        (:func:`~drake_dxgrip.gripper.dxgrip_geometry`: ``pad_modulus`` and
        ``cover_thickness``, read from ``dxgrip2.sdf``); ``pad_modulus=0`` turns the
        correction off.
    coverage_directions : int
    coverage_angle : float
        Radians.
    sample_every : int
        Sample the surface (contact points from the contact surfaces' deepest vertices,
        near-deepest vertices, the fit, the coverage) at every this many updates; in between
        only the pose estimate is propagated, with each contact point the contact surface's
        centroid moved along the pad's normal by the depth measured at the last sampling (one
        call instead of reading the surface's vertices one at a time).
    """

    def __init__(self, plant, sink=None, *, period: float = 3e-3, use_tactile: bool = False,
                 degree: int | None = 9, smoothness_order: int = 1, regularization="gcv",
                 weighting: str = "samples",
                 min_normal_force: float = 1.0, start_time: float = 0.0,
                 line_tolerance: float = 5e-5, sample_spacing: float = 0.002,
                 pad_modulus: float | None = None,
                 pad_field_depth: float | None = None,
                 coverage_directions: int = 2000, coverage_angle: float = np.radians(8.0),
                 sample_every: int = 1, centre_correction: float = 0.0):
        super().__init__()
        if not period > 0:
            raise ExplorationError(f"period must be positive seconds, got {period}")
        if sink is not None and not hasattr(sink, "add"):
            raise ExplorationError(f"the sink needs an add(points) method; got a "
                                   f"{type(sink).__name__}")
        if coverage_directions < 1 or not 0 < coverage_angle < np.pi:
            raise ExplorationError(f"need coverage_directions >= 1 and 0 < coverage_angle < pi,"
                                   f" got {coverage_directions}, {coverage_angle}")
        if not (isinstance(sample_every, (int, np.integer)) and sample_every >= 1):
            raise ExplorationError(f"sample_every must be an integer >= 1 (updates per "
                                   f"sampling), got {sample_every!r}")
        self._sample_every = int(sample_every)
        if not (math.isfinite(centre_correction) and 0.0 <= centre_correction <= 1.0):
            raise ExplorationError(f"centre_correction must be a gain in [0, 1], got "
                                   f"{centre_correction}")
        if centre_correction > 0 and degree is None:
            raise ExplorationError("centre_correction needs the online fit (a degree)")
        self._correction = float(centre_correction)
        self._plant = plant
        self._sink = sink
        self._period = float(period)
        self._use_tactile = bool(use_tactile)
        self._min_force = float(min_normal_force)
        self._start_time = float(start_time)
        self._line_tolerance = float(line_tolerance)
        self._sample_spacing = float(sample_spacing)
        if pad_modulus is not None and not (math.isfinite(pad_modulus) and pad_modulus >= 0):
            raise ExplorationError(f"pad_modulus must be a finite modulus >= 0 Pa (0: no "
                                   f"indentation correction), got {pad_modulus}")
        if pad_field_depth is not None and not (math.isfinite(pad_field_depth)
                                                and pad_field_depth > 0):
            raise ExplorationError(f"pad_field_depth must be a finite depth > 0 m, got "
                                   f"{pad_field_depth}")
        g = dxgrip_geometry()
        self._pad_parameters = (
            float(g.pad_modulus if pad_modulus is None else pad_modulus),
            float(g.cover_thickness if pad_field_depth is None else pad_field_depth))
        self._directions = fibonacci_directions(int(coverage_directions))
        self._cos_coverage = float(np.cos(coverage_angle))
        # Scratch: overwritten from the `state` input before every use, so it carries no state.
        self._scratch = plant.CreateDefaultContext()
        self._pads = [plant.GetBodyByName(f"{s}_pad") for s in SIDES]
        self._sensors = [plant.GetBodyByName(f"{s}_ft_sensor") for s in SIDES]
        self._pad_geometries = [set(plant.GetCollisionGeometriesForBody(b)) for b in self._pads]
        self._pad_indices = [b.index() for b in self._pads]

        self._state_port = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        if self._use_tactile:
            self._centroid_ports = [self.DeclareVectorInputPort(f"{s}_centroid_S", 3)
                                    for s in SIDES]
            self._side_force_ports = [self.DeclareVectorInputPort(f"{s}_normal_force", 1)
                                      for s in SIDES]
            self._contact_port = None
        else:
            self._centroid_ports = None
            self._contact_port = self.DeclareAbstractInputPort(
                "contact_results", AbstractValue.Make(ContactResults()))
        self._force_port = self.DeclareVectorInputPort("normal_force", 1)

        x0 = np.zeros(_NX)
        x0[_R] = np.eye(3).ravel(order="F")
        x0[_R0] = x0[_R]
        x0[_T0] = np.nan
        x0[_PTS] = np.nan
        x0[_T] = np.nan
        x0[_DEPTH] = np.nan
        x0[_LAST_T] = np.nan
        self._estimate = self.DeclareDiscreteState(x0)
        self._covered = self.DeclareDiscreteState(len(self._directions))
        # With sampled output ports the plant reports the contact results (and reaction
        # forces) of its last step, computed from the state before that step: the estimate
        # then runs one step behind, on the state those results belong to.  The state is kept
        # at every plant step by a discrete update (so the period may be any whole number of
        # plant steps).  Such a plant steps in the unrestricted phase (its sampled results are
        # abstract state), which the simulator handles before the discrete one: the copy made
        # at t is already the state of t + h.  So the last two copies are kept: at an update
        # the newer one is the current state (checked) and the older one the state the
        # contact results belong to.
        self._lagged = bool(plant.has_sampled_output_ports())
        self._previous = self._latest = None
        self._plant_step = float(plant.time_step())
        if self._lagged:
            steps = self._period / self._plant_step
            if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
                raise ExplorationError(
                    f"with sampled output ports the period must be a whole number of plant "
                    f"steps ({self._plant_step:g} s); got {self._period:g} s")
            self._previous = self.DeclareDiscreteState(
                np.full(plant.num_multibody_states(), np.nan))
            self._latest = self.DeclareDiscreteState(
                np.full(plant.num_multibody_states(), np.nan))
            # At every plant step, at the plant's own event times (an offset event of a
            # period of several steps can fall an ulp off them, and then before the step).
            self.DeclarePeriodicDiscreteUpdateEvent(self._plant_step, 0.0,
                                                    self._keep_last_states)
        self._regularization = regularization
        self._weighting = check_weighting(weighting)
        self._fit = None
        if degree is not None:
            fit = OnlineSphericalHarmonicFit(degree, smoothness_order)
            self._fit = self.DeclareAbstractState(AbstractValue.Make(fit))
            if self._correction > 0:
                # The centre correction's reference: the fit's coefficients and covariance as
                # last solved, and the sample count then (NaN: never).  Only with the
                # correction: the whole state is copied at every update.
                reference = np.full(1 + fit.n_coef * (fit.n_coef + 1), np.nan)
                self._reference = self.DeclareDiscreteState(reference)
                self._degree = int(degree)
            self.DeclareVectorOutputPort(
                "coefficients", fit.n_coef, self._calc_coefficients,
                prerequisites_of_calc={self.abstract_state_ticket(self._fit)})
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)

        self.DeclareAbstractOutputPort(
            "estimated_pose", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, v: v.set_value(self._pose(c, _O, _R)),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareAbstractOutputPort(
            "initial_estimate", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, v: v.set_value(self._pose(c, _O0, _R0)),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "sample_count", 1, lambda c, out: out.SetFromVector([self._x(c)[_COUNT]]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "coverage", 1, lambda c, out: out.SetFromVector(
                [float(np.mean(c.get_discrete_state(self._covered).get_value()))]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "points_E", 6, lambda c, out: out.SetFromVector(self._x(c)[_PTS]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "angular_velocity_W", 3, lambda c, out: out.SetFromVector(self._x(c)[_W]),
            prerequisites_of_calc={self.xd_ticket()})

    # ------------------------------------------------------------------ public helpers

    def get_state_input_port(self):
        return self._state_port

    def get_contact_results_input_port(self):
        return self._contact_port

    def get_fit(self, context) -> OnlineSphericalHarmonicFit:
        """The online fit's accumulator in ``context`` (this system's; read only)."""
        if self._fit is None:
            raise ExplorationError("this reconstructor keeps no fit (degree=None)")
        return context.get_abstract_state(self._fit).get_value()

    def _calc_coefficients(self, context, out):
        try:
            result = self.get_fit(context).solve(self._regularization,
                                                 weighting=self._weighting)
            out.SetFromVector(result.coefficients)
        except ReconstructionError:
            out.SetFromVector(np.full(out.size(), np.nan))

    def get_normal_force_input_port(self):
        return self._force_port

    def get_centroid_input_port(self, side: str):
        return self._centroid_ports[SIDES.index(side)]

    def set_initial_estimate(self, context, X_WE: RigidTransform):
        """Start the estimate at ``X_WE`` (instead of ``R = I`` at the contacts' midpoint).

        ``context`` is this system's context; the estimate is then propagated from the next
        update on (at or after ``start_time``), and :meth:`initial_time` is that of the call.
        """
        x = self._x(context).copy()
        x[_INIT] = 1.0
        x[_O] = x[_O0] = X_WE.translation()
        x[_R] = x[_R0] = X_WE.rotation().matrix().ravel(order="F")
        x[_T0] = context.get_time()
        context.get_mutable_discrete_state(self._estimate).SetFromVector(x)

    # ------------------------------------------------------------------ internals

    def _x(self, context) -> np.ndarray:
        return context.get_discrete_state(self._estimate).get_value()

    def initial_time(self, context) -> float:
        """Time (s) of the state the estimate started from; NaN before it has."""
        return float(self._x(context)[_T0])

    def estimate_time(self, context) -> float:
        """Time (s) of the state the current estimate is of (a step before the context's
        with sampled output ports); NaN before it has started."""
        return float(self._x(context)[_T])

    def _pose(self, context, o, R) -> RigidTransform:
        x = self._x(context)
        return RigidTransform(RotationMatrix(x[R].reshape(3, 3, order="F")), x[o])

    def _contacts(self, context, x, full=True):
        """Contact points (2, 3) in W, or None per side; more surface samples per side (k, 3);
        the lower pad's normal force (N, None with tactile input).  Not ``full``: a
        hydroelastic contact point is the surface's centroid moved along the pad's normal by
        the height measured at the last full update (``x[_DEPTH]``, which a full update sets),
        with no more samples."""
        points = [None, None]
        force = None
        extra = [np.zeros((0, 3)), np.zeros((0, 3))]
        if self._use_tactile:
            for k, port in enumerate(self._centroid_ports):
                c_S = port.Eval(context)
                if np.all(np.isfinite(c_S)):
                    X_WS = self._plant.EvalBodyPoseInWorld(self._scratch, self._sensors[k])
                    points[k] = X_WS @ c_S
            if (points[0] is not None and points[1] is not None
                    and self._pad_parameters[0]):
                # The tactile point lies on the undeformed pad surface; the object's support
                # point is the indentation deeper (hydroelastic paraboloid on a linear field:
                # F = pi E R delta^2 / h, with R half the contacts' distance).
                R_eff = 0.5 * float(np.linalg.norm(points[0] - points[1]))
                for k in range(2):
                    port = self._side_force_ports[k]
                    F = float(port.Eval(context)[0]) if port.HasValue(context) else 0.0
                    delta = self.indentation(max(F, 0.0), R_eff)
                    n_W = self._plant.EvalBodyPoseInWorld(
                        self._scratch, self._pads[k]).rotation().matrix()[:, 2]
                    points[k] = points[k] - delta * n_W
            return points, extra, force
        results = self._contact_port.Eval(context)
        forces = [np.zeros(3), np.zeros(3)]
        extra = [np.zeros((0, 3)), np.zeros((0, 3))]
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            for k, ids in enumerate(self._pad_geometries):
                if surface.id_M() in ids or surface.id_N() in ids:
                    n_W = self._plant.EvalBodyPoseInWorld(
                        self._scratch, self._pads[k]).rotation().matrix()[:, 2]
                    c = np.array(surface.centroid(), dtype=float).ravel()
                    depth = x[_DEPTH.start + k]
                    if full or not np.isfinite(depth):
                        points[k], extra[k] = deepest_contact_point(
                            surface, n_W, self._line_tolerance, self._sample_spacing)
                        x[_DEPTH.start + k] = float(n_W @ (points[k] - c))
                    else:
                        points[k] = c + depth * n_W
                    forces[k] = forces[k] + info.F_Ac_W().translational()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            for k, index in enumerate(self._pad_indices):
                if index in (info.bodyA_index(), info.bodyB_index()):
                    points[k] = np.array(info.contact_point())
                    forces[k] = forces[k] + info.contact_force()
        X_WPl = self._plant.EvalBodyPoseInWorld(self._scratch, self._pads[1])
        force = abs(float(forces[1] @ X_WPl.rotation().matrix()[:, 2]))
        return points, extra, force

    @property
    def pad_parameters(self) -> tuple[float, float]:
        """``(hydroelastic modulus (Pa), pressure-field depth (m))`` of the pads, as the
        indentation correction uses them (the model's, or the overrides)."""
        return self._pad_parameters

    def indentation(self, normal_force: float, radius: float) -> float:
        """Depth (m) to which an object of local radius ``radius`` (m) sinks into a pad at
        ``normal_force`` (N): ``sqrt(F h / (pi E R))`` for the pad's linear pressure field
        (modulus ``E``, field depth ``h``: :attr:`pad_parameters`); 0 without a modulus."""
        modulus, depth = self._pad_parameters
        if not modulus or radius <= 0:
            return 0.0
        return math.sqrt(normal_force * depth / (math.pi * modulus * radius))

    def _corrected_centre(self, context, state, o, R, points, count: int) -> np.ndarray:
        """The estimate's origin ``o`` (W) corrected towards the surface sampled so far.

        The estimate's origin drifts (integrated from the contacts' velocities), and a drift
        along the line between the contacts moves the upper samples in and the lower ones
        out (or the reverse).  Where the reference fit of the samples so far is sure of the
        radius at both contacts' directions (its standard deviation below
        :data:`CORRECTION_MAX_STD`), their radial errors ``e_u, e_l`` against it say how far:
        the origin is moved by ``centre_correction * (e_l - e_u) / 2`` along that line (E's
        samples from then on move by as much, the pose's rotation is kept).  The reference is
        the fit solved again every :data:`CORRECTION_REFRESH` samples, and kept in the
        Context."""
        ref = state.get_mutable_discrete_state(self._reference)
        r = ref.get_value()
        n = (self._degree + 1) ** 2
        if count >= CORRECTION_MIN_SAMPLES - CORRECTION_REFRESH and not (
                count < r[0] + CORRECTION_REFRESH):  # NaN (never solved) compares False
            online = context.get_abstract_state(self._fit).get_value()
            try:
                fit = online.solve(self._regularization, weighting=self._weighting,
                                   min_coverage=0.0)
            except ReconstructionError:
                fit = None
            if fit is not None and np.all(np.isfinite(fit.covariance)):
                r = np.concatenate([[count], fit.coefficients, fit.covariance.ravel()])
                ref.SetFromVector(r)
        if count < CORRECTION_MIN_SAMPLES or not np.isfinite(r[0]):
            return o
        p = np.array([R.T @ (c - o) for c in points[:2]])  # upper, lower, in E
        norms = np.linalg.norm(p, axis=1)
        if not np.all(norms > 0):
            return o
        d = p / norms[:, None]
        Y = real_spherical_harmonics(self._degree, np.arctan2(d[:, 1], d[:, 0]),
                                     np.arcsin(np.clip(d[:, 2], -1.0, 1.0)))
        coefficients, covariance = r[1:1 + n], r[1 + n:].reshape(n, n)
        std = np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", Y, covariance, Y), 0.0))
        if not np.all(std < CORRECTION_MAX_STD):
            return o
        e = norms - Y @ coefficients  # the radial errors, upper and lower
        u = p[0] - p[1]
        length = math.sqrt(float(u @ u))
        if length == 0.0:
            return o
        delta = self._correction * 0.5 * (e[1] - e[0])  # moves the upper sample out by this
        return o - (delta / length) * (R @ u)

    def _keep_last_states(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._previous).SetFromVector(
            context.get_discrete_state(self._latest).get_value())
        discrete_state.get_mutable_vector(self._latest).SetFromVector(
            self._state_port.Eval(context))

    def _update(self, context, state):
        now = context.get_time()
        plant_state = self._state_port.Eval(context)
        if self._lagged:  # the state the sampled contact results belong to
            latest = context.get_discrete_state(self._latest).get_value()
            if np.isnan(latest[0]):
                return
            if not np.array_equal(latest, plant_state):
                raise ExplorationError(
                    f"at t = {now:.6g} s the state kept at the last plant step is not the "
                    "current state: the plant no longer steps before the discrete updates "
                    "(the sampled contact results' state would be misread)")
            now = now - self._plant_step
            plant_state = context.get_discrete_state(self._previous).get_value()
            if np.isnan(plant_state[0]):
                return
        if now < self._start_time - 1e-12:
            return
        self._plant.SetPositionsAndVelocities(self._scratch, plant_state)
        estimate = state.get_mutable_discrete_state(self._estimate)
        x = estimate.get_value().copy()
        # A full update (contact points from the surfaces' deepest vertices, and samples) every
        # sample_every updates; in between the estimate only.
        sample = x[_SINCE] + 1 >= self._sample_every
        points, extra, force = self._contacts(context, x, full=sample)
        if self._force_port.HasValue(context):
            force = float(self._force_port.Eval(context)[0])
        if points[0] is None or points[1] is None:
            return  # no grasp: the pose is unobservable; keep the estimate and the samples
        grasped = force is None or force >= self._min_force
        if x[_INIT] == 0.0:
            if not grasped:
                return
            x[_INIT] = 1.0
            x[_O] = x[_O0] = 0.5 * (points[0] + points[1])
            x[_R] = x[_R0] = np.eye(3).ravel(order="F")
            x[_T0] = now
        # The object's average angular velocity since the last update, from the pads' average
        # material velocities at the contacts' midpoints (module docstring).
        X_WP = [self._plant.EvalBodyPoseInWorld(self._scratch, pad) for pad in self._pads]
        p_WP = [X.translation() for X in X_WP]
        R_WP = [X.rotation().matrix() for X in X_WP]
        o = x[_O].copy()
        R = x[_R].reshape(3, 3, order="F")
        w = x[_W].copy()
        last = x[_LAST_T]
        # Propagated from the last update unless it was more than a period ago (no contacts
        # in between: the pose was unobservable, and the estimate is kept).
        if x[_T0] < now - 1e-12 and now - last < 1.5 * self._period:
            dt = now - last
            c_mid = 0.5 * (x[_LAST_C].reshape(2, 3) + np.array(points))
            p0 = x[_PAD_P].reshape(2, 3)
            R0 = [x[_PAD_R][9 * k:9 * k + 9].reshape(3, 3, order="F") for k in range(2)]
            w_pads = [log_so3(R_WP[k] @ R0[k].T) / dt for k in range(2)]
            velocities = [(p_WP[k] - p0[k]) / dt
                          + cross3(w_pads[k], c_mid[k] - 0.5 * (p0[k] + p_WP[k]))
                          for k in range(2)]
            n_W = R0[1][:, 2] + R_WP[1][:, 2]  # the lower pad's normal mid-interval
            n_W = n_W / math.sqrt(float(n_W @ n_W))
            w = solve_angular_velocity(c_mid[0], c_mid[1], velocities[0], velocities[1], n_W,
                                       float(w_pads[1] @ n_W))
            v_mean = 0.5 * (velocities[0] + velocities[1])
            c_mean = 0.5 * (c_mid[0] + c_mid[1])

            def rate(p):
                return v_mean + cross3(w, p - c_mean)

            o = o + dt * rate(o + 0.5 * dt * rate(o))  # the midpoint rule
            R = exp_so3(w, dt) @ R
            if sample:  # rounding drifts R off SO(3) by some 1e-16 a step: project now and then
                u, _, vt = np.linalg.svd(R)
                R = u @ vt
        x[_LAST_T] = now
        x[_PAD_P] = np.concatenate(p_WP)
        x[_PAD_R] = np.concatenate([M.ravel(order="F") for M in R_WP])
        x[_LAST_C] = np.concatenate(points)
        x[_O], x[_R], x[_W], x[_T] = o, R.ravel(order="F"), w, now

        # Sample at the estimate of this instant.
        x[_SINCE] = 0.0 if sample else x[_SINCE] + 1
        if grasped and sample:
            if self._correction > 0:
                o = self._corrected_centre(context, state, o, R, points, int(x[_COUNT]))
                x[_O] = o
            p_E = np.array([R.T @ (c - o) for c in points])
            x[_PTS] = p_E.ravel()
            more = np.concatenate(extra)
            if len(more):
                p_E = np.concatenate([p_E, (more - o) @ R])
            if self._sink is not None:
                self._sink.add(p_E.copy())
            if self._fit is not None:
                state.get_mutable_abstract_state(self._fit).get_mutable_value().add(p_E)
            x[_COUNT] += len(p_E)
            covered = state.get_mutable_discrete_state(self._covered)
            grid = covered.get_value().copy()
            norms = np.linalg.norm(p_E, axis=1)
            unit = p_E[norms > 0] / norms[norms > 0, None]
            grid[np.any(unit @ self._directions.T >= self._cos_coverage, axis=0)] = 1.0
            covered.SetFromVector(grid)
        estimate.SetFromVector(x)



class SampleRecorder:
    """A :class:`ShapeReconstructor` sink that keeps every sample
    (in the estimate's frame E, metres), for evaluation and re-fitting; the reconstructor's
    own online fit lives in its Context."""

    def __init__(self):
        self._chunks = []

    def add(self, points_E) -> None:
        self._chunks.append(np.array(points_E, dtype=float).reshape(-1, 3))

    @property
    def chunk_sizes(self) -> list[int]:
        """How many samples each call to :meth:`add` brought (one call per sampling)."""
        return [len(c) for c in self._chunks]

    @property
    def points_E(self) -> np.ndarray:
        """(n, 3) float: every sample so far."""
        return np.concatenate(self._chunks) if self._chunks else np.zeros((0, 3))

