//! Transports that carry frames: UDP (one configured peer, anything else dropped and counted) and a
//! serial line (a tty opened raw, frames found by the stream decoder). Both are non-blocking fds
//! waited on with `ppoll`, so a receive never blocks past the caller's deadline.
//!
//! With a key ([`load_key`], `--key FILE`) a link seals every frame it sends and opens every frame
//! it receives ([`Authenticator`]): what it refuses is an [`Event::Invalid`] named by the key's
//! checks (`unauthenticated`, `auth_failed`, `replayed`), so the loop and the target count it as
//! any other invalid frame and their rules are the same with a key and without one.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::Path;

use nix::poll::{ppoll, PollFd, PollFlags};
use nix::sys::termios::{self, BaudRate, SetArg};
use tlsmc_wire::{decode, Authenticator, DecodeError, Frame, Key, StreamDecoder, FRAME_LEN, KEY_LEN};

use crate::clock::{now_ns, timespec_of};

/// What a receive produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// A frame that decoded, from the configured peer, stamped with its arrival time.
    Frame { frame: Frame, at_ns: u64 },
    /// Bytes that were not a valid frame.
    Invalid(DecodeError),
    /// A datagram from an address other than the configured peer (never decoded).
    WrongPeer(SocketAddr),
}

/// What one [`receive`] gave.
// A frame is moved once per receive; boxing it would allocate in the loop.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Received {
    Event(Event),
    /// Nothing arrived by the deadline.
    Nothing,
    /// The link failed (the caller counts it).
    Failed(io::ErrorKind),
}

/// One receive, waiting until `wait` at most (`None`: do not wait). After an I/O error the thread
/// sleeps until `idle_until` before returning it: a dead line must not become a busy loop.
pub fn receive(link: &mut dyn Transport, wait: Option<u64>, idle_until: u64) -> Received {
    match link.recv(wait) {
        Ok(Some(ev)) => Received::Event(ev),
        Ok(None) => Received::Nothing,
        Err(e) => {
            crate::clock::sleep_until(idle_until);
            Received::Failed(e.kind())
        }
    }
}

/// A bidirectional frame link.
pub trait Transport {
    /// Sends one encoded frame. `Ok(false)`: the link could not take it now (counted by the caller).
    fn send(&mut self, bytes: &[u8; FRAME_LEN]) -> io::Result<bool>;
    /// The next event, waiting until `deadline_ns` at most (`None`: do not wait).
    fn recv(&mut self, deadline_ns: Option<u64>) -> io::Result<Option<Event>>;
    /// Bytes a stream link discarded while resynchronising (0 for datagrams).
    fn skipped_bytes(&self) -> u64 {
        0
    }
    fn describe(&self) -> String;
}

/// How a key file must look: [`KEY_LEN`] bytes as hexadecimal text, at most a final newline.
pub const KEY_FILE_RULE: &str = "must hold a 256-bit key as 64 hexadecimal characters (and at most a final newline)";

/// Reads a pre-shared key from `path`: a regular file that only its owner can read or write
/// (mode & 0o077 == 0), holding [`KEY_FILE_RULE`]. Opened without blocking (a FIFO is refused, not
/// waited on). The error is one line with the rule broken; it never shows the file's content.
pub fn load_key(path: &Path) -> Result<Key, String> {
    let mut file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| format!("cannot open the key file: {e}"))?;
    let meta = file.metadata().map_err(|e| format!("cannot read the key file's status: {e}"))?;
    let ft = meta.file_type();
    if !ft.is_file() {
        let what = if ft.is_dir() {
            "a directory"
        } else if ft.is_fifo() {
            "a FIFO"
        } else if ft.is_char_device() || ft.is_block_device() {
            "a device"
        } else {
            "not a regular file"
        };
        return Err(format!("is {what}: a key file must be a regular file"));
    }
    let mode = meta.mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(format!(
            "others can read or write it (mode {mode:04o}): a key file must be readable by its owner only (mode & 0o077 == 0; chmod 600 FILE)"
        ));
    }
    // One byte more than the longest good content tells "too long" without reading a huge file.
    let mut buf = [0u8; 2 * KEY_LEN + 2];
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(format!("cannot read the key file: {e}")),
        }
    }
    let text = buf[..n].strip_suffix(b"\n").unwrap_or(&buf[..n]);
    if text.len() != 2 * KEY_LEN {
        let size = if n > 2 * KEY_LEN + 1 {
            format!("more than {} bytes", 2 * KEY_LEN + 1)
        } else {
            format!("{n} bytes")
        };
        return Err(format!("{KEY_FILE_RULE}; it holds {size}"));
    }
    let mut key = [0u8; KEY_LEN];
    for (i, pair) in text.chunks_exact(2).enumerate() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (hex(pair[0]), hex(pair[1])) {
            (Some(h), Some(l)) => key[i] = (h * 16 + l) as u8,
            // Where, never what: the content is the secret.
            _ => {
                return Err(format!(
                    "{KEY_FILE_RULE}; a character in bytes {}..{} is not hexadecimal",
                    2 * i,
                    2 * i + 2
                ))
            }
        }
    }
    if key.iter().all(|&b| b == key[0]) {
        return Err(format!("{KEY_FILE_RULE}, made at random (this one repeats one byte)"));
    }
    let k = Key::new(&key);
    key.fill(0);
    buf.fill(0);
    Ok(k)
}

