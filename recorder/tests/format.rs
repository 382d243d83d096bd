//! The file format: round trips, schemas, compression, metadata, the official reader.

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use common::{foxglove_accepts, temp_path, validate};
use recorder::{
    McapRecorder, RUN_METADATA, ReadError, RecorderError, first_difference,
    payloads_without_stamps, read_trace, samples,
};
use rover_config::Compression;
use serde::Serialize;
use serde_json::{Value, json};
use shm_types::*;

fn header(tick: u64) -> Header {
    Header {
        tick,
        stamp_ns: 5_000_000_000 + tick,
        origin_ns: 4_999_000_000 + tick,
        incarnation: (77 << 32) | 2,
    }
}

// One value of each payload type, built by hand, with the awkward values a trace must survive:
// NaN and infinities (recorded as null), extreme integers, every enum variant somewhere.

fn hand_hw_sensors() -> HwSensors {
    let mut tactile = [[0u16; TACTILE_SENSORS]; WHEELS];
    tactile[0][0] = u16::MAX;
    tactile[5][15] = 1;
    HwSensors {
        header: header(1),
        encoder_counts: [i64::MIN, -1, 0, 1, 1 << 40, i64::MAX],
        bogie_counts: [0, u32::MAX],
        fork_counts: 4095,
        amplifier_override: 1,
        accel_counts: [i32::MIN, 0, i32::MAX],
        gyro_counts: [-5, 6, -7],
        tactile_counts: tactile,
    }
}

fn hand_sensors() -> Sensors {
    let mut tactile = [[0.0f32; TACTILE_SENSORS]; WHEELS];
    tactile[1][3] = 0.25;
    tactile[2][4] = f32::NAN;
    tactile[3][5] = 1.0;
    Sensors {
        header: header(2),
        wheel_angle_rad: [0.0, -0.0, 1e-300, -1e300, f64::MAX, f64::MIN_POSITIVE],
        wheel_rate_rad_s: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1.5, -2.5, 0.1],
        bogie_rad: [0.01, -0.02],
        fork_rad: 0.125,
        accel_mps2: [0.0, 0.0, 9.81],
        gyro_rad_s: [1e-9, -1e-9, 0.0],
        tactile,
        dt_s: 0.01,
        valid: sensor_valid::ALL & !sensor_valid::encoder(1),
        missed_periods: 3,
        amplifier_override: 1,
        reserved: 0,
    }
}

fn hand_state() -> State {
    State {
        header: header(3),
        contact_angle_rad: [0.1, 0.2, -0.3, 0.4, -0.5, 0.6],
        contact_source: [
            ContactSource::Tactile,
            ContactSource::Held,
            ContactSource::Nominal,
            ContactSource::Tactile,
            ContactSource::Held,
            ContactSource::Nominal,
        ],
        bogie_rad: [0.0, f64::NAN],
        fork_rad: -0.01,
        roll_rad: 0.02,
        pitch_rad: -0.03,
        speed_mps: 0.1,
        valid: sensor_valid::ALL,
        rejected_wheels: 2,
        status: shm_types::EstimateStatus::Initialising,
        not_ready: shm_types::NotReady::Spread,
        not_ready_value: 0.25,
        not_ready_s: 1.5,
        ready_warning: 1,
        reserved: 0,
    }
}

fn hand_torques(solver: Solver, status: SolveStatus) -> Torques {
    Torques {
        header: header(4),
        solver,
        status,
        torque_nm: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        normal_n: [20.0, 15.0, 15.0, 15.0, 15.0, 18.5],
        traction_n: [1.0, -1.0, 2.0, -2.0, 0.5, 0.0],
        lateral_n: [0.0, f64::INFINITY],
        mu: 0.0667,
        lower_bound: 0.0666,
        solve_ns: 41_234,
        iterations: 12,
        reserved2: 0,
    }
}

fn hand_wheel_cmd(mode: ControlMode, status: CommandStatus) -> WheelCmd {
    WheelCmd {
        header: header(5),
        mode,
        status,
        torque_nm: [0.11, 0.21, 0.31, 0.41, 0.51, 0.61],
        optimal_nm: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        correction_nm: [0.01; WHEELS],
        mc_nm: 0.06,
        speed_error_mps: -0.002,
        wheel_setpoint_rad_s: [4.0 / 3.0; WHEELS],
        sync_flags: 0b10_0001,
        spin_flags: 0,
        mu_hat: [0.0; WHEELS],
        setpoint_scale: 1.0,
        heading_correction_nm: 0.0,
        speed_estimate_mps: 0.0,
        recovery: 0,
        recovery_phase: 0,
    }
}

