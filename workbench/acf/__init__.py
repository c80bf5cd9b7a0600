"""ACF detector for doors, text plates and signs (Dollár et al. 2014), with the layout prior.

Aggregated channel features (:mod:`~workbench.acf.channels`), the fast feature
pyramid (:mod:`~workbench.acf.pyramid`), AdaBoost over depth-2 trees with a soft
cascade (:mod:`~workbench.acf.boosting`, :mod:`~workbench.acf.detect`), several
aspect models per class (:mod:`~workbench.acf.shapes`) and the room layout as
prior knowledge (:mod:`~workbench.acf.prior`).

Examples
--------
>>> from workbench.acf import load_detector  # doctest: +SKIP
>>> boxes = load_detector().detect(image)  # doctest: +SKIP
"""

from workbench.acf.channels import channel_names, compute_channels
from workbench.acf.detect import Detector, ShapeModel, nms
from workbench.acf.evaluate import detect_dataset, evaluate_detector
from workbench.acf.model_io import (
    SHIPPED_MODELS,
    default_model_path,
    load_detector,
    save_detector,
    shipped_model_path,
)
from workbench.acf.options import PRIOR_MODES, AcfOptions, ChannelOptions, PyramidOptions
from workbench.acf.pyramid import Pyramid, chns_pyramid, estimate_lambdas
from workbench.acf.shapes import ShapeSpec
from workbench.acf.train import calibrate_cascade, fit_box_regression, train_detector

__all__ = [
    "AcfOptions",
    "ChannelOptions",
    "PyramidOptions",
    "PRIOR_MODES",
    "Detector",
    "ShapeModel",
    "ShapeSpec",
    "Pyramid",
    "train_detector",
    "calibrate_cascade",
    "fit_box_regression",
    "evaluate_detector",
    "detect_dataset",
    "load_detector",
    "save_detector",
    "default_model_path",
    "shipped_model_path",
    "SHIPPED_MODELS",
    "compute_channels",
    "channel_names",
    "chns_pyramid",
    "estimate_lambdas",
    "nms",
]
