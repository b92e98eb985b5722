//! UART0 on GP0 (TX) / GP1 (RX) at 115200 baud, 8N1, polled.

use embedded_io::Read;
use lynx_board::SerialLine;
use rp2040_hal::fugit::{HertzU32, RateExtU32};
use rp2040_hal::gpio::bank0::{Gpio0, Gpio1};
use rp2040_hal::gpio::{FunctionUart, Pin, PullDown};
use rp2040_hal::pac::{RESETS, UART0};
use rp2040_hal::uart::{DataBits, Enabled, StopBits, UartConfig, UartPeripheral};

/// The UART's pins: GP0 transmits, GP1 receives.
pub type UartPins = (
    Pin<Gpio0, FunctionUart, PullDown>,
    Pin<Gpio1, FunctionUart, PullDown>,
);

/// The board's serial line to the bench.
pub struct UartLine {
    uart: UartPeripheral<Enabled, UART0, UartPins>,
}

/// Why the UART could not be started.
pub type UartError = rp2040_hal::uart::Error;

impl UartLine {
    /// Starts UART0 at 115200 8N1 on `pins`, the peripheral clock running at `clock`.
    pub fn new(
        uart: UART0,
        pins: UartPins,
        resets: &mut RESETS,
        clock: HertzU32,
    ) -> Result<Self, UartError> {
        let config = UartConfig::new(115_200.Hz(), DataBits::Eight, None, StopBits::One);
        let uart = UartPeripheral::new(uart, pins, resets).enable(config, clock)?;
        Ok(UartLine { uart })
    }
}

impl SerialLine for UartLine {
    /// Waits for the next received byte. A byte received with an error (framing, parity,
    /// break, overrun) is dropped: its frame then fails its CRC and the bench sends it again.
    fn read_byte(&mut self) -> u8 {
        let mut byte = [0u8; 1];
        loop {
            if let Ok(1) = self.uart.read(&mut byte) {
                return byte[0];
            }
        }
    }

    /// Sends `bytes`, waiting for room.
    fn write_all(&mut self, bytes: &[u8]) {
        // A byte at a time through the HAL's blocking write, which cannot fail: a longer
        // write slices its buffer by what each attempt took, a panic site that links
        // `core::fmt`; over one byte the slicing is provably in range.
        for &b in bytes {
            self.uart.write_full_blocking(&[b]);
        }
    }
}
