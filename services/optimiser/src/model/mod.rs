//! The quasi-static model `M(15×20) · U = R` of section III of the paper.
//!
//! ```
//! use optimiser::{RoverModel, RoverState};
//! let model = RoverModel::new(&rover_config::Rover::default(), &rover_config::Model::default());
//! let mm = model.build(&RoverState::default())?;          // flat ground, nominal pose
//! let weight: f64 = mm.r[2];                               // force_z row: ΣN·n_z = m·g
//! assert!((weight - model.weight()).abs() < 1e-12);
//! # Ok::<(), optimiser::ModelError>(())
//! ```
//!
//! The unknowns, equations and sign conventions are listed in the crate documentation. Besides
//! the matrices in physical units ([`ModelMatrices::m`], [`ModelMatrices::r`]), the builder
//! eliminates the motor torques (`M_i = R·T_i`) and parametrises the remaining 14 forces over
//! the 5-dimensional solution set, `x = x0 + Z·z` with `Z` orthonormal; the solvers work on `z`.

mod assemble;
mod error;
mod forces;
mod given_torques;
mod layout;
mod matrices;
mod qr;
mod reduce;
mod rover_model;
mod state;

pub use error::{ModelError, NameSet};
pub use forces::Forces;
pub use layout::{
    COL_L_FRONT, COL_L_REAR, EQUATION_NAMES, EQUATIONS, FREEDOM, UNKNOWN_NAMES, UNKNOWNS, col_m,
    col_n, col_t,
};
pub(crate) use layout::{FORCE_EQUATIONS, FORCES};
pub use matrices::ModelMatrices;
pub(crate) use matrices::Reduced;
pub use reduce::MAX_CONDITION;
pub use rover_model::RoverModel;
pub use state::{ATTITUDE_LIMIT, CONTACT_LIMIT, RoverState, STOP_SLACK, StateField};
