//! Bad input never panics: NaN, out-of-range angles, missing or malformed state-file fields and
//! degenerate geometry give typed errors naming the field, and the optimiser publishes equal
//! torques with status BadInput / Degenerate.

use optimiser::command::{SolveFileError, solve_file};
use optimiser::{ModelError, Optimiser, RoverModel, RoverState, SolverKind, StateField};
use rover_config::{LaunchConfig, Model, Rover};
use shm_types::{SolveStatus, Wheel};
use std::path::PathBuf;

const ALL: [SolverKind; 4] = [
    SolverKind::Equal,
    SolverKind::Paper,
    SolverKind::Exact,
    SolverKind::Exact3d,
];

fn write(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("optimiser-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

const GOOD: &str = r#"{"contact_angles_deg": [0, 0, 0, 0, 0, 0], "bogie_deg": [0, 0],
    "fork_deg": 0, "roll_deg": 0, "pitch_deg": 10}"#;

#[test]
fn bad_states_name_the_field() {
    let m = RoverModel::new(&Rover::default(), &Model::default());
    let cases: [(RoverState, StateField); 6] = [
        (
            RoverState {
                fork: f64::NAN,
                ..RoverState::default()
            },
            StateField::Fork,
        ),
        (
            RoverState {
                contact_angle: [0.0, 0.0, 0.0, 95f64.to_radians(), 0.0, 0.0],
                ..RoverState::default()
            },
            StateField::ContactAngle(Wheel::RightFront),
        ),
        (
            RoverState {
                bogie: [0.0, 41f64.to_radians()],
                ..RoverState::default()
            },
            StateField::Bogie(1),
        ),
        (
            RoverState {
                fork: 41f64.to_radians(),
                ..RoverState::default()
            },
            StateField::Fork,
        ),
        (RoverState::plane(f64::INFINITY, 0.0), StateField::Roll),
        (
            RoverState::plane(0.0, -61f64.to_radians()),
            StateField::Pitch,
        ),
    ];
    for (state, field) in cases {
        let e = m.build(&state).expect_err("invalid");
        assert_eq!(e.field(), Some(field), "{e}");
        assert!(!e.is_degenerate());
        let msg = e.to_string();
        assert!(msg.contains(&field.to_string()), "{msg}");
        for kind in ALL {
            let mut opt = Optimiser::new(&Rover::default(), &Model::default(), kind);
            let s = opt.solve(&state);
            assert_eq!(s.status, SolveStatus::BadInput, "{kind:?} {msg}");
            assert_eq!(s.error.and_then(|e| e.field()), Some(field));
            assert!(s.torques.iter().all(|t| t.is_finite()));
            let t0 = s.torques[0];
            assert!(
                s.torques.iter().all(|&t| (t - t0).abs() < 1e-12),
                "equal torques"
            );
        }
    }
    // The limits come from the rover: a wider fork range accepts 41°.
    let r = Rover {
        fork_limits_deg: [-30.0, 45.0],
        ..Rover::default()
    };
    let wide = RoverModel::new(&r, &Model::default());
    assert!(
        wide.build(&RoverState {
            fork: 41f64.to_radians(),
            ..RoverState::default()
        })
        .is_ok()
    );
}

#[test]
fn degenerate_geometry_is_reported() {
    // Bogie wheels on top of each other: their normal forces cannot be told apart.
    let r = Rover {
        bogie_wheel_spacing_m: 1e-12,
        ..Rover::default()
    };
    let m = RoverModel::new(&r, &Model::default());
    let e = m.build(&RoverState::default()).expect_err("degenerate");
    assert!(e.is_degenerate(), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("N_left_front") && msg.contains("N_left_rear"),
        "{msg}"
    );
    assert!(matches!(e, ModelError::UndeterminedForces { .. }));
    for kind in ALL {
        let mut opt = Optimiser::new(&r, &Model::default(), kind);
        let s = opt.solve(&RoverState::default());
        assert_eq!(s.status, SolveStatus::Degenerate, "{kind:?}");
        assert!(s.error.is_some_and(|e| e.is_degenerate()));
        assert!(s.torques.iter().all(|t| t.is_finite()));
    }
    // Through the command: an error naming the file and the forces.
    let cfg = LaunchConfig {
        rover: r,
        ..LaunchConfig::default()
    };
    let p = write("degenerate.json", GOOD);
    let err = solve_file(&cfg, &p, SolverKind::Exact).expect_err("degenerate");
    let msg = err.to_string();
    assert!(
        msg.contains("degenerate.json") && msg.contains("N_left_front"),
        "{msg}"
    );
}

#[test]
fn state_files_with_errors_name_file_and_field() {
    let cfg = LaunchConfig::default();
    let cases = [
        (
            "missing.json",
            GOOD.replace(r#""fork_deg": 0,"#, ""),
            "fork_deg",
        ),
        (
            "nan.json",
            GOOD.replace(r#""roll_deg": 0"#, r#""roll_deg": NaN"#),
            "roll_deg",
        ),
        (
            "range.json",
            GOOD.replace("[0, 0, 0, 0, 0, 0]", "[0, 0, 0, 0, 0, 120]"),
            "contact_angles_deg[5] (rear)",
        ),
        (
            "type.json",
            GOOD.replace(r#""bogie_deg": [0, 0]"#, r#""bogie_deg": [0, "x"]"#),
            "bogie_deg[1] (right)",
        ),
        ("short.json", GOOD.replace("[0, 0]", "[0]"), "bogie_deg"),
        (
            "pitch.json",
            GOOD.replace(r#""pitch_deg": 10"#, r#""pitch_deg": 75"#),
            "pitch_deg",
        ),
    ];
    for (name, text, field) in cases {
        let p = write(name, &text);
        let err = solve_file(&cfg, &p, SolverKind::Exact).expect_err(name);
        let msg = err.to_string();
        assert!(msg.contains(name) && msg.contains(field), "{name}: {msg}");
        assert!(matches!(
            err,
            SolveFileError::State { .. } | SolveFileError::Model { .. }
        ));
    }
    let broken = write("broken.json", "{\"fork_deg\": ");
    let msg = solve_file(&cfg, &broken, SolverKind::Exact)
        .expect_err("syntax")
        .to_string();
    assert!(msg.contains("broken.json") && msg.contains("JSON"), "{msg}");
    let none = std::env::temp_dir().join("optimiser-no-such-state.json");
    let msg = solve_file(&cfg, &none, SolverKind::Exact)
        .expect_err("missing file")
        .to_string();
    assert!(msg.contains("optimiser-no-such-state.json"), "{msg}");
    // And a good file solves, with the model in the JSON.
    let good = write("good.json", GOOD);
    let report = solve_file(&cfg, &good, SolverKind::Exact).expect("solves");
    let v: serde_json::Value = serde_json::from_str(&report.to_json()).expect("json");
    assert_eq!(v["status"], "optimal");
    assert_eq!(v["model"]["unknowns"].as_array().map(Vec::len), Some(20));
    assert_eq!(v["model"]["m"].as_array().map(Vec::len), Some(15));
    assert_eq!(v["model"]["m"][0].as_array().map(Vec::len), Some(20));
    assert_eq!(v["model"]["r"].as_array().map(Vec::len), Some(15));
    assert_eq!(v["model"]["unknowns"][12], "L_front");
    assert_eq!(v["lateral_n"].as_array().map(Vec::len), Some(2));
    assert!((v["mu"].as_f64().unwrap() - 10f64.to_radians().tan()).abs() < 1e-9);
    assert!(v["limits"]["torque_max_nm"].as_f64().is_some());
}

#[test]
fn random_garbage_never_panics() {
    let cfg = LaunchConfig::default();
    let values = [
        f64::NAN,
        f64::INFINITY,
        -f64::INFINITY,
        1e300,
        -1e300,
        0.0,
        std::f64::consts::FRAC_PI_2,
        -std::f64::consts::FRAC_PI_2,
        std::f64::consts::FRAC_PI_3,
        0.7,
    ];
    for kind in ALL {
        let mut opt = Optimiser::new(&cfg.rover, &cfg.model, kind);
        for k in 0..400usize {
            let pick = |j: usize| values[(k * 7 + j * 13 + (k / 10) * j) % values.len()];
            let s = RoverState {
                contact_angle: std::array::from_fn(pick),
                bogie: [pick(6), pick(7)],
                fork: pick(8),
                roll: pick(9),
                pitch: pick(10),
            };
            let sol = opt.solve(&s);
            assert!(sol.torques.iter().all(|t| t.is_finite()), "{kind:?} {s:?}");
        }
    }
}
