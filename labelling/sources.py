"""Where the frames to label come from: an image folder, a video file, a data set.

Every source is a sequence of named frames: ``len(source)``, ``source.names[i]``
(the COCO ``file_name`` the labels are stored under), ``source.image(i)`` as an
``(H, W, 3)`` uint8 RGB array and ``source.size(i)`` as ``(width, height)``.
Files that cannot be labelled (not images, unreadable) are skipped and listed in
``source.skipped`` with the reason, never silently dropped.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np

from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8, is_image_file, read_image

__all__ = [
    "Source",
    "FolderSource",
    "VideoSource",
    "DatasetSource",
    "ArraySource",
    "open_source",
    "VIDEO_SUFFIXES",
]

#: File suffixes opened as videos with ``cv2.VideoCapture``.
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")


class Source:
    """A sequence of named frames to label.

    Attributes
    ----------
    names : list of str
        Frame names, used as COCO ``file_name``.
    skipped : list of (str, str)
        ``(name, reason)`` of entries that were left out.
    description : str
        What the source is (folder, video, spec), for the status line.
    spec : str or None
        What :func:`open_source` opens again to get the same frames (an absolute
        folder or video path, a data set spec); None for frames in memory.
    """

    names: list[str]
    skipped: list[tuple[str, str]]
    description: str = "frames"
    spec: str | None = None

    def __len__(self) -> int:
        return len(self.names)

    def image(self, index: int) -> np.ndarray:  # pragma: no cover - abstract
        """Frame ``index`` as ``(H, W, 3)`` uint8 RGB."""
        raise NotImplementedError

    def size(self, index: int) -> tuple[int, int]:
        """``(width, height)`` of frame ``index`` in pixels."""
        h, w = self.image(index).shape[:2]
        return int(w), int(h)

    def path(self, index: int) -> Path | None:
        """The image file of frame ``index``, when it is one (else None)."""
        return None

    def annotations(self):
        """Labels that come with the source (a data set), else None."""
        return None

    def _check(self, index: int) -> int:
        n = len(self)
        if not -n <= index < n:
            raise WorkbenchError(f"frame index {index} out of range for {n} frames "
                                 f"of {self.description}")
        return index % n


class FolderSource(Source):
    """The image files of a folder, sorted by name.

    Parameters
    ----------
    folder : path
    recursive : bool
        Also take images of subfolders (names are relative paths).

    Files that are not images (by suffix) or whose header cannot be read are
    listed in :attr:`skipped`.
    """

    def __init__(self, folder: str | PathLike[str], *, recursive: bool = False) -> None:
        from PIL import Image, UnidentifiedImageError

        self.root = Path(folder)
        if not self.root.is_dir():
            raise WorkbenchError("image folder not found; give an existing folder of images",
                                 path=self.root)
        self.description = f"folder {self.root}"
        self.spec = str(self.root.absolute())
        self.names, self.skipped, self._sizes = [], [], []
        files = sorted(self.root.rglob("*") if recursive else self.root.iterdir())
        for p in files:
            if not p.is_file() or p.name.startswith("."):
                continue
            rel = p.relative_to(self.root).as_posix()
            if not is_image_file(p):
                if p.suffix.lower() not in (".json", ".bak", ".lock"):
                    self.skipped.append((rel, "not an image file (by its suffix)"))
                continue
            try:
                with Image.open(p) as im:
                    im.verify()
                with Image.open(p) as im:
                    size = (int(im.size[0]), int(im.size[1]))
            except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as e:
                self.skipped.append((rel, f"unreadable image ({type(e).__name__})"))
                continue
            self.names.append(rel)
            self._sizes.append(size)
        if not self.names:
            raise WorkbenchError(
                f"no readable images in the folder ({len(self.skipped)} files skipped); "
                f"expected {', '.join(('.jpg', '.png', '.bmp', '.tif'))} files",
                path=self.root)

    def image(self, index: int) -> np.ndarray:
        return read_image(self.root / self.names[self._check(index)])

    def size(self, index: int) -> tuple[int, int]:
        return self._sizes[self._check(index)]

    def path(self, index: int) -> Path:
        return self.root / self.names[self._check(index)]


class VideoSource(Source):
    """The frames of a video file, read with ``cv2.VideoCapture``.

    Parameters
    ----------
    path : path
        Any container/codec OpenCV's FFmpeg backend reads.
    step : int
        Take every ``step``-th frame.
    max_frames : int, optional
        Stop after this many frames.

    Frame ``i`` is named ``STEM_NNNNNN.png`` with ``NNNNNN`` the frame number in
    the video. The frames are decoded once and kept in memory (the videos of a
    labelling session are short; use ``step``/``max_frames`` for long ones).
    """

    def __init__(self, path: str | PathLike[str], *, step: int = 1,
                 max_frames: int | None = None) -> None:
        import cv2

        self.file = Path(path)
        if not self.file.is_file():
            raise WorkbenchError("video file not found", path=self.file)
        if step < 1:
            raise WorkbenchError(f"step must be >= 1, got {step}")
        cap = cv2.VideoCapture(str(self.file))
        if not cap.isOpened():
            raise WorkbenchError("cannot open video (unsupported codec or not a video)",
                                 path=self.file)
        self.description = f"video {self.file}"
        self.spec = str(self.file.absolute())
        self.names, self.skipped, self._frames = [], [], []
        k = 0
        try:
            while max_frames is None or len(self._frames) < max_frames:
                ok, bgr = cap.read()
                if not ok:
                    break
                if k % step == 0:
                    self._frames.append(np.ascontiguousarray(bgr[:, :, ::-1]))
                    self.names.append(f"{self.file.stem}_{k:06d}.png")
                k += 1
        finally:
            cap.release()
        if not self._frames:
            raise WorkbenchError("the video has no readable frames", path=self.file)

    def image(self, index: int) -> np.ndarray:
        return self._frames[self._check(index)]


class DatasetSource(Source):
    """The samples of a :class:`~workbench.datasets.base.Dataset`, with its labels."""

    def __init__(self, dataset: Dataset, *, description: str | None = None) -> None:
        if not isinstance(dataset, Dataset):
            raise WorkbenchError(f"dataset must be a workbench Dataset, got "
                                 f"{type(dataset).__name__}")
        self.dataset = dataset
        self.description = description or f"data set {dataset.name}"
        self.names = [a.file_name for a in dataset.annotations()]
        self.skipped = []
        if len(set(self.names)) != len(self.names):
            self.names = [f"{i:06d}_{Path(n).name}" for i, n in enumerate(self.names)]

    def image(self, index: int) -> np.ndarray:
        return self.dataset.image(self._check(index))

    def size(self, index: int) -> tuple[int, int]:
        a = self.dataset.annotation(self._check(index))
        return int(a.width), int(a.height)

    def path(self, index: int) -> Path | None:
        paths = getattr(self.dataset, "paths", None)
        return None if paths is None else Path(paths[self._check(index)])

    def annotations(self):
        return self.dataset.annotations()


class ArraySource(Source):
    """Frames held in memory (tests, notebooks, rendered sequences).

    Parameters
    ----------
    images : sequence of (H, W, 3) uint8 ndarray
    names : sequence of str, optional
        Default ``frame_000000.png``, ...
    """

    def __init__(self, images: Sequence[np.ndarray], names: Sequence[str] | None = None) -> None:
        self._frames = [as_rgb_uint8(im, source=f"frame {i}") for i, im in enumerate(images)]
        if not self._frames:
            raise WorkbenchError("images must hold at least one frame")
        self.names = (list(names) if names is not None
                      else [f"frame_{i:06d}.png" for i in range(len(self._frames))])
        if len(self.names) != len(self._frames) or len(set(self.names)) != len(self.names):
            raise WorkbenchError("names must be unique, one per image")
        self.skipped = []
        self.description = f"{len(self._frames)} frames in memory"

    def image(self, index: int) -> np.ndarray:
        return self._frames[self._check(index)]


def open_source(source) -> Source:
    """A :class:`Source` from a folder, a video, a data set spec, a Dataset or arrays.

    Parameters
    ----------
    source : Source, Dataset, path, str or sequence of ndarray
        An existing folder is an image folder; a file with a suffix of
        :data:`VIDEO_SUFFIXES` a video; any other string a data set spec for
        ``workbench.datasets.load`` (``coco:FILE``, ``yolo:DIR``, ``hedau:DIR``,
        ``synth:corridor?n=8``); a list of arrays frames in memory.

    Examples
    --------
    >>> src = open_source([np.zeros((4, 6, 3), np.uint8)])
    >>> len(src), src.names[0], src.size(0)
    (1, 'frame_000000.png', (6, 4))
    """
    if isinstance(source, Source):
        return source
    if isinstance(source, Dataset):
        return DatasetSource(source)
    if isinstance(source, (list, tuple)) and source and isinstance(source[0], np.ndarray):
        return ArraySource(source)
    if isinstance(source, (str, PathLike)):
        p = Path(source)
        if p.is_dir():
            return FolderSource(p)
        if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES:
            return VideoSource(p)
        spec = str(source)
        try:
            from workbench.datasets import load  # written by the datasets engineer
        except ImportError:
            load = None
        if spec.startswith("coco:") or (p.is_file() and p.suffix.lower() == ".json"):
            from workbench.datasets.coco import load_coco

            src = DatasetSource(load_coco(spec.removeprefix("coco:")), description=spec)
            src.spec = "coco:" + str(Path(spec.removeprefix("coco:")).absolute())
            return src
        if load is not None and ":" in spec:
            src = DatasetSource(load(spec), description=spec)
            src.spec = spec
            return src
        raise WorkbenchError(
            "not an image folder, a video file or a data set spec "
            "(coco:FILE, yolo:DIR, hedau:DIR, synth:NAME); check the path", path=spec)
    raise WorkbenchError(f"cannot label frames from a {type(source).__name__}; give a folder, "
                         "a video, a data set spec, a Dataset or a list of images")
