"""The York Urban Database: Manhattan scenes with orthogonal vanishing directions.

Folder layout::

    ROOT/cameraParameters.mat     focal (mm), pixelSize (mm), pp (principal point, px)
    ROOT/NAME/NAME.jpg
    ROOT/NAME/NAMEGroundTruthVP_Orthogonal_CamParams.mat   vp_orthogonal (3 x 3)

``vp_orthogonal``'s columns are unit 3D directions in a camera frame whose y axis
points *up* (x right, z forward). The reader converts them to our camera frame
(x right, y down, z forward) by negating y, puts them as *rows* with the vertical
direction (largest ``|y|``) first, and stores them in ``LayoutAnnotation.vp``
with the focal length in pixels (``focal / pixelSize``, about 674.9) in
``LayoutAnnotation.focal`` and the principal point in ``Annotation.extra["pp"]``.
A direction ``d`` projects to the image point ``(pp_x + f d_x / d_z,
pp_y + f d_y / d_z)``; the convention was checked on the real images: with it
about 90 % of long edge segments point at one of the three vanishing points
(5-25 % with the other sign conventions).

References
----------
P. Denis, J. H. Elder, F. J. Estrada, "Efficient Edge-Based Methods for
Estimating Manhattan Frames in Urban Imagery", ECCV 2008.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import numpy as np

from workbench.annotation import Annotation, LayoutAnnotation
from workbench.datasets._common import FileDataset, image_size, split_names
from workbench.datasets._mat import load_mat
from workbench.errors import WorkbenchError

__all__ = ["load_yorkurban", "read_camera_parameters", "vp_from_york"]


def read_camera_parameters(path: str | PathLike[str]) -> tuple[float, np.ndarray]:
    """Focal length in pixels and principal point ``(x, y)`` in pixels.

    Parameters
    ----------
    path : path
        ``cameraParameters.mat`` with ``focal`` (mm), ``pixelSize`` (mm), ``pp``.
    """
    d = load_mat(path, ("focal", "pixelSize", "pp"))
    try:
        focal_mm = float(np.asarray(d["focal"]).ravel()[0])
        pixel_mm = float(np.asarray(d["pixelSize"]).ravel()[0])
        pp = np.asarray(d["pp"], float).ravel()[:2]
    except (IndexError, TypeError, ValueError) as e:
        raise WorkbenchError("focal, pixelSize and pp must be numbers", path=path) from e
    if pixel_mm <= 0 or focal_mm <= 0 or pp.size != 2:
        raise WorkbenchError(f"need focal > 0, pixelSize > 0 and a 2-vector pp, got "
                             f"{focal_mm}, {pixel_mm}, {pp}", path=path)
    return focal_mm / pixel_mm, pp


def vp_from_york(vp_orthogonal: np.ndarray) -> np.ndarray:
    """York Urban's ``vp_orthogonal`` (columns, y up) -> our ``vp`` rows (y down).

    Parameters
    ----------
    vp_orthogonal : (3, 3) ndarray
        Columns are unit directions, camera frame with y up.

    Returns
    -------
    (3, 3) ndarray
        Rows are unit directions, camera frame x right, y down, z forward; the
        vertical one (largest ``|y|``) first, the other two in their file order.

    Examples
    --------
    >>> vp_from_york(np.array([[1.0, 0, 0], [0, 0, 1], [0, 1, 0]]))
    array([[ 0., -1.,  0.],
           [ 1., -0.,  0.],
           [ 0., -0.,  1.]])
    """
    V = np.asarray(vp_orthogonal, float)
    if V.shape != (3, 3) or not np.all(np.isfinite(V)):
        raise WorkbenchError(f"vp_orthogonal must be a finite 3x3 matrix, got {V.shape}")
    D = (V * np.array([[1.0], [-1.0], [1.0]])).T
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    v = int(np.argmax(np.abs(D[:, 1])))
    order = [v] + [i for i in range(3) if i != v]
    return D[order]


def load_yorkurban(root: str | PathLike[str], *, split: str | None = None) -> FileDataset:
    """Open the York Urban folder; annotations carry ``vp``, ``focal`` and ``pp``.

    Parameters
    ----------
    root : path
    split : str, optional
        Name of a list in ``root/split.json`` giving image names; default: every
        ``NAME/`` folder that has ``NAME.jpg``.
    """
    r = Path(root)
    if not r.is_dir():
        raise WorkbenchError("York Urban folder not found", path=r)
    focal, pp = read_camera_parameters(r / "cameraParameters.mat")
    if split is not None:
        names = split_names(r, split)
    else:
        names = sorted(p.name for p in r.iterdir()
                       if p.is_dir() and (p / f"{p.name}.jpg").is_file())
    if not names:
        raise WorkbenchError("no NAME/NAME.jpg image folders: is this the York Urban "
                             "Database?", path=r)
    anns, paths = [], []
    for n in names:
        img = r / n / f"{n}.jpg"
        w, h = image_size(img)
        d = load_mat(r / n / f"{n}GroundTruthVP_Orthogonal_CamParams.mat", ("vp_orthogonal",))
        try:
            vp = vp_from_york(d["vp_orthogonal"])
        except WorkbenchError as e:
            raise WorkbenchError(e.reason, path=r / n /
                                 f"{n}GroundTruthVP_Orthogonal_CamParams.mat") from e
        lay = LayoutAnnotation(vp=vp, focal=focal)
        anns.append(Annotation(f"{n}/{n}.jpg", w, h, layout=lay,
                               extra={"pp": [float(pp[0]), float(pp[1])]}))
        paths.append(img)
    return FileDataset(anns, paths, name=f"yorkurban:{r}")
