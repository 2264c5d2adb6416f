//! Robust calibration after seed 001 (Schmidt, Vogt, Niemann 2003): selection of movement pairs
//! for numerical stability (sec. 4.1, [`selection`]) and RANSAC against bad robot poses
//! (sec. 4.2, [`mod@ransac`]), put together in [`pipeline`].
//!
//! The pipeline: form all relative movements from the poses
//! ([`crate::motion::motions_from_poses`] with [`crate::PairSelection::All`]; for long recordings
//! a sample of them stratified by time, [`sample`], so that everything stays linear in the
//! frames), pre-select them by
//! camera rotation angle ([`selection::preselect`]), select the best-rated pairs
//! ([`selection::select_exhaustive`] up to about 45 frames, [`selection::select_scalable`]
//! beyond), run [`ransac::ransac`] on the selected movements, and solve again on the consistent ones
//! ([`pipeline::calibrate_robust`], reached through [`crate::CalibrateOptions::robust`]).

pub(crate) mod minimal;
pub mod pipeline;
pub mod ransac;
pub mod sample;
pub mod selection;

pub use pipeline::{calibrate_robust, PairCount, Refit, RobustOptions, RobustReport, RIVAL_REFUSAL};
pub use ransac::{ransac, RansacOptions, RansacResult};
pub use selection::{preselect, select_exhaustive, select_scalable, Selection};
