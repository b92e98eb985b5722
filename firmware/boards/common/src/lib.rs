//! What every board image of the Lynx firmware shares: the lockstep with the test bench
//! over one serial line ([`lynx_firmware::lockstep::one_line`]).
//!
//! A board crate supplies its serial line ([`SerialLine`]) and a cycle counter
//! ([`CycleClock`]), and hands them to [`run_one_line`], which runs the firmware: it waits
//! for the bench's requests, answers a repeated request from its cache instead of polling
//! twice, starts a fresh firmware on [`ToBoard::Hello`] (a real board may have booted long
//! before the bench opened the line), and measures each [`Firmware::poll`] with the clock.
//!
//! Differences from the sketch both sides agreed on: [`CycleClock::now`] takes no `self`,
//! because the firmware's stopwatch takes a plain function
//! ([`lynx_firmware::stopwatch::Clock`]); and [`send_panic`] writes the panic frame without
//! halting, for a board that stops another way (QEMU's boards exit the emulator).
#![no_std]

use lynx_firmware::firmware::{Firmware, InitError, TxBuffer};
use lynx_firmware::link::ScalarKind;
use lynx_firmware::lockstep::one_line::{
    AnswerCache, LineDecoder, Request, request_frame_len, write_answer, write_panic,
};
use lynx_firmware::lockstep::{ToBench, ToBoard, last_words};
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::scalar::Real;
use lynx_firmware::servo::Calibration;

/// Most host bytes one period may carry (a Load is one frame of at most 231 bytes, a Tick
/// about 30).
pub const RX_CAPACITY: usize = 512;
/// Room for the host link's replies of one period (a Status is about 80 bytes).
pub const HOST_TX_CAPACITY: usize = 512;
/// Room for the servo commands of one period (a group move of six channels is about 60
/// bytes, a hold six `STOP`s).
pub const SERVO_TX_CAPACITY: usize = 256;
/// Longest request frame on the line: a period with [`RX_CAPACITY`] host bytes.
pub const REQUEST_FRAME_CAPACITY: usize = request_frame_len(RX_CAPACITY);
/// Longest panic message sent; a longer one is cut (its start says where it happened).
pub const MAX_PANIC_LEN: usize = 200;

/// One serial line of a board, polled.
pub trait SerialLine {
    /// Waits for the next byte.
    fn read_byte(&mut self) -> u8;
    /// Sends `bytes`, waiting for room as needed.
    fn write_all(&mut self, bytes: &[u8]);
}

/// A free-running cycle counter of the board (SysTick shifted, or a timer).
pub trait CycleClock {
    /// A count that increases and wraps at 2^32. No `self`: the firmware's stopwatch takes
    /// it as a plain function.
    fn now() -> u32;
    /// Instructions (or cycles) that a wrapping difference of [`CycleClock::now`] readings
    /// stands for.
    fn instructions(&self, delta: u32) -> u32;
}

/// What a board tells the bench about itself.
#[derive(Debug, Clone, Copy)]
pub struct BoardResources {
    /// Bytes reserved for the stack.
    pub stack_size: fn() -> u32,
    /// Most stack bytes ever in use since boot.
    pub stack_peak: fn() -> u32,
}

/// The firmware that was built; halts when the built-in robot description or calibration
/// was refused (a build error, not a run-time one).
fn built<'a, T: Real, L: SerialLine>(
    built: &'a mut Result<Firmware<T>, InitError>,
    line: &mut L,
) -> &'a mut Firmware<T> {
    match built {
        Ok(f) => f,
        Err(_) => halt_one_line(
            line,
            "the built-in robot description or calibration was refused",
        ),
    }
}

/// Replaces `firmware` with a fresh one at power-up. Out of line: the fresh firmware is
/// built in this function's frame and moved, and that 2 KiB must not sit in the run loop's
/// frame under every poll.
#[inline(never)]
fn rebuild<T: Real, L: SerialLine, C: CycleClock>(
    firmware: &mut Result<Firmware<T>, InitError>,
    line: &mut L,
    scalar: ScalarKind,
) {
    *firmware = build::<T>(scalar);
    built(firmware, line).set_clock(C::now);
}

/// A fresh firmware at power-up.
fn build<T: Real>(scalar: ScalarKind) -> Result<Firmware<T>, InitError> {
    Firmware::<T>::new(&RobotDescription::LYNX, &Calibration::LEGEND, scalar)
}

