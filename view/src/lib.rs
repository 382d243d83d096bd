//! What a person sees of a run in Foxglove: the stack's samples turned into Foxglove's
//! well-known messages (JSON, by the published schemas in `foxglove-schemas/`), for the recorder
//! to write beside the numeric channels and for the live viewer to serve.
//!
//! ```
//! use rover_config::LaunchConfig;
//! let cfg = LaunchConfig::default();
//! let mut view = rover_view::View::new(&cfg).unwrap();
//! let mut out = Vec::new();
//! view.scene(1_000, &mut out); // the terrain and the rover's model, once
//! view.truth(&shm_types::SimTruth::default(), 1_000, &mut out);
//! assert!(out.iter().any(|m| m.channel == rover_view::TF));
//! ```
//!
//! Channels ([`CHANNELS`]): [`TF`] (the true frame tree, `foxglove.FrameTransforms`),
//! [`TF_ESTIMATED`] (the estimated tree), [`SCENE`] (terrain and rover model,
//! `foxglove.SceneUpdate`, once at the start), [`FORCES`] (contact forces per tick) and [`LOG`]
//! (`foxglove.Log`). The per-tick channels are thinned to `recorder.scene_hz`; the log never is.
//! Timestamps are what the caller passes (the trace's log time). This crate does no IPC and
//! reads no clock.
//!
//! - [`messages`] — the Foxglove message types;
//! - [`frames`] — the frame trees; [`scene`] — terrain, model, force arrows;
//! - [`events`] — the log.

pub mod events;
pub mod frames;
pub mod messages;
pub mod scene;

use messages::Time;
use rover_config::LaunchConfig;
use serde::Serialize;
use shm_types::{HwMotors, LogEntry, Sensors, SimTruth, State, WHEELS, WheelCmd};
use simulator::rover::Geometry;
use simulator::{SimError, Terrain};

/// The true frame tree.
pub const TF: &str = "viz/tf";
/// The estimated frame tree.
pub const TF_ESTIMATED: &str = "viz/tf_estimated";
/// The terrain and the rover's model.
pub const SCENE: &str = "viz/scene";
/// Contact forces per tick.
pub const FORCES: &str = "viz/forces";
/// The run's log.
pub const LOG: &str = "log";

/// A channel of Foxglove messages: its topic, schema name and JSON schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel {
    /// Topic.
    pub topic: &'static str,
    /// Schema name, as Foxglove recognises it.
    pub schema_name: &'static str,
    /// The JSON schema (Foxglove's, unchanged).
    pub schema: &'static str,
}

const FRAME_TRANSFORMS: &str = include_str!("../foxglove-schemas/FrameTransforms.json");
const SCENE_UPDATE: &str = include_str!("../foxglove-schemas/SceneUpdate.json");
const LOG_SCHEMA: &str = include_str!("../foxglove-schemas/Log.json");

/// Every channel this crate writes.
pub const CHANNELS: [Channel; 5] = [
    Channel {
        topic: TF,
        schema_name: "foxglove.FrameTransforms",
        schema: FRAME_TRANSFORMS,
    },
    Channel {
        topic: TF_ESTIMATED,
        schema_name: "foxglove.FrameTransforms",
        schema: FRAME_TRANSFORMS,
    },
    Channel {
        topic: SCENE,
        schema_name: "foxglove.SceneUpdate",
        schema: SCENE_UPDATE,
    },
    Channel {
        topic: FORCES,
        schema_name: "foxglove.SceneUpdate",
        schema: SCENE_UPDATE,
    },
    Channel {
        topic: LOG,
        schema_name: "foxglove.Log",
        schema: LOG_SCHEMA,
    },
];

/// One message for one of [`CHANNELS`].
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// Its channel's topic.
    pub channel: &'static str,
    /// Its JSON.
    pub json: Vec<u8>,
}

impl Message {
    fn new(channel: &'static str, value: &impl Serialize) -> Self {
        // The message types hold only strings, numbers and lists: serialising cannot fail.
        let json = serde_json::to_vec(value).unwrap_or_default();
        Self { channel, json }
    }
}

/// Turns one run's samples into Foxglove messages. Feed it every sample in arrival order.
#[derive(Debug)]
pub struct View {
    cfg: LaunchConfig,
    geometry: Geometry,
    terrain: Terrain,
    /// Ticks between per-tick scene messages (0: none).
    every: u64,
    /// The newest ground truth (the estimated tree borrows its position and heading).
    truth: Option<SimTruth>,
    /// The newest measured wheel angles.
    wheel_rad: [f64; WHEELS],
    events: events::Events,
}

impl View {
    /// A view of the run `cfg` describes (its terrain is built to be drawn).
    pub fn new(cfg: &LaunchConfig) -> Result<Self, SimError> {
        let terrain = Terrain::from_config(&cfg.terrain)?;
        let hz = cfg.recorder.scene_hz;
        let every = if hz > 0.0 {
            (cfg.stack.control_hz / hz).round().max(1.0) as u64
        } else {
            0
        };
        Ok(Self {
            geometry: Geometry::new(&cfg.rover),
            terrain,
            every,
            truth: None,
            wheel_rad: [0.0; WHEELS],
            events: events::Events::default(),
            cfg: cfg.clone(),
        })
    }

