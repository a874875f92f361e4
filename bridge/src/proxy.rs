//! A TCP relay that makes a loopback link look like a network: each chunk it forwards arrives
//! `delay +- jitter` later, in order, and a share of them are lost. This kernel has no `netem`
//! qdisc, so tests and benchmarks on one machine put this between the run's router and its
//! remote hosts.
//!
//! Zenoh's links are TCP, where a lost segment is not missing data but late data: the sender
//! resends it once it learns of the loss, and everything behind it waits (head-of-line
//! blocking). So a lost chunk is held here until three later chunks have come (fast
//! retransmit's three duplicate acknowledgements) or 200 ms have passed (Linux's minimum
//! retransmission timeout), then sent one round trip (`2 * delay`) later. It can also cut the
//! link: close every connection and refuse new ones for a while.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Linux's minimum retransmission timeout.
const MIN_RTO: Duration = Duration::from_millis(200);
/// Later chunks that make a sender resend (three duplicate acknowledgements).
const DUP_ACKS: usize = 3;

/// What the relay does to the link.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkShape {
    pub delay: Duration,
    pub jitter: Duration,
    /// Share of chunks lost, in [0, 1).
    pub loss: f64,
}

impl std::fmt::Display for LinkShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "delay={}us,jitter={}us,loss={}",
            self.delay.as_micros(),
            self.jitter.as_micros(),
            self.loss
        )
    }
}

fn duration(value: &str) -> Option<Duration> {
    let (number, unit) = value
        .find(|c: char| c.is_ascii_alphabetic())
        .map_or((value, "ms"), |k| value.split_at(k));
    let x: f64 = number.parse().ok()?;
    let scale = match unit {
        "us" => 1e-6,
        "ms" => 1e-3,
        "s" => 1.0,
        _ => return None,
    };
    (x.is_finite() && x >= 0.0).then(|| Duration::from_secs_f64(x * scale))
}

impl FromStr for LinkShape {
    type Err = String;
    /// `delay=2ms,jitter=1ms,loss=0.01` (each part optional).
    fn from_str(s: &str) -> Result<Self, String> {
        let mut shape = LinkShape::default();
        for part in s.split(',').filter(|p| !p.is_empty()) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("{part:?} is not key=value"))?;
            let bad = || format!("{key} = {value:?}: expected a duration such as 2ms or 500us");
            match key {
                "delay" => shape.delay = duration(value).ok_or_else(bad)?,
                "jitter" => shape.jitter = duration(value).ok_or_else(bad)?,
                "loss" => {
                    shape.loss = value
                        .parse::<f64>()
                        .ok()
                        .filter(|l| (0.0..1.0).contains(l))
                        .ok_or_else(|| format!("loss = {value:?}: expected a share in [0, 1)"))?
                }
                _ => return Err(format!("{key:?} is not delay, jitter or loss")),
            }
        }
        if shape.jitter > shape.delay {
            return Err(format!(
                "jitter {:?} exceeds delay {:?}: a chunk cannot arrive before it was sent",
                shape.jitter, shape.delay
            ));
        }
        Ok(shape)
    }
}

/// What the relay forwarded.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProxyCounts {
    /// Bytes towards the upstream (the router), and back.
    pub bytes_up: u64,
    pub bytes_down: u64,
    pub chunks: u64,
    pub lost: u64,
    pub connections: u64,
}

#[derive(Default)]
struct State {
    bytes_up: AtomicU64,
    bytes_down: AtomicU64,
    chunks: AtomicU64,
    lost: AtomicU64,
    connections: AtomicU64,
    stop: AtomicBool,
    cut_until: Mutex<Option<Instant>>,
    streams: Mutex<Vec<TcpStream>>,
    seed: AtomicU64,
}

impl State {
    fn cut(&self) -> bool {
        self.cut_until
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .is_some_and(|t| Instant::now() < t)
    }

    /// A uniform number in [0, 1) (splitmix64: the relay needs no cryptography).
    fn uniform(&self) -> f64 {
        let mut z = self
            .seed
            .fetch_add(0x9E37_79B9_7F4A_7C15, Ordering::Relaxed)
            .wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / (u64::MAX as f64 + 1.0)
    }
}

/// A running relay; stopped when dropped.
pub struct Proxy {
    addr: SocketAddr,
    state: Arc<State>,
}

