//! `lynx-hil size`: section sizes of firmware images (ELF files linked with cortex-m-rt's
//! `link.x`), checked against the flash and RAM budgets, a committed size snapshot and the
//! rule that the Cortex-M4F image links no soft-double helpers; with `--breakdown`, where each
//! image's flash goes ([`super::flash_breakdown`]).
//!
//! Flash holds `.vector_table + .text + .rodata + .data` (`.data` is copied from flash at
//! start-up); static RAM is `.data + .bss + .uninit`, to which a measured stack high-water
//! mark is added when one is given. cortex-m-rt's `.gnu.sgstubs` (TrustZone veneers, empty
//! on these targets) and the RP2040's `.boot2` (its second-stage bootloader) also sit in
//! flash and are counted there; any other non-empty allocated
//! section is listed as uncounted, so that a layout change cannot hide bytes.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::{Deserialize, Serialize};

use super::flash_breakdown::{DEFAULT_TOP_FUNCTIONS, breakdown, tables};

/// Default growth margin of a snapshot comparison (percent).
pub const DEFAULT_MARGIN_PERCENT: f64 = 2.0;

/// Arguments of `lynx-hil size`.
#[derive(Debug, Args)]
pub struct SizeArgs {
    /// ELF files of the firmware images. An image is named by its file stem, prefixed by
    /// the target triple when the path is `.../target/<triple>/<profile>/...`.
    #[arg(required = true, value_name = "ELF")]
    pub elf: Vec<PathBuf>,
    /// Size snapshot (TOML) to compare with: fails when a section grew beyond the margin.
    #[arg(long, value_name = "FILE")]
    pub snapshot: Option<PathBuf>,
    /// Rewrite the snapshot's entries of these images with their current sizes.
    #[arg(long, requires = "snapshot")]
    pub update: bool,
    /// Allowed growth per section (percent) [default: the snapshot's, else 2].
    #[arg(long, value_name = "PCT")]
    pub margin: Option<f64>,
    /// Flash budget (bytes).
    #[arg(long, value_name = "BYTES", default_value_t = 49152)]
    pub flash_budget: u64,
    /// RAM budget including stack (bytes).
    #[arg(long, value_name = "BYTES", default_value_t = 8192)]
    pub ram_budget: u64,
    /// Measured stack high-water mark (bytes), added to static RAM for the RAM budget.
    #[arg(long, value_name = "BYTES")]
    pub stack: Option<u64>,
    /// Fail when an image links any soft-double-precision helper.
    #[arg(long)]
    pub no_soft_double: bool,
    /// Fail when an image links any `core::fmt` code (the firmware never prints: such code
    /// comes with a panic site whose message takes arguments).
    #[arg(long)]
    pub no_formatting: bool,
    /// Fail when an image links any `core::panicking` function: then some code in it can
    /// panic.
    #[arg(long)]
    pub no_panics: bool,
    /// Report budget misses without failing (snapshot growth, soft double, formatting and
    /// panics still fail):
    /// for CI while an image is over a budget it is meant to reach.
    #[arg(long)]
    pub warn_budgets: bool,
    /// Also list each image's flash by crate, by module and its largest functions, from
    /// the symbol table.
    #[arg(long)]
    pub breakdown: bool,
    /// How many of the largest functions `--breakdown` lists.
    #[arg(long, value_name = "N", requires = "breakdown", default_value_t = DEFAULT_TOP_FUNCTIONS)]
    pub top: usize,
}

// The image reading lives with the bench (the QEMU port reports from it too).
pub use crate::bench::board_image::{
    Image, ReadError, Sections, image_name, is_soft_double, read_image,
};

impl Sections {
    /// The sections a snapshot records.
    pub fn snapshot(&self) -> SnapshotSizes {
        SnapshotSizes {
            text: self.text,
            rodata: self.rodata,
            data: self.data,
            bss: self.bss,
        }
    }
}

/// The sections of one image that a snapshot records (bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnapshotSizes {
    /// `.text`.
    pub text: u64,
    /// `.rodata`.
    pub rodata: u64,
    /// `.data`.
    pub data: u64,
    /// `.bss`.
    pub bss: u64,
}

impl SnapshotSizes {
    /// (section name, size) in a fixed order.
    pub fn fields(&self) -> [(&'static str, u64); 4] {
        [
            (".text", self.text),
            (".rodata", self.rodata),
            (".data", self.data),
            (".bss", self.bss),
        ]
    }
}

/// A committed size snapshot: the margin and one table per image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// Allowed growth per section (percent).
    pub margin_percent: f64,
    /// Sizes per image name.
    #[serde(flatten)]
    pub images: BTreeMap<String, SnapshotSizes>,
}

