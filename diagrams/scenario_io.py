"""Loading and saving scenarios as YAML, with errors that name the field.

:func:`LoadScenario` layers a YAML file and YAML override strings on a
scenario's defaults (``yaml_load_typed(defaults=...)``), then rebuilds the
whole tree so every config's checks run: an unknown key, a value of the
wrong type or out of range raises ``ValueError`` naming the field.
:func:`SaveScenario` writes what it reads back (``yaml_dump_typed``).
"""

import dataclasses
import pathlib
import typing

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from diagrams.scenarios import CoastlineTrackingScenario, SensingAndControlConfig

__all__ = ["LoadScenario", "SaveScenario", "overrides_to_yaml"]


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


def _check_document(node, schema, path: str):
    """Names the first unknown key or wrongly typed value of a YAML tree.

    pydrake's loader says that a string is no float, but not where; this
    walk over the parsed document and the scenario's schema says where.
    """
    if schema is float or schema is int:
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise ValueError(f"{path} must be a number, got {node!r}")
        if schema is int and isinstance(node, float) and not node.is_integer():
            raise ValueError(f"{path} must be an integer, got {node!r}")
        return
    if schema is bool:
        if not isinstance(node, bool):
            raise ValueError(f"{path} must be true or false, got {node!r}")
        return
    if schema is str:
        if not isinstance(node, str):
            raise ValueError(f"{path} must be a string, got {node!r}")
        return
    if typing.get_origin(schema) is list:
        if not isinstance(node, list):
            raise ValueError(f"{path} must be a list, got {node!r}")
        (item,) = typing.get_args(schema)
        for i, value in enumerate(node):
            _check_document(value, item, f"{path}[{i}]")
        return
    fields = _field_types(schema)
    if fields:
        if not isinstance(node, dict):
            raise ValueError(f"{path} must be a mapping of fields, got {node!r}")
        for key, value in node.items():
            if key not in fields:
                raise ValueError(
                    f"{path}.{key} is not a field of {schema.__name__}; "
                    f"its fields are {sorted(fields)}"
                )
            _check_document(value, fields[key], f"{path}.{key}")


def _load_document(scenario: SensingAndControlConfig, text: str, origin: str):
    tree = yaml.safe_load(text)
    if tree is None:
        return scenario
    _check_document(tree, type(scenario), f"{type(scenario).__name__} ({origin})")
    return yaml_load_typed(data=text, defaults=scenario)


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

    Raises:
        ValueError: naming the field, for an unknown key, a value of the
            wrong type or out of range, or a missing file.
    """
    scenario = scenario_type()
    if filename is not None:
        path = pathlib.Path(filename)
        if not path.is_file():
            raise ValueError(f"scenario file {str(path)!r} does not exist")
        scenario = _load_document(scenario, path.read_text(), str(path))
    for document in [data] if isinstance(data, str) else data or []:
        scenario = _load_document(scenario, document, "overrides")
    return _revalidate(scenario)


def SaveScenario(scenario: SensingAndControlConfig, filename: str | pathlib.Path):
    """Writes the scenario as YAML that :func:`LoadScenario` reads back."""
    pathlib.Path(filename).write_text(yaml_dump_typed(scenario))


def overrides_to_yaml(assignments: list[str]) -> list[str]:
    """``["mpc.horizon=12", "seed=3"]`` -> YAML documents for LoadScenario.

    Values are YAML scalars or flow sequences (``wind_W=[1, 0, 0]``). An
    argument without ``=`` is taken as a YAML document itself. The
    ``KEY=VALUE`` assignments make one nested document, applied last.
    """
    documents, tree = [], {}
    for assignment in assignments:
        if "=" not in assignment:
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
