//! The robot's kinematic tree built from its URDF: forward kinematics of every link, geometric
//! Jacobians of points on links, joint limits and mass.
//!
//! Conventions: world frame Z up, metres, radians. A link's frame is its URDF link frame (the
//! frame of the joint that moves it), which is also the MuJoCo body frame of the same name.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix6xX, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{RobotConfig, RobotError};

/// Index of a link in [`RobotModel::links`] (parents always come before their children).
pub type LinkId = usize;

/// Limits of one actuated joint, as written in the URDF `<limit>` element.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct JointLimits {
    pub lower_rad: f64,
    pub upper_rad: f64,
    pub velocity_rad_per_s: f64,
    pub effort_nm: f64,
}

/// How a link moves relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Fixed,
    /// Rotation about `axis` (in the link frame) by q[index].
    Revolute { index: usize, axis: Unit<Vector3<f64>> },
    /// Translation along `axis` (in the link frame) by q[index].
    Prismatic { index: usize, axis: Unit<Vector3<f64>> },
}

/// One actuated (1-DoF) joint; `index` in the joint vector is its position in [`RobotModel::joints`].
#[derive(Debug, Clone)]
pub struct ActuatedJoint {
    pub name: String,
    /// The link this joint moves (its frame is the joint frame).
    pub link: LinkId,
    pub axis_in_link: Vector3<f64>,
    pub prismatic: bool,
    pub limits: JointLimits,
}

/// One rigid link of the tree.
#[derive(Debug, Clone)]
pub struct Link {
    pub name: String,
    pub parent: Option<LinkId>,
    /// parent_from_link with the joint at zero (the URDF joint origin).
    pub parent_from_link_at_zero: Isometry3<f64>,
    /// Index of the actuated joint that moves this link, if any.
    pub joint: Option<usize>,
    pub mass_kg: f64,
    pub com_in_link: Vector3<f64>,
    motion: Motion,
}

/// The kinematic model: links in topological order and the actuated joints in config order.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<ActuatedJoint>,
    link_by_name: HashMap<String, LinkId>,
}

impl RobotModel {
    /// Loads the URDF named by a robot config, with the config's joint order.
    pub fn load(config: &RobotConfig) -> Result<Self, RobotError> {
        config.require_model()?;
        Self::from_urdf_file(&config.urdf_path(), &config.joints)
    }

