//! A log's instructions cut into windows, one per call of a function, and counted by the
//! function they lie in.
//!
//! A window opens at the first instruction of the `within` function and closes when
//! execution is back in the function that called it. Each instruction counts for the
//! function it lies in; the compiler's helpers (64-bit multiplies and shifts, soft floats,
//! `memcpy`: crate `compiler_builtins` in [`owner`]'s terms) are also charged to the
//! function that called them, since that is where a change would remove them. A
//! function's calls are the times its first instruction ran.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::bench::board_image::{parse_elf, read_elf_bytes};
use crate::record::CostStats;
use crate::tools::flash_breakdown::{flash_symbols, owner};

/// The image's functions, sorted by address, that a program counter is looked up in.
#[derive(Debug, Clone, Default)]
pub struct Functions {
    /// First address of each function.
    starts: Vec<u64>,
    /// One past the last address of each function.
    ends: Vec<u64>,
    /// Demangled names, without hashes.
    names: Vec<String>,
    /// Whether each is a compiler helper (charged to its caller too).
    helper: Vec<bool>,
}

impl Functions {
    /// The functions of `(start, size, raw symbol name)` entries; an alias at the address
    /// of a larger (or equal, earlier named) function is dropped.
    pub fn new(mut symbols: Vec<(u64, u64, String)>) -> Functions {
        symbols.sort_by(|a, b| {
            (a.0, std::cmp::Reverse(a.1), &a.2).cmp(&(b.0, std::cmp::Reverse(b.1), &b.2))
        });
        let mut f = Functions::default();
        for (start, size, raw) in symbols {
            if f.ends.last().is_some_and(|&end| start < end) {
                continue;
            }
            let (name, krate, _) = owner(&raw);
            f.starts.push(start);
            f.ends.push(start + size);
            f.names.push(name);
            f.helper.push(krate == "compiler_builtins");
        }
        f
    }

    /// The functions of the ELF file at `path` (its sized function symbols, as
    /// [`flash_symbols`] reads them).
    pub fn of_elf(path: &Path) -> Result<Functions> {
        let bytes = read_elf_bytes(path)?;
        let file = parse_elf(path, &bytes)?;
        let symbols: Vec<(u64, u64, String)> = flash_symbols(&file)
            .with_context(|| format!("reading the symbols of {}", path.display()))?
            .into_iter()
            .filter(|s| s.function)
            .map(|s| (s.start, s.size, s.name))
            .collect();
        if symbols.is_empty() {
            bail!("{} has no function symbols (stripped?)", path.display());
        }
        Ok(Functions::new(symbols))
    }

    /// The demangled name of function `i`.
    pub fn name(&self, i: usize) -> &str {
        &self.names[i]
    }

    /// Number of functions.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The function `pc` lies in, if any.
    pub fn at(&self, pc: u64) -> Option<usize> {
        let i = self.starts.partition_point(|&s| s <= pc).checked_sub(1)?;
        (pc < self.ends[i]).then_some(i)
    }

    /// The one function whose name ends in the path `part` (`law::cartesian`), or else
    /// the one whose name contains it.
    pub fn named(&self, part: &str) -> Result<usize> {
        let suffix = format!("::{part}");
        let ends: Vec<usize> = (0..self.len())
            .filter(|&i| self.names[i] == part || self.names[i].ends_with(&suffix))
            .collect();
        if let [one] = ends.as_slice() {
            return Ok(*one);
        }
        let found: Vec<usize> = (0..self.len())
            .filter(|&i| self.names[i].contains(part))
            .collect();
        match found.as_slice() {
            [one] => Ok(*one),
            [] => bail!("no function of the image has `{part}` in its name"),
            many => {
                let names: Vec<&str> = many
                    .iter()
                    .take(8)
                    .map(|&i| self.names[i].as_str())
                    .collect();
                bail!(
                    "{} functions have `{part}` in their name (one must): {}",
                    many.len(),
                    names.join(", ")
                )
            }
        }
    }
}

/// Instructions and calls of the kept windows.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Profile {
    /// Each kept window's instructions, in order.
    pub windows: Vec<u64>,
    /// Windows left out by `through` or `without`.
    pub skipped: usize,
    /// Whether the log ended inside a window (which is then left out).
    pub unfinished: bool,
    /// Instructions per function (index into [`Functions`]), summed over the kept windows.
    pub own: Vec<u64>,
    /// Calls per function, summed over the kept windows.
    pub calls: Vec<u64>,
    /// Helper instructions by (paying function, helper), summed over the kept windows.
    pub helpers: HashMap<(Option<usize>, usize), u64>,
}

