# Named DxGrip-II station scenarios (drake_dxgrip.scenario.StationScenario; every field is
# documented there, the YAML rules in drake_dxgrip.yaml_loading).
#
#   dxgrip simulate --scenario NAME      (dxgrip explore --scenario NAME)
#
# Without --scenario, `dxgrip simulate` simulates StationScenario() (every field at its
# default) and `dxgrip explore` the entry `explore`.  The test scenarios (Defaults,
# OneOfEverything) are in tests/scenarios.yaml.
#
# None of them sets grasp.initial_separation: the jaws start at the object's extent along the
# pad normal plus grasp.start_clearance (0 by default: the pads start touching it, without
# force), so each works with any --object that fits between the jaws (up to 96 mm wide).

# Hold a 5 cm sphere up by friction, the jaw normals horizontal (the paper's mode A).
# Close on a 5 cm, 0.1 kg sphere with the jaw normals horizontal and hold it up by friction:
# it slides about 3 mm down the pads before the squeeze holds it (20 ms).
hold_sphere:
  object: sphere:0.025
  object_mass: 0.1
  grasp: {grasp_force: 5.0}
  duration: 5.0

# Roll a 5 cm sphere between the pads by shifting one jaw 20 mm along the other.
# Close, then translate the jaws relative to each other by 20 mm, pads not turning: the
# sphere rolls between the pads by d / (2 r) = 0.4 rad.
roll_sphere:
  object: sphere:0.025
  grasp: {grasp_force: 5.0}
  task: {times: [0.6, 1.6], offset: [0.0, 0.02]}
  duration: 2.0

# Turn a grasped ellipsoid with the pads: both the same way, then in opposite directions.
# Close on an ellipsoid, then turn the pads by equal angles (pad angles are about the
# flange's z axis: the whole grasp turns about the pad axis) and then by opposite angles
# (the object keeps turning with the soft-finger lower pad while the upper one slips).
spin_ellipsoid:
  object: ellipsoid:0.03,0.025,0.022
  grasp: {grasp_force: 5.0}
  task:
    times: [0.6, 1.2, 1.8]
    upper_pad: [0.0, 0.5, 0.8]
    lower_pad: [0.0, 0.5, 0.2]
  duration: 2.0

# The Fig. 16 cone with sphere moved by a task given as knots of jaw offset and pad angles.
task_knots:
  object: cone_sphere
  R_FO_rpy_deg: [90, 0, 0]
  grasp: {grasp_force: 5.0}
  task:
    times: [0.6, 1.0, 1.4, 1.8]
    offset: [0.0, 0.008, 0.008, 0.0]
    upper_pad: [0.0, 0.0, 0.3, 0.3]
    lower_pad: [0.0, 0.0, -0.3, -0.3]
  duration: 2.0

# Explore an ellipsoid by rolling it and fit its shape (contacts from Drake's contact results).
# Explore an unknown object by rolling it between the pads (dxgrip explore): the jaw normals
# vertical (the object rests on the lower pad while the jaws close: closing on a free object
# with horizontal normals lets it slide some 3 mm first), guarded closing, then the
# figure-eight gait of drake_dxgrip.systems.exploration_gait for 20 s.  Contacts from the
# exact contact results (the hydroelastic contact surfaces).  The grasp's admittance is 10x the default so
# that the jaws follow the ellipsoid's changing width (about 3 cm/s while rolling; at 2.5x the
# squeeze fell to zero and the grasp was lost after 11 s).
explore:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  duration: 20.0
  # The sensors and the reconstructor read the contact results and reaction forces of the
  # plant's last step (the reconstructor then runs a step behind, on the state they belong
  # to) instead of recomputing them from the new state: 15-20 % less wall time, the same
  # reconstruction (bench_exploration.py --speed; README, "Exploring an object").
  plant_config: {use_sampled_output_ports: true}
  exploration:
    contacts: contact_results
    # Degree 4 and a fixed lambda: on these dense, strongly correlated samples GCV picks lambda
    # at its lower bound, and the fit, exact where the samples are, runs wild where they are
    # not (bench_exploration.py, and the sweep in the issue's notes).
    degree: 4
    regularization: "1e-6"
    # Every sampled direction counts once: rolling samples some directions far more densely
    # than others (where the sweeps turn and cross), and those would otherwise dominate.
    weighting: directions
    speed: 0.04
    sweep_radius: 0.017
    # The reconstructor updates at every fourth plant step, the pose estimate propagated by
    # the pads' average motion over the four, and samples the surface at every second update
    # (every 8 steps; every update from tactile sensing, whose samples are noisy and cheap).
    # Against estimating at every step and sampling every 4: 0.61 % against 0.63 % after 20 s
    # and 0.66 of the bare station's speed against 0.49 (bench_exploration.py [--speed];
    # README, "Exploring an object").
    update_steps: 4
    sample_steps: 2