    /// Parses a URDF file; `joint_order` names every movable joint exactly once.
    pub fn from_urdf_file(path: &Path, joint_order: &[String]) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                RobotError::ModelFolderMissing { path: path.parent().unwrap_or(path).to_path_buf() }
            } else {
                RobotError::UrdfParse { path: path.to_path_buf(), reason: e.to_string() }
            }
        })?;
        Self::from_urdf_str(&text, path, joint_order)
    }

    /// Parses URDF text; `path` only names the source in errors.
    pub fn from_urdf_str(text: &str, path: &Path, joint_order: &[String]) -> Result<Self, RobotError> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| RobotError::UrdfParse { path: path.to_path_buf(), reason: e.to_string() })?;
        build(&robot, path, joint_order)
    }

    /// Number of actuated joints (length of every joint vector).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn link_id(&self, name: &str) -> Result<LinkId, RobotError> {
        self.link_by_name.get(name).copied().ok_or_else(|| RobotError::UnknownLink {
            name: name.to_string(),
            valid: self.links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// The actuated joints that move `link` (its chain up to the root), in no particular order.
    pub fn chain_joints(&self, link: LinkId) -> Vec<usize> {
        let mut out = Vec::new();
        let mut at = Some(link);
        while let Some(l) = at {
            if let Some(j) = self.links[l].joint {
                out.push(j);
            }
            at = self.links[l].parent;
        }
        out
    }

    /// The nearest actuated joint above joint `j` (toward the root), if any.
    pub fn parent_joint(&self, j: usize) -> Option<usize> {
        let mut at = self.links[self.joints[j].link].parent;
        while let Some(l) = at {
            if let Some(p) = self.links[l].joint {
                return Some(p);
            }
            at = self.links[l].parent;
        }
        None
    }

    /// The actuated joints (indices) on the tree path between two links: the joints whose angles
    /// change the links' relative pose.
    pub fn joints_between(&self, a: LinkId, b: LinkId) -> Vec<usize> {
        let up = |mut l: LinkId| {
            let mut chain = vec![l];
            while let Some(p) = self.links[l].parent {
                chain.push(p);
                l = p;
            }
            chain
        };
        let (ca, cb) = (up(a), up(b));
        let common = ca.iter().find(|l| cb.contains(l)).copied();
        let below = |chain: &[LinkId]| chain.iter().take_while(|l| Some(**l) != common).filter_map(|l| self.links[*l].joint).collect::<Vec<_>>();
        let mut out = below(&ca);
        out.extend(below(&cb));
        out
    }

    pub fn joint_index(&self, name: &str) -> Result<usize, RobotError> {
        self.joints.iter().position(|j| j.name == name).ok_or_else(|| RobotError::UnknownJoint {
            name: name.to_string(),
            valid: self.joints.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// The model with each named joint's limits narrowed to its range (rad, [lower, upper]),
    /// intersected with its own: retargeting's ranges (`robot.toml` `[retarget.joint_range_rad]`).
    /// An unknown joint, or a range that is empty or leaves the model's limits entirely, is an error.
    pub fn with_ranges(&self, ranges: &std::collections::BTreeMap<String, [f64; 2]>) -> Result<Self, RobotError> {
        let mut out = self.clone();
        for (name, &[lo, hi]) in ranges {
            let j = out.joint_index(name)?;
            let limits = &mut out.joints[j].limits;
            let (lower, upper) = (limits.lower_rad.max(lo), limits.upper_rad.min(hi));
            if !(lower < upper) {
                return Err(RobotError::RetargetRange {
                    joint: name.clone(),
                    reason: format!("the range [{lo}, {hi}] rad leaves nothing of the model's limits [{}, {}] rad; fix: give lower < upper inside them", limits.lower_rad, limits.upper_rad),
                });
            }
            (limits.lower_rad, limits.upper_rad) = (lower, upper);
        }
        Ok(out)
    }

    /// Sum of all link masses (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.links.iter().map(|l| l.mass_kg).sum()
    }

    /// Forward kinematics: world_from_link for every link, written into `world_from_link`
    /// (length = number of links). `q` is in config joint order.
    /// world_from_link[i] = world_from_link[parent] · parent_from_link_at_zero · motion(q).
    pub fn forward_kinematics_into(
        &self,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        world_from_link: &mut [Isometry3<f64>],
    ) -> Result<(), RobotError> {
        if q.len() != self.joints.len() {
            return Err(RobotError::JointCount { expected: self.joints.len(), got: q.len() });
        }
        assert_eq!(world_from_link.len(), self.links.len(), "output slice must hold one pose per link");
        for (i, link) in self.links.iter().enumerate() {
            let parent_pose = match link.parent {
                Some(p) => world_from_link[p],
                None => *world_from_root,
            };
            let local = match link.motion {
                Motion::Fixed => link.parent_from_link_at_zero,
                Motion::Revolute { index, axis } => {
                    link.parent_from_link_at_zero
                        * UnitQuaternion::from_axis_angle(&axis, q[index])
                }
                Motion::Prismatic { index, axis } => {
                    link.parent_from_link_at_zero * Translation3::from(axis.into_inner() * q[index])
                }
            };
            world_from_link[i] = parent_pose * local;
        }
        Ok(())
    }

    /// Forward kinematics returning a new vector of world_from_link poses.
    pub fn forward_kinematics(
        &self,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
    ) -> Result<Vec<Isometry3<f64>>, RobotError> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        self.forward_kinematics_into(world_from_root, q, &mut poses)?;
        Ok(poses)
    }

    /// Geometric Jacobian of a point fixed on `link`, from poses given by forward kinematics.
    ///
    /// Columns: [root linear velocity (world, 3), root angular velocity (world, 3), q̇ (dof)].
    /// Rows: [linear velocity of the point (world, 3), angular velocity of the link (world, 3)].
    /// For a revolute joint with world axis a at origin o: column = [a × (p − o), a];
    /// prismatic: [a, 0]; root rotation column k: [e_k × (p − p_root), e_k].
    pub fn point_jacobian(
        &self,
        world_from_link: &[Isometry3<f64>],
        world_from_root: &Isometry3<f64>,
        link: LinkId,
        point_in_link: &Vector3<f64>,
    ) -> Matrix6xX<f64> {
        let mut jac = Matrix6xX::zeros(6 + self.joints.len());
        self.point_jacobian_into(world_from_link, world_from_root, link, point_in_link, &mut jac);
        jac
    }

    /// [`point_jacobian`](Self::point_jacobian) into a 6 × (6 + dof) buffer (overwritten), so a
    /// solver can reuse one allocation.
    pub fn point_jacobian_into(
        &self,
        world_from_link: &[Isometry3<f64>],
        world_from_root: &Isometry3<f64>,
        link: LinkId,
        point_in_link: &Vector3<f64>,
        jac: &mut Matrix6xX<f64>,
    ) {
        jac.fill(0.0);
        self.for_each_jacobian_column(world_from_link, world_from_root, link, point_in_link, |c, lin, ang| {
            jac.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, c).copy_from(&ang);
        });
    }

    /// The non-zero columns of [`point_jacobian`](Self::point_jacobian): `f(column, linear,
    /// angular)` for the six root columns and each joint on the link's chain (every other column
    /// is zero), so a solver can fill only those.
    pub fn for_each_jacobian_column(
        &self,
        world_from_link: &[Isometry3<f64>],
        world_from_root: &Isometry3<f64>,
        link: LinkId,
        point_in_link: &Vector3<f64>,
        mut f: impl FnMut(usize, Vector3<f64>, Vector3<f64>),
    ) {
        let point_in_world = world_from_link[link] * nalgebra::Point3::from(*point_in_link);
        let r = point_in_world.coords - world_from_root.translation.vector;
        for k in 0..3 {
            let e = Vector3::ith(k, 1.0);
            f(k, e, Vector3::zeros());
            f(3 + k, e.cross(&r), e);
        }
        let mut current = Some(link);
        while let Some(id) = current {
            let l = &self.links[id];
            let frame = &world_from_link[id];
            match l.motion {
                Motion::Fixed => {}
                Motion::Revolute { index, axis } => {
                    let a = frame.rotation * axis.into_inner();
                    f(6 + index, a.cross(&(point_in_world.coords - frame.translation.vector)), a);
                }
                Motion::Prismatic { index, axis } => {
                    f(6 + index, frame.rotation * axis.into_inner(), Vector3::zeros());
                }
            }
            current = l.parent;
        }
    }

    /// Joint limits as vectors in joint order (lower, upper).
    pub fn position_limits(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.joints.iter().map(|j| j.limits.lower_rad).collect(),
            self.joints.iter().map(|j| j.limits.upper_rad).collect(),
        )
    }
}

