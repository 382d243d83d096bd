use super::*;

#[test]
fn empty_file_gives_documented_defaults() {
    let cfg = from_str("", "empty.toml", &[]).unwrap();
    assert_eq!(cfg.stack.control_hz, 100.0);
    assert_eq!(cfg.stack.physics_hz, 100.0);
    assert_eq!(cfg.stack.substeps(), 1);
    assert_eq!(cfg.stack.command_delay_ticks, 0);
    assert_eq!(cfg.rover.body_mass_kg, 7.4);
    assert_eq!(cfg.rover.wheel_diameter_m, 0.15);
    assert_eq!(cfg.controller.speed_mps, 0.1);
    assert_eq!(cfg.terrain.friction, 0.7);
    assert_eq!(cfg.process_table().len(), Process::ALL.len());
    assert!(
        cfg.process_table()
            .iter()
            .all(|p| p.enabled == (p.name != Process::Viewer)),
        "every process but the viewer (no viewer.listen)"
    );
}

#[test]
fn the_viewer_runs_exactly_when_it_has_an_address_and_is_never_required() {
    let viewer = |cfg: &LaunchConfig| {
        cfg.process_table()
            .into_iter()
            .find(|p| p.name == Process::Viewer)
            .unwrap()
    };
    let on = ["viewer.listen=\"127.0.0.1:8765\"".to_string()];
    for text in ["", "[[process]]\nname = \"simulator\"\n"] {
        assert!(
            !from_str(text, "v.toml", &[])
                .unwrap()
                .enabled(Process::Viewer)
        );
        let cfg = from_str(text, "v.toml", &on).unwrap();
        assert!(cfg.enabled(Process::Viewer), "{text}");
        assert!(!viewer(&cfg).required);
    }
    let listed = "[[process]]\nname = \"simulator\"\n\
                  [[process]]\nname = \"viewer\"\nrequired = true\nmax_restarts = 2\n";
    let cfg = from_str(listed, "v.toml", &on).unwrap();
    let e = viewer(&cfg);
    assert!(e.enabled && !e.required && e.max_restarts == 2, "{e:?}");
    assert!(
        !from_str(listed, "v.toml", &[])
            .unwrap()
            .enabled(Process::Viewer)
    );
    let off = [on[0].clone(), "process.viewer.enabled=false".into()];
    assert!(
        !from_str(listed, "v.toml", &off)
            .unwrap()
            .enabled(Process::Viewer)
    );
}

#[test]
fn a_bad_viewer_address_or_pace_is_named() {
    let msg = from_str("[viewer]\nlisten = \"localhost\"\n", "v.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("viewer.listen") && msg.contains("localhost"),
        "{msg}"
    );
    let msg = rejection("[viewer]\npace = 0.01\n");
    assert!(msg.contains("viewer.pace"), "{msg}");
    assert!(
        from_str(
            "[viewer]\nlisten = \"[::1]:9000\"\npace = 0\n",
            "v.toml",
            &[]
        )
        .is_ok()
    );
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let err = from_str("[stack]\ncontrol_hz = 100\nbogus = 3\n", "l.toml", &[]).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("l.toml"), "{msg}");
    assert!(msg.contains("bogus"), "{msg}");
    assert!(msg.contains("line 3"), "{msg}");
}

/// The message a launch file `text` is rejected with.
fn rejection(text: &str) -> String {
    from_str(text, "bad.toml", &[]).unwrap_err().to_string()
}

#[test]
fn syntax_error_names_the_line() {
    let msg = rejection("[stack]\ncontrol_hz = = 1\n");
    assert!(msg.contains("bad.toml") && msg.contains("line 2"), "{msg}");
}

#[test]
fn negative_rate_is_rejected_by_key() {
    let msg = rejection("[stack]\ncontrol_hz = -5\n");
    assert!(msg.contains("stack.control_hz"), "{msg}");
}

#[test]
fn physics_rate_must_be_a_multiple() {
    let msg = rejection("[stack]\nphysics_hz = 1050\n");
    assert!(msg.contains("stack.physics_hz"), "{msg}");
}

#[test]
fn command_delay_is_zero_or_one_tick() {
    let msg = rejection("[stack]\ncommand_delay_ticks = 2\n");
    assert!(msg.contains("stack.command_delay_ticks"), "{msg}");
    assert!(from_str("[stack]\ncommand_delay_ticks = 1\n", "d.toml", &[]).is_ok());
}

