//! The wake-up path of [`crate::Ipc`]: an iceoryx2 event trigger on a
//! futex word in the listener's shared segment, and a wait on every
//! listener of a loop at once with `futex_waitv(2)`.
//!
//! Why not iceoryx2's own `ipc` event: it sends one Unix datagram per
//! notify and per listener, and a WaitSet then needs `epoll_wait`, an
//! `fcntl` and a `recvfrom` to wake and drain, four syscalls a hop against
//! a socket's two (`strace -c` of `fortune-bench-ipc`), and the wake-up
//! does not carry the scheduler's sync hint, so the woken peer lands on
//! the other CPU: 36 µs against a socket's 2.6 µs unpinned (issue 14). Its
//! semaphore event has no file descriptor and its timed wait polls
//! (yield, then sleep), so neither a WaitSet nor a sleeping wait can use it.
//!
//! Here a notify is one atomic increment, plus one `FUTEX_WAKE` only when
//! the listener's process sleeps (it raises a flag first); a wait is one
//! `futex_waitv` over every attached listener's word, so a loop that
//! serves eight topics still sleeps in one syscall. Nothing spins.
//!
//! Lost wake-ups: a loop clears a topic's events before draining it, and
//! clearing records the word's value as seen; the wait sleeps only while
//! every word still holds its seen value (the kernel compares atomically),
//! so a notify after the clear either changed a word (no sleep) or found
//! the flag raised (a wake). Both sides use sequentially consistent
//! operations, so one of the two is always seen.

use crate::{IpcError, Wake};
use iceoryx2::prelude::{SemanticString, ZeroCopySend};
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path;
use iceoryx2_cal::dynamic_storage::DynamicStorage;
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};
use std::cell::RefCell;
use std::collections::HashMap;
use std::marker::PhantomData;
use std::mem::MaybeUninit;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, Ordering::SeqCst};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Written last when a listener is made: a notifier that opens a segment
/// before this is there retries (iceoryx2's "not yet finalized").
const READY: u32 = 0x4654_5831;

/// `futex_waitv(2)` takes at most 128 words; a loop attaches at most a
/// dozen topics.
pub const MAX_WORDS: usize = 128;

/// Longest sleep between two looks at the termination flag.
const TERMINATION_POLL: Duration = Duration::from_millis(50);

/// The trigger's part of a listener's shared segment.
#[derive(Debug)]
#[repr(C)]
pub struct FutexMgmt {
    /// Bumped by every notify; the futex word.
    seq: AtomicU32,
    /// Non-zero while the listener's process sleeps on `seq`.
    sleeping: AtomicU32,
    ready: AtomicU32,
}

// SAFETY: plain atomics, no pointers; valid at any address in any process.
unsafe impl ZeroCopySend for FutexMgmt {}

/// Where iceoryx2 keeps a listener's state (the `ipc` choice).
type Segment = iceoryx2_cal::dynamic_storage::posix_shared_memory::Storage<
    State<RelocatableCountingBitSet, FutexMgmt>,
>;

/// The event concept of [`crate::Ipc`].
pub type FutexEvent = EventImpl<
    RelocatableCountingBitSet,
    FutexMgmt,
    Segment,
    FutexNotify<RelocatableCountingBitSet, Segment>,
    FutexListen<RelocatableCountingBitSet, Segment>,
>;

/// A listener's word as this process sees it.
#[derive(Debug)]
struct Word {
    mgmt: NonNull<FutexMgmt>,
    /// `seq` when this process last cleared or drained the listener.
    seen: AtomicU32,
}

// SAFETY: `mgmt` points into a shared segment that outlives every holder
// (see `FutexListen`); all access is atomic.
unsafe impl Send for Word {}
unsafe impl Sync for Word {}

impl Word {
    fn mgmt(&self) -> &FutexMgmt {
        // SAFETY: see the `Send` impl.
        unsafe { self.mgmt.as_ref() }
    }

    fn mark_seen(&self) {
        self.seen.store(self.mgmt().seq.load(SeqCst), SeqCst);
    }
}

/// Listeners made in this process, by their event concept's name, until a
/// [`Waiter`] attaches them (the port hides its trigger).
fn words() -> &'static Mutex<HashMap<Vec<u8>, Arc<Word>>> {
    static WORDS: std::sync::OnceLock<Mutex<HashMap<Vec<u8>, Arc<Word>>>> =
        std::sync::OnceLock::new();
    WORDS.get_or_init(Default::default)
}

fn futex_wake(word: &AtomicU32) {
    // SAFETY: a valid aligned u32 in a shared mapping; FUTEX_WAKE without
    // the private flag, since the waiter is another process.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAKE,
            i32::MAX,
            std::ptr::null::<libc::timespec>(),
            std::ptr::null::<u32>(),
            0u32,
        );
    }
}

