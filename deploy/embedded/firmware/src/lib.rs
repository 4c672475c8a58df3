//! Board support for QEMU's mps2-an386 (Cortex-M4F), and what the firmware and its
//! on-target tests share.
//!
//! This module owns the peripherals the firmware uses, by register (no vendor HAL: the
//! CMSDK peripherals of the MPS2 are three registers each):
//! - [`host_link`]: the link to the host, chosen at boot from the semihosting command
//!   line: two host files (FIFOs) through semihosting, a whole buffer per call, when the
//!   launcher names them; else [`uart`].
//! - [`uart`]: CMSDK APB UART0 at 0x4000_4000 (a QEMU chardev), the link a real board
//!   has. The receive interrupt (IRQ 0) fills a ring buffer; the main loop sleeps in
//!   `wfi`. QEMU 7.2 moves one byte per main-loop iteration through it (milliseconds per
//!   lockstep cycle; BENCHMARKS.md), hence the semihosting link for PIL runs.
//! - [`icount`]: CMSDK APB timer 0 at 0x4000_0000 as an instruction counter. QEMU 7.2 has
//!   no DWT cycle counter; with `-icount shift=0` one guest instruction is 1 ns of virtual
//!   time and the 25 MHz timer ticks once per 40 **instructions** (not M4 cycles).
//! - [`stack`]: stack painting and the high-water mark.
//! - [`FORMATION`]: the formation the firmware was built for (build.rs).
#![deny(missing_docs)]
#![no_std]

include!(concat!(env!("OUT_DIR"), "/formation.rs"));

pub mod cases;

/// Golden bits of [`cases::CASES`], flown on the host at build time.
pub mod golden {
    include!(concat!(env!("OUT_DIR"), "/golden.rs"));
}

/// CMSDK APB UART0: polled transmit, interrupt-driven receive into a ring buffer.
pub mod uart {
    use core::ptr::{read_volatile, write_volatile};
    use core::sync::atomic::{AtomicU32, Ordering};

    const BASE: usize = 0x4000_4000;
    const DATA: *mut u32 = BASE as *mut u32;
    const STATE: *mut u32 = (BASE + 0x04) as *mut u32;
    const CTRL: *mut u32 = (BASE + 0x08) as *mut u32;
    const INTCLEAR: *mut u32 = (BASE + 0x0C) as *mut u32;
    const BAUDDIV: *mut u32 = (BASE + 0x10) as *mut u32;
    const STATE_TX_FULL: u32 = 1 << 0;
    const STATE_RX_FULL: u32 = 1 << 1;
    /// IRQ number of UART0 receive on the MPS2 (QEMU hw/arm/mps2.c).
    pub const RX_IRQ: u16 = 0;

    const RING: usize = 2048;
    static mut RX: [u8; RING] = [0; RING];
    /// Written by the interrupt only.
    static HEAD: AtomicU32 = AtomicU32::new(0);
    /// Written by the main loop only.
    static TAIL: AtomicU32 = AtomicU32::new(0);
    /// Bytes the interrupt could not store (ring full): counted, never silently lost.
    pub static OVERFLOWS: AtomicU32 = AtomicU32::new(0);

    /// The NVIC's view of an IRQ number.
    #[derive(Clone, Copy)]
    struct Irq(u16);
    // SAFETY: the number is a valid external interrupt of the MPS2.
    unsafe impl cortex_m::interrupt::InterruptNumber for Irq {
        fn number(self) -> u16 {
            self.0
        }
    }

    /// Enables transmit, receive and the receive interrupt.
    pub fn init() {
        // SAFETY: fixed MMIO registers of the CMSDK UART; QEMU needs BAUDDIV >= 16.
        unsafe {
            write_volatile(BAUDDIV, 16);
            write_volatile(CTRL, 0b1011); // TX enable, RX enable, RX interrupt enable
            cortex_m::peripheral::NVIC::unmask(Irq(RX_IRQ));
        }
    }

