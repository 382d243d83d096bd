//! Ports: every topic is a publish-subscribe service plus an event service of the same name, both
//! opened here with the same settings, so every process (and a restarted one) agrees on them.
//! Both are of the stack's service variant ([`StackService`]: futex wake-ups).

use crate::degraded::Degraded;
use crate::error::IpcSource;
use crate::heartbeat::{self, BEAT_SLICE};
use crate::service::StackService;
use crate::{RuntimeError, resources::iceoryx_config, signals::terminating};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use shm_types::{Header, Topic};
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// Publishers per service: the live one plus a restarted one beside its dead predecessor.
const MAX_PUBLISHERS: usize = 3;
/// Subscribers per service: the consumers, the recorder, the launcher, and restarted ones.
const MAX_SUBSCRIBERS: usize = 12;
/// Nodes per service.
const MAX_NODES: usize = 24;
/// Largest subscriber buffer (the recorder's): ticks the recorder may lag before losing samples.
pub(crate) const MAX_BUFFER: usize = 1024;
/// Largest event id: the stack only sends the default one (0), and every listener's wake-up
/// scans one counter per id.
const MAX_EVENT_ID: usize = 1;
/// Buffer of control-path subscribers: they want the latest value, not a backlog.
const CONTROL_BUFFER: usize = 4;
/// Samples each publisher keeps for a subscriber that connects late and asks for them
/// ([`Runtime::recording_reader`]): a restarted recorder receives what its predecessor may
/// have read but not yet written. Control-path subscribers ask for none.
pub const HISTORY: usize = 512;

/// A process's connection to the run: its node, service prefix and identity.
pub struct Runtime {
    node: Node<StackService>,
    prefix: String,
    name: String,
    incarnation: u64,
}

impl Debug for Runtime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime")
            .field("prefix", &self.prefix)
            .field("name", &self.name)
            .finish()
    }
}

/// Why [`Input::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// At least one sample is waiting.
    Input,
    /// The timeout passed with nothing new.
    Timeout,
    /// SIGINT/SIGTERM: the loop should end.
    Terminate,
}

/// Payloads that can cross process boundaries.
pub trait Payload: Debug + ZeroCopySend + Copy + 'static {}
impl<T: Debug + ZeroCopySend + Copy + 'static> Payload for T {}

impl Runtime {
    /// Creates this process's node in the run named by `prefix`. Dead nodes of earlier
    /// incarnations are cleaned up by iceoryx2 as services are opened.
    pub fn new(prefix: &str, name: &str) -> Result<Self, RuntimeError> {
        let err = |source: IpcSource| RuntimeError::Node {
            node: name.to_string(),
            source,
        };
        let config = iceoryx_config(prefix).map_err(|e| err(e.into()))?;
        let node_name = NodeName::new(name).map_err(|e| err(e.into()))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<StackService>()
            .map_err(|e| err(e.into()))?;
        // Creating the node opens (the run's first node creates) the prefix's global management
        // segment, which iceoryx2 makes world-writable: every node makes it owner-only again.
        crate::resources::restrict_permissions(prefix).map_err(|e| err(e.into()))?;
        Ok(Self {
            node,
            prefix: prefix.to_string(),
            name: name.to_string(),
            incarnation: crate::incarnation(),
        })
    }

    /// The run's service prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// A header for a sample of `tick`, stamped now.
    pub fn header(&self, tick: u64, origin_ns: u64) -> Header {
        Header {
            tick,
            stamp_ns: crate::monotonic_ns(),
            origin_ns,
            incarnation: self.incarnation,
        }
    }

    fn pubsub<T: Payload>(
        &self,
        topic: &Topic,
    ) -> Result<(String, PubSubFactory<StackService, T, ()>), RuntimeError> {
        let full = shm_types::service_name(&self.prefix, topic);
        let name = ServiceName::new(&full).map_err(|e| RuntimeError::Service {
            service: full.clone(),
            source: e.into(),
            hint: "",
        })?;
        let factory = self
            .pubsub_builder::<T>(&name)
            .open_or_create()
            .map_err(|e| RuntimeError::Service {
                service: full.clone(),
                source: e.into(),
                hint: " (a payload type of another version, or settings that differ, use this name)",
            })?;
        Ok((full, factory))
    }

