//! The softcatch core on an emulated Cortex-M7 (QEMU `mps2-an500`, FPv5 double-precision FPU).
//!
//! Replays every catch of the embedded recording tick by tick through `Catcher::step` and
//! prints over semihosting, per tick, the reading of the board's 32-bit CMSDK timer before and
//! after the step and the outputs; `mcu-replay` (host) runs QEMU with `-icount`, where the
//! virtual clock advances by a fixed time per executed instruction, turns the readings into
//! instruction counts and compares the outputs with the host's. Lines:
//! - `C <ticks>`: an empty timed region (the timer reads' own cost, subtracted by the host);
//! - `B <method code> <ticks in the catch>`: a catch begins;
//! - `T <tick> <timer ticks> <phase> <status> <τ₁ … τ₇ as f64 bit patterns in hex>`;
//! - `S <name>=<bytes> …`: the sections' sizes and the stack's high-water marks;
//! - `E <reason>`: the replay failed.
//!
//! The catcher lives in `.bss`. The stack is painted before each catcher's construction and
//! again before its ticks: `stack_init` is the whole stack's high-water mark through the
//! construction, `stack_main` the depth at the step's call (this harness's own frame, which
//! holds the recording's model and the constructed catcher in passing), and `stack_step` the
//! most the step used below it.
#![no_std]
#![no_main]
#![allow(unsafe_code)] // memory-mapped timer registers, linker symbols, the catcher's static slot

use core::fmt::Write as _;
use core::mem::MaybeUninit;
use core::sync::atomic::{Ordering, compiler_fence};

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprint};
use panic_semihosting as _;
use softcatch_core::catcher::{Catcher, Phase, Status, TickInput, TickOutput};
use softcatch_replay::{Recording, method_code};

const RECORDING_LEN: usize = include_bytes!(concat!(env!("OUT_DIR"), "/recording.bin")).len();

/// The recording, in PSRAM (`memory.x`).
#[unsafe(link_section = ".replay")]
static RECORDING: [u8; RECORDING_LEN] = *include_bytes!(concat!(env!("OUT_DIR"), "/recording.bin"));

/// The catcher's slot, in `.bss`.
static mut CATCHER: MaybeUninit<Catcher> = MaybeUninit::uninit();

/// CMSDK APB timer 0 of the MPS2 (AN500 §3.4): a 32-bit down-counter at the 25 MHz SYSCLK.
const TIMER0: usize = 0x4000_0000;
const TIMER_CTRL: usize = TIMER0;
const TIMER_VALUE: usize = TIMER0 + 0x4;
const TIMER_RELOAD: usize = TIMER0 + 0x8;

/// The word the stack is painted with.
const PAINT: u32 = 0x5CA7_C4EE;

unsafe extern "C" {
    // From cortex-m-rt's `link.x`.
    static __stext: u8;
    static __etext: u8;
    static __srodata: u8;
    static __erodata: u8;
    static __sdata: u8;
    static __edata: u8;
    static __sbss: u8;
    static __ebss: u8;
    static __sheap: u8;
    static _stack_start: u8;
}

fn timer_start() {
    // SAFETY: the board's timer registers; nothing else uses timer 0.
    unsafe {
        core::ptr::write_volatile(TIMER_RELOAD as *mut u32, u32::MAX);
        core::ptr::write_volatile(TIMER_VALUE as *mut u32, u32::MAX);
        core::ptr::write_volatile(TIMER_CTRL as *mut u32, 1);
    }
}

#[inline(always)]
fn timer() -> u32 {
    // SAFETY: a read of the running timer's value register.
    let v = unsafe { core::ptr::read_volatile(TIMER_VALUE as *const u32) };
    compiler_fence(Ordering::SeqCst);
    v
}

/// The step, never inlined: the same call the host counts.
#[inline(never)]
fn counted_step(catcher: &mut Catcher, input: &TickInput, out: &mut TickOutput) -> Status {
    catcher.step(input, out)
}

