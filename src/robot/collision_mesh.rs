//! Collision-mesh vertices of a URDF link, in the link frame (collision origin and scale applied).
//! Only the OBJ `v x y z` lines are read, by hand: that is all the vertices need, and tobj would
//! add faces, normals and materials mimic never uses.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::{RobotConfig, RobotError};

/// The URDF's collision elements, parsed once; vertices are read per link on demand.
pub struct CollisionMeshes {
    model_dir: std::path::PathBuf,
    robot: urdf_rs::Robot,
}

impl CollisionMeshes {
    pub fn load(config: &RobotConfig) -> Result<Self, RobotError> {
        let urdf_path = config.urdf_path();
        let robot = urdf_rs::read_file(&urdf_path).map_err(|e| RobotError::UrdfParse { path: urdf_path.clone(), reason: e.to_string() })?;
        Ok(Self { model_dir: config.model_dir(), robot })
    }

    /// Vertices of every mesh collision element of `link` (m, link frame).
    pub fn vertices(&self, link: &str) -> Result<Vec<Vector3<f64>>, RobotError> {
        let l = self.robot.links.iter().find(|l| l.name == link).ok_or_else(|| RobotError::UnknownLink {
            name: link.to_string(),
            valid: self.robot.links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>().join(", "),
        })?;
        let mut out = Vec::new();
        for c in &l.collision {
            let urdf_rs::Geometry::Mesh { filename, scale } = &c.geometry else { continue };
            let path = self.model_dir.join(filename.trim_start_matches("package://"));
            out.extend(read_obj_vertices(&path, scale.map(|v| Vector3::new(v[0], v[1], v[2])), &c.origin)?);
        }
        Ok(out)
    }
}

/// The `v` lines of an OBJ file, scaled and placed by the collision origin.
fn read_obj_vertices(path: &std::path::Path, scale: Option<Vector3<f64>>, o: &urdf_rs::Pose) -> Result<Vec<Vector3<f64>>, RobotError> {
    if path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) != Some("obj".into()) {
        return Err(RobotError::UrdfStructure { path: path.to_path_buf(), reason: "only OBJ collision meshes are read".into() });
    }
    let text = std::fs::read_to_string(path).map_err(|e| RobotError::UrdfParse { path: path.to_path_buf(), reason: e.to_string() })?;
    let s = scale.unwrap_or(Vector3::new(1.0, 1.0, 1.0));
    let link_from_mesh = Isometry3::from_parts(
        Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
        UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
    );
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
        out.push((link_from_mesh * Point3::new(v[0] * s.x, v[1] * s.y, v[2] * s.z)).coords);
    }
    Ok(out)
}