#[test]
fn overrides_use_toml_syntax_and_bare_words() {
    let cfg = from_str(
        "",
        "o.toml",
        &[
            "stack.seed=42".into(),
            "controller.mode=speed-sync".into(),
            "terrain.origin_m=[1.5, -2]".into(),
            "recorder.path=\"x/y.mcap\"".into(),
        ],
    )
    .unwrap();
    assert_eq!(cfg.stack.seed, 42);
    assert_eq!(cfg.controller.mode, ControllerMode::SpeedSync);
    assert_eq!(cfg.terrain.origin_m, [1.5, -2.0]);
    assert_eq!(cfg.recorder.path, "x/y.mcap");
}

#[test]
fn override_of_unknown_key_is_an_error() {
    let msg = from_str("", "o.toml", &["stack.nope=1".into()])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("nope"), "{msg}");
}

#[test]
fn process_overrides_address_entries_by_name() {
    let text = "[[process]]\nname = \"simulator\"\n[[process]]\nname = \"recorder\"\n";
    let cfg = from_str(text, "p.toml", &["process.recorder.enabled=false".into()]).unwrap();
    assert!(cfg.enabled(Process::Simulator));
    assert!(!cfg.enabled(Process::Recorder));
    assert!(
        !cfg.enabled(Process::Controller),
        "unlisted processes are disabled"
    );
}

#[test]
fn unknown_process_is_rejected() {
    let msg = rejection("[[process]]\nname = \"planner\"\n");
    assert!(
        msg.contains("bad.toml") && msg.contains("unknown process `planner`; known: simulator"),
        "{msg}"
    );
}

#[test]
fn fork_spring_moment_grows_as_the_wheel_rises() {
    let r = Rover::default();
    assert!(r.fork_spring_moment(0.1) > r.fork_spring_moment(0.0));
    let k = r.fork_torsional_stiffness();
    let d = r.fork_spring_moment(0.01) - r.fork_spring_moment(0.0);
    assert!((d - 0.01 * k).abs() < 1e-12);
}

#[test]
fn the_documented_launch_file_states_the_defaults() {
    let text = include_str!("../../launch.toml");
    let mut cfg = from_str(text, "launch.toml", &[]).unwrap();
    let defaults = LaunchConfig::default();
    assert_eq!(cfg.process_table().len(), defaults.process_table().len());
    cfg.processes.clear();
    assert_eq!(
        cfg, defaults,
        "launch.toml and the built-in defaults disagree"
    );
}

#[test]
fn friction_patches_parse_and_a_bad_one_is_named() {
    let patch = |x: &str| {
        format!(
            "[terrain]\nfriction_patches = [{{ x_m = {x}, y_m = [-1.0, 1.0], friction = 0.3 }}]\n"
        )
    };
    let cfg = from_str(&patch("[0.5, 1.0]"), "p.toml", &[]).unwrap();
    assert_eq!(cfg.terrain.friction_at(0.7, 0.0), 0.3);
    assert_eq!(cfg.terrain.friction_at(0.2, 0.0), 0.7);
    let msg = rejection(&patch("[1.0, 0.5]"));
    assert!(msg.contains("terrain.friction_patches[0].x_m"), "{msg}");
}