    /// Called from the interrupt (and from `read_byte` with interrupts masked): moves
    /// received bytes into the ring.
    pub fn on_rx_interrupt() {
        // SAFETY: MMIO; RX is written at HEAD only here, never re-entered (single producer).
        unsafe {
            // Clear first, then drain: a byte that lands after the last read raises the
            // interrupt again instead of waiting, unseen, in a full RX register.
            write_volatile(INTCLEAR, 0b10);
            while read_volatile(STATE) & STATE_RX_FULL != 0 {
                let b = read_volatile(DATA) as u8;
                let h = HEAD.load(Ordering::Relaxed);
                if h.wrapping_sub(TAIL.load(Ordering::Acquire)) as usize >= RING {
                    OVERFLOWS.fetch_add(1, Ordering::Relaxed);
                } else {
                    (*core::ptr::addr_of_mut!(RX))[h as usize % RING] = b;
                    HEAD.store(h.wrapping_add(1), Ordering::Release);
                }
            }
        }
    }

    /// The next received byte, sleeping (`wfi`) until one arrives.
    pub fn read_byte() -> u8 {
        loop {
            if let Some(b) = try_read_byte() {
                return b;
            }
            // Interrupts masked between the check and wfi: a byte that arrives in
            // between still wakes the core (wfi wakes on a pending interrupt).
            cortex_m::interrupt::free(|_| {
                // Belt and braces against a lost edge: drain the register ourselves.
                on_rx_interrupt();
                if HEAD.load(Ordering::Acquire) == TAIL.load(Ordering::Relaxed) {
                    cortex_m::asm::wfi();
                }
            });
        }
    }

    /// The next received byte, if any.
    pub fn try_read_byte() -> Option<u8> {
        let t = TAIL.load(Ordering::Relaxed);
        if HEAD.load(Ordering::Acquire) == t {
            return None;
        }
        // SAFETY: the slot at TAIL was published by the interrupt's Release store.
        let b = unsafe { (*core::ptr::addr_of!(RX))[t as usize % RING] };
        TAIL.store(t.wrapping_add(1), Ordering::Release);
        Some(b)
    }

    /// Sends bytes, waiting while the transmit register is full.
    pub fn write(bytes: &[u8]) {
        for &b in bytes {
            // SAFETY: MMIO registers of the UART.
            unsafe {
                while read_volatile(STATE) & STATE_TX_FULL != 0 {}
                write_volatile(DATA, u32::from(b));
            }
        }
    }
}

/// The link to the host: the same framed bytes over one of two transports.
///
/// `sil run --fsw-target qemu` names two host FIFOs on the semihosting command line
/// (`fluxpin-board TO_BOARD FROM_BOARD`): the board opens them with SYS_OPEN (QEMU
/// `target=native` opens the host paths) and moves whole buffers with SYS_READ/SYS_WRITE,
/// one host syscall per call, the core halted in the debugger while it waits. Without
/// them (another launcher, `FLUXPIN_BOARD_LINK=uart`) the link is [`super::uart`].
pub mod host_link {
    use core::sync::atomic::{AtomicU8, AtomicUsize, Ordering};
    use cortex_m_semihosting::{nr, syscall};