impl Snapshot {
    /// Reads a snapshot file.
    pub fn load(path: &Path) -> Result<Snapshot> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the size snapshot {}", path.display()))?;
        let file = || format!("the size snapshot {}", path.display());
        let table: toml::Table =
            toml::from_str(&text).with_context(|| format!("parsing {}", file()))?;
        let mut margin = None;
        let mut images = BTreeMap::new();
        // Read key by key so that an error names the image table it is in.
        for (key, value) in table {
            if key == "margin_percent" {
                let m = value
                    .as_float()
                    .or(value.as_integer().map(|i| i as f64))
                    .with_context(|| format!("margin_percent of {} is not a number", file()))?;
                check_margin(m).with_context(|| format!("margin_percent of {}", file()))?;
                margin = Some(m);
            } else {
                let sizes: SnapshotSizes = value
                    .try_into()
                    .with_context(|| format!("table [{key}] of {}", file()))?;
                images.insert(key, sizes);
            }
        }
        Ok(Snapshot {
            margin_percent: margin.with_context(|| format!("{} has no margin_percent", file()))?,
            images,
        })
    }

    /// Writes the snapshot file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let body = toml::to_string(self).context("serialising the size snapshot")?;
        let text = format!(
            "# Firmware image sizes (bytes), checked by `lynx-hil size --snapshot`.\n\
             # A section that grows beyond margin_percent fails; `--update` rewrites this file.\n\
             {body}"
        );
        std::fs::write(path, text)
            .with_context(|| format!("writing the size snapshot {}", path.display()))
    }
}

fn check_margin(m: f64) -> Result<()> {
    if !(m.is_finite() && m >= 0.0) {
        bail!("margin {m} % is not a finite percentage >= 0");
    }
    Ok(())
}

/// What `size` found: the printed text and the failures (empty when all is within budget).
#[derive(Debug, Default)]
pub struct SizeReport {
    /// Table and notes, as printed.
    pub text: String,
    /// One line per failed check.
    pub failures: Vec<String>,
    /// Budgets missed, when they are only reported (`--warn-budgets`).
    pub budget_misses: Vec<String>,
}

impl SizeReport {
    /// A missed budget: a failure, or only a reported miss under `--warn-budgets`.
    fn budget(&mut self, args: &SizeArgs, what: String) {
        if args.warn_budgets {
            self.budget_misses.push(what);
        } else {
            self.failures.push(what);
        }
    }
}

fn percent(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 * 100.0 / whole as f64
    }
}

/// The command that rewrites the snapshot for these images.
fn update_command(args: &SizeArgs, snapshot: &Path) -> String {
    let files: Vec<String> = args.elf.iter().map(|p| p.display().to_string()).collect();
    format!(
        "lynx-hil size {} --snapshot {} --update",
        files.join(" "),
        snapshot.display()
    )
}

/// The size table of `images`.
pub fn table(images: &[Image]) -> String {
    let width = images
        .iter()
        .map(|i| i.name.len())
        .max()
        .unwrap_or(0)
        .max("image".len());
    let mut t = format!(
        "{:<width$} {:>12} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>10}\n",
        "image", "vector_table", "text", "rodata", "data", "bss", "uninit", "flash", "static_ram"
    );
    for i in images {
        let s = &i.sections;
        let _ = writeln!(
            t,
            "{:<width$} {:>12} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>10}",
            i.name,
            s.vector_table,
            s.text,
            s.rodata,
            s.data,
            s.bss,
            s.uninit,
            s.flash(),
            s.static_ram()
        );
    }
    t
}

