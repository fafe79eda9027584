"""Writing a sampled motion to CSV or JSON: one mixin for every sampled result.

A class that has ``columns()`` (the header), ``table()`` (rows of floats) and
``to_dict()`` (the JSON form) gets :meth:`SampleFiles.write_csv`,
:meth:`SampleFiles.write_json` and :meth:`SampleFiles.write` (by suffix).
"""

from __future__ import annotations

import csv
import json
import math
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["SampleFiles", "csv_columns"]


def csv_columns(n_modules: int, force_margin: bool = False) -> list[str]:
    """Column names of the motion table (the documented CSV format).

    ``t``, then ``l<module>_<k>`` for every actuator (``l1_1, l1_2, l1_3, l2_1, ...``),
    then ``x<i>, y<i>, z<i>`` for every node, then ``clearance`` (to the obstacles)
    and ``self_clearance`` (between members of modules two or more apart), then,
    with ``force_margin`` (a scene with ``[loads] actuator_force_max``),
    ``force_margin`` (``actuator_force_max - max |f|``, force unit).
    """
    cols = ["t"]
    cols += [f"l{i + 1}_{k + 1}" for i in range(n_modules) for k in range(3)]
    cols += [f"{c}{i + 1}" for i in range(n_modules) for c in "xyz"]
    cols += ["clearance", "self_clearance"]
    return [*cols, "force_margin"] if force_margin else cols


class SampleFiles(ABC):
    """Mixin: the CSV and JSON files of a sampled motion (:class:`Motion`, ``Trajectory``)."""

    @abstractmethod
    def columns(self) -> list[str]:
        """Column names of :meth:`table`."""

    @abstractmethod
    def table(self) -> Any:
        """Rows of floats, shape (m, len(columns()))."""

    @abstractmethod
    def to_dict(self) -> dict:
        """The JSON form."""

    def self_clearance_column(self, k: int) -> np.ndarray:
        """The samples' self-clearance (k,); NaN where a motion carries none."""
        own = getattr(self, "self_clearance", None)
        return np.full(k, np.nan) if own is None or np.size(own) != k else np.asarray(own)

    def force_margin_parts(self, k: int) -> list[np.ndarray]:
        """``[force_margin]`` (k,) of a result that carries one (a force limit), else ``[]``."""
        own = getattr(self, "force_margin", None)
        return [] if own is None else [np.asarray(own, dtype=float).reshape(k)]

    def write_csv(self, path: str | Path) -> None:
        """Write :meth:`table` with a header row (``inf`` clearance without obstacles)."""
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns())
            for row in self.table():
                w.writerow([repr(float(x)) if math.isfinite(x) else "inf" for x in row])

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")

    def write(self, path: str | Path) -> None:
        """Write CSV or JSON, chosen by the suffix (``.csv`` or ``.json``)."""
        suffix = Path(path).suffix.lower()
        if suffix == ".csv":
            self.write_csv(path)
        elif suffix == ".json":
            self.write_json(path)
        else:
            raise InputError("out", str(path), "expected a .csv or .json file name")
