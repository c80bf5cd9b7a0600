"""Reading and writing images at the I/O edge: everything inside is RGB uint8.

Grayscale, RGBA and 16-bit files are converted (gray replicated to three
channels, alpha dropped, 16-bit scaled to 8-bit); anything that is not an image
raises :class:`~workbench.errors.WorkbenchError` naming the file.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import cv2
import numpy as np

from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_bytes

__all__ = ["IMAGE_SUFFIXES", "read_image", "write_image", "as_rgb_uint8", "is_image_file"]

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm")


def is_image_file(path: str | PathLike[str]) -> bool:
    """True when the file name has an image suffix (the content is not checked)."""
    return Path(path).suffix.lower() in IMAGE_SUFFIXES


def as_rgb_uint8(image: np.ndarray, *, source: str | None = None) -> np.ndarray:
    """Convert an array to ``(H, W, 3)`` uint8 RGB.

    Parameters
    ----------
    image : (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) ndarray
        uint8, uint16 (scaled by 1/257) or float in [0, 1].
    source : str, optional
        File name used in error messages.

    Examples
    --------
    >>> as_rgb_uint8(np.zeros((2, 3), np.uint16)).shape
    (2, 3, 3)
    """
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise WorkbenchError(
            f"image must be (H, W), (H, W, 3) or (H, W, 4), got shape {a.shape}", path=source
        )
    a = a[:, :, :3]
    if a.dtype == np.uint8:
        pass
    elif a.dtype == np.uint16:
        a = (a.astype(np.uint32) * 255 // 65535).astype(np.uint8)
    elif np.issubdtype(a.dtype, np.floating):
        a = np.clip(np.nan_to_num(a) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    elif a.dtype == bool:
        a = a.astype(np.uint8) * 255
    else:
        raise WorkbenchError(f"unsupported image dtype {a.dtype}", path=source)
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise WorkbenchError(f"image is empty (shape {a.shape})", path=source)
    return np.ascontiguousarray(a)


def read_image(path: str | PathLike[str]) -> np.ndarray:
    """Read an image file as ``(H, W, 3)`` uint8 RGB.

    Raises
    ------
    WorkbenchError
        When the file is missing, unreadable or not an image.
    """
    p = Path(path)
    if not p.is_file():
        raise WorkbenchError("image file not found", path=p)
    data = np.fromfile(p, dtype=np.uint8)
    if data.size == 0:
        raise WorkbenchError("image file is empty", path=p)
    bgr = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if bgr is None:
        raise WorkbenchError("not a readable image (corrupt or unsupported format)", path=p)
    if bgr.ndim == 3 and bgr.shape[2] == 4:
        bgr = cv2.cvtColor(bgr, cv2.COLOR_BGRA2BGR)
    if bgr.ndim == 3 and bgr.shape[2] == 3:
        bgr = bgr[:, :, ::-1]
    return as_rgb_uint8(bgr, source=str(p))


def write_image(path: str | PathLike[str], image: np.ndarray, *, quality: int = 95) -> Path:
    """Write an RGB image atomically; the format follows the suffix (.png, .jpg)."""
    p = Path(path)
    rgb = as_rgb_uint8(image, source=str(p))
    suffix = p.suffix.lower() or ".png"
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if suffix in (".jpg", ".jpeg") else []
    ok, buf = cv2.imencode(suffix, rgb[:, :, ::-1], params)
    if not ok:
        raise WorkbenchError(f"cannot encode image as {suffix}", path=p)
    atomic_write_bytes(p, buf.tobytes(), keep_previous=False)
    return p
