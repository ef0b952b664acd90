"""The DxGrip-II station scenario: typed dataclasses that nest Drake's own config structs,
loaded from YAML (a file or one named entry of it, then texts merged over it) by
:func:`drake_dxgrip.yaml_loading.load_typed`, the loader of every scenario kind, and checked
field by field; every problem is a :class:`~drake_dxgrip.errors.ScenarioError` naming the
field.  The comment on each dataclass field is its YAML documentation; the YAML rules (units,
pose keys, the object language, merging) are in :mod:`drake_dxgrip.yaml_loading`.  The named
scenarios are in ``models/scenarios/station.yaml`` (``dxgrip simulate --scenario NAME``).

Deprecated keys, still read with a :class:`DeprecationWarning` naming the new one:
``duration_s`` (now ``duration``), ``object_rpy_deg`` (``R_FO_rpy_deg``) and
``flange_rpy_deg`` (``R_WF_rpy_deg``).
"""

# No ``from __future__ import annotations``: yaml_load_typed reads field types at run time.

from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from drake_dxgrip.errors import DxGripError, ObjectModelError, ScenarioError
from drake_dxgrip.objects import parse_object_spec
from drake_dxgrip.reconstruction import check_regularization, check_weighting
from drake_dxgrip.resources import models_path
from drake_dxgrip.systems.controllers import GraspForceParams
from drake_dxgrip.yaml_loading import load_typed, named_entries, renamed_attribute

#: Deprecated keys of the station scenario and their new names.
RENAMED_KEYS = {
    "duration_s": "duration",
    "object_rpy_deg": "R_FO_rpy_deg",
    "flange_rpy_deg": "R_WF_rpy_deg",
}


def _default_plant_config():
    # 3 ms steps: the speed/accuracy trade-off against 1 ms is benchmarks/bench_station.py's
    # table (README, "Simulating DxGrip-II in Drake").
    return MultibodyPlantConfig(
        time_step=3e-3,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        # Contact results and reaction forces are read from the current state (sensors,
        # tests), not from the previous step's samples.
        use_sampled_output_ports=False,
    )


@dataclass
class TaskSpec:
    """Knots of the jaw offset and pad angles, first-order hold between them (SI units)."""

    # Knot times, seconds (increasing).  Empty: offset 0 and pads still throughout.
    times: list[float] = field(default_factory=list)
    # Upper pad centre minus lower pad centre along the flange's x axis at each knot, metres.
    offset: list[float] = field(default_factory=list)
    # Upper and lower pad angles at each knot, radians, both about the flange's z axis (the
    # lower pad's outward normal): equal values turn the pads the same way.
    upper_pad: list[float] = field(default_factory=list)
    lower_pad: list[float] = field(default_factory=list)


@dataclass
class ForceTorqueSpec:
    """The force/torque sensors' imperfections."""

    # Noise standard deviations: force (N) and torque (N m) components.
    noise_std_force: float = 0.0
    noise_std_torque: float = 0.0
    # Bias added on top of the tare, [m; f] (N m, N).
    bias: list[float] = field(default_factory=lambda: [0.0] * 6)
    # Seed of the noise (each sensor adds its index).
    seed: int = 0


@dataclass
class ExplorationSpec:
    """Exploration and reconstruction settings (``dxgrip explore``; ignored by the station)."""

    # Contacts from "contact_results" (exact hydroelastic contact surfaces) or "tactile"
    # (intrinsic tactile sensing from the force/torque sensors).
    contacts: str = "contact_results"
    # Harmonic degree L of the fit, its regularisation ("gcv" or a number lambda >= 0 as a
    # string) and smoothness order p of D = diag((l (l + 1))^p).
    degree: int = 9
    regularization: str = "gcv"
    smoothness_order: int = 1
    # "samples" (every sample counted once, the paper's eq. 9) or "directions" (every sampled
    # coverage cell once, through its mean point): see drake_dxgrip.reconstruction.
    weighting: str = "samples"
    # The figure-eight gait (drake_dxgrip.systems.exploration_gait): contact speed on
    # the pad (m/s), largest excursion from a pad's centre (m), figure-eights per sweep.
    speed: float = 0.05
    sweep_radius: float = 0.015
    loops_per_sweep: int = 12
    # The pads' largest rate (rad/s) and change of rate (rad/s^2).
    turn_rate: float = 8.0
    turn_acceleration: float = 200.0
    # Seed of the gait's random orientations.
    seed: int = 0
    # When the gait starts and the pose estimate and sampling begin (the grasp has settled), s.
    start_time: float = 0.7


