"""Command-line plumbing the closed-loop examples share.

Errors are one line: a bad flag, scenario, file or output folder prints
``error: <the message>`` on stderr and exits with :data:`EXIT_USAGE`
(``--debug`` adds the traceback). SIGINT and SIGTERM stop the simulation
between two steps; what was simulated is written, ``summary.json`` says
``interrupted`` and the exit code is ``128 + signal``. A run that failed
(a non-finite state, a system's exception, no frame with a valid target, a
file that could not be written) exits with :data:`EXIT_FAILED`.
"""

from __future__ import annotations

import argparse
import pathlib
import signal
import sys
import traceback
from collections.abc import Callable, Sequence

from pydrake.geometry import Meshcat, StartMeshcat

from diagrams.loop import ClosedLoopDiagram
from diagrams.outputs import RunFolder, WriteRunOutputs, WrittenRun
from diagrams.scenario_io import LoadScenario, overrides_to_yaml
from diagrams.scenarios import SensingAndControlConfig
from diagrams.simulation import RunScenario, SimulationResult
from vision.contours import contour_at

__all__ = [
    "EXIT_FAILED",
    "EXIT_USAGE",
    "ExampleArgumentParser",
    "StopOnSignals",
    "add_common_arguments",
    "scenario_overrides",
    "print_summary",
    "report_error",
    "RunExample",
    "LoadAndRunExample",
]

# A run that failed (see diagrams.simulation.RunSimulation).
EXIT_FAILED = 1
# A bad flag, scenario, file or output folder.
EXIT_USAGE = 2


class ExampleArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that prints the module docstring as its
    description and a bad flag as ``error: <the message>``."""

    def __init__(self, description: str, **kwargs):
        super().__init__(
            description=description,
            formatter_class=argparse.RawDescriptionHelpFormatter,
            **kwargs,
        )

    def error(self, message):
        """Prints ``error: <message>`` and a pointer to ``--help``; exits 2."""
        self.exit(EXIT_USAGE, f"error: {message} (see {self.prog} --help)\n")


def add_common_arguments(
    parser: argparse.ArgumentParser,
    default_output: str,
    scenario_type: type[SensingAndControlConfig],
):
    """The flags both closed-loop examples share, with their defaults shown
    (those of ``scenario_type`` for its fields)."""
    defaults = scenario_type()
    parser.add_argument(
        "--scenario",
        type=pathlib.Path,
        help=f"a scenario YAML file, any subset of {scenario_type.__name__}'s "
        "fields (default: none, the built-in scenario)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field (dotted keys, e.g. mpc.horizon=12), "
        "or give a YAML mapping; repeatable, applied after --scenario "
        "(default: none)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        help=f"simulated time [s] (default: the scenario's, {defaults.duration:g})",
    )
    parser.add_argument(
        "--seed",
        type=int,
        help="seeds the contour's shape and motion and the camera's texture "
        f"and noise (default: the scenario's, {defaults.seed})",
    )
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path(default_output),
        help=f"where results are written (default: {default_output}); a "
        "folder holding an earlier run is refused unless --overwrite",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an earlier run in --output-dir: its files are deleted "
        "before the run (default: refuse the folder)",
    )
    parser.add_argument(
        "--no-meshcat",
        action="store_true",
        help="no Meshcat server, no replay.html (default: Meshcat on)",
    )
    parser.add_argument(
        "--no-video",
        action="store_true",
        help="do not record camera_view.mp4 (default: record it)",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="print the traceback of an error (default: one line)",
    )


def scenario_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides, then ``--duration`` and ``--seed``."""
    assignments = list(args.set)
    if args.duration is not None:
        assignments.append(f"duration={args.duration!r}")
    if args.seed is not None:
        assignments.append(f"seed={args.seed}")
    return overrides_to_yaml(assignments)


def report_error(error: BaseException, debug: bool = False) -> int:
    """Prints ``error: <the message>`` (and the traceback with ``debug``)
    on stderr; returns :data:`EXIT_USAGE`."""
    if debug:
        traceback.print_exception(error)
    print(f"error: {error}", file=sys.stderr)
    return EXIT_USAGE


