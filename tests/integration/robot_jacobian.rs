//! Geometric Jacobians against central finite differences of the forward kinematics.

use crate::common::*;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

/// Pose after moving coordinate `k` of [root xyz, root rotation (world-frame exp map), q] by `h`.
fn perturbed(root: &Isometry3<f64>, q: &[f64], k: usize, h: f64) -> (Isometry3<f64>, Vec<f64>) {
    let mut root = *root;
    let mut q = q.to_vec();
    match k {
        0..=2 => root.translation.vector[k] += h,
        3..=5 => {
            let delta = UnitQuaternion::from_scaled_axis(Vector3::ith(k - 3, h));
            root = Isometry3::from_parts(Translation3::from(root.translation.vector), delta * root.rotation);
        }
        _ => q[k - 6] += h,
    }
    (root, q)
}

#[test]
fn point_jacobian_matches_central_finite_differences() {
    let model = g1_model();
    let mut rng = rng(11);
    let h = 1e-6;
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let root = random_pose(&mut rng);
        let q = random_q(&model, &mut rng);
        let poses = model.forward_kinematics(&root, &q).unwrap();
        for _ in 0..5 {
            let link = rng.random_range(0..model.links.len());
            let point = Vector3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
            let jac = model.point_jacobian(&poses, &root, link, &point);
            for k in 0..6 + model.dof() {
                let (rp, qp) = perturbed(&root, &q, k, h);
                let (rm, qm) = perturbed(&root, &q, k, -h);
                let plus = model.forward_kinematics(&rp, &qp).unwrap()[link];
                let minus = model.forward_kinematics(&rm, &qm).unwrap()[link];
                let lin = ((plus * Point3::from(point)) - (minus * Point3::from(point))) / (2.0 * h);
                let ang = (plus.rotation * minus.rotation.inverse()).scaled_axis() / (2.0 * h);
                let err_lin = (jac.fixed_view::<3, 1>(0, k) - lin).norm();
                let err_ang = (jac.fixed_view::<3, 1>(3, k) - ang).norm();
                worst = worst.max(err_lin).max(err_ang);
                assert!(err_lin < 1e-6, "linear column {k} of link {}: error {err_lin}", model.links[link].name);
                assert!(err_ang < 1e-6, "angular column {k} of link {}: error {err_ang}", model.links[link].name);
            }
        }
    }
    eprintln!("Jacobian vs central differences: worst column error {worst:.2e}");
}

#[test]
fn joints_outside_a_links_chain_do_not_move_it() {
    let model = g1_model();
    let foot = model.link_id("left_ankle_roll_link").unwrap();
    let root = Isometry3::identity();
    let q = vec![0.0; model.dof()];
    let poses = model.forward_kinematics(&root, &q).unwrap();
    let jac = model.point_jacobian(&poses, &root, foot, &Vector3::zeros());
    for (i, joint) in model.joints.iter().enumerate() {
        let in_chain = joint.name.starts_with("left_hip") || joint.name.starts_with("left_knee") || joint.name.starts_with("left_ankle");
        let col_norm = jac.column(6 + i).norm();
        assert_eq!(col_norm > 0.0, in_chain, "{} column norm {col_norm}", joint.name);
    }
}
