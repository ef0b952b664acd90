"""Runs of the station (drake_dxgrip.runs): the simulator as the scenario configures it, a
held sphere, and the exploration targets of issue 5 against the true ellipsoid."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import ExtractSimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, Integrator

from drake_dxgrip import runs
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.reconstruction import fit_spherical_harmonics
from drake_dxgrip.reconstruction.evaluation import evaluate_reconstruction
from drake_dxgrip.scenario import StationScenario, load_named_station_scenario
from drake_dxgrip.systems.shape_reconstructor import SampleRecorder


class InitializationCounter(LeafSystem):
    """Counts its initialization events (a simulator runs them once, in Initialize())."""

    def __init__(self):
        super().__init__()
        self.count = 0
        self.DeclareInitializationPublishEvent(self._count)

    def _count(self, context):
        self.count += 1


def test_make_simulator_applies_the_scenarios_simulator_config():
    """Every field of ``simulator_config`` set away from Drake's defaults reads back from the
    simulator, on a small diagram with a continuous state (so the integrator is used)."""
    scenario = StationScenario()
    config = scenario.simulator_config
    config.integration_scheme = "runge_kutta2"
    config.max_step_size = 0.002
    config.use_error_control = False
    config.start_time = 0.25
    config.target_realtime_rate = 2.5
    config.publish_every_time_step = True
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([1.0]))
    integrator = builder.AddSystem(Integrator(1))
    builder.Connect(source.get_output_port(), integrator.get_input_port())
    counter = builder.AddSystem(InitializationCounter())
    diagram = builder.Build()
    names = ("integration_scheme", "max_step_size", "use_error_control", "target_realtime_rate",
             "publish_every_time_step")
    # Drake's defaults differ from every value set above, so reading them back is a test.
    default = ExtractSimulatorConfig(runs.make_simulator(diagram, StationScenario()))
    for name in names:
        assert getattr(default, name) != getattr(config, name), name
    for context in (None, diagram.CreateDefaultContext()):
        counter.count = 0
        simulator = runs.make_simulator(diagram, scenario, context)
        if context is not None:
            assert simulator.get_context() is context
        got = ExtractSimulatorConfig(simulator)
        for name in names:
            assert getattr(got, name) == getattr(config, name), name
        assert simulator.get_target_realtime_rate() == 2.5
        assert type(simulator.get_integrator()).__name__ == "RungeKutta2Integrator"
        assert simulator.get_context().get_time() == 0.25  # start_time
        assert counter.count == 1  # initialised


def test_simulate_holds_the_sphere():
    """``hold_sphere``: the pads close on the sphere, which drops 7 mm until they catch it
    (about 40 ms) and then stays put; unheld it would fall g t^2 / 2 = 0.44 m in 0.3 s."""
    held = {}
    for duration in (0.3, 0.6):
        scenario = load_named_station_scenario("hold_sphere", text=f"{{duration: {duration}}}")
        result = runs.simulate(scenario)
        assert result.sim_time == pytest.approx(duration)
        assert result.grasp_lost_at is None and result.grasp_mode == 1.0  # holding
        assert set(result.final_poses) == set(runs.REPORTED_BODIES)
        start = result.initial_poses["object"].translation()
        held[duration] = result.final_poses["object"].translation()
        assert np.linalg.norm(held[duration] - start) < 10e-3, held[duration] - start
    # Held: between 0.3 s and 0.6 s the sphere moves 20 um (it creeps as the force settles).
    assert np.linalg.norm(held[0.6] - held[0.3]) < 0.1e-3, held[0.6] - held[0.3]


@pytest.mark.slow
@pytest.mark.parametrize("name, target", [("explore", 0.01), ("explore_tactile", 0.02)])
def test_twenty_seconds_of_exploration_reconstruct_the_ellipsoid(name, target):
    """Issue 5's targets: the ellipsoid reconstructed to 1 % rms radial error (relative to its
    mean radius) from exact contact results after 20 s of exploration, to 2 % from tactile
    sensing with 1 % of full-scale noise; checked against the closed-form ellipsoid along
    2000 rays, with the frames aligned through the true initial pose only."""
    scenario = load_named_station_scenario(name)
    assert scenario.duration == 20.0 and scenario.object.startswith("ellipsoid")
    result = runs.run_exploration(scenario)
    assert result.grasp_lost_at is None
    assert result.fit is not None, result.fit_error
    assert result.accuracy["rms_radial_error_rel"] < target, result.summary()
    assert result.accuracy["hausdorff"] < 1.5e-3
    # The tactile estimate's centre random-walks with the sensors' noise: 0.5-1.4 mm in 20 s
    # for different noise draws, against 0.1-0.3 mm from exact contacts.
    assert result.drift_position < (1e-3 if name == "explore" else 2.5e-3)
    assert result.drift_angle < np.radians(6.0)
    # The same samples placed by the true pose: the coverage alone meets the target too.
    assert result.true_pose_error is not None and result.true_pose_error < target


class _Entries:
    """What :func:`runs.true_pose_error` reads of an estimate log."""

    def __init__(self):
        self.entries = []


def test_the_true_pose_error_places_the_samples_by_the_true_pose():
    """A 20 mm sphere rolled about turning axes, sampled in pairs of antipodal contacts, with
    an estimate that drifts to 3 mm and 30 deg: the samples in E fit badly, but placed by the
    true pose they are exactly the sphere (closed form: its radius in every direction), and a
    sampling the log missed gives None instead of a misplaced figure."""
    scenario = load_named_station_scenario("explore", "{object: 'sphere:0.02'}")
    radius = 0.02
    directions = fibonacci_directions(400)
    X_OE = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [1e-3, -2e-3, 0.5e-3])
    recorder, log, poses = SampleRecorder(), _Entries(), {}
    count = 0
    for k, u in enumerate(directions[:200]):
        t = 0.01 * k
        s = k / 199
        X_WO = RigidTransform(RollPitchYaw(2.0 * s, np.sin(3 * s), 0.5 * s),
                              [0.1 + 0.02 * s, 0.01 * np.sin(5 * s), 0.0])
        X_drift = RigidTransform(RollPitchYaw(np.radians(30) * s, 0.0, np.radians(10) * s),
                                 [3e-3 * s, 0.0, -1e-3 * s])
        X_WE = X_WO @ X_OE @ X_drift
        p_W = np.array([X_WO @ (radius * u), X_WO @ (-radius * u)])
        recorder.add(np.array([X_WE.inverse() @ p for p in p_W]))
        count += 2
        log.entries.append((count, t, X_WE))
        poses[round(t, 9)] = X_WO
    drifted = fit_spherical_harmonics(recorder.points_E, 4, 1e-6, 1, weighting="directions")
    assert evaluate_reconstruction(drifted, X_OE, scenario.object)["rms_radial_error_rel"] > 0.02
    error = runs.true_pose_error(scenario, recorder, log, poses, X_OE)
    assert error is not None and error < 1e-5, error  # 1.7e-6: the ray exits' tolerance
    log.entries.pop(57)  # a sampling not seen: the samples cannot be placed
    assert runs.true_pose_error(scenario, recorder, log, poses, X_OE) is None