/// Waits for `fd` to be readable until `deadline_ns`. `Ok(false)` on timeout.
fn wait_readable(fd: impl AsFd, deadline_ns: u64) -> io::Result<bool> {
    loop {
        let now = now_ns();
        if now >= deadline_ns {
            return Ok(false);
        }
        let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLIN)];
        match ppoll(&mut fds, Some(timespec_of(deadline_ns - now)), None) {
            Ok(0) => return Ok(false),
            Ok(_) => {
                let re = fds[0].revents().unwrap_or(PollFlags::empty());
                if re.contains(PollFlags::POLLIN) {
                    return Ok(true);
                }
                if re.intersects(PollFlags::POLLHUP | PollFlags::POLLERR | PollFlags::POLLNVAL) {
                    return Err(io::Error::new(io::ErrorKind::BrokenPipe, "link hung up (peer closed the line)"));
                }
            }
            Err(nix::errno::Errno::EINTR) => {}
            Err(e) => return Err(e.into()),
        }
    }
}

/// UDP to one peer. The socket is not `connect`ed, so datagrams from elsewhere are seen, dropped and counted.
pub struct Udp {
    sock: UdpSocket,
    peer: SocketAddr,
    buf: [u8; FRAME_LEN + 1],
    auth: Option<Authenticator>,
}

impl Udp {
    /// Binds `local` (use 127.0.0.1 unless you mean otherwise) and talks to `peer` only.
    pub fn bind(local: SocketAddr, peer: SocketAddr) -> io::Result<Self> {
        let sock = UdpSocket::bind(local)?;
        sock.set_nonblocking(true)?;
        Ok(Self {
            sock,
            peer,
            buf: [0; FRAME_LEN + 1],
            auth: None,
        })
    }

    /// Seals and opens every frame with `key` (none: frames go as they are).
    #[must_use]
    pub fn with_key(mut self, key: Option<Key>) -> Self {
        self.auth = key.map(Authenticator::new);
        self
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.sock.local_addr()
    }
}

