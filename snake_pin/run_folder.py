"""The output folder of a run: refused when it holds files, unless overwriting a run.

A run (``snake-pin simulate --out DIR``, ``examples/paper_section6.py --out DIR``) writes
its files into DIR and lists each one, as it is written, in the manifest
``DIR/.snake_pin_run`` (JSON: ``{"outputs": [names]}``). :func:`prepare_run_folder`
refuses a DIR that holds anything, unless ``overwrite``: then it deletes the files the
manifest lists (and the manifest, and the temporary file of an atomic write of one of them
that a killed run left), and nothing else; a DIR that still holds other files
(written by hand, or by a command that does not list its outputs) is refused, so that a
new run is never mixed with files it did not write. :func:`record_outputs` adds files
written into DIR by a later command (e.g. a replay or a video of the run), so that the
next ``overwrite`` removes them too.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from .errors import RunFolderError
from .io import atomic_write_text

__all__ = ["MANIFEST", "prepare_run_folder", "record_outputs", "run_outputs"]

#: The manifest's file name, inside a run's folder.
MANIFEST = ".snake_pin_run"


def run_outputs(folder: str | os.PathLike) -> list[str]:
    """The names the manifest of ``folder`` lists ([] without a readable manifest)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    names = data.get("outputs") if isinstance(data, dict) else None
    if not isinstance(names, list):
        return []
    # plain names only: a manifest can never make us delete outside its folder
    return [n for n in names if isinstance(n, str) and n and Path(n).name == n and n != ".."]


def record_outputs(folder: str | os.PathLike, paths: Iterable[str | os.PathLike]) -> None:
    """Add ``paths`` (files directly inside ``folder``) to its manifest.

    Raises:
        RunFolderError: A path that is not directly inside ``folder``.
    """
    folder = Path(folder)
    names = run_outputs(folder)
    for p in paths:
        p = Path(p)
        if p.parent.resolve() != folder.resolve():
            raise RunFolderError(f"{p}: not a file of the run folder {folder}", str(folder))
        if p.name not in names:
            names.append(p.name)
    atomic_write_text(folder / MANIFEST, json.dumps({"outputs": names}, indent=1) + "\n")


def _temporary_of(name: str, outputs: set[str]) -> bool:
    """Whether ``name`` is the temporary file of an atomic write of one of ``outputs``
    (``.<output>.<random>.tmp``, :func:`snake_pin.io.atomic_write`): a run killed while it
    wrote that output (SIGKILL, out of memory) leaves it behind."""
    return name.endswith(".tmp") and any(name.startswith(f".{o}.") for o in outputs)


def prepare_run_folder(folder: str | os.PathLike, overwrite: bool = False) -> Path:
    """Create ``folder`` for a new run, empty (the run's first :func:`record_outputs` writes
    its manifest); see the module docstring.

    Args:
        folder: The run's output folder (created with its parents).
        overwrite: Delete the previous run's files (those its manifest lists).

    Returns:
        The folder.

    Raises:
        RunFolderError: ``folder`` holds files and not ``overwrite``, or it holds files
            that no run wrote.
        OSError: ``folder`` cannot be created, or is a file.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    present = sorted(os.listdir(folder))
    if present and not overwrite:
        shown = ", ".join(present[:3]) + (", ..." if len(present) > 3 else "")
        raise RunFolderError(
            f"{folder} is not empty ({shown}): pass --overwrite to replace the previous "
            "run's files, or choose another output folder",
            str(folder),
        )
    ours = set(run_outputs(folder)) | {MANIFEST}
    foreign = [n for n in present if n not in ours and not _temporary_of(n, ours)]
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise RunFolderError(
            f"{folder} holds files that no run wrote ({shown}); --overwrite deletes only a "
            "run's own files: move them, or choose another output folder",
            str(folder),
        )
    for name in present:  # the manifest last: an interrupted deletion can be done again
        path = folder / name
        if name != MANIFEST and (path.is_file() or path.is_symlink()):
            path.unlink()
    (folder / MANIFEST).unlink(missing_ok=True)
    return folder
