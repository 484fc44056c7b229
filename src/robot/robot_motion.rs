//! A robot trajectory: root pose and joint angles per frame at a fixed rate.
//! In memory quaternions are nalgebra's (w, i, j, k); `qpos_row` gives MuJoCo's wxyz layout.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// world_from_root and joint angles (rad, config/MJCF order) for every frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotMotion {
    pub fps: f64,
    pub root_in_world: Vec<Vector3<f64>>,
    pub world_from_root_rotation: Vec<UnitQuaternion<f64>>,
    /// `q[frame][joint]`.
    pub q: Vec<Vec<f64>>,
}

impl RobotMotion {
    pub fn n_frames(&self) -> usize {
        self.q.len()
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.fps
    }

    pub fn duration_s(&self) -> f64 {
        self.n_frames().saturating_sub(1) as f64 / self.fps
    }

    pub fn world_from_root(&self, frame: usize) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.root_in_world[frame]), self.world_from_root_rotation[frame])
    }

    /// MuJoCo qpos: [root xyz, root quaternion w x y z, joints].
    pub fn qpos_row(&self, frame: usize) -> Vec<f64> {
        let p = self.root_in_world[frame];
        let r = self.world_from_root_rotation[frame];
        let mut row = vec![p.x, p.y, p.z, r.w, r.i, r.j, r.k];
        row.extend_from_slice(&self.q[frame]);
        row
    }

    /// A motion holding one pose for `n_frames`.
    pub fn constant(fps: f64, n_frames: usize, world_from_root: Isometry3<f64>, q: &[f64]) -> Self {
        Self {
            fps,
            root_in_world: vec![world_from_root.translation.vector; n_frames],
            world_from_root_rotation: vec![world_from_root.rotation; n_frames],
            q: vec![q.to_vec(); n_frames],
        }
    }
}