impl Transport for Udp {
    fn send(&mut self, bytes: &[u8; FRAME_LEN]) -> io::Result<bool> {
        let mut sealed = [0; FRAME_LEN];
        let bytes = outgoing(self.auth.as_mut(), bytes, &mut sealed);
        match self.sock.send_to(bytes, self.peer) {
            Ok(_) => Ok(true),
            // Nobody listening yet (ICMP port unreachable from an earlier send) or a full buffer.
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::ConnectionRefused) => Ok(false),
            Err(e) => Err(e),
        }
    }

    fn recv(&mut self, deadline_ns: Option<u64>) -> io::Result<Option<Event>> {
        loop {
            match self.sock.recv_from(&mut self.buf) {
                Ok((n, from)) => {
                    let at_ns = now_ns();
                    if from != self.peer {
                        return Ok(Some(Event::WrongPeer(from)));
                    }
                    // A datagram longer than a frame fills the buffer to FRAME_LEN + 1: a length error.
                    let got = match &self.auth {
                        Some(a) => a.open(&self.buf[..n]),
                        None => decode(&self.buf[..n]),
                    };
                    return Ok(Some(match got {
                        Ok(frame) => Event::Frame { frame, at_ns },
                        Err(e) => Event::Invalid(e),
                    }));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => match deadline_ns {
                    Some(d) if wait_readable(&self.sock, d)? => {}
                    _ => return Ok(None),
                },
                // Linux reports an ICMP port-unreachable for an earlier send here; not a frame, not fatal.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => {}
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    fn describe(&self) -> String {
        let keyed = if self.auth.is_some() { AUTHENTICATED } else { "" };
        match self.sock.local_addr() {
            Ok(a) => format!("udp {a} <-> {}{keyed}", self.peer),
            Err(_) => format!("udp ? <-> {}{keyed}", self.peer),
        }
    }
}

/// What a keyed link's description ends with (never the key).
const AUTHENTICATED: &str = ", authenticated (HMAC-SHA-256-128)";

/// What a link puts on the line for `bytes`: a sealed copy in `buf` with a key, `bytes` without.
fn outgoing<'a>(auth: Option<&mut Authenticator>, bytes: &'a [u8; FRAME_LEN], buf: &'a mut [u8; FRAME_LEN]) -> &'a [u8; FRAME_LEN] {
    match auth {
        Some(a) => {
            *buf = *bytes;
            a.seal(buf);
            buf
        }
        None => bytes,
    }
}

/// A serial line: a tty device in raw mode (8N1, no echo, no flow control, no line discipline).
pub struct Serial {
    file: File,
    path: String,
    /// For a pty this side created: the far end, held open so the line survives a peer that reopens it.
    _slave: Option<std::os::fd::OwnedFd>,
    decoder: StreamDecoder,
    rbuf: [u8; 4 * FRAME_LEN],
    rpos: usize,
    rlen: usize,
    auth: Option<Authenticator>,
}

impl Serial {
    /// Opens `path` (e.g. `/dev/ttyUSB0`, `/dev/pts/3`) non-blocking and sets raw mode at `baud`.
    pub fn open(path: &Path, baud: BaudRate) -> io::Result<Self> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK)
            .open(path)
            .map_err(|e| io::Error::new(e.kind(), format!("cannot open serial device {}: {e}", path.display())))?;
        let mut t = termios::tcgetattr(&file).map_err(|e| io::Error::other(format!("{} is not a terminal device: {e}", path.display())))?;
        termios::cfmakeraw(&mut t);
        termios::cfsetspeed(&mut t, baud).map_err(io::Error::other)?;
        termios::tcsetattr(&file, SetArg::TCSANOW, &t).map_err(io::Error::other)?;
        // Bytes left in the line from before we opened it are not ours.
        termios::tcflush(&file, termios::FlushArg::TCIOFLUSH).map_err(io::Error::other)?;
        Ok(Self {
            file,
            path: path.display().to_string(),
            _slave: None,
            decoder: StreamDecoder::new(),
            rbuf: [0; 4 * FRAME_LEN],
            rpos: 0,
            rlen: 0,
            auth: None,
        })
    }

    /// Seals and opens every frame with `key` (none: frames go as they are).
    #[must_use]
    pub fn with_key(mut self, key: Option<Key>) -> Self {
        self.auth = key.map(Authenticator::new);
        self
    }
}

impl Serial {
    /// Creates a pseudo-terminal pair and speaks on its master side: a virtual serial device whose
    /// path (returned) a peer opens as it would a real one.
    pub fn open_pty() -> io::Result<(Self, std::path::PathBuf)> {
        use nix::fcntl::{fcntl, FcntlArg, OFlag};
        let pty = nix::pty::openpty(None, None).map_err(io::Error::other)?;
        let name = nix::unistd::ttyname(&pty.slave).map_err(io::Error::other)?;
        let mut t = termios::tcgetattr(&pty.slave).map_err(io::Error::other)?;
        termios::cfmakeraw(&mut t);
        termios::tcsetattr(&pty.slave, SetArg::TCSANOW, &t).map_err(io::Error::other)?;
        let flags = OFlag::from_bits_truncate(fcntl(pty.master.as_fd(), FcntlArg::F_GETFL).map_err(io::Error::other)?);
        fcntl(pty.master.as_fd(), FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK)).map_err(io::Error::other)?;
        Ok((
            Self {
                file: File::from(pty.master),
                path: format!("pty {}", name.display()),
                _slave: Some(pty.slave),
                decoder: StreamDecoder::new(),
                rbuf: [0; 4 * FRAME_LEN],
                rpos: 0,
                rlen: 0,
                auth: None,
            },
            name,
        ))
    }
}