fn isometry_from_pose(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [roll, pitch, yaw] = *pose.rpy;
    // URDF rpy: R = Rz(yaw)·Ry(pitch)·Rx(roll), which is nalgebra's from_euler_angles(roll, pitch, yaw).
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(roll, pitch, yaw));
    Isometry3::from_parts(Translation3::new(x, y, z), rotation)
}

fn build(robot: &urdf_rs::Robot, path: &Path, joint_order: &[String]) -> Result<RobotModel, RobotError> {
    let structure = |reason: String| RobotError::UrdfStructure { path: path.to_path_buf(), reason };
    if robot.links.is_empty() {
        return Err(structure("no <link> elements".into()));
    }
    let link_names: HashMap<&str, usize> =
        robot.links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
    if link_names.len() != robot.links.len() {
        return Err(structure("two links share a name".into()));
    }
    // child link -> joint (each link has at most one parent joint)
    let mut joint_of_child: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for joint in &robot.joints {
        for end in [&joint.parent.link, &joint.child.link] {
            if !link_names.contains_key(end.as_str()) {
                return Err(structure(format!("joint '{}' names unknown link '{}'", joint.name, end)));
            }
        }
        if joint_of_child.insert(joint.child.link.as_str(), joint).is_some() {
            return Err(structure(format!("link '{}' has two parent joints", joint.child.link)));
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !joint_of_child.contains_key(n))
        .collect();
    if roots.len() != 1 {
        return Err(structure(format!("expected one root link, found {}: {}", roots.len(), roots.join(", "))));
    }

    // Movable joints must match the configured order exactly.
    let movable: Vec<&urdf_rs::Joint> = robot
        .joints
        .iter()
        .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
        .collect();
    let movable_names = || movable.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ");
    for name in joint_order {
        if !movable.iter().any(|j| &j.name == name) {
            return Err(RobotError::UnknownJoint { name: name.clone(), valid: movable_names() });
        }
    }
    for joint in &movable {
        if !joint_order.contains(&joint.name) {
            return Err(structure(format!(
                "movable joint '{}' is missing from the configured joint order",
                joint.name
            )));
        }
    }

    // Breadth-first order from the root so parents precede children.
    let mut children: HashMap<&str, Vec<&str>> = HashMap::new();
    for joint in &robot.joints {
        children.entry(joint.parent.link.as_str()).or_default().push(joint.child.link.as_str());
    }
    let mut order: Vec<&str> = vec![roots[0]];
    let mut head = 0;
    while head < order.len() {
        if let Some(kids) = children.get(order[head]) {
            order.extend(kids.iter().copied());
        }
        head += 1;
    }
    if order.len() != robot.links.len() {
        return Err(structure("the joint graph has a cycle or disconnected links".into()));
    }
    let link_by_name: HashMap<String, LinkId> =
        order.iter().enumerate().map(|(i, n)| (n.to_string(), i)).collect();

    let mut links = Vec::with_capacity(order.len());
    let mut joints: Vec<Option<ActuatedJoint>> = vec![None; joint_order.len()];
    for (id, name) in order.iter().enumerate() {
        let urdf_link = &robot.links[link_names[name]];
        let inertial = &urdf_link.inertial;
        let (parent, origin, motion, joint) = match joint_of_child.get(name) {
            None => (None, Isometry3::identity(), Motion::Fixed, None),
            Some(j) => {
                let parent = link_by_name[j.parent.link.as_str()];
                let origin = isometry_from_pose(&j.origin);
                let raw_axis = Vector3::from(*j.axis.xyz);
                let (motion, index) = match j.joint_type {
                    urdf_rs::JointType::Fixed => (Motion::Fixed, None),
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous | urdf_rs::JointType::Prismatic => {
                        let axis = Unit::try_new(raw_axis, 1e-12)
                            .ok_or_else(|| structure(format!("joint '{}' has a zero axis", j.name)))?;
                        let index = joint_order.iter().position(|n| n == &j.name).expect("checked above");
                        let prismatic = matches!(j.joint_type, urdf_rs::JointType::Prismatic);
                        let continuous = matches!(j.joint_type, urdf_rs::JointType::Continuous);
                        let limits = JointLimits {
                            lower_rad: if continuous { f64::NEG_INFINITY } else { j.limit.lower },
                            upper_rad: if continuous { f64::INFINITY } else { j.limit.upper },
                            velocity_rad_per_s: j.limit.velocity,
                            effort_nm: j.limit.effort,
                        };
                        if !(limits.lower_rad <= limits.upper_rad) {
                            return Err(structure(format!(
                                "joint '{}' has lower limit {} above upper limit {}",
                                j.name, limits.lower_rad, limits.upper_rad
                            )));
                        }
                        joints[index] = Some(ActuatedJoint {
                            name: j.name.clone(),
                            link: id,
                            axis_in_link: axis.into_inner(),
                            prismatic,
                            limits,
                        });
                        let motion = if prismatic {
                            Motion::Prismatic { index, axis }
                        } else {
                            Motion::Revolute { index, axis }
                        };
                        (motion, Some(index))
                    }
                    ref other => {
                        return Err(structure(format!("joint '{}' has unsupported type {:?}", j.name, other)));
                    }
                };
                (Some(parent), origin, motion, index)
            }
        };
        links.push(Link {
            name: name.to_string(),
            parent,
            parent_from_link_at_zero: origin,
            joint,
            mass_kg: inertial.mass.value,
            com_in_link: Vector3::from(*inertial.origin.xyz),
            motion,
        });
    }
    let joints = joints.into_iter().map(|j| j.expect("every configured joint was found")).collect();
    Ok(RobotModel { name: robot.name.clone(), links, joints, link_by_name })
}