impl Proxy {
    /// Listens on `listen` (port 0: any free port) and relays every connection to `upstream`.
    pub fn start(
        listen: SocketAddr,
        upstream: SocketAddr,
        shape: LinkShape,
        seed: u64,
    ) -> std::io::Result<Proxy> {
        let listener = TcpListener::bind(listen)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let state = Arc::new(State {
            seed: AtomicU64::new(seed),
            ..State::default()
        });
        let s = state.clone();
        std::thread::Builder::new()
            .name("link-proxy".into())
            .spawn(move || accept(listener, upstream, shape, s))?;
        Ok(Proxy { addr, state })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Closes every connection and refuses new ones for `period`.
    pub fn cut(&self, period: Duration) {
        *self
            .state
            .cut_until
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = Some(Instant::now() + period);
        for s in self
            .state
            .streams
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .drain(..)
        {
            let _ = s.shutdown(Shutdown::Both);
        }
    }

    pub fn counts(&self) -> ProxyCounts {
        let s = &self.state;
        ProxyCounts {
            bytes_up: s.bytes_up.load(Ordering::Relaxed),
            bytes_down: s.bytes_down.load(Ordering::Relaxed),
            chunks: s.chunks.load(Ordering::Relaxed),
            lost: s.lost.load(Ordering::Relaxed),
            connections: s.connections.load(Ordering::Relaxed),
        }
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.state.stop.store(true, Ordering::Relaxed);
        self.cut(Duration::ZERO);
    }
}

fn accept(listener: TcpListener, upstream: SocketAddr, shape: LinkShape, state: Arc<State>) {
    while !state.stop.load(Ordering::Relaxed) {
        let Ok((down, _)) = listener.accept() else {
            std::thread::sleep(Duration::from_millis(2));
            continue;
        };
        if state.cut() {
            drop(down);
            continue;
        }
        let Ok(up) = TcpStream::connect(upstream) else {
            continue;
        };
        let _ = down.set_nonblocking(false);
        let _ = (down.set_nodelay(true), up.set_nodelay(true));
        state.connections.fetch_add(1, Ordering::Relaxed);
        let pairs = [(&down, &up, true), (&up, &down, false)];
        for (from, to, upward) in pairs {
            let (Ok(from), Ok(to)) = (from.try_clone(), to.try_clone()) else {
                continue;
            };
            let s = state.clone();
            let _ = std::thread::Builder::new()
                .name("link-proxy-dir".into())
                .spawn(move || relay(from, to, upward, shape, s));
        }
        let mut streams = state.streams.lock().unwrap_or_else(PoisonError::into_inner);
        streams.push(down);
        streams.push(up);
    }
}

struct Chunk {
    arrived: Instant,
    release: Instant,
    lost: bool,
    bytes: Vec<u8>,
}

/// Reads one direction and hands each chunk to its writer with the time it is due.
fn relay(mut from: TcpStream, to: TcpStream, upward: bool, shape: LinkShape, state: Arc<State>) {
    let (tx, rx) = mpsc::channel::<Chunk>();
    let s = state.clone();
    let writer = std::thread::Builder::new()
        .name("link-proxy-out".into())
        .spawn(move || deliver(rx, to, upward, shape, s));
    let mut buf = vec![0u8; 64 * 1024];
    let mut last_release = Instant::now();
    loop {
        let n = match from.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        let arrived = Instant::now();
        let spread = shape.jitter.as_secs_f64() * (2.0 * state.uniform() - 1.0);
        let delay = Duration::from_secs_f64((shape.delay.as_secs_f64() + spread).max(0.0));
        // A TCP stream keeps its order: no chunk overtakes the one before it.
        last_release = last_release.max(arrived + delay);
        let lost = shape.loss > 0.0 && state.uniform() < shape.loss;
        state.chunks.fetch_add(1, Ordering::Relaxed);
        state.lost.fetch_add(u64::from(lost), Ordering::Relaxed);
        let chunk = Chunk {
            arrived,
            release: last_release,
            lost,
            bytes: buf[..n].to_vec(),
        };
        if tx.send(chunk).is_err() {
            break;
        }
    }
    drop(tx);
    if let Ok(w) = writer {
        let _ = w.join();
    }
}

fn deliver(
    rx: Receiver<Chunk>,
    mut to: TcpStream,
    upward: bool,
    shape: LinkShape,
    state: Arc<State>,
) {
    let mut queue: VecDeque<Chunk> = VecDeque::new();
    let round_trip = 2 * shape.delay;
    let mut open = true;
    while open || !queue.is_empty() {
        let now = Instant::now();
        let behind = queue.len().saturating_sub(1);
        let wait = match queue.front_mut() {
            None => Duration::from_millis(50),
            Some(head) if head.lost => {
                if behind >= DUP_ACKS || now >= head.arrived + MIN_RTO {
                    head.lost = false;
                    head.release = head.release.max(now + round_trip);
                    continue;
                }
                (head.arrived + MIN_RTO).saturating_duration_since(now)
            }
            Some(head) if now >= head.release => {
                let head = queue.pop_front().expect("there is a head");
                // Everything behind a resent chunk waited for it.
                if let Some(next) = queue.front_mut() {
                    next.release = next.release.max(now);
                }
                // Counted as handed to the socket, so a reader that has the bytes sees them
                // counted.
                let counter = if upward {
                    &state.bytes_up
                } else {
                    &state.bytes_down
                };
                counter.fetch_add(head.bytes.len() as u64, Ordering::Relaxed);
                if to.write_all(&head.bytes).is_err() {
                    return;
                }
                continue;
            }
            Some(head) => head.release.saturating_duration_since(now),
        };
        match rx.recv_timeout(wait.min(Duration::from_millis(50))) {
            Ok(chunk) => queue.push_back(chunk),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                open = false;
                if queue.is_empty() {
                    break;
                }
                std::thread::sleep(wait.min(Duration::from_millis(5)));
            }
        }
    }
    let _ = to.shutdown(Shutdown::Write);
}

#[cfg(test)]
mod tests;