fn hand_hw_motors(state: DriverState) -> HwMotors {
    HwMotors {
        header: header(6),
        state,
        reserved: 0,
        torque_nm: [0.0, 0.0, 0.0, 0.0, 0.0, -0.7],
        command_tick: u64::MAX,
        missed_deadlines: 1,
        safe_entries: 1,
    }
}

fn hand_sim_truth() -> SimTruth {
    SimTruth {
        header: header(7),
        time_s: 0.07,
        position_m: [0.007, -0.0001, 0.1],
        orientation: [1.0, 0.0, 0.0, 0.0],
        rpy_rad: [0.0, 0.0, f64::NAN],
        velocity_mps: [0.1, 0.0, 0.0],
        angular_velocity_rad_s: [0.0, 0.0, 0.0],
        speed_mps: 0.1,
        distance_m: 0.007,
        progress_m: 0.005,
        wheel_center_m: [[0.3, 0.0, 0.075]; WHEELS],
        wheel_angle_rad: [0.09; WHEELS],
        wheel_disp_m: [0.001; WHEELS],
        wheel_slip_m: [1e-5, -1e-5, 0.0, 0.0, 2e-5, 0.0],
        wheel_slip_total_m: [1e-4; WHEELS],
        contact_slip_total_m: [5e-5; WHEELS],
        normal_n: [20.0, 15.0, 15.0, 15.0, 15.0, 18.5],
        traction_n: [1.0; WHEELS],
        lateral_n: [0.0; WHEELS],
        contact_angle_rad: [0.0; WHEELS],
        bogie_rad: [0.0, 0.0],
        fork_rad: 0.0,
        applied_torque_nm: [0.1; WHEELS],
        motor_energy_j: 0.5,
        contact_mask: 0b11_1111,
        end: shm_types::RunEnd::FellOff,
        actuation: shm_types::Actuation::Watchdog,
        reserved: 0,
        missed_commands: 0,
    }
}

/// What a topic of the round trip expects: its schema name and the JSON of each sample.
struct Expected {
    schema_name: &'static str,
    values: Vec<Value>,
}

fn put<T: Serialize + schemars::JsonSchema + iceoryx2::prelude::ZeroCopySend>(
    rec: &mut McapRecorder,
    expected: &mut BTreeMap<&'static str, Expected>,
    topic: &'static str,
    schema_name: &'static str,
    samples: &[T],
) {
    let ch = rec.add_topic::<T>(topic).unwrap();
    for (i, s) in samples.iter().enumerate() {
        let i = i as u64;
        rec.write(ch, 100 + i, 50 + i, i as u32, s).unwrap();
    }
    expected.insert(
        topic,
        Expected {
            schema_name,
            values: samples
                .iter()
                .map(|s| serde_json::to_value(s).unwrap())
                .collect(),
        },
    );
}