impl Transport for Serial {
    fn send(&mut self, bytes: &[u8; FRAME_LEN]) -> io::Result<bool> {
        let mut sealed = [0; FRAME_LEN];
        let bytes = outgoing(self.auth.as_mut(), bytes, &mut sealed);
        let mut done = 0;
        while done < FRAME_LEN {
            match self.file.write(&bytes[done..]) {
                Ok(0) => return Ok(false),
                Ok(n) => done += n,
                // The line's buffer is full (the far end is not reading): drop the rest; the far
                // end's stream decoder resynchronises on the next magic.
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(false),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(true)
    }

    fn recv(&mut self, deadline_ns: Option<u64>) -> io::Result<Option<Event>> {
        loop {
            while self.rpos < self.rlen {
                let b = self.rbuf[self.rpos];
                self.rpos += 1;
                let r = match &self.auth {
                    Some(a) => self.decoder.push_with(b, |c| a.open(c)),
                    None => self.decoder.push(b),
                };
                if let Some(r) = r {
                    return Ok(Some(match r {
                        Ok(frame) => Event::Frame { frame, at_ns: now_ns() },
                        Err(e) => Event::Invalid(e),
                    }));
                }
            }
            match self.file.read(&mut self.rbuf) {
                Ok(0) => return Err(io::Error::new(io::ErrorKind::UnexpectedEof, "serial line closed")),
                Ok(n) => {
                    self.rpos = 0;
                    self.rlen = n;
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => match deadline_ns {
                    Some(d) if wait_readable(&self.file, d)? => {}
                    _ => return Ok(None),
                },
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                // EIO: the other side of a pty is closed.
                Err(e) => return Err(e),
            }
        }
    }

    fn skipped_bytes(&self) -> u64 {
        self.decoder.skipped_bytes()
    }

    fn describe(&self) -> String {
        let keyed = if self.auth.is_some() { AUTHENTICATED } else { "" };
        format!("serial {}{keyed}", self.path)
    }
}

/// Parses a baud rate given as a number.
pub fn baud(rate: u32) -> Option<BaudRate> {
    Some(match rate {
        9600 => BaudRate::B9600,
        19200 => BaudRate::B19200,
        38400 => BaudRate::B38400,
        57600 => BaudRate::B57600,
        115_200 => BaudRate::B115200,
        230_400 => BaudRate::B230400,
        460_800 => BaudRate::B460800,
        921_600 => BaudRate::B921600,
        1_000_000 => BaudRate::B1000000,
        2_000_000 => BaudRate::B2000000,
        3_000_000 => BaudRate::B3000000,
        4_000_000 => BaudRate::B4000000,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tlsmc_wire::{encode, CommandPayload, Payload};

    fn cmd(seq: u32) -> [u8; FRAME_LEN] {
        let mut b = [0; FRAME_LEN];
        let f = Frame {
            seq,
            ack: 0,
            ack_delay_us: 0,
            timestamp_us: 1,
            run: 1,
            boot: 1,
            joints: 1,
            payload: Payload::Command(CommandPayload {
                tau: [1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                watchdog_us: 0,
                end: false,
            }),
        };
        encode(&f, &mut b).unwrap();
        b
    }

    #[test]
    fn udp_accepts_its_peer_and_counts_strangers() {
        let lo = "127.0.0.1:0".parse().unwrap();
        let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut b = Udp::bind(lo, lo).unwrap();
        let mut a = Udp::bind(lo, b.local_addr().unwrap()).unwrap();
        b.peer = a.local_addr().unwrap();
        assert!(a.send(&cmd(1)).unwrap());
        let deadline = now_ns() + 1_000_000_000;
        match b.recv(Some(deadline)).unwrap() {
            Some(Event::Frame { frame, .. }) => assert_eq!(frame.seq, 1),
            other => panic!("expected the frame, got {other:?}"),
        }
        stranger.send_to(&cmd(2), b.local_addr().unwrap()).unwrap();
        assert_eq!(
            b.recv(Some(deadline)).unwrap(),
            Some(Event::WrongPeer(stranger.local_addr().unwrap()))
        );
        let sock = &a.sock;
        sock.send_to(&[0u8; 10], b.local_addr().unwrap()).unwrap();
        assert_eq!(
            b.recv(Some(deadline)).unwrap(),
            Some(Event::Invalid(DecodeError::Length { len: 10 }))
        );
        sock.send_to(&[0u8; 500], b.local_addr().unwrap()).unwrap();
        assert_eq!(
            b.recv(Some(deadline)).unwrap(),
            Some(Event::Invalid(DecodeError::Length { len: FRAME_LEN + 1 }))
        );
        // Nothing pending: a non-waiting receive returns at once.
        assert_eq!(b.recv(None).unwrap(), None);
        let t = now_ns();
        assert_eq!(b.recv(Some(t + 2_000_000)).unwrap(), None);
        assert!(now_ns() - t >= 2_000_000);
    }

    fn key_file(name: &str, content: &[u8], mode: u32) -> std::path::PathBuf {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("tlsmc-key-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("key");
        std::fs::write(&p, content).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
        p
    }

    const HEX: &[u8] = b"00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF";

    #[test]
    fn key_files_are_checked_and_never_shown() {
        assert!(load_key(&key_file("good", HEX, 0o600)).is_ok());
        let mut nl = HEX.to_vec();
        nl.push(b'\n');
        assert!(load_key(&key_file("newline", &nl, 0o400)).is_ok());
        let e = load_key(&key_file("mode", HEX, 0o640)).unwrap_err();
        assert!(e.contains("mode 0640") && e.contains("owner only"), "{e}");
        assert!(load_key(&key_file("other", HEX, 0o604)).unwrap_err().contains("0o077"));
        let e = load_key(&key_file("short", &HEX[..62], 0o600)).unwrap_err();
        assert!(e.contains("64 hexadecimal") && e.contains("62 bytes"), "{e}");
        let big = [b'a'; 5000];
        assert!(load_key(&key_file("long", &big, 0o600)).unwrap_err().contains("more than 65 bytes"));
        let mut bad = HEX.to_vec();
        bad[10] = b'g';
        let e = load_key(&key_file("hex", &bad, 0o600)).unwrap_err();
        assert!(e.contains("bytes 10..12") && !e.contains("0011"), "{e}");
        assert!(load_key(&key_file("zero", &[b'0'; 64], 0o600)).unwrap_err().contains("random"));
        let dir = key_file("dir", HEX, 0o600);
        assert!(load_key(dir.parent().unwrap()).unwrap_err().contains("a directory"));
        let fifo = dir.with_file_name("fifo");
        let _ = std::fs::remove_file(&fifo);
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::from_bits_truncate(0o600)).unwrap();
        // Refused at once, not waited on.
        assert!(load_key(&fifo).unwrap_err().contains("a FIFO"));
        assert!(load_key(Path::new("/nonexistent/key")).unwrap_err().contains("cannot open"));
        // Its Debug shows no key material.
        assert!(!format!("{:?}", load_key(&dir).unwrap()).contains("17"));
    }

    #[test]
    fn keyed_udp_refuses_forged_and_unkeyed_frames() {
        let lo = "127.0.0.1:0".parse().unwrap();
        let key = || Some(load_key(&key_file("udp", HEX, 0o600)).unwrap());
        let mut t = Udp::bind(lo, lo).unwrap().with_key(key());
        let mut l = Udp::bind(lo, t.local_addr().unwrap()).unwrap().with_key(key());
        t.peer = l.local_addr().unwrap();
        assert!(t.describe().ends_with("authenticated (HMAC-SHA-256-128)"));
        let deadline = now_ns() + 1_000_000_000;
        // A command before the target sent any state answers nothing: a replay.
        assert!(l.send(&cmd(1)).unwrap());
        assert_eq!(t.recv(Some(deadline)).unwrap(), Some(Event::Invalid(DecodeError::Replayed)));
        // The target's state 1 (cmd() builds commands; a state's seq is what matters here).
        let mut st = cmd(1);
        st[5] = 1;
        st[104..108].fill(0);
        tlsmc_wire::reseal(&mut st);
        assert!(decode(&st).is_ok());
        assert!(t.send(&st).unwrap());
        match l.recv(Some(deadline)).unwrap() {
            Some(Event::Frame { frame, .. }) => assert_eq!(frame.seq, 1),
            other => panic!("expected the state, got {other:?}"),
        }
        let mut c = cmd(2);
        c[12..16].copy_from_slice(&1u32.to_le_bytes());
        tlsmc_wire::reseal(&mut c);
        assert!(l.send(&c).unwrap());
        match t.recv(Some(deadline)).unwrap() {
            Some(Event::Frame { frame, .. }) => assert_eq!((frame.seq, frame.ack), (2, 1)),
            other => panic!("expected the command, got {other:?}"),
        }
        // The same command unsealed from the loop's address: refused by name.
        let plain = Udp {
            sock: l.sock.try_clone().unwrap(),
            peer: t.local_addr().unwrap(),
            buf: [0; FRAME_LEN + 1],
            auth: None,
        };
        let mut plain = plain;
        assert!(plain.send(&c).unwrap());
        assert_eq!(t.recv(Some(deadline)).unwrap(), Some(Event::Invalid(DecodeError::Unauthenticated)));
        // Sealed with another key.
        let other = load_key(&key_file("other-key", &HEX.iter().rev().copied().collect::<Vec<_>>(), 0o600)).unwrap();
        let mut forger = Udp {
            sock: l.sock.try_clone().unwrap(),
            peer: t.local_addr().unwrap(),
            buf: [0; FRAME_LEN + 1],
            auth: Some(Authenticator::new(other)),
        };
        assert!(forger.send(&c).unwrap());
        assert_eq!(t.recv(Some(deadline)).unwrap(), Some(Event::Invalid(DecodeError::AuthFailed)));
        // An unkeyed side names a sealed frame.
        assert!(t.send(&st).unwrap());
        assert_eq!(
            plain.recv(Some(deadline)).unwrap(),
            Some(Event::Invalid(DecodeError::Auth { found: 1 }))
        );
    }

    #[test]
    fn keyed_serial_finds_and_opens_frames() {
        let hex = key_file("serial", HEX, 0o600);
        let (own, path) = Serial::open_pty().unwrap();
        let mut own = own.with_key(Some(load_key(&hex).unwrap()));
        let mut peer = Serial::open(&path, BaudRate::B921600)
            .unwrap()
            .with_key(Some(load_key(&hex).unwrap()));
        let mut st = cmd(4);
        st[5] = 1;
        st[104..108].fill(0);
        tlsmc_wire::reseal(&mut st);
        assert!(own.send(&st).unwrap());
        let deadline = now_ns() + 1_000_000_000;
        match peer.recv(Some(deadline)).unwrap() {
            Some(Event::Frame { frame, .. }) => assert_eq!(frame.seq, 4),
            other => panic!("expected the state, got {other:?}"),
        }
        // An unkeyed frame on a keyed line is refused by name.
        let mut raw = File::from(std::os::fd::OwnedFd::from(peer.file.try_clone().unwrap()));
        raw.write_all(&cmd(5)).unwrap();
        assert_eq!(
            own.recv(Some(deadline)).unwrap(),
            Some(Event::Invalid(DecodeError::Unauthenticated))
        );
    }

    #[test]
    fn a_pty_the_target_creates_is_a_serial_device_for_its_peer() {
        let (mut own, path) = Serial::open_pty().unwrap();
        let mut peer = Serial::open(&path, BaudRate::B921600).unwrap();
        assert!(peer.send(&cmd(9)).unwrap());
        let deadline = now_ns() + 1_000_000_000;
        match own.recv(Some(deadline)).unwrap() {
            Some(Event::Frame { frame, .. }) => assert_eq!(frame.seq, 9),
            other => panic!("expected the frame, got {other:?}"),
        }
        assert!(own.send(&cmd(10)).unwrap());
        match peer.recv(Some(deadline)).unwrap() {
            Some(Event::Frame { frame, .. }) => assert_eq!(frame.seq, 10),
            other => panic!("expected the frame, got {other:?}"),
        }
    }

    #[test]
    fn serial_over_a_real_pty_pair_resynchronises() {
        let pty = nix::pty::openpty(None, None).unwrap();
        let name = nix::unistd::ttyname(&pty.slave).unwrap();
        let mut s = Serial::open(&name, BaudRate::B921600).unwrap();
        let mut master = File::from(pty.master);
        // Noise, then a frame: the decoder must skip the noise and find the frame.
        master.write_all(b"\x01\x02TL").unwrap();
        master.write_all(&cmd(5)).unwrap();
        let deadline = now_ns() + 1_000_000_000;
        let mut got = None;
        while let Some(ev) = s.recv(Some(deadline)).unwrap() {
            if let Event::Frame { frame, .. } = ev {
                got = Some(frame.seq);
                break;
            }
        }
        assert_eq!(got, Some(5));
        assert_eq!(s.skipped_bytes(), 4);
        // And the other way.
        assert!(s.send(&cmd(6)).unwrap());
        let mut back = [0u8; FRAME_LEN];
        master.read_exact(&mut back).unwrap();
        assert_eq!(decode(&back).unwrap().seq, 6);
    }
}
