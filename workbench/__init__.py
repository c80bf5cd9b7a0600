"""Scene Workbench: scene analysis for indoor robot navigation.

Subpackages
-----------
scene     indoor world model (floor plans) and the pinhole renderer with exact ground truth
datasets  synthetic presets, readers/writers of COCO, YOLO, CSV, Hedau, York Urban, LSUN
metrics   AP (VOC, COCO, MATLAB), log-average miss rate, layout and vanishing-point errors
layout    room layout recovery (Hedau, Hoiem and Forsyth 2009)
acf       Aggregated Channel Features detector (Dollar et al. 2014)
tracking  KLT point tracker for label propagation
viz       overlays and plots in the thesis's style
"""

from workbench.annotation import FACE_CODES, FACES, Annotation, Box, LayoutAnnotation, Sample
from workbench.errors import WorkbenchError

__version__ = "0.1.0"

__all__ = [
    "FACES",
    "FACE_CODES",
    "Annotation",
    "Box",
    "LayoutAnnotation",
    "Sample",
    "WorkbenchError",
    "__version__",
]
