"""Loading and saving scenarios as YAML, with errors that name the field.

:func:`LoadScenario` layers a YAML file and YAML override strings on a
scenario's defaults (``yaml_load_typed(defaults=...)``), then rebuilds the
whole tree so every config's checks run: an unknown key (with the nearest
field's name), a value of the wrong type or out of range, a size beyond
its cap (:data:`SIZE_LIMITS`, with the reason), an invalid simulator
setting or a YAML syntax error (with its line) raises a one-line
``ValueError`` naming the field. Numbers are read as YAML 1.2 reads them:
``1e3`` and ``1.5e-6`` are floats (YAML 1.1, PyYAML's, reads strings).

The top-level ``seed`` seeds the contour and the camera
(``SensingAndControlConfig.seed``): it overrides their own seeds, so
setting one of those to another value is refused. :func:`SaveScenario`
writes what it reads back (``yaml_dump_typed``), without those overridden
seeds: the file names only the seed in effect.
"""

import dataclasses
import difflib
import math
import pathlib
import re
import typing

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from diagrams.scenarios import (
    CoastlineTrackingScenario,
    DeformableTargetScenario,
    SensingAndControlConfig,
)
from model._validation import require

__all__ = [
    "SCENARIO_PROGRAMS",
    "SEEDED_SECTIONS",
    "SIZE_LIMITS",
    "LoadScenario",
    "SaveScenario",
    "ScenarioYaml",
    "check_simulator_config",
    "overrides_to_yaml",
]

# The example program that runs each scenario type.
SCENARIO_PROGRAMS = {
    CoastlineTrackingScenario: "examples/track_coastline.py",
    DeformableTargetScenario: "examples/track_deformable_target.py",
}

# The sections whose ``seed`` the top-level ``seed`` overrides (the factories
# replace it), where the scenario has them.
SEEDED_SECTIONS = ("camera", "coastline", "target")

# Caps on the sizes a scenario may ask for: (dotted field, largest value,
# why). Each is checked at load, before anything is built.
SIZE_LIMITS = (
    (
        "mpc.horizon",
        200,
        "one real-time iteration at 200 steps takes 0.3 s on 2 cores (six 50 ms "
        "control periods) and its Hessian holds 8 (dof horizon)^2 bytes "
        "(11.9 GiB at 10000)",
    ),
    (
        "extractor.num_vertices",
        64,
        "the paper uses 4 to 8; every frame checks the polygon is simple in "
        "O(N^2) and the NMPC's Jacobians grow with N",
    ),
    (
        "camera.intrinsics.width",
        4096,
        "every frame is rendered at supersampling^2 times its pixels "
        "(268 M samples at 4096 x 4096 and 4)",
    ),
    (
        "camera.intrinsics.height",
        4096,
        "every frame is rendered at supersampling^2 times its pixels "
        "(268 M samples at 4096 x 4096 and 4)",
    ),
    (
        "coastline.num_waterline_points",
        100_000,
        "every camera frame projects and clips the whole contour",
    ),
    (
        "target.num_points",
        100_000,
        "every camera frame projects and clips the whole contour",
    ),
    (
        "visualization.trail_length",
        100_000,
        "Meshcat keeps every segment of the trail in the replay",
    ),
    (
        "duration",
        86_400.0,
        "the logs hold about 5 kB per simulated second (about 0.9 GB a day, "
        "twice that while they grow)",
    ),
)

# The shortest integrator step accepted [s]: below it a 30 s run takes more
# than 3e7 steps.
_MIN_MAX_STEP_SIZE = 1e-6

# YAML 1.2 floats: PyYAML (YAML 1.1) reads 1e3 and 1E-6 as strings.
_YAML_12_FLOAT = re.compile(
    r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$|^[-+]?\.[0-9_]+[eE][-+]?[0-9]+$"
)


class _NumberLoader(yaml.SafeLoader):
    """PyYAML's safe loader, with YAML 1.2's exponent floats."""


_NumberLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", _YAML_12_FLOAT, list("-+0123456789.")
)


