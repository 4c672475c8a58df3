//! The transports `sil bench` compares, and the two ends of its lockstep pair.
//!
//! One lockstep pair is two processes: the `sil bench` process plays the plant
//! ([`Plant`](plant_sim::plant::Plant) from plant-sim: measure, publish state k, wait
//! for command k, apply it, integrate one control period), and a child `sil __bench-peer`
//! plays the fsw ([`Controller::step`] from fsw, answering state k at its
//! simulated time k x period). The same two functions run over every
//! [`TransportKind`], so a difference in cycle time is the transport's, not
//! the code's. In [`PeerRole::Ping`] the peer answers without stepping and the
//! plant side sends without integrating: the bare round trip of the same
//! message types (the floor).
//!
//! Sockets carry the messages as their `#[repr(C)]` bytes (one datagram each,
//! a copy, like iceoryx2's `send_copy`); iceoryx2 carries them through
//! [`PlantLink`] / [`FswLink`], exactly as plant-sim and fsw do.

use crate::launcher::error::{Error, Result};
use fsw_core::control::Controller;
use interfaces::scenario::Scenario;
use interfaces::{DipoleCommand, FswMode, PlantState};
use plant_sim::cycle::{CycleError, PlantCycle};
use runtime::ipc::{self, iceoryx2, FswLink, IpcService, PlantLink, WaitMode};
use std::io::ErrorKind;
use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest wait for one message before the bench gives up on its peer.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(5);

/// The transports under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransportKind {
    /// iceoryx2, both ends busy-polling ([`WaitMode::BusyPoll`]).
    IoxBusy,
    /// iceoryx2, both ends blocking on event listeners ([`WaitMode::Event`]).
    IoxEvent,
    /// iceoryx2, both ends spinning then blocking ([`WaitMode::Hybrid`], the processes' default).
    IoxHybrid,
    /// A blocking Unix-domain datagram socket pair.
    UdsBlocking,
    /// A non-blocking Unix-domain datagram socket pair, busy-polled like iceoryx2's busy mode.
    UdsSpin,
    /// A blocking UDP socket pair on the loopback interface.
    UdpBlocking,
}

impl TransportKind {
    /// Every transport, in report order.
    pub const ALL: [TransportKind; 6] = [
        TransportKind::IoxBusy,
        TransportKind::IoxEvent,
        TransportKind::IoxHybrid,
        TransportKind::UdsBlocking,
        TransportKind::UdsSpin,
        TransportKind::UdpBlocking,
    ];

    /// The name used on the command line and in the report.
    pub fn name(self) -> &'static str {
        match self {
            TransportKind::IoxBusy => "iceoryx2-busy",
            TransportKind::IoxEvent => "iceoryx2-event",
            TransportKind::IoxHybrid => "iceoryx2-hybrid",
            TransportKind::UdsBlocking => "uds-blocking",
            TransportKind::UdsSpin => "uds-busy-poll",
            TransportKind::UdpBlocking => "udp-blocking",
        }
    }

    /// The transport named `s`.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }
}

/// What the peer does with a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerRole {
    /// Answer at once with a fixed command (the round-trip floor).
    Ping,
    /// Run the controller on it (the lockstep loop).
    Loop,
}

impl PeerRole {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PeerRole::Ping => "ping",
            PeerRole::Loop => "loop",
        }
    }
}

/// A message that travels as its own bytes over a socket.
///
/// # Safety
/// Implementors are `#[repr(C)]`, without padding bytes, and every bit
/// pattern of their size is a valid value (integers and floats only).
unsafe trait Wire: Copy {}
// SAFETY: repr(C), 12 x 8-byte fields + 2 x u32 (explicit `_reserved`), size asserted 104.
unsafe impl Wire for PlantState {}
// SAFETY: repr(C), 4 x 8-byte fields + 2 x u32, size asserted 40 in interfaces.
unsafe impl Wire for DipoleCommand {}

