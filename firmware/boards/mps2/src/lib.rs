//! The Lynx firmware on QEMU's MPS2 boards, in lockstep with the test bench over one
//! serial line.
//!
//! UART0 carries everything ([`lynx_firmware::lockstep::one_line`]): the bench's requests
//! with the host bytes of each period, and the board's answers with the host and servo bytes
//! the firmware wrote. The run loop is [`lynx_board::run_one_line`], the one every board
//! shares; this crate adds the CMSDK UART as its [`SerialLine`] and SysTick as its
//! [`CycleClock`].
//!
//! One line rather than three UARTs (host link, servo port, clock line), although QEMU
//! offers three: a real board has one serial port, and a single lockstep protocol means
//! the emulated boards test the very code a real board runs. The cost is still taken around
//! [`Firmware::poll`] alone, and the tick costs of the shipped scenarios stayed those of the
//! three-UART images but for at most one instruction a tick on the M0 and 18 on the M4F
//! (the compiler's placement of the call's argument moves around the clock readings).
//!
//! The cost is in instructions. QEMU runs the boards with `-icount shift=7`: every
//! instruction advances the virtual clock by 2^7 ns, and SysTick counts that clock at the
//! board's 25 MHz, 3.2 counts per instruction, exactly repeatable from run to run.
//!
//! [`Firmware::poll`]: lynx_firmware::firmware::Firmware::poll
#![no_std]

pub mod uart;

use cortex_m::peripheral::syst::SystClkSource;
use lynx_board::{BoardResources, CycleClock, SerialLine};
use lynx_firmware::link::ScalarKind;
use lynx_firmware::scalar::Real;

use uart::{UART0, Uart};

/// SysTick counts per instruction under `-icount shift=7` on a 25 MHz board, as a ratio:
/// 128 ns * 25 MHz = 3.2 = 16 / 5.
const COUNTS_PER_INSTRUCTION: (u64, u64) = (16, 5);

/// Instructions that `counts` SysTick counts stand for, rounded to the nearest.
fn instructions(counts: u32) -> u32 {
    let (num, den) = COUNTS_PER_INSTRUCTION;
    ((u64::from(counts) * den + num / 2) / num) as u32
}

/// SysTick as the board's cycle counter: a count that increases and wraps at 2^32. SysTick
/// counts down over 24 bits; shifted into the top bits, wrapping differences come out
/// right across a reload, 256 times the counts.
pub struct SysTick;

impl CycleClock for SysTick {
    fn now() -> u32 {
        (0x00FF_FFFF - cortex_m::peripheral::SYST::get_current()) << 8
    }

    fn instructions(&self, delta: u32) -> u32 {
        instructions(delta >> 8)
    }
}

impl SerialLine for Uart {
    fn read_byte(&mut self) -> u8 {
        Uart::read_byte(self)
    }

    fn write_all(&mut self, bytes: &[u8]) {
        Uart::write_all(self, bytes)
    }
}

/// Bytes of the stack region: RAM above the statics (from the linker's symbols).
fn stack_size() -> u32 {
    cortex_m_stack::stack_size()
}

/// Most stack bytes in use since boot (the painted stack's high-water mark).
fn stack_peak() -> u32 {
    stack_size().saturating_sub(cortex_m_stack::stack_painted())
}

/// A fault (bad address, undefined instruction...) stops the board with a message instead
/// of the default handler's silent loop. A stack overflowing RAM cannot get here: the core
/// locks up, and the bench reports a board that stopped answering.
#[cortex_m_rt::exception]
unsafe fn HardFault(frame: &cortex_m_rt::ExceptionFrame) -> ! {
    halt(&lynx_board::fault_text(frame.pc()))
}

/// Stops the board with `message` in a panic frame on the line (the bench shows it) and
/// exits QEMU.
pub fn halt(message: &str) -> ! {
    lynx_board::send_panic(&mut Uart::new(UART0), message);
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Halts with the panic's location and static message ([`lynx_board::panic_text`]).
pub fn halt_on_panic(info: &core::panic::PanicInfo<'_>) -> ! {
    halt(&lynx_board::panic_text(info))
}

/// Runs the firmware in scalar `T` forever: boot, then one poll per period of the bench.
pub fn run<T: Real>(scalar: ScalarKind) -> ! {
    // Paint the unused stack first so the high-water mark covers everything after boot.
    cortex_m_stack::repaint_stack();
    let Some(mut core) = cortex_m::Peripherals::take() else {
        halt("core peripherals taken twice")
    };
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(0x00FF_FFFF);
    core.SYST.clear_current();
    core.SYST.enable_counter();
    lynx_board::run_one_line::<T, _, _>(
        Uart::new(UART0),
        SysTick,
        scalar,
        BoardResources {
            stack_size,
            stack_peak,
        },
    )
}
