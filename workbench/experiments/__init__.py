"""The thesis's chapter-6 experiments and the reproduction report."""

from workbench.experiments.cache import ResultCache, config_hash
from workbench.experiments.chapter6 import EXPERIMENTS, PRIORS, ReproduceOptions, build_tasks
from workbench.experiments.reproduce import ReproduceResult, reproduce

__all__ = [
    "EXPERIMENTS",
    "PRIORS",
    "ReproduceOptions",
    "ReproduceResult",
    "ResultCache",
    "build_tasks",
    "config_hash",
    "reproduce",
]
