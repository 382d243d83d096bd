//! `rover terrain --preview PATH.png`: render the configured ground before driving on it.

use crate::cmd::common::LaunchArgs;
use crate::cmd::output::outln;
use anyhow::{Context, Result};
use std::path::PathBuf;

/// `rover terrain [FILE] [--set k=v]... --preview PATH.png`
#[derive(clap::Args, Debug)]
pub struct TerrainArgs {
    #[command(flatten)]
    launch: LaunchArgs,
    /// Write a PNG: a shaded height map for 3D terrain, the profile for 2D terrain.
    #[arg(long, value_name = "PATH.png")]
    preview: PathBuf,
}

/// Entry point of `rover terrain`.
pub fn run(args: &TerrainArgs) -> Result<()> {
    let cfg = args.launch.load()?;
    let info = simulator::preview(&cfg, &args.preview).with_context(|| {
        let kind = format!("{:?}", cfg.terrain.kind).to_lowercase();
        format!("rendering terrain `{kind}`")
    })?;
    outln!(
        "wrote {} ({}x{} px, {}): x {:.2}..{:.2} m, {} {:.2}..{:.2} m, ground height {:.3}..{:.3} m",
        args.preview.display(),
        info.width,
        info.height,
        if info.profile {
            "side view"
        } else {
            "height map"
        },
        info.x_range.0,
        info.x_range.1,
        if info.profile { "z" } else { "y" },
        info.v_range.0,
        info.v_range.1,
        info.z_range.0,
        info.z_range.1
    )?;
    Ok(())
}