@dataclass
class StationScenario:
    """A DxGrip-II simulation: Drake's configs under their own names, then the station's."""

    # The MultibodyPlant (discrete SAP: the linkages are closed by coupler constraints).
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    # The Simulator (integration, target real-time rate, publishing).
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    # Meshcat visualization (used when a Meshcat is given).
    visualization: VisualizationConfig = field(default_factory=VisualizationConfig)
    # The object (metres): sphere:R, ellipsoid:A,B,C, cone_sphere[:R,H,ALPHA_DEG],
    # harmonics:C0,C1,... (coefficients inline), harmonics:PATH.npz or mesh:PATH.
    object: str = "sphere:0.025"
    # Object mass, kg.
    object_mass: float = 0.1
    # Edge length of the object's hydroelastic mesh (Drake's mesh_resolution_hint), metres;
    # coarser is faster (contact cost grows with the contact surface's faces; the trade-off is
    # benchmarks/bench_station.py's table).  None: a sixth of the object's bounding radius.
    object_resolution_hint: float | None = 0.006
    # The object's hydroelastic model: "rigid" (the default: only the rubber pads deform, as
    # with a plastic or metal part, and contact against a rigid surface mesh is cheaper) or
    # "compliant" (10 MPa).
    object_compliance: str = "rigid"
    # The object's orientation R_FO in the flange frame F at the start, as Drake RollPitchYaw
    # [roll, pitch, yaw] in degrees; the object starts centred between the pads.
    R_FO_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # The flange's orientation R_WF in the world (RollPitchYaw, degrees; the flange sits at the
    # world origin).  [90, 0, 0] turns the jaw normals horizontal, so that friction, not the
    # lower pad, holds the object up.
    R_WF_rpy_deg: list[float] = field(default_factory=lambda: [90.0, 0.0, 0.0])
    # Grasp-force regulation (guarded closing, then the grasp force).
    grasp: GraspForceParams = field(default_factory=GraspForceParams)
    # Jaw offset and pad-angle knots.
    task: TaskSpec = field(default_factory=TaskSpec)
    # Force/torque sensor noise and bias.
    ft_sensor: ForceTorqueSpec = field(default_factory=ForceTorqueSpec)
    # Simulated time, seconds.
    duration: float = 2.0
    # Exploration and reconstruction (dxgrip explore).
    exploration: ExplorationSpec = field(default_factory=ExplorationSpec)

    # Deprecated attribute names (the loader renames the YAML keys).
    duration_s = renamed_attribute("StationScenario", "duration_s", "duration")
    object_rpy_deg = renamed_attribute("StationScenario", "object_rpy_deg", "R_FO_rpy_deg")
    flange_rpy_deg = renamed_attribute("StationScenario", "flange_rpy_deg", "R_WF_rpy_deg")


