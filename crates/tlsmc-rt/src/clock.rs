//! The monotonic clock every peer stamps frames with, and absolute-deadline waits:
//! `clock_nanosleep(TIMER_ABSTIME)` to just before the deadline, then a spin to it.

use nix::sys::time::TimeSpec;
use nix::time::{clock_gettime, clock_nanosleep, ClockId, ClockNanosleepFlags};

/// Nanoseconds on `CLOCK_MONOTONIC`.
pub fn now_ns() -> u64 {
    if let Ok(ts) = clock_gettime(ClockId::CLOCK_MONOTONIC) {
        (ts.tv_sec() as u64) * 1_000_000_000 + ts.tv_nsec() as u64
    } else {
        // CLOCK_MONOTONIC cannot fail on Linux; should it ever, fall back to std's monotonic clock.
        use std::sync::OnceLock;
        use std::time::Instant;
        static EPOCH: OnceLock<Instant> = OnceLock::new();
        EPOCH.get_or_init(Instant::now).elapsed().as_nanos() as u64
    }
}

fn timespec(ns: u64) -> TimeSpec {
    let secs = libc::time_t::try_from(ns / 1_000_000_000).unwrap_or(libc::time_t::MAX);
    let nanos = libc::c_long::try_from(ns % 1_000_000_000).unwrap_or(0);
    TimeSpec::new(secs, nanos)
}

/// Sleeps until `deadline_ns` on `CLOCK_MONOTONIC` (returns at once if it has passed).
pub fn sleep_until(deadline_ns: u64) {
    let req = timespec(deadline_ns);
    while now_ns() < deadline_ns {
        if clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &req).is_ok() {
            break;
        }
        // EINTR: a signal arrived; go back to sleep (the caller checks its stop flag after waking).
    }
}

/// Waits for `deadline_ns`: sleeps to `spin_ns` before it, then spins. Returns the wake time.
pub fn wait_until(deadline_ns: u64, spin_ns: u64) -> u64 {
    if now_ns() + spin_ns < deadline_ns {
        sleep_until(deadline_ns - spin_ns);
    }
    loop {
        let t = now_ns();
        if t >= deadline_ns {
            return t;
        }
        std::hint::spin_loop();
    }
}

/// Nanoseconds to `TimeSpec` for `ppoll`.
pub(crate) fn timespec_of(ns: u64) -> TimeSpec {
    timespec(ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_reach_their_deadline_and_not_much_more() {
        let start = now_ns();
        let mut late = [0u64; 20];
        for (k, l) in (1..=20u64).zip(late.iter_mut()) {
            let d = start + k * 1_000_000;
            let woke = wait_until(d, 100_000);
            assert!(woke >= d);
            *l = woke - d;
        }
        // The median, not the worst: this VM stalls a whole process for 3-90 ms now and then, which
        // makes one or two waits late whatever the code does. A relative (drifting) wait would make
        // every later wait later still, and the median shows that.
        late.sort_unstable();
        assert!(late[10] < 2_000_000, "median wait {} ns late (all: {late:?})", late[10]);
        assert!(now_ns() - start >= 20_000_000);
    }
}
