//! QEMU's log of every instruction a board executed: the options that record it, and the
//! program counters read back from it.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};

use super::windows::Profiler;

/// QEMU's options that log every executed instruction of the run to `log`: a block of one
/// instruction each (`-singlestep` before QEMU 8.1, the TCG accelerator's
/// `one-insn-per-tb` since), its execution logged (`-d exec`) and never chained past the log.
pub fn recording_options(version: (u32, u32), log: &Path) -> Vec<String> {
    let one_per_block = if version < (8, 1) {
        vec!["-singlestep".to_string()]
    } else {
        vec!["-accel".to_string(), "tcg,one-insn-per-tb=on".to_string()]
    };
    let mut options = one_per_block;
    options.extend(["-d".into(), "exec,nochain".into(), "-D".into()]);
    options.push(log.display().to_string());
    options
}

/// The version of `qemu-system-arm` on this machine, from `--version`'s first line
/// (`QEMU emulator version 7.2.22 (...)`).
pub fn qemu_version() -> Result<(u32, u32)> {
    let out = Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .context("running qemu-system-arm --version (apt-get install qemu-system-arm)")?;
    let text = String::from_utf8_lossy(&out.stdout);
    parse_version(&text).with_context(|| {
        format!(
            "reading QEMU's version from `{}`",
            text.lines().next().unwrap_or("")
        )
    })
}

fn parse_version(text: &str) -> Result<(u32, u32)> {
    let first = text.lines().next().unwrap_or("");
    let Some(number) = first
        .split_whitespace()
        .skip_while(|w| *w != "version")
        .nth(1)
    else {
        bail!("no `version <major>.<minor>` in it");
    };
    let mut parts = number.split('.').map(str::parse::<u32>);
    match (parts.next(), parts.next()) {
        (Some(Ok(major)), Some(Ok(minor))) => Ok((major, minor)),
        _ => bail!("`{number}` is not <major>.<minor>"),
    }
}

/// The program counter of one line of QEMU's `-d exec` log
/// (`Trace 0: 0x7f.. [00800400/000000c0/00000110/ff020201] Reset`): the second field of
/// the bracket. `None` for any other line.
pub fn trace_pc(line: &[u8]) -> Option<u64> {
    let rest = line.strip_prefix(b"Trace ")?;
    let open = rest.iter().position(|&b| b == b'[')?;
    let inside = &rest[open + 1..];
    let close = inside.iter().position(|&b| b == b']')?;
    let mut fields = inside[..close].split(|&b| b == b'/');
    fields.next()?;
    let pc = std::str::from_utf8(fields.next()?).ok()?;
    u64::from_str_radix(pc, 16).ok()
}

/// Feeds every instruction of the log at `path` to `profiler`; returns how many there were.
/// Fails on a log without instructions, or with one line per translated block rather than
/// per instruction (recorded without one instruction per block).
pub fn read(path: &Path, profiler: &mut Profiler<'_>) -> Result<u64> {
    let file = File::open(path).with_context(|| format!("opening the trace {}", path.display()))?;
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let mut line = Vec::with_capacity(256);
    let (mut instructions, mut sequential) = (0u64, 0u64);
    let mut previous = None;
    loop {
        line.clear();
        let n = reader
            .read_until(b'\n', &mut line)
            .with_context(|| format!("reading the trace {}", path.display()))?;
        if n == 0 {
            break;
        }
        let Some(pc) = trace_pc(&line) else { continue };
        instructions += 1;
        if previous.is_some_and(|p: u64| matches!(pc.wrapping_sub(p), 2 | 4)) {
            sequential += 1;
        }
        previous = Some(pc);
        profiler.step(pc);
    }
    if instructions == 0 {
        bail!(
            "{} has no `Trace` lines: record the run with `-d exec,nochain -D FILE`",
            path.display()
        );
    }
    // One instruction per block: most lines follow the one before. A log of whole blocks
    // has a line per branch target only.
    if sequential * 2 < instructions {
        bail!(
            "{} has one line per translated block, not per instruction ({sequential} of \
             {instructions} lines follow the one before): record it with `-singlestep` \
             (QEMU 8.1 and later: `-accel tcg,one-insn-per-tb=on`)",
            path.display()
        );
    }
    Ok(instructions)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::profile::windows::Functions;

    #[test]
    fn the_program_counter_is_the_brackets_second_field() {
        let line = b"Trace 0: 0x7f7580000100 [00800400/000000c0/00000110/ff020201] Reset\n";
        assert_eq!(trace_pc(line), Some(0xc0));
        let wide = b"Trace 0: 0x7f75 [00800400/00000000000188ee/00000110/ff020201] f\n";
        assert_eq!(trace_pc(wide), Some(0x188ee));
        assert_eq!(trace_pc(b"IN: Reset\n"), None);
        assert_eq!(trace_pc(b"Trace 0: 0x7f75 [00800400] f\n"), None);
    }

    #[test]
    fn qemu_before_8_1_steps_with_singlestep() {
        let log = Path::new("t.log");
        assert_eq!(recording_options((7, 2), log)[0], "-singlestep");
        assert_eq!(recording_options((8, 0), log)[0], "-singlestep");
        assert_eq!(
            recording_options((8, 1), log)[..2],
            ["-accel", "tcg,one-insn-per-tb=on"]
        );
        assert_eq!(recording_options((9, 2), log).last().unwrap(), "t.log");
        assert_eq!(
            parse_version("QEMU emulator version 7.2.22 (Debian 1:7.2+dfsg-7)\nCopyright").unwrap(),
            (7, 2)
        );
        assert!(parse_version("qemu 7").is_err());
    }

    fn log_of(pcs: &[u64]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("lynx-profile-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!(
            "{:x}.log",
            pcs.iter().sum::<u64>() + pcs.len() as u64
        ));
        let text: String = pcs
            .iter()
            .map(|pc| format!("Trace 0: 0x7f00 [00800400/{pc:08x}/00000110/ff020201] f\n"))
            .collect();
        std::fs::write(&path, format!("IN: f\n{text}")).unwrap();
        path
    }

    #[test]
    fn a_log_of_whole_blocks_is_refused() {
        let f = Functions::new(vec![(0x100, 0x100, "f".into())]);
        let mut p = Profiler::new(&f, 0, vec![], vec![]);
        let steps = log_of(&[0x100, 0x102, 0x104, 0x106, 0x140, 0x142]);
        assert_eq!(read(&steps, &mut p).unwrap(), 6);
        let blocks = log_of(&[0x100, 0x120, 0x140, 0x100, 0x120, 0x140]);
        let e = read(&blocks, &mut p).unwrap_err().to_string();
        assert!(e.contains("per translated block"), "{e}");
        // One line in six follows the one before: still blocks.
        let mostly_blocks = log_of(&[0x100, 0x102, 0x140, 0x100, 0x120, 0x160]);
        assert!(read(&mostly_blocks, &mut p).is_err());
        let empty = log_of(&[]);
        let e = read(&empty, &mut p).unwrap_err().to_string();
        assert!(e.contains("no `Trace` lines"), "{e}");
        let _ = std::fs::remove_dir_all(steps.parent().unwrap());
    }
}