fn bytes_of<T: Wire>(v: &T) -> &[u8] {
    // SAFETY: `T: Wire` has no padding, so all size_of::<T>() bytes are initialised.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

fn from_bytes<T: Wire>(b: &[u8]) -> Option<T> {
    if b.len() != std::mem::size_of::<T>() {
        return None;
    }
    // SAFETY: the length matches and every bit pattern is a valid `T` (`Wire`);
    // read_unaligned copes with the buffer's alignment.
    Some(unsafe { std::ptr::read_unaligned(b.as_ptr().cast::<T>()) })
}

/// One end of a connection: sends `Tx`, receives `Rx`.
pub trait Endpoint<Tx, Rx> {
    /// Sends one message.
    fn send(&mut self, m: &Tx) -> Result<()>;
    /// Receives the next message, waiting at most [`PEER_TIMEOUT`].
    fn recv(&mut self) -> Result<Rx>;
}

/// An iceoryx2 end: the same [`ipc::Link`] plant-sim and fsw use.
pub struct IoxEnd<L> {
    link: L,
    _node: iceoryx2::node::Node<IpcService>,
}

impl Endpoint<PlantState, DipoleCommand> for IoxEnd<PlantLink> {
    fn send(&mut self, m: &PlantState) -> Result<()> {
        self.link
            .send(m)
            .map(|_| ())
            .map_err(|e| Error::failed("", e))
    }
    fn recv(&mut self) -> Result<DipoleCommand> {
        self.link
            .recv_timeout(PEER_TIMEOUT)
            .map_err(|e| Error::failed("", e))?
            .ok_or_else(|| Error::failed("", "no command from the peer within 5 s"))
    }
}

impl Endpoint<DipoleCommand, PlantState> for IoxEnd<FswLink> {
    fn send(&mut self, m: &DipoleCommand) -> Result<()> {
        self.link
            .send(m)
            .map(|_| ())
            .map_err(|e| Error::failed("", e))
    }
    fn recv(&mut self) -> Result<PlantState> {
        self.link
            .recv_timeout(PEER_TIMEOUT)
            .map_err(|e| Error::failed("", e))?
            .ok_or_else(|| Error::failed("", "no state from the driver within 5 s"))
    }
}

/// A datagram socket of either family.
pub enum Sock {
    /// Unix domain.
    Uds(UnixDatagram),
    /// UDP on the loopback interface.
    Udp(UdpSocket),
}

impl Sock {
    fn send(&self, b: &[u8]) -> std::io::Result<usize> {
        match self {
            Sock::Uds(s) => s.send(b),
            Sock::Udp(s) => s.send(b),
        }
    }
    fn recv(&self, b: &mut [u8]) -> std::io::Result<usize> {
        match self {
            Sock::Uds(s) => s.recv(b),
            Sock::Udp(s) => s.recv(b),
        }
    }
    fn configure(&self, spin: bool) -> std::io::Result<()> {
        match self {
            Sock::Uds(s) => {
                s.set_nonblocking(spin)?;
                s.set_read_timeout(Some(PEER_TIMEOUT))
            }
            Sock::Udp(s) => {
                s.set_nonblocking(spin)?;
                s.set_read_timeout(Some(PEER_TIMEOUT))
            }
        }
    }
}

/// A connected datagram socket end, blocking or busy-polled.
pub struct SockEnd {
    sock: Sock,
    spin: bool,
    buf: [u8; 128],
}

impl SockEnd {
    fn new(sock: Sock, spin: bool) -> Result<Self> {
        sock.configure(spin)
            .map_err(|e| Error::failed("socket setup", e))?;
        Ok(Self {
            sock,
            spin,
            buf: [0; 128],
        })
    }

    fn send_bytes(&mut self, b: &[u8]) -> Result<()> {
        loop {
            match self.sock.send(b) {
                Ok(_) => return Ok(()),
                Err(e) if e.kind() == ErrorKind::WouldBlock => std::hint::spin_loop(),
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::failed("socket send", e)),
            }
        }
    }

    fn recv_bytes(&mut self) -> Result<usize> {
        let start = Instant::now();
        let mut spins: u32 = 0;
        loop {
            match self.sock.recv(&mut self.buf) {
                Ok(n) => return Ok(n),
                Err(e) if e.kind() == ErrorKind::WouldBlock && self.spin => {
                    // The same back-off as interfaces' Link in WaitMode::BusyPoll.
                    spins = spins.wrapping_add(1);
                    if spins.is_multiple_of(64) {
                        if start.elapsed() > PEER_TIMEOUT {
                            return Err(Error::failed("", "socket peer silent for 5 s"));
                        }
                        std::thread::yield_now();
                    } else {
                        std::hint::spin_loop();
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Err(Error::failed("", "socket peer silent for 5 s"))
                }
                Err(e) => return Err(Error::failed("socket recv", e)),
            }
        }
    }
}

impl<Tx: Wire, Rx: Wire> Endpoint<Tx, Rx> for SockEnd {
    fn send(&mut self, m: &Tx) -> Result<()> {
        self.send_bytes(bytes_of(m))
    }
    fn recv(&mut self) -> Result<Rx> {
        let n = self.recv_bytes()?;
        from_bytes(&self.buf[..n]).ok_or_else(|| {
            Error::failed(
                "socket recv",
                format!("datagram of {n} bytes is not a message"),
            )
        })
    }
}

/// Where the driver listens, handed to the peer on its command line.
pub enum Rendezvous {
    /// iceoryx2 instance id.
    Instance(String),
    /// Unix socket path of the driver (the peer binds `<path>.peer`).
    Path(PathBuf),
    /// UDP port of the driver on 127.0.0.1.
    Port(u16),
}

impl Rendezvous {
    /// The `--addr` argument.
    pub fn arg(&self) -> String {
        match self {
            Rendezvous::Instance(s) => s.clone(),
            Rendezvous::Path(p) => p.display().to_string(),
            Rendezvous::Port(p) => p.to_string(),
        }
    }
}

/// The driver's (plant's) end before the peer has connected.
pub enum PlantBinding {
    /// iceoryx2: the link is open, the peer opens its own (boxed: a link is 3 kB).
    Iox(Box<IoxEnd<PlantLink>>),
    /// A socket bound and waiting for the peer's hello datagram.
    Sock(Sock, bool),
}

/// Opens the driver's end of `kind` in `dir` (for socket paths) and says where it is.
pub fn bind_plant(kind: TransportKind, dir: &Path) -> Result<(PlantBinding, Rendezvous)> {
    match kind {
        TransportKind::IoxBusy | TransportKind::IoxEvent | TransportKind::IoxHybrid => {
            let instance = crate::launcher::instance::instance_id_with("bench");
            let node = ipc::node(&format!("fluxpin-bench-plant-{instance}"))
                .map_err(|e| Error::failed("", e))?;
            let mode = wait_mode(kind);
            let link =
                PlantLink::plant(&node, &instance, mode).map_err(|e| Error::failed("", e))?;
            Ok((
                PlantBinding::Iox(Box::new(IoxEnd { link, _node: node })),
                Rendezvous::Instance(instance),
            ))
        }
        TransportKind::UdsBlocking | TransportKind::UdsSpin => {
            let path = dir.join(format!("{}.sock", crate::launcher::instance::instance_id()));
            let _ = std::fs::remove_file(&path);
            let s = UnixDatagram::bind(&path)
                .map_err(|e| Error::failed(path.display().to_string(), e))?;
            Ok((
                PlantBinding::Sock(Sock::Uds(s), kind == TransportKind::UdsSpin),
                Rendezvous::Path(path),
            ))
        }
        TransportKind::UdpBlocking => {
            let s = UdpSocket::bind("127.0.0.1:0").map_err(|e| Error::failed("udp bind", e))?;
            let port = s.local_addr().map_err(|e| Error::failed("", e))?.port();
            Ok((
                PlantBinding::Sock(Sock::Udp(s), false),
                Rendezvous::Port(port),
            ))
        }
    }
}

fn wait_mode(kind: TransportKind) -> WaitMode {
    match kind {
        TransportKind::IoxEvent => WaitMode::Event,
        TransportKind::IoxHybrid => WaitMode::Hybrid,
        _ => WaitMode::BusyPoll,
    }
}

/// The driver's connected end.
pub enum PlantEnd {
    /// iceoryx2 (boxed: a link is 3 kB).
    Iox(Box<IoxEnd<PlantLink>>),
    /// A socket.
    Sock(SockEnd),
}

impl Endpoint<PlantState, DipoleCommand> for PlantEnd {
    fn send(&mut self, m: &PlantState) -> Result<()> {
        match self {
            PlantEnd::Iox(e) => e.send(m),
            PlantEnd::Sock(e) => Endpoint::<PlantState, DipoleCommand>::send(e, m),
        }
    }
    fn recv(&mut self) -> Result<DipoleCommand> {
        match self {
            PlantEnd::Iox(e) => e.recv(),
            PlantEnd::Sock(e) => Endpoint::<PlantState, DipoleCommand>::recv(e),
        }
    }
}

/// Waits for the peer: iceoryx2 until it subscribes, a socket until its hello arrives.
pub fn accept_plant(b: PlantBinding) -> Result<PlantEnd> {
    let start = Instant::now();
    match b {
        PlantBinding::Iox(e) => {
            while e.link.subscriber_count() == 0 || !e.link.peer_present() {
                if start.elapsed() > PEER_TIMEOUT {
                    return Err(Error::failed(
                        "",
                        "the bench peer did not connect over iceoryx2 within 5 s",
                    ));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(PlantEnd::Iox(e))
        }
        PlantBinding::Sock(sock, spin) => {
            let mut hello = [0u8; 16];
            match &sock {
                Sock::Uds(s) => {
                    s.set_read_timeout(Some(PEER_TIMEOUT))
                        .map_err(|e| Error::failed("", e))?;
                    let (_, from) = s
                        .recv_from(&mut hello)
                        .map_err(|e| Error::failed("no hello from the bench peer", e))?;
                    let path = from
                        .as_pathname()
                        .ok_or_else(|| Error::failed("", "the bench peer's socket has no path"))?;
                    s.connect(path).map_err(|e| Error::failed("", e))?;
                }
                Sock::Udp(s) => {
                    s.set_read_timeout(Some(PEER_TIMEOUT))
                        .map_err(|e| Error::failed("", e))?;
                    let (_, from) = s
                        .recv_from(&mut hello)
                        .map_err(|e| Error::failed("no hello from the bench peer", e))?;
                    s.connect(from).map_err(|e| Error::failed("", e))?;
                }
            }
            Ok(PlantEnd::Sock(SockEnd::new(sock, spin)?))
        }
    }
}

/// The plant side of the lockstep loop: the far scenario's plant from its initial state,
/// cycled by plant-sim's own [`PlantCycle`] (the process's cycle, not a copy).
#[derive(Debug, Clone)]
pub struct LoopPlant {
    cycle: PlantCycle,
    mu_bar_am2: f64,
}

impl LoopPlant {
    /// The scenario's plant at t = 0, as plant-sim builds it.
    pub fn new(sc: &Scenario) -> Result<Self> {
        let cycle = PlantCycle::from_scenario(sc).map_err(|e| Error::failed("", e))?;
        Ok(Self {
            cycle,
            mu_bar_am2: sc.formation.mu_bar_am2,
        })
    }

    /// The state k as the plant publishes it.
    fn state(&mut self, k: u64) -> PlantState {
        let t_ns = k * self.cycle.period_ns();
        self.cycle.state(k, t_ns, 0)
    }

    /// One lockstep cycle k: publish state k, wait for command k, apply it, integrate
    /// to (k + 1) x period. Returns the command's dipole.
    pub fn cycle(
        &mut self,
        end: &mut impl Endpoint<PlantState, DipoleCommand>,
        k: u64,
    ) -> Result<f64> {
        let done = self
            .cycle
            .step(k, |s| {
                end.send(s)?;
                recv_answer(end, k)
            })
            .map_err(cycle_error)?;
        // A refused command holds the previous one, as plant-sim does.
        done.advanced
            .map_err(|e| Error::failed(format!("the plant left the model at cycle {k}"), e))?;
        Ok(done.cmd.mu_fp_am2)
    }

    /// One bare round trip k: the same state message out, its answer back, no physics.
    pub fn ping(
        &mut self,
        end: &mut impl Endpoint<PlantState, DipoleCommand>,
        k: u64,
        s: &mut PlantState,
    ) -> Result<()> {
        s.seq = k;
        s.t_ns = k * self.cycle.period_ns();
        end.send(s)?;
        recv_answer(end, k).map(|_| ())
    }

    /// The state the ping rounds send (the initial one).
    pub fn ping_state(&mut self) -> PlantState {
        self.state(0)
    }

    /// Tells the peer to exit (a state with `FLAG_END_OF_RUN`, needing no answer).
    pub fn finish(&mut self, end: &mut impl Endpoint<PlantState, DipoleCommand>, k: u64) {
        let t_ns = k * self.cycle.period_ns();
        let s = self.cycle.state(k, t_ns, PlantState::FLAG_END_OF_RUN);
        let _ = end.send(&s);
    }

    /// Integrates one period holding `mu_am2` (no transport: the in-process plant period).
    pub fn advance_only(&mut self, mu_am2: f64) -> Result<()> {
        let plant = self.cycle.plant_mut();
        let _ = plant.command(mu_am2);
        let t1 = plant.t_ns() + self.cycle.period_ns();
        self.cycle
            .plant_mut()
            .advance_to(t1)
            .map(|_| ())
            .map_err(|e| Error::failed("", e))
    }

    /// One closed-loop cycle k in this process: the same cycle, step and period, no IPC.
    pub fn in_process_cycle(&mut self, ctl: &mut Controller, k: u64) -> Result<()> {
        let t_k = k * self.cycle.period_ns();
        let done = self
            .cycle
            .step(k, |s| Ok::<_, Error>(ctl.step(Some(s), t_k)))
            .map_err(cycle_error)?;
        done.advanced
            .map(|_| ())
            .map_err(|e| Error::failed(format!("the plant left the model at cycle {k}"), e))
    }

    /// Simulated time, in seconds.
    pub fn t_s(&self) -> f64 {
        self.cycle.plant().t_ns() as f64 * 1e-9
    }

    /// The true separation now, in metres.
    pub fn rho_m(&self) -> f64 {
        self.cycle.plant().state()[2]
    }

    /// Feedforward dipole of the formation, in A m^2.
    pub fn mu_bar_am2(&self) -> f64 {
        self.mu_bar_am2
    }
}

/// A cycle that did not complete, as the bench's error.
fn cycle_error(e: CycleError<Error>) -> Error {
    match e {
        CycleError::Answer(e) => e,
        CycleError::ParamMismatch(m) => Error::failed("the peer flies another formation", m),
    }
}

fn recv_answer(
    end: &mut impl Endpoint<PlantState, DipoleCommand>,
    k: u64,
) -> Result<DipoleCommand> {
    loop {
        let c = end.recv()?;
        if c.seq == k {
            return Ok(c);
        }
    }
}

/// `sil __bench-peer --transport T --role ping|loop --addr A --scenario FILE`:
/// the fsw end of one bench pair. Returns the exit code.
pub fn peer_main(args: &[String]) -> i32 {
    match peer(args) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("sil __bench-peer: {e}");
            1
        }
    }
}

fn peer(args: &[String]) -> Result<()> {
    // Never outlive the bench: SIGKILL when the parent goes.
    // SAFETY: prctl(PR_SET_PDEATHSIG) takes a signal number and touches no memory.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
    }
    let mut transport = None;
    let mut role = None;
    let mut addr = None;
    let mut scenario = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let v = it
            .next()
            .ok_or_else(|| Error::missing("__bench-peer", format!("the value of {a}"), ""))?;
        match a.as_str() {
            "--transport" => transport = TransportKind::parse(v),
            "--role" => {
                role = match v.as_str() {
                    "ping" => Some(PeerRole::Ping),
                    "loop" => Some(PeerRole::Loop),
                    _ => None,
                }
            }
            "--addr" => addr = Some(v.clone()),
            "--scenario" => scenario = Some(PathBuf::from(v)),
            _ => {
                return Err(Error::unknown(
                    "__bench-peer",
                    format!("argument {a}"),
                    "--transport, --role, --addr, --scenario",
                ))
            }
        }
    }
    const AT: &str = "__bench-peer";
    let kind = transport.ok_or_else(|| Error::missing(AT, "--transport", "a known transport"))?;
    let role = role.ok_or_else(|| Error::missing(AT, "--role", "ping or loop"))?;
    let addr = addr.ok_or_else(|| Error::missing(AT, "--addr", ""))?;
    let sc = Scenario::from_file(&scenario.ok_or_else(|| Error::missing(AT, "--scenario", ""))?)?;
    let cfg = fsw_linux::config::controller_config(&sc).map_err(|e| Error::failed("", e))?;
    let ctl = Controller::new(&cfg).map_err(|e| Error::failed("", e))?;
    match kind {
        TransportKind::IoxBusy | TransportKind::IoxEvent | TransportKind::IoxHybrid => {
            let node = ipc::node(&format!("fluxpin-bench-fsw-{addr}"))
                .map_err(|e| Error::failed("", e))?;
            let link =
                FswLink::fsw(&node, &addr, wait_mode(kind)).map_err(|e| Error::failed("", e))?;
            serve(&mut IoxEnd { link, _node: node }, role, ctl, cfg.period_ns)
        }
        TransportKind::UdsBlocking | TransportKind::UdsSpin => {
            let me = PathBuf::from(format!("{addr}.peer"));
            let _ = std::fs::remove_file(&me);
            let s =
                UnixDatagram::bind(&me).map_err(|e| Error::failed(me.display().to_string(), e))?;
            s.connect(&addr)
                .map_err(|e| Error::failed(addr.to_string(), e))?;
            s.send(b"hello").map_err(|e| Error::failed("", e))?;
            let mut end = SockEnd::new(Sock::Uds(s), kind == TransportKind::UdsSpin)?;
            let r = serve(&mut end, role, ctl, cfg.period_ns);
            let _ = std::fs::remove_file(&me);
            r
        }
        TransportKind::UdpBlocking => {
            let s = UdpSocket::bind("127.0.0.1:0").map_err(|e| Error::failed("", e))?;
            s.connect(format!("127.0.0.1:{addr}"))
                .map_err(|e| Error::failed("", e))?;
            s.send(b"hello").map_err(|e| Error::failed("", e))?;
            serve(
                &mut SockEnd::new(Sock::Udp(s), false)?,
                role,
                ctl,
                cfg.period_ns,
            )
        }
    }
}

/// The fsw loop of the pair: answer every state until the end-of-run one.
fn serve(
    end: &mut impl Endpoint<DipoleCommand, PlantState>,
    role: PeerRole,
    mut ctl: Controller,
    period_ns: u64,
) -> Result<()> {
    let hash = ctl.housekeeping().param_hash;
    let mu_bar = ctl.gains().mu_bar_am2;
    loop {
        let s = end.recv()?;
        if s.flags & PlantState::FLAG_END_OF_RUN != 0 {
            return Ok(());
        }
        let cmd = match role {
            PeerRole::Ping => DipoleCommand {
                param_hash: hash,
                ..DipoleCommand::answering(&s, mu_bar, FswMode::Regulate)
            },
            // As fsw's Runner::lockstep_cycle: the state is judged at its simulated time.
            PeerRole::Loop => ctl.step(Some(&s), s.seq.saturating_mul(period_ns)),
        };
        end.send(&cmd)?;
    }
}
