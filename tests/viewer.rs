//! The live view through the real binary: a Foxglove WebSocket client on loopback sees every
//! channel the recorder writes and the run's samples on them; pacing holds a lockstep run to
//! real time while a client is connected; a viewer without a client, or without its port, leaves
//! the run as it would be without it. Each test has its own prefix, directory and port.

mod common;

use common::{LIMIT, Run, assert_clean};
use iceoryx2::prelude::ZeroCopySend;
use serde_json::{Value, json};
use shm_types::*;
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

/// The subprotocol the client offers (the server also accepts `foxglove.sdk.v1.1`).
const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// A control period of the default launch (100 Hz), in ns.
const PERIOD_NS: u64 = 10_000_000;
/// One day in ns.
const DAY_NS: u64 = 86_400 * 1_000_000_000;

/// A port on loopback that nothing listens on now.
fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("a free port");
    l.local_addr().unwrap().port()
}

/// The wall clock, ns since the Unix epoch.
fn utc_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// (topic, schema name, JSON schema) of every channel the recorder writes.
fn recorded_channels() -> Vec<(&'static str, &'static str, Value)> {
    fn of<T: ZeroCopySend + schemars::JsonSchema>(
        topic: &Topic,
    ) -> (&'static str, &'static str, Value) {
        // SAFETY: `type_name` reads a `&'static str` and has no precondition.
        let name = unsafe { <T as ZeroCopySend>::type_name() };
        (topic.name, name, recorder::json_schema_for::<T>())
    }
    let all = vec![
        of::<HwSensors>(&HW_SENSORS),
        of::<Sensors>(&SENSORS),
        of::<State>(&STATE),
        of::<Torques>(&TORQUES),
        of::<WheelCmd>(&WHEEL_CMD),
        of::<HwMotors>(&HW_MOTORS),
        of::<SimTruth>(&SIM_TRUTH),
    ];
    assert_eq!(
        all.iter().map(|c| c.0).collect::<Vec<_>>(),
        ALL_TOPICS.map(|t| t.name),
        "one expected channel per topic"
    );
    all
}

/// A message of a subscription: (subscription id, log time, JSON payload).
type Data = (u32, u64, Value);

/// A Foxglove WebSocket client of a run's viewer.
struct Client {
    ws: WebSocket<TcpStream>,
    /// The `serverInfo` message.
    info: Value,
    /// Every advertised channel.
    channels: Vec<Value>,
}

impl Client {
    /// Connects to the viewer on `port` (retrying while it starts, up to `within`) and reads its
    /// `serverInfo` and the advertisement of every recorded topic.
    fn connect(port: u16, within: Duration) -> Self {
        let start = Instant::now();
        let stream = loop {
            match TcpStream::connect(("127.0.0.1", port)) {
                Ok(s) => break s,
                Err(e) => {
                    assert!(start.elapsed() < within, "no viewer on port {port}: {e}");
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
        };
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let mut request = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .unwrap();
        request.headers_mut().insert(
            "sec-websocket-protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        let (ws, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
        assert_eq!(
            response
                .headers()
                .get("sec-websocket-protocol")
                .map(|v| v.as_bytes()),
            Some(SUBPROTOCOL.as_bytes()),
            "the server speaks {SUBPROTOCOL}"
        );
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let mut c = Self {
            ws,
            info: Value::Null,
            channels: Vec::new(),
        };
        let deadline = Instant::now() + Duration::from_secs(20);
        let wanted = ALL_TOPICS
            .iter()
            .map(|t| t.name)
            .chain(rover_view::CHANNELS.iter().map(|c| c.topic));
        let wanted: Vec<&str> = wanted.collect();
        while c.info.is_null()
            || !wanted
                .iter()
                .all(|w| c.channels.iter().any(|ch| ch["topic"] == *w))
        {
            assert!(
                Instant::now() < deadline,
                "no serverInfo and advertise: {:?}",
                c.info
            );
            let Some(m) = c.read() else { continue };
            let Message::Text(text) = m else { continue };
            let v: Value = serde_json::from_str(&text).expect("JSON control message");
            match v["op"].as_str() {
                Some("serverInfo") => c.info = v,
                Some("advertise") => {
                    c.channels
                        .extend(v["channels"].as_array().expect("channels").clone());
                }
                _ => {}
            }
        }
        c
    }

    /// The next frame, or None when none came within the read timeout.
    fn read(&mut self) -> Option<Message> {
        match self.ws.read() {
            Ok(m) => Some(m),
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                None
            }
            Err(e) => panic!("reading from the viewer: {e}"),
        }
    }

    /// The advertised channel on `topic`.
    fn channel(&self, topic: &str) -> &Value {
        self.channels
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("`{topic}` not advertised: {:?}", self.channels))
    }

    /// Subscribes to `topic` as subscription `id`.
    fn subscribe(&mut self, topic: &str, id: u32) {
        let channel = self.channel(topic)["id"].clone();
        let msg = json!({"op": "subscribe", "subscriptions": [{"id": id, "channelId": channel}]});
        self.ws
            .send(Message::text(msg.to_string()))
            .expect("subscribe");
    }

    /// The next message of a subscription before `deadline`; None once the server has gone
    /// (the run ended) or the deadline passed.
    fn next_data(&mut self, deadline: Instant) -> Option<Data> {
        while Instant::now() < deadline {
            let m = match self.ws.read() {
                Ok(m) => m,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue;
                }
                Err(_) => return None,
            };
            let Message::Binary(b) = m else { continue };
            // MessageData: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
            if b.first() != Some(&1) {
                continue;
            }
            assert!(b.len() > 13, "a MessageData frame of {} bytes", b.len());
            let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
            let v = serde_json::from_slice(&b[13..]).expect("a JSON payload");
            return Some((id, log_time, v));
        }
        None
    }

