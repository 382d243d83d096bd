//! `rover compare`: the same scenario once per controller mode, side by side.
//!
//! Each mode runs as its own stack with its own service prefix and trace, two at a time on this
//! two-core machine. The table gives total slip S (eq. 9), slip per wheel, distance, final
//! positions and how far apart they ended (the paper counts a run as valid only within 0.1 m),
//! torque and energy, and the reduction of S by torque control. A mode whose run did not
//! finish (its outcome is in the table) makes the comparison invalid and the command fail.
//! Each mode records its own trace beside `recorder.path` (`runs/latest-torque.mcap`, ...), and
//! the output names every one, and which replaced the trace of an earlier comparison.

use crate::cmd::common::LaunchArgs;
use crate::launcher::{self, Options, Summary};
use anyhow::{Result, bail};
use rover_config::{ControllerMode, LaunchConfig};
use serde::Serialize;
use serde::ser::SerializeMap;
use shm_types::WHEEL_NAMES;
use std::path::PathBuf;

/// `rover compare [FILE] [--set k=v]... [--modes torque,speed,speed-sync] [--summary-json PATH]`
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    launch: LaunchArgs,
    /// Controller modes to run, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "torque,speed,speed-sync")]
    modes: Vec<String>,
    /// Write the comparison as JSON.
    #[arg(long, value_name = "PATH")]
    summary_json: Option<PathBuf>,
    /// Runs at the same time (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
}

/// Values by name in the order of `--modes`, written as a JSON object in that order.
#[derive(Debug, Clone, PartialEq)]
pub struct InOrder<V>(pub Vec<(String, V)>);

impl<V> InOrder<V> {
    /// The value of `name`.
    pub fn get(&self, name: &str) -> Option<&V> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    /// The names, in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(|(n, _)| n.as_str())
    }

    /// (name, value), in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &V)> {
        self.0.iter().map(|(n, v)| (n.as_str(), v))
    }
}

impl<V: Serialize> Serialize for InOrder<V> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, value) in &self.0 {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// The comparison as written by `--summary-json`; every table is in the order of `--modes`.
#[derive(Debug, Serialize)]
pub struct Comparison {
    /// Each mode's launch summary.
    pub modes: InOrder<Summary>,
    /// Distance between final positions, per pair `a-b` (m).
    pub final_distance_apart_m: InOrder<f64>,
    /// Reduction of S by torque control against each other mode (%), positive = less slip.
    pub slip_reduction_pct: InOrder<f64>,
    /// Whether the comparison is valid: every mode finished, and every pair ended within
    /// 0.1 m (the paper's rule).
    pub valid: bool,
    /// Why it is not valid (empty when it is).
    pub invalid_because: Vec<String>,
}

/// A controller mode by its launch-file name.
pub fn parse_mode(s: &str) -> Result<ControllerMode> {
    ControllerMode::parse(s.trim()).ok_or_else(|| {
        let names: Vec<&str> = ControllerMode::ALL.iter().map(|m| m.as_str()).collect();
        anyhow::anyhow!(
            "unknown controller mode `{}` ({})",
            s.trim(),
            names.join(", ")
        )
    })
}

/// The launch description of one mode's run: own prefix and trace path.
pub fn mode_config(base: &LaunchConfig, mode: ControllerMode) -> LaunchConfig {
    let mut cfg = base.clone();
    cfg.controller.mode = mode;
    cfg.stack.prefix = format!("{}_{}", base.stack.prefix, mode.as_str().replace('-', "_"));
    let path = PathBuf::from(&base.recorder.path);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "trace".into());
    cfg.recorder.path = path
        .with_file_name(format!("{stem}-{}.mcap", mode.as_str()))
        .to_string_lossy()
        .to_string();
    cfg
}

