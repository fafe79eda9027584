"""The output folder of a map: a manifest, one Parquet part per finished batch, the table.

Layout of ``DIR``::

    manifest.json          what was asked: scene, method, options, targets, and their hash
    parts/part-<start>-<stop>.parquet   one per finished batch (targets start .. stop-1)
    points.parquet         the whole table, sorted by target (written at the end)
    summary.json, *.png    written at the end

A part is written to a temporary name and renamed, so a killed run leaves
only whole parts; the part names say which targets they hold, so resuming
needs no index file. A run whose hash differs from the folder's manifest is
refused (:class:`~vgt.errors.RunMismatchError`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, RunMismatchError

__all__ = ["RunStore", "canonical"]

_PART = re.compile(r"^part-(\d{12})-(\d{12})\.parquet$")


def canonical(value: Any) -> Any:
    """A JSON-ready, deterministic form of scenes, dataclasses, arrays and numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {
            f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init
        }
        kind = getattr(value, "kind", None)
        return {"kind": kind, **out} if isinstance(kind, str) else out
    if isinstance(value, np.ndarray):
        return canonical(value.tolist())
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [canonical(v) for v in value]
    if isinstance(value, np.generic):
        return canonical(value.item())
    if isinstance(value, float):
        return repr(value)  # exact, and inf/nan stay JSON-safe
    return value


class RunStore:
    """The folder of one map run.

    Parameters
    ----------
    folder : path
    request : dict
        What the run asks (scene, method, options, targets), in
        :func:`canonical` form; its hash identifies the run.
    """

    def __init__(self, folder, request: dict[str, Any]):
        self.folder = Path(folder)
        self.request = request
        text = json.dumps(request, sort_keys=True)
        self.hash = hashlib.sha256(text.encode()).hexdigest()
        self.parts = self.folder / "parts"

    @property
    def manifest_path(self) -> Path:
        """``DIR/manifest.json``."""
        return self.folder / "manifest.json"

    def open(self, resume: bool) -> None:
        """Create the folder, or check that its earlier run is this one.

        Raises
        ------
        RunMismatchError
            The folder's manifest has another hash (what differs is named), or
            it holds a run and ``resume`` is false.
        InputError
            The folder exists and is not a folder.
        """
        if self.folder.exists() and not self.folder.is_dir():
            raise InputError("out", str(self.folder), "exists and is not a folder")
        if self.manifest_path.exists():
            try:
                old = json.loads(self.manifest_path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as err:
                raise RunMismatchError(str(self.folder), ["unreadable manifest"]) from err
            if old.get("hash") != self.hash:
                req = old.get("request", {})
                diff = [k for k in sorted(self.request) if req.get(k) != self.request[k]]
                raise RunMismatchError(str(self.folder), diff or ["format"])
            if not resume:
                raise RunMismatchError(str(self.folder), ["no resume"])
        elif self.folder.exists() and self.parts.exists() and any(self.parts.iterdir()):
            raise RunMismatchError(str(self.folder), ["unknown run (parts without a manifest)"])
        self.parts.mkdir(parents=True, exist_ok=True)
        for tmp in self.parts.glob(".tmp-*"):  # a part a killed run was writing
            tmp.unlink()
        if not self.manifest_path.exists():
            self.write_json_file(self.manifest_path, {"hash": self.hash, "request": self.request})

    def done(self, n: int) -> np.ndarray:
        """Bool array (n,): targets held by a finished part."""
        mask = np.zeros(n, dtype=bool)
        for p in self.parts.iterdir():
            m = _PART.match(p.name)
            if m:
                mask[int(m.group(1)) : int(m.group(2))] = True
        return mask

    def write_part(self, start: int, stop: int, data: bytes) -> Path:
        """Write one finished batch, Parquet bytes (atomically); return its path."""
        final = self.parts / f"part-{start:012d}-{stop:012d}.parquet"
        tmp = self.parts / f".tmp-{final.name}"
        tmp.write_bytes(data)
        os.replace(tmp, final)
        return final

    def read_all(self):
        """Every part as one pyarrow Table, sorted by ``target_index``."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        files = sorted(p for p in self.parts.iterdir() if _PART.match(p.name))
        table = pa.concat_tables([pq.read_table(p) for p in files])
        return table.sort_by("target_index")

    def write_table(self, table, name: str = "points.parquet") -> Path:
        """Write the whole table to ``DIR/name`` (atomically)."""
        import pyarrow.parquet as pq

        path = self.folder / name
        tmp = self.folder / f".tmp-{name}"
        pq.write_table(table, tmp, use_dictionary=["status"])
        os.replace(tmp, path)
        return path

    def write_json(self, name: str, data: dict[str, Any], compact: bool = False) -> Path:
        """Write ``DIR/name`` as JSON (atomically); ``compact``: no indentation."""
        return self.write_json_file(self.folder / name, data, compact)

    @staticmethod
    def write_json_file(path: Path, data: dict[str, Any], compact: bool = False) -> Path:
        """Write ``data`` to ``path`` as JSON, atomically (a temporary file, then a rename)."""
        tmp = path.with_name(f".tmp-{path.name}")
        text = json.dumps(data, separators=(",", ":")) if compact else json.dumps(data, indent=1)
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
        return path
