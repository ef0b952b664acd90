"""Real-time rate of the DxGrip-II station rolling a sphere, by contact model and time step.

Run:  python benchmarks/bench_station.py [--duration S]

Scenario ``roll_sphere`` (models/scenarios/station.yaml): close on a 5 cm sphere, hold 5 N,
then translate the jaws relative to each other by 20 mm.  The pads' hydroelastic meshes are
the model's (8 mm hint, models/README.md); the rows vary the object's model (rigid or
compliant hydroelastic, its mesh hint), the time step and the contact model.  For each
configuration the table gives the real-time rate (simulated / wall-clock seconds, no Meshcat,
same run, side by side) and the roll's error against the kinematics: the sphere turns by
d / (2 r) for the measured relative pad displacement d (the test's 2 % criterion).
"""

from __future__ import annotations

import argparse

from drake_dxgrip.runs import measure_roll
from drake_dxgrip.scenario import load_named_station_scenario

CONFIGS = [
    ("default: rigid, 6 mm, 3 ms", ""),
    ("rigid, 4 mm, 3 ms", "object_resolution_hint: 0.004"),
    ("rigid, 6 mm, 2 ms", "plant_config: {time_step: 0.002}\ngrasp: {period: 0.002}"),
    ("rigid, 6 mm, 1 ms", "plant_config: {time_step: 0.001}\ngrasp: {period: 0.001}"),
    ("rigid, 4 mm, 1 ms", "plant_config: {time_step: 0.001}\ngrasp: {period: 0.001}\n"
                          "object_resolution_hint: 0.004"),
    ("compliant, 6 mm, 3 ms", "object_compliance: compliant"),
    ("compliant, 4 mm, 1 ms", "object_compliance: compliant\nobject_resolution_hint: 0.004\n"
                              "plant_config: {time_step: 0.001}\ngrasp: {period: 0.001}"),
    ("point, 3 ms", "plant_config: {contact_model: point}"),
    ("point, 1 ms", "plant_config: {contact_model: point, time_step: 0.001}\n"
                    "grasp: {period: 0.001}"),
]


def run(text, duration):
    m = measure_roll(load_named_station_scenario("roll_sphere",
                                                 text=[text, f"duration: {duration}"]))
    return (m["realtime_rate"], m["pad_shift_m"],
            m["rotation_rad"] / m["expected_rotation_rad"] - 1.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0)
    args = parser.parse_args()
    print(f"\nroll_sphere, {args.duration:g} s simulated, no Meshcat")
    print(f"{'configuration':<28} {'real-time rate':>15} {'pad shift mm':>13} "
          f"{'roll error':>11}")
    for name, text in CONFIGS:
        rate, d, err = run(text, args.duration)
        print(f"{name:<28} {rate:14.2f}x {d * 1e3:13.2f} {err * 100:10.2f}%")


if __name__ == "__main__":
    main()
