//! A wake-up for iceoryx2 events through a Linux futex in the event's shared memory.
//!
//! iceoryx2's default inter-process event sends a datagram over a unix socket per wake-up; its
//! semaphore event polls when given a timeout. A futex word is a counter of pending wake-ups: the
//! notifier increments it and, if the listener is asleep, wakes it; the listener sleeps in the
//! kernel until the word is non-zero or its timeout passes. One hop of the stack: 9.4 µs, against
//! 12.6 µs through the socket (`examples/pingpong`, docs/PERFORMANCE.md). A listener that is
//! not asleep costs its notifiers no system call.

use core::fmt::Debug;
use core::marker::PhantomData;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicU32, Ordering};
use core::time::Duration;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_cal::dynamic_storage::DynamicStorage;
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    FileName, ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError, Path,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};
use std::time::Instant;

/// The futex word, in the event's shared memory: wake-ups not yet taken by the listener, and
/// whether the listener is (about to be) asleep on it.
#[derive(Debug)]
#[repr(C)]
pub struct FutexMgmt {
    pending: AtomicU32,
    asleep: AtomicU32,
}

// SAFETY: plain atomic integers, valid at any address in any process.
unsafe impl ZeroCopySend for FutexMgmt {}

/// `futex(2)` on a word shared between processes (not `FUTEX_PRIVATE_FLAG`).
fn futex(
    word: &AtomicU32,
    op: libc::c_int,
    val: u32,
    timeout: Option<&libc::timespec>,
) -> libc::c_long {
    let t = timeout.map_or(core::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `word` is a live, aligned u32; the kernel only reads it (WAIT) or the wait queue
    // keyed by its address (WAKE); `t` is null or a valid relative timeout.
    unsafe { libc::syscall(libc::SYS_futex, word.as_ptr(), op, val, t, 0usize, 0u32) }
}

/// Either end of an event's futex word: the notifier's handle (increments the word and wakes
/// the listener) and the listener's waiter (sleeps in the kernel until the word is non-zero).
#[derive(Debug)]
pub struct FutexEnd<E, S> {
    mgmt: NonNull<FutexMgmt>,
    _data: PhantomData<fn() -> (E, S)>,
}

// SAFETY: the pointer is into the event's shared memory, which the owning `EventImpl` keeps
// mapped for the whole life of the end holding it; all access is atomic.
unsafe impl<E, S> Send for FutexEnd<E, S> {}
// SAFETY: as for Send.
unsafe impl<E, S> Sync for FutexEnd<E, S> {}

impl<E, S> Abandonable for FutexEnd<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> HandlerInterface<E, FutexMgmt, S>
    for FutexEnd<E, S>
{
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexMgmt,
    ) -> Result<Self, NotifierOpenError> {
        Ok(Self::at(mgmt))
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        let m = self.mgmt();
        // Sequentially consistent with the listener's `asleep` store and `pending` load: either
        // it sees this increment before it sleeps, or this load sees it asleep.
        m.pending.fetch_add(1, Ordering::SeqCst);
        if m.asleep.load(Ordering::SeqCst) != 0 && futex(&m.pending, libc::FUTEX_WAKE, 1, None) < 0
        {
            return Err(NotifierNotifyError::InternalFailure);
        }
        Ok(())
    }
}

impl<E, S> FutexEnd<E, S> {
    fn at(mgmt: &FutexMgmt) -> Self {
        Self {
            mgmt: NonNull::from(mgmt),
            _data: PhantomData,
        }
    }

    fn mgmt(&self) -> &FutexMgmt {
        // SAFETY: see the Send impl: the words outlive this end.
        unsafe { self.mgmt.as_ref() }
    }

    /// Takes every pending wake-up; whether there was one.
    fn take(&self) -> bool {
        self.mgmt().pending.swap(0, Ordering::Acquire) > 0
    }