impl Profile {
    /// The kept windows' min, median and max (as the board's cost figures are taken);
    /// `None` when none was kept. A window is counted in `u32`, as the board counts.
    pub fn spread(&self) -> Option<CostStats> {
        let counts = self
            .windows
            .iter()
            .map(|&w| u32::try_from(w).unwrap_or(u32::MAX));
        CostStats::of(counts.collect())
    }
}

/// A window being read.
#[derive(Debug, Default)]
struct Open {
    caller: Option<usize>,
    total: u64,
    /// Which of the profiler's `through` functions ran.
    through: Vec<bool>,
    /// Whether any of the profiler's `without` functions ran.
    excluded: bool,
    own: HashMap<usize, u64>,
    calls: HashMap<usize, u64>,
    helpers: HashMap<(Option<usize>, usize), u64>,
    payer: Option<usize>,
}

/// Reads program counters one by one into a [`Profile`].
#[derive(Debug)]
pub struct Profiler<'f> {
    functions: &'f Functions,
    within: usize,
    through: Vec<usize>,
    without: Vec<usize>,
    last: Option<usize>,
    open: Option<Open>,
    profile: Profile,
}

impl<'f> Profiler<'f> {
    /// Windows of `within`'s calls, kept when each of `through` ran in them and none of
    /// `without`.
    pub fn new(
        functions: &'f Functions,
        within: usize,
        through: Vec<usize>,
        without: Vec<usize>,
    ) -> Self {
        Profiler {
            functions,
            within,
            through,
            without,
            last: None,
            open: None,
            profile: Profile {
                own: vec![0; functions.len()],
                calls: vec![0; functions.len()],
                ..Profile::default()
            },
        }
    }

    /// One executed instruction at `pc`.
    pub fn step(&mut self, pc: u64) {
        let f = self.functions.at(pc);
        let entry = f.is_some_and(|i| self.functions.starts[i] == pc);
        let last = std::mem::replace(&mut self.last, f);
        match &self.open {
            // Back in the caller: the call has returned.
            Some(w) if w.caller == f && f != Some(self.within) => self.close(),
            Some(_) => {
                self.count(f, entry);
                return;
            }
            None => {}
        }
        if entry && f == Some(self.within) {
            self.open = Some(Open {
                caller: last,
                through: vec![false; self.through.len()],
                ..Open::default()
            });
            self.count(f, entry);
        }
    }

    fn count(&mut self, f: Option<usize>, entry: bool) {
        let functions = self.functions;
        let Some(w) = self.open.as_mut() else { return };
        w.total += 1;
        let Some(i) = f else {
            w.payer = None;
            return;
        };
        *w.own.entry(i).or_insert(0) += 1;
        if entry {
            *w.calls.entry(i).or_insert(0) += 1;
        }
        for (seen, &t) in w.through.iter_mut().zip(&self.through) {
            *seen |= t == i;
        }
        w.excluded |= self.without.contains(&i);
        if functions.helper[i] {
            // A helper calling a helper (a float conversion counting leading zeros) is
            // still paid by the function that called the first.
            *w.helpers.entry((w.payer, i)).or_insert(0) += 1;
        } else {
            w.payer = Some(i);
        }
    }

    fn close(&mut self) {
        let Some(w) = self.open.take() else { return };
        if w.excluded || !w.through.iter().all(|&seen| seen) {
            self.profile.skipped += 1;
            return;
        }
        self.profile.windows.push(w.total);
        for (i, n) in w.own {
            self.profile.own[i] += n;
        }
        for (i, n) in w.calls {
            self.profile.calls[i] += n;
        }
        for (k, n) in w.helpers {
            *self.profile.helpers.entry(k).or_insert(0) += n;
        }
    }

