"""Reading MATLAB ``.mat`` files with errors that name the file and the variables."""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any

from workbench.errors import WorkbenchError

__all__ = ["load_mat"]


def load_mat(path: str | PathLike[str], required: Sequence[str]) -> dict[str, Any]:
    """``scipy.io.loadmat`` that checks the variables a reader needs.

    Raises
    ------
    WorkbenchError
        When the file is missing, not a MAT file, or lacks a ``required`` variable
        (the message lists the variables it has).
    """
    import scipy.io as sio

    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("MAT file not found", path=p)
    try:
        d = sio.loadmat(p)
    except Exception as e:  # scipy raises many types for corrupt files
        raise WorkbenchError(f"not a readable MATLAB .mat file (v4-v7.2): {e}", path=p) from e
    have = sorted(k for k in d if not k.startswith("__"))
    missing = [k for k in required if k not in d]
    if missing:
        raise WorkbenchError(f"unexpected variables: lacks {missing}, has {have}; is this the "
                             "right kind of file?", path=p)
    return d
