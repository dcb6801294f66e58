//! What a real-time process asks of the OS: locked memory, SCHED_FIFO, no timer slack, signal
//! flags; and an allocation counter that proves the loop does not allocate after start-up.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::options::{NO_RT, RT};
use crate::{Error, Result};

/// Whether to ask the OS for real-time privileges (`--rt`, Python's `realtime`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtMode {
    /// Ask for each; a refusal is a warning (the run goes on, with more jitter).
    Auto,
    /// Ask for nothing.
    Off,
}

impl RtMode {
    /// `--rt MODE` (`None`: not given, the spec's default) and the deprecated `--no-rt`
    /// (`off`; not with `--rt`).
    pub fn parse(rt: Option<&str>, no_rt: bool) -> Result<Self> {
        match (rt, no_rt) {
            (Some(_), true) => Err(Error::usage(
                format!("--{}", NO_RT.flag),
                "give --rt MODE only (--no-rt is its deprecated spelling)",
            )),
            (None, true) => Ok(Self::Off),
            (m, false) => match m.unwrap_or(RT.default.text()) {
                "auto" => Ok(Self::Auto),
                "off" => Ok(Self::Off),
                m => Err(RT.refuse(m)),
            },
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Off => "off",
        }
    }

    /// Applies the mode to the calling thread and says so on stderr (as `who`); returns the
    /// report's `realtime` entry: what was asked for and what the OS granted.
    pub fn apply(self, priority: i32, who: &str) -> serde_json::Value {
        let granted = match self {
            Self::Off => {
                eprintln!("{who}: real time off (--rt off): normal priority, memory not locked");
                serde_json::Value::Null
            }
            Self::Auto => {
                let st = make_realtime(priority, who);
                let j = st.to_json();
                if st.mlockall.is_ok() && st.sched_fifo.is_ok() {
                    eprintln!("{who}: real time (--rt auto): SCHED_FIFO priority {priority}, memory locked");
                }
                j
            }
        };
        rt_report(self.name(), priority, granted)
    }
}

/// The report's `realtime` entry: the mode asked for (`requested`), the priority, and what the
/// OS granted (`mlockall`, `sched_fifo`, `timerslack_1ns`; absent with `off`).
pub fn rt_report(mode: &str, priority: i32, granted: serde_json::Value) -> serde_json::Value {
    let mut j = serde_json::json!({ "requested": mode, "priority": priority });
    if let (Some(m), serde_json::Value::Object(g)) = (j.as_object_mut(), granted) {
        m.extend(g);
    }
    j
}

/// What [`make_realtime`] obtained, for the report: each request granted, or the OS's refusal
/// (an [`Error::Io`] naming the call, with its errno's kind).
#[derive(Debug)]
pub struct RtStatus {
    pub mlockall: Result<()>,
    pub sched_fifo: Result<i32>,
    pub timerslack: Result<()>,
}

/// Locks memory, switches the calling thread to SCHED_FIFO at `priority` and sets its timer slack
/// to 1 ns, each when permitted; prints a clear warning to stderr for each that is refused.
pub fn make_realtime(priority: i32, who: &str) -> RtStatus {
    use nix::sys::mman::{mlockall, MlockAllFlags};
    let os = |what: &'static str| move |e: nix::Error| Error::io(what, io::Error::from(e));
    let mlock = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE).map_err(os("mlockall"));
    if let Err(e) = &mlock {
        eprintln!("{who}: warning: {}; page faults may add latency", refusal(e));
    }
    let fifo = set_fifo(priority);
    if let Err(e) = &fifo {
        eprintln!("{who}: warning: {}; running at normal priority, expect more jitter", refusal(e));
    }
    let slack = nix::sys::prctl::set_timerslack(1).map_err(os("timer slack"));
    if let Err(e) = &slack {
        eprintln!("{who}: warning: {}", refusal(e));
    }
    RtStatus {
        mlockall: mlock,
        sched_fifo: fifo,
        timerslack: slack,
    }
}

/// `"<call> refused (<reason>)"`: how a refused request reads in a warning and a report.
fn refusal(e: &Error) -> String {
    match e {
        Error::Io { what, source } => format!("{what} refused ({source})"),
        other => format!("refused ({other})"),
    }
}

impl RtStatus {
    pub fn to_json(&self) -> serde_json::Value {
        let r = |v: &Result<()>| match v {
            Ok(()) => serde_json::json!("ok"),
            Err(e) => serde_json::json!(refusal(e)),
        };
        serde_json::json!({
            "mlockall": r(&self.mlockall),
            "sched_fifo": match &self.sched_fifo { Ok(p) => serde_json::json!(format!("ok, priority {p}")), Err(e) => serde_json::json!(refusal(e)) },
            "timerslack_1ns": r(&self.timerslack),
        })
    }
}