# Explore the ellipsoid with intrinsic tactile sensing: contacts from noisy F/T sensors.
# The same with intrinsic tactile sensing: the contacts from the force/torque sensors'
# wrenches, the sensors with noise of 1 % of full scale (full scale taken as 20 N and
# 0.2 N m, a Nano17-class sensor: 0.2 N and 0.002 N m standard deviations).
explore_tactile:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  ft_sensor: {noise_std_force: 0.2, noise_std_torque: 0.002, seed: 0}
  duration: 20.0
  plant_config: {use_sampled_output_ports: true}   # as in explore
  # The tactile points' estimate drifts along the line between the contacts (0.4 mm in 10 s,
  # one contact's samples in and the other's out): the reconstructor corrects its origin
  # towards the surface sampled so far (ShapeReconstructor; README, "Exploring an object").
  exploration: {contacts: tactile, degree: 4, regularization: "1e-6", weighting: directions,
                speed: 0.04, sweep_radius: 0.017, update_steps: 4,   # as in explore
                centre_correction: 0.05}

# Explore the ellipsoid by rolls planned on what is known so far, in 10 s instead of 20.
# The planned gait (drake_dxgrip.planned_exploration): every roll chosen from the pose
# estimate and the posterior of the samples so far, a straight roll of the lower contact
# within 12 mm of the lower pad's centre, mapped onto the jaws and timed
# (benchmarks/bench_exploration.py --planned).
explore_planned:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  duration: 10.0
  plant_config: {use_sampled_output_ports: true}   # as in explore
  exploration: {contacts: contact_results, degree: 4, regularization: "1e-6",
                weighting: directions, speed: 0.04, update_steps: 4, sample_steps: 2, gait: planned}

# The same with intrinsic tactile sensing, the sensors' noise as in explore_tactile.
explore_planned_tactile:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  ft_sensor: {noise_std_force: 0.2, noise_std_torque: 0.002, seed: 0}   # as in explore_tactile
  duration: 10.0
  plant_config: {use_sampled_output_ports: true}
  exploration: {contacts: tactile, degree: 4, regularization: "1e-6", weighting: directions,
                speed: 0.04, update_steps: 4, gait: planned, centre_correction: 0.05}

# Explore the ellipsoid by figure-eights directed at what is least known, in 10 s.  The
# figure-eight gait of explore, every figure-eight's orientation chosen from the pose
# estimate and the posterior of the samples so far (drake_dxgrip.planned_exploration.
# SweepPlanner; benchmarks/bench_exploration.py --planned).
explore_directed:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  duration: 10.0
  plant_config: {use_sampled_output_ports: true}   # as in explore
  exploration: {contacts: contact_results, degree: 4, regularization: "1e-6",
                weighting: directions, speed: 0.04, sweep_radius: 0.017, update_steps: 4,
                sample_steps: 2, gait: directed}   # as in explore

# The same with intrinsic tactile sensing, the sensors' noise as in explore_tactile.
explore_directed_tactile:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  ft_sensor: {noise_std_force: 0.2, noise_std_torque: 0.002, seed: 0}   # as in explore_tactile
  duration: 10.0
  plant_config: {use_sampled_output_ports: true}
  exploration: {contacts: tactile, degree: 4, regularization: "1e-6", weighting: directions,
                speed: 0.04, sweep_radius: 0.017, update_steps: 4, gait: directed,
                centre_correction: 0.05}