/// Runs every mode (at most `jobs` at once) and compares them, in the order given; `inputs`
/// are the files the runs read (the launch file), which no trace may overwrite.
pub fn compare(
    base: &LaunchConfig,
    modes: &[ControllerMode],
    jobs: usize,
    inputs: &[PathBuf],
) -> Result<Comparison> {
    for (i, m) in modes.iter().enumerate() {
        if modes[..i].contains(m) {
            bail!("mode `{}` is listed twice", m.as_str());
        }
    }
    let configs: Vec<_> = modes.iter().map(|&m| mode_config(base, m)).collect();
    let mut results: Vec<Option<Result<Summary>>> = (0..configs.len()).map(|_| None).collect();
    for batch in (0..configs.len()).collect::<Vec<_>>().chunks(jobs.max(1)) {
        std::thread::scope(|s| {
            let handles: Vec<_> = batch
                .iter()
                .map(|&i| {
                    let cfg = &configs[i];
                    let inputs = inputs.to_vec();
                    (
                        i,
                        s.spawn(move || {
                            launcher::execute(
                                cfg,
                                &Options {
                                    run_dir: None,
                                    quiet: true,
                                    inputs,
                                },
                            )
                        }),
                    )
                })
                .collect();
            for (i, h) in handles {
                results[i] = Some(
                    h.join()
                        .unwrap_or_else(|_| Err(anyhow::anyhow!("run thread panicked"))),
                );
            }
        });
    }
    let mut summaries = Vec::new();
    for (mode, r) in modes.iter().zip(results) {
        let s = r.expect("every mode ran")?;
        if !s.finished() {
            tracing::warn!(
                "the {} run did not finish ({}): {}",
                mode.as_str(),
                s.outcome.as_str(),
                s.outcome_reason
            );
        }
        summaries.push((mode.as_str().to_string(), s));
    }
    Ok(tabulate(InOrder(summaries)))
}

/// The comparison of the modes' summaries, every table in their order.
fn tabulate(modes: InOrder<Summary>) -> Comparison {
    let mut apart = Vec::new();
    let mut far = Vec::new();
    for (i, (a, sa)) in modes.0.iter().enumerate() {
        for (b, sb) in &modes.0[i + 1..] {
            let (pa, pb) = (sa.final_position_m, sb.final_position_m);
            let d = ((pa[0] - pb[0]).powi(2) + (pa[1] - pb[1]).powi(2) + (pa[2] - pb[2]).powi(2))
                .sqrt();
            if d >= 0.1 {
                far.push(format!(
                    "final positions of {a} and {b} {d:.3} m apart (more than 0.1 m)"
                ));
            }
            apart.push((pair_key(a, b), d));
        }
    }
    let apart = InOrder(apart);
    let mut reduction = Vec::new();
    if let Some(t) = modes.get("torque") {
        for (name, s) in modes.iter() {
            if name != "torque" && s.total_slip_m > 0.0 {
                reduction.push((
                    reduction_key(name),
                    100.0 * (s.total_slip_m - t.total_slip_m) / s.total_slip_m,
                ));
            }
        }
    }
    let reduction = InOrder(reduction);
    let mut invalid_because: Vec<String> = modes
        .iter()
        .filter(|(_, s)| !s.finished())
        .map(|(name, s)| {
            format!(
                "{name} did not finish: {} ({})",
                s.outcome.as_str(),
                s.outcome_reason
            )
        })
        .collect();
    invalid_because.extend(far);
    Comparison {
        modes,
        final_distance_apart_m: apart,
        slip_reduction_pct: reduction,
        valid: invalid_because.is_empty(),
        invalid_because,
    }
}

/// How a cell sits in its column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Against the column's left edge (names, words).
    Left,
    /// Against the column's right edge (numbers).
    Right,
}

/// Space between two columns.
pub const COLUMN_GAP: &str = "  ";