class StopOnSignals:
    """Turns SIGINT and SIGTERM into a stop request, within a ``with``.

    Called, it returns the reason to stop (``"interrupted by SIGTERM"``) or
    None: :func:`diagrams.simulation.RunSimulation` asks it between two
    steps. A second signal raises ``KeyboardInterrupt`` at once. The
    previous handlers are restored on exit.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.received: signal.Signals | None = None
        self._announced = False
        self._previous = {}

    def __enter__(self):
        for number in self.SIGNALS:
            self._previous[number] = signal.signal(number, self._Handle)
        return self

    def __exit__(self, *exc_info):
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()

    def _Handle(self, number, frame):
        # No printing here: the handler may run inside another write.
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signal.Signals(number)

    def __call__(self) -> str | None:
        if self.received is None:
            return None
        if not self._announced:
            self._announced = True
            print(
                f"\n{self.received.name}: stopping, writing what was simulated "
                "(again to quit at once)",
                file=sys.stderr,
            )
        return f"interrupted by {self.received.name}"

    def exit_code(self) -> int:
        """``128 + signal`` for the signal received."""
        return 128 + int(self.received)


def _format(value, spec: str, unit: str = "") -> str:
    return "n/a" if value is None else f"{value:{spec}}{unit}"


def print_summary(result: SimulationResult, written: WrittenRun):
    """Prints the run's outcome, errors and the files written."""
    summary = result.summary
    print(f"status: {written.status} ({written.termination})")
    print(
        f"simulated {summary['simulated_time']:.1f} s in {result.wall_time:.1f} s "
        "of wall time"
    )
    for kind, label in (("tail_mean_abs", "tail-mean |error| (last third)"),
                        ("final", "final error")):  # fmt: skip
        print(
            f"{label}: "
            f"u {_format(summary.get(f'{kind}_centroid_u'), '.1f', ' px')}, "
            f"v {_format(summary.get(f'{kind}_centroid_v'), '.1f', ' px')}, "
            f"area {_format(summary.get(f'{kind}_area'), '.3f')}, "
            f"angle {_format(summary.get(f'{kind}_angle'), '.2f', ' deg')}"
        )
    for kind, path in written.files.items():
        print(f"wrote {kind}: {path}")


def RunExample(
    make_diagram: Callable[..., ClosedLoopDiagram],
    scenario: SensingAndControlConfig,
    folder: RunFolder,
    args: argparse.Namespace,
    meshcat: Meshcat | None,
    title: str,
) -> int:
    """Builds, runs and writes one closed-loop example; returns its exit code.

    Args:
        make_diagram: ``MakeCoastlineTrackingDiagram`` or
            ``MakeDeformableTargetDiagram``.
        scenario: the loaded scenario.
        folder: the checked output folder.
        args: the parsed :func:`add_common_arguments` flags.
        meshcat: the example's Meshcat (started in its ``main()``), or None.
        title: the figures' title.

    Returns:
        0 for a completed run, :data:`EXIT_FAILED` for a failed one,
        ``128 + signal`` for an interrupted one, :data:`EXIT_USAGE` if the
        scenario cannot be built or the video cannot be recorded.
    """
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
    try:
        built = make_diagram(scenario, meshcat, record_video=not args.no_video)
    except ValueError as error:
        return report_error(error, args.debug)
    if built.recorder is not None:
        built.recorder.SetDesiredState(built.x_desired)
        try:
            built.recorder.StartStream(folder.temporary_path("camera_view.mp4"))
        except (OSError, RuntimeError) as error:
            message = f"cannot record the video ({error}); --no-video runs without it"
            return report_error(RuntimeError(message), args.debug)
    with StopOnSignals() as stop:
        result = RunScenario(built, scenario, stop_requested=stop)
        contour_end, _ = contour_at(
            built.source.config, result.summary["simulated_time"]
        )
        written = WriteRunOutputs(
            folder,
            result,
            scenario,
            meshcat=meshcat,
            visualizer=built.visualizer,
            recorder=built.recorder,
            contour_W=contour_end,
            title=title,
        )
    print_summary(result, written)
    if result.exception is not None and args.debug:
        traceback.print_exception(result.exception)
    if written.status == "interrupted":
        return stop.exit_code()
    if written.status == "failed":
        print(f"error: the run failed: {written.termination}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def LoadAndRunExample(
    args: argparse.Namespace,
    scenario_type: type[SensingAndControlConfig],
    make_diagram: Callable[..., ClosedLoopDiagram],
    title: Callable[[SensingAndControlConfig], str],
    extra_overrides: Sequence[str] = (),
) -> int:
    """The ``main()`` of both closed-loop examples after parsing: loads the
    scenario, checks the output folder, starts Meshcat and runs
    :func:`RunExample`; returns its exit code.

    Args:
        args: the parsed :func:`add_common_arguments` flags.
        scenario_type: the scenario's class.
        make_diagram: as :func:`RunExample` takes it.
        title: the figures' title, from the loaded scenario.
        extra_overrides: YAML lines of the example's own flags, applied
            after ``--set``.

    Returns:
        :data:`EXIT_USAGE` for a bad scenario or output folder, else what
        :func:`RunExample` returns.
    """
    try:
        scenario = LoadScenario(
            filename=args.scenario,
            data=[*scenario_overrides(args), *extra_overrides],
            scenario_type=scenario_type,
        )
        folder = RunFolder(args.output_dir, overwrite=args.overwrite)
    except ValueError as error:
        return report_error(error, args.debug)
    meshcat = None if args.no_meshcat else StartMeshcat()
    return RunExample(make_diagram, scenario, folder, args, meshcat, title(scenario))
