//! Offline subcommands and the arguments they share.

pub mod common;
pub mod compare;
pub mod solve;
pub mod sweep;
pub mod terrain;
pub mod validate;
pub mod bench;
pub mod report;
