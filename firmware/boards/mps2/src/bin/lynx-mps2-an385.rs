//! MPS2-AN385 run with the Cortex-M0 instruction set (thumbv6m, no FPU): the firmware in
//! I16F16 fixed point.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use lynx_firmware::link::ScalarKind;
use lynx_firmware::scalar::Fixed;

#[entry]
fn main() -> ! {
    lynx_board_mps2::run::<Fixed>(ScalarKind::Fixed)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    lynx_board_mps2::halt_on_panic(info)
}
