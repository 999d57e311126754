"""Command-line plumbing the study examples share."""

import argparse

from studies.runner import AvailableCores

__all__ = ["HelpFormatter", "add_cluster_arguments"]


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