/// Checks `images` against the budgets, the soft-double rule and `snapshot` (when given),
/// with growth allowed up to `margin` percent.
pub fn check(
    args: &SizeArgs,
    images: &[Image],
    snapshot: Option<(&Path, &Snapshot)>,
    margin: f64,
) -> SizeReport {
    let mut r = SizeReport {
        text: table(images),
        ..SizeReport::default()
    };
    r.text.push('\n');
    for i in images {
        let s = &i.sections;
        let flash = s.flash();
        let _ = write!(
            r.text,
            "{}: flash {} B of {} B ({:.1} %)",
            i.name,
            flash,
            args.flash_budget,
            percent(flash, args.flash_budget)
        );
        if flash > args.flash_budget {
            r.budget(args, format!(
                "{}: flash {} B (vector_table + text + rodata + data) is over the budget of {} B by {} B",
                i.name,
                flash,
                args.flash_budget,
                flash - args.flash_budget
            ));
        }
        let ram = s.static_ram();
        match args.stack {
            Some(stack) => {
                let total = ram + stack;
                let _ = write!(
                    r.text,
                    "; RAM {ram} B static + {stack} B stack = {total} B of {} B ({:.1} %)",
                    args.ram_budget,
                    percent(total, args.ram_budget)
                );
                if total > args.ram_budget {
                    r.budget(args, format!(
                        "{}: RAM {} B static (data + bss + uninit) + {} B stack = {} B is over the budget of {} B by {} B",
                        i.name, ram, stack, total, args.ram_budget, total - args.ram_budget
                    ));
                }
            }
            None => {
                let _ = write!(
                    r.text,
                    "; static RAM {ram} B of {} B ({:.1} %), stack not given",
                    args.ram_budget,
                    percent(ram, args.ram_budget)
                );
                // Static data alone over the budget fails whatever the stack is.
                if ram > args.ram_budget {
                    r.budget(args, format!(
                        "{}: static RAM {} B (data + bss + uninit) is over the budget of {} B by {} B before any stack",
                        i.name,
                        ram,
                        args.ram_budget,
                        ram - args.ram_budget
                    ));
                }
            }
        }
        for (name, bytes) in &i.uncounted {
            let _ = write!(r.text, "; {name} {bytes} B allocated, not counted");
        }
        formatting_and_panics(args, i, &mut r);
        if i.soft_double.is_empty() {
            r.text.push_str("; soft double: none\n");
        } else {
            let list = i.soft_double.join(", ");
            let _ = writeln!(r.text, "; soft double: {list}");
            if args.no_soft_double {
                r.failures.push(format!(
                    "{}: soft-double-precision helpers linked (--no-soft-double): {list}",
                    i.name
                ));
            }
        }
    }
    if let Some((path, snap)) = snapshot {
        compare(args, images, path, snap, margin, &mut r);
    }
    r
}

/// The image's `core::fmt` and `core::panicking` functions, counted on its line (named in
/// full when their flag makes them fail).
fn formatting_and_panics(args: &SizeArgs, i: &Image, r: &mut SizeReport) {
    for (what, module, names, flag, fails) in [
        (
            "formatting",
            "core::fmt",
            &i.formatting,
            "--no-formatting",
            args.no_formatting,
        ),
        (
            "panics",
            "core::panicking",
            &i.panicking,
            "--no-panics",
            args.no_panics,
        ),
    ] {
        if names.is_empty() {
            let _ = write!(r.text, "; {what}: none");
            continue;
        }
        let n = names.len();
        let noun = if n == 1 { "function" } else { "functions" };
        let _ = write!(r.text, "; {what}: {n} {noun}");
        if fails {
            r.failures.push(format!(
                "{}: {module} code linked ({flag}): {}",
                i.name,
                names.join(", ")
            ));
        }
    }
}

fn compare(
    args: &SizeArgs,
    images: &[Image],
    path: &Path,
    snap: &Snapshot,
    margin: f64,
    r: &mut SizeReport,
) {
    let update = update_command(args, path);
    let _ = writeln!(r.text, "\nsnapshot {} (margin {margin} %):", path.display());
    for i in images {
        let Some(was) = snap.images.get(&i.name) else {
            r.failures.push(format!(
                "{}: not in the size snapshot {}; record it with `{update}`",
                i.name,
                path.display()
            ));
            continue;
        };
        let now = i.sections.snapshot();
        let mut same = true;
        for ((section, w), (_, n)) in was.fields().into_iter().zip(now.fields()) {
            if n == w {
                continue;
            }
            same = false;
            let growth = if w == 0 {
                f64::INFINITY
            } else {
                (n as f64 - w as f64) * 100.0 / w as f64
            };
            if n < w {
                let _ = writeln!(
                    r.text,
                    "  {} {section}: shrank from {w} B to {n} B ({growth:.1} %); `{update}` records it",
                    i.name
                );
            } else if growth > margin {
                r.failures.push(format!(
                    "{} {section}: grew beyond the {margin} % margin: snapshot {w} B, now {n} B (+{growth:.1} %); if intended, update with `{update}`",
                    i.name
                ));
            } else {
                let _ = writeln!(
                    r.text,
                    "  {} {section}: grew from {w} B to {n} B (+{growth:.1} %), within the margin",
                    i.name
                );
            }
        }
        if same {
            let _ = writeln!(r.text, "  {}: as in the snapshot", i.name);
        }
    }
}