    /// Closes the connection (the viewer sees its last client go).
    fn close(mut self) {
        let _ = self.ws.close(None);
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            match self.ws.read() {
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(_) => return,
            }
        }
    }
}

/// The `listen` override for `port`.
fn listen(port: u16) -> String {
    format!("viewer.listen=\"127.0.0.1:{port}\"")
}

#[test]
fn a_client_sees_every_recorded_channel_and_the_runs_ticks() {
    let port = free_port();
    let mut run = Run::new("viewer_live");
    let before = utc_now_ns();
    run.spawn(&[&listen(port), "viewer.pace=0"]);
    let mut client = Client::connect(port, Duration::from_secs(60));
    assert!(client.info["name"].as_str().is_some(), "{}", client.info);
    for (topic, schema_name, schema) in recorded_channels() {
        let c = client.channel(topic).clone();
        assert_eq!(c["encoding"], "json", "{topic}");
        assert_eq!(c["schemaName"], schema_name, "{topic}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{topic}");
        let advertised: Value =
            serde_json::from_str(c["schema"].as_str().expect("an inline schema")).unwrap();
        assert_eq!(advertised, schema, "{topic}: not the recorder's schema");
    }
    client.subscribe(SIM_TRUTH.name, 7);
    let mut got = Vec::new();
    let deadline = Instant::now() + LIMIT;
    while let Some((id, log_time, v)) = client.next_data(deadline) {
        assert_eq!(id, 7, "only sim/truth was subscribed to");
        got.push((log_time, v));
    }
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    assert_eq!(run.summary()["outcome"], "finished");
    assert!(got.len() >= 50, "only {} sim/truth messages", got.len());

    let tick = |v: &Value| v["header"]["tick"].as_u64().expect("header.tick");
    for w in got.windows(2) {
        assert!(
            tick(&w[1].1) > tick(&w[0].1),
            "ticks go backwards: {} then {}",
            tick(&w[0].1),
            tick(&w[1].1)
        );
    }
    // Lockstep: every log time is the run's start plus tick × period, the start on the wall
    // clock of this run (after the test started it, within its day).
    let start = got[0].0 - tick(&got[0].1) * PERIOD_NS;
    for (log_time, v) in &got {
        assert_eq!(*log_time, start + tick(v) * PERIOD_NS, "tick {}", tick(v));
    }
    assert!(
        start + 1_000_000_000 >= before && start < before + DAY_NS,
        "the run starts at {start} ns, the test at {before} ns"
    );
    // The recorder's JSON: nested arrays as rows; the same samples as the trace.
    let last = &got.last().unwrap().1;
    assert_eq!(
        last["wheel_center_m"][0]["values"].as_array().map(Vec::len),
        Some(3),
        "{last}"
    );
    let trace = recorder::read_trace(&run.mcap()).expect("readable MCAP");
    let recorded = trace
        .messages(SIM_TRUTH.name)
        .iter()
        .find(|m| m.value["header"]["tick"] == last["header"]["tick"])
        .expect("the last served tick is in the trace");
    for key in [
        "distance_m",
        "position_m",
        "orientation",
        "wheel_slip_total_m",
        "header",
    ] {
        assert_eq!(recorded.value[key], last[key], "{key}");
    }
    drop(client);
    assert_clean(&run);
}