/// Paints the free stack below the caller's frame (less a margin for this call's own frame).
#[inline(never)]
fn paint_stack() {
    let here = 0u32;
    let top = (&raw const here as usize).saturating_sub(256) & !3;
    let mut p = &raw const __sheap as usize;
    while p < top {
        // SAFETY: between the end of `.bss` and the live stack: memory nothing uses.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// The lowest stack address written since the last [`paint_stack`].
fn stack_low_water() -> usize {
    let (bottom, top) = (
        &raw const __sheap as usize,
        &raw const _stack_start as usize,
    );
    let mut p = bottom;
    // SAFETY: reads of the painted region.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    p
}

fn phase_code(phase: Phase) -> u8 {
    match phase {
        Phase::Idle => 0,
        Phase::PreCatch => 1,
        Phase::PostCatch => 2,
        Phase::Hold => 3,
        Phase::Fault => 4,
    }
}

/// One line, written in a single semihosting call.
fn line(args: core::fmt::Arguments<'_>) {
    let mut s: heapless::String<256> = heapless::String::new();
    if s.write_fmt(args).is_err() {
        s.clear();
        let _ = s.push_str("E line too long");
    }
    let _ = s.push('\n');
    hprint!("{}", s.as_str());
}

fn fail(args: core::fmt::Arguments<'_>) -> ! {
    line(format_args!("E {args}"));
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[entry]
fn main() -> ! {
    timer_start();
    let (a, b) = (timer(), timer());
    line(format_args!("C {}", a.wrapping_sub(b)));
    let recording = match Recording::parse(&RECORDING) {
        Ok(r) => r,
        Err(e) => fail(format_args!("{e}")),
    };
    let top = &raw const _stack_start as usize;
    let (mut stack_init, mut stack_step, mut stack_main) = (0, 0, 0);
    for catch in recording.catches() {
        paint_stack();
        let model = match recording.model() {
            Ok(m) => m,
            Err(e) => fail(format_args!("{e}")),
        };
        let catcher = match Catcher::new(catch.config(), model) {
            Ok(c) => {
                let slot = (&raw mut CATCHER).cast::<Catcher>();
                // SAFETY: the slot is written here only, and the last catch's borrow has ended
                // (a catcher owns no resources: overwriting one drops nothing).
                unsafe {
                    slot.write(c);
                    &mut *slot
                }
            }
            Err(e) => fail(format_args!("catcher: {e}")),
        };
        stack_init = stack_init.max(top - stack_low_water());
        line(format_args!(
            "B {} {}",
            method_code(catch.method),
            catch.len()
        ));
        paint_stack();
        // The step's own stack is what it uses below the stack pointer at its call.
        let sp = cortex_m::register::msp::read() as usize;
        stack_main = stack_main.max(top - sp);
        let mut out = TickOutput::default();
        for k in 0..catch.len() {
            let input = match catch.tick(k) {
                Some(Ok(i)) => i,
                Some(Err(e)) => fail(format_args!("tick {k}: {e}")),
                None => fail(format_args!("tick {k}: missing")),
            };
            let t0 = timer();
            let status = counted_step(catcher, &input, &mut out);
            let t1 = timer();
            let t = &out.torque;
            let bits = |i: usize| t[i].to_bits();
            line(format_args!(
                "T {k} {} {} {} {:x} {:x} {:x} {:x} {:x} {:x} {:x}",
                t0.wrapping_sub(t1),
                phase_code(out.phase),
                u8::from(status != Status::Nominal),
                bits(0),
                bits(1),
                bits(2),
                bits(3),
                bits(4),
                bits(5),
                bits(6)
            ));
        }
        stack_step = stack_step.max(sp.saturating_sub(stack_low_water()));
    }
    let size = |a: &u8, b: &u8| (b as *const u8 as usize) - (a as *const u8 as usize);
    // SAFETY: only the linker symbols' addresses are taken.
    let (text, rodata, data, bss) = unsafe {
        (
            size(&__stext, &__etext),
            size(&__srodata, &__erodata),
            size(&__sdata, &__edata),
            size(&__sbss, &__ebss),
        )
    };
    line(format_args!(
        "S text={text} rodata={rodata} data={data} bss={bss} \
         catcher={} stack_init={stack_init} stack_main={stack_main} stack_step={stack_step} \
         recording={RECORDING_LEN}",
        size_of::<Catcher>()
    ));
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}
