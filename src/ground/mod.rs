//! World-coordinate motion: the ground plane from the people's feet (`ground_plane.rs`), soft
//! foot contacts (`soft_contact.rs`), the contact-aware root optimisation
//! (`ground_optimizer.rs`), and the stage that turns tracked camera-frame observations into
//! world-frame motions on one ground (`world_motion.rs`).

mod foot_lock;
mod ground_error;
mod ground_optimizer;
mod ground_plane;
mod soft_contact;
mod world_motion;

pub use foot_lock::{FootLockFigures, FootLockSettings, lock_feet};
pub use ground_error::GroundError;
pub use ground_optimizer::{GroundWeights, RootProblem, RootSolution, contacts, optimise_root};
pub use ground_plane::{FootPoints, GroundPlane, PlaneFit, fit_ground_plane};
pub use soft_contact::{contact_likelihood, contact_probabilities, contact_probabilities_moving};
pub use world_motion::{WorldMotions, WorldPerson, run};