/// `rows` laid out as columns: each column as wide as its widest cell (in characters),
/// [`COLUMN_GAP`] between columns, cells aligned by `align` (columns past its end are
/// right-aligned), a missing cell left blank, and no space at the end of a line.
pub fn layout(rows: &[Vec<String>], align: &[Align]) -> String {
    let n = rows.iter().map(Vec::len).max().unwrap_or(0);
    let mut widths = vec![0; n];
    for row in rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut s = String::new();
    for row in rows {
        let mut line = String::new();
        for (i, &w) in widths.iter().enumerate() {
            if i > 0 {
                line.push_str(COLUMN_GAP);
            }
            let cell = row.get(i).map_or("", String::as_str);
            match align.get(i).copied().unwrap_or(Align::Right) {
                Align::Left => line.push_str(&format!("{cell:<w$}")),
                Align::Right => line.push_str(&format!("{cell:>w$}")),
            }
        }
        s.push_str(line.trim_end());
        s.push('\n');
    }
    s
}

/// Every pair of `names` (each with every later one), in order.
fn pairs<'a>(names: &[&'a str]) -> Vec<(&'a str, &'a str)> {
    let mut out = Vec::new();
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            out.push((*a, *b));
        }
    }
    out
}

/// The key of a pair in [`Comparison::final_distance_apart_m`].
fn pair_key(a: &str, b: &str) -> String {
    format!("{a}-{b}")
}

/// The key of a mode in [`Comparison::slip_reduction_pct`].
fn reduction_key(mode: &str) -> String {
    format!("vs_{mode}")
}

/// The side-by-side table, one column per mode in the order of `--modes`, then the distances
/// apart, the slip reductions and whether the comparison is valid.
pub fn render(c: &Comparison) -> String {
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut header = vec![String::new()];
    header.extend(c.modes.names().map(str::to_string));
    rows.push(header);
    let mut row = |label: &str, f: &dyn Fn(&Summary) -> String| {
        let mut r = vec![label.to_string()];
        r.extend(c.modes.iter().map(|(_, m)| f(m)));
        rows.push(r);
    };
    row("outcome", &|m| m.outcome.as_str().to_string());
    row("total slip S (m)", &|m| format!("{:.4}", m.total_slip_m));
    for (i, w) in WHEEL_NAMES.iter().enumerate() {
        row(&format!("  slip {w} (m)"), &|m| {
            format!("{:.4}", m.wheel_slip_m[i])
        });
    }
    row("distance (m)", &|m| format!("{:.3}", m.distance_m));
    row("time (s)", &|m| format!("{:.2}", m.duration_s));
    row("final x (m)", &|m| format!("{:.3}", m.final_position_m[0]));
    row("final y (m)", &|m| format!("{:.3}", m.final_position_m[1]));
    row("final z (m)", &|m| format!("{:.3}", m.final_position_m[2]));
    let opt = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.3}"));
    row("mean |M| (N·m)", &|m| opt(m.mean_abs_torque_nm));
    row("peak |M| (N·m)", &|m| opt(m.peak_abs_torque_nm));
    row("energy (J)", &|m| format!("{:.2}", m.motor_energy_j));
    let mut s = layout(&rows, &[Align::Left]);
    let names: Vec<&str> = c.modes.names().collect();
    for (a, b) in pairs(&names) {
        if let Some(d) = c.final_distance_apart_m.get(&pair_key(a, b)) {
            s.push_str(&format!("final positions of {a} and {b}: {d:.3} m apart\n"));
        }
    }
    for name in &names {
        if let Some(v) = c.slip_reduction_pct.get(&reduction_key(name)) {
            s.push_str(&format!(
                "slip reduction by torque control against {name}: {v:.1} %\n"
            ));
        }
    }
    if c.valid {
        s.push_str("valid: every mode finished, all final positions within 0.1 m\n");
    } else {
        for why in &c.invalid_because {
            s.push_str(&format!("NOT valid: {why}\n"));
        }
    }
    s
}