#[test]
fn absurd_values_are_rejected_naming_the_key_and_its_range() {
    for (text, key, range) in [
        (
            "[rover]\ntorque_max_nm = 1e300\n",
            "rover.torque_max_nm",
            "[0.01, 1000]",
        ),
        (
            "[rover]\nbody_mass_kg = 1e9\n",
            "rover.body_mass_kg",
            "[0.1, 1000]",
        ),
        (
            "[rover]\nfork_spring_n_per_m = 1e12\n",
            "rover.fork_spring_n_per_m",
            "[1, 1000000]",
        ),
        (
            "[rover]\nbody_size_m = [0.3, 1e300, 0.1]\n",
            "rover.body_size_m[1]",
            "[0.01, 5]",
        ),
        (
            "[rover]\nbody_com_m = [0, 0, 1e30]\n",
            "rover.body_com_m[2]",
            "[-5, 5]",
        ),
        (
            "[controller]\nslew_nm_per_s = 1e300\n",
            "controller.slew_nm_per_s",
            "[0.1, 100000]",
        ),
        (
            "[controller]\nmax_backoff_m = 5.0\n",
            "controller.max_backoff_m",
            "[0, 1]",
        ),
        (
            "[controller]\ntraction_spin_slip = 0.0\n",
            "controller.traction_spin_slip",
            "[0.05, 5]",
        ),
        (
            "[controller]\nstuck_s = 0.1\n",
            "controller.stuck_s",
            "[0.5, 600]",
        ),
        (
            "[controller]\nstale_ticks = 1000000\n",
            "controller.stale_ticks",
            "[1, 1000]",
        ),
        (
            "[estimator]\nspeed_tau_s = 1e300\n",
            "estimator.speed_tau_s",
            "[0.001, 100]",
        ),
        (
            "[motor_driver]\nslew_nm_per_s = 1e300\n",
            "motor_driver.slew_nm_per_s",
            "[0.1, 100000]",
        ),
        (
            "[motor_driver]\nrearm_ticks = 4000000000\n",
            "motor_driver.rearm_ticks",
            "[0, 1000]",
        ),
        (
            "[sensors]\naccel_lsb = 1e300\n",
            "sensors.accel_lsb",
            "[0.000001, 1]",
        ),
        (
            "[sensors]\ngyro_lsb = 1e-300\n",
            "sensors.gyro_lsb",
            "[0.0000001, 0.1]",
        ),
        (
            "[sensors]\ntactile_full_scale_n = 1e300\n",
            "sensors.tactile_full_scale_n",
            "[0.1, 100000]",
        ),
        (
            "[terrain]\norigin_m = [1e30, 0]\n",
            "terrain.origin_m[0]",
            "[-1000, 1000]",
        ),
        ("[terrain]\nscale = 2.5\n", "terrain.scale", "[0.1, 2]"),
        ("[terrain]\nscale = 0\n", "terrain.scale", "[0.1, 2]"),
        (
            "[sim]\nstart_xy_m = [0, -1e30]\n",
            "sim.start_xy_m[1]",
            "[-1000, 1000]",
        ),
        (
            "[recorder]\nchunk_kib = 1000000000\n",
            "recorder.chunk_kib",
            "[1, 65536]",
        ),
        (
            "[[process]]\nname = \"simulator\"\nmax_restarts = 100000\n",
            "process[0].max_restarts",
            "[0, 1000]",
        ),
        (
            "[[process]]\nname = \"simulator\"\ncpus = [5000]\n",
            "process[0].cpus",
            "[0, 1023]",
        ),
    ] {
        let msg = rejection(text);
        assert!(msg.contains(&format!("`{key}")), "{text}: {msg}");
        assert!(msg.contains(range), "{text}: {msg}");
    }
}

#[test]
fn the_defaults_lie_within_every_range() {
    assert_eq!(LaunchConfig::default().validate(), Ok(()));
}

#[test]
fn the_prefix_is_at_most_its_documented_length() {
    let longest = "p".repeat(MAX_PREFIX_LEN);
    let cfg = from_str("", "p.toml", &[format!("stack.prefix={longest}")]).unwrap();
    assert_eq!(cfg.stack.prefix, longest);
    let msg = from_str("", "p.toml", &[format!("stack.prefix={longest}q")])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("`stack.prefix`"), "{msg}");
    assert!(msg.contains(&format!("at most {MAX_PREFIX_LEN}")), "{msg}");
    let msg = rejection("[stack]\nprefix = \"a/b\"\n");
    assert!(msg.contains("`stack.prefix`"), "{msg}");
}

#[test]
fn a_bad_override_is_named_alone_and_not_the_file() {
    let sets = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let cases: [(&[&str], &str, &str); 4] = [
        (
            &["stack.seed=3", "stack.sed=1", "controller.mode=speed"],
            "--set stack.sed=1: unknown key `stack.sed`, expected one of",
            "`seed`",
        ),
        (
            &["stack.seed=3", "stack.control_hz=fast"],
            "--set stack.control_hz=fast: invalid type: string \"fast\"",
            "expected f64",
        ),
        (
            &["stack.control_hz=-5", "stack.seed=2"],
            "--set stack.control_hz=-5: key `stack.control_hz`: -5 is outside [1, 1000]",
            "",
        ),
        (
            // A rule across keys: the override that broke it, though it names the other key.
            &["stack.seed=1", "stack.control_hz=300"],
            "--set stack.control_hz=300: key `stack.physics_hz`: 100 must be a whole multiple",
            "",
        ),
    ];
    for (overrides, start, also) in cases {
        let msg = from_str("[stack]\nseed = 9\n", "o.toml", &sets(overrides))
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with(start), "{overrides:?}: {msg}");
        assert!(msg.contains(also), "{overrides:?}: {msg}");
        assert!(!msg.contains("o.toml"), "the file is blamed: {msg}");
        assert_eq!(msg.matches("--set").count(), 1, "{msg}");
    }
    // An override that addresses a process by name.
    let text = "[[process]]\nname = \"simulator\"\n[[process]]\nname = \"recorder\"\n";
    let msg = from_str(
        text,
        "p.toml",
        &sets(&["stack.seed=1", "process.recorder.cpus=[5000]"]),
    )
    .unwrap_err()
    .to_string();
    assert!(
        msg.starts_with("--set process.recorder.cpus=[5000]: key `process[1].cpus (recorder)`"),
        "{msg}"
    );
    assert!(!msg.contains("p.toml"), "{msg}");
}

