"""The closed loop's speed, whole and by part, against its slow paths.

Measures, in one process:

1. the default coastline scenario, headless (no Meshcat, no video): wall
   time per simulated second (the real-time factor), over repeats, and the
   same run with the textured camera (the slow path the fast flat-colour
   path replaces), with the relative difference of their closed-loop
   errors (mean |error| over each run's last third);
2. where the time goes in one run (cProfile, cumulative seconds of each
   part: camera, extractor, controller, plant and autopilot, the rest);
3. each part alone against its peer: the camera's frame (flat against
   textured), a derivative evaluation of the plant and the PID (the float
   paths against the generic ones, Drake's RollPitchYaw maps).

Prints tables; ``bench/README.md`` keeps them.

Example:
    python bench/loop_bench.py --duration 30 --repeats 3
"""

import argparse
import cProfile
import dataclasses
import pstats
import sys
import time
import timeit

import numpy as np

PARTS = {
    "camera": ("camera.py", "_Render"),
    "image faults": ("image_faults.py", "_Update"),
    "extractor": ("feature_extractor.py", "_Update"),
    "controller": ("held_twist.py", "_Update"),
    "plant and autopilot": ("quadrotor_plant.py", "DoCalcTimeDerivatives"),
}
ERRORS = ("centroid_u", "centroid_v", "area", "angle")


def _run(overrides, duration):
    from diagrams.coastline import MakeCoastlineTrackingDiagram
    from diagrams.scenario_io import LoadScenario, overrides_to_yaml
    from diagrams.simulation import RunScenario

    scenario = LoadScenario(
        data=overrides_to_yaml(list(overrides) + [f"duration={duration!r}"])
    )
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    start = time.perf_counter()
    result = RunScenario(built, scenario, progress=False)
    return time.perf_counter() - start, result


def _tail_errors(result):
    tail = result.times >= result.times[-1] * 2 / 3
    return {
        name: float(np.nanmean(np.abs(getattr(result.errors, name)[tail])))
        for name in ERRORS
    }


def loop_speed(duration, repeats):
    rows = {}
    for label, overrides in (
        ("fast (flat camera)", []),
        ("slow (textured camera)", ["camera.texture=true"]),
    ):
        walls, result = [], None
        for _ in range(repeats):
            wall, result = _run(overrides, duration)
            walls.append(wall)
        rows[label] = (np.array(walls), _tail_errors(result))
    print(f"## The default coastline run, headless, {duration:g} s simulated\n")
    print("| path | wall median [s] | spread (min-max) [s] | real-time factor |")
    print("|---|---|---|---|")
    for label, (walls, _) in rows.items():
        print(
            f"| {label} | {np.median(walls):.2f} | {walls.min():.2f}-"
            f"{walls.max():.2f} | {duration / np.median(walls):.1f}x |"
        )
    fast, slow = rows["fast (flat camera)"][1], rows["slow (textured camera)"][1]
    print("\n| error (last third) | fast | slow | difference |")
    print("|---|---|---|---|")
    for name in ERRORS:
        difference = abs(fast[name] - slow[name]) / max(abs(slow[name]), 1e-12)
        print(
            f"| {name} | {fast[name]:.4g} | {slow[name]:.4g} | "
            f"{100 * difference:.1f} % |"
        )


def loop_profile(duration):
    profile = cProfile.Profile()
    profile.enable()
    wall, _ = _run([], duration)
    profile.disable()
    stats = pstats.Stats(profile).stats
    shares = {}
    for part, (filename, function) in PARTS.items():
        shares[part] = sum(
            v[3]
            for (path, _, name), v in stats.items()
            if path.endswith(filename) and name == function
        )
    print(f"\n## Where the time goes (cProfile, one {duration:g} s run)\n")
    print("| part | cumulative [s] | of the run |")
    print("|---|---|---|")
    run = max(
        (v[3] for (p, _, n), v in stats.items() if n == "RunScenario"), default=wall
    )
    for part, seconds in shares.items():
        print(f"| {part} | {seconds:.2f} | {100 * seconds / run:.0f} % |")
    rest = run - sum(shares.values())
    print(
        f"| simulator, loggers, other systems | {rest:.2f} | {100 * rest / run:.0f} % |"
    )


def _median_ms(function, number, repeats):
    times = timeit.repeat(function, number=number, repeat=repeats)
    return 1e3 * np.median(times) / number, 1e3 * np.min(times) / number


def parts():
    from pydrake.math import RigidTransform, RollPitchYaw

    from control.cascaded_pid import (
        CascadedPidGains,
        _generic_cascaded_pid_outputs,
        float_cascaded_pid_outputs,
    )
    from diagrams.scenarios import CoastlineTrackingScenario
    from model.quadrotor import (
        QuadrotorParams,
        _float_time_derivatives,
        _generic_time_derivatives,
    )
    from vision.contours import contour_at
    from vision.rendering import GroundRenderer

    scenario = CoastlineTrackingScenario()
    p_WP, _ = contour_at(scenario.coastline, 0.0)
    X_WB = RigidTransform(RollPitchYaw(0.03, 0.02, 0.3), [-60.0, 5.0, 15.0])
    flat = GroundRenderer(scenario.camera)
    textured = GroundRenderer(dataclasses.replace(scenario.camera, texture=True))
    print("\n## Each part against its peer (median of 7 repeats; min)\n")
    print("| part | fast [ms] | peer [ms] | ratio |")
    print("|---|---|---|---|")
    fast = _median_ms(lambda: flat.render(X_WB, p_WP, 0.0), 50, 7)
    slow = _median_ms(lambda: textured.render(X_WB, p_WP, 0.0), 10, 7)
    print(
        f"| camera frame 720 x 480 (flat / textured) | {fast[0]:.3f} ({fast[1]:.3f}) "
        f"| {slow[0]:.3f} ({slow[1]:.3f}) | {fast[0] / slow[0]:.2f} |"
    )
    params, gains = QuadrotorParams.iris(), CascadedPidGains()
    physical = np.asarray(params.physical_parameters())
    state = np.zeros(12)
    state[2:9] = [15.0, 0.03, 0.02, 0.3, 1.5, 0.1, 0.0]
    u, wind = np.full(4, 3.7), np.zeros(3)
    controller, command = np.zeros(12), np.array([1.5, 0.2, 0.0, 0.1])
    rows = (
        (
            "plant derivatives (float / generic)",
            lambda: _float_time_derivatives(state, u, physical, params, wind),
            lambda: _generic_time_derivatives(state, u, physical, params, wind, float),
        ),
        (
            "PID outputs (float / generic)",
            lambda: float_cascaded_pid_outputs(
                controller, command, state, gains, params
            ),
            lambda: _generic_cascaded_pid_outputs(
                controller, command, state, gains, params
            ),
        ),
    )
    for label, fast_path, generic_path in rows:
        fast = _median_ms(fast_path, 2000, 7)
        slow = _median_ms(generic_path, 2000, 7)
        print(
            f"| {label} | {fast[0]:.4f} ({fast[1]:.4f}) | {slow[0]:.4f} "
            f"({slow[1]:.4f}) | {fast[0] / slow[0]:.2f} |"
        )


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--duration", type=float, default=30.0, help="simulated time [s] (30)"
    )
    parser.add_argument("--repeats", type=int, default=3, help="runs of each path (3)")
    args = parser.parse_args(argv)
    loop_speed(args.duration, args.repeats)
    loop_profile(args.duration)
    parts()
    return 0


if __name__ == "__main__":
    sys.exit(main())
