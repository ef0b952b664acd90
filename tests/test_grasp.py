"""Every station run grasps or fails loudly (issue 11, section 1): the jaws start at the
object's extent along the pad normal, objects that do not fit or would start inside a pad are
refused before simulating, a grasp that never forms is an error naming the object's width and
the jaw opening, and ``dxgrip simulate`` with no arguments holds its object."""

import json
import re

import numpy as np
import pytest

from drake_dxgrip import runs
from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.scenario import (
    grasp_start,
    load_named_station_scenario,
    load_station_scenario,
    named_station_scenarios,
    object_extent,
    widest_separation,
)
from drake_dxgrip.station import MakeDxGripStation, station_plant
from drake_dxgrip.systems.controllers import HOLDING

#: Spheres of 12, 21 and 35 mm radius and an elongated ellipsoid (issue 11).
OBJECTS = ("sphere:0.012", "sphere:0.021", "sphere:0.035", "ellipsoid:0.035,0.02,0.015")
#: The named scenarios that grasp (mode C's, with a conveyor, do not: tests/test_mode_c.py).
GRASP_SCENARIOS = [name for name in named_station_scenarios()
                   if load_named_station_scenario(name).conveyor is None]

#: How far (m) a grasped object may be from where it started after a short run: a free object
#: with the jaw normals horizontal slides 2-5 mm down the pads before the squeeze holds it
#: (measured: 5.3 mm for the 12 mm sphere, the worst); unheld it falls 1.8 m in 0.6 s.
HELD_WITHIN = 6e-3


def short(name, obj, duration=0.6):
    """The named scenario with ``obj``, run for ``duration`` s: long enough to grasp, short
    enough that no task knot (the first at 0.6 s) has moved the object yet."""
    return load_named_station_scenario(name, text=f"{{object: '{obj}', duration: {duration}}}")


def moved(result) -> float:
    return float(np.linalg.norm(result.final_poses["object"].translation()
                                - result.initial_poses["object"].translation()))


def test_the_start_separation_follows_the_object():
    """Automatic: the object's extent along the pad normal at R_FO_rpy_deg (support function
    or mesh), the object between the pads with equal gaps."""
    s = load_station_scenario(text="object: 'ellipsoid:0.035,0.02,0.015'")
    assert s.grasp.initial_separation is None
    start = grasp_start(s)
    assert start.automatic and start.width == pytest.approx(0.030)  # 2 c along z_O = z_F
    assert start.separation == pytest.approx(start.width + s.grasp.start_clearance)
    # Turned 90 deg about x_F the pad normal meets the b axis; tilted, the support function.
    s.R_FO_rpy_deg = [90.0, 0.0, 0.0]
    assert grasp_start(s).width == pytest.approx(0.040)
    s.R_FO_rpy_deg = [30.0, 0.0, 0.0]
    c30, s30 = np.cos(np.radians(30)), np.sin(np.radians(30))
    assert grasp_start(s).width == pytest.approx(2 * np.hypot(0.02 * s30, 0.015 * c30))
    # The cone (a mesh) lying on its side is 2 R wide; tilted 45 deg its extent is uneven
    # about O (cap above, a generator below), and O starts off the middle to even the gaps.
    above, below = object_extent("cone_sphere", [0, 45, 0], 0.006)
    assert above == pytest.approx(0.025, abs=0.3e-3)  # the cap (mesh vertices: 0.2 mm sag)
    assert below == pytest.approx(0.025 * np.sin(np.radians(45)), abs=1e-6)  # the generator
    s = load_station_scenario(text="{object: cone_sphere, R_FO_rpy_deg: [0, 45, 0]}")
    start = grasp_start(s)
    assert start.offset_z == pytest.approx(0.5 * (below - above))
    diagram = MakeDxGripStation(s)
    plant = station_plant(diagram)
    context = plant.CreateDefaultContext()
    X_WO = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("object"))
    z = {side: plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(f"{side}_pad"))
         .translation() for side in ("upper", "lower")}
    X_WF_z = (z["upper"] - z["lower"]) / np.linalg.norm(z["upper"] - z["lower"])
    gap_up = (z["upper"] - X_WO.translation()) @ X_WF_z - above
    gap_down = (X_WO.translation() - z["lower"]) @ X_WF_z - below
    assert gap_up == pytest.approx(gap_down, abs=1e-9)
    assert gap_up == pytest.approx(0.5 * s.grasp.start_clearance, abs=1e-6)


