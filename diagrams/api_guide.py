"""Writes the API guide, docs/api.md, from the code itself.

Run from the repository's root after changing a system's ports or a
factory's signature::

    python -m diagrams.api_guide

It rewrites ``docs/api.md`` and the picture of the closed-loop coastline
diagram, ``docs/coastline_diagram.svg`` (Drake's ``GetGraphvizString``,
laid out by Graphviz's ``dot`` through pydot). ``tests/test_api_guide.py``
checks that the committed guide is what this module writes.

The guide lists every Drake system that a module of ``systems/`` exports:
its import path, the first paragraph of its docstring, and its ports, read
from an instance (``diagrams/api_examples.py``'s :data:`EXAMPLE_SYSTEMS`
builds each with small arguments). A port's size is measured at two
vertex counts ``N`` and two contour sizes ``M``, so sizes that grow with
them read ``2N``, ``3M``; its units are the bracketed units (``[m/s]``)
that the docstrings give where they describe the port (the accessor's
first, then the class's and its bases'); ``optional`` comes from the
docstring's port diagram. Then
the public CamelCase functions of ``diagrams/`` (the factories first),
with their signatures.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import pathlib
import pkgutil
import re
import shutil
import sys
import warnings

import pydot
from pydrake.common import pretty_class_name
from pydrake.systems.framework import Diagram, LeafSystem, PortDataType

import diagrams
import systems
from diagrams.api_examples import EXAMPLE_SYSTEMS
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenarios import CoastlineTrackingScenario

__all__ = [
    "EXAMPLE_SYSTEMS",
    "FACTORY_PREFIXES",
    "PortEntry",
    "SystemEntry",
    "discover_systems",
    "describe_system",
    "api_markdown",
    "diagram_svg",
    "coastline_diagram_svg",
    "main",
]

# The vertex counts N and contour sizes M the systems are built with; a
# port's size is read at (N0, M0), (N0 + 1, M0) and (N0, M0 + 1).
_N0, _M0 = 4, 24

# Factories: the CamelCase functions of diagrams/ with these prefixes
# (Drake's naming of functions that build or add to a diagram).
FACTORY_PREFIXES = ("Make", "Add", "Build")

# Units as the docstrings write them: atoms, "a/b", "a^2", "a s^2/m^2".
_UNIT_ATOMS = r"(?:1|m|s|rad|N|px|Hz|kg|deg|normali[sz]ed|-)"
_UNIT = rf"{_UNIT_ATOMS}(?:\^\d)?(?:\s?[*/ ]\s?{_UNIT_ATOMS}(?:\^\d)?)*"
_UNITS = re.compile(rf"\[({_UNIT}(?:, {_UNIT})*)\]")
_LITERAL = re.compile(r"``.*?``", re.DOTALL)


@dataclasses.dataclass
class PortEntry:
    """One port of a system, as the guide shows it."""

    name: str
    direction: str  # "input" or "output"
    size: str  # "6", "2N", "3M", or "abstract `RigidTransform`"
    units: str  # from the docstrings, "" if they give none
    optional: bool  # marked "(optional)" in the port diagram
    accessor: str  # the method that returns the port, "" if none


@dataclasses.dataclass
class SystemEntry:
    """One system of systems/, as the guide shows it."""

    path: str  # import path, "systems.camera.DownwardCamera"
    summary: str  # the docstring's first paragraph, on one line
    constructor: str  # its signature, as code
    ports: list[PortEntry]


def discover_systems() -> dict[str, type]:
    """Every ``LeafSystem`` class that a module of ``systems/`` exports.

    Returns:
        The classes by import path (``"systems.camera.DownwardCamera"``),
        sorted; a template system appears as its default instantiation.
    """
    found = {}
    for info in sorted(pkgutil.iter_modules(systems.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"systems.{info.name}")
        for name in getattr(module, "__all__", []):
            value = getattr(module, name)
            if isinstance(value, type) and issubclass(value, LeafSystem):
                found[f"systems.{info.name}.{name}"] = value
    return found


def _type_name(cls: type) -> str:
    """A pydrake class's public name (``ImageRgba8U``, not its template's)."""
    module = sys.modules.get(cls.__module__)
    for name, value in vars(module).items() if module else ():
        if value is cls and name.isascii() and not name.startswith("_"):
            return name
    return pretty_class_name(cls)


def _ports(system):
    """``(direction, port)`` of every port, inputs first."""
    inputs = [
        ("input", system.get_input_port(i)) for i in range(system.num_input_ports())
    ]
    outputs = [
        ("output", system.get_output_port(i)) for i in range(system.num_output_ports())
    ]
    return inputs + outputs


def _abstract_type(system, direction, port) -> str:
    value = (
        system.AllocateInputAbstract(port) if direction == "input" else port.Allocate()
    )
    return _type_name(type(value.get_value()))


def _size_formula(sizes) -> str:
    """``a + b N + c M`` from the sizes at (N0, M0), (N0 + 1, M0), (N0, M0 + 1)."""
    base, at_next_N, at_next_M = sizes
    per_N, per_M = at_next_N - base, at_next_M - base
    constant = base - per_N * _N0 - per_M * _M0
    terms = [
        f"{coefficient if coefficient != 1 else ''}{symbol}"
        for coefficient, symbol in ((per_N, "N"), (per_M, "M"))
        if coefficient
    ]
    if constant or not terms:
        terms.append(str(constant))
    return " + ".join(terms)


def _accessors(system) -> dict[tuple[str, str], str]:
    """The project's ``get_*_port`` accessors (not Drake's indexed ones),
    by the ``(direction, name)`` of the port each returns."""
    names = {
        name
        for base in type(system).__mro__
        if not base.__module__.startswith("pydrake")
        for name in vars(base)
        if name.startswith("get_") and name.endswith("_port")
    }
    found = {}
    for name in sorted(names):
        port = getattr(system, name)()
        direction = "input" if "_input_" in name else "output"
        found.setdefault((direction, port.get_name()), name)
    return found


def _optional_ports(doc: str) -> set[str]:
    """Ports marked ``(optional)`` in a ``.. pydrake_system::`` diagram."""
    return set(re.findall(r"^\s*- (\w+) \(optional\)\s*$", doc, re.MULTILINE))


def _clause(doc: str, name: str, others) -> str:
    """The text that describes port ``name`` in a docstring: from a
    ``name`` literal (or a ``name:`` entry of a Ports section) to the end
    of its sentence, clause or entry, or to the next port's name."""
    start = re.search(rf"``{name}``", doc) or re.search(
        rf"^\s+(?:\w+, )*{name}(?:, \w+)*:\s", doc, re.MULTILINE
    )
    if start is None:
        return ""
    rest = doc[start.end() :]
    ends = [len(rest)]
    for pattern in (r";", r"\.\s", r"\n\s*\n", r"\n\s+(?:\w+, )*\w+: "):
        match = re.search(pattern, rest)
        if match:
            ends.append(match.start())
    for other in others:
        match = re.search(rf"``{other}``", rest)
        if match:
            ends.append(match.start())
    return rest[: min(ends)]