/// Records the hand-built values of every type, and returns what each topic should read back.
fn record_hand_values(path: &std::path::Path) -> BTreeMap<&'static str, Expected> {
    let mut rec = McapRecorder::create(path, Compression::Zstd, 4).unwrap();
    let mut exp = BTreeMap::new();
    let solvers = [Solver::Equal, Solver::Paper, Solver::Exact, Solver::Exact3d];
    let statuses = [
        SolveStatus::EqualTorques,
        SolveStatus::Optimal,
        SolveStatus::Feasible,
        SolveStatus::Infeasible,
        SolveStatus::Degenerate,
        SolveStatus::BadInput,
    ];
    let torques: Vec<_> = statuses
        .iter()
        .enumerate()
        .map(|(i, &st)| hand_torques(solvers[i % 4], st))
        .collect();
    let cmds: Vec<_> = [
        (ControlMode::Torque, CommandStatus::Normal),
        (ControlMode::Speed, CommandStatus::Degraded),
        (ControlMode::SpeedSync, CommandStatus::Hold),
    ]
    .iter()
    .map(|&(m, s)| hand_wheel_cmd(m, s))
    .collect();
    let motors: Vec<_> = [
        DriverState::Armed,
        DriverState::SafeZeroTorque,
        DriverState::SafeBrake,
    ]
    .map(hand_hw_motors)
    .to_vec();
    put(
        &mut rec,
        &mut exp,
        HW_SENSORS.name,
        "rover.HwSensors.v2",
        &[hand_hw_sensors()],
    );
    put(
        &mut rec,
        &mut exp,
        SENSORS.name,
        "rover.Sensors.v2",
        &[hand_sensors()],
    );
    put(
        &mut rec,
        &mut exp,
        STATE.name,
        "rover.State.v3",
        &[hand_state()],
    );
    put(
        &mut rec,
        &mut exp,
        TORQUES.name,
        "rover.Torques.v1",
        &torques,
    );
    put(
        &mut rec,
        &mut exp,
        WHEEL_CMD.name,
        "rover.WheelCmd.v4",
        &cmds,
    );
    put(
        &mut rec,
        &mut exp,
        HW_MOTORS.name,
        "rover.HwMotors.v2",
        &motors,
    );
    put(
        &mut rec,
        &mut exp,
        SIM_TRUTH.name,
        "rover.SimTruth.v4",
        &[hand_sim_truth()],
    );
    let recorded = rec.finish().unwrap();
    assert_eq!(recorded.messages.values().sum::<u64>(), 16);
    // The messages that held a NaN or an infinity, recorded as null.
    let non_finite: Vec<(&str, u64)> = recorded
        .non_finite
        .iter()
        .map(|(t, n)| (t.as_str(), *n))
        .collect();
    assert_eq!(
        non_finite,
        [
            (SENSORS.name, 1),
            (STATE.name, 1),
            (TORQUES.name, 6),
            (SIM_TRUTH.name, 1)
        ]
    );
    exp
}

#[test]
fn every_payload_type_round_trips() {
    let path = temp_path("round_trip", "hand.mcap");
    let expected = record_hand_values(&path);
    let trace = read_trace(&path).unwrap();
    assert!(trace.complete, "{:?}", trace.damage);
    assert_eq!(trace.damage, None);
    let topics: Vec<&str> = ALL_TOPICS.iter().map(|t| t.name).collect();
    let mut read: Vec<&str> = trace.topics.keys().map(String::as_str).collect();
    read.sort();
    let mut want = topics.clone();
    want.sort();
    assert_eq!(read, want);
    for (topic, exp) in &expected {
        let t = &trace.topics[*topic];
        assert_eq!(t.channel.schema_name, exp.schema_name);
        assert_eq!(t.channel.schema_encoding, "jsonschema");
        assert_eq!(t.channel.message_encoding, "json");
        let values: Vec<&Value> = t.messages.iter().map(|m| &m.value).collect();
        assert_eq!(values, exp.values.iter().collect::<Vec<_>>(), "{topic}");
        for (i, m) in t.messages.iter().enumerate() {
            let i = i as u64;
            assert_eq!(
                (m.log_time_ns, m.publish_time_ns, m.sequence),
                (100 + i, 50 + i, i as u32)
            );
        }
    }
    // Spot checks of the awkward values, against the JSON rather than serde's own view of it.
    let sensors = &trace.messages(SENSORS.name)[0].value;
    assert_eq!(
        sensors["wheel_rate_rad_s"],
        json!([null, null, null, 1.5, -2.5, 0.1])
    );
    assert_eq!(sensors["wheel_angle_rad"][4], json!(f64::MAX));
    assert!(sensors["tactile"][2][4].is_null());
    let hw = &trace.messages(HW_SENSORS.name)[0].value;
    assert_eq!(hw["encoder_counts"][0], json!(i64::MIN));
    assert_eq!(hw["encoder_counts"][5], json!(i64::MAX));
    assert_eq!(
        trace.messages(HW_MOTORS.name)[0].value["command_tick"],
        json!(u64::MAX)
    );
    assert_eq!(
        trace.messages(STATE.name)[0].value["contact_source"][2],
        "Nominal"
    );
    assert_eq!(trace.messages(WHEEL_CMD.name)[2].value["mode"], "SpeedSync");
    assert_eq!(trace.messages(TORQUES.name)[5].value["status"], "BadInput");
    assert_eq!(trace.ticks(TORQUES.name), [4; 6]);
}

/// Validates every message of the file as recorded (rows and all) against its schema, and
/// returns the number of messages per topic.
fn validate_recording(path: &std::path::Path) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    recorder::scan_trace(path, |m| {
        let value: Value = serde_json::from_slice(m.data).unwrap();
        let schema = m.channel.schema.as_ref().expect("schema parses");
        validate(schema, &value, &m.channel.topic).unwrap();
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        Ok::<_, ReadError>(())
    })
    .unwrap();
    counts
}