    /// The profile of the windows closed so far.
    pub fn finish(mut self) -> Profile {
        self.profile.unfinished = self.open.is_some();
        self.profile
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// poll 0x100..0x140, tick 0x200..0x240, the caller 0x300..0x340, a helper
    /// (`__aeabi_lmul`) 0x400..0x410 and another (`__clzsi2`) 0x500..0x510.
    fn functions() -> Functions {
        Functions::new(vec![
            (
                0x100,
                0x40,
                "_ZN4lynx8Firmware4poll17h0123456789abcdefE".into(),
            ),
            (
                0x200,
                0x40,
                "_ZN4lynx8Firmware4tick17h0123456789abcdefE".into(),
            ),
            (0x300, 0x40, "_ZN5board8run_loop17h0123456789abcdefE".into()),
            (0x400, 0x10, "__aeabi_lmul".into()),
            (0x500, 0x10, "__clzsi2".into()),
        ])
    }

    fn profile(pcs: &[u64], through: &[usize], without: &[usize]) -> Profile {
        let f = functions();
        let mut p = Profiler::new(&f, 0, through.to_vec(), without.to_vec());
        for &pc in pcs {
            p.step(pc);
        }
        p.finish()
    }

    #[test]
    fn a_window_runs_from_the_call_to_the_return_to_the_caller() {
        // caller, poll (3), tick (2), poll (1), back in the caller: 6 in the window.
        let p = profile(
            &[
                0x300, 0x302, 0x100, 0x102, 0x104, 0x200, 0x202, 0x106, 0x304, 0x306,
            ],
            &[],
            &[],
        );
        assert_eq!(p.windows, vec![6]);
        assert_eq!(p.own[..3], [4, 2, 0]);
        assert_eq!(p.calls[..3], [1, 1, 0]);
        assert!(!p.unfinished);
    }

    #[test]
    fn a_jump_back_inside_a_function_is_not_a_call() {
        // tick's loop returns to its second instruction, not its first.
        let p = profile(
            &[0x300, 0x100, 0x200, 0x202, 0x202, 0x202, 0x102, 0x300],
            &[],
            &[],
        );
        assert_eq!(p.calls[1], 1);
        assert_eq!(p.own[1], 4);
    }

    #[test]
    fn helpers_are_charged_to_the_function_that_called_the_first() {
        // tick calls lmul (2), which calls clz (2) and returns; poll then calls lmul (1).
        let p = profile(
            &[
                0x300, 0x100, 0x200, 0x400, 0x402, 0x500, 0x502, 0x404, 0x204, 0x102, 0x400, 0x104,
                0x300,
            ],
            &[],
            &[],
        );
        assert_eq!(p.helpers[&(Some(1), 3)], 3);
        assert_eq!(p.helpers[&(Some(1), 4)], 2);
        assert_eq!(p.helpers[&(Some(0), 3)], 1);
        assert_eq!(p.helpers.len(), 3);
        assert_eq!(p.windows, vec![11]);
    }

    #[test]
    fn through_and_without_keep_the_windows_they_name() {
        let pcs = [
            0x300, 0x100, 0x102, 0x300, 0x100, 0x200, 0x104, 0x300, 0x100, 0x102,
        ];
        let p = profile(&pcs, &[1], &[]);
        assert_eq!(p.windows, vec![3]);
        assert_eq!(p.skipped, 1);
        assert!(p.unfinished, "the log ends inside the third window");
        let all = profile(&pcs, &[], &[]);
        assert_eq!(all.windows, vec![2, 3]);
        let both = profile(&pcs, &[1, 3], &[]);
        assert_eq!(
            (both.windows.len(), both.skipped),
            (0, 2),
            "no window ran lmul"
        );
        let without_tick = profile(&pcs, &[], &[1]);
        assert_eq!((without_tick.windows, without_tick.skipped), (vec![2], 1));
    }

    #[test]
    fn the_spread_is_the_boards_min_median_and_max_and_none_without_windows() {
        let p = Profile {
            windows: vec![30, 10, 20, 40],
            ..Profile::default()
        };
        let s = p.spread().unwrap();
        assert_eq!((s.ticks, s.min, s.median, s.max), (4, 10, 20, 40));
        assert_eq!(Profile::default().spread(), None);
    }

    #[test]
    fn names_are_demangled_and_aliases_dropped() {
        let f = Functions::new(vec![
            (0x10, 0x20, "__aeabi_uidiv".into()),
            (0x10, 0x20, "__udivsi3".into()),
            (0x30, 0x8, "_ZN4lynx4tick17h0123456789abcdefE".into()),
        ]);
        assert_eq!(f.len(), 2);
        assert_eq!(f.at(0x2e), Some(0));
        assert_eq!(f.at(0x30), Some(1));
        assert_eq!(f.at(0x38), None);
        assert_eq!(f.named("tick").unwrap(), 1);
        assert_eq!(f.named("ti").unwrap(), 1);
        assert!(f.named("nothing").is_err());
        assert!(f.helper[0] && !f.helper[1]);
    }
}