#[test]
fn a_connected_client_holds_a_lockstep_run_to_real_time() {
    let port = free_port();
    let mut run = Run::new("viewer_pace");
    // Long enough to measure, paced, and to run on once the client has gone.
    let duration_s = 30.0;
    run.spawn(&[
        &listen(port),
        "viewer.pace=1.0",
        "stack.distance_m=0",
        &format!("stack.duration_s={duration_s}"),
    ]);
    let mut client = Client::connect(port, Duration::from_secs(60));
    client.subscribe(SIM_TRUTH.name, 1);
    let sim_s = |v: &Value| v["time_s"].as_f64().expect("time_s");
    let deadline = Instant::now() + LIMIT;
    let (_, _, first) = client.next_data(deadline).expect("a first sample");
    // Settle in for a second, then compare simulated with wall time over four.
    let warm = Instant::now() + Duration::from_secs(1);
    let mut from = (Instant::now(), sim_s(&first));
    while Instant::now() < warm {
        let (_, _, v) = client.next_data(deadline).expect("samples while paced");
        from = (Instant::now(), sim_s(&v));
    }
    let mut to = from;
    while to.0.duration_since(from.0) < Duration::from_secs(4) {
        let (_, _, v) = client.next_data(deadline).expect("samples while paced");
        to = (Instant::now(), sim_s(&v));
    }
    let wall = to.0.duration_since(from.0).as_secs_f64();
    let sim = to.1 - from.1;
    assert!(
        (0.75..=1.25).contains(&(sim / wall)),
        "simulated {sim:.3} s over {wall:.3} s of wall time at viewer.pace = 1"
    );
    let paced_at = to.1;
    client.close();

    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(s["restarts"], 0, "{s}");
    // Without the client the clock is no longer held: paced all along, the rest would take as
    // long in wall time as in simulated time.
    let wall_s = s["wall_time_s"].as_f64().unwrap();
    assert!(
        wall_s < duration_s,
        "the run took {wall_s:.1} s of wall time for {duration_s} s simulated (paced to {paced_at:.1} s)"
    );
    assert_clean(&run);
}

#[test]
fn a_viewer_killed_while_pacing_releases_the_clock() {
    let port = free_port();
    let mut run = Run::new("viewer_kill");
    let duration_s = 30.0;
    run.spawn(&[
        &listen(port),
        "viewer.pace=1.0",
        "stack.distance_m=0",
        &format!("stack.duration_s={duration_s}"),
    ]);
    let start = Instant::now();
    let mut client = Client::connect(port, Duration::from_secs(60));
    client.subscribe(SIM_TRUTH.name, 1);
    let deadline = Instant::now() + LIMIT;
    let (_, _, first) = client.next_data(deadline).expect("a first sample");
    let (_, _, v) = loop {
        let d = client.next_data(deadline).expect("samples while paced");
        if d.2["time_s"].as_f64() >= first["time_s"].as_f64().map(|t| t + 1.0) {
            break d;
        }
    };
    let killed_at = v["time_s"].as_f64().unwrap();
    common::signal(common::pid_of(&run, "viewer", start), libc::SIGKILL);
    drop(client);

    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(s["restarts_by_process"]["viewer"], 1, "{s}");
    let wall_s = s["wall_time_s"].as_f64().unwrap();
    assert!(
        wall_s < duration_s,
        "the run took {wall_s:.1} s of wall time for {duration_s} s simulated (killed at {killed_at:.1} s)"
    );
    assert_clean(&run);
}

#[test]
fn in_real_time_the_log_time_is_the_wall_clock_at_receipt() {
    let port = free_port();
    let mut run = Run::new("viewer_rt");
    run.spawn(&[
        &listen(port),
        "stack.mode=realtime",
        "stack.distance_m=0",
        "stack.duration_s=4",
    ]);
    let mut client = Client::connect(port, Duration::from_secs(60));
    client.subscribe(SIM_TRUTH.name, 3);
    let deadline = Instant::now() + LIMIT;
    let mut n = 0;
    while let Some((_, log_time, v)) = client.next_data(deadline) {
        let now = utc_now_ns();
        // Served as it arrives: at most a moment before this client read it.
        assert!(
            log_time <= now && now - log_time < 2_000_000_000,
            "tick {} logged at {log_time} ns, read at {now} ns",
            v["header"]["tick"]
        );
        n += 1;
    }
    assert!(n >= 50, "only {n} sim/truth messages in 4 s of real time");
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    assert_clean(&run);
}