def _parse(text: str, origin: str):
    """The YAML tree of ``text``; a syntax error is a ``ValueError`` naming
    ``origin`` and the line."""
    try:
        return yaml.load(text, Loader=_NumberLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
        problem = error.problem or error.context or "invalid YAML"
        raise ValueError(f"{origin}, {where}: {problem}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"{origin}: invalid YAML: {error}") from None


def _revalidate(obj):
    """Rebuilds every nested dataclass so each ``__post_init__`` runs (YAML
    loading sets fields without it)."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return obj
    changes = {
        field.name: _revalidate(getattr(obj, field.name))
        for field in dataclasses.fields(obj)
        if field.init
    }
    return type(obj)(**changes)


def _field_types(schema) -> dict:
    """Field name -> type of a dataclass or of a Drake config struct."""
    if dataclasses.is_dataclass(schema):
        return typing.get_type_hints(schema)
    return {field.name: field.type for field in getattr(schema, "__fields__", ())}


def _unknown_key(key, fields: dict, schema, path: str) -> str:
    """The message for a key ``schema`` does not have: the nearest field's
    name, or the scenario type (and program) that has the key."""
    message = f"{path}.{key} is not a field of {schema.__name__}"
    if schema in SCENARIO_PROGRAMS:
        for other, program in SCENARIO_PROGRAMS.items():
            if other is not schema and key in _field_types(other):
                return (
                    f"{message}; it is a field of {other.__name__}: is this a "
                    f"{other.__name__} file? {program} runs those"
                )
    close = difflib.get_close_matches(str(key), [str(f) for f in fields], n=1)
    if close:
        return f"{message}; did you mean {close[0]!r}?"
    return f"{message}; its fields are {sorted(fields)}"


def _check_document(node, schema, path: str):
    """Names the first unknown key or wrongly typed value of a YAML tree;
    returns the tree with numbers of the schema's type (ints as ints,
    floats as floats).

    pydrake's loader says that a string is no float, but not where; this
    walk over the parsed document and the scenario's schema says where.
    """
    if schema is int:
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise ValueError(f"{path} must be an integer, got {node!r}")
        if isinstance(node, float) and not node.is_integer():
            raise ValueError(f"{path} must be an integer, got {node!r}")
        return int(node)
    if schema is float:
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise ValueError(f"{path} must be a number, got {node!r}")
        return float(node)
    if schema is bool:
        if not isinstance(node, bool):
            raise ValueError(f"{path} must be true or false, got {node!r}")
        return node
    if schema is str:
        if not isinstance(node, str):
            raise ValueError(f"{path} must be a string, got {node!r}")
        return node
    if typing.get_origin(schema) is list:
        if not isinstance(node, list):
            raise ValueError(f"{path} must be a list, got {node!r}")
        (item,) = typing.get_args(schema)
        return [_check_document(v, item, f"{path}[{i}]") for i, v in enumerate(node)]
    fields = _field_types(schema)
    if not fields:
        return node
    if not isinstance(node, dict):
        raise ValueError(f"{path} must be a mapping of fields, got {node!r}")
    checked = {}
    for key, value in node.items():
        if key not in fields:
            raise ValueError(_unknown_key(key, fields, schema, path))
        checked[key] = _check_document(value, fields[key], f"{path}.{key}")
    return checked


def _check_seeds(tree: dict, scenario: SensingAndControlConfig, origin: str):
    """Refuses a section seed that the top-level seed would override."""
    seed = tree.get("seed", scenario.seed)
    for section in SEEDED_SECTIONS:
        value = tree.get(section, {}).get("seed")
        if value is not None and value != seed:
            raise ValueError(
                f"{type(scenario).__name__} ({origin}).{section}.seed = {value} "
                f"would be overridden by the top-level seed = {seed}, which "
                f"seeds the contour and the camera: set seed instead"
            )


def _resolve_files(tree: dict, base: pathlib.Path):
    """Makes the tree's relative file names absolute, from ``base``."""
    coastline = tree.get("coastline")
    if isinstance(coastline, dict) and coastline.get("shoreline_file"):
        path = pathlib.Path(str(coastline["shoreline_file"])).expanduser()
        coastline["shoreline_file"] = str((base / path).resolve())


def _load_document(
    scenario: SensingAndControlConfig,
    text: str,
    origin: str,
    base: pathlib.Path | None = None,
):
    tree = _parse(text, origin)
    if tree is None:
        return scenario
    tree = _check_document(
        tree, type(scenario), f"{type(scenario).__name__} ({origin})"
    )
    _check_seeds(tree, scenario, origin)
    _resolve_files(tree, base or pathlib.Path.cwd())
    return yaml_load_typed(data=yaml.safe_dump(tree), defaults=scenario)


def _without_overridden_seeds(text: str, scenario: SensingAndControlConfig) -> str:
    """The YAML of a scenario without the seeds the top-level one overrides."""
    tree = yaml.safe_load(text)
    for section in SEEDED_SECTIONS:
        if hasattr(scenario, section):
            tree[section].pop("seed", None)
    return yaml.safe_dump(tree, sort_keys=False)


def _get_dotted(obj, dotted: str):
    for part in dotted.split("."):
        if not hasattr(obj, part):
            return None
        obj = getattr(obj, part)
    return obj


def _check_sizes(scenario: SensingAndControlConfig):
    owner = type(scenario).__name__
    for dotted, limit, reason in SIZE_LIMITS:
        value = _get_dotted(scenario, dotted)
        if value is not None and value > limit:
            raise ValueError(
                f"{owner}.{dotted} must be at most {limit:g}, got {value!r}: {reason}"
            )


def check_simulator_config(config: SimulatorConfig, owner: str = "SimulatorConfig"):
    """Raises ``ValueError`` naming the field of a ``SimulatorConfig`` that
    would make a run fail or never finish.

    Args:
        config: Drake's ``SimulatorConfig``.
        owner: the name the error gives the config (e.g.
            ``CoastlineTrackingScenario.simulator``).
    """
    schemes = GetIntegrationSchemes()
    require(
        config.integration_scheme in schemes,
        owner,
        "integration_scheme",
        config.integration_scheme,
        f"one of {schemes}",
    )
    require(
        math.isfinite(config.max_step_size)
        and config.max_step_size >= _MIN_MAX_STEP_SIZE,
        owner,
        "max_step_size",
        config.max_step_size,
        f"finite and at least {_MIN_MAX_STEP_SIZE:g} s",
    )
    require(
        math.isfinite(config.accuracy) and config.accuracy > 0,
        owner,
        "accuracy",
        config.accuracy,
        "positive and finite",
    )
    require(
        math.isfinite(config.start_time) and config.start_time >= 0,
        owner,
        "start_time",
        config.start_time,
        "finite and non-negative [s]",
    )
    require(
        math.isfinite(config.target_realtime_rate) and config.target_realtime_rate >= 0,
        owner,
        "target_realtime_rate",
        config.target_realtime_rate,
        "finite and non-negative (0 for as fast as possible)",
    )


def LoadScenario(
    *,
    filename: str | pathlib.Path | None = None,
    data: str | list[str] | None = None,
    scenario_type: type[SensingAndControlConfig] = CoastlineTrackingScenario,
) -> SensingAndControlConfig:
    """The default scenario, overridden by a YAML file, then YAML strings.

    Args:
        filename: a YAML file of the scenario's fields (any subset).
        data: a YAML string, or a list of them applied in order (as
            :func:`overrides_to_yaml` makes from ``KEY=VALUE`` overrides).
        scenario_type: ``CoastlineTrackingScenario`` or
            ``DeformableTargetScenario`` (:mod:`diagrams.scenarios`).

    A relative ``coastline.shoreline_file`` is taken from the scenario
    file's folder (from the working folder in ``data``) and kept absolute.

    Raises:
        ValueError: naming the field, for an unknown key, a value of the
            wrong type or out of range, a size beyond :data:`SIZE_LIMITS`,
            a simulator setting :func:`check_simulator_config` refuses, a
            section seed the top-level seed would override; naming the
            file, for a file that is missing or unreadable; naming the line,
            for a YAML syntax error.
    """
    scenario = scenario_type()
    if filename is not None:
        path = pathlib.Path(filename)
        if not path.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise ValueError(f"scenario file {str(path)!r} {what}")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"scenario file {str(path)!r}: {error}") from None
        scenario = _load_document(scenario, text, str(path), path.parent)
    for document in [data] if isinstance(data, str) else data or []:
        scenario = _load_document(scenario, document, "overrides")
    _check_sizes(scenario)
    scenario = _revalidate(scenario)
    check_simulator_config(scenario.simulator, f"{scenario_type.__name__}.simulator")
    return scenario


