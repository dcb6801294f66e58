//! Transports that carry frames: UDP (one configured peer, anything else dropped and counted) and a
//! serial line (a tty opened raw, frames found by the stream decoder). Both are non-blocking fds
//! waited on with `ppoll`, so a receive never blocks past the caller's deadline.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

use nix::poll::{ppoll, PollFd, PollFlags};
use nix::sys::termios::{self, BaudRate, SetArg};
use tlsmc_wire::{decode, DecodeError, Frame, StreamDecoder, FRAME_LEN};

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
        })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.sock.local_addr()
    }
}

impl Transport for Udp {
    fn send(&mut self, bytes: &[u8; FRAME_LEN]) -> io::Result<bool> {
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
                    return Ok(Some(match decode(&self.buf[..n]) {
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
        match self.sock.local_addr() {
            Ok(a) => format!("udp {a} <-> {}", self.peer),
            Err(_) => format!("udp ? <-> {}", self.peer),
        }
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
        })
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
            },
            name,
        ))
    }
}

impl Transport for Serial {
    fn send(&mut self, bytes: &[u8; FRAME_LEN]) -> io::Result<bool> {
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
                if let Some(r) = self.decoder.push(b) {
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
        format!("serial {}", self.path)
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
