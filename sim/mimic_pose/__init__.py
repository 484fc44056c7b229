"""mimic's pose side of the pyo3 bridge: mediapipe's PoseLandmarker on video frames (offline, CPU)."""

from .bundle import ensure_bundle
from .estimator import PoseEstimator

__all__ = ["ensure_bundle", "PoseEstimator"]
