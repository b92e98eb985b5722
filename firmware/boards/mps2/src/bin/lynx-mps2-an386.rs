//! MPS2-AN386 (Cortex-M4F, single-precision FPU): the firmware in `f32`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use lynx_firmware::link::ScalarKind;

#[entry]
fn main() -> ! {
    lynx_board_mps2::run::<f32>(ScalarKind::F32)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    lynx_board_mps2::halt_on_panic(info)
}