#[test]
fn every_message_validates_against_its_schema() {
    let path = temp_path("validate", "hand.mcap");
    record_hand_values(&path);
    assert_eq!(validate_recording(&path).values().sum::<usize>(), 16);
    // And the synthetic samples of a longer run.
    let path = temp_path("validate", "samples.mcap");
    recorder::throughput::all_topics(&path, Compression::Lz4, 16, 200).unwrap();
    let counts = validate_recording(&path);
    assert_eq!(counts.len(), 7);
    assert!(counts.values().all(|&n| n == 200), "{counts:?}");
}

#[test]
fn nested_arrays_are_recorded_as_rows_and_read_back_as_arrays() {
    let path = temp_path("rows", "hand.mcap");
    record_hand_values(&path);
    let mut raw = BTreeMap::new();
    recorder::scan_trace(&path, |m| {
        let value: Value = serde_json::from_slice(m.data).unwrap();
        raw.entry(m.channel.topic.clone()).or_insert(value);
        Ok::<_, ReadError>(())
    })
    .unwrap();
    assert_eq!(raw[SENSORS.name]["tactile"][1]["values"][3], json!(0.25));
    assert!(raw[SENSORS.name]["tactile"][2]["values"][4].is_null());
    assert_eq!(
        raw[HW_SENSORS.name]["tactile_counts"][0]["values"][0],
        json!(u16::MAX)
    );
    assert_eq!(
        raw[SIM_TRUTH.name]["wheel_center_m"][5]["values"],
        json!([0.3, 0.0, 0.075])
    );
    // Flat arrays stay flat.
    assert_eq!(
        raw[SIM_TRUTH.name]["position_m"],
        json!([0.007, -0.0001, 0.1])
    );

    let trace = read_trace(&path).unwrap();
    let sensors = &trace.messages(SENSORS.name)[0].value;
    assert_eq!(sensors["tactile"][1][3], json!(0.25));
    assert_eq!(
        sensors["tactile"],
        serde_json::to_value(hand_sensors().tactile).unwrap()
    );
}

/// Field names of a JSON object and, recursively, of its object fields, as pointers.
fn field_pointers(value: &Value, at: &str, out: &mut Vec<String>) {
    if let Value::Object(map) = value {
        for (k, v) in map {
            let p = format!("{at}/{k}");
            out.push(p.clone());
            field_pointers(v, &p, out);
        }
    }
}

fn schema_pointers(schema: &Value, at: &str, out: &mut Vec<String>) {
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        let required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_str().unwrap())
            .collect();
        for (k, sub) in props {
            assert!(required.contains(&k.as_str()), "{at}/{k} is not required");
            let p = format!("{at}/{k}");
            out.push(p.clone());
            schema_pointers(sub, &p, out);
        }
    }
}

fn check_schema<T: Serialize + schemars::JsonSchema>(sample: &T) {
    let schema = recorder::json_schema_for::<T>();
    foxglove_accepts(&schema, "").unwrap_or_else(|e| panic!("{}: {e}", schema["title"]));
    assert_eq!(schema["$schema"], "http://json-schema.org/draft-07/schema#");
    assert_eq!(schema["type"], "object");
    let mut want = Vec::new();
    field_pointers(&serde_json::to_value(sample).unwrap(), "", &mut want);
    let mut got = Vec::new();
    schema_pointers(&schema, "", &mut got);
    want.sort();
    got.sort();
    assert_eq!(got, want, "{}", schema["title"]);
    assert!(want.contains(&"/header/tick".to_owned()));
    let text = schema.to_string();
    assert!(
        !text.contains("\"$ref\"") && !text.contains("\"oneOf\""),
        "{text}"
    );
}

#[test]
fn schemas_are_objects_that_list_every_field() {
    check_schema(&hand_hw_sensors());
    check_schema(&hand_sensors());
    check_schema(&hand_state());
    check_schema(&hand_torques(Solver::Exact, SolveStatus::Optimal));
    check_schema(&hand_wheel_cmd(ControlMode::Torque, CommandStatus::Normal));
    check_schema(&hand_hw_motors(DriverState::Armed));
    check_schema(&hand_sim_truth());
    let schema = recorder::json_schema_for::<Torques>();
    assert_eq!(
        schema["properties"]["status"]["enum"],
        json!([
            "EqualTorques",
            "Optimal",
            "Feasible",
            "Infeasible",
            "Degenerate",
            "BadInput"
        ])
    );
}