    /// How this boot talks to the host.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Transport {
        /// CMSDK UART0 (a QEMU chardev, or a real board's serial line).
        Uart,
        /// Two host files through semihosting (QEMU only).
        Semihosting,
    }

    const UART: u8 = 0;
    const SEMIHOSTING: u8 = 1;
    static CHOSEN: AtomicU8 = AtomicU8::new(UART);
    static IN_FD: AtomicUsize = AtomicUsize::new(0);
    static OUT_FD: AtomicUsize = AtomicUsize::new(0);
    const RX_BYTES: usize = 512;
    const PATH_BYTES: usize = 256;
    /// Received, not yet taken: `RX[at..len]`. Main loop only (no interrupt reads it).
    static mut RX: [u8; RX_BYTES] = [0; RX_BYTES];
    static RX_AT: AtomicUsize = AtomicUsize::new(0);
    static RX_LEN: AtomicUsize = AtomicUsize::new(0);

    /// SYS_OPEN of a NUL-terminated `path` (its length without the NUL), or None.
    fn open(path: &[u8], mode: usize) -> Option<usize> {
        // SAFETY: a semihosting OPEN of a NUL-terminated buffer that outlives the call.
        let fd = unsafe { syscall!(OPEN, path.as_ptr(), mode, path.len() - 1) };
        (fd as isize != -1).then_some(fd)
    }

    /// Chooses the transport from the semihosting command line and opens it. The opens
    /// block until the bridge has its ends open (a FIFO opens when both ends do).
    pub fn init() -> Transport {
        let mut line = [0u8; 2 * PATH_BYTES + 32];
        let mut block = [line.as_mut_ptr() as usize, line.len() - 1];
        // SAFETY: GET_CMDLINE writes at most block[1] bytes to the buffer and the length
        // back into the block, both on our stack for the call; the block is passed as a
        // pointer (not `&`) and read back volatile, since the host writes it.
        let n = unsafe {
            let r = cortex_m_semihosting::syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize);
            if r == 0 {
                core::ptr::read_volatile(&block[1]).min(line.len() - 1)
            } else {
                0
            }
        };
        let end = line[..n].iter().position(|&b| b == 0).unwrap_or(n);
        let mut words = line[..end].split(|&b| b == b' ').filter(|w| !w.is_empty());
        let (_, to_board, from_board) = (words.next(), words.next(), words.next());
        if let (Some(i), Some(o)) = (to_board, from_board) {
            if i.len() < PATH_BYTES && o.len() < PATH_BYTES {
                let (mut ip, mut op) = ([0u8; PATH_BYTES], [0u8; PATH_BYTES]);
                ip[..i.len()].copy_from_slice(i);
                op[..o.len()].copy_from_slice(o);
                if let (Some(fi), Some(fo)) = (
                    open(&ip[..=i.len()], nr::open::R_BINARY),
                    open(&op[..=o.len()], nr::open::W_TRUNC_BINARY),
                ) {
                    IN_FD.store(fi, Ordering::Relaxed);
                    OUT_FD.store(fo, Ordering::Relaxed);
                    CHOSEN.store(SEMIHOSTING, Ordering::Relaxed);
                    return Transport::Semihosting;
                }
            }
        }
        super::uart::init();
        Transport::Uart
    }

    /// The transport [`init`] chose.
    pub fn transport() -> Transport {
        match CHOSEN.load(Ordering::Relaxed) {
            SEMIHOSTING => Transport::Semihosting,
            _ => Transport::Uart,
        }
    }

    /// The next received byte; waits (halted in the debugger, or in `wfi`) until the host
    /// sends. The host closing the semihosting link ends the run: nobody is left to fly for.
    pub fn read_byte() -> u8 {
        if transport() == Transport::Uart {
            return super::uart::read_byte();
        }
        loop {
            let (at, len) = (
                RX_AT.load(Ordering::Relaxed),
                RX_LEN.load(Ordering::Relaxed),
            );
            if at < len {
                // SAFETY: RX is touched by the main loop only.
                let b = unsafe { (*core::ptr::addr_of!(RX))[at] };
                RX_AT.store(at + 1, Ordering::Relaxed);
                return b;
            }
            let p = core::ptr::addr_of_mut!(RX) as *mut u8;
            // SAFETY: READ writes at most RX_BYTES bytes into RX, which nothing else holds.
            let not_read = unsafe { syscall!(READ, IN_FD.load(Ordering::Relaxed), p, RX_BYTES) };
            let got = RX_BYTES.saturating_sub(not_read);
            if got == 0 {
                cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
            }
            RX_AT.store(0, Ordering::Relaxed);
            RX_LEN.store(got, Ordering::Relaxed);
        }
    }

    /// Sends bytes; returns when the host has all of them (or refused the rest: the
    /// bridge then misses a reply, and counts it).
    pub fn write(bytes: &[u8]) {
        if transport() == Transport::Uart {
            return super::uart::write(bytes);
        }
        let fd = OUT_FD.load(Ordering::Relaxed);
        let mut rest = bytes;
        while !rest.is_empty() {
            // SAFETY: a semihosting WRITE of a live buffer.
            let not_written = unsafe { syscall!(WRITE, fd, rest.as_ptr(), rest.len()) };
            if not_written >= rest.len() {
                return;
            }
            rest = &rest[rest.len() - not_written..];
        }
    }

    /// Bytes the link lost on the board side (the UART's ring overflowed).
    pub fn overflows() -> u32 {
        super::uart::OVERFLOWS.load(Ordering::Relaxed)
    }
}

