"""Process settings for long CPU-bound jobs: the memory allocator and OpenCV's threads.

A detector training makes and drops arrays of megabytes many thousand times: window
crops and their channels, pyramid levels, feature matrices of hundreds of megabytes.
Two defaults of the libraries underneath then cost CPU time without computing
anything (measured on a 150-scene ``prior`` training, ``docs/acf.md``, "Fourteenth
session"):

- **the allocator hands memory back and gets it again.** glibc's ``malloc`` returns
  freed blocks above its thresholds to the kernel (``munmap``, heap trimming), and
  every new array then faults fresh pages that the kernel zeroes first. NumPy also
  asks for transparent huge pages on arrays of 4 MB and more (``madvise``), so each
  such fault zeroes 2 MB at once. Together: 48 s of the training's 252 s CPU time
  were system time, a quarter of the samples in the kernel's page clearing;
- **OpenCV's own thread pool** runs beside the training's two threads (or the
  reproduction's two worker processes) on a machine with two cores: the threads
  then wait on and wake each other.

:func:`tune_process` keeps freed memory in the process (``mallopt``), turns NumPy's
huge-page requests off and gives OpenCV one thread. None of this changes a result:
the same arithmetic runs in the same order (a training's arrays are equal with and
without it, tested). It is meant for processes that do nothing but such work: the
``workbench`` commands that train and the reproduction's worker processes call it. A
notebook keeps the libraries' defaults unless it calls it. ``WORKBENCH_TUNE_PROCESS=0``
in the environment turns it off, workers included.
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys

import cv2
import numpy as np

__all__ = ["MALLOC_SETTINGS", "ENV", "tune_process"]

#: Environment variable that turns :func:`tune_process` off when set to ``0`` (worker
#: processes inherit it): to compare a run with and without the settings.
ENV = "WORKBENCH_TUNE_PROCESS"

#: glibc ``mallopt`` parameters and values: freed memory stays in the process up to a
#: 4 GB heap top (``M_TRIM_THRESHOLD``), the heap grows 256 MB at a time
#: (``M_TOP_PAD``), and blocks up to 1 GB come from the heap, not from ``mmap``
#: (``M_MMAP_THRESHOLD``). Setting any of them fixes glibc's sliding thresholds.
MALLOC_SETTINGS: dict[str, tuple[int, int]] = {
    "M_TRIM_THRESHOLD": (-1, 4 * 2**30 - 1),
    "M_TOP_PAD": (-2, 256 * 2**20),
    "M_MMAP_THRESHOLD": (-3, 2**30),
}


@functools.cache
def _c_mallopt():
    """The C library's ``mallopt``, looked up once (the workers tune before every task),
    or None where it has none."""
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the symbols this process already has
    except (OSError, AttributeError):  # musl and other C libraries have no mallopt
        return None
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return mallopt


def _mallopt(settings: dict[str, tuple[int, int]]) -> list[str]:
    """Apply ``mallopt`` settings where the C library is glibc; names of those taken."""
    if not sys.platform.startswith("linux"):
        return []
    mallopt = _c_mallopt()
    if mallopt is None:
        return []
    return [name for name, (param, value) in settings.items() if mallopt(param, value) == 1]


def tune_process(opencv_threads: int = 1) -> dict[str, object]:
    """Set this process up for long CPU-bound work; returns what was applied.

    Parameters
    ----------
    opencv_threads : int
        Threads of OpenCV's pool (``cv2.setNumThreads``); 1 when the caller already
        runs one thread or process per core, 0 leaves OpenCV's setting as it is.

    Returns
    -------
    dict with ``applied`` (False when the environment variable :data:`ENV` is ``0``:
    then nothing is changed), ``mallopt`` (the :data:`MALLOC_SETTINGS` names glibc
    took, empty on other C libraries), ``numpy_hugepages`` (False once NumPy no longer
    asks for huge pages, None when left as it is) and ``opencv_threads`` (OpenCV's
    thread count now).

    Calling it again changes nothing more.
    """
    if os.environ.get(ENV, "1").strip() == "0":
        return {"applied": False, "mallopt": [], "numpy_hugepages": None,
                "opencv_threads": cv2.getNumThreads()}
    taken = _mallopt(MALLOC_SETTINGS)
    # NumPy's switch is private; NUMPY_MADVISE_HUGEPAGE=0 is the documented one, but it
    # is read once, when NumPy is imported
    toggle = getattr(getattr(np, "_core", None), "multiarray", None)
    toggle = getattr(toggle, "_set_madvise_hugepage", None)
    hugepages = None
    if toggle is not None:
        toggle(False)
        hugepages = False
    if opencv_threads > 0:
        cv2.setNumThreads(int(opencv_threads))
    return {"applied": True, "mallopt": taken, "numpy_hugepages": hugepages,
            "opencv_threads": cv2.getNumThreads()}
