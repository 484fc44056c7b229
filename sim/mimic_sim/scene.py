"""Loading the robot MJCF and evaluating its kinematics with MuJoCo.

Quaternions returned here are wxyz (MuJoCo's order).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np


class RobotScene:
    """One MuJoCo model and its data, loaded from an MJCF file."""

    def __init__(self, mjcf_path: str):
        if not os.path.isfile(mjcf_path):
            raise FileNotFoundError(f"MJCF file {mjcf_path} does not exist")
        self.mjcf_path = mjcf_path
        self.model = mujoco.MjModel.from_xml_path(mjcf_path)
        self.data = mujoco.MjData(self.model)

    def info(self) -> dict:
        """Sizes, body names and every joint's range and torque limits."""
        m = self.model
        joints = []
        for j in range(m.njnt):
            joints.append(
                {
                    "name": mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or "",
                    "type": int(m.jnt_type[j]),
                    "qpos_adr": int(m.jnt_qposadr[j]),
                    "limited": bool(m.jnt_limited[j]),
                    "range": [float(x) for x in m.jnt_range[j]],
                    "actfrclimited": bool(m.jnt_actfrclimited[j]),
                    "actfrcrange": [float(x) for x in m.jnt_actfrcrange[j]],
                }
            )
        bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(m.nbody)]
        return {
            "nq": int(m.nq),
            "nv": int(m.nv),
            "nu": int(m.nu),
            "bodies": bodies,
            "body_mass": [float(x) for x in m.body_mass],
            "joints": joints,
            "mujoco_version": mujoco.__version__,
        }

    def forward_batch(self, qpos_rows: list[list[float]]) -> list[list[float]]:
        """For each qpos row: set qpos, run mj_forward, return every body's pose flattened as
        [x, y, z, qw, qx, qy, qz] * nbody (world frame)."""
        m, d = self.model, self.data
        out = []
        for row in qpos_rows:
            q = np.asarray(row, dtype=np.float64)
            if q.shape != (m.nq,):
                raise ValueError(f"qpos row has {q.size} values, the model needs nq={m.nq}")
            d.qpos[:] = q
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            out.append(np.concatenate([d.xpos, d.xquat], axis=1).ravel().tolist())
        return out


def load_scene(mjcf_path: str) -> RobotScene:
    return RobotScene(mjcf_path)