#[test]
fn the_file_is_named_for_its_own_values_whatever_the_overrides() {
    let msg = from_str(
        "[stack]\ncontrol_hz = -5\n",
        "bad.toml",
        &["stack.seed=2".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        msg.starts_with("invalid launch file bad.toml: key `stack.control_hz`"),
        "{msg}"
    );
    assert!(!msg.contains("--set"), "{msg}");
    // An override can mend the file, and a later override an earlier one.
    let cfg = from_str(
        "[stack]\ncontrol_hz = -5\n",
        "bad.toml",
        &["stack.control_hz=50".into()],
    )
    .unwrap();
    assert_eq!(cfg.stack.control_hz, 50.0);
    let cfg = from_str(
        "",
        "o.toml",
        &["stack.control_hz=fast".into(), "stack.control_hz=50".into()],
    )
    .unwrap();
    assert_eq!(cfg.stack.control_hz, 50.0);
    // A mended override is not blamed for a later one.
    let msg = from_str(
        "",
        "o.toml",
        &[
            "stack.control_hz=fast".into(),
            "stack.control_hz=50".into(),
            "stack.seed=many".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(
        msg.starts_with("--set stack.seed=many: invalid value"),
        "{msg}"
    );
}

#[test]
fn an_unreadable_file_states_its_os_error_once() {
    let missing = std::path::Path::new("/nonexistent/launch.toml");
    let err = load(missing, &[]).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("/nonexistent/launch.toml"), "{msg}");
    assert_eq!(msg.matches("os error 2").count(), 1, "{msg}");
    // The message states the cause: no separate source to print it again.
    assert!(std::error::Error::source(&err).is_none());
}

#[test]
fn every_controller_mode_parses_from_its_own_name() {
    for m in ControllerMode::ALL {
        assert_eq!(ControllerMode::parse(m.as_str()), Some(m), "{m:?}");
    }
    assert_eq!(
        ControllerMode::parse("traction"),
        Some(ControllerMode::Traction)
    );
    let cfg = from_str("[controller]\nmode = \"traction\"\n", "t.toml", &[]).unwrap();
    assert_eq!(cfg.controller.mode, ControllerMode::Traction);
    assert!(cfg.controller.traction_spin_limit && cfg.controller.traction_recovery);
}

#[test]
fn a_seed_takes_the_whole_u64_range_and_round_trips_through_toml() {
    let max = u64::MAX.to_string();
    let cfg = from_str("", "s.toml", &[format!("stack.seed={max}")]).unwrap();
    assert_eq!(cfg.stack.seed, u64::MAX);
    let file = format!("[stack]\nseed = \"{max}\"\n[terrain]\nseed = 9223372036854775807\n");
    let cfg = from_str(&file, "s.toml", &[]).unwrap();
    assert_eq!(
        (cfg.stack.seed, cfg.terrain.seed),
        (u64::MAX, i64::MAX as u64)
    );
    // The resolved file the children read holds the same seeds.
    let text = toml::to_string(&cfg).unwrap();
    let back = from_str(&text, "resolved.toml", &[]).unwrap();
    assert_eq!(
        (back.stack.seed, back.terrain.seed),
        (u64::MAX, i64::MAX as u64)
    );
    let msg = rejection("[stack]\nseed = -1\n");
    assert!(
        msg.contains("a seed from 0 to 18446744073709551615"),
        "{msg}"
    );
}

#[test]
fn a_launch_file_that_is_a_device_is_refused_at_once() {
    let msg = load(std::path::Path::new("/dev/zero"), &[])
        .unwrap_err()
        .to_string();
    assert_eq!(
        msg,
        "cannot read launch file /dev/zero: it is a character device, not a regular file"
    );
}