def ScenarioYaml(scenario: SensingAndControlConfig) -> str:
    """The scenario as YAML that :func:`LoadScenario` reads back.

    The seeds of :data:`SEEDED_SECTIONS` are left out: the top-level
    ``seed`` overrides them, so it alone is the seed in effect.
    """
    return _without_overridden_seeds(yaml_dump_typed(scenario), scenario)


def SaveScenario(scenario: SensingAndControlConfig, filename: str | pathlib.Path):
    """Writes :func:`ScenarioYaml` to a file."""
    pathlib.Path(filename).write_text(ScenarioYaml(scenario))


def overrides_to_yaml(assignments: list[str]) -> list[str]:
    """``["mpc.horizon=12", "seed=3"]`` -> YAML documents for LoadScenario.

    Values are YAML scalars or flow sequences (``wind_W=[1, 0, 0]``). An
    argument without ``=`` must be a YAML mapping itself (``"mpc: {horizon:
    12}"``). The ``KEY=VALUE`` assignments make one nested document,
    applied last.

    Raises:
        ValueError: naming the override, for one that is neither
            ``KEY=VALUE`` nor a YAML mapping, a bad key or two that
            conflict.
    """
    documents, tree = [], {}
    for assignment in assignments:
        if "=" not in assignment:
            if not isinstance(_parse(assignment, f"override {assignment!r}"), dict):
                raise ValueError(
                    f"override {assignment!r} needs KEY=VALUE (e.g. "
                    f"{assignment.strip() or 'duration'}=...), or a YAML mapping"
                )
            documents.append(assignment)
            continue
        key, value = assignment.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ValueError(f"bad override key {key!r} in {assignment!r}")
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"override {assignment!r} conflicts with another")
        if isinstance(node.get(parts[-1]), dict):
            raise ValueError(f"override {assignment!r} conflicts with another")
        node[parts[-1]] = value.strip()

    def emit(node, indent):
        lines = []
        for key, value in node.items():
            if isinstance(value, dict):
                lines.append(f"{' ' * indent}{key}:")
                lines.extend(emit(value, indent + 2))
            else:
                lines.append(f"{' ' * indent}{key}: {value}")
        return lines

    if tree:
        documents.append("\n".join(emit(tree, 0)))
    return documents
