"""Command-line plumbing the study examples share."""

import argparse
import pathlib

from studies.runner import AvailableCores, RunStudy
from studies.table import ResultTable

__all__ = [
    "HelpFormatter",
    "add_cluster_arguments",
    "add_study_arguments",
    "RunStudyRows",
]


class HelpFormatter(
    argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter
):
    """Shows every flag's default and keeps the docstring's layout."""


def add_cluster_arguments(parser: argparse.ArgumentParser):
    """``--processes`` (the local cluster's workers) and ``--scheduler``."""
    parser.add_argument(
        "--processes",
        type=int,
        default=AvailableCores(),
        help="worker processes of the local Dask cluster, one thread each; "
        "the default is this machine's core count",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler (e.g. tcp://host:8786); "
        "None starts a local one",
    )


def add_study_arguments(parser: argparse.ArgumentParser, output_dir: str, what: str):
    """The flags every study example has: the cluster's
    (:func:`add_cluster_arguments`) and ``--output-dir``, by default
    ``output_dir``; ``what`` says what is written there (its help)."""
    add_cluster_arguments(parser)
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path(output_dir),
        help=what,
    )


def RunStudyRows(sessions, args: argparse.Namespace, name: str):
    """Runs ``sessions`` into ``args.output_dir`` on the cluster of
    :func:`add_cluster_arguments`'s flags; returns the folder's result
    table (a ``pandas.DataFrame``) indexed by ``session_id``."""
    RunStudy(
        list(sessions),
        args.output_dir,
        scheduler=args.scheduler,
        workers=args.processes,
        name=name,
    )
    return ResultTable(args.output_dir).Read().set_index("session_id")
