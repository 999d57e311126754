"""The closed loop's speed, whole and by part, against its slow paths.

Measures, in one process:

1. the default coastline scenario, headless (no Meshcat, no video): wall
   and CPU time per simulated second (the real-time factor), over repeats
   run in turn, and the integrator's work (steps and derivative evaluations
   per simulated second), for four paths: the default (flat camera,
   fixed-step RK3 at 1/60 s, the NMPC's compiled horizon), the same with
   the numpy horizon the kernels replaced (``mpc.evaluation=numpy``), the
   same with the error-controlled RK3 the fixed step replaced, and the slow
   path (textured camera, error-controlled RK3, numpy horizon), with the
   relative differences of their closed-loop errors (mean |error| over
   each run's last third);
2. where the time goes in one run of the default and one of the numpy
   horizon (cProfile, cumulative seconds of each part:
   camera, extractor, controller, plant and autopilot, the non-finite
   monitor, the simulator's own work, the rest);
3. each part alone against its peer: the camera's frame (flat against
   textured), a derivative evaluation of the plant and the PID (the float
   paths against the generic ones, Drake's RollPitchYaw maps), the plant
   system against Drake's C++ ``QuadrotorPlant`` (no drag, wind or rotor
   limits: not the coastline's vehicle) and one derivative evaluation of
   the whole coastline diagram;
4. the camera's frame along the default run's own flight (its logged
   poses, the evolving coastline at each frame's time): median, p99 and
   max of each frame's render time, flat and textured in turn frame by
   frame;
5. with ``--rounding-spread K``, how far the closed loop's errors move
   under a perturbation at the level of rounding: the default and the slow
   path re-run with the control weight ``R[0]`` scaled by ``1 + k 1e-13``,
   ``k = +-1 .. +-K``. A 2 % band around the slow path's errors means
   something only where the slow path itself stays inside it.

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
from _machine import machine_line

# cProfile parts: (file, function) pairs whose cumulative times add up.
PARTS = {
    "camera": [("camera.py", "_Render")],
    "image faults": [("image_faults.py", "_Update")],
    # The tracker's work: the extractor system's update also holds the
    # camera's render, which its reading of the image triggers.
    "extractor": [("tracking.py", "process")],
    "controller": [("held_twist.py", "_Update")],
    "plant and autopilot": [
        ("quadrotor_plant.py", "DoCalcTimeDerivatives"),
        ("cascaded_pid.py", "DoCalcTimeDerivatives"),
    ],
    "non-finite monitor": [("simulation.py", "monitor")],
}
# Parts inside "plant and autopilot".
SUBPARTS = {
    "of which the autopilot's law": [("cascaded_pid.py", "_CalcOutputs")],
    "of which the wind": [("wind.py", "_CalcForce")],
}
ERRORS = ("centroid_u", "centroid_v", "area", "angle")
# The error-controlled integrator the default's fixed step replaced.
ERROR_CONTROLLED = [
    "simulator.use_error_control=true",
    "simulator.max_step_size=0.01",
    "simulator.accuracy=0.001",
]
# The NMPC's numpy evaluation the compiled horizon replaced.
NUMPY_HORIZON = ["mpc.evaluation=numpy"]
# The slow path: the textured camera, the error-controlled RK3 and the
# numpy horizon.
SLOW_PATH = ["camera.texture=true", *ERROR_CONTROLLED, *NUMPY_HORIZON]
PATHS = {
    "default (flat camera, fixed-step RK3, compiled horizon)": [],
    "numpy horizon (the NMPC's previous arithmetic)": NUMPY_HORIZON,
    "error-controlled RK3 (previous integrator)": ERROR_CONTROLLED,
    "slow (textured camera, error-controlled RK3, numpy horizon)": SLOW_PATH,
}


def _run(overrides, duration):
    from diagrams.coastline import MakeCoastlineTrackingDiagram
    from diagrams.scenario_io import LoadScenario, overrides_to_yaml
    from diagrams.simulation import RunScenario

    scenario = LoadScenario(
        data=overrides_to_yaml(list(overrides) + [f"duration={duration!r}"])
    )
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    start, cpu = time.perf_counter(), time.process_time()
    result = RunScenario(built, scenario, progress=False)
    return time.perf_counter() - start, time.process_time() - cpu, result


def _tail_errors(result):
    tail = result.times >= result.times[-1] * 2 / 3
    return {
        name: float(np.nanmean(np.abs(getattr(result.errors, name)[tail])))
        for name in ERRORS
    }


# Errors below this are rounding (the centroid's v on the coastline is
# 4e-15 px): a difference is relative to at least it.
ROUNDING_FLOOR = 1e-9


def _difference(value, peer):
    return f"{100 * abs(value - peer) / max(abs(peer), ROUNDING_FLOOR):.1f} %"


def loop_speed(duration, repeats):
    walls = {label: [] for label in PATHS}
    cpus = {label: [] for label in PATHS}
    results = {}
    for _ in range(repeats):  # in turn, so that the load hits each alike
        for label, overrides in PATHS.items():
            wall, cpu, results[label] = _run(overrides, duration)
            walls[label].append(wall)
            cpus[label].append(cpu)
    print(f"## The default coastline run, headless, {duration:g} s simulated\n")
    print(
        "| path | wall median [s] | spread (min-max) [s] | real-time factor | "
        "CPU median [s] | steps / s | derivative evaluations / s |"
    )
    print("|---|---|---|---|---|---|---|")
    for label in PATHS:
        wall, cpu = np.array(walls[label]), np.array(cpus[label])
        work = results[label].integrator
        print(
            f"| {label} | {np.median(wall):.2f} | {wall.min():.2f}-{wall.max():.2f} "
            f"| {duration / np.median(wall):.1f}x | {np.median(cpu):.2f} "
            f"| {work['steps'] / duration:.0f} "
            f"| {work['derivative_evaluations'] / duration:.0f} |"
        )
    default, numpy_horizon, previous, slow = (
        _tail_errors(results[label]) for label in PATHS
    )
    print(
        "\n| error (last third) | default | numpy horizon | previous integrator "
        "| slow | default vs slow | default vs numpy horizon "
        "| default vs previous integrator |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in ERRORS:
        print(
            f"| {name} | {default[name]:.4g} | {numpy_horizon[name]:.4g} "
            f"| {previous[name]:.4g} | {slow[name]:.4g} "
            f"| {_difference(default[name], slow[name])} "
            f"| {_difference(default[name], numpy_horizon[name])} "
            f"| {_difference(default[name], previous[name])} |"
        )
    return results


def rounding_spread(duration, k_max, results):
    """The errors' ranges under ``R[0] (1 + k 1e-13)``, beside the
    unperturbed runs' ``results`` of :func:`loop_speed`."""
    from diagrams.scenario_io import LoadScenario, overrides_to_yaml

    R = list(LoadScenario(data=overrides_to_yaml([])).mpc.R)
    labels = [list(PATHS)[0], list(PATHS)[-1]]
    scales = [k for k in range(-k_max, k_max + 1) if k != 0]
    ranges = {}
    for label in labels:
        runs = []
        for k in scales:
            weights = [R[0] * (1 + k * 1e-13), *R[1:]]
            _, _, result = _run([*PATHS[label], f"mpc.R={weights!r}"], duration)
            runs.append(_tail_errors(result))
        ranges[label] = {
            name: (min(r[name] for r in runs), max(r[name] for r in runs))
            for name in ERRORS
        }
    default, slow = (_tail_errors(results[label]) for label in labels)
    print(
        f"\n## The errors under rounding-level perturbations ({len(scales)} runs "
        f"of each path, R[0] scaled by 1 + k 1e-13, |k| <= {k_max})\n"
    )
    print(
        "| error (last third) | default | default perturbed (min-max) | slow "
        "| slow perturbed (min-max) | slow perturbed vs slow (largest) "
        "| default vs slow |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in ERRORS:
        (d_lo, d_hi), (s_lo, s_hi) = (ranges[label][name] for label in labels)
        largest = max(abs(s_lo - slow[name]), abs(s_hi - slow[name]))
        print(
            f"| {name} | {default[name]:.4g} | {d_lo:.4g}-{d_hi:.4g} "
            f"| {slow[name]:.4g} | {s_lo:.4g}-{s_hi:.4g} "
            f"| {_difference(slow[name] + largest, slow[name])} "
            f"| {_difference(default[name], slow[name])} |"
        )


def _profile_shares(overrides, duration):
    profile = cProfile.Profile()
    profile.enable()
    wall, _, _ = _run(overrides, duration)
    profile.disable()
    stats = pstats.Stats(profile).stats

    def cumulative(pairs):
        return sum(
            v[3]
            for (path, _, name), v in stats.items()
            if any(path.endswith(f) and name == n for f, n in pairs)
        )

    run = max(
        (v[3] for (p, _, n), v in stats.items() if n == "RunScenario"), default=wall
    )
    shares = {part: cumulative(pairs) for part, pairs in PARTS.items()}
    shares["simulator's own work (AdvanceTo, C++)"] = sum(
        v[2] for (_, _, n), v in stats.items() if n.endswith("AdvanceTo>")
    )
    shares["rest (loggers, other systems, port evaluations)"] = run - sum(
        shares.values()
    )
    subparts = {part: cumulative(pairs) for part, pairs in SUBPARTS.items()}
    return run, shares, subparts


def loop_profile(duration):
    labels = list(PATHS)[:2]
    profiled = [_profile_shares(PATHS[label], duration) for label in labels]
    print(f"\n## Where the time goes (cProfile, one {duration:g} s run each)\n")
    print(f"| part | {labels[0]} [s] | share | {labels[1]} [s] | share |")
    print("|---|---|---|---|---|")
    for part in profiled[0][1]:
        row = [f"| {part} "]
        for run, shares, _ in profiled:
            row.append(f"| {shares[part]:.2f} | {100 * shares[part] / run:.0f} % ")
        print("".join(row) + "|")
        if part == "plant and autopilot":
            for subpart in SUBPARTS:
                row = [f"| ({subpart}) "]
                for run, _, subparts in profiled:
                    seconds = subparts[subpart]
                    row.append(f"| {seconds:.2f} | {100 * seconds / run:.0f} % ")
                print("".join(row) + "|")
    print(
        "| whole run | "
        + " | ".join(f"{run:.2f} | 100 %" for run, _, _ in profiled)
        + " |"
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
    ours, drakes = _plant_systems(u, state)
    rows += (("plant system derivatives (ours / Drake's C++, no drag)", ours, drakes),)
    for label, fast_path, generic_path in rows:
        fast = _median_ms(fast_path, 2000, 7)
        slow = _median_ms(generic_path, 2000, 7)
        print(
            f"| {label} | {fast[0]:.4f} ({fast[1]:.4f}) | {slow[0]:.4f} "
            f"({slow[1]:.4f}) | {fast[0] / slow[0]:.2f} |"
        )
    whole = _median_ms(_diagram_derivatives(), 2000, 7)
    print(
        f"| coastline diagram derivatives (24 states, wind, PID, plant) "
        f"| {whole[0]:.4f} ({whole[1]:.4f}) | - | - |"
    )


def _plant_systems(u, state):
    """One derivative evaluation of this project's plant system and of
    Drake's C++ ``QuadrotorPlant``, each at a new state (no cached value)."""
    from pydrake.examples import QuadrotorPlant as DrakeQuadrotorPlant

    from systems.quadrotor_plant import QuadrotorPlant

    calls = []
    for plant in (QuadrotorPlant(), DrakeQuadrotorPlant()):
        context = plant.CreateDefaultContext()
        plant.get_input_port(0).FixValue(context, u)
        derivatives = plant.AllocateTimeDerivatives()

        def call(plant=plant, context=context, derivatives=derivatives):
            state[0] += 1e-9
            context.SetContinuousState(state)
            plant.CalcTimeDerivatives(context, derivatives)

        calls.append(call)
    return calls


def _diagram_derivatives():
    """One derivative evaluation of the default coastline diagram 0.2 s
    into its run, at a new time and state (no cached value)."""
    from pydrake.systems.analysis import Simulator

    from diagrams.coastline import MakeCoastlineTrackingDiagram
    from diagrams.scenarios import CoastlineTrackingScenario

    scenario = CoastlineTrackingScenario()
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    simulator = Simulator(built.diagram, built.CreateInitialContext())
    simulator.AdvanceTo(0.2)
    context = simulator.get_mutable_context()
    state = context.get_continuous_state_vector().CopyToVector()
    derivatives = built.diagram.AllocateTimeDerivatives()

    def call():
        state[0] += 1e-9
        context.SetTime(context.get_time() + 1e-9)
        context.SetContinuousState(state)
        built.diagram.CalcTimeDerivatives(context, derivatives)

    return call


def camera_along_flight(result, frames: int):
    """Each frame's render time [ms] of the flat and the textured camera at
    ``frames`` instants of a run, from its logged vehicle poses."""
    from pydrake.math import RigidTransform, RollPitchYaw

    from diagrams.scenarios import CoastlineTrackingScenario
    from vision.contours import contour_at
    from vision.rendering import GroundRenderer

    scenario = CoastlineTrackingScenario()
    renderers = {
        "flat": GroundRenderer(scenario.camera),
        "textured": GroundRenderer(dataclasses.replace(scenario.camera, texture=True)),
    }
    times = {name: [] for name in renderers}
    # Into one image, as the camera system renders into its output's.
    intrinsics = scenario.camera.intrinsics
    image = np.zeros((intrinsics.height, intrinsics.width, 4), np.uint8)
    vehicle_times = result.vehicle_times
    last = len(vehicle_times) - 1
    for t in np.linspace(0.0, vehicle_times[-1], frames):
        state = result.vehicle_state[min(np.searchsorted(vehicle_times, t), last)]
        X_WB = RigidTransform(RollPitchYaw(state[3:6]), state[0:3])
        p_WP, _ = contour_at(scenario.coastline, t)
        for name, renderer in renderers.items():
            start = time.perf_counter()
            renderer.render(X_WB, p_WP, t, out=image)
            times[name].append(1e3 * (time.perf_counter() - start))
    print(
        f"\n## The camera's frame along the default run's flight ({frames} frames, "
        f"720 x 480)\n"
    )
    print("| path | median [ms] | p99 [ms] | max [ms] |")
    print("|---|---|---|---|")
    for name, values in times.items():
        values = np.array(values)
        print(
            f"| {name} | {np.median(values):.3f} | {np.percentile(values, 99):.3f} "
            f"| {values.max():.3f} |"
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
    parser.add_argument(
        "--camera-frames",
        type=int,
        default=300,
        help="frames of the camera table along the flight (300)",
    )
    parser.add_argument(
        "--rounding-spread",
        type=int,
        default=0,
        metavar="K",
        help="re-run the default and the slow path at R[0] (1 + k 1e-13), "
        "|k| <= K (0: not)",
    )
    args = parser.parse_args(argv)
    if args.rounding_spread < 0:
        parser.error(f"--rounding-spread must be 0 or more, got {args.rounding_spread}")
    print(f"loop bench: {machine_line()}\n")
    results = loop_speed(args.duration, args.repeats)
    loop_profile(args.duration)
    parts()
    camera_along_flight(results[next(iter(PATHS))], args.camera_frames)
    if args.rounding_spread > 0:
        rounding_spread(args.duration, args.rounding_spread, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