    fn due(&self, tick: u64) -> bool {
        self.every > 0 && tick.is_multiple_of(self.every)
    }

    /// The terrain and both rover models, at `stamp_ns`: once, before the samples.
    pub fn scene(&self, stamp_ns: u64, out: &mut Vec<Message>) {
        if self.every == 0 {
            return;
        }
        let t = Time::from_ns(stamp_ns);
        let mut update = messages::SceneUpdate::default();
        update
            .entities
            .push(scene::terrain(&self.cfg, &self.terrain, t));
        update
            .entities
            .extend(scene::rover(&self.cfg, &self.geometry, t, false));
        update
            .entities
            .extend(scene::rover(&self.cfg, &self.geometry, t, true));
        out.push(Message::new(SCENE, &update));
    }

    /// Ground truth: the true tree and the contact forces (when due), the end of the run.
    pub fn truth(&mut self, t: &SimTruth, stamp_ns: u64, out: &mut Vec<Message>) {
        let stamp = Time::from_ns(stamp_ns);
        self.truth = Some(*t);
        if self.due(t.header.tick) {
            out.push(Message::new(TF, &frames::truth(&self.geometry, stamp, t)));
            let mu = self.cfg.terrain.friction;
            let forces = messages::SceneUpdate {
                deletions: Vec::new(),
                entities: vec![scene::forces(&self.geometry, t, mu, stamp)],
            };
            out.push(Message::new(FORCES, &forces));
        }
        if let Some(l) = self.events.truth(t, stamp) {
            out.push(Message::new(LOG, &l));
        }
    }

    /// The estimate: the estimated tree (when due, once a truth has arrived) and the
    /// readiness warning.
    pub fn state(&mut self, s: &State, stamp_ns: u64, out: &mut Vec<Message>) {
        if let Some(l) = self.events.state(s, Time::from_ns(stamp_ns)) {
            out.push(Message::new(LOG, &l));
        }
        if let Some(truth) = self.truth.filter(|_| self.due(s.header.tick)) {
            let tree = frames::estimate(
                &self.geometry,
                Time::from_ns(stamp_ns),
                s,
                &truth,
                self.wheel_rad,
            );
            out.push(Message::new(TF_ESTIMATED, &tree));
        }
    }

    /// Validated readings: the measured wheel angles, for the estimated tree.
    pub fn sensors(&mut self, s: &Sensors) {
        self.wheel_rad = s.wheel_angle_rad;
    }

    /// The motor driver's output: its safe-state latches and releases.
    pub fn motors(&mut self, m: &HwMotors, stamp_ns: u64, out: &mut Vec<Message>) {
        if let Some(l) = self.events.motors(m, Time::from_ns(stamp_ns)) {
            out.push(Message::new(LOG, &l));
        }
    }

    /// The controller's command: its degraded and holding spells.
    pub fn wheel_cmd(&mut self, c: &WheelCmd, stamp_ns: u64, out: &mut Vec<Message>) {
        if let Some(l) = self.events.wheel_cmd(c, Time::from_ns(stamp_ns)) {
            out.push(Message::new(LOG, &l));
        }
    }
}

/// A launcher log entry as a message of [`LOG`] (no [`View`] needed: the log is written even
/// when the scene cannot be drawn).
pub fn log_entry(e: &LogEntry, stamp_ns: u64) -> Message {
    Message::new(LOG, &events::entry(e, Time::from_ns(stamp_ns)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Every message carries the top-level fields its channel's schema requires.
    #[test]
    fn each_message_has_the_fields_its_channels_schema_requires() {
        let cfg = LaunchConfig::default();
        let mut view = View::new(&cfg).unwrap();
        let mut out = Vec::new();
        view.scene(0, &mut out);
        let truth = SimTruth {
            orientation: [1.0, 0.0, 0.0, 0.0],
            contact_mask: 0b111111,
            normal_n: [20.0; WHEELS],
            end: shm_types::RunEnd::Finished,
            ..SimTruth::default()
        };
        view.truth(&truth, 0, &mut out);
        view.state(&State::default(), 0, &mut out);
        view.motors(&HwMotors::default(), 0, &mut out);
        let entry = LogEntry::new(Default::default(), shm_types::LogLevel::Info, "run", "ok");
        out.push(log_entry(&entry, 0));
        let topics: Vec<_> = out.iter().map(|m| m.channel).collect();
        for c in CHANNELS {
            assert!(
                topics.contains(&c.topic),
                "no message on {}: {topics:?}",
                c.topic
            );
        }
        for m in &out {
            let c = CHANNELS.iter().find(|c| c.topic == m.channel).unwrap();
            let schema: Value = serde_json::from_str(c.schema).unwrap();
            let doc: Value = serde_json::from_slice(&m.json).unwrap();
            for key in schema["required"].as_array().unwrap() {
                let key = key.as_str().unwrap();
                assert!(doc.get(key).is_some(), "{}: no `{key}`", m.channel);
            }
        }
    }
}