/// Sleep while every word holds its expected value, at most until
/// `deadline` (CLOCK_MONOTONIC). `Ok(true)`: woken or a word differs;
/// `Ok(false)`: timed out.
fn futex_waitv(words: &[(&AtomicU32, u32)], deadline: &libc::timespec) -> Result<bool, i32> {
    #[repr(C)]
    struct FutexWaitv {
        val: u64,
        uaddr: u64,
        flags: u32,
        reserved: u32,
    }
    const FUTEX2_SIZE_U32: u32 = 2;
    // One word (a loop with one topic, the benchmark's echo): FUTEX_WAIT,
    // the kernel's shortest sleeping path.
    let r = if let [(w, val)] = words {
        // SAFETY: a valid aligned u32 in a shared mapping; absolute
        // CLOCK_MONOTONIC deadline (FUTEX_WAIT_BITSET).
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                w.as_ptr(),
                libc::FUTEX_WAIT_BITSET,
                *val,
                deadline as *const libc::timespec,
                std::ptr::null::<u32>(),
                libc::FUTEX_BITSET_MATCH_ANY,
            )
        }
    } else {
        let mut v = [const {
            FutexWaitv {
                val: 0,
                uaddr: 0,
                flags: 0,
                reserved: 0,
            }
        }; MAX_WORDS];
        for (slot, (w, val)) in v.iter_mut().zip(words) {
            *slot = FutexWaitv {
                val: *val as u64,
                uaddr: w.as_ptr() as u64,
                flags: FUTEX2_SIZE_U32,
                reserved: 0,
            };
        }
        // SAFETY: `v` holds `words.len()` valid `futex_waitv` entries
        // (Linux ≥ 5.16) whose addresses stay mapped for the call; the
        // deadline is absolute.
        unsafe {
            libc::syscall(
                libc::SYS_futex_waitv,
                v.as_ptr(),
                words.len().min(MAX_WORDS) as u32,
                0u32,
                deadline as *const libc::timespec,
                libc::CLOCK_MONOTONIC,
            )
        }
    };
    if r >= 0 {
        return Ok(true);
    }
    match std::io::Error::last_os_error().raw_os_error().unwrap_or(0) {
        libc::EAGAIN => Ok(true),
        libc::ETIMEDOUT => Ok(false),
        e => Err(e),
    }
}

fn deadline_after(timeout: Duration) -> libc::timespec {
    let now = crate::now_ns();
    let t = now.saturating_add(timeout.as_nanos().min(u64::MAX as u128) as u64);
    libc::timespec {
        tv_sec: (t / 1_000_000_000) as libc::time_t,
        tv_nsec: (t % 1_000_000_000) as libc::c_long,
    }
}

/// The notifier's side of one listener.
#[derive(Debug)]
pub struct FutexNotify<E, S> {
    mgmt: NonNull<FutexMgmt>,
    _p: PhantomData<(E, S)>,
}

// SAFETY: the pointer is into the segment the notifier's storage keeps
// mapped for as long as this handle lives; access is atomic.
unsafe impl<E, S> Send for FutexNotify<E, S> {}
unsafe impl<E, S> Sync for FutexNotify<E, S> {}