/// Where each mode's trace is, in the order of `--modes`; `replaces[i]`: mode i's trace
/// replaced the trace of an earlier run at its path.
fn traces(c: &Comparison, replaces: &[bool]) -> String {
    let mut s = String::from("traces:\n");
    let width = c.modes.names().map(str::len).max().unwrap_or(0) + 1;
    for (i, (name, m)) in c.modes.iter().enumerate() {
        let trace = if m.mcap.is_empty() {
            "not recorded"
        } else {
            &m.mcap
        };
        let note = if replaces.get(i).copied().unwrap_or(false) {
            " (replaced the previous one)"
        } else {
            ""
        };
        s.push_str(&format!("  {:<width$} {trace}{note}\n", format!("{name}:")));
    }
    s
}

/// Entry point of `rover compare`.
pub fn run(args: &CompareArgs) -> Result<()> {
    let base = args.launch.load()?;
    let modes = args
        .modes
        .iter()
        .map(|m| parse_mode(m))
        .collect::<Result<Vec<_>>>()?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    // Which modes' traces replace one of an earlier comparison, to say so.
    let replaces: Vec<bool> = modes
        .iter()
        .map(|&m| std::path::Path::new(&mode_config(&base, m).recorder.path).exists())
        .collect();
    let inputs: Vec<PathBuf> = args.launch.path().into_iter().collect();
    let c = compare(&base, &modes, jobs, &inputs)?;
    crate::cmd::output::print(&render(&c))?;
    crate::cmd::output::print(&traces(&c, &replaces))?;
    if let Some(p) = &args.summary_json {
        launcher::write_json(p, &c)?;
    }
    let unfinished: Vec<&str> = c
        .modes
        .iter()
        .filter(|(_, s)| !s.finished())
        .map(|(name, _)| name)
        .collect();
    if !unfinished.is_empty() {
        bail!(
            "no comparison: {} did not finish (see the table)",
            unfinished.join(", ")
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launcher::Outcome;

    /// A finished run of `mode` with total slip `slip` ending at x = `x`.
    fn summary(mode: &str, slip: f64, x: f64) -> Summary {
        Summary {
            controller_mode: mode.into(),
            stack_mode: "lockstep".into(),
            terrain: "flat".into(),
            seed: 1,
            prefix: format!("p_{mode}"),
            distance_m: 1.0,
            progress_m: 1.0,
            duration_s: 10.0,
            ticks: 1000,
            total_slip_m: slip,
            wheel_slip_m: [slip / 6.0; 6],
            contact_slip_m: slip,
            final_position_m: [x, 0.0, 0.1],
            missed_deadlines: 0,
            safe_state_entries: 0,
            missed_commands: 0,
            restarts: 0,
            restarts_by_process: Default::default(),
            motor_energy_j: 1.0,
            mean_abs_torque_nm: None,
            peak_abs_torque_nm: None,
            latency_us: None,
            ticking_wall_s: None,
            trace_gaps: Default::default(),
            recorder_dropped: Default::default(),
            trace_incomplete: None,
            mcap: String::new(),
            trace: String::new(),
            wall_time_s: 1.0,
            realtime_factor: 10.0,
            outcome: Outcome::Finished,
            outcome_reason: String::new(),
            events: Vec::new(),
        }
    }

    #[test]
    fn modes_are_shown_in_the_order_given_not_alphabetically() {
        let c = tabulate(InOrder(vec![
            ("torque".into(), summary("torque", 0.1, 1.0)),
            ("speed-sync".into(), summary("speed-sync", 0.3, 1.01)),
            ("speed".into(), summary("speed", 0.2, 1.02)),
        ]));
        let table = render(&c);
        let header = table.lines().next().unwrap();
        assert_eq!(
            header.split_whitespace().collect::<Vec<_>>(),
            ["torque", "speed-sync", "speed"],
            "{table}"
        );
        let pos = |s: &str| table.find(s).unwrap_or_else(|| panic!("{s}: {table}"));
        assert!(pos("of torque and speed-sync:") < pos("of torque and speed:"));
        assert!(pos("of torque and speed:") < pos("of speed-sync and speed:"));
        assert!(
            pos("against speed-sync:") < pos("against speed:"),
            "{table}"
        );
        assert!(!table.contains("vs_"), "{table}");
        // The JSON keeps that order too.
        let json = serde_json::to_string(&c).unwrap();
        let at = |s: &str| json.find(s).unwrap_or_else(|| panic!("{s}: {json}"));
        assert!(at("\"torque\":{") < at("\"speed-sync\":{"));
        assert!(at("\"speed-sync\":{") < at("\"speed\":{"));
        assert!(c.valid, "{:?}", c.invalid_because);
    }

    /// The cells of a table line: (first, last) character positions of each run of text
    /// between gaps of two or more spaces.
    fn cells(line: &str) -> Vec<(usize, usize)> {
        let chars: Vec<char> = line.chars().collect();
        let gap = |i: usize| chars[i] == ' ' && chars.get(i + 1).is_none_or(|c| *c == ' ');
        let mut out = Vec::new();
        let mut i = 0;
        while i < chars.len() {
            if chars[i] == ' ' {
                i += 1;
                continue;
            }
            let start = i;
            while i < chars.len() && !gap(i) {
                i += 1;
            }
            out.push((start, i - 1));
        }
        out
    }

    #[test]
    fn layout_aligns_every_column_two_spaces_apart() {
        let rows = vec![
            vec!["".to_string(), "a".into(), "speed-kinematic-limited".into()],
            vec!["label".to_string(), "12345.678".into(), "1".into()],
            vec!["a longer label".to_string(), "-".into()],
        ];
        let right = [
            "                        a  speed-kinematic-limited",
            "label           12345.678                        1",
            "a longer label          -",
        ];
        assert_eq!(
            layout(&rows, &[Align::Left]),
            right.map(|l| format!("{l}\n")).concat()
        );
        let left = layout(&rows, &[Align::Left, Align::Left, Align::Left]);
        assert!(
            left.starts_with("                a          speed-kinematic-limited\n"),
            "{left}"
        );
        assert_eq!(layout(&[], &[]), "");
    }

    #[test]
    fn columns_line_up_under_their_headers_for_short_and_long_mode_names() {
        let short = ["torque", "speed"];
        let long = [
            "torque",
            "torque-equal",
            "speed",
            "speed-sync",
            "speed-kinematic",
            "speed-kinematic-limited",
            "traction",
        ];
        for names in [&short[..], &long[..]] {
            let mut modes: Vec<(String, Summary)> = names
                .iter()
                .enumerate()
                .map(|(i, n)| (n.to_string(), summary(n, 0.1 + i as f64, 1.0)))
                .collect();
            // A value wider than its header.
            modes[1].1.outcome = Outcome::TimeLimit;
            modes[1].1.total_slip_m = 12345.678;
            let table = render(&tabulate(InOrder(modes)));
            let lines: Vec<&str> = table.lines().take(17).collect();
            let header = cells(lines[0]);
            assert_eq!(header.len(), names.len(), "{table}");
            for line in &lines[1..] {
                let row = cells(line);
                assert_eq!(row.len(), names.len() + 1, "{line:?} in\n{table}");
                assert!(row[0].1 + 2 < header[0].0, "{line:?} in\n{table}");
                let ends: Vec<usize> = row[1..].iter().map(|c| c.1).collect();
                let header_ends: Vec<usize> = header.iter().map(|c| c.1).collect();
                assert_eq!(ends, header_ends, "{line:?} in\n{table}");
            }
            for (a, b) in header.iter().zip(&header[1..]) {
                assert!(b.0 >= a.1 + 3, "headers run together:\n{table}");
            }
        }
    }
}