#[allow(unsafe_code)]
fn set_fifo(priority: i32) -> Result<i32> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: sched_setscheduler reads `param` only; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &raw const param) };
    if rc == 0 {
        Ok(priority)
    } else {
        Err(Error::io(format!("SCHED_FIFO priority {priority}"), io::Error::last_os_error()))
    }
}

/// A flag set by SIGINT or SIGTERM.
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, flag.clone())?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, flag.clone())?;
    Ok(flag)
}

pub fn stopped(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}

/// Allocation counting for the threads that arm it (the real-time loop after start-up).
///
/// The library does not impose an allocator on the processes that link it (the Python extension
/// among them): a binary that wants the count installs [`alloc_count::Counting`] itself, as
/// `tlsmc-rt` does, and [`alloc_count::installed`] tells the loop whether it is there.
pub mod alloc_count {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// The process allocator: `System`, counting allocations made while the calling thread is armed.
    pub struct Counting;

    static COUNT: AtomicU64 = AtomicU64::new(0);

    thread_local! {
        static ARMED: Cell<bool> = const { Cell::new(false) };
    }

    fn note() {
        if ARMED.try_with(Cell::get).unwrap_or(false) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
    }

    #[allow(unsafe_code)]
    // SAFETY: every call is forwarded unchanged to `System`; counting touches only an atomic and a
    // const-initialised thread-local (no allocation, no re-entry).
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            note();
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            note();
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            note();
            unsafe { System.realloc(ptr, layout, new_size) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    /// Starts or stops counting this thread's allocations.
    pub fn arm(on: bool) {
        ARMED.with(|a| a.set(on));
    }

    /// Allocations counted so far, over all armed periods of all threads.
    pub fn count() -> u64 {
        COUNT.load(Ordering::Relaxed)
    }

    /// Whether the process allocator is [`Counting`]: one armed allocation is seen or not.
    pub fn installed() -> bool {
        let before = count();
        arm(true);
        drop(std::hint::black_box(Box::new(0u64)));
        arm(false);
        count() > before
    }
}

#[cfg(test)]
#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[cfg(test)]
mod tests {
    use super::{alloc_count, rt_report, RtMode, RtStatus};
    use crate::Error;

    #[test]
    fn the_mode_its_deprecated_spelling_and_its_report() {
        assert_eq!(RtMode::parse(None, false).unwrap(), RtMode::Auto);
        assert_eq!(RtMode::parse(None, true).unwrap(), RtMode::Off);
        assert_eq!(RtMode::parse(Some("off"), false).unwrap(), RtMode::Off);
        let e = RtMode::parse(Some("on"), false).unwrap_err();
        assert_eq!(
            (e.to_string(), e.to_keyword_string()),
            ("--rt on: must be auto or off".into(), "realtime on: must be auto or off".into())
        );
        assert!(RtMode::parse(Some("auto"), true)
            .unwrap_err()
            .to_string()
            .starts_with("--no-rt: give --rt MODE only"));
        assert_eq!(
            rt_report("off", 80, serde_json::Value::Null),
            serde_json::json!({"requested": "off", "priority": 80})
        );
    }

    #[test]
    fn a_refusal_keeps_its_call_and_errno_kind_and_reads_the_same_in_the_report() {
        let eperm = || std::io::Error::from_raw_os_error(libc::EPERM);
        let status = RtStatus {
            mlockall: Err(Error::io("mlockall", eperm())),
            sched_fifo: Ok(80),
            timerslack: Err(Error::io("timer slack", eperm())),
        };
        assert_eq!(
            status.mlockall.as_ref().unwrap_err().io_kind(),
            Some(std::io::ErrorKind::PermissionDenied)
        );
        let json = status.to_json();
        let refused = format!("mlockall refused ({})", eperm());
        assert_eq!(json["mlockall"], refused.as_str());
        assert_eq!(json["sched_fifo"], "ok, priority 80");
        assert_eq!(json["timerslack_1ns"], format!("timer slack refused ({})", eperm()).as_str());
    }

    #[test]
    fn the_counter_sees_an_allocation_and_ignores_unarmed_threads() {
        // Positive control: an armed thread's allocation is counted.
        let before = alloc_count::count();
        alloc_count::arm(true);
        let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
        alloc_count::arm(false);
        drop(v);
        assert!(alloc_count::count() > before);
        let mid = alloc_count::count();
        let _w: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
        assert_eq!(alloc_count::count(), mid);
        assert!(alloc_count::installed());
    }
}