def load_station_scenario(filename=None, *, name=None, text=None) -> StationScenario:
    """Load and check a :class:`StationScenario`.

    Parameters
    ----------
    filename : str or Path, optional
        A YAML file; without one the layers merge over ``StationScenario()``.
    name : str, optional
        Read the scenario from this top-level key of the file (a file of named scenarios).
    text : str or sequence of (str or (str, str)), optional
        YAML texts merged over it in order, as Drake's hardware_sim does; an item
        ``(name, text)`` is called ``name`` in messages.

    Returns
    -------
    StationScenario

    Raises
    ------
    ScenarioError
        Unreadable files, invalid YAML, unknown keys, wrong types, impossible values; the
        message names the field.

    Warns
    -----
    DeprecationWarning
        For a deprecated key (see the module docstring), naming the new one.
    """
    if filename is None and name is not None:
        raise ScenarioError(f"scenario name {name!r} needs a scenario file")
    scenario = load_typed(StationScenario, filename=filename, child_name=name, texts=text,
                          renamed_keys=RENAMED_KEYS)
    validate_station_scenario(scenario)
    return scenario


def named_station_scenarios() -> list:
    """Names of the scenarios in ``models/scenarios/station.yaml``."""
    return named_entries(models_path("scenarios", "station.yaml"))


def load_named_station_scenario(name: str, text=None) -> StationScenario:
    """A scenario of ``models/scenarios/station.yaml`` by name, with ``text`` merged over it."""
    names = named_station_scenarios()
    if name not in names:
        raise ScenarioError(f"no station scenario named {name!r}; the named ones are {names}")
    return load_station_scenario(models_path("scenarios", "station.yaml"), name=name, text=text)


def validate_station_scenario(s: StationScenario) -> None:
    """Check every field of ``s``; a :class:`ScenarioError` names the first that is wrong."""
    try:
        parse_object_spec(s.object)
    except ObjectModelError as exc:
        raise ScenarioError(f"scenario field 'object': {exc}") from exc
    if s.object_compliance not in ("compliant", "rigid"):
        raise ScenarioError(f"scenario field 'object_compliance' must be 'compliant' or "
                            f"'rigid', got {s.object_compliance!r}")
    if not s.object_mass > 0:
        raise ScenarioError(f"scenario field 'object_mass' must be positive kg, got "
                            f"{s.object_mass}")
    if not s.duration > 0:
        raise ScenarioError(f"scenario field 'duration' must be a positive number of seconds, "
                            f"got {s.duration}")
    for key in ("R_FO_rpy_deg", "R_WF_rpy_deg"):
        angles = getattr(s, key)
        if len(angles) != 3 or not all(np.isfinite(angles)):
            raise ScenarioError(f"scenario field '{key}' needs 3 finite angles [roll, pitch, "
                                f"yaw] in degrees, got {angles}")
    t = s.task
    n = len(t.times)
    for key in ("offset", "upper_pad", "lower_pad"):
        values = getattr(t, key)
        if values and len(values) != n:
            raise ScenarioError(f"scenario field 'task.{key}' has {len(values)} knots but "
                                f"'task.times' has {n}")
    if n and np.any(np.diff(t.times) <= 0):
        raise ScenarioError(f"scenario field 'task.times' must increase, got {t.times}")
    if len(s.ft_sensor.bias) != 6:
        raise ScenarioError(f"scenario field 'ft_sensor.bias' needs 6 numbers, got "
                            f"{s.ft_sensor.bias}")
    e = s.exploration
    if e.contacts not in ("contact_results", "tactile"):
        raise ScenarioError(f"scenario field 'exploration.contacts' must be 'contact_results' "
                            f"or 'tactile', got {e.contacts!r}")
    try:
        check_regularization(e.regularization)
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'exploration.regularization': {exc}") from exc
    try:
        check_weighting(e.weighting)
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'exploration.weighting': {exc}") from exc
    if not (e.speed > 0 and e.sweep_radius > 0 and e.loops_per_sweep >= 1
            and e.start_time >= 0 and e.degree >= 0 and e.turn_rate > 0
            and e.turn_acceleration > 0):
        raise ScenarioError(f"scenario field 'exploration' needs speed, sweep_radius, "
                            f"turn_rate, turn_acceleration > 0, loops_per_sweep >= 1, "
                            f"start_time >= 0, degree >= 0; got {e}")
    try:
        s.grasp.validate()
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'grasp': {exc}") from exc


