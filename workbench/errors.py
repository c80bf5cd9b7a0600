"""The project's one exception type for errors a user can cause.

A bad path, a corrupt image, a malformed label file, an unknown class: each raises
:class:`WorkbenchError` whose message names the file (when there is one), what is
wrong, and how to fix it. The CLI prints the message without a traceback and exits
with status 2.
"""

from __future__ import annotations

from os import PathLike

__all__ = ["WorkbenchError"]


class WorkbenchError(Exception):
    """An error the user caused and can fix.

    Parameters
    ----------
    message : str
        What is wrong and, where possible, how to fix it.
    path : str or PathLike, optional
        The file the problem is in; it is prefixed to the message.

    Examples
    --------
    >>> str(WorkbenchError("not a JPEG or PNG image", path="a.txt"))
    'a.txt: not a JPEG or PNG image'
    """

    def __init__(self, message: str, *, path: str | PathLike[str] | None = None) -> None:
        self.path = None if path is None else str(path)
        self.reason = message
        super().__init__(message if path is None else f"{self.path}: {message}")
