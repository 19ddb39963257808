//! The Cortex-M4F entry point: stack painting, SysTick cycle counting,
//! semihosting output, and the session in a static.
//!
//! `unsafe` is needed here and only here: reading and writing the unused
//! stack below the stack pointer (painting), and handing out the statics
//! once from the single-threaded entry point.

use core::fmt::{self, Write};
use core::ptr::{addr_of, addr_of_mut};
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hio};

use firmware::replay::run;
use firmware::resolve::Resolve;
use firmware::script::Script;
use firmware::session::Session;

/// The word the free stack is painted with.
const PAINT: u32 = 0xC0FF_EE55;
/// Bytes under the stack pointer left unpainted while painting (the
/// painting loop's own frame and an exception frame).
const PAINT_MARGIN: usize = 256;
/// Argument of the SysTick calibration loop (`cortex_m::asm::delay`).
const CALIBRATION_LOOPS: u32 = 20_000_000;
/// SysTick reload: the 24-bit counter's full range.
const SYST_RELOAD: u32 = 0x00FF_FFFF;

/// Built at compile time: at run time its construction would need ~450 KB
/// of stack for temporaries (measured: frames of 223 KB, 128 KB, 106 KB).
static mut SESSION: Session = Session::new(0);
/// The in-flight re-solve's storage (QP input and ADMM, ~31 KB), beside
/// the node; built at compile time like the session.
static mut RESOLVE: Resolve = Resolve::new();
static SYST_WRAPS: AtomicU32 = AtomicU32::new(0);

extern "C" {
    static _stack_end: u32;
    static _stack_start: u32;
}

struct Semihosting(hio::HostStream);

impl Write for Semihosting {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.0.write_all(s.as_bytes()).map_err(|_| fmt::Error)
    }
}

fn stack_bounds() -> (usize, usize) {
    // Linker symbols: only their addresses are used.
    (
        addr_of!(_stack_end) as usize,
        addr_of!(_stack_start) as usize,
    )
}

/// Paints the free stack from its lowest address up to just below the
/// current stack pointer.
#[inline(never)]
fn paint_stack() {
    let (lo, _) = stack_bounds();
    let sp = cortex_m::register::msp::read() as usize - PAINT_MARGIN;
    let mut p = lo;
    while p < sp {
        // SAFETY: [lo, sp) is stack below the stack pointer: nothing lives
        // there, and no interrupt is enabled yet that could push into it.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Bytes of stack used since the painting: from the top down to the lowest
/// word that is no longer paint.
fn stack_used() -> usize {
    let (lo, hi) = stack_bounds();
    let mut p = lo;
    // SAFETY: reads of the stack region, which is mapped RAM.
    while p < hi && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    hi - p
}

fn start_cycle_counter(mut syst: SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(SYST_RELOAD);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
    // The counter reads 0 until its first reload, which would look like a
    // whole period gone by.
    while syst.cvr.read() == 0 {}
}

/// Core cycles since `start_cycle_counter`.
fn cycles() -> u64 {
    // SAFETY: read-only access to SysTick's current value register.
    let syst = unsafe { &*SYST::PTR };
    let per_wrap = u64::from(SYST_RELOAD) + 1;
    loop {
        let wraps = SYST_WRAPS.load(Ordering::Acquire);
        let before = syst.cvr.read();
        // A wrap whose exception has not run yet is pending, not counted.
        let pending = cortex_m::peripheral::SCB::is_pendst_pending();
        let current = syst.cvr.read();
        if SYST_WRAPS.load(Ordering::Acquire) != wraps || (!pending && current > before) {
            continue; // the exception ran, or the counter wrapped, meanwhile
        }
        let wraps = u64::from(wraps) + u64::from(pending);
        return wraps * per_wrap + u64::from(SYST_RELOAD - current);
    }
}

#[exception]
fn SysTick() {
    SYST_WRAPS.fetch_add(1, Ordering::AcqRel);
}

fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::bkpt();
    }
}

#[entry]
fn main() -> ! {
    let Ok(stdout) = hio::hstdout() else {
        exit(false)
    };
    let mut out = Semihosting(stdout);
    let Ok(script) = Script::parse(firmware::PAPER_CORRIDOR) else {
        let _ = writeln!(out, "firmware: bad replay script");
        exit(false)
    };
    let peripherals = cortex_m::Peripherals::take();
    // SAFETY: the only access to SESSION, once, from the entry point.
    let session = unsafe { &mut *addr_of_mut!(SESSION) };
    // SAFETY: the only access to RESOLVE, once, from the entry point.
    let resolve = unsafe { &mut *addr_of_mut!(RESOLVE) };
    paint_stack();
    let Some(p) = peripherals else { exit(false) };
    start_cycle_counter(p.SYST);
    // Calibration: cortex_m::asm::delay(n) runs n + 1 iterations of a
    // two-instruction loop (`subs; bne`).
    let start = cycles();
    cortex_m::asm::delay(CALIBRATION_LOOPS);
    let calibration = cycles() - start;
    let _ = writeln!(
        out,
        "# calibration: {} instructions = {calibration} SysTick cycles",
        2 * (u64::from(CALIBRATION_LOOPS) + 1)
    );
    resolve.calibration = Some((2 * (u64::from(CALIBRATION_LOOPS) + 1), calibration));
    let ok = run(session, resolve, &script, &mut out, Some(&mut cycles)).is_ok();
    let (lo, hi) = stack_bounds();
    let _ = writeln!(out, "# stack: {} B used of {} B", stack_used(), hi - lo);
    let _ = writeln!(out, "# total: {} cycles", cycles());
    exit(ok)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    if let Ok(stdout) = hio::hstdout() {
        let _ = writeln!(Semihosting(stdout), "firmware: panic: {info}");
    }
    exit(false)
}
