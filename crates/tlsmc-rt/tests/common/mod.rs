//! Test plumbing: start the real binaries, a UDP man-in-the-middle proxy and a pty "null-modem
//! cable" that can drop, corrupt, re-version or duplicate-from-a-stranger chosen frames.
#![allow(dead_code)]

use std::fs::File;
use std::io::{Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::{AsFd, AsRawFd};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tlsmc_wire::{decode, reseal, Payload, FRAME_LEN};

/// The closed-loop tests share two cores: run them one at a time.
pub fn serial_guard() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

pub const TARGET: &str = env!("CARGO_BIN_EXE_tlsmc-target");
pub const LOOP: &str = env!("CARGO_BIN_EXE_tlsmc-rt");

/// A free 127.0.0.1 port chosen by the OS (bound, read, released).
pub fn free_addr() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tlsmc-rt-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `bin` as a command whose SIGINT has the default disposition, whatever this test process
/// inherited: a shell starts an asynchronous command (`cargo test &` in a script) with SIGINT
/// ignored (POSIX, Shell Command Language 2.11), and a child would inherit that.
#[allow(unsafe_code)]
pub fn command(bin: &str) -> Command {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(bin);
    // SAFETY: between fork and exec the closure only calls signal(2), which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    cmd
}

/// Runs the `tests` of this test binary again in a child started with SIGINT ignored, as from a
/// background job, and checks that every one of them passes there.
#[allow(unsafe_code)]
pub fn rerun_with_sigint_ignored(tests: &[&str]) {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.arg("--exact").args(tests).arg("--test-threads=1");
    // SAFETY: between fork and exec the closure only calls signal(2), which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_IGN);
            Ok(())
        });
    }
    let out = wait(
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap(),
        Duration::from_secs(120),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let expect = format!("test result: ok. {} passed; 0 failed", tests.len());
    assert!(
        out.status.success() && text.contains(&expect),
        "expected {expect:?}; {:?}\n{text}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

pub fn spawn(bin: &str, args: &[String]) -> Child {
    command(bin)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {bin}: {e}"))
}

/// Waits for `child` at most `limit`, killing it past that (a test never hangs).
pub fn wait(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "process did not finish within {limit:?}; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

pub fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "not a JSON report ({e}); status {:?}\nstdout: {text}\nstderr: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn signal(child: &Child, sig: nix::sys::signal::Signal) {
    let pid = i32::try_from(child.id()).expect("pid fits in i32");
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), sig).unwrap();
}

pub fn sigterm(child: &Child) {
    signal(child, nix::sys::signal::Signal::SIGTERM);
}

pub fn sigint(child: &Child) {
    signal(child, nix::sys::signal::Signal::SIGINT);
}

#[allow(clippy::needless_pass_by_value)]
pub fn s(v: impl ToString) -> String {
    v.to_string()
}

/// What to do to the `n`-th frame (0-based) of one direction.
#[derive(Clone, Copy, Debug)]
pub enum Fault {
    /// Drop frames `n` with `n % every == every - 1`.
    DropEvery(u64),
    /// Drop `len` frames from frame `at`.
    DropBurst { at: u64, len: u64 },
    /// Flip one payload byte of frame `at` (its CRC then fails).
    CorruptCrc { at: u64 },
    /// Set the version byte of frame `at` to one this side does not speak and fix the CRC (a well-formed frame of another version).
    WrongVersion { at: u64 },
    /// Also send a copy of frame `at` from a stranger's socket (another port).
    Foreign { at: u64 },
    /// Serial only: send only the first 100 bytes of frame `at` (a torn frame).
    Tear { at: u64 },
}

/// What a proxy or relay did, per direction.
#[derive(Clone, Debug, Default)]
pub struct Tally {
    /// Sequence numbers of the frames that did not reach the far end intact (dropped, corrupted,
    /// re-versioned, torn).
    pub spoiled: Vec<u32>,
    pub frames: u64,
    pub dropped: u64,
    pub corrupted: u64,
    pub reversioned: u64,
    pub foreign: u64,
    pub torn: u64,
    /// Serial only: frames the far end's tty buffer had no room for (its reader stalled), cut short or lost.
    pub overflowed: u64,
    /// The last command torque seen going to the target, if any.
    pub last_tau: Option<f64>,
}

/// Applies the faults for frame `n`; returns whether to forward it (possibly edited).
fn apply(faults: &[Fault], n: u64, b: &mut [u8; FRAME_LEN], t: &mut Tally, foreign: &mut bool, tear: &mut bool) -> bool {
    t.frames += 1;
    let seq = decode(&b[..]).map(|f| f.seq).ok();
    let mut keep = true;
    for f in faults {
        match *f {
            Fault::DropEvery(k) if n % k == k - 1 => keep = false,
            Fault::DropBurst { at, len } if (at..at + len).contains(&n) => keep = false,
            Fault::CorruptCrc { at } if at == n => {
                b[40] ^= 0x10;
                t.corrupted += 1;
            }
            Fault::WrongVersion { at } if at == n => {
                b[4] = tlsmc_wire::VERSION + 1;
                reseal(b);
                t.reversioned += 1;
            }
            Fault::Foreign { at } if at == n => {
                *foreign = true;
                t.foreign += 1;
            }
            Fault::Tear { at } if at == n => {
                *tear = true;
                t.torn += 1;
            }
            _ => {}
        }
    }
    if !keep {
        t.dropped += 1;
    }
    let spoiled = !keep || decode(&b[..]).is_err() || *tear;
    if let (true, Some(q)) = (spoiled, seq) {
        t.spoiled.push(q);
    }
    keep
}

