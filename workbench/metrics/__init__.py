"""Measures of the thesis and the field: boxes (AP, LAMR), room layout (pixel and
corner error) and vanishing points (angular and horizon error)."""

from workbench.metrics.boxes import (
    FPPI_REFERENCE,
    DetectionEval,
    ImageMatch,
    ap_coco,
    ap_matlab,
    ap_voc,
    evaluate_class,
    evaluate_detections,
    iou_matrix,
    log_average_miss_rate,
    match_image,
)
from workbench.metrics.layout import (
    CornerError,
    PixelError,
    corner_error,
    hedau_pixel_error,
    lsun_pixel_error,
)
from workbench.metrics.vp import (
    VPError,
    cumulative_auc,
    directions_from_points,
    horizon_error,
    horizon_line,
    vp_angular_errors,
)

__all__ = [
    "PixelError",
    "CornerError",
    "hedau_pixel_error",
    "lsun_pixel_error",
    "corner_error",
    "VPError",
    "vp_angular_errors",
    "directions_from_points",
    "horizon_line",
    "horizon_error",
    "cumulative_auc",
    "FPPI_REFERENCE",
    "DetectionEval",
    "ImageMatch",
    "ap_coco",
    "ap_matlab",
    "ap_voc",
    "evaluate_class",
    "evaluate_detections",
    "iou_matrix",
    "log_average_miss_rate",
    "match_image",
]
