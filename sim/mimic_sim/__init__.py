"""mimic_sim: the MuJoCo side of mimic, run inside the mimic process through pyo3.

Boundary conventions (Rust <-> Python): plain lists of floats; positions in metres;
quaternions in MuJoCo order **wxyz**; qpos = [root xyz, root quat wxyz, 29 joints in MJCF order].
"""

from .scene import RobotScene, load_scene
from .validator import Validator, load_validator

__all__ = ["RobotScene", "load_scene", "Validator", "load_validator"]
