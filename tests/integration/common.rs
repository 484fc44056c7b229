//! Shared fixtures: the project paths, the G1 config and model, a MuJoCo scene, random poses.

use mimic::project::ProjectPaths;
use mimic::robot::{RobotConfig, RobotModel};
use mimic::sim::MujocoBridge;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng, rngs::StdRng};

pub fn paths() -> ProjectPaths {
    ProjectPaths::discover().expect("project root")
}

pub fn g1_config() -> RobotConfig {
    RobotConfig::load_named(&paths().robots_dir(), "unitree_g1").expect("G1 config loads")
}

pub fn g1_model() -> RobotModel {
    RobotModel::load(&g1_config()).expect("G1 URDF loads (run `bash scripts/setup` first)")
}

pub fn g1_mujoco() -> MujocoBridge {
    let config = g1_config();
    MujocoBridge::open(&paths(), &config.mjcf_path()).expect("MuJoCo loads the G1 MJCF")
}

pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

/// Uniform joint angles inside the model's limits.
pub fn random_q(model: &RobotModel, rng: &mut StdRng) -> Vec<f64> {
    model.joints.iter().map(|j| rng.random_range(j.limits.lower_rad..=j.limits.upper_rad)).collect()
}

/// A random rigid pose: position in a 4 m cube, rotation uniform on SO(3).
pub fn random_pose(rng: &mut StdRng) -> Isometry3<f64> {
    let t = Vector3::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
    // Shoemake's uniform quaternion
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let q = nalgebra::Quaternion::new(
        (1.0 - u1).sqrt() * (tau * u2).sin(),
        (1.0 - u1).sqrt() * (tau * u2).cos(),
        u1.sqrt() * (tau * u3).sin(),
        u1.sqrt() * (tau * u3).cos(),
    );
    Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_quaternion(q))
}

/// Key paths of a JSON value, arrays collapsed to `[]`; maps under the keys in `named` (keyed by
/// joint or link names) are listed but not descended.
pub fn key_paths(v: &serde_json::Value, prefix: &str, named: &[&str], out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(map) => {
            for (k, x) in map {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                out.push(p.clone());
                if !named.contains(&k.as_str()) {
                    key_paths(x, &p, named, out);
                }
            }
        }
        serde_json::Value::Array(a) => {
            if let Some(x) = a.first() {
                key_paths(x, &format!("{prefix}[]"), named, out);
            }
        }
        _ => {}
    }
}
