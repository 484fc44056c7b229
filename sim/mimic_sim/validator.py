"""MuJoCo side of validation: kinematic replay (contacts, self-collision) and PD physics rollouts.

Boundary conventions: flat lists of floats; qpos rows are [root xyz (m), root quaternion **wxyz**,
29 joints in MJCF order]; frames are uniformly spaced at `fps`. This module only measures; the
metric definitions (thresholds, aggregation) live in Rust (src/validate/).
"""

from __future__ import annotations

import mujoco
import numpy as np


def _quat_to_mat(q):
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=np.float64))
    return m.reshape(3, 3)


class Validator:
    """Two compiled copies of one MJCF: `kin` (collision margin = contact tolerance, for replay) and
    `phys` (PD position actuators on every hinge, armature, implicitfast integrator, for rollouts)."""

    def __init__(self, mjcf_path: str, pd_joints: list[dict], saturation_rad: float, damping_ratio: float,
                 foot_geoms: dict, foot_bodies: dict, contact_tolerance_m: float, physics_hz: float,
                 ground_geom: str):
        self.foot_geoms = {side: list(names) for side, names in foot_geoms.items()}
        self.foot_bodies = dict(foot_bodies)
        self.tol = float(contact_tolerance_m)
        # --- kinematic model: every geom gets the contact tolerance as margin so near-contacts are
        # reported with their signed distance
        self.kin = mujoco.MjModel.from_xml_path(mjcf_path)
        self.kin.geom_margin[:] = self.tol
        self.kd = mujoco.MjData(self.kin)
        self.ground = mujoco.mj_name2id(self.kin, mujoco.mjtObj.mjOBJ_GEOM, ground_geom)
        if self.ground < 0:
            raise ValueError(f"ground geom '{ground_geom}' is not in {mjcf_path}")
        self.foot_ids = {}
        for side, names in self.foot_geoms.items():
            ids = []
            for n in names:
                g = mujoco.mj_name2id(self.kin, mujoco.mjtObj.mjOBJ_GEOM, n)
                if g < 0:
                    raise ValueError(f"foot geom '{n}' is not in {mjcf_path}")
                ids.append(g)
            self.foot_ids[side] = ids
        # --- robot geom pairs whose hulls overlap in the zero pose (neighbouring links): no motion
        # separates them, so they are excluded from self-collision counts and from the physics
        q0 = self.kin.qpos0.copy()
        q0[2] = 1.0
        self.structural_pairs = self.structural_self_pairs(q0.tolist())
        # --- physics model: actuators added through MjSpec
        spec = mujoco.MjSpec.from_file(mjcf_path)
        seen = set()
        for g1, g2 in self.structural_pairs:
            b1 = mujoco.mj_id2name(self.kin, mujoco.mjtObj.mjOBJ_BODY, int(self.kin.geom_bodyid[g1]))
            b2 = mujoco.mj_id2name(self.kin, mujoco.mjtObj.mjOBJ_BODY, int(self.kin.geom_bodyid[g2]))
            if (b1, b2) in seen:
                continue
            seen.add((b1, b2))
            e = spec.add_exclude()
            e.bodyname1, e.bodyname2 = b1, b2
        # PD gains: kp = torque limit / saturation angle; kd = 2ζ·√(kp·armature)
        pd = []
        for item in pd_joints:
            jid = mujoco.mj_name2id(self.kin, mujoco.mjtObj.mjOBJ_JOINT, item["joint"])
            if jid < 0:
                raise ValueError(f"joint '{item['joint']}' is not in {mjcf_path}")
            lo, hi = (float(x) for x in self.kin.jnt_actfrcrange[jid])
            if not self.kin.jnt_actfrclimited[jid] or hi <= 0:
                raise ValueError(f"joint '{item['joint']}' has no actuatorfrcrange in {mjcf_path}")
            arm = float(item["armature"])
            kp = max(abs(lo), abs(hi)) / float(saturation_rad)
            kd = 2.0 * float(damping_ratio) * np.sqrt(kp * arm)
            pd.append({"joint": item["joint"], "armature": arm, "kp": kp, "kd": kd, "force_lo": lo, "force_hi": hi})
        self.pd = pd
        for item in pd:
            j = spec.joint(item["joint"])
            j.armature = float(item["armature"])
            a = spec.add_actuator()
            a.name = "pd_" + item["joint"]
            a.target = item["joint"]
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.set_to_position(kp=float(item["kp"]), kv=float(item["kd"]))
            a.ctrllimited = 0
            a.forcelimited = 1
            a.forcerange = [float(item["force_lo"]), float(item["force_hi"])]
        self.phys = spec.compile()
        self.phys.opt.timestep = 1.0 / float(physics_hz)
        self.phys.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        self.pdata = mujoco.MjData(self.phys)
        self.kp = np.array([float(i["kp"]) for i in pd])
        self.kv = np.array([float(i["kd"]) for i in pd])
        self.jnt_qadr = np.array([self.phys.jnt_qposadr[mujoco.mj_name2id(self.phys, mujoco.mjtObj.mjOBJ_JOINT, i["joint"])] for i in pd])
        self.jnt_vadr = np.array([self.phys.jnt_dofadr[mujoco.mj_name2id(self.phys, mujoco.mjtObj.mjOBJ_JOINT, i["joint"])] for i in pd])
        self.mass = float(np.sum(self.phys.body_mass))

    # ------------------------------------------------------------------------------------------
    def geometry(self) -> list[dict]:
        """Every foot collision geom in its foot body's frame (the body named by `foot_bodies`):
        type, size, pose, and mesh vertices (MuJoCo collides the convex hull of these)."""
        m, d = self.kin, self.kd
        q0 = m.qpos0.copy()
        q0[2] = 1.0
        d.qpos[:] = q0
        mujoco.mj_kinematics(m, d)
        out = []
        for side, ids in self.foot_ids.items():
            fb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.foot_bodies[side])
            if fb < 0:
                raise ValueError(f"foot body '{self.foot_bodies[side]}' is not in the model")
            Rf, pf = d.xmat[fb].reshape(3, 3), d.xpos[fb]
            for g in ids:
                Rg, pg = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
                R = Rf.T @ Rg
                quat = np.empty(4)
                mujoco.mju_mat2Quat(quat, R.ravel())
                item = {
                    "side": side,
                    "geom": mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g),
                    "foot_body": self.foot_bodies[side],
                    "type": int(m.geom_type[g]),
                    "size": [float(x) for x in m.geom_size[g]],
                    "pos_in_foot": (Rf.T @ (pg - pf)).tolist(),
                    "quat_in_foot_wxyz": quat.tolist(),
                    "vertices": [],
                }
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                    mid = int(m.geom_dataid[g])
                    a, n = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
                    item["vertices"] = m.mesh_vert[a:a + n].astype(np.float64).ravel().tolist()
                out.append(item)
        return out

    def gains(self) -> list[dict]:
        return self.pd

    def geom_names(self) -> list[str]:
        return [mujoco.mj_id2name(self.kin, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}" for g in range(self.kin.ngeom)]

    def body_names(self) -> list[str]:
        return [mujoco.mj_id2name(self.kin, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(self.kin.nbody)]

    def _contacts(self, qpos):
        m, d = self.kin, self.kd
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        return d

    def structural_self_pairs(self, qpos) -> list[list[int]]:
        """Robot geom pairs that already interpenetrate in the given (reference) pose: overlapping
        convex hulls of neighbouring links, which no motion can separate."""
        d = self._contacts(np.asarray(qpos, dtype=np.float64))
        pairs = set()
        for i in range(d.ncon):
            c = d.contact[i]
            if self.ground in (c.geom1, c.geom2) or c.dist >= 0.0:
                continue
            pairs.add((min(c.geom1, c.geom2), max(c.geom1, c.geom2)))
        return [list(p) for p in sorted(pairs)]

    def replay(self, qpos_flat: list[float], n_frames: int) -> dict:
        """Per frame: every ground contact within the tolerance (geom, signed distance), each
        foot's closest signed distance to the ground (+inf when farther than the tolerance) and
        every robot–robot contact (geom pair, signed distance). MuJoCo omits parent–child pairs."""
        q = np.asarray(qpos_flat, dtype=np.float64).reshape(n_frames, self.kin.nq)
        ground_rows, self_rows = [], []
        foot_dist = {side: [] for side in self.foot_ids}
        foot_sets = {side: set(ids) for side, ids in self.foot_ids.items()}
        for f in range(n_frames):
            d = self._contacts(q[f])
            best = {side: float("inf") for side in self.foot_ids}
            for i in range(d.ncon):
                c = d.contact[i]
                g1, g2, dist = int(c.geom1), int(c.geom2), float(c.dist)
                if dist > self.tol:
                    continue
                if g1 == self.ground or g2 == self.ground:
                    g = g2 if g1 == self.ground else g1
                    ground_rows.append([f, g, dist])
                    for side, s in foot_sets.items():
                        if g in s and dist < best[side]:
                            best[side] = dist
                else:
                    self_rows.append([f, min(g1, g2), max(g1, g2), dist])
            for side in self.foot_ids:
                foot_dist[side].append(best[side])
        return {"ground": ground_rows, "self": self_rows, "foot_dist": foot_dist}

    # ------------------------------------------------------------------------------------------
    def rollout(self, qpos_flat: list[float], n_frames: int, fps: float, assisted: bool, assist: dict,
                track_bodies: list[str], anchor_body: str, end_effectors: list[str],
                fall_height_m: float, fall_distance_m: float) -> dict:
        """PD tracking of the reference from its first frame. Per frame (at the frame times):
        mean body-position error over `track_bodies` (m), joint angle errors (rad), assist force (N)
        and torque (N·m), pelvis height (m) and distance to the reference pelvis (m), anchor height
        error (m), gravity-direction difference (z of gravity in the anchor frame), largest end-
        effector height error (m). `fell_at_frame`: first frame of a fall in free mode, −1 if none
        (the rollout runs on to the end so the tracking tests see every frame)."""
        m, d = self.phys, self.pdata
        ref = np.asarray(qpos_flat, dtype=np.float64).reshape(n_frames, m.nq)
        dt_frame = 1.0 / fps
        substeps = max(1, int(np.ceil(dt_frame / m.opt.timestep - 1e-9)))
        h = dt_frame / substeps
        m.opt.timestep = h
        # reference joint velocities by finite differences (forward; last frame repeats)
        qd_ref = np.zeros((n_frames, len(self.pd)))
        if n_frames > 1:
            qd_ref[:-1] = (ref[1:, self.jnt_qadr] - ref[:-1, self.jnt_qadr]) * fps
            qd_ref[-1] = qd_ref[-2]
        # reference body poses for errors
        rd = mujoco.MjData(m)
        bid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
        tb = np.array([bid(n) for n in track_bodies])
        pelvis = bid("pelvis")
        anchor = bid(anchor_body)
        ees = np.array([bid(n) for n in end_effectors])
        if (tb < 0).any() or pelvis < 0 or anchor < 0 or (ees < 0).any():
            raise ValueError("a tracked, anchor or end-effector body is not in the model")
        ref_xpos = np.empty((n_frames, m.nbody, 3))
        ref_xmat = np.empty((n_frames, m.nbody, 9))
        ref_cvel = np.zeros((n_frames, 6))
        for f in range(n_frames):
            rd.qpos[:] = ref[f]
            mujoco.mj_kinematics(m, rd)
            ref_xpos[f] = rd.xpos
            ref_xmat[f] = rd.xmat
        # initial state = first reference frame, at rest joint velocities from the reference
        mujoco.mj_resetData(m, d)
        d.qpos[:] = ref[0]
        d.qvel[:] = 0.0
        d.qvel[self.jnt_vadr] = qd_ref[0]
        if n_frames > 1:
            d.qvel[0:3] = (ref[1, 0:3] - ref[0, 0:3]) * fps
        mujoco.mj_forward(m, d)
        g = np.array([0.0, 0.0, -1.0])
        kp_l, kd_l, kp_a, kd_a = assist["kp_lin"], assist["kd_lin"], assist["kp_ang"], assist["kd_ang"]
        out = {k: [] for k in ("body_err", "joint_err", "assist_force", "assist_torque", "pelvis_z",
                               "pelvis_err", "anchor_height_err", "gravity_diff", "ee_height_err")}
        fell = -1
        quat_err = np.empty(3)
        for f in range(n_frames):
            # measure at frame time
            err = np.linalg.norm(d.xpos[tb] - ref_xpos[f, tb], axis=1)
            out["body_err"].append(float(err.mean()))
            out["joint_err"].extend((d.qpos[self.jnt_qadr] - ref[f, self.jnt_qadr]).tolist())
            out["pelvis_z"].append(float(d.xpos[pelvis, 2]))
            perr = float(np.linalg.norm(d.xpos[pelvis] - ref_xpos[f, pelvis]))
            out["pelvis_err"].append(perr)
            out["anchor_height_err"].append(float(abs(d.xpos[anchor, 2] - ref_xpos[f, anchor, 2])))
            ga = d.xmat[anchor].reshape(3, 3).T @ g
            gr = ref_xmat[f, anchor].reshape(3, 3).T @ g
            out["gravity_diff"].append(float(abs(ga[2] - gr[2])))
            out["ee_height_err"].append(float(np.max(np.abs(d.xpos[ees, 2] - ref_xpos[f, ees, 2]))))
            if not assisted and fell < 0 and (d.xpos[pelvis, 2] < fall_height_m or perr > fall_distance_m):
                fell = f
            if f == n_frames - 1:
                out["assist_force"].append(0.0)
                out["assist_torque"].append(0.0)
                break
            fmax, tmax = 0.0, 0.0
            for s in range(substeps):
                a = s / substeps
                q_t = (1 - a) * ref[f, self.jnt_qadr] + a * ref[f + 1, self.jnt_qadr]
                # position actuators: kp (ctrl - q) - kv q̇; shifting ctrl by kv/kp·q̇_ref tracks velocity too
                d.ctrl[:] = q_t + (self.kv / self.kp) * qd_ref[f]
                if assisted:
                    p_t = (1 - a) * ref[f, 0:3] + a * ref[f + 1, 0:3]
                    v_t = (ref[f + 1, 0:3] - ref[f, 0:3]) * fps
                    q0, q1 = ref[f, 3:7], ref[f + 1, 3:7]
                    if np.dot(q0, q1) < 0:
                        q1 = -q1
                    qr = (1 - a) * q0 + a * q1
                    qr /= np.linalg.norm(qr)
                    force = kp_l * (p_t - d.qpos[0:3]) + kd_l * (v_t - d.qvel[0:3])
                    # orientation error as a world-frame rotation vector: qr * conj(q)
                    qc = np.empty(4)
                    mujoco.mju_negQuat(qc, d.qpos[3:7])
                    qe = np.empty(4)
                    mujoco.mju_mulQuat(qe, qr, qc)
                    mujoco.mju_quat2Vel(quat_err, qe, 1.0)
                    # free-joint angular velocity qvel[3:6] is in the body frame: rotate to world
                    w_world = d.xmat[pelvis].reshape(3, 3) @ d.qvel[3:6]
                    qc0 = np.empty(4)
                    mujoco.mju_negQuat(qc0, q0)
                    mujoco.mju_mulQuat(qe, q1, qc0)
                    w_ref = np.empty(3)
                    mujoco.mju_quat2Vel(w_ref, qe, dt_frame)
                    torque = kp_a * quat_err + kd_a * (w_ref - w_world)
                    d.xfrc_applied[pelvis, 0:3] = force
                    d.xfrc_applied[pelvis, 3:6] = torque
                    fmax = max(fmax, float(np.linalg.norm(force)))
                    tmax = max(tmax, float(np.linalg.norm(torque)))
                mujoco.mj_step(m, d)
            out["assist_force"].append(fmax)
            out["assist_torque"].append(tmax)
        out["fell_at_frame"] = fell
        out["frames_run"] = len(out["body_err"])
        out["physics_dt_s"] = h
        out["mass_kg"] = self.mass
        return out


def load_validator(mjcf_path, pd_joints, saturation_rad, damping_ratio, foot_geoms, foot_bodies,
                   contact_tolerance_m, physics_hz, ground_geom):
    return Validator(mjcf_path, pd_joints, saturation_rad, damping_ratio, foot_geoms, foot_bodies,
                     contact_tolerance_m, physics_hz, ground_geom)
