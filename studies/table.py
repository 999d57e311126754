"""A study's table of results: one Parquet file per finished session.

Each row is written the moment its session finishes, to a temporary name
in the same folder, flushed to disk and renamed (an atomic replace): a
study killed at any instant leaves whole rows and, at worst, a temporary
file that no reader takes for a row and the next run removes. The table
is read with pandas (:meth:`ResultTable.Read`).
"""

import dataclasses
import os
import pathlib

import pandas as pd

from studies.sessions import SessionRow

__all__ = ["ResultTable"]

_SUFFIX = ".parquet"
_TEMPORARY = ".tmp"


class ResultTable:
    """The rows of a study folder, ``FOLDER/rows/SESSION_ID.parquet``.

    Args:
        folder: the study folder (created on the first write).
    """

    def __init__(self, folder: str | pathlib.Path):
        self.folder = pathlib.Path(folder)
        self.rows_folder = self.folder / "rows"

    def RemoveTemporaryFiles(self) -> int:
        """Removes the half-written rows a killed run left; returns their
        count."""
        if not self.rows_folder.is_dir():
            return 0
        leftovers = list(self.rows_folder.glob(f".*{_SUFFIX}{_TEMPORARY}"))
        for path in leftovers:
            path.unlink()
        return len(leftovers)

    def RowFiles(self) -> list[pathlib.Path]:
        """The finished rows' files, sorted by session id."""
        if not self.rows_folder.is_dir():
            return []
        return sorted(
            p
            for p in self.rows_folder.glob(f"*{_SUFFIX}")
            if not p.name.startswith(".")
        )

    def Statuses(self) -> dict[str, str]:
        """``{session_id: status}`` of the finished rows."""
        return {
            p.stem: pd.read_parquet(p, columns=["status"]).iat[0, 0]
            for p in self.RowFiles()
        }

    def Write(self, row: SessionRow) -> pathlib.Path:
        """Writes one row atomically; replaces an earlier row of the same
        session. Returns its file."""
        self.rows_folder.mkdir(parents=True, exist_ok=True)
        path = self.rows_folder / f"{row.session_id}{_SUFFIX}"
        temporary = self.rows_folder / f".{path.name}{_TEMPORARY}"
        frame = pd.DataFrame([dataclasses.asdict(row)])
        with open(temporary, "wb") as handle:
            frame.to_parquet(handle, index=False)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
        return path

    def Read(self) -> pd.DataFrame:
        """Every finished row, one per session, sorted by session id; an
        empty frame with the row's columns if there is none."""
        files = self.RowFiles()
        if not files:
            return pd.DataFrame(
                columns=[field.name for field in dataclasses.fields(SessionRow)]
            )
        return pd.concat([pd.read_parquet(p) for p in files], ignore_index=True)