#[test]
fn a_viewer_without_a_client_leaves_the_run_as_it_was() {
    let mut run = Run::new("viewer_idle");
    let (ok, out, err) = run.run(&[&listen(free_port())], LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(
        s["restarts_by_process"]["viewer"], 0,
        "the viewer ran throughout: {s}"
    );
    assert_eq!(s["trace_gaps"], json!({}), "{s}");
    let ticks = s["ticks"].as_u64().unwrap();
    let trace = recorder::read_trace(&run.mcap()).expect("readable MCAP");
    for topic in ALL_TOPICS {
        let r = trace.check_ticks(topic.name);
        // From tick 0: the viewer's subscriptions never let the clock start before the recorder.
        assert_eq!(r.count as u64, ticks, "{}: {r:?}", topic.name);
        assert_eq!(r.first, Some(0), "{}: {r:?}", topic.name);
        assert!(r.is_contiguous(), "{}: {r:?}", topic.name);
    }
    assert_clean(&run);
}

#[test]
fn a_viewer_that_cannot_bind_its_port_ends_nothing() {
    let taken = TcpListener::bind("127.0.0.1:0").expect("a port to hold");
    let port = taken.local_addr().unwrap().port();
    let mut run = Run::new("viewer_taken");
    let (ok, out, err) = run.run(&[&listen(port)], LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    let exits: Vec<&str> = s["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["process"] == "viewer" && e["event"] == "exited")
        .map(|e| e["detail"].as_str().unwrap())
        .collect();
    let addr = format!("127.0.0.1:{port}");
    assert!(
        exits
            .iter()
            .any(|d| d.contains("viewer.listen") && d.contains(&addr)),
        "the viewer's exits name the key and the address: {exits:?}"
    );
    drop(taken);
    assert_clean(&run);
}

#[test]
fn a_client_sees_the_3d_scene_the_frame_tree_and_the_log_live() {
    let port = free_port();
    let mut run = Run::new("viewer_scene");
    // In real time, so the client has the run's seconds to connect and watch a kill however
    // busy the machine (unpaced lockstep could end before it connects).
    run.spawn(&[
        &listen(port),
        "stack.mode=\"realtime\"",
        "stack.distance_m=0.5",
    ]);
    let start = Instant::now();
    let mut client = Client::connect(port, Duration::from_secs(60));
    for c in rover_view::CHANNELS {
        let advertised = client.channel(c.topic).clone();
        assert_eq!(advertised["schemaName"], c.schema_name, "{}", c.topic);
        assert_eq!(advertised["encoding"], "json", "{}", c.topic);
    }
    client.subscribe(rover_view::TF, 1);
    client.subscribe(rover_view::SCENE, 2);
    client.subscribe(rover_view::LOG, 3);
    let (mut tf, mut scene, mut exit) = (None, None, None);
    let mut killed = false;
    let deadline = Instant::now() + LIMIT;
    while let Some((id, _, v)) = client.next_data(deadline) {
        match id {
            1 => tf = tf.or(Some(v)),
            2 => scene = scene.or(Some(v)),
            _ if v["name"] == "controller" && v["message"].as_str().unwrap().contains("exited") => {
                exit = Some(v);
                break;
            }
            _ => {}
        }
        if tf.is_some() && scene.is_some() && !killed {
            // SAFETY: a process of this test's own run.
            unsafe {
                libc::kill(
                    common::pid_of(&run, "controller", start) as i32,
                    libc::SIGKILL,
                )
            };
            killed = true;
        }
    }
    drop(client);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    let tf = tf.expect("a frame tree was served");
    let transforms = tf["transforms"].as_array().unwrap();
    assert_eq!(transforms.len(), 10, "{tf}");
    assert_eq!(transforms[0]["parent_frame_id"], "world");
    let scene = scene.expect("the scene was served");
    let ids: Vec<&str> = scene["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    assert!(
        ids.contains(&"terrain") && ids.contains(&"model_body"),
        "{ids:?}"
    );
    let exit = exit.expect("the killed controller's exit reached the live log");
    assert_eq!(exit["level"], 3, "{exit}");
}