def test_an_object_that_does_not_fit_the_jaws_is_refused_before_simulating():
    assert widest_separation(0.0) == pytest.approx(0.0966, abs=1e-4)
    s = load_named_station_scenario("hold_sphere", text="object: 'sphere:0.05'")
    with pytest.raises(ScenarioError, match=r"the object sphere:0.05 is 100.0 mm wide along the "
                                            r"pad normal .*the jaws open to at most 96.6 mm"):
        runs.simulate(s)
    # The controller's max_separation is a limit too.
    s = load_named_station_scenario("hold_sphere", text="grasp: {max_separation: 0.045}")
    with pytest.raises(ScenarioError, match=r"50.0 mm wide .*at most 45.0 mm "
                                            r"\(grasp.max_separation\)"):
        MakeDxGripStation(s)


def test_an_object_that_would_start_inside_a_pad_is_refused():
    s = load_named_station_scenario("hold_sphere", text="grasp: {initial_separation: 0.048}")
    with pytest.raises(ScenarioError, match=r"50.0 mm wide .* wider than "
                                            r"grasp.initial_separation 48.0 mm: it would start "
                                            r"1.00 mm inside each pad"):
        MakeDxGripStation(s)


def test_a_grasp_that_cannot_form_is_refused_before_simulating():
    s = load_named_station_scenario("hold_sphere", text="grasp: {min_separation: 0.06}")
    with pytest.raises(ScenarioError, match=r"'grasp.min_separation': 60.0 mm is not below the "
                                            r"object's width, 50.0 mm"):
        runs.simulate(s)
    s = load_named_station_scenario("hold_sphere", text="grasp: {initial_separation: 0.08}")
    with pytest.raises(ScenarioError, match=r"80.0 mm \(grasp.initial_separation\), 30.0 mm "
                                            r"wider than the object .* after 0.60 s, later than "
                                            r"grasp.establish_time_limit 0.5 s"):
        runs.simulate(s)


def test_a_grasp_that_never_forms_stops_the_run_and_says_why():
    """Jaws 20 mm wider than the sphere, normals horizontal: closing at 5 cm/s they would
    meet it after 0.4 s, but it has fallen 0.8 m by then."""
    s = load_named_station_scenario("hold_sphere", text="grasp: {initial_separation: 0.07}")
    result = runs.simulate(s)
    assert result.grasp_established_at is None
    assert result.sim_time == pytest.approx(s.grasp.establish_time_limit, abs=5e-3)  # stopped
    assert result.grasp_failure.startswith("the grasp was not established (t = 0.50")
    # Closed for 0.5 s at 5 cm/s: 25 mm (to a 3 ms step of 0.15 mm).
    assert re.search(r"the object \(sphere:0.025\) is 50.0 mm wide along the pad normal, the "
                     r"jaws opened to 70.0 mm and closed to 4(4.[89]|5.0) mm$",
                     result.grasp_failure), result.grasp_failure
    assert moved(result) > 0.5


def test_a_run_that_ends_before_the_grasp_is_established_is_an_error():
    result = runs.simulate(load_station_scenario(text="duration: 0.01"))
    assert result.grasp_established_at is None
    assert result.grasp_failure.startswith(
        "the grasp was not established by the end of the run (t = 0.010 s): the squeeze did "
        "not reach 1 N; the object (sphere:0.025) is 50.0 mm wide along the pad normal")


def test_pads_that_close_on_each_other_are_no_grasp():
    """The object falls out before the jaws arrive; allowed to close past each other
    (min_separation < 0) and given the time, the pads squeeze each other with the grasp force,
    which the force sensors cannot tell from an object: the contacts can."""
    s = load_named_station_scenario("hold_sphere", text=(
        "{duration: 2.0, grasp: {initial_separation: 0.07, min_separation: -0.005, "
        "establish_time_limit: 3.0}}"))
    result = runs.simulate(s)
    assert result.grasp_established_at is None and result.sim_time < 1.5  # stopped there
    assert "the pads closed on each other without the object between them" in \
        result.grasp_failure


def test_simulate_with_no_arguments_holds_its_object(dxgrip):
    rc, out, err = dxgrip("simulate", "--duration", "0.6", "--json", "--quiet")
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["scenario"] == "Defaults" and summary["grasp_mode"] == HOLDING
    assert 0.0 < summary["grasp_established_at_s"] < 0.05
    assert summary["grasp_lost_at_s"] is None and summary["grasp_failure"] is None
    assert summary["object_width_m"] == pytest.approx(0.05)
    assert summary["initial_separation_m"] == pytest.approx(0.05)  # touching, no clearance
    assert summary["grasp_force_n"] == pytest.approx(5.0, rel=0.1)
    start = np.array(summary["poses"]["object"]["initial"])[:3, 3]
    end = np.array(summary["poses"]["object"]["final"])[:3, 3]
    assert np.linalg.norm(end - start) < HELD_WITHIN