def _units(texts, name: str, others) -> str:
    """The bracketed units of the first text that describes ``name`` with
    units, joined (``"m/s, rad/s"``); "" if none does."""
    for text in texts:
        clause = " ".join(_LITERAL.sub("", _clause(text, name, others)).split())
        units = []
        for match in _UNITS.finditer(clause):
            for unit in match.group(1).split(", "):
                if unit not in units:
                    units.append(unit)
        if units:
            return ", ".join(units)
    return ""


def _docstrings(cls: type) -> list[str]:
    """The class's docstring and its project bases' (not Drake's)."""
    return [
        inspect.cleandoc(base.__doc__)
        for base in cls.__mro__
        if base.__doc__ and not base.__module__.startswith("pydrake")
    ]


def _summary(doc: str) -> str:
    """The first paragraph on one line, Sphinx roles and literals as
    Markdown code."""
    text = " ".join(doc.strip().split("\n\n")[0].split())
    text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", text)
    return re.sub(r"``(.+?)``", r"`\1`", text)


def describe_system(path: str, cls: type) -> SystemEntry:
    """Builds the system (:data:`EXAMPLE_SYSTEMS`) and reads its ports.

    Raises:
        KeyError: naming the system if :data:`EXAMPLE_SYSTEMS` cannot build
            it (a new system needs an entry there).
    """
    if path not in EXAMPLE_SYSTEMS:
        raise KeyError(
            f"{path} has no entry in diagrams.api_examples.EXAMPLE_SYSTEMS: add "
            "one that builds it from small arguments (N vertices, M contour "
            "points)"
        )
    make = EXAMPLE_SYSTEMS[path]
    variants = [make(_N0, _M0), make(_N0 + 1, _M0), make(_N0, _M0 + 1)]
    system = variants[0]
    docs = _docstrings(cls)
    optional = set().union(*(_optional_ports(doc) for doc in docs))
    accessors = _accessors(system)
    ports = _ports(system)
    names = [port.get_name() for _, port in ports]
    entries = []
    for k, (direction, port) in enumerate(ports):
        name = port.get_name()
        if port.get_data_type() == PortDataType.kAbstractValued:
            size = f"abstract `{_abstract_type(system, direction, port)}`"
        else:
            size = _size_formula([_ports(v)[k][1].size() for v in variants])
        accessor = accessors.get((direction, name), "")
        accessor_doc = getattr(type(system), accessor).__doc__ if accessor else None
        texts = [inspect.cleandoc(accessor_doc)] if accessor_doc else []
        others = [other for other in names if other != name]
        entries.append(
            PortEntry(
                name=name,
                direction=direction,
                size=size,
                units=_units(texts + docs, name, others),
                optional=name in optional,
                accessor=accessor,
            )
        )
    constructor = _constructor_signature(path.rsplit(".", 1)[1], cls)
    return SystemEntry(path, _summary(docs[0]), constructor, entries)


