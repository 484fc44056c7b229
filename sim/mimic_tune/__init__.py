"""Optuna studies for `mimic tune`, driven from Rust through pyo3 with ask-and-tell."""

from .study import TuneStudy, open_study, versions

__all__ = ["TuneStudy", "open_study", "versions"]