#[test]
fn official_readers_accept_a_finished_file() {
    let path = temp_path("official", "run.mcap");
    let mut meta = BTreeMap::new();
    meta.insert("controller_mode".to_owned(), "torque".to_owned());
    meta.insert("seed".to_owned(), "7".to_owned());
    meta.insert(
        "launch".to_owned(),
        "[stack]\nmode = \"lockstep\"\n# µ = 0.7, ünïcödé\n".to_owned(),
    );
    let mut rec = McapRecorder::create(&path, Compression::Zstd, 8).unwrap();
    rec.write_metadata(RUN_METADATA, meta.clone()).unwrap();
    let ch = rec.add_topic::<SimTruth>(SIM_TRUTH.name).unwrap();
    let st = rec.add_topic::<State>(STATE.name).unwrap();
    for tick in 0..300 {
        let s = samples::sim_truth(tick);
        rec.write(ch, tick * 10, s.header.stamp_ns, tick as u32, &s)
            .unwrap();
        let s = samples::state(tick);
        rec.write(st, tick * 10 + 1, s.header.stamp_ns, tick as u32, &s)
            .unwrap();
    }
    let recorded = rec.finish().unwrap();
    assert_eq!(recorded.messages[SIM_TRUTH.name], 300);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(recorded.bytes, bytes.len() as u64);

    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 600);
    assert_eq!(stats.channel_count, 2);
    assert_eq!(stats.metadata_count, 1);
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (0, 2991)
    );
    assert!(
        summary.chunk_indexes.len() > 10,
        "{} chunks",
        summary.chunk_indexes.len()
    );
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let mut names: Vec<_> = summary.schemas.values().map(|s| s.name.clone()).collect();
    names.sort();
    assert_eq!(names, ["rover.SimTruth.v4", "rover.State.v3"]);
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "json");
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let parsed: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(parsed["type"], "object");
    }
    let index = &summary.metadata_indexes[0];
    assert_eq!(index.name, RUN_METADATA);
    let m = mcap::read::metadata(&bytes, index).unwrap();
    assert_eq!(m.metadata, meta);

    // Chunk by chunk through the summary's index, and linearly with the strict reader.
    let mut through_index = 0;
    for chunk in &summary.chunk_indexes {
        for message in summary.stream_chunk(&bytes, chunk).unwrap() {
            let message = message.unwrap();
            serde_json::from_slice::<Value>(&message.data).unwrap();
            through_index += 1;
        }
    }
    assert_eq!(through_index, 600);
    let linear = mcap::MessageStream::new(&bytes).unwrap();
    assert_eq!(linear.collect::<Result<Vec<_>, _>>().unwrap().len(), 600);

    let trace = read_trace(&path).unwrap();
    assert_eq!(trace.metadata(RUN_METADATA), Some(&meta));
    assert!(trace.check_ticks(STATE.name).is_contiguous());
    assert_eq!(trace.check_ticks(SIM_TRUTH.name).last, Some(299));
}

#[test]
fn every_compression_reads_back() {
    for (compression, name) in [
        (Compression::Zstd, "zstd"),
        (Compression::Lz4, "lz4"),
        (Compression::None, ""),
    ] {
        let path = temp_path("compression", &format!("{compression:?}.mcap"));
        let t = recorder::throughput::all_topics(&path, compression, 16, 300).unwrap();
        assert_eq!(t.messages, 2100);
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 5);
        assert!(
            summary.chunk_indexes.iter().all(|c| c.compression == name),
            "{compression:?}"
        );
        let trace = read_trace(&path).unwrap();
        assert!(trace.complete);
        for topic in ALL_TOPICS {
            let report = trace.check_ticks(topic.name);
            assert_eq!(report.count, 300, "{compression:?} {}", topic.name);
            assert!(report.is_contiguous(), "{report:?}");
        }
        let truth = samples::sim_truth(123);
        assert_eq!(
            trace.messages(SIM_TRUTH.name)[123].value,
            serde_json::to_value(truth).unwrap()
        );
    }
}