# The paper's Fig. 16 object (a hemisphere on a 45 deg cone) explored like the ellipsoid.  Its
# reconstruction misses issue 5's targets (6.5-9 % rms radial error after 20 s): see
# benchmarks/bench_exploration.py and drake_dxgrip/systems/exploration_gait.py (lying on a
# generator it can only precess, within the jaws' reach; its conical side has no curvature,
# hence no holonomy; on its apex the soft-finger model fails and the pose estimate drifts),
# which leave about half its azimuths unexplored.
explore_cone:
  object: cone_sphere
  R_FO_rpy_deg: [90, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  duration: 20.0
  plant_config: {use_sampled_output_ports: true}   # as in explore
  exploration: {contacts: contact_results, degree: 4, regularization: "1e-6",
                weighting: directions, speed: 0.04, sweep_radius: 0.017, update_steps: 4, sample_steps: 2}

# Roll the ellipsoid onto its side and turn it 30 deg on the pad (dxgrip execute, mode D).
# A rolling manoeuvre planned on the gripper and executed open loop (drake_dxgrip.execution):
# the jaw normals vertical, the grasp settles for 0.8 s, the goal R_GO = rpy (90, 0, 30) deg
# with the contact back at the lower pad's centre; the 30 deg about the pad normal is a turn
# of the lower pad (no rolling), the 90 deg roll takes loops within the 18 mm pad (about
# 0.8 m of rolling).  Open loop it misses by tens of degrees: README, "Plans executed by
# DxGrip-II".
execute:
  object: ellipsoid:0.03,0.025,0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  duration: 60.0
  execution:
    goal_rpy_deg: [90, 0, 30]
    goal_contact: [0.0, 0.0]

# Turn a 44 mm sphere by 120 deg about a horizontal axis (dxgrip execute).
# The same manoeuvre on a sphere (radius 22 mm, 0.1 kg): R_GO = rpy (120, 0, 0) deg, contact
# back at the pad's centre.
execute_sphere:
  object: sphere:0.022
  R_FO_rpy_deg: [0, 0, 0]
  R_WF_rpy_deg: [0, 0, 0]
  grasp: {grasp_force: 5.0, admittance: 0.02}
  duration: 60.0
  execution:
    goal_rpy_deg: [120, 0, 0]
    goal_contact: [0.0, 0.0]
    # The plan as one nonlinear program (drake_dxgrip.planners.transcription, spheres only):
    # 60 even steps (chords and arcs of the disk), which the gripper executes in about two
    # thirds of the time the direct planner's polylines take (bench_execute.py --spheres).  Corrections (closed loop)
    # keep the direct planner (execution.closed_loop.planner).
    planner: {method: transcription, time_limit: 120.0}

# Move a flat part on a conveyor with the pads' rims, no grasp (paper mode C, Fig. 11).  The
# gripper points down at a 40 x 30 x 5 mm part; the belt's lift presses it on both rims with
# 4 N, and the pads move it in the plane (drake_dxgrip.rim_rolling): equal turns translate it
# along the rims' direction (0.3 rad: about 6 mm), opposite turns spin it about the point
# between the contacts (+-0.3 rad: about 21 deg), and the upper pad alone swings it about the
# lower contact.  Steps of 1 ms: at 3 ms the 20 g part bounces off the rims and the belt.
mode_c:
  plant_config: {time_step: 0.001}
  R_WF_rpy_deg: [0, 90, 0]
  conveyor:
    part: box:0.040,0.030,0.005
    part_mass: 0.02
    separation: 0.026
    press_force: 4.0
    press_time: 0.4
  task:
    times: [0.6, 1.6, 2.6, 3.6]
    upper_pad: [0.0, 0.3, 0.6, 0.2]
    lower_pad: [0.0, 0.3, 0.0, 0.0]
  duration: 4.0