impl<E, S> Abandonable for FutexNotify<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> HandlerInterface<E, FutexMgmt, S>
    for FutexNotify<E, S>
{
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexMgmt,
    ) -> Result<Self, NotifierOpenError> {
        if mgmt.ready.load(SeqCst) != READY {
            return Err(NotifierOpenError::InitializationNotYetFinalized);
        }
        Ok(Self {
            mgmt: NonNull::from(mgmt),
            _p: PhantomData,
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        // SAFETY: see the `Send` impl.
        let m = unsafe { self.mgmt.as_ref() };
        m.seq.fetch_add(1, SeqCst);
        if m.sleeping.load(SeqCst) != 0 {
            futex_wake(&m.seq);
        }
        Ok(())
    }
}

/// The listener's side: its word, also known to [`words`] until attached.
#[derive(Debug)]
pub struct FutexListen<E, S> {
    word: Arc<Word>,
    key: Vec<u8>,
    _p: PhantomData<(E, S)>,
}

impl<E, S> Abandonable for FutexListen<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E, S> Drop for FutexListen<E, S> {
    fn drop(&mut self) {
        if let Ok(mut w) = words().lock() {
            w.remove(&self.key);
        }
    }
}

impl<E, S> FutexListen<E, S> {
    fn wait_for(&self, timeout: Option<Duration>) -> Result<(), ListenerWaitError> {
        let m = self.word.mgmt();
        let seen = self.word.seen.load(SeqCst);
        let deadline = deadline_after(timeout.unwrap_or(Duration::from_secs(365 * 86_400)));
        m.sleeping.store(1, SeqCst);
        let r = futex_waitv(&[(&m.seq, seen)], &deadline);
        m.sleeping.store(0, SeqCst);
        self.word.mark_seen();
        match r {
            Ok(_) => Ok(()),
            Err(libc::EINTR) => Err(ListenerWaitError::InterruptSignal),
            Err(_) => Err(ListenerWaitError::InternalFailure),
        }
    }
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> WaiterInterface<E, FutexMgmt, S>
    for FutexListen<E, S>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // Nothing outside the segment iceoryx2 removes itself.
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let m = mgmt.write(FutexMgmt {
            seq: AtomicU32::new(0),
            sleeping: AtomicU32::new(0),
            ready: AtomicU32::new(0),
        });
        m.ready.store(READY, SeqCst);
        let word = Arc::new(Word {
            mgmt: NonNull::from(&*m),
            seen: AtomicU32::new(0),
        });
        let key = name.as_bytes().to_vec();
        words()
            .lock()
            .map_err(|_| ListenerCreateError::InternalFailure)?
            .insert(key.clone(), word.clone());
        Ok(Self {
            word,
            key,
            _p: PhantomData,
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.word.mark_seen();
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.wait_for(Some(timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.wait_for(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        self.word.mark_seen();
        Ok(())
    }
}

/// Waits on the listeners attached to it, all at once (the WaitSet of
/// [`crate::Ipc`]).
#[derive(Debug, Default)]
pub struct Waiter {
    attached: RefCell<Vec<(u64, Arc<Word>)>>,
    next: std::cell::Cell<u64>,
}

/// Keeps a listener attached to a [`Waiter`]; detaches it when dropped.
/// Borrows the listener, so its segment stays mapped while attached.
pub struct Guard<'w, 'l> {
    waiter: &'w Waiter,
    id: u64,
    _listener: PhantomData<&'l ()>,
}

impl Drop for Guard<'_, '_> {
    fn drop(&mut self) {
        self.waiter
            .attached
            .borrow_mut()
            .retain(|(id, _)| *id != self.id);
    }
}

impl Waiter {
    /// Attach the listener whose event concept is named `name`.
    pub(crate) fn attach<'w, 'l>(&'w self, name: &[u8]) -> Result<Guard<'w, 'l>, IpcError> {
        let word = words()
            .lock()
            .map_err(|_| IpcError::new("waitset", "attach", "poisoned"))?
            .get(name)
            .cloned()
            .ok_or_else(|| {
                IpcError::new("waitset", "attach", "listener not made by this process")
            })?;
        if self.attached.borrow().len() >= MAX_WORDS {
            return Err(IpcError::new(
                "waitset",
                "attach",
                "more than 128 listeners",
            ));
        }
        let id = self.next.get();
        self.next.set(id + 1);
        self.attached.borrow_mut().push((id, word));
        Ok(Guard {
            waiter: self,
            id,
            _listener: PhantomData,
        })
    }

    /// Sleep until an attached listener is notified after it was last
    /// cleared, `timeout` passes, or a termination signal arrives.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, IpcError> {
        if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            return Ok(Wake::Terminate);
        }
        let attached = self.attached.borrow();
        let mut expect = Vec::with_capacity(attached.len());
        for (_, w) in attached.iter() {
            let m = w.mgmt();
            let seen = w.seen.load(SeqCst);
            if m.seq.load(SeqCst) != seen {
                return Ok(Wake::Activity);
            }
            expect.push((&m.seq, seen));
        }
        if expect.is_empty() {
            std::thread::sleep(timeout);
            return Ok(Wake::Timeout);
        }
        // iceoryx2 installs its termination handler with SA_RESTART, which
        // restarts the wait instead of failing it: sleep in slices and
        // look at the flag between them.
        let end = crate::now_ns().saturating_add(timeout.as_nanos().min(u64::MAX as u128) as u64);
        for (_, w) in attached.iter() {
            w.mgmt().sleeping.store(1, SeqCst);
        }
        let r = loop {
            let left = end.saturating_sub(crate::now_ns());
            let slice = Duration::from_nanos(left).min(TERMINATION_POLL);
            match futex_waitv(&expect, &deadline_after(slice)) {
                Ok(false) if left > slice.as_nanos() as u64 => {
                    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
                        break Err(libc::EINTR);
                    }
                }
                r => break r,
            }
        };
        for (_, w) in attached.iter() {
            w.mgmt().sleeping.store(0, SeqCst);
        }
        match r {
            Ok(true) => Ok(Wake::Activity),
            Ok(false) => Ok(Wake::Timeout),
            Err(libc::EINTR) => {
                if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
                    Ok(Wake::Terminate)
                } else {
                    Ok(Wake::Timeout)
                }
            }
            Err(e) => Err(IpcError::new(
                "waitset",
                "futex_waitv",
                std::io::Error::from_raw_os_error(e),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::tests::deployment;
    use crate::{AlertMsg, Ipc, Ports, Transport, Wake, role, wait, waitset};
    use std::time::{Duration, Instant};

    #[test]
    fn a_wait_times_out_when_nothing_is_sent_and_wakes_on_a_send() {
        let d = deployment("fx-wake");
        let node = d.node::<Ipc>("rx").unwrap();
        let ports = Ports::new(&node, role::ADJUST);
        let input = ports.alerts_in().unwrap();
        let fleet = ports.fleet_in().unwrap();
        let ws = waitset::<Ipc>().unwrap();
        let _g = [
            Ipc::attach(&ws, fleet.listener()).unwrap(),
            Ipc::attach(&ws, input.listener()).unwrap(),
        ];
        let t = Instant::now();
        assert_eq!(wait(&ws, Duration::from_millis(30)).unwrap(), Wake::Timeout);
        assert!(t.elapsed() >= Duration::from_millis(30));

        // Another node on another thread, as another process would be.
        let dep = d.clone();
        let sender = std::thread::spawn(move || {
            let node = dep.node::<Ipc>("tx").unwrap();
            let ports = Ports::new(&node, role::INJECT);
            let mut out = ports.alerts_out().unwrap();
            std::thread::sleep(Duration::from_millis(50));
            out.send(AlertMsg {
                id: 9,
                ..Default::default()
            })
            .unwrap();
            // Keep the publisher until the sample is read.
            std::thread::sleep(Duration::from_millis(500));
        });
        let mut got = None;
        let t = Instant::now();
        while got.is_none() && t.elapsed() < Duration::from_secs(10) {
            // The sleeping wait must end on the send, long before 10 s.
            if wait(&ws, Duration::from_secs(10)).unwrap() == Wake::Activity {
                input.clear_events();
                fleet.clear_events();
                got = input.receive().unwrap().map(|s| s.id);
            }
        }
        assert_eq!(got, Some(9));
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
        sender.join().unwrap();
    }

    #[test]
    fn a_send_between_clear_and_wait_is_not_lost() {
        let d = deployment("fx-race");
        let node = d.node::<Ipc>("n").unwrap();
        let ports = Ports::new(&node, role::ADJUST);
        let mut out = ports.alerts_out().unwrap();
        let input = ports.alerts_in().unwrap();
        let ws = waitset::<Ipc>().unwrap();
        let _g = Ipc::attach(&ws, input.listener()).unwrap();
        input.clear_events();
        out.send(AlertMsg::default()).unwrap();
        // Not cleared since: the wait returns at once, every time.
        for _ in 0..3 {
            let t = Instant::now();
            assert_eq!(wait(&ws, Duration::from_secs(5)).unwrap(), Wake::Activity);
            assert!(t.elapsed() < Duration::from_secs(1));
        }
        input.clear_events();
        assert!(input.receive().unwrap().is_some());
        assert_eq!(wait(&ws, Duration::from_millis(20)).unwrap(), Wake::Timeout);
    }

    #[test]
    fn a_notify_wakes_a_sleeping_listener_at_once() {
        let d = deployment("fx-sleep");
        let node = d.node::<Ipc>("rx").unwrap();
        let input = Ports::new(&node, role::ADJUST).alerts_in().unwrap();
        let dep = d.clone();
        let sender = std::thread::spawn(move || {
            let node = dep.node::<Ipc>("tx").unwrap();
            let mut out = Ports::new(&node, role::INJECT).alerts_out().unwrap();
            std::thread::sleep(Duration::from_millis(100));
            out.send(AlertMsg::default()).unwrap();
            std::thread::sleep(Duration::from_millis(500));
        });
        // One futex wait with a 30 s deadline: only the notifier's wake
        // can end it early.
        let t = Instant::now();
        input
            .listener()
            .timed_wait(|_| {}, Duration::from_secs(30))
            .unwrap();
        assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
        assert!(input.receive().unwrap().is_some());
        sender.join().unwrap();
    }

    #[test]
    fn a_listener_of_another_service_type_cannot_be_attached() {
        let ws = waitset::<Ipc>().unwrap();
        assert!(ws.inner.attach(b"no-such-listener").is_err());
    }
}