/// CMSDK APB timer 0 as an instruction counter (see the module doc).
pub mod icount {
    use core::ptr::{read_volatile, write_volatile};
    const BASE: usize = 0x4000_0000;
    const CTRL: *mut u32 = BASE as *mut u32;
    const VALUE: *mut u32 = (BASE + 0x04) as *mut u32;
    const RELOAD: *mut u32 = (BASE + 0x08) as *mut u32;
    /// Guest instructions per timer tick: 1 ns per instruction (-icount shift=0), 25 MHz.
    pub const INSTRUCTIONS_PER_TICK: u64 = 40;

    /// Starts the free-running down-counter from 0xFFFF_FFFF.
    pub fn init() {
        // SAFETY: fixed MMIO registers of the CMSDK timer.
        unsafe {
            write_volatile(CTRL, 0);
            write_volatile(RELOAD, u32::MAX);
            write_volatile(VALUE, u32::MAX);
            write_volatile(CTRL, 1);
        }
    }

    /// The counter now (counts down).
    #[inline(always)]
    pub fn now() -> u32 {
        // SAFETY: MMIO read.
        unsafe { read_volatile(VALUE) }
    }

    /// Instructions between two readings (`since` first); wraps after 171 s of guest time.
    #[inline(always)]
    pub fn instructions_since(since: u32) -> u64 {
        u64::from(since.wrapping_sub(now())) * INSTRUCTIONS_PER_TICK
    }
}

/// Stack painting: a pattern below the stack pointer, and how deep it was overwritten.
pub mod stack {
    const PATTERN: u32 = 0xA5A5_5A5A;
    /// Bytes painted below the stack pointer at the time of painting.
    pub const PAINT_BYTES: usize = 256 * 1024;

    extern "C" {
        static _stack_start: u32;
        static __sheap: u32;
    }

    fn bounds() -> (usize, usize) {
        // Linker symbols of cortex-m-rt: only their addresses are taken.
        let (top, heap) = (
            core::ptr::addr_of!(_stack_start) as usize,
            core::ptr::addr_of!(__sheap) as usize,
        );
        (top, heap.max(top.saturating_sub(PAINT_BYTES)))
    }

    /// Paints from the bottom of the measured region up to just below the current frame.
    #[inline(never)]
    pub fn paint() {
        let (_, bottom) = bounds();
        let sp = cortex_m::register::msp::read() as usize - 64;
        let mut a = bottom & !3;
        while a < sp {
            // SAFETY: free stack below the live frames and above the statics.
            unsafe { core::ptr::write_volatile(a as *mut u32, PATTERN) };
            a += 4;
        }
    }

    /// Bytes of stack used at most since the last [`paint`] (from the top of the stack).
    pub fn high_water_bytes() -> u32 {
        let (top, bottom) = bounds();
        let mut a = bottom & !3;
        // SAFETY: reads of the painted region.
        while a < top && unsafe { core::ptr::read_volatile(a as *const u32) } == PATTERN {
            a += 4;
        }
        (top - a) as u32
    }
}