/// Runs `lynx-hil size`: the text to print (table and checks) and the exit code, non-zero
/// on any failed check.
pub fn run(args: &SizeArgs) -> Result<(String, ExitCode)> {
    if let Some(m) = args.margin {
        check_margin(m).context("--margin")?;
    }
    let images = args
        .elf
        .iter()
        .map(|p| read_image(p))
        .collect::<Result<Vec<_>, _>>()?;
    let mut seen = BTreeMap::new();
    for i in &images {
        if let Some(other) = seen.insert(i.name.clone(), &i.path) {
            bail!(
                "images {} and {} both have the name `{}`: a snapshot could not tell them apart",
                other.display(),
                i.path.display(),
                i.name
            );
        }
    }
    let existing = match &args.snapshot {
        Some(p) if p.exists() => Some(Snapshot::load(p)?),
        Some(p) if !args.update => bail!("size snapshot {} is missing", p.display()),
        _ => None,
    };
    let margin = args
        .margin
        .or(existing.as_ref().map(|s| s.margin_percent))
        .unwrap_or(DEFAULT_MARGIN_PERCENT);
    let mut report = match (&args.snapshot, &existing, args.update) {
        (Some(p), Some(s), false) => check(args, &images, Some((p, s)), margin),
        _ => check(args, &images, None, margin),
    };
    if let (Some(path), true) = (&args.snapshot, args.update) {
        let mut snap = existing.unwrap_or(Snapshot {
            margin_percent: margin,
            images: BTreeMap::new(),
        });
        snap.margin_percent = margin;
        for i in &images {
            snap.images.insert(i.name.clone(), i.sections.snapshot());
        }
        snap.save(path)?;
        let _ = writeln!(
            report.text,
            "\nsnapshot {} updated: {} image(s), margin {margin} %",
            path.display(),
            images.len()
        );
    }
    let mut text = report.text;
    if args.breakdown {
        for i in &images {
            text.push_str(&tables(&breakdown(i, args.top)?));
        }
    }
    for m in &report.budget_misses {
        let _ = writeln!(text, "MISS {m} (reported, not failed: --warn-budgets)");
    }
    if report.failures.is_empty() {
        text.push_str("\nsize: every check passed\n");
    } else {
        text.push('\n');
        for f in &report.failures {
            let _ = writeln!(text, "FAIL {f}");
        }
        let _ = writeln!(text, "size: {} check(s) failed", report.failures.len());
    }
    let code = if report.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    };
    Ok((text, code))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soft_double_names_cover_eabi_and_generic_helpers_but_not_single() {
        for n in [
            "__aeabi_dmul",
            "__aeabi_dadd",
            "__aeabi_dcmplt",
            "__aeabi_cdcmple",
            "__aeabi_f2d",
            "__aeabi_d2f",
            "__aeabi_i2d",
            "__aeabi_ul2d",
            "__adddf3",
            "__extendsfdf2",
            "__truncdfsf2",
            "__fixdfsi",
            "__floatsidf",
        ] {
            assert!(is_soft_double(n), "{n}");
        }
        for n in [
            "__aeabi_fmul",
            "__aeabi_f2iz",
            "__aeabi_memcpy",
            "__aeabi_uidiv",
            "__addsf3",
            "sinf",
            "main",
        ] {
            assert!(!is_soft_double(n), "{n}");
        }
    }

    #[test]
    fn image_name_prefixes_the_target_triple_of_cargo_cross_builds() {
        assert_eq!(
            image_name(Path::new(
                "firmware/boards/target/thumbv7em-none-eabihf/release/lynx-mps2"
            )),
            "thumbv7em-none-eabihf/lynx-mps2"
        );
        assert_eq!(
            image_name(Path::new("target/thumbv6m-none-eabi/release/examples/demo")),
            "thumbv6m-none-eabi/demo"
        );
        // A host build directory is a profile, not a triple.
        assert_eq!(image_name(Path::new("target/release/lynx-hil")), "lynx-hil");
        assert_eq!(image_name(Path::new("/tmp/board.elf")), "board");
    }

    #[test]
    fn flash_and_static_ram_add_the_sections_link_x_places_there() {
        let s = Sections {
            vector_table: 1,
            text: 10,
            rodata: 100,
            data: 1000,
            bss: 10_000,
            uninit: 100_000,
            sgstubs: 0,
            boot2: 0,
        };
        assert_eq!(s.flash(), 1111);
        let pico = Sections { boot2: 256, ..s };
        assert_eq!(pico.flash(), 1367);
        assert_eq!(s.static_ram(), 111_000);
    }
}