def test_simulate_exits_1_with_one_line_for_a_grasp_that_never_forms(dxgrip):
    rc, out, err = dxgrip("simulate", "--scenario", "hold_sphere", "--json", "--quiet",
                          "--scenario-text", "grasp: {initial_separation: 0.07}")
    assert rc == 1
    summary = json.loads(out)
    assert summary["grasp_established_at_s"] is None and summary["grasp_mode"] == 3.0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dxgrip simulate: the grasp was not "
                                                   "established")
    assert "50.0 mm wide along the pad normal, the jaws opened to 70.0 mm" in lines[0]
    # Refused before the work: exit 2, one line.
    rc, out, err = dxgrip("simulate", "--object", "sphere:0.05", "--quiet")
    assert rc == 2 and out == ""
    assert err.strip() == ("dxgrip simulate: ScenarioError: the object sphere:0.05 is 100.0 mm "
                           "wide along the pad normal at R_FO_rpy_deg [0.0, 0.0, 0.0]; the jaws "
                           "open to at most 96.6 mm (the linkage at the start offset 0.0 mm): it "
                           "does not fit between the jaws")


def test_simulate_exits_1_for_a_lost_grasp(dxgrip):
    """A 1 N grasp on a 1 kg sphere held by friction alone: established, then it slips out
    (measured: established at 18 ms, lost at 0.13 s; the squeeze needed is about mg / (2 mu),
    some 5-6 N)."""
    rc, out, err = dxgrip("simulate", "--scenario", "hold_sphere", "--json", "--quiet",
                          "--duration", "0.5", "--scenario-text",
                          "{object_mass: 1.0, grasp: {grasp_force: 1.0}}")
    summary = json.loads(out)
    assert 0.0 < summary["grasp_established_at_s"] < summary["grasp_lost_at_s"] < 0.5
    assert summary["sim_time_s"] == pytest.approx(0.5)  # a lost grasp does not stop simulate
    assert rc == 1
    assert err.strip() == (f"dxgrip simulate: the grasp was lost at t = "
                           f"{summary['grasp_lost_at_s']:.3f} s (established at "
                           f"{summary['grasp_established_at_s']:.3f} s): the squeeze stayed "
                           f"below 0.5 N for grasp.loss_duration 0.05 s; the object is no "
                           f"longer held")
    assert summary["grasp_lost_reason"].startswith("the squeeze stayed below 0.5 N")


def test_explore_exits_1_for_a_grasp_that_never_forms(dxgrip):
    rc, out, err = dxgrip("explore", "--duration", "1.0", "--json", "--quiet",
                          "--scenario-text", "{grasp: {initial_separation: 0.06}, "
                          "R_WF_rpy_deg: [90, 0, 0]}")
    summary = json.loads(out)
    assert rc == 1
    assert summary["grasp_established_at_s"] is None and summary["samples"] == 0
    assert summary["duration_s"] == pytest.approx(0.5, abs=5e-3)  # stopped at the failure
    assert "dxgrip explore: the grasp was not established" in err
    assert "44.0 mm wide along the pad normal, the jaws opened to 60.0 mm" in err


@pytest.mark.slow
@pytest.mark.parametrize("obj", OBJECTS)
@pytest.mark.parametrize("name", GRASP_SCENARIOS)
def test_every_named_scenario_grasps_every_object_that_fits(name, obj):
    """Each named scenario with each object: grasped (established, held, near its start) or
    refused before simulating with the message naming the widths."""
    scenario = short(name, obj)
    try:
        start = grasp_start(scenario)
    except ScenarioError as exc:
        assert "does not fit between the jaws" in str(exc)
        with pytest.raises(ScenarioError, match="does not fit between the jaws"):
            runs.simulate(scenario)
        return
    assert start.automatic and start.gap >= 0.0
    result = runs.simulate(scenario)
    assert result.grasp_failure == "", result.grasp_failure
    assert result.grasp_established_at is not None and result.grasp_established_at < 0.1
    assert result.grasp_lost_at is None and result.grasp_mode == HOLDING
    assert moved(result) < HELD_WITHIN, f"{moved(result) * 1e3:.2f} mm"
