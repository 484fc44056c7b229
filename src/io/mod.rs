//! Readers and writers: video (through ffmpeg), 3DB outputs and mimic's 3DB sequence file, BVH, ASF/AMC, NumPy arrays, the holosoma demo motions (OMOMO torch tensors, climb .npy).

pub mod asf_amc;
pub mod bvh;
pub mod g1_csv;
pub mod holosoma;
mod human_world;
mod io_error;
mod length_unit;
mod motion_input;
pub mod np_array;
pub mod sam3d;
pub mod torch_tensor;
pub mod video;
mod video_writer;

pub use human_world::write_human_world;
pub use io_error::IoError;
pub use length_unit::LengthUnit;
pub use motion_input::{KINDS, MotionInput, read_input};
pub use sam3d::{Sam3dDetection, Sam3dPerson, Sam3dSequence};
pub use video::{VideoFrame, VideoInfo, VideoReader};
pub use video_writer::VideoWriter;
