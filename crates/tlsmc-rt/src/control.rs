//! The 1 kHz controller loop `tlsmc-rt` runs: the I/O and timing around [`LoopState`] — absolute
//! deadlines phase-locked to the target's state frames, frames stepped as they arrive, a command
//! sent at each deadline, every step's row pushed to the log ring, zero torque on the way out.

use std::sync::atomic::AtomicBool;

use crate::clock::{now_ns, sleep_until, wait_until};
use crate::error::Result;
use crate::log::ROW_MAX;
use crate::loop_state::{AnyLoop, LoopConfig, LoopState, Sent};
use crate::report::{ExitReason, LoopReport};
use crate::ring::Producer;
use crate::rtsys::{alloc_count, stopped};
use crate::transport::{receive, Received, Transport};

/// Runs the loop. `Err` if the configuration is bad or the target sent no valid state within
/// the start-up timeout; zero torque is sent on every way out, that one included.
pub fn run_loop(
    cfg: &LoopConfig,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    log: &mut Producer<ROW_MAX>,
    rt: serde_json::Value,
) -> Result<LoopReport> {
    run_any(LoopState::new(cfg, link.describe())?.into(), link, stop, log, rt)
}

/// Runs the loop `st` (built for `link`: over any joint count, from a scenario or not), as [`run_loop`].
pub fn run_any(
    mut st: AnyLoop,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    log: &mut Producer<ROW_MAX>,
    rt: serde_json::Value,
) -> Result<LoopReport> {
    crate::on_loop!(&mut st, s => run_state(s, link, stop, log, rt))
}

fn run_state<const N: usize>(
    st: &mut LoopState<N>,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    log: &mut Producer<ROW_MAX>,
    rt: serde_json::Value,
) -> Result<LoopReport> {
    st.report_mut().rt = rt;
    let started = wait_first_state(st, link, stop, log);
    if let Ok(true) = started {
        run_cycles(st, link, stop, log);
    }
    send_zero_torque(st, link);
    started?;
    let rep = st.report_mut();
    rep.drops.serial_skipped_bytes = link.skipped_bytes();
    Ok(rep.clone())
}

/// Start-up: states queued before the loop was ready are old and discarded, so that the deadline
/// grid locks onto the arrival of a fresh one; then the first valid state is awaited. `Ok(false)`:
/// stopped by a signal before it came.
fn wait_first_state<const N: usize>(
    st: &mut LoopState<N>,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    log: &mut Producer<ROW_MAX>,
) -> Result<bool> {
    while let Ok(Some(_)) = link.recv(None) {
        if !st.discard() {
            break;
        }
    }
    let give_up = st.begin_startup(now_ns());
    let period = st.config().period_ns;
    while !st.started() {
        if stopped(stop) {
            st.stop(ExitReason::Signal);
            return Ok(false);
        }
        st.check_startup(now_ns())?;
        // Wake at least every period to see the stop flag.
        let wait = (now_ns() + period).min(give_up);
        match receive(link, Some(wait), wait) {
            Received::Event(ev) => {
                // Frames already queued behind this one are a backlog (the loop was held up
                // after the discard above): the grid must lock onto the newest, not the oldest.
                let mut ev = ev;
                while let Ok(Some(newer)) = link.recv(None) {
                    if !st.discard() {
                        break;
                    }
                    ev = newer;
                }
                push(st.on_event(ev).as_ref(), st, log);
            }
            Received::Nothing => {}
            Received::Failed(kind) => st.on_io_error(kind),
        }
    }
    Ok(true)
}

/// The cycles: until just before each deadline, block for frames and step each as it arrives
/// (so its arrival time is exact); spin to the deadline, still taking frames; send; repeat.
fn run_cycles<const N: usize>(st: &mut LoopState<N>, link: &mut dyn Transport, stop: &AtomicBool, log: &mut Producer<ROW_MAX>) {
    let spin_ns = st.config().spin_ns;
    let counting = alloc_count::installed();
    let allocs_before = alloc_count::count();
    alloc_count::arm(true);
    loop {
        let deadline = st.deadline();
        let spin_from = deadline.saturating_sub(spin_ns);
        loop {
            let now = now_ns();
            if now >= deadline {
                break;
            }
            let wait = (now < spin_from).then_some(spin_from);
            match receive(link, wait, spin_from.max(now)) {
                Received::Event(ev) => push(st.on_event(ev).as_ref(), st, log),
                Received::Nothing if wait.is_none() => std::hint::spin_loop(),
                Received::Nothing => {}
                Received::Failed(kind) => {
                    st.on_io_error(kind);
                    break;
                }
            }
        }
        let wake = wait_until(deadline, 0);
        if let Some(frame) = st.on_deadline(wake) {
            let sent = sent(link.send(&frame));
            st.on_sent(sent, now_ns());
        }
        if st.after_cycle(now_ns()).is_some() {
            break;
        }
        if stopped(stop) {
            st.stop(ExitReason::Signal);
            break;
        }
    }
    alloc_count::arm(false);
    st.report_mut().allocations_in_loop = counting.then(|| alloc_count::count() - allocs_before);
}

/// Zero torque before leaving, sent three times 200 µs apart over a lossy link.
fn send_zero_torque<const N: usize>(st: &mut LoopState<N>, link: &mut dyn Transport) {
    for _ in 0..3 {
        let frame = st.zero_command(now_ns());
        st.on_zero_sent(sent(link.send(&frame)));
        sleep_until(now_ns() + 200_000);
    }
}

fn push<const N: usize>(row: Option<&crate::log::Row>, st: &mut LoopState<N>, log: &mut Producer<ROW_MAX>) {
    if let Some(row) = row {
        if !log.push(row) {
            st.note_log_dropped(1);
        }
    }
}

fn sent(r: std::io::Result<bool>) -> Sent {
    match r {
        Ok(true) => Sent::Yes,
        Ok(false) => Sent::No,
        Err(e) => Sent::Failed(e.kind()),
    }
}
