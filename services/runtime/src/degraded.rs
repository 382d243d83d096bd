//! A port's lost connection, noticed. When a publisher or subscriber cannot connect to a peer
//! (or finds a connection corrupted), iceoryx2 calls the port's degradation handler, goes on
//! without that peer and does not try again until the peer list changes: a recorder's tap
//! would then receive nothing more from a live publisher, silently. The handler here marks the
//! port, so that its owner replaces it with a fresh one (which connects to every peer anew),
//! and says so in the log.

use iceoryx2::port::{DegradationAction, DegradationCause, DegradationInfo};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Whether a port has lost a connection since its owner last asked.
#[derive(Debug, Clone, Default)]
pub(crate) struct Degraded(Arc<AtomicBool>);

impl Degraded {
    /// The handler to give the port's builder: marks this flag and warns once per mark.
    pub(crate) fn handler(
        &self,
        service: &str,
        port: &'static str,
    ) -> impl Fn(DegradationCause, &DegradationInfo) -> DegradationAction + Send + 'static {
        let flag = self.0.clone();
        let service = service.to_string();
        move |cause, info| {
            if !flag.swap(true, Ordering::AcqRel) {
                let what = match cause {
                    DegradationCause::FailedToEstablishConnection => "could not connect to",
                    DegradationCause::ConnectionCorrupted => "found a corrupted connection to",
                };
                let peer = if port == "publisher" {
                    info.receiver_port_id
                } else {
                    info.sender_port_id
                };
                tracing::warn!("{service}: the {port} {what} port {peer:x}: replacing the {port}");
            }
            DegradationAction::Ignore
        }
    }

    /// Whether the port lost a connection since the last call (and clears the mark).
    pub(crate) fn take(&self) -> bool {
        // A plain load first: the control path asks at every sample.
        self.0.load(Ordering::Relaxed) && self.0.swap(false, Ordering::AcqRel)
    }

    /// Marks the port as if iceoryx2 had reported a lost connection.
    #[cfg(test)]
    pub(crate) fn mark(&self) {
        self.0.store(true, Ordering::Release);
    }
}
