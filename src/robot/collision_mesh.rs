//! Collision geometry of URDF links, in the link frame (collision origin and scale applied): mesh
//! vertices, spheres and cylinders. Only the OBJ `v x y z` lines are read, by hand: that is all
//! the vertices need, and tobj would add faces, normals and materials mimic never uses.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::{RobotConfig, RobotError};

/// One collision element of a link, in the link frame (m). Boxes are given as their 8 corners.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionShape {
    /// Mesh vertices (MuJoCo and parry collide their convex hull).
    Points(Vec<Vector3<f64>>),
    Sphere { centre: Vector3<f64>, radius_m: f64 },
    /// A cylinder between two end-cap centres.
    Cylinder { a: Vector3<f64>, b: Vector3<f64>, radius_m: f64 },
}

/// The URDF's collision elements, parsed once; each mesh file's vertices are read once, on demand.
pub struct CollisionMeshes {
    model_dir: std::path::PathBuf,
    robot: urdf_rs::Robot,
    /// Vertices of each mesh file read so far (file frame, unscaled).
    files: std::cell::RefCell<std::collections::HashMap<std::path::PathBuf, std::rc::Rc<Vec<Vector3<f64>>>>>,
}

impl CollisionMeshes {
    pub fn load(config: &RobotConfig) -> Result<Self, RobotError> {
        let urdf_path = config.urdf_path();
        let robot = urdf_rs::read_file(&urdf_path).map_err(|e| RobotError::UrdfParse { path: urdf_path.clone(), reason: e.to_string() })?;
        Ok(Self { model_dir: config.model_dir(), robot, files: Default::default() })
    }

    /// Names of the links that have at least one collision element, in URDF order.
    pub fn links_with_collision(&self) -> Vec<String> {
        self.robot.links.iter().filter(|l| !l.collision.is_empty()).map(|l| l.name.clone()).collect()
    }

    /// Every collision element of `link` (meshes as vertices, boxes as corners).
    pub fn shapes(&self, link: &str) -> Result<Vec<CollisionShape>, RobotError> {
        let l = self.link(link)?;
        let mut out = Vec::new();
        for c in &l.collision {
            let o = &c.origin;
            let link_from_geom = Isometry3::from_parts(
                Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
            );
            let at = |x: f64, y: f64, z: f64| (link_from_geom * Point3::new(x, y, z)).coords;
            out.push(match &c.geometry {
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let path = self.model_dir.join(filename.trim_start_matches("package://"));
                    CollisionShape::Points(self.placed_vertices(&path, scale.map(|v| Vector3::new(v[0], v[1], v[2])), o)?)
                }
                urdf_rs::Geometry::Sphere { radius } => CollisionShape::Sphere { centre: at(0.0, 0.0, 0.0), radius_m: *radius },
                // URDF cylinders run along their local z
                urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
                    CollisionShape::Cylinder { a: at(0.0, 0.0, -length / 2.0), b: at(0.0, 0.0, length / 2.0), radius_m: *radius }
                }
                urdf_rs::Geometry::Box { size } => {
                    let h = [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0];
                    let mut corners = Vec::with_capacity(8);
                    for i in 0..8 {
                        let sgn = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
                        corners.push(at(sgn(1) * h[0], sgn(2) * h[1], sgn(4) * h[2]));
                    }
                    CollisionShape::Points(corners)
                }
            });
        }
        Ok(out)
    }

    fn link(&self, link: &str) -> Result<&urdf_rs::Link, RobotError> {
        self.robot.links.iter().find(|l| l.name == link).ok_or_else(|| RobotError::UnknownLink {
            name: link.to_string(),
            valid: self.robot.links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// Vertices of every mesh collision element of `link` (m, link frame).
    pub fn vertices(&self, link: &str) -> Result<Vec<Vector3<f64>>, RobotError> {
        let l = self.link(link)?;
        let mut out = Vec::new();
        for c in &l.collision {
            let urdf_rs::Geometry::Mesh { filename, scale } = &c.geometry else { continue };
            let path = self.model_dir.join(filename.trim_start_matches("package://"));
            out.extend(self.placed_vertices(&path, scale.map(|v| Vector3::new(v[0], v[1], v[2])), &c.origin)?);
        }
        Ok(out)
    }
}

impl CollisionMeshes {
    /// A mesh file's vertices (read once per file), scaled and placed by the collision origin.
    fn placed_vertices(&self, path: &std::path::Path, scale: Option<Vector3<f64>>, o: &urdf_rs::Pose) -> Result<Vec<Vector3<f64>>, RobotError> {
        let cached = self.files.borrow().get(path).cloned();
        let raw = match cached {
            Some(v) => v,
            None => {
                let v = std::rc::Rc::new(read_obj_vertices(path)?);
                self.files.borrow_mut().insert(path.to_path_buf(), v.clone());
                v
            }
        };
        let s = scale.unwrap_or(Vector3::new(1.0, 1.0, 1.0));
        let link_from_mesh = Isometry3::from_parts(Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]), UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]));
        Ok(raw.iter().map(|v| (link_from_mesh * Point3::new(v.x * s.x, v.y * s.y, v.z * s.z)).coords).collect())
    }
}

/// The `v` lines of an OBJ file (file frame, unscaled).
fn read_obj_vertices(path: &std::path::Path) -> Result<Vec<Vector3<f64>>, RobotError> {
    if path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) != Some("obj".into()) {
        return Err(RobotError::UrdfStructure { path: path.to_path_buf(), reason: "only OBJ collision meshes are read".into() });
    }
    let text = std::fs::read_to_string(path).map_err(|e| RobotError::UrdfParse { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        if w.next() != Some("v") {
            continue;
        }
        let v: Vec<f64> = w.take(3).map(|x| x.parse::<f64>()).collect::<Result<_, _>>().map_err(|e| RobotError::UrdfParse {
            path: path.to_path_buf(),
            reason: format!("line {}: {e}", i + 1),
        })?;
        if v.len() != 3 {
            return Err(RobotError::UrdfParse { path: path.to_path_buf(), reason: format!("line {}: a vertex needs 3 numbers", i + 1) });
        }
        out.push(Vector3::new(v[0], v[1], v[2]));
    }
    Ok(out)
}
