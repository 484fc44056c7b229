"""Offscreen MuJoCo rendering of a robot motion for preview.mp4 (CPU: OSMesa).

Boundary conventions: qpos rows are [root xyz (m), root quaternion **wxyz**, joints in MJCF
order], flattened; frames come back as one bytes object of n × height × width × 3 RGB24.
"""

from __future__ import annotations

import mujoco  # MUJOCO_GL=osmesa is set by the package's __init__ before this import
import numpy as np


def render_motion(mjcf_path: str, qpos_flat: list[float], n_frames: int, width: int, height: int,
                  distance_m: float = 3.0, elevation_deg: float = -15.0, azimuth_deg: float = 135.0) -> bytes:
    """Renders every row of `qpos_flat` with a camera that follows the root (fixed angle)."""
    model = mujoco.MjModel.from_xml_path(mjcf_path)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    # software GL: no multisampling, no shadow map, no reflections (each costs more than the scene)
    model.vis.quality.offsamples = 0
    model.vis.quality.shadowsize = 0
    # the collision copies of the visual meshes are drawn once, not twice (alpha 0 is skipped)
    for g in range(model.ngeom):
        if model.geom_group[g] == 0 and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            model.geom_rgba[g, 3] = 0.0
    data = mujoco.MjData(model)
    q = np.asarray(qpos_flat, dtype=np.float64).reshape(n_frames, -1)
    if q.shape[1] != model.nq:
        raise ValueError(f"qpos rows have {q.shape[1]} values, {mjcf_path} has nq={model.nq}")
    renderer = mujoco.Renderer(model, height=height, width=width)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = distance_m, elevation_deg, azimuth_deg
    renderer._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    renderer._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
    renderer._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
    out = np.empty((n_frames, height, width, 3), dtype=np.uint8)
    try:
        for f in range(n_frames):
            data.qpos[:] = q[f]
            mujoco.mj_forward(model, data)
            cam.lookat[:] = [q[f, 0], q[f, 1], 0.8]
            renderer.update_scene(data, camera=cam)
            out[f] = renderer.render()
    finally:
        renderer.close()
    return out.tobytes()
