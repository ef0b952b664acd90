"""Force/torque sensing and intrinsic tactile sensing (MATH.md section 4), as Drake systems.

A six-axis force/torque sensor is a body ``S`` welded between a jaw and the fingerpad motor.
Its measurement is the wrench that the tool side (the pad, and through it the object) exerts
on the sensor, at the origin of ``S`` and expressed in ``S``: the negated reaction wrench of
the weld joint that holds the sensor to the jaw (the plant's ``reaction_forces`` port), moved
to ``S``.  It includes the weight of everything beyond the sensor (pad, motor rotor); real
sensors are tared for that, and ``bias`` lets a test or a user model the tare error.

Intrinsic tactile sensing (Bicchi, Salisbury & Brock): for a planar pad surface at height
``h`` along ``S``'s z axis and a single contact at ``c = (c_x, c_y, h)`` with force ``f`` and
torsional moment ``tau_n`` about the pad normal, the measured moment is
``m = c x f + tau_n z``, so::

    c_x = (h f_x - m_y) / f_z        c_y = (m_x + h f_y) / f_z
    tau_n = m_z - (c_x f_y - c_y f_x)

Wrenches follow Drake's ``SpatialForce`` order: ``[m_x, m_y, m_z, f_x, f_y, f_z]``.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dxgrip.errors import SensorError


class ForceTorqueSensor(LeafSystem):
    """A six-axis force/torque sensor from the reaction wrench of a weld joint.

    .. pydrake_system::

        name: ForceTorqueSensor
        input_ports:
        - reaction_forces
        output_ports:
        - wrench_S

    ``reaction_forces`` takes the plant's ``get_reaction_forces_output_port()`` (a list of
    ``SpatialForce``, one per joint).  ``wrench_S`` (6,) is ``[m; f]`` in newton-metres and
    newtons, at the origin of the sensor frame ``S`` (the child body of ``weld``), expressed
    in ``S``, plus ``bias`` and, if ``noise_std`` is not zero, Gaussian noise drawn at
    ``period_s`` from a generator seeded with ``seed`` and kept in the Context (so simulation
    is deterministic and copies of a Context reproduce it).

    Parameters
    ----------
    plant : MultibodyPlant
        Finalized.
    weld : Joint
        The weld joint whose child body is the sensor body ``S``.
    bias : (6,) float, optional
        Constant offset added to the measurement.
    noise_std : float or (6,) float, optional
        Standard deviation of the noise per component (N m, N).
    period_s : float
        Sampling period of the noise (and of nothing else: the wrench itself is read
        continuously).
    seed : int
    """

    def __init__(self, plant, weld, *, bias=None, noise_std=0.0, period_s=1e-3, seed=0):
        super().__init__()
        if weld.type_name() != "weld":
            raise SensorError(f"joint {weld.name()!r} is a {weld.type_name()} joint, not a weld")
        self._joint_index = int(weld.index())
        # Pose of the joint's child frame Jc in the sensor body frame S.
        X_SJc = weld.frame_on_child().GetFixedPoseInBodyFrame()
        self._R_SJc = X_SJc.rotation()
        self._p_SJc_S = X_SJc.translation()
        self._bias = np.zeros(6) if bias is None else np.asarray(bias, dtype=float).reshape(6)
        self._noise_std = np.broadcast_to(np.asarray(noise_std, dtype=float), (6,)).copy()
        if np.any(self._noise_std < 0) or not np.all(np.isfinite(self._noise_std)):
            raise SensorError(f"noise_std must be finite and >= 0, got {noise_std}")
        if not period_s > 0:
            raise SensorError(f"period_s must be positive, got {period_s}")
        self._reaction_port = self.DeclareAbstractInputPort(
            "reaction_forces", AbstractValue.Make([SpatialForce()])
        )
        self._noisy = bool(np.any(self._noise_std > 0))
        if self._noisy:
            # Counter-based noise (Philox keyed by the seed, counted by the draw): deterministic,
            # and no generator in the Context for Drake to deep-copy at every update.
            self._seed = int(seed)
            self._noise_index = self.DeclareDiscreteState(7)  # noise (6,), draws so far
            self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._draw_noise)
        # The wrench depends on the reaction forces (and the noise) only, not on the time: so
        # it is computed once per plant step, not at every event that advances the context.
        tickets = {self.input_port_ticket(self._reaction_port.get_index())}
        if self._noisy:
            tickets.add(self.xd_ticket())
        self._wrench_port = self.DeclareVectorOutputPort("wrench_S", 6, self._calc_wrench,
                                                         prerequisites_of_calc=tickets)

    def get_reaction_forces_input_port(self):
        return self._reaction_port

    def get_wrench_output_port(self):
        return self._wrench_port

    def _draw_noise(self, context, discrete_state):
        count = int(context.get_discrete_state(self._noise_index).get_value()[6])
        rng = np.random.Generator(np.random.Philox(key=self._seed, counter=count))
        noise = rng.standard_normal(6) * self._noise_std
        discrete_state.get_mutable_vector(self._noise_index).SetFromVector(
            np.append(noise, count + 1))

    def _calc_wrench(self, context, output: BasicVector):
        F_Jc_Jc = self._reaction_port.Eval(context)[self._joint_index]
        # The reaction is what the parent (jaw) exerts on the sensor at Jc; the measurement is
        # what the tool side transmits: its negative, moved to S and expressed in S.
        F_Jc_S = SpatialForce(self._R_SJc @ F_Jc_Jc.rotational(),
                              self._R_SJc @ F_Jc_Jc.translational())
        F_S_S = F_Jc_S.Shift(-self._p_SJc_S)
        wrench = -F_S_S.get_coeffs() + self._bias
        if self._noisy:
            wrench = wrench + context.get_discrete_state(self._noise_index).get_value()[:6]
        output.SetFromVector(wrench)


def tactile_from_wrench(wrench_S, pad_height: float, min_normal_force: float = 1e-3):
    """Intrinsic tactile sensing from one wrench: contact centroid, forces, torsion.

    Parameters
    ----------
    wrench_S : (6,) float
        ``[m; f]`` at the sensor origin, in ``S`` (N m, N): the load the pad transmits.
    pad_height : float
        Height ``h`` of the planar pad surface along ``S``'s z axis, metres.
    min_normal_force : float
        Below this ``|f_z|`` (N) there is no contact: returns ``None`` for the centroid.

    Returns
    -------
    dict with ``centroid_S`` (3,) m or None, ``normal_force`` (N, positive when the object
    pushes on the pad), ``tangential_force_S`` (2,) N, ``torsion`` (N m about the pad normal).
    """
    m, f = np.asarray(wrench_S[:3], float), np.asarray(wrench_S[3:], float)
    out = {"normal_force": float(abs(f[2])), "tangential_force_S": f[:2].copy()}
    if abs(f[2]) < min_normal_force:
        out.update(centroid_S=None, torsion=0.0)
        return out
    h = pad_height
    cx = (h * f[0] - m[1]) / f[2]
    cy = (m[0] + h * f[1]) / f[2]
    out.update(centroid_S=np.array([cx, cy, h]), torsion=float(m[2] - (cx * f[1] - cy * f[0])))
    return out


class IntrinsicTactileSensor(LeafSystem):
    """Contact centroid, normal and tangential force and torsion from a force/torque sensor.

    .. pydrake_system::

        name: IntrinsicTactileSensor
        input_ports:
        - wrench_S
        output_ports:
        - centroid_S
        - normal_force
        - tangential_force_S
        - torsion
        - in_contact

    ``centroid_S`` (3,) metres in the sensor frame (NaN when not in contact); ``normal_force``
    (1,) N; ``tangential_force_S`` (2,) N; ``torsion`` (1,) N m; ``in_contact`` (1,) 0 or 1,
    with ``|f_z| >= min_normal_force``.

    Parameters
    ----------
    pad_height : float
        Height of the pad's contact surface along the sensor's z axis, metres.
    min_normal_force : float
        Contact threshold, newtons.
    """

    def __init__(self, pad_height: float, min_normal_force: float = 0.05):
        super().__init__()
        if not np.isfinite(pad_height):
            raise SensorError(f"pad_height must be finite, got {pad_height}")
        if not min_normal_force > 0:
            raise SensorError(f"min_normal_force must be positive, got {min_normal_force}")
        self._h = float(pad_height)
        self._threshold = float(min_normal_force)
        self._wrench = self.DeclareVectorInputPort("wrench_S", 6)

        def port(name, size, fn):
            # Each output evaluates the (cheap, closed-form) tactile estimate from the input.
            return self.DeclareVectorOutputPort(
                name, size, lambda context, out: out.SetFromVector(fn(self._tactile(context))),
                prerequisites_of_calc={self.input_port_ticket(self._wrench.get_index())},
            )

        nan3 = np.full(3, np.nan)
        self.centroid_port = port(
            "centroid_S", 3, lambda t: nan3 if t["centroid_S"] is None else t["centroid_S"])
        self.normal_force_port = port("normal_force", 1, lambda t: [t["normal_force"]])
        self.tangential_force_port = port("tangential_force_S", 2,
                                          lambda t: t["tangential_force_S"])
        self.torsion_port = port("torsion", 1, lambda t: [t["torsion"]])
        self.in_contact_port = port("in_contact", 1,
                                    lambda t: [0.0 if t["centroid_S"] is None else 1.0])

    def get_wrench_input_port(self):
        return self._wrench

    def _tactile(self, context) -> dict:
        return tactile_from_wrench(self._wrench.Eval(context), self._h, self._threshold)
