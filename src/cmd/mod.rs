//! Offline subcommands and the arguments they share.

pub mod common;
pub mod compare;
pub mod terrain;
