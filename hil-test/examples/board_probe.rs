use std::time::Duration;
fn main() {
    let mut b = lynx_hil::board::VirtualSsc32::new();
    b.feed(b"#0P1400\r");
    for _ in 0..40 { b.advance(Duration::from_millis(1)); }
    let mut target = 1400;
    let mut line = String::new();
    for k in 0..6 {
        target += 10;
        b.feed(format!("#0P{target}T20\r").as_bytes());
        for ms in 0..20 { b.advance(Duration::from_millis(1)); if ms % 5 == 0 || ms == 19 { line += &format!("{}:{} ", k*20+ms, b.pulse(0)); } }
    }
    println!("{line}");
}