def _short_annotation(annotation) -> str:
    text = (
        annotation
        if isinstance(annotation, str)
        else inspect.formatannotation(annotation)
    )
    return re.sub(r"\b(?:\w+\.)+(\w+)", r"\1", text)


def _signature(name: str, signature: inspect.Signature) -> str:
    """A signature as code, one parameter a line, annotations short."""
    lines = []
    star_done = False
    for parameter in signature.parameters.values():
        if parameter.kind == parameter.KEYWORD_ONLY and not star_done:
            lines.append("*")
            star_done = True
        text = parameter.name
        if parameter.kind == parameter.VAR_POSITIONAL:
            text, star_done = f"*{text}", True
        elif parameter.kind == parameter.VAR_KEYWORD:
            text = f"**{text}"
        if parameter.annotation is not parameter.empty:
            text += f": {_short_annotation(parameter.annotation)}"
        if parameter.default is not parameter.empty:
            separator = " = " if parameter.annotation is not parameter.empty else "="
            default = parameter.default
            shown = default.__name__ if isinstance(default, type) else repr(default)
            text += f"{separator}{shown}"
        lines.append(text)
    returns = ""
    if signature.return_annotation is not signature.empty:
        returns = f" -> {_short_annotation(signature.return_annotation)}"
    if not lines:
        return f"{name}(){returns}"
    inner = "".join(f"\n    {line}," for line in lines)
    return f"{name}({inner}\n){returns}"


def _constructor_signature(name: str, cls: type) -> str:
    """How a system is built: ``__init__``, or a template system's
    ``_construct`` without its scalar ``converter``."""
    construct = getattr(cls, "_construct", None)
    signature = inspect.signature(construct or cls.__init__)
    parameters = [
        parameter
        for parameter in list(signature.parameters.values())[1:]
        if not (construct and parameter.name == "converter")
    ]
    return _signature(
        name,
        signature.replace(parameters=parameters, return_annotation=signature.empty),
    )


