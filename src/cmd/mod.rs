//! Offline subcommands and the arguments they share.

pub mod bench;
pub mod common;
pub mod compare;
pub mod report;
pub mod solve;
pub mod sweep;
pub mod terrain;
pub mod validate;