fn note_tau(b: &[u8; FRAME_LEN], t: &mut Tally) {
    if let Ok(f) = decode(b) {
        if let Payload::Command(c) = f.payload {
            t.last_tau = Some(c.tau[0]);
        }
    }
}

/// A UDP man in the middle: the loop talks to `loop_side`, the target to `target_side`.
pub struct Proxy {
    pub loop_side: SocketAddr,
    pub target_side: SocketAddr,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<(Tally, Tally)>>,
}

impl Proxy {
    /// `to_loop`: faults on state frames (target → loop); `to_target`: on commands (loop → target).
    pub fn start(loop_addr: SocketAddr, target_addr: SocketAddr, to_loop: Vec<Fault>, to_target: Vec<Fault>) -> Self {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap();
        let b = UdpSocket::bind("127.0.0.1:0").unwrap();
        let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
        let (loop_side, target_side) = (a.local_addr().unwrap(), b.local_addr().unwrap());
        a.set_nonblocking(true).unwrap();
        b.set_nonblocking(true).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let handle = std::thread::spawn(move || {
            // The proxy is part of the link under test: give it the processes' priority class.
            let _ = tlsmc_rt::rtsys::make_realtime(70, "test proxy");
            let (mut up, mut down) = (Tally::default(), Tally::default());
            let (mut n_up, mut n_down) = (0u64, 0u64);
            let mut buf = [0u8; 2048];
            let limit = Instant::now() + Duration::from_secs(60);
            while !stop2.load(Ordering::Relaxed) && Instant::now() < limit {
                let mut idle = true;
                // Commands: loop → proxy a → proxy b → target.
                while let Ok((n, from)) = a.recv_from(&mut buf) {
                    idle = false;
                    if from != loop_addr || n != FRAME_LEN {
                        continue;
                    }
                    let mut f = [0u8; FRAME_LEN];
                    f.copy_from_slice(&buf[..n]);
                    note_tau(&f, &mut up);
                    let (mut foreign, mut tear) = (false, false);
                    if apply(&to_target, n_up, &mut f, &mut up, &mut foreign, &mut tear) {
                        let _ = b.send_to(&f, target_addr);
                    }
                    if foreign {
                        let _ = stranger.send_to(&f, target_addr);
                    }
                    n_up += 1;
                }
                // States: target → proxy b → proxy a → loop.
                while let Ok((n, from)) = b.recv_from(&mut buf) {
                    idle = false;
                    if from != target_addr || n != FRAME_LEN {
                        continue;
                    }
                    let mut f = [0u8; FRAME_LEN];
                    f.copy_from_slice(&buf[..n]);
                    let (mut foreign, mut tear) = (false, false);
                    if apply(&to_loop, n_down, &mut f, &mut down, &mut foreign, &mut tear) {
                        let _ = a.send_to(&f, loop_addr);
                    }
                    if foreign {
                        let _ = stranger.send_to(&f, loop_addr);
                    }
                    n_down += 1;
                }
                if idle {
                    std::thread::sleep(Duration::from_micros(20));
                }
            }
            (up, down)
        });
        Self {
            loop_side,
            target_side,
            stop,
            handle: Some(handle),
        }
    }

    /// Stops the proxy: (commands to the target, states to the loop).
    pub fn finish(mut self) -> (Tally, Tally) {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().unwrap().join().unwrap()
    }
}

/// Two pty pairs joined master to master by a relay thread: the target opens `target_tty`, the
/// loop `loop_tty`; frames are assumed back to back (each writer writes whole frames) so frame
/// `n` of a direction is its bytes `[n·FRAME_LEN, (n+1)·FRAME_LEN)`.
pub struct PtyCable {
    pub target_tty: PathBuf,
    pub loop_tty: PathBuf,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<(Tally, Tally)>>,
}

struct Dir {
    src: File,
    dst: File,
    acc: [u8; FRAME_LEN],
    len: usize,
    n: u64,
    tally: Tally,
}

