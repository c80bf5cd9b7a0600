"""A plain folder of images without labels (for running detectors, labelling)."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from workbench.annotation import Annotation
from workbench.datasets._common import FileDataset, image_size
from workbench.errors import WorkbenchError
from workbench.imageio import IMAGE_SUFFIXES, is_image_file

__all__ = ["load_folder"]


def load_folder(root: str | PathLike[str], *, recursive: bool = True) -> FileDataset:
    """All image files under ``root`` (sorted), with empty annotations.

    Parameters
    ----------
    root : path
    recursive : bool
        Also look in subfolders.

    Returns
    -------
    FileDataset
        ``file_name`` relative to ``root``; sizes from the image headers.
    """
    r = Path(root)
    if not r.is_dir():
        raise WorkbenchError("image folder not found", path=r)
    it = r.rglob("*") if recursive else r.iterdir()
    files = sorted(p for p in it if p.is_file() and is_image_file(p))
    if not files:
        raise WorkbenchError(f"no image files ({', '.join(IMAGE_SUFFIXES)}) in the folder",
                             path=r)
    anns = []
    for f in files:
        w, h = image_size(f)
        anns.append(Annotation(str(f.relative_to(r)), w, h))
    return FileDataset(anns, files, name=f"folder:{r}")
