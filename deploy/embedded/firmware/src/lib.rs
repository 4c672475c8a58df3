//! Board support for QEMU's mps2-an386 (Cortex-M4F), and what the firmware and its
//! on-target tests share.
//!
//! This module owns the peripherals the firmware uses, by register (no vendor HAL: the
//! CMSDK peripherals of the MPS2 are three registers each):
//! - [`uart`]: CMSDK APB UART0 at 0x4000_4000, the link to the host (QEMU chardev). The
//!   receive interrupt (IRQ 0) fills a ring buffer; the main loop sleeps in `wfi`.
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