    /// The factory of `topic`'s service if it exists and opens (with the settings every
    /// process uses); `None` otherwise.
    fn open_existing<T: Payload>(
        &self,
        topic: &Topic,
    ) -> Result<Option<PubSubFactory<StackService, T, ()>>, String> {
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as E;
        let full = shm_types::service_name(&self.prefix, topic);
        let name = ServiceName::new(&full).map_err(|e| format!("{e:?}"))?;
        match self.pubsub_builder::<T>(&name).open() {
            Ok(f) => Ok(Some(f)),
            Err(E::DoesNotExist) => Ok(None),
            Err(e) => Err(format!("{e:?}")),
        }
    }

    /// The builder of a topic's service with the settings every process uses.
    fn pubsub_builder<T: Payload>(
        &self,
        name: &ServiceName,
    ) -> iceoryx2::service::builder::publish_subscribe::Builder<T, (), StackService> {
        self.node
            .service_builder(name)
            .publish_subscribe::<T>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .subscriber_max_buffer_size(MAX_BUFFER)
            .history_size(HISTORY)
            .enable_safe_overflow(true)
    }

    fn event(
        &self,
        full: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<StackService>, RuntimeError>
    {
        let name = ServiceName::new(full).map_err(|e| RuntimeError::Service {
            service: full.to_string(),
            source: e.into(),
            hint: "",
        })?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(MAX_PUBLISHERS + 1)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .event_id_max_value(MAX_EVENT_ID)
            .open_or_create()
            .map_err(|e| RuntimeError::Service {
                service: format!("{full} (event)"),
                source: e.into(),
                hint: "",
            })
    }

    /// A control-path input: small latest-value buffer, woken by the publisher's event.
    pub fn input<T: Payload>(&self, topic: &Topic) -> Result<Input<T>, RuntimeError> {
        self.input_buffered(topic, CONTROL_BUFFER)
    }

    /// An input woken like [`Runtime::input`], with a buffer of `buffer` samples (at most
    /// 1024) for a consumer that must not lose any between two waits.
    pub fn input_buffered<T: Payload>(
        &self,
        topic: &Topic,
        buffer: usize,
    ) -> Result<Input<T>, RuntimeError> {
        self.subscribe(topic, buffer, 0, true)
    }

    /// An input read when its owner chooses, without a wake-up: publishers do not notify it
    /// (the recorder's taps, the launcher's watch). [`Input::wait`] on it is an error.
    pub fn reader<T: Payload>(
        &self,
        topic: &Topic,
        buffer: usize,
    ) -> Result<Input<T>, RuntimeError> {
        self.subscribe(topic, buffer, 0, false)
    }

    /// A [`reader`](Self::reader) that first receives the last [`HISTORY`] samples (at most
    /// `buffer`) each publisher sent before it connected: a restarted recorder's taps.
    pub fn recording_reader<T: Payload>(
        &self,
        topic: &Topic,
        buffer: usize,
    ) -> Result<Input<T>, RuntimeError> {
        self.subscribe(topic, buffer, HISTORY, false)
    }

    fn subscribe<T: Payload>(
        &self,
        topic: &Topic,
        buffer: usize,
        history: usize,
        woken: bool,
    ) -> Result<Input<T>, RuntimeError> {
        let (full, factory) = self.pubsub::<T>(topic)?;
        let port_err = |port, source: IpcSource| RuntimeError::Port {
            port,
            service: full.clone(),
            source,
        };
        let buffer = buffer.min(MAX_BUFFER);
        let degraded = Degraded::default();
        let subscriber = new_subscriber(&factory, &full, buffer, history, &degraded)?;
        let listener = if woken {
            let l = self
                .event(&full)?
                .listener_builder()
                .create()
                .map_err(|e| port_err("listener", e.into()))?;
            Some(l)
        } else {
            None
        };
        Ok(Input {
            service: full,
            factory,
            subscriber,
            retiring: None,
            degraded,
            history,
            listener,
            buffer,
            latest: None,
            spin: Duration::ZERO,
        })
    }

    /// An output: publisher plus notifier.
    pub fn output<T: Payload>(&self, topic: &Topic) -> Result<Output<T>, RuntimeError> {
        let (full, factory) = self.pubsub::<T>(topic)?;
        let port_err = |port, source: IpcSource| RuntimeError::Port {
            port,
            service: full.clone(),
            source,
        };
        let degraded = Degraded::default();
        let publisher = new_publisher(&factory, &full, &degraded)?;
        let notifier = self
            .event(&full)?
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", e.into()))?;
        let publisher = std::rc::Rc::new(std::cell::RefCell::new(publisher));
        let weak = std::rc::Rc::downgrade(&publisher);
        OUTPUTS.with(|o| {
            o.borrow_mut().push(Box::new(move || {
                use iceoryx2::port::update_connections::UpdateConnections;
                let Some(p) = weak.upgrade() else {
                    return false;
                };
                if let Ok(p) = p.try_borrow() {
                    let _ = p.update_connections();
                }
                true
            }))
        });
        Ok(Output {
            service: full,
            factory,
            publisher,
            degraded,
            notifier,
        })
    }

    /// Blocks until every topic has the publishers and subscribers `expected` lists (topic,
    /// publishers, subscribers), so tick 0 is seen by everyone. Polls every 2 ms: start-up only.
    pub fn wait_for_peers(
        &self,
        expected: &[(Topic, usize, usize)],
        timeout: Duration,
    ) -> Result<(), RuntimeError> {
        let start = Instant::now();
        loop {
            let mut missing = Vec::new();
            for (topic, pubs, subs) in expected {
                let ((have_p, have_s), why) = self.counts_or_why(topic)?;
                if have_p < *pubs || have_s < *subs {
                    let why = why.map_or_else(String::new, |w| format!(", does not open: {w}"));
                    missing.push(format!(
                        "{} ({have_p}/{pubs} publishers, {have_s}/{subs} subscribers{why})",
                        shm_types::service_name(&self.prefix, topic)
                    ));
                }
            }
            if missing.is_empty() {
                return Ok(());
            }
            if terminating() || start.elapsed() > timeout {
                return Err(RuntimeError::Timeout {
                    what: format!("peers: {}", missing.join(", ")),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// (publishers, subscribers) currently connected to a topic.
    pub fn counts(&self, topic: &Topic) -> Result<(usize, usize), RuntimeError> {
        Ok(self.counts_or_why(topic)?.0)
    }

    /// (publishers, subscribers) connected to a topic, and why its service cannot be opened if
    /// it exists but does not open (then nobody counts as connected).
    fn counts_or_why(
        &self,
        topic: &Topic,
    ) -> Result<((usize, usize), Option<String>), RuntimeError> {
        use shm_types::*;
        // Only opened, never created: a count must not make a service appear, and creating one
        // this node already holds while another process removes or recreates it trips
        // iceoryx2's registration of services per node. Not there yet: nobody is connected.
        macro_rules! c {
            ($t:ty) => {{
                match self.open_existing::<$t>(topic) {
                    Ok(Some(f)) => {
                        let d = f.dynamic_config();
                        ((d.number_of_publishers(), d.number_of_subscribers()), None)
                    }
                    Ok(None) => ((0, 0), None),
                    Err(why) => ((0, 0), Some(why)),
                }
            }};
        }
        Ok(match topic.name {
            n if n == HW_SENSORS.name => c!(HwSensors),
            n if n == SENSORS.name => c!(Sensors),
            n if n == STATE.name => c!(State),
            n if n == TORQUES.name => c!(Torques),
            n if n == WHEEL_CMD.name => c!(WheelCmd),
            n if n == HW_MOTORS.name => c!(HwMotors),
            n if n == SIM_TRUTH.name => c!(SimTruth),
            n if n == LOG.name => c!(LogEntry),
            other => {
                return Err(RuntimeError::Service {
                    service: other.to_string(),
                    source: "not a topic of this stack".into(),
                    hint: "",
                });
            }
        })
    }
}

/// A subscriber of `factory`'s service with the stack's settings; `degraded` is marked when
/// it loses a connection to a publisher.
fn new_subscriber<T: Payload>(
    factory: &PubSubFactory<StackService, T, ()>,
    service: &str,
    buffer: usize,
    history: usize,
    degraded: &Degraded,
) -> Result<Subscriber<StackService, T, ()>, RuntimeError> {
    factory
        .subscriber_builder()
        .buffer_size(buffer)
        .history_request(history.min(buffer))
        .set_degradation_handler(degraded.handler(service, "subscriber"))
        .create()
        .map_err(|e| RuntimeError::Port {
            port: "subscriber",
            service: service.to_string(),
            source: e.into(),
        })
}

/// A subscribed topic with its wake-up listener (none for a [`Runtime::reader`]). A subscriber
/// that lost a connection to a publisher is replaced by a fresh one, which asks for the same
/// history; the old one is read out first, so what it holds comes before what the new one
/// receives (a reader with history can then receive a sample twice).
pub struct Input<T: Payload> {
    service: String,
    factory: PubSubFactory<StackService, T, ()>,
    subscriber: Subscriber<StackService, T, ()>,
    /// The replaced subscriber, until it is read out.
    retiring: Option<Subscriber<StackService, T, ()>>,
    degraded: Degraded,
    history: usize,
    listener: Option<Listener<StackService>>,
    buffer: usize,
    latest: Option<T>,
    spin: Duration,
}

impl<T: Payload> Debug for Input<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Input")
            .field("service", &self.service)
            .finish()
    }
}

impl<T: Payload> Input<T> {
    /// Full service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Samples the input holds before the oldest unread one is overwritten by a new one: a
    /// reader that receives this many at once may have lost older ones.
    pub fn buffer(&self) -> usize {
        self.buffer
    }

    /// The next sample in arrival order, if any (copied out of shared memory).
    pub fn take(&mut self) -> Result<Option<T>, RuntimeError> {
        self.renew_if_degraded()?;
        let mut got = None;
        if let Some(old) = &self.retiring {
            match old.receive() {
                Ok(Some(s)) => got = Some(*s.payload()),
                // Read out, or broken: the new subscriber takes over.
                Ok(None) | Err(_) => self.retiring = None,
            }
        }
        if got.is_none() {
            got = self
                .subscriber
                .receive()
                .map_err(|e| RuntimeError::Io {
                    op: "receive",
                    service: self.service.clone(),
                    source: e.into(),
                })?
                .map(|s| *s.payload());
        }
        if got.is_some() {
            self.latest = got;
        }
        Ok(got)
    }

    /// Drains the buffer and returns the newest sample ever received (latest-value semantics).
    pub fn latest(&mut self) -> Result<Option<T>, RuntimeError> {
        while self.take()?.is_some() {}
        Ok(self.latest)
    }

    /// Makes [`Input::wait`] check for a sample for up to `spin` before it sleeps on the event:
    /// for a waiter whose core has nothing else to do, when the sample is due soon.
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin;
    }

    /// The newest sample received so far, without receiving.
    pub fn cached(&self) -> Option<T> {
        self.latest
    }

    /// Waits for a sample or the timeout, woken by its event (with [`Input::set_spin`], after
    /// checking for it that long first). Returns at once when a sample is already waiting. Beats
    /// the process's heartbeat ([`crate::heartbeat`]) at least every [`BEAT_SLICE`] while it
    /// waits.
    pub fn wait(&mut self, timeout: Duration) -> Result<Wake, RuntimeError> {
        heartbeat::beat();
        refresh_outputs();
        if terminating() {
            return Ok(Wake::Terminate);
        }
        if self.has_samples()? {
            return Ok(Wake::Input);
        }
        let start = Instant::now();
        if !self.spin.is_zero() {
            let spin = self.spin.min(timeout);
            while start.elapsed() < spin {
                std::hint::spin_loop();
                if self.has_samples()? {
                    return Ok(Wake::Input);
                }
            }
        }
        let Some(listener) = &self.listener else {
            return Err(RuntimeError::Port {
                port: "listener",
                service: self.service.clone(),
                source: "a reader has no wake-up to wait for".into(),
            });
        };
        loop {
            let left = timeout.saturating_sub(start.elapsed());
            let mut woken = false;
            let r = listener.timed_wait(|_| woken = true, left.min(BEAT_SLICE));
            if terminating() {
                return Ok(Wake::Terminate);
            }
            if let Err(e) = r {
                return Err(RuntimeError::Io {
                    op: "wait",
                    service: self.service.clone(),
                    source: e.into(),
                });
            }
            if woken || start.elapsed() >= timeout {
                break;
            }
            heartbeat::beat();
            refresh_outputs();
        }
        // Drain any further wake-ups so the next wait blocks until a new event.
        let _ = listener.try_wait(|_| {});
        Ok(if self.has_samples()? {
            Wake::Input
        } else {
            Wake::Timeout
        })
    }

    /// Receives until a sample satisfies `pred` (returned) or `timeout` passes (None). Every
    /// sample seen updates [`Input::cached`].
    pub fn wait_until(
        &mut self,
        timeout: Duration,
        mut pred: impl FnMut(&T) -> bool,
    ) -> Result<Option<T>, RuntimeError> {
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(v) = self.take()? {
                if pred(&v) {
                    return Ok(Some(v));
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            if self.wait(left)? == Wake::Terminate {
                return Ok(None);
            }
        }
    }

    /// Replaces the subscriber once iceoryx2 reported a lost connection: the new one connects
    /// to every publisher of the service.
    fn renew_if_degraded(&mut self) -> Result<(), RuntimeError> {
        if !self.degraded.take() {
            return Ok(());
        }
        let fresh = new_subscriber(
            &self.factory,
            &self.service,
            self.buffer,
            self.history,
            &self.degraded,
        )?;
        let old = std::mem::replace(&mut self.subscriber, fresh);
        // A subscriber replaced again before it was read out: the older one's rest is lost.
        self.retiring = Some(old);
        Ok(())
    }

    /// Replaces the subscriber before the next receive, as when iceoryx2 reports a lost
    /// connection.
    #[cfg(test)]
    pub(crate) fn renew(&self) {
        self.degraded.mark();
    }

    fn has_samples(&mut self) -> Result<bool, RuntimeError> {
        self.renew_if_degraded()?;
        if self
            .retiring
            .as_ref()
            .is_some_and(|o| o.has_samples().unwrap_or(false))
        {
            return Ok(true);
        }
        self.subscriber.has_samples().map_err(|e| RuntimeError::Io {
            op: "has_samples",
            service: self.service.clone(),
            source: e.into(),
        })
    }
}

/// A publisher of `factory`'s service; `degraded` is marked when it loses a connection to a
/// subscriber.
fn new_publisher<T: Payload>(
    factory: &PubSubFactory<StackService, T, ()>,
    service: &str,
    degraded: &Degraded,
) -> Result<Publisher<StackService, T, ()>, RuntimeError> {
    factory
        .publisher_builder()
        .set_degradation_handler(degraded.handler(service, "publisher"))
        .create()
        .map_err(|e| RuntimeError::Port {
            port: "publisher",
            service: service.to_string(),
            source: e.into(),
        })
}

thread_local! {
    /// This thread's publishers, for [`refresh_outputs`].
    static OUTPUTS: std::cell::RefCell<Vec<Box<dyn Fn() -> bool>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Connects this thread's publishers to subscribers that joined since they last sent, and
/// so delivers them the history they asked for. iceoryx2 does that only when a publisher
/// sends: a recorder that subscribes after the chain's last sample of a run (a restart just
/// before the end) would otherwise receive none of what its predecessor had not yet written.
/// The runtime's waits call it; it costs a counter comparison per publisher when nobody joined.
pub(crate) fn refresh_outputs() {
    OUTPUTS.with(|o| {
        if let Ok(mut list) = o.try_borrow_mut() {
            list.retain(|refresh| refresh());
        }
    });
}

/// A published topic with its notifier. A publisher that lost a connection to a subscriber is
/// replaced by a fresh one before the next sample (its history starts anew).
pub struct Output<T: Payload> {
    service: String,
    factory: PubSubFactory<StackService, T, ()>,
    publisher: std::rc::Rc<std::cell::RefCell<Publisher<StackService, T, ()>>>,
    degraded: Degraded,
    notifier: Notifier<StackService>,
}

impl<T: Payload> Debug for Output<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Output")
            .field("service", &self.service)
            .finish()
    }
}

impl<T: Payload> Output<T> {
    /// Full service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Copies `value` into a loaned shared-memory sample, sends it and wakes the subscribers.
    pub fn publish(&self, value: &T) -> Result<(), RuntimeError> {
        if self.degraded.take() {
            match new_publisher(&self.factory, &self.service, &self.degraded) {
                Ok(fresh) => *self.publisher.borrow_mut() = fresh,
                Err(e) => tracing::warn!("{}: keeping the publisher: {e}", self.service),
            }
        }
        let io = |op, source: IpcSource| RuntimeError::Io {
            op,
            service: self.service.clone(),
            source,
        };
        let sample = self
            .publisher
            .borrow()
            .loan_uninit()
            .map_err(|e| io("loan", e.into()))?;
        sample
            .write_payload(*value)
            .send()
            .map_err(|e| io("send", e.into()))?;
        self.notifier.notify().map_err(|e| io("notify", e.into()))?;
        Ok(())
    }

    /// Subscribers currently connected.
    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{HW_SENSORS, HwSensors};

    fn sample(tick: u64) -> HwSensors {
        HwSensors {
            header: Header {
                tick,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn a_subscriber_that_lost_a_connection_is_replaced_and_nothing_is_lost() {
        let prefix = format!("rt_degr_{}", std::process::id());
        {
            let a = Runtime::new(&prefix, "producer").unwrap();
            let b = Runtime::new(&prefix, "consumer").unwrap();
            let out = a.output::<HwSensors>(&HW_SENSORS).unwrap();
            let mut inp = b.recording_reader::<HwSensors>(&HW_SENSORS, 64).unwrap();
            for t in 0..5 {
                out.publish(&sample(t)).unwrap();
            }
            assert_eq!(inp.take().unwrap().unwrap().header.tick, 0);
            inp.renew();
            for t in 5..8 {
                out.publish(&sample(t)).unwrap();
            }
            let mut got = Vec::new();
            while let Some(s) = inp.take().unwrap() {
                got.push(s.header.tick);
            }
            // The old subscriber is read out first (here it was never cut off).
            assert_eq!(got, [1, 2, 3, 4, 5, 6, 7]);
            // The replacement is a subscriber of the service like any other, and receives the
            // publisher's history with its next sample.
            assert_eq!(out.subscribers(), 1);
            out.publish(&sample(8)).unwrap();
            let mut fresh = Vec::new();
            while let Some(s) = inp.take().unwrap() {
                fresh.push(s.header.tick);
            }
            assert_eq!(fresh, (0..=8).collect::<Vec<u64>>());
        }
        crate::cleanup_run(&prefix);
    }

    #[test]
    fn a_late_recorder_gets_the_history_without_waiting_for_the_next_sample() {
        let prefix = format!("rt_late_{}", std::process::id());
        {
            let a = Runtime::new(&prefix, "producer").unwrap();
            let b = Runtime::new(&prefix, "recorder").unwrap();
            let out = a.output::<HwSensors>(&HW_SENSORS).unwrap();
            for t in 0..5 {
                out.publish(&sample(t)).unwrap();
            }
            // The producer's last sample is out; a recorder subscribes after it.
            let mut inp = b.recording_reader::<HwSensors>(&HW_SENSORS, 64).unwrap();
            assert!(inp.take().unwrap().is_none(), "history before any refresh");
            // The producer only waits (its waits refresh its outputs).
            refresh_outputs();
            let mut got = Vec::new();
            while let Some(s) = inp.take().unwrap() {
                got.push(s.header.tick);
            }
            assert_eq!(got, [0, 1, 2, 3, 4]);
            drop(out);
            // A dropped output leaves the list.
            refresh_outputs();
            OUTPUTS.with(|o| assert!(o.borrow().is_empty()));
        }
        crate::cleanup_run(&prefix);
    }

    #[test]
    fn a_publisher_that_lost_a_connection_is_replaced_and_delivers() {
        let prefix = format!("rt_degp_{}", std::process::id());
        {
            let a = Runtime::new(&prefix, "producer").unwrap();
            let b = Runtime::new(&prefix, "consumer").unwrap();
            let out = a.output::<HwSensors>(&HW_SENSORS).unwrap();
            let mut inp = b.reader::<HwSensors>(&HW_SENSORS, 16).unwrap();
            out.publish(&sample(1)).unwrap();
            out.degraded.mark();
            out.publish(&sample(2)).unwrap();
            out.publish(&sample(3)).unwrap();
            let mut got = Vec::new();
            while let Some(s) = inp.take().unwrap() {
                got.push(s.header.tick);
            }
            assert_eq!(got, [1, 2, 3]);
            assert_eq!(b.counts(&HW_SENSORS).unwrap().0, 1, "one publisher");
        }
        crate::cleanup_run(&prefix);
    }
}