/// Runs the firmware in scalar `T` forever, the lockstep multiplexed over `line`.
pub fn run_one_line<T: Real, L: SerialLine, C: CycleClock>(
    mut line: L,
    clock: C,
    scalar: ScalarKind,
    resources: BoardResources,
) -> ! {
    // Used where it was built: moving the 2 KiB state out of the Result would put a second
    // copy on the stack.
    let mut firmware = build::<T>(scalar);
    built(&mut firmware, &mut line).set_clock(C::now);
    // Untouched since power-up: a Hello needs no second build (nor its stack).
    let mut fresh = true;
    let mut decoder = LineDecoder::<REQUEST_FRAME_CAPACITY>::new();
    let mut cache = AnswerCache::new();
    // The firmware encodes its frames straight into these (`ByteSink::write_in_place`).
    let mut host_out: TxBuffer<HOST_TX_CAPACITY> = TxBuffer::new();
    let mut servo_out: TxBuffer<SERVO_TX_CAPACITY> = TxBuffer::new();
    loop {
        // Noise and spoilt frames are dropped: the bench sends its request again.
        let Some(Ok(frame)) = decoder.push(line.read_byte()) else {
            continue;
        };
        if let Some(again) = cache.replay(&frame) {
            // The output buffers still hold what that answer carried.
            send_answer(
                &mut line,
                frame.seq,
                again,
                host_out.as_slice(),
                servo_out.as_slice(),
            );
            continue;
        }
        let Ok(request) = Request::parse(frame.body) else {
            halt_one_line(&mut line, "one line: malformed request from the bench")
        };
        let answer = match request.message {
            ToBoard::Hello => {
                if !fresh {
                    rebuild::<T, L, C>(&mut firmware, &mut line, scalar);
                    fresh = true;
                }
                host_out.clear();
                servo_out.clear();
                ToBench::Ready {
                    scalar,
                    rx_capacity: RX_CAPACITY as u16,
                    stack_size: (resources.stack_size)(),
                }
            }
            ToBoard::Period { .. } => {
                fresh = false;
                // Where the decoder left them, word-aligned; the bench sends no more than
                // the RX_CAPACITY the board reports in Ready.
                let f = built(&mut firmware, &mut line);
                period(f, &clock, request.host, &mut host_out, &mut servo_out)
            }
            ToBoard::Resources => {
                host_out.clear();
                servo_out.clear();
                ToBench::Resources {
                    stack_peak: (resources.stack_peak)(),
                    stack_size: (resources.stack_size)(),
                }
            }
        };
        cache.remember(&frame, answer);
        send_answer(
            &mut line,
            frame.seq,
            answer,
            host_out.as_slice(),
            servo_out.as_slice(),
        );
    }
}

/// One period: the host bytes into [`Firmware::poll`], measured with the clock; what it
/// wrote is left in `host_out` and `servo_out`.
fn period<T: Real, C: CycleClock>(
    firmware: &mut Firmware<T>,
    clock: &C,
    host: &[u8],
    host_out: &mut TxBuffer<HOST_TX_CAPACITY>,
    servo_out: &mut TxBuffer<SERVO_TX_CAPACITY>,
) -> ToBench {
    host_out.clear();
    servo_out.clear();
    let before = C::now();
    firmware.poll(host, host_out, servo_out);
    let after = C::now();
    let cost = clock.instructions(after.wrapping_sub(before));
    firmware.set_tick_cost(cost);
    ToBench::PeriodEnd {
        host_len: host_out.len() as u16,
        servo_len: servo_out.len() as u16,
        cost,
        phases: firmware.phase_costs().map(|d| clock.instructions(d)),
    }
}

/// Writes the answer frame of request `seq` on `line`. Out of line: one copy of the line's
/// writes in the image, not one at each answer.
#[inline(never)]
fn send_answer<L: SerialLine>(line: &mut L, seq: u16, message: ToBench, host: &[u8], servo: &[u8]) {
    write_answer(seq, message, host, servo, |b| line.write_all(b));
}

/// Sends `message` (cut to [`MAX_PANIC_LEN`] bytes) as a panic frame on `line`.
pub fn send_panic<L: SerialLine>(line: &mut L, message: &str) {
    let text = message.as_bytes();
    let text = text.get(..MAX_PANIC_LEN).unwrap_or(text);
    // Sequence number 0: the bench takes a panic frame whatever it asked.
    write_panic(0, text, |b| line.write_all(b));
}

/// Sends `message` as the board's last words on the line (a panic frame), then answers
/// every frame that comes with it again, so a bench that opens the line later learns why
/// the board stopped.
pub fn halt_one_line<L: SerialLine>(line: &mut L, message: &str) -> ! {
    send_panic(line, message);
    loop {
        if line.read_byte() == 0 {
            send_panic(line, message);
        }
    }
}

/// A panic's message for [`halt_one_line`], cut to [`MAX_PANIC_LEN`] bytes (its start says
/// where it happened). Without `core::fmt`: a message formatted at run time is not kept
/// ([`last_words::panic_text`]).
pub fn panic_text(info: &core::panic::PanicInfo<'_>) -> heapless::String<MAX_PANIC_LEN> {
    last_words::panic_text(info.location(), info.message().as_str())
}

/// A hard fault's message for [`halt_one_line`]: where it happened.
pub fn fault_text(pc: u32) -> heapless::String<32> {
    last_words::fault_text(pc)
}
