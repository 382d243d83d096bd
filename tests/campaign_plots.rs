//! The PNG plots of `rover campaign`: a small campaign of real runs writes Figs. 6 and 7 from
//! its figure run's traces and the ratio and friction plots from its rows, each a 1000 × 600
//! image that decodes and is not blank; without the traces it still writes the other three.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

/// Every plot of a campaign with a figure run.
const PLOTS: [&str; 6] = [
    "fig6_trajectory.png",
    "fig7_slip.png",
    "fig7_rear_slip.png",
    "ratio_by_terrain.png",
    "slip_vs_friction.png",
    "completion_vs_friction.png",
];

/// Longest a campaign of the test may take.
const LIMIT: Duration = Duration::from_secs(120);

/// Runs `rover campaign` with `args` and the test's options to its end.
fn run(args: &[&Path]) -> (bool, String, String) {
    let mut all: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    all.extend(["--quiet", "--jobs", "2", "--launch", "launch.toml"].map(std::ffi::OsStr::new));
    common::campaign::run(&all, LIMIT)
}

/// Two terrains × two replicates of torque and speed control over 0.4 m, the first terrain's
/// first replicate kept as the figure run.
fn spec(dir: &Path) -> PathBuf {
    let p = dir.join("plots.toml");
    std::fs::write(
        &p,
        r#"
[campaign]
modes = ["torque", "speed"]
frictions = [0.7]
replicates = 2
distance_m = 0.4
[[campaign.terrain]]
kind = "type1"
seeds = [1, 2]
[campaign.figure]
terrain = "type1"
seed = 1
friction = 0.7
"#,
    )
    .unwrap();
    p
}

/// (width, height, distinct colours) of a PNG file.
fn png_info(path: &Path) -> (u32, u32, usize) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let mut colours: Vec<&[u8]> = buf[..info.buffer_size()]
        .chunks(info.color_type.samples())
        .collect();
    colours.sort_unstable();
    colours.dedup();
    (info.width, info.height, colours.len())
}

/// A readable plot: 1000 × 600, with anti-aliased text and several series' colours.
fn assert_plot(path: &Path) {
    let (w, h, colours) = png_info(path);
    assert_eq!((w, h), (1000, 600), "{}", path.display());
    assert!(
        colours > 50,
        "{} looks blank: {colours} colours",
        path.display()
    );
}

#[test]
fn campaign_writes_its_plots() {
    let dir = common::TempDir::new("campaign-plots");
    let spec = spec(dir.path());
    let out = dir.join("out");

    let (ok, stdout, stderr) = run(&[&spec, Path::new("--out"), &out]);
    assert!(ok, "{stdout}\n{stderr}");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    assert!(
        stats["baselines"]["speed"]["valid_pairs"].as_u64() > Some(0),
        "no valid pair to plot: {stats}"
    );
    for name in PLOTS {
        let path = out.join(name);
        assert!(
            stdout.contains(&format!("wrote {}", path.display())),
            "{name} not reported:\n{stdout}"
        );
        assert_plot(&path);
    }

    // Without the traces the figure plots are skipped with a warning naming the trace; the
    // plots of the rows are still written.
    std::fs::remove_dir_all(out.join("traces")).unwrap();
    for name in PLOTS {
        std::fs::remove_file(out.join(name)).unwrap();
    }
    let (ok, stdout, stderr) = run(&[&spec, Path::new("--out"), &out]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stderr.contains("does not exist"), "{stderr}");
    for name in &PLOTS[..3] {
        assert!(!out.join(name).exists(), "{name} drawn without a trace");
    }
    for name in &PLOTS[3..] {
        assert_plot(&out.join(name));
    }
}
