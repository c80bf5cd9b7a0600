"""Data sets: synthetic presets and readers/writers of the field's formats."""

from workbench.datasets.base import Dataset, ListDataset

__all__ = ["Dataset", "ListDataset"]
