//! The latency mode of a service loop: poll for a while before blocking,
//! with a window that adapts to how long the loop actually sits idle.
//!
//! Why adapt: a poll catches a message in about a microsecond, a blocking
//! wake-up costs tens, but a poll only pays off when the next message comes
//! within the window. At 100 alerts/s the gaps are ~10 ms and a 500 µs
//! window catches one alert in twenty while it burns the CPU for nothing; at
//! 5 000/s it catches nearly all. The rule is the one of Linux's haltpoll
//! cpuidle governor (`drivers/cpuidle/governors/haltpoll.c`): after an idle
//! spell longer than the window but within the budget, double the window
//! (from an eighth of the budget); after one longer than the budget, halve
//! it (to nothing below that eighth).
//!
//! Why yield: on a 2-core machine the peer the loop waits for, or the one it
//! just woke, may have to run on the poller's CPU (the kernel of these VMs
//! packs wake-ups onto the waker's vCPU, `sched_vcpu_pack`). A poll that
//! only spins keeps it off that CPU for the whole window: in `fortune bench
//! alerts` at 100/s, a 500 µs spin after each decision held the injector
//! back 550 µs (median return hop; perf sched showed it queued behind the
//! spinning adjuster while the other CPU idled). Each poll here calls
//! `sched_yield`, so any runnable task goes first.

use std::time::{Duration, Instant};

/// Let the calling thread run only on a CPU that has nothing else to run
/// (Linux `SCHED_IDLE`): for speculative work beside a latency-bound loop
/// (the adjuster's backlog prefetch), which must not take a CPU from the
/// loop's peers on a 2-core machine.
pub fn only_when_idle() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: a system call on the calling thread (pid 0) with a valid
    // parameter block that outlives it.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// An adaptive poll window, at most `budget` long. `budget` zero: never
/// poll.
#[derive(Clone, Debug)]
pub struct Spin {
    budget: Duration,
    window: Duration,
    /// Polls that saw a message, polls that gave up.
    pub hits: u64,
    pub misses: u64,
}

impl Spin {
    pub fn new(budget: Duration) -> Self {
        Self {
            budget,
            window: Duration::ZERO,
            hits: 0,
            misses: 0,
        }
    }

    /// The window the next poll uses.
    pub fn window(&self) -> Duration {
        self.window
    }

    fn grow_start(&self) -> Duration {
        self.budget / 8
    }

    /// Poll `ready` (yielding the CPU between looks) for the current
    /// window; whether it became true.
    pub fn poll(&mut self, ready: impl Fn() -> bool) -> bool {
        if self.window.is_zero() {
            return ready();
        }
        let until = Instant::now() + self.window;
        loop {
            if ready() {
                self.hits += 1;
                return true;
            }
            if Instant::now() >= until {
                self.misses += 1;
                return false;
            }
            std::thread::yield_now();
        }
    }

    /// The loop was idle for `idle` (from the end of its work to the next
    /// wake, the poll included): adapt the window.
    pub fn idle(&mut self, idle: Duration) {
        if idle <= self.window {
            return;
        }
        if idle <= self.budget {
            self.window = (self.window * 2).max(self.grow_start()).min(self.budget);
        } else {
            self.window /= 2;
            if self.window < self.grow_start() {
                self.window = Duration::ZERO;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    const US: Duration = Duration::from_micros(1);

    #[test]
    fn short_gaps_grow_the_window_to_the_budget_and_no_further() {
        let mut s = Spin::new(500 * US);
        assert_eq!(s.window(), Duration::ZERO);
        s.idle(100 * US);
        assert_eq!(s.window(), 62500 * Duration::from_nanos(1));
        for _ in 0..10 {
            s.idle(499 * US);
        }
        assert_eq!(s.window(), 500 * US);
        // A gap the window covers changes nothing.
        s.idle(200 * US);
        assert_eq!(s.window(), 500 * US);
        // Doubling from an eighth overshoots a budget that is not 2^k
        // eighths: capped.
        let ns = Duration::from_nanos;
        let mut s = Spin::new(ns(1001));
        for _ in 0..6 {
            s.idle(ns(1001));
            assert!(s.window() <= ns(1001));
        }
        assert_eq!(s.window(), ns(1001));
    }

    #[test]
    fn long_gaps_shrink_the_window_to_nothing() {
        let mut s = Spin::new(500 * US);
        for _ in 0..5 {
            s.idle(300 * US);
        }
        assert_eq!(s.window(), 500 * US);
        s.idle(10_000 * US);
        assert_eq!(s.window(), 250 * US);
        s.idle(10_000 * US);
        s.idle(10_000 * US);
        assert_eq!(s.window(), 62500 * Duration::from_nanos(1));
        s.idle(10_000 * US);
        assert_eq!(s.window(), Duration::ZERO);
    }

    #[test]
    fn no_budget_never_polls() {
        let mut s = Spin::new(Duration::ZERO);
        for gap in [0, 1, 50, 10_000] {
            s.idle(gap * US);
            assert_eq!(s.window(), Duration::ZERO);
        }
        let looks = Cell::new(0);
        assert!(!s.poll(|| {
            looks.set(looks.get() + 1);
            false
        }));
        assert_eq!(looks.get(), 1, "a zero window looks once");
    }

    #[test]
    fn a_poll_returns_when_ready_and_counts() {
        let mut s = Spin::new(Duration::from_secs(10));
        s.idle(Duration::from_secs(1));
        assert!(s.window() >= Duration::from_secs(1));
        let looks = Cell::new(0);
        // Ready on the third look: returns long before the 1 s window.
        assert!(s.poll(|| {
            looks.set(looks.get() + 1);
            looks.get() == 3
        }));
        assert_eq!((s.hits, s.misses, looks.get()), (1, 0, 3));
        let mut s = Spin::new(200 * US);
        s.idle(100 * US);
        assert!(!s.poll(|| false));
        assert_eq!((s.hits, s.misses), (0, 1));
    }

    #[test]
    fn only_when_idle_sets_the_calling_thread_alone() {
        let policy = || unsafe { libc::sched_getscheduler(0) };
        let before = policy();
        let inside = std::thread::spawn(move || {
            super::only_when_idle().expect("SCHED_IDLE");
            policy()
        })
        .join()
        .expect("thread");
        assert_eq!(inside, libc::SCHED_IDLE);
        assert_eq!(policy(), before, "the caller's own policy is unchanged");
    }
}