def _diagram_functions():
    """``(module, name, function)`` of the public CamelCase functions of
    the modules of ``diagrams/``, sorted by module and name."""
    found = []
    for info in sorted(pkgutil.iter_modules(diagrams.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"diagrams.{info.name}")
        for name in sorted(getattr(module, "__all__", [])):
            value = getattr(module, name)
            if inspect.isfunction(value) and name[0].isupper():
                found.append((module.__name__, name, value))
    return found


def _port_table(entry: SystemEntry) -> list[str]:
    lines = [
        "| port | direction | size | units | accessor |",
        "|---|---|---|---|---|",
    ]
    for port in entry.ports:
        name = f"`{port.name}`" + (" (optional)" if port.optional else "")
        accessor = f"`{port.accessor}()`" if port.accessor else ""
        lines.append(
            f"| {name} | {port.direction} | {port.size} | {port.units} | {accessor} |"
        )
    return lines


def api_markdown() -> str:
    """The text of docs/api.md."""
    lines = [
        "<!-- Written by `python -m diagrams.api_guide`: edit the code's "
        "docstrings and rerun it, not this file. -->",
        "",
        "# API guide",
        "",
        "The Drake systems of `systems/` with their ports, and the functions "
        "of `diagrams/` that build and run diagrams from them. Sizes in `N` "
        "are per polygon vertex (`ExtractorConfig.num_vertices`), in `M` per "
        "contour point (`vision.contours.num_contour_points`); an abstract "
        "port carries the named type. Units are SI (normalized image "
        "coordinates are `normalized`); an unconnected optional input has "
        "the default its system's docstring gives.",
        "",
        "![The closed-loop coastline diagram](coastline_diagram.svg)",
        "",
        "*The closed loop of `MakeCoastlineTrackingDiagram` (the default "
        "`CoastlineTrackingScenario`, headless, no video), drawn by Drake's "
        "`GetGraphvizString`.*",
        "",
        "## Systems",
        "",
    ]
    for path, cls in discover_systems().items():
        entry = describe_system(path, cls)
        lines += [f"### `{entry.path}`", "", entry.summary, ""]
        lines += ["```python", entry.constructor, "```", ""]
        lines += _port_table(entry) + [""]
    functions = _diagram_functions()
    for title, chosen in (
        (
            "Diagram factories",
            [f for f in functions if f[1].startswith(FACTORY_PREFIXES)],
        ),
        (
            "Scenarios, runs and outputs",
            [f for f in functions if not f[1].startswith(FACTORY_PREFIXES)],
        ),
    ):
        lines += [f"## {title}", ""]
        for module, name, function in chosen:
            lines += [
                f"### `{module}.{name}`",
                "",
                _summary(inspect.getdoc(function) or ""),
                "",
                "```python",
                _signature(name, inspect.signature(function)),
                "```",
                "",
            ]
    return "\n".join(lines).rstrip() + "\n"


def diagram_svg(diagram: Diagram, max_depth: int = 1) -> str:
    """A diagram drawn by Graphviz from Drake's ``GetGraphvizString``.

    Args:
        diagram: the diagram.
        max_depth: how many levels of nested diagrams to open.

    Returns:
        The SVG text.

    Raises:
        RuntimeError: if Graphviz's ``dot`` is not installed.
    """
    if shutil.which("dot") is None:
        raise RuntimeError(
            "Graphviz's dot is not installed (Debian: apt-get install graphviz)"
        )
    with warnings.catch_warnings():
        # pydot's parser still calls pyparsing's deprecated camelCase names.
        warnings.simplefilter("ignore", DeprecationWarning)
        (graph,) = pydot.graph_from_dot_data(diagram.GetGraphvizString(max_depth))
    return graph.create_svg().decode()


def coastline_diagram_svg() -> str:
    """The guide's picture: the default coastline loop, headless."""
    built = MakeCoastlineTrackingDiagram(
        CoastlineTrackingScenario(), record_video=False
    )
    return diagram_svg(built.diagram)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--docs",
        type=pathlib.Path,
        default=pathlib.Path("docs"),
        help="the folder of api.md and coastline_diagram.svg (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    args.docs.mkdir(parents=True, exist_ok=True)
    (args.docs / "api.md").write_text(api_markdown())
    (args.docs / "coastline_diagram.svg").write_text(coastline_diagram_svg())
    print(f"wrote {args.docs / 'api.md'} and {args.docs / 'coastline_diagram.svg'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
