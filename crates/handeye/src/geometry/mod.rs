//! Rigid-body geometry: quaternions (Hamilton, component order explicit in every name),
//! rotations, SE(3), unit dual quaternions and screw parameters.

pub mod dual_quat;
pub mod quat;
pub mod rotation;
pub mod screw;
pub mod se3;

pub use dual_quat::DualQuat;
pub use screw::Screw;
