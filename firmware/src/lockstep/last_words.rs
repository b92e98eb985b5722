//! A board's last words: the text of a panic or a hard fault, for the `X` frame, written
//! without `core::fmt`. The formatting machinery is about 3 KB of flash on a Cortex-M0, and
//! the board needs it nowhere else.

use core::panic::Location;

use heapless::String;

/// What a panic says when its message was formatted at run time: only static messages are
/// kept, as formatting them would link `core::fmt`.
pub const FORMATTED_MESSAGE: &str = "(formatted message not kept on the board)";

/// `panic at FILE:LINE:COLUMN: MESSAGE`, cut to `N` bytes: the start says where it happened.
/// `message` is the panic's static message, if it has one (`PanicMessage::as_str`).
pub fn panic_text<const N: usize>(
    location: Option<&Location<'_>>,
    message: Option<&str>,
) -> String<N> {
    let mut text = String::new();
    push(&mut text, "panic at ");
    match location {
        Some(at) => {
            push(&mut text, at.file());
            push(&mut text, ":");
            push_decimal(&mut text, at.line());
            push(&mut text, ":");
            push_decimal(&mut text, at.column());
        }
        None => push(&mut text, "an unknown place"),
    }
    push(&mut text, ": ");
    push(&mut text, message.unwrap_or(FORMATTED_MESSAGE));
    text
}

/// `hard fault at pc 0x` and the eight hex digits of `pc`, cut to `N` bytes.
pub fn fault_text<const N: usize>(pc: u32) -> String<N> {
    let mut text = String::new();
    push(&mut text, "hard fault at pc 0x");
    for shift in (0..8).rev() {
        let digit = (pc >> (4 * shift)) & 0xf;
        let c = char::from_digit(digit, 16).unwrap_or('?');
        if text.push(c).is_err() {
            break;
        }
    }
    text
}

/// Appends as much of `s` as fits, whole characters only.
fn push<const N: usize>(text: &mut String<N>, s: &str) {
    for c in s.chars() {
        if text.push(c).is_err() {
            return;
        }
    }
}

/// Appends `n` in decimal, as much as fits.
fn push_decimal<const N: usize>(text: &mut String<N>, n: u32) {
    // u32::MAX has ten digits.
    let mut digits = [0u8; 10];
    let mut len = 0;
    let mut rest = n;
    for slot in digits.iter_mut() {
        *slot = (rest % 10) as u8;
        rest /= 10;
        len += 1;
        if rest == 0 {
            break;
        }
    }
    for &d in digits.get(..len).unwrap_or(&[]).iter().rev() {
        if text.push(char::from(b'0' + d)).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::string::ToString;

    #[test]
    fn a_panic_says_where_and_its_static_message() {
        let at = Location::caller();
        let text: String<200> = panic_text(Some(at), Some("attempt to divide by zero"));
        let want = [
            "panic at ",
            at.file(),
            ":",
            &at.line().to_string(),
            ":",
            &at.column().to_string(),
            ": attempt to divide by zero",
        ]
        .concat();
        assert_eq!(text.as_str(), want);
        let text: String<200> = panic_text(None, None);
        assert_eq!(
            text.as_str(),
            "panic at an unknown place: (formatted message not kept on the board)"
        );
    }

    #[test]
    fn numbers_are_written_in_full() {
        for n in [0, 7, 10, 4_294_967_295u32, 1_000_000_001] {
            let mut text: String<16> = String::new();
            push_decimal(&mut text, n);
            assert_eq!(text.as_str(), n.to_string());
        }
        let text: String<32> = fault_text(0x0001_a2ff);
        assert_eq!(text.as_str(), "hard fault at pc 0x0001a2ff");
    }

    #[test]
    fn a_long_text_is_cut_at_the_capacity() {
        let text: String<12> = panic_text(None, Some("x"));
        assert_eq!(text.as_str(), "panic at an ");
        let text: String<20> = fault_text(0xdead_beef);
        assert_eq!(text.as_str(), "hard fault at pc 0xd");
        let mut short: String<3> = String::new();
        push_decimal(&mut short, 123_456);
        assert_eq!(short.as_str(), "123");
    }
}
