//! Kinematics benchmarks: full-body FK of the G1 and one point Jacobian, each beside a baseline
//! measured in the same run (MuJoCo's mj_forward through the bridge; finite-difference Jacobian).
//! Run: `cargo bench --bench kinematics` (after `bash scripts/setup`).

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use mimic::project::ProjectPaths;
use mimic::robot::{RobotConfig, RobotModel};
use mimic::sim::MujocoBridge;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn setup() -> (RobotModel, RobotConfig, ProjectPaths, Isometry3<f64>, Vec<f64>) {
    let paths = ProjectPaths::discover().expect("project root");
    let config = RobotConfig::load_named(&paths.robots_dir(), "unitree_g1").expect("config");
    let model = RobotModel::load(&config).expect("model (run scripts/setup)");
    let root = Isometry3::from_parts(
        Translation3::new(0.1, -0.2, 0.79),
        UnitQuaternion::from_euler_angles(0.05, -0.1, 0.7),
    );
    let q: Vec<f64> = model.joints.iter().map(|j| 0.3 * j.limits.lower_rad + 0.7 * j.limits.upper_rad * 0.5).collect();
    (model, config, paths, root, q)
}

/// The naive Jacobian: central differences of FK over all 6 + dof coordinates (position rows).
fn fd_jacobian(model: &RobotModel, root: &Isometry3<f64>, q: &[f64], link: usize, point: &Vector3<f64>) -> f64 {
    let h = 1e-6;
    let mut acc = 0.0;
    let mut qq = q.to_vec();
    for k in 0..q.len() {
        qq[k] = q[k] + h;
        let a = model.forward_kinematics(root, &qq).unwrap()[link] * Point3::from(*point);
        qq[k] = q[k] - h;
        let b = model.forward_kinematics(root, &qq).unwrap()[link] * Point3::from(*point);
        qq[k] = q[k];
        acc += (a - b).norm();
    }
    acc
}

fn benches(c: &mut Criterion) {
    let (model, config, paths, root, q) = setup();
    let foot = model.link_id("left_ankle_roll_link").unwrap();
    let sole = Vector3::new(0.12, 0.03, -0.035);
    let mut poses = vec![Isometry3::identity(); model.links.len()];

    let mut g = c.benchmark_group("fk_full_body");
    g.bench_function("rust_urdf", |b| {
        b.iter(|| model.forward_kinematics_into(black_box(&root), black_box(&q), &mut poses).unwrap())
    });
    let mj = MujocoBridge::open(&paths, &config.mjcf_path()).expect("MuJoCo");
    let t = root.translation.vector;
    let r = root.rotation.quaternion();
    let mut row = vec![t.x, t.y, t.z, r.w, r.i, r.j, r.k];
    row.extend_from_slice(&q);
    let batch = vec![row; 100];
    g.bench_function("baseline_mujoco_mj_forward_x100_via_pyo3", |b| b.iter(|| mj.forward_batch(black_box(&batch)).unwrap()));
    g.finish();

    model.forward_kinematics_into(&root, &q, &mut poses).unwrap();
    let mut g = c.benchmark_group("jacobian_one_point");
    g.bench_function("rust_geometric", |b| b.iter(|| model.point_jacobian(black_box(&poses), &root, foot, &sole)));
    g.bench_function("baseline_finite_difference", |b| b.iter(|| fd_jacobian(&model, &root, &q, foot, &sole)));
    g.finish();
}

/// Median seconds per call of `f` over `runs` timed batches of `reps` calls.
fn median_s(runs: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    let mut v: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() / reps as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[runs / 2]
}

/// Prints the ratios against the baselines, measured again in this same process.
fn ratios() {
    let (model, config, paths, root, q) = setup();
    let foot = model.link_id("left_ankle_roll_link").unwrap();
    let sole = Vector3::new(0.12, 0.03, -0.035);
    let mut poses = vec![Isometry3::identity(); model.links.len()];
    let fk = median_s(21, 20_000, || model.forward_kinematics_into(black_box(&root), black_box(&q), &mut poses).unwrap());
    let mj = MujocoBridge::open(&paths, &config.mjcf_path()).expect("MuJoCo");
    let t = root.translation.vector;
    let r = root.rotation.quaternion();
    let mut row = vec![t.x, t.y, t.z, r.w, r.i, r.j, r.k];
    row.extend_from_slice(&q);
    let batch = vec![row; 100];
    let mjf = median_s(7, 5, || { mj.forward_batch(black_box(&batch)).unwrap(); }) / 100.0;
    let jac = median_s(21, 20_000, || { black_box(model.point_jacobian(&poses, &root, foot, &sole)); });
    let fd = median_s(11, 200, || { black_box(fd_jacobian(&model, &root, &q, foot, &sole)); });
    println!("\nsummary (median, this run):");
    println!("  full-body FK, rust:            {:8.3} us", fk * 1e6);
    println!("  full-body mj_forward via pyo3: {:8.3} us  -> rust is {:.0}x faster", mjf * 1e6, mjf / fk);
    println!("  point Jacobian, geometric:     {:8.3} us", jac * 1e6);
    println!("  point Jacobian, central diff.: {:8.3} us  -> geometric is {:.0}x faster", fd * 1e6, fd / jac);
}

criterion_group!(kinematics, benches);

fn main() {
    kinematics();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