    /// Sleeps until a wake-up is pending (true) or `deadline` passes (false; `None`: no
    /// deadline).
    fn sleep_until(&self, deadline: Option<Instant>) -> Result<bool, ListenerWaitError> {
        loop {
            if self.take() {
                return Ok(true);
            }
            let left = match deadline {
                None => None,
                Some(d) => {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Ok(false);
                    }
                    Some(libc::timespec {
                        tv_sec: left.as_secs() as libc::time_t,
                        tv_nsec: left.subsec_nanos() as libc::c_long,
                    })
                }
            };
            let m = self.mgmt();
            m.asleep.store(1, Ordering::SeqCst);
            let slept = if m.pending.load(Ordering::SeqCst) == 0 {
                futex(&m.pending, libc::FUTEX_WAIT, 0, left.as_ref())
            } else {
                0
            };
            m.asleep.store(0, Ordering::Relaxed);
            if slept < 0 {
                match std::io::Error::last_os_error().raw_os_error() {
                    // The word was already non-zero, or the timeout passed: look again.
                    Some(libc::EAGAIN | libc::ETIMEDOUT) => {}
                    Some(libc::EINTR) => return Err(ListenerWaitError::InterruptSignal),
                    _ => return Err(ListenerWaitError::InternalFailure),
                }
            }
        }
    }
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> WaiterInterface<E, FutexMgmt, S>
    for FutexEnd<E, S>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let mgmt = mgmt.write(FutexMgmt {
            pending: AtomicU32::new(0),
            asleep: AtomicU32::new(0),
        });
        Ok(Self::at(mgmt))
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.take();
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.sleep_until(Some(Instant::now() + timeout)).map(|_| ())
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.sleep_until(None).map(|_| ())
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        self.take();
        Ok(())
    }
}

/// The event concept the stack's service variant uses.
pub type FutexEvent<E, S> = EventImpl<E, FutexMgmt, S, FutexEnd<E, S>, FutexEnd<E, S>>;

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::SemanticString;
    use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
    use iceoryx2_cal::dynamic_storage::posix_shared_memory::Storage;

    type S = Storage<State<RelocatableCountingBitSet, FutexMgmt>>;
    type Waiter = FutexEnd<RelocatableCountingBitSet, S>;
    type Handle = FutexEnd<RelocatableCountingBitSet, S>;

    fn pair(mgmt: &mut MaybeUninit<FutexMgmt>) -> (Waiter, Handle) {
        pair_named(mgmt, b"futex_test")
    }

    fn pair_named(mgmt: &mut MaybeUninit<FutexMgmt>, name: &[u8]) -> (Waiter, Handle) {
        let name = FileName::new(name).unwrap();
        let config = Configuration {
            suffix: FileName::new(b".e").unwrap(),
            prefix: FileName::new(b"t_").unwrap(),
            path_hint: Path::new(b"/tmp").unwrap(),
        };
        let waiter = <Waiter as WaiterInterface<_, _, S>>::create(&name, &config, mgmt).unwrap();
        // SAFETY: `create` initialised it.
        let handle = <Handle as HandlerInterface<_, _, S>>::open(&name, &config, unsafe {
            mgmt.assume_init_ref()
        })
        .unwrap();
        (waiter, handle)
    }

    #[test]
    fn a_notification_wakes_a_sleeping_listener_and_is_taken_once() {
        let mut mgmt = MaybeUninit::uninit();
        let (waiter, handle) = pair(&mut mgmt);
        let far = Some(Instant::now() + Duration::from_secs(60));
        std::thread::scope(|s| {
            let sleeper = s.spawn(|| waiter.sleep_until(far).unwrap());
            std::thread::sleep(Duration::from_millis(20));
            handle.notify().unwrap();
            assert!(
                sleeper.join().unwrap(),
                "woken by the notification, not the deadline"
            );
        });
        // Taken: the next wait runs to its deadline.
        assert!(!waiter.sleep_until(Some(Instant::now())).unwrap());
    }

    #[test]
    fn listeners_ping_ponging_through_two_events_lose_no_wake_up() {
        // Ping-pong through two events: a lost wake-up would leave one side waiting for its
        // 10 s deadline, which `sleep_until` reports as `false`.
        let (mut m1, mut m2) = (MaybeUninit::uninit(), MaybeUninit::uninit());
        let (w1, h1) = pair_named(&mut m1, b"futex_ping");
        let (w2, h2) = pair_named(&mut m2, b"futex_pong");
        const ROUNDS: usize = 20_000;
        let deadline = || Some(Instant::now() + Duration::from_secs(10));
        std::thread::scope(|s| {
            s.spawn(|| {
                for _ in 0..ROUNDS {
                    assert!(w1.sleep_until(deadline()).unwrap(), "ping lost");
                    h2.notify().unwrap();
                }
            });
            for _ in 0..ROUNDS {
                h1.notify().unwrap();
                assert!(w2.sleep_until(deadline()).unwrap(), "pong lost");
            }
        });
    }

    #[test]
    fn notifications_before_the_wait_count_and_a_timeout_reports_none() {
        let mut mgmt = MaybeUninit::uninit();
        let (waiter, handle) = pair(&mut mgmt);
        handle.notify().unwrap();
        handle.notify().unwrap();
        let soon = Some(Instant::now() + Duration::from_millis(5));
        assert!(waiter.sleep_until(soon).unwrap());
        let soon = Some(Instant::now() + Duration::from_millis(5));
        assert!(!waiter.sleep_until(soon).unwrap());
    }
}
