//! The campaign file (`SPEC.toml`) and its expansion into one planned run per combination.

use anyhow::{Context, Result, bail};
use rover_config::ControllerMode;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `SPEC.toml`: one `[campaign]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    /// The campaign.
    pub campaign: Spec,
}

/// `[campaign]`: the design of the experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Controller modes; `torque` is the reference every other mode is compared with.
    pub modes: Vec<String>,
    /// Ground frictions of every terrain that does not list its own.
    pub frictions: Vec<f64>,
    /// Replicates: sensor-noise seeds `1..=replicates` (`stack.seed`).
    pub replicates: u64,
    /// Run length of every terrain that does not give its own (m).
    pub distance_m: f64,
    /// Launch overrides for every run (`KEY=VALUE`, as `--set`), applied before the command
    /// line's.
    #[serde(default)]
    pub set: Vec<String>,
    /// The terrains.
    pub terrain: Vec<TerrainSpec>,
    /// The run whose traces (every mode) are kept and plotted as the paper's Figs. 6 and 7.
    #[serde(default)]
    pub figure: Option<FigureSpec>,
    /// Named variants of a mode (an ablation: a mode with some keys changed), usable in
    /// `modes` beside the modes themselves.
    #[serde(default)]
    pub variant: Vec<VariantSpec>,
}

/// `[[campaign.variant]]`: a controller mode under its own name, with launch overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    /// Its name in `modes`, `runs.csv` and the statistics (not a mode's name).
    pub name: String,
    /// The controller mode it runs.
    pub mode: String,
    /// Its launch overrides (`KEY=VALUE`), after the terrain's.
    #[serde(default)]
    pub set: Vec<String>,
}

/// `[[campaign.terrain]]`: a generated kind with its seeds, or a terrain file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainSpec {
    /// `terrain.kind`: `type1`, `type2`, `flat`, `slope`, `profile` or `heightmap`.
    pub kind: String,
    /// Seeds of a generated kind.
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// Seeds `[first, last]` (inclusive), added to `seeds`.
    #[serde(default)]
    pub seed_range: Option<[u64; 2]>,
    /// The terrain file of `profile` and `heightmap` (relative to the spec's directory).
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Frictions of this terrain (default: the campaign's).
    #[serde(default)]
    pub frictions: Option<Vec<f64>>,
    /// Run length on this terrain (m; default: the campaign's).
    #[serde(default)]
    pub distance_m: Option<f64>,
    /// Launch overrides of this terrain's runs (`KEY=VALUE`), after the campaign's.
    #[serde(default)]
    pub set: Vec<String>,
}

/// `[campaign.figure]`: which terrain, seed, friction and replicate to plot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    /// The terrain's name in `runs.csv` (kind, or the file's name).
    pub terrain: String,
    /// Its seed (0 for a file).
    #[serde(default)]
    pub seed: u64,
    /// Friction.
    pub friction: f64,
    /// Replicate.
    #[serde(default = "one")]
    pub replicate: u64,
}

fn one() -> u64 {
    1
}

/// One run of the campaign, before it runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// File-name-safe identity, unique in the campaign.
    pub id: String,
    /// Terrain name for `runs.csv` (kind, or the file's name).
    pub terrain: String,
    /// Terrain seed (0 for a file).
    pub seed: u64,
    /// Friction.
    pub friction: f64,
    /// Controller mode.
    pub mode: ControllerMode,
    /// The mode's name in the campaign: the mode's, or its variant's.
    pub label: String,
    /// Replicate (sensor-noise seed).
    pub replicate: u64,
    /// Whether its trace is kept (the figure's runs).
    pub keep_trace: bool,
    /// Launch overrides that make this run, after the campaign's and the terrain's.
    pub set: Vec<String>,
}

/// A string as a TOML value for `--set` (quoted, escaped).
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A friction as it appears in ids and `runs.csv` (shortest round-trip form).
fn friction_label(mu: f64) -> String {
    format!("{mu}")
}

impl SpecFile {
    /// Reads and checks a campaign file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = rover_config::input::read_text(path, rover_config::input::MAX_TEXT_BYTES)
            .with_context(|| format!("reading campaign file {}", path.display()))?;
        let spec: SpecFile =
            toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        spec.check()
            .with_context(|| format!("in campaign file {}", path.display()))?;
        Ok(spec)
    }

    /// Checks the design: modes, frictions, lengths, terrains.
    pub fn check(&self) -> Result<()> {
        let c = &self.campaign;
        if c.modes.is_empty() {
            bail!("campaign.modes is empty");
        }
        for v in &c.variant {
            if ControllerMode::parse(&v.name).is_some() {
                bail!(
                    "campaign.variant `{}`: a variant's name must not be a mode's",
                    v.name
                );
            }
            crate::cmd::compare::parse_mode(&v.mode)
                .with_context(|| format!("campaign.variant `{}`: mode", v.name))?;
        }
        for m in &c.modes {
            self.mode_of(m).context("campaign.modes")?;
        }
        if !c.modes.iter().any(|m| m == "torque") {
            bail!("campaign.modes must include `torque`: every other mode is compared with it");
        }
        if c.replicates == 0 || c.replicates > 1000 {
            bail!(
                "campaign.replicates must be 1 to 1000 (is {})",
                c.replicates
            );
        }
        check_frictions("campaign.frictions", &c.frictions)?;
        check_distance("campaign.distance_m", c.distance_m)?;
        if c.terrain.is_empty() {
            bail!("campaign.terrain lists no terrain ([[campaign.terrain]])");
        }
        for (i, t) in c.terrain.iter().enumerate() {
            let at = format!("campaign.terrain[{i}]");
            match t.kind.as_str() {
                "profile" | "heightmap" => {
                    if t.file.is_none() {
                        bail!("{at}: kind `{}` needs `file`", t.kind);
                    }
                }
                "type1" | "type2" | "flat" | "slope" => {
                    if t.file.is_some() {
                        bail!("{at}: kind `{}` is generated and takes no `file`", t.kind);
                    }
                }
                other => bail!(
                    "{at}: unknown kind `{other}` (type1, type2, flat, slope, profile, heightmap)"
                ),
            }
            if let Some([a, b]) = t.seed_range
                && (a > b || b - a > 100_000)
            {
                bail!("{at}.seed_range: [{a}, {b}] is not an ascending range");
            }
            if let Some(f) = &t.frictions {
                check_frictions(&format!("{at}.frictions"), f)?;
            }
            if let Some(d) = t.distance_m {
                check_distance(&format!("{at}.distance_m"), d)?;
            }
        }
        Ok(())
    }

    /// The controller mode and the extra overrides of an entry of `modes`: a mode, or a
    /// variant's name.
    fn mode_of(&self, name: &str) -> Result<(ControllerMode, Vec<String>)> {
        match self.campaign.variant.iter().find(|v| v.name == name.trim()) {
            Some(v) => Ok((crate::cmd::compare::parse_mode(&v.mode)?, v.set.clone())),
            None => Ok((crate::cmd::compare::parse_mode(name)?, Vec::new())),
        }
    }

    /// Every run of the campaign in design order: terrain, seed, friction, replicate, mode.
    /// `base_dir` resolves terrain files (the spec's directory).
    pub fn plan(&self, base_dir: &Path) -> Result<Vec<PlannedRun>> {
        let c = &self.campaign;
        let modes: Vec<(String, ControllerMode, Vec<String>)> = c
            .modes
            .iter()
            .map(|m| {
                self.mode_of(m)
                    .map(|(mode, set)| (m.trim().to_owned(), mode, set))
            })
            .collect::<Result<_>>()?;
        let mut runs = Vec::new();
        for t in &c.terrain {
            let (name, seeds, mut set) = match &t.file {
                Some(f) => {
                    let path = base_dir.join(f);
                    let name = f
                        .file_name()
                        .map(|n| n.to_string_lossy().to_string())
                        .unwrap_or_else(|| f.display().to_string());
                    let set = vec![
                        format!("terrain.kind={}", toml_string(&t.kind)),
                        format!("terrain.file={}", toml_string(&path.to_string_lossy())),
                    ];
                    (name, vec![0], set)
                }
                None => {
                    let mut seeds = t.seeds.clone();
                    if let Some([a, b]) = t.seed_range {
                        seeds.extend(a..=b);
                    }
                    if seeds.is_empty() {
                        seeds.push(1);
                    }
                    let set = vec![format!("terrain.kind={}", toml_string(&t.kind))];
                    (t.kind.clone(), seeds, set)
                }
            };
            set.push(format!(
                "stack.distance_m={}",
                t.distance_m.unwrap_or(c.distance_m)
            ));
            let frictions = t.frictions.as_ref().unwrap_or(&c.frictions);
            for &seed in &seeds {
                for &mu in frictions {
                    for rep in 1..=c.replicates {
                        for (label, mode, variant_set) in &modes {
                            let mode = *mode;
                            let id = format!(
                                "{}-s{seed}-mu{}-r{rep}-{}",
                                sanitise(&name),
                                friction_label(mu),
                                sanitise(label)
                            );
                            let keep_trace = c.figure.as_ref().is_some_and(|f| {
                                f.terrain == name
                                    && f.seed == seed
                                    && f.friction == mu
                                    && f.replicate == rep
                            });
                            let mut run_set: Vec<String> =
                                c.set.iter().chain(&t.set).chain(&set).cloned().collect();
                            run_set.extend([
                                format!("terrain.seed={seed}"),
                                format!("terrain.friction={mu}"),
                                format!("controller.mode={}", toml_string(mode.as_str())),
                                format!("stack.seed={rep}"),
                            ]);
                            run_set.extend(variant_set.iter().cloned());
                            runs.push(PlannedRun {
                                id,
                                terrain: name.clone(),
                                seed,
                                friction: mu,
                                mode,
                                label: label.clone(),
                                replicate: rep,
                                keep_trace,
                                set: run_set,
                            });
                        }
                    }
                }
            }
        }
        let mut ids: Vec<&str> = runs.iter().map(|r| r.id.as_str()).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            bail!(
                "the campaign lists run `{}` twice (a terrain, seed or friction repeated)",
                w[0]
            );
        }
        Ok(runs)
    }
}

fn check_frictions(key: &str, f: &[f64]) -> Result<()> {
    if f.is_empty() {
        bail!("{key} is empty");
    }
    if let Some(x) = f
        .iter()
        .find(|x| !(x.is_finite() && **x > 0.0 && **x <= 5.0))
    {
        bail!("{key}: {x} is not a friction coefficient (0 to 5)");
    }
    Ok(())
}

fn check_distance(key: &str, d: f64) -> Result<()> {
    if !(d.is_finite() && d > 0.0 && d <= 10_000.0) {
        bail!("{key}: {d} is not a run length (0 to 10 000 m, more than 0)");
    }
    Ok(())
}

/// Letters, digits, `-` and `_` of a name; anything else becomes `_`.
fn sanitise(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
[campaign]
modes = ["torque", "speed", "speed-kinematic"]
frictions = [0.5, 0.7]
replicates = 3
distance_m = 2.0
[[campaign.terrain]]
kind = "type1"
seeds = [1, 2, 3]
[[campaign.terrain]]
kind = "profile"
file = "terrains/step_ramp_profile.csv"
frictions = [0.7]
distance_m = 1.5
"#;

    #[test]
    fn every_combination_is_planned_once_with_its_keys() {
        let spec: SpecFile = toml::from_str(SPEC).unwrap();
        spec.check().unwrap();
        let runs = spec.plan(Path::new("/x")).unwrap();
        assert_eq!(runs.len(), 3 * 2 * 3 * 3 + 3 * 3);
        let r = runs
            .iter()
            .find(|r| r.id == "step_ramp_profile_csv-s0-mu0.7-r2-speed")
            .unwrap();
        assert!(r.set.contains(&"stack.distance_m=1.5".to_string()));
        assert!(r.set.contains(&"stack.seed=2".to_string()));
        assert!(
            r.set
                .contains(&r#"terrain.file="/x/terrains/step_ramp_profile.csv""#.to_string())
        );
        assert_eq!(r.terrain, "step_ramp_profile.csv");
    }

    #[test]
    fn a_variant_runs_its_mode_with_its_keys_under_its_name() {
        let text = SPEC.replace(
            r#"modes = ["torque", "speed", "speed-kinematic"]"#,
            r#"modes = ["torque", "traction-no-spin"]"#,
        ) + r#"
[[campaign.variant]]
name = "traction-no-spin"
mode = "traction"
set = ["controller.traction_spin_limit=false"]
"#;
        let spec: SpecFile = toml::from_str(&text).unwrap();
        spec.check().unwrap();
        let runs = spec.plan(Path::new("/x")).unwrap();
        let r = runs
            .iter()
            .find(|r| r.id == "type1-s2-mu0.5-r1-traction-no-spin")
            .unwrap();
        assert_eq!(r.mode, ControllerMode::Traction);
        assert_eq!(r.label, "traction-no-spin");
        let n = r.set.len();
        assert_eq!(r.set[n - 1], "controller.traction_spin_limit=false");
        assert!(r.set.contains(&r#"controller.mode="traction""#.to_string()));
        // A variant may not take a mode's name, and must name a mode.
        for (bad, key) in [
            (
                text.replace(r#"name = "traction-no-spin""#, r#"name = "speed""#),
                "must not be a mode's",
            ),
            (
                text.replace(r#"mode = "traction""#, r#"mode = "fast""#),
                "unknown controller mode",
            ),
        ] {
            let spec: SpecFile = toml::from_str(&bad).unwrap();
            let e = spec.check().unwrap_err();
            assert!(format!("{e:#}").contains(key), "{key}: {e:#}");
        }
    }

    #[test]
    fn bad_specs_name_their_key() {
        for (bad, key) in [
            (SPEC.replace("\"torque\", ", ""), "include `torque`"),
            (SPEC.replace("0.5, 0.7", "0.5, -1"), "campaign.frictions"),
            (
                SPEC.replace("replicates = 3", "replicates = 0"),
                "replicates",
            ),
            (
                SPEC.replace("speed-kinematic", "fast"),
                "unknown controller mode `fast`",
            ),
            (
                SPEC.replace("file = \"terrains/step_ramp_profile.csv\"", ""),
                "needs `file`",
            ),
            (SPEC.replace("seeds = [1, 2, 3]", "seeds = [1, 1]"), "twice"),
        ] {
            let spec: SpecFile = toml::from_str(&bad).unwrap();
            let e = spec
                .check()
                .and_then(|_| spec.plan(Path::new(".")).map(|_| ()))
                .unwrap_err();
            assert!(format!("{e:#}").contains(key), "{key}: {e:#}");
        }
    }
}
