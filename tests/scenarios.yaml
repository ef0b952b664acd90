# Test scenarios of the DxGrip-II station (drake_dxgrip.scenario.StationScenario), kept with the
# tests as Drake's hardware_sim keeps its own; tests/test_scenario.py loads and simulates each
# briefly.

# Every field at its default.
Defaults: {}

# Every field of the schema set to a value other than its default (recursively into the
# project's dataclasses; several fields of each of Drake's config structs), to keep the schema
# and the loader honest: test_scenario.py fails for a new field that has no example here.
OneOfEverything:
  plant_config:
    time_step: 0.001
    penetration_allowance: 0.002
    stiction_tolerance: 0.0002
    discrete_contact_approximation: similar
    sap_near_rigid_threshold: 0.5
    contact_model: hydroelastic_with_fallback
    use_sampled_output_ports: false
  simulator_config:
    integration_scheme: runge_kutta2
    max_step_size: 0.05
    accuracy: 0.001
    target_realtime_rate: 100.0
    publish_every_time_step: true
  visualization:
    publish_period: 0.02
    publish_contacts: false
    publish_proximity: false
    default_illustration_color: {rgba: [0.5, 0.6, 0.7, 1.0]}
    enable_alpha_sliders: true
  object: ellipsoid:0.03,0.025,0.02
  object_mass: 0.08
  object_resolution_hint: 0.005
  object_compliance: compliant
  R_FO_rpy_deg: [10, 0, 30]
  R_WF_rpy_deg: [80, 0, 0]
  pad_contact:
    modulus_scale: 1.2
    friction_scale: 0.9
    resolution_hint: 0.006
  grasp:
    initial_separation: 0.0405
    start_clearance: 0.001
    closing_speed: 0.04
    force_threshold: 0.4
    grasp_force: 4.0
    admittance: 0.003
    min_separation: 0.01
    max_separation: 0.09
    loss_fraction: 0.25
    loss_duration: 0.04
    establish_time_limit: 0.4
    period: 0.001
  task:
    times: [0.5, 1.0]
    offset: [0.0, 0.005]
    upper_pad: [0.0, 0.2]
    lower_pad: [0.0, -0.2]
  ft_sensor:
    noise_std_force: 0.02
    noise_std_torque: 0.0005
    bias: [0, 0, 0, 0, 0, 0.01]
    seed: 3
  duration: 1.0
  exploration:
    contacts: tactile
    degree: 6
    regularization: "1e-6"
    smoothness_order: 2
    weighting: directions
    speed: 0.04
    sweep_radius: 0.017
    loops_per_sweep: 8
    turn_rate: 6.0
    turn_acceleration: 150.0
    seed: 2
    start_time: 0.5
    sample_steps: 2
    update_steps: 2
    gait: planned
    planned_reach: 0.013
    planned_hold: 0.08
    planned_std_threshold: 0.0001
    centre_correction: 0.1
  execution:
    goal_rpy_deg: [10.0, -5.0, 45.0]
    goal_contact: [0.002, -0.001]
    position_tolerance: 0.0015
    angle_tolerance_deg: 1.5
    lower_pad_radius: 0.017
    upper_pad_radius: 0.0175
    initial_offset: 0.008
    settle_time: 0.7
    max_contact_speed: 0.04
    hold_time: 0.3
    rolling_surface: nominal
    planned_object_scale: 0.97
    planner: {time_limit: 60.0, seed: 3, max_moves: 10000, method: local_local,
              objective: feasible, optimisation_time_limit: 5.0, optimisation_steps: 30}
    closed_loop: {mode: mocap, position_noise: 0.0003, angle_noise_deg: 0.3, seed: 4,
                  contacts: exact,
                  position_tolerance: 0.0007, angle_tolerance_deg: 0.7, max_replans: 3,
                  free_turn: false,
                  planner: {time_limit: 50.0, seed: 2, max_moves: 9000, method: local_local,
                            objective: feasible, optimisation_time_limit: 4.0,
                            optimisation_steps: 20}}

# Every field of the conveyor (paper mode C: a run of another kind, which OneOfEverything's
# grasp cannot hold) set to a value other than its default, on a station that mode C accepts.
ModeC:
  plant_config: {time_step: 0.001}
  R_WF_rpy_deg: [0, 90, 20]
  conveyor:
    part: disc:0.021,0.004
    part_mass: 0.015
    p_MP: [0.001, -0.002]
    yaw_deg: 15.0
    separation: 0.024
    press_force: 3.0
    press_time: 0.3
    belt_speed: 0.01
  task:
    times: [0.5, 1.0]
    upper_pad: [0.0, 0.2]
    lower_pad: [0.0, -0.2]
  duration: 1.0