impl Dir {
    fn pump(&mut self, faults: &[Fault], is_commands: bool) -> bool {
        let mut buf = [0u8; 4096];
        let Ok(k) = self.src.read(&mut buf) else { return false };
        for &byte in &buf[..k] {
            self.acc[self.len] = byte;
            self.len += 1;
            if self.len == FRAME_LEN {
                self.len = 0;
                let mut f = self.acc;
                if is_commands {
                    note_tau(&f, &mut self.tally);
                }
                let (mut foreign, mut tear) = (false, false);
                if apply(faults, self.n, &mut f, &mut self.tally, &mut foreign, &mut tear) {
                    let part = if tear { &f[..100] } else { &f[..] };
                    if self.dst.write_all(part).is_err() {
                        // A tty buffer holds ~23 frames; a reader stalled longer loses bytes, as on a real line.
                        self.tally.overflowed += 1;
                        if let Ok(fr) = decode(&f) {
                            self.tally.spoiled.push(fr.seq);
                        }
                    }
                }
                self.n += 1;
            }
        }
        k > 0
    }
}

fn set_nonblocking(f: &File) {
    use nix::fcntl::{fcntl, FcntlArg, OFlag};
    let flags = OFlag::from_bits_truncate(fcntl(f.as_fd(), FcntlArg::F_GETFL).unwrap());
    fcntl(f.as_fd(), FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK)).unwrap();
}

impl PtyCable {
    pub fn start(to_loop: Vec<Fault>, to_target: Vec<Fault>) -> Self {
        use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
        let p1 = nix::pty::openpty(None, None).unwrap();
        let p2 = nix::pty::openpty(None, None).unwrap();
        let target_tty = nix::unistd::ttyname(&p1.slave).unwrap();
        let loop_tty = nix::unistd::ttyname(&p2.slave).unwrap();
        for m in [&p1.master, &p2.master] {
            let mut t = tcgetattr(m).unwrap();
            cfmakeraw(&mut t);
            tcsetattr(m, SetArg::TCSANOW, &t).unwrap();
        }
        // Keep the slaves open here too, so a peer closing its end does not hang up the line for the other.
        let (s1, s2) = (p1.slave, p2.slave);
        let m1 = File::from(p1.master);
        let m2 = File::from(p2.master);
        set_nonblocking(&m1);
        set_nonblocking(&m2);
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let handle = std::thread::spawn(move || {
            let _ = tlsmc_rt::rtsys::make_realtime(70, "test pty cable");
            let _keep = (s1, s2);
            // Commands: loop's master (m2) → target's master (m1); states the other way.
            let mut up = Dir {
                src: m2.try_clone().unwrap(),
                dst: m1.try_clone().unwrap(),
                acc: [0; FRAME_LEN],
                len: 0,
                n: 0,
                tally: Tally::default(),
            };
            let mut down = Dir {
                src: m1,
                dst: m2,
                acc: [0; FRAME_LEN],
                len: 0,
                n: 0,
                tally: Tally::default(),
            };
            let limit = Instant::now() + Duration::from_secs(60);
            while !stop2.load(Ordering::Relaxed) && Instant::now() < limit {
                use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
                let mut fds = [
                    PollFd::new(up.src.as_fd(), PollFlags::POLLIN),
                    PollFd::new(down.src.as_fd(), PollFlags::POLLIN),
                ];
                let _ = poll(&mut fds, PollTimeout::from(10u8));
                let a = up.pump(&to_target, true);
                let b = down.pump(&to_loop, false);
                if !a && !b {
                    std::thread::sleep(Duration::from_micros(20));
                }
            }
            let _ = up.src.as_raw_fd();
            (up.tally, down.tally)
        });
        Self {
            target_tty,
            loop_tty,
            stop,
            handle: Some(handle),
        }
    }

    pub fn finish(mut self) -> (Tally, Tally) {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().unwrap().join().unwrap()
    }
}

/// The offline yardstick: `experiment().run(kind)` as (MA, RMS) in degrees over 5–8 s, of the
/// true error and of the encoder-measured error (the basis the loop reports).
pub fn offline(kind: tlsmc_core::ControllerKind) -> ((f64, f64), (f64, f64)) {
    let rec = tlsmc_core::scenario::experiment().run(kind).unwrap();
    let m = rec.metrics((5.0, 8.0)).unwrap();
    let e_meas: Vec<_> = rec.theta_measured.iter().zip(&rec.theta_d).map(|(y, r)| y - r).collect();
    let mm = tlsmc_core::metrics(&rec.t, &e_meas, (5.0, 8.0)).unwrap();
    ((m.ma_deg[0], m.rms_deg[0]), (mm.ma_deg[0], mm.rms_deg[0]))
}

/// Reads a loop sample log: (header, rows).
pub fn read_log(path: &PathBuf) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (header, rows)
}

/// Starts `tlsmc-target --serial pty ARGS…` and returns it with the pseudo-terminal it created.
pub fn spawn_pty_target(args: &[String]) -> (Child, PathBuf) {
    use std::io::BufRead;
    let mut all = vec![s("--serial"), s("pty")];
    all.extend_from_slice(args);
    let mut child = spawn(TARGET, &all);
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while err.read_line(&mut line).unwrap() > 0 {
        if let Some(p) = line.trim().strip_prefix("serial-pty: ") {
            let path = PathBuf::from(p);
            // Keep draining the target's stderr so it can never block on a full pipe.
            std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
            return (child, path);
        }
        line.clear();
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("tlsmc-target --serial pty did not print its device");
}