#[test]
fn stamps_are_ignored_when_comparing_runs() {
    let write = |name: &str, stamp_offset: u64, incarnation: u64| {
        let path = temp_path("compare", name);
        let mut rec = McapRecorder::create(&path, Compression::Lz4, 64).unwrap();
        let ch = rec.add_topic::<Torques>(TORQUES.name).unwrap();
        for tick in 0..50 {
            let mut t = samples::torques(tick);
            t.header.stamp_ns += stamp_offset;
            t.header.origin_ns += stamp_offset;
            t.header.incarnation = incarnation;
            t.solve_ns = stamp_offset + tick;
            rec.write(ch, t.header.stamp_ns, t.header.stamp_ns, tick as u32, &t)
                .unwrap();
        }
        rec.finish().unwrap();
        read_trace(&path).unwrap()
    };
    let a = write("a.mcap", 0, 1);
    let b = write("b.mcap", 123_456_789, 99 << 32);
    assert_ne!(a.messages(TORQUES.name), b.messages(TORQUES.name));
    let (pa, pb) = (
        payloads_without_stamps(&a, TORQUES.name),
        payloads_without_stamps(&b, TORQUES.name),
    );
    assert_eq!(pa.len(), 50);
    assert_eq!(first_difference(&pa, &pb), None);
    assert_eq!(pa[7]["header"], json!({"tick": 7}));
    assert!(pa[7].get("solve_ns").is_none() && pa[7].get("mu").is_some());
    let mut pc = pb.clone();
    pc[9]["mu"] = json!(1.0);
    let d = first_difference(&pa, &pc).unwrap();
    assert_eq!((d.index, d.pointer.as_str()), (9, "/mu"));
}

#[test]
fn flush_interval_closes_chunks_by_log_time() {
    let count_chunks = |interval: Option<Duration>| {
        let path = temp_path("interval", &format!("{interval:?}.mcap"));
        let mut rec = McapRecorder::create(&path, Compression::Zstd, 1 << 20).unwrap();
        rec.set_flush_interval(interval);
        let ch = rec.add_topic::<State>(STATE.name).unwrap();
        for tick in 0..100u64 {
            // 10 ms apart in log time: 1 s of recording.
            let s = samples::state(tick);
            rec.write(ch, tick * 10_000_000, 0, tick as u32, &s)
                .unwrap();
        }
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        mcap::Summary::read(&bytes)
            .unwrap()
            .unwrap()
            .chunk_indexes
            .len()
    };
    assert_eq!(count_chunks(None), 1);
    // A close every 100 ms of log time: ten chunks (the last one closed by finish).
    assert_eq!(count_chunks(Some(Duration::from_millis(100))), 10);
}

#[test]
fn bad_inputs_are_clear_errors() {
    // The directory is created; a zero chunk size and a topic added twice are refused.
    let path = temp_path("bad_inputs", "deep/er/run.mcap");
    let _ = std::fs::remove_dir_all(path.parent().unwrap().parent().unwrap());
    let err = McapRecorder::create(&path, Compression::Zstd, 0).unwrap_err();
    assert!(matches!(err, RecorderError::ChunkSize { .. }), "{err}");
    assert!(err.to_string().contains("chunk_kib"), "{err}");
    let mut rec = McapRecorder::create(&path, Compression::Zstd, 64).unwrap();
    assert!(path.parent().unwrap().is_dir());
    rec.add_topic::<State>(STATE.name).unwrap();
    let err = rec.add_topic::<State>(STATE.name).unwrap_err();
    assert!(err.to_string().contains("rover/state"), "{err}");
    rec.finish().unwrap();

    // A directory where the file should go.
    let dir = path.parent().unwrap();
    let err = McapRecorder::create(dir, Compression::Zstd, 64).unwrap_err();
    assert!(matches!(err, RecorderError::CreateFile { .. }), "{err}");
    assert!(err.to_string().contains("deep/er"), "{err}");

    // Reading: missing file, not an MCAP file.
    let missing = dir.join("missing.mcap");
    let err = read_trace(&missing).unwrap_err();
    assert!(matches!(err, ReadError::Io { .. }) && err.to_string().contains("missing.mcap"));
    let text = dir.join("launch.toml");
    std::fs::write(&text, "[stack]\nmode = \"lockstep\"\n").unwrap();
    let err = read_trace(&text).unwrap_err();
    assert!(matches!(err, ReadError::NotMcap { .. }), "{err}");
    assert!(err.to_string().contains("launch.toml"), "{err}");
}
