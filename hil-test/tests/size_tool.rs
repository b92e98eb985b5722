//! `lynx-hil size` and `lynx-hil bench` as a user runs them: the built binary on ELF files
//! written here with sections of known sizes (laid out as cortex-m-rt's `link.x` names
//! them), its table, its exit status and the snapshot file it writes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use object::write::{Object, SectionId, Symbol, SymbolSection};
use object::{Architecture, BinaryFormat, Endianness, SectionKind, SymbolFlags, SymbolKind};
use object::{SymbolScope, write::StandardSegment};

const BIN: &str = env!("CARGO_BIN_EXE_lynx-hil");

/// Section sizes of a test image.
#[derive(Clone, Copy)]
struct Layout {
    vector_table: u64,
    text: u64,
    rodata: u64,
    data: u64,
    bss: u64,
    uninit: u64,
}

const SMALL: Layout = Layout {
    vector_table: 1024,
    text: 20_000,
    rodata: 3_000,
    data: 48,
    bss: 1_200,
    uninit: 64,
};

/// A fresh directory for one test.
fn dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("size_tool")
        .join(test);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("test directory");
    d
}

/// Writes a 32-bit ARM ELF with the six sections of `l` and the given function symbols.
fn write_elf(path: &Path, l: Layout, symbols: &[&str]) {
    write_elf_with(path, l, symbols, &[]);
}

/// As [`write_elf`], with extra initialised data sections (name, bytes).
fn write_elf_with(path: &Path, l: Layout, symbols: &[&str], extra: &[(&str, u64)]) {
    let mut obj = Object::new(BinaryFormat::Elf, Architecture::Arm, Endianness::Little);
    let mut section =
        |name: &str, kind: SectionKind, size: u64| add_section(&mut obj, name, kind, size);
    let _ = section(".vector_table", SectionKind::ReadOnlyData, l.vector_table);
    let text = section(".text", SectionKind::Text, l.text);
    let _ = section(".rodata", SectionKind::ReadOnlyData, l.rodata);
    let _ = section(".data", SectionKind::Data, l.data);
    let _ = section(".bss", SectionKind::UninitializedData, l.bss);
    let _ = section(".uninit", SectionKind::UninitializedData, l.uninit);
    for (name, size) in extra {
        let _ = section(name, SectionKind::Data, *size);
    }
    for (k, name) in symbols.iter().enumerate() {
        obj.add_symbol(Symbol {
            name: name.as_bytes().to_vec(),
            value: 16 * k as u64,
            size: 16,
            kind: SymbolKind::Text,
            scope: SymbolScope::Linkage,
            weak: false,
            section: SymbolSection::Section(text),
            flags: SymbolFlags::None,
        });
    }
    std::fs::write(path, obj.write().expect("ELF written")).expect("ELF file");
}

/// Adds a section of `size` bytes (filled, or zero-initialised for `.bss`-like kinds).
fn add_section(obj: &mut Object<'_>, name: &str, kind: SectionKind, size: u64) -> SectionId {
    let id = obj.add_section(
        obj.segment_name(StandardSegment::Data).to_vec(),
        name.as_bytes().to_vec(),
        kind,
    );
    if kind == SectionKind::UninitializedData {
        obj.append_section_bss(id, size, 4);
    } else {
        obj.append_section_data(id, &vec![0xa5; size as usize], 4);
    }
    id
}

fn size(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("size")
        .args(args)
        .output()
        .expect("lynx-hil runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The table row of `image` as numbers: vector_table, text, rodata, data, bss, uninit,
/// flash, static_ram.
fn row(out: &str, image: &str) -> Vec<u64> {
    let line = out
        .lines()
        .find(|l| l.split_whitespace().next() == Some(image))
        .unwrap_or_else(|| panic!("no row for {image} in:\n{out}"));
    line.split_whitespace()
        .skip(1)
        .map(|x| x.parse().expect("a number"))
        .collect()
}

fn p(path: &Path) -> &str {
    path.to_str().expect("UTF-8 path")
}

#[test]
fn prints_each_section_and_the_flash_and_ram_sums() {
    let d = dir("sums");
    let elf = d.join("board.elf");
    write_elf(&elf, SMALL, &["main", "Reset"]);
    let o = size(&[p(&elf)]);
    let out = stdout(&o);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        row(&out, "board"),
        [
            1024,
            20_000,
            3_000,
            48,
            1_200,
            64,
            1024 + 20_000 + 3_000 + 48,
            48 + 1_200 + 64
        ]
    );
    assert!(
        out.contains("board: flash 24072 B of 49152 B (49.0 %)"),
        "{out}"
    );
    assert!(out.contains("soft double: none"), "{out}");
}

#[test]
fn allocated_sections_outside_the_layout_are_listed_as_uncounted() {
    let d = dir("uncounted");
    let elf = d.join("board.elf");
    write_elf_with(&elf, SMALL, &[], &[(".got", 8), (".gnu.sgstubs", 32)]);
    let o = size(&[p(&elf)]);
    let out = stdout(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("; .got 8 B allocated, not counted;"), "{out}");
    // cortex-m-rt's veneers are flash: counted there, not listed.
    assert_eq!(
        row(&out, "board")[6],
        1024 + 20_000 + 3_000 + 48 + 32,
        "{out}"
    );
    assert!(!out.contains(".gnu.sgstubs"), "{out}");
}

#[test]
fn flash_over_the_budget_fails_naming_the_image_and_the_excess() {
    let d = dir("flash");
    let elf = d.join("big.elf");
    write_elf(
        &elf,
        Layout {
            text: 48_000,
            ..SMALL
        },
        &[],
    );
    let o = size(&[p(&elf)]);
    let out = stdout(&o);
    assert!(!o.status.success(), "{out}");
    // 1024 + 48000 + 3000 + 48 = 52072 = 49152 + 2920.
    assert!(
        out.contains("FAIL big: flash 52072 B (vector_table + text + rodata + data) is over the budget of 49152 B by 2920 B"),
        "{out}"
    );
    // A larger budget lets the same image pass.
    assert!(size(&[p(&elf), "--flash-budget", "65536"]).status.success());
    // Reported only: the miss is printed, the exit is clean, soft double still fails.
    let o = size(&[p(&elf), "--warn-budgets"]);
    let out = stdout(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("MISS big: flash 52072 B"), "{out}");
    let soft = d.join("soft.elf");
    write_elf(
        &soft,
        Layout {
            text: 48_000,
            ..SMALL
        },
        &["__aeabi_dmul"],
    );
    assert!(
        !size(&[p(&soft), "--warn-budgets", "--no-soft-double"])
            .status
            .success()
    );
}

#[test]
fn ram_budget_counts_the_given_stack_on_top_of_static_ram() {
    let d = dir("ram");
    let elf = d.join("board.elf");
    write_elf(&elf, SMALL, &[]);
    // Static RAM 1312 B; 1312 + 6880 = 8192 is exactly the budget.
    let at = size(&[p(&elf), "--stack", "6880"]);
    assert!(at.status.success(), "{}", stdout(&at));
    assert!(stdout(&at).contains("RAM 1312 B static + 6880 B stack = 8192 B of 8192 B (100.0 %)"));
    let over = size(&[p(&elf), "--stack", "6881"]);
    let out = stdout(&over);
    assert!(!over.status.success(), "{out}");
    assert!(
        out.contains("FAIL board: RAM 1312 B static (data + bss + uninit) + 6881 B stack = 8193 B is over the budget of 8192 B by 1 B"),
        "{out}"
    );
}

#[test]
fn soft_double_helpers_are_listed_and_fail_only_under_no_soft_double() {
    let d = dir("soft");
    let elf = d.join("m4f.elf");
    write_elf(
        &elf,
        SMALL,
        &["main", "__aeabi_dmul", "__aeabi_fmul", "__adddf3", "sinf"],
    );
    let listed = size(&[p(&elf)]);
    assert!(listed.status.success());
    assert!(
        stdout(&listed).contains("soft double: __adddf3, __aeabi_dmul\n"),
        "{}",
        stdout(&listed)
    );
    let strict = size(&[p(&elf), "--no-soft-double"]);
    let out = stdout(&strict);
    assert!(!strict.status.success(), "{out}");
    assert!(
        out.contains(
            "FAIL m4f: soft-double-precision helpers linked (--no-soft-double): __adddf3, __aeabi_dmul"
        ),
        "{out}"
    );
    let clean = d.join("clean.elf");
    write_elf(&clean, SMALL, &["main", "__aeabi_fmul", "sinf"]);
    assert!(size(&[p(&clean), "--no-soft-double"]).status.success());
}

/// Symbols as rustc mangles them (v0, and a legacy firmware function).
const STR_DISPLAY: &str = "_RNvXs1i_NtCseold96UKqg_4core3fmtReNtB6_7Display3fmtB8_";
const PAD_INTEGRAL: &str = "_RNvMsa_NtCseold96UKqg_4core3fmtNtB5_9Formatter12pad_integral";
const PANIC_FMT: &str = "_RNvNtCseold96UKqg_4core9panicking9panic_fmt";
const DIV_BY_ZERO: &str =
    "_RNvNtNtCseold96UKqg_4core9panicking11panic_const23panic_const_div_by_zero";
const EXPECT_FAILED: &str = "_RNvNtCseold96UKqg_4core6option13expect_failed";
const SEAL: &str = "_ZN13lynx_firmware4link5frame4seal17h7d050506a203eb9eE";

/// An image with `linked` is counted as `counted` and passes; under `flag` it fails with
/// `failure`; an image with `clean` alone passes under the flag and shows `none`.
fn flag_fails_on_its_functions(
    test: &str,
    linked: &[&str],
    clean: &[&str],
    flag: &str,
    counted: &str,
    none: &str,
    failure: &str,
) {
    let d = dir(test);
    let elf = d.join("m0.elf");
    write_elf(&elf, SMALL, linked);
    let listed = size(&[p(&elf)]);
    assert!(listed.status.success(), "{}", stdout(&listed));
    assert!(stdout(&listed).contains(counted), "{}", stdout(&listed));
    let strict = size(&[p(&elf), flag, "--warn-budgets"]);
    let out = stdout(&strict);
    assert!(!strict.status.success(), "{out}");
    assert!(out.contains(failure), "{out}");
    let clean_elf = d.join("clean.elf");
    write_elf(&clean_elf, SMALL, clean);
    let passed = size(&[p(&clean_elf), flag]);
    assert!(passed.status.success(), "{}", stdout(&passed));
    assert!(stdout(&passed).contains(none), "{}", stdout(&passed));
}

#[test]
fn core_fmt_code_is_counted_and_fails_only_under_no_formatting() {
    // `core::panicking::panic_fmt`, the panic entry, is not formatting, nor is a firmware
    // function.
    flag_fails_on_its_functions(
        "formatting",
        &["main", STR_DISPLAY, PAD_INTEGRAL, PANIC_FMT, SEAL],
        &["main", PANIC_FMT, SEAL],
        "--no-formatting",
        "; formatting: 2 functions;",
        "; formatting: none;",
        "FAIL m0: core::fmt code linked (--no-formatting): \
         <&str as core::fmt::Display>::fmt, <core::fmt::Formatter>::pad_integral",
    );
}

#[test]
fn panic_code_is_counted_and_fails_only_under_no_panics() {
    // `core::option::expect_failed` calls `panic_fmt` but is not `core::panicking`'s own,
    // nor is a firmware function.
    flag_fails_on_its_functions(
        "panics",
        &["main", PANIC_FMT, DIV_BY_ZERO, EXPECT_FAILED, SEAL],
        &["main", STR_DISPLAY, SEAL],
        "--no-panics",
        "; panics: 2 functions;",
        "; formatting: 1 function; panics: none;",
        "FAIL m0: core::panicking code linked (--no-panics): \
         core::panicking::panic_const::panic_const_div_by_zero, core::panicking::panic_fmt",
    );
}

#[test]
fn snapshot_update_round_trips_and_an_unchanged_image_passes() {
    let d = dir("update");
    let elf = d.join("board.elf");
    let snap = d.join("sizes.toml");
    write_elf(&elf, SMALL, &[]);
    let o = size(&[p(&elf), "--snapshot", p(&snap), "--update", "--margin", "5"]);
    assert!(o.status.success(), "{}", stdout(&o));
    let text = std::fs::read_to_string(&snap).expect("snapshot written");
    let value: toml::Table = toml::from_str(&text).expect("snapshot is TOML");
    assert_eq!(value["margin_percent"].as_float(), Some(5.0));
    let board = value["board"].as_table().expect("a table per image");
    for (k, v) in [
        ("text", 20_000),
        ("rodata", 3_000),
        ("data", 48),
        ("bss", 1_200),
    ] {
        assert_eq!(board[k].as_integer(), Some(v), "{k} in\n{text}");
    }
    let again = size(&[p(&elf), "--snapshot", p(&snap)]);
    let out = stdout(&again);
    assert!(again.status.success(), "{out}");
    assert!(
        out.contains("snapshot") && out.contains("(margin 5 %)"),
        "{out}"
    );
    assert!(out.contains("board: as in the snapshot"), "{out}");
}

#[test]
fn growth_beyond_the_margin_fails_and_within_it_passes() {
    let d = dir("growth");
    let elf = d.join("board.elf");
    let snap = d.join("sizes.toml");
    write_elf(&elf, SMALL, &[]);
    assert!(
        size(&[p(&elf), "--snapshot", p(&snap), "--update"])
            .status
            .success()
    );
    // +2 % of .text is exactly the default margin: passes.
    write_elf(
        &elf,
        Layout {
            text: 20_400,
            ..SMALL
        },
        &[],
    );
    let within = size(&[p(&elf), "--snapshot", p(&snap)]);
    let out = stdout(&within);
    assert!(within.status.success(), "{out}");
    assert!(
        out.contains("board .text: grew from 20000 B to 20400 B (+2.0 %), within the margin"),
        "{out}"
    );
    // +2.5 % fails, naming image, section, both sizes, the growth and the update command.
    write_elf(
        &elf,
        Layout {
            text: 20_500,
            ..SMALL
        },
        &[],
    );
    let beyond = size(&[p(&elf), "--snapshot", p(&snap)]);
    let out = stdout(&beyond);
    assert!(!beyond.status.success(), "{out}");
    let expected = format!(
        "FAIL board .text: grew beyond the 2 % margin: snapshot 20000 B, now 20500 B (+2.5 %); if intended, update with `lynx-hil size {} --snapshot {} --update`",
        p(&elf),
        p(&snap)
    );
    assert!(out.contains(&expected), "{out}");
    // A wider margin on the command line lets it through.
    assert!(
        size(&[p(&elf), "--snapshot", p(&snap), "--margin", "3"])
            .status
            .success()
    );
}

#[test]
fn shrinking_passes_and_says_so() {
    let d = dir("shrink");
    let elf = d.join("board.elf");
    let snap = d.join("sizes.toml");
    write_elf(&elf, SMALL, &[]);
    assert!(
        size(&[p(&elf), "--snapshot", p(&snap), "--update"])
            .status
            .success()
    );
    write_elf(&elf, Layout { bss: 600, ..SMALL }, &[]);
    let o = size(&[p(&elf), "--snapshot", p(&snap)]);
    let out = stdout(&o);
    assert!(o.status.success(), "{out}");
    assert!(
        out.contains("board .bss: shrank from 1200 B to 600 B (-50.0 %)"),
        "{out}"
    );
}

#[test]
fn an_image_missing_from_the_snapshot_fails_with_the_update_command() {
    let d = dir("unknown");
    let a = d.join("a.elf");
    let b = d.join("b.elf");
    let snap = d.join("sizes.toml");
    write_elf(&a, SMALL, &[]);
    write_elf(&b, SMALL, &[]);
    assert!(
        size(&[p(&a), "--snapshot", p(&snap), "--update"])
            .status
            .success()
    );
    let o = size(&[p(&a), p(&b), "--snapshot", p(&snap)]);
    let out = stdout(&o);
    assert!(!o.status.success(), "{out}");
    assert!(out.contains("FAIL b: not in the size snapshot"), "{out}");
}

#[test]
fn missing_files_and_bad_fields_are_named() {
    let d = dir("errors");
    let gone = d.join("gone.elf");
    let o = size(&[p(&gone)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("image file {} is missing", p(&gone))),
        "{err}"
    );

    let not_elf = d.join("notes.txt");
    std::fs::write(&not_elf, "not an object file").expect("file");
    let err = String::from_utf8_lossy(&size(&[p(&not_elf)]).stderr).into_owned();
    assert!(
        err.contains(&format!(
            "image file {} is not a readable ELF file",
            p(&not_elf)
        )),
        "{err}"
    );

    let elf = d.join("board.elf");
    write_elf(&elf, SMALL, &[]);
    let snap = d.join("typo.toml");
    std::fs::write(
        &snap,
        "margin_percent = 2.0\n[board]\ntext = 1\nrodata = 1\ndata = 1\nbss = 1\nbsss = 1\n",
    )
    .expect("file");
    let err =
        String::from_utf8_lossy(&size(&[p(&elf), "--snapshot", p(&snap)]).stderr).into_owned();
    assert!(
        err.contains(&format!("table [board] of the size snapshot {}", p(&snap)))
            && err.contains("unknown field `bsss`"),
        "{err}"
    );
    std::fs::write(
        &snap,
        "margin_percent = 2\n[board]\ntext = 1\ndata = 1\nbss = 1\n",
    )
    .expect("file");
    let err =
        String::from_utf8_lossy(&size(&[p(&elf), "--snapshot", p(&snap)]).stderr).into_owned();
    assert!(
        err.contains("table [board]") && err.contains("missing field `rodata`"),
        "{err}"
    );
    let err =
        String::from_utf8_lossy(&size(&[p(&elf), "--snapshot", p(&d.join("none.toml"))]).stderr)
            .into_owned();
    assert!(err.contains("is missing"), "{err}");
}

fn bench(args: &[&str]) -> String {
    let o = Command::new(BIN)
        .arg("bench")
        .args(args)
        .output()
        .expect("lynx-hil runs");
    let out = stdout(&o);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[test]
fn bench_table_has_one_row_per_scenario_with_positive_finite_figures() {
    // Shape only: timing depends on the machine and is never asserted.
    let out = bench(&["seed_4_2_joint1_alone", "--repeat", "1"]);
    let mut lines = out.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split_whitespace().collect();
    assert_eq!(
        header,
        [
            "scenario", "sim_s", "wall_s", "factor", "build_s", "plant_s", "plant_x", "us_step",
            "fast_us", "speedup", "passed"
        ]
    );
    let row: Vec<&str> = lines.next().unwrap_or("").split_whitespace().collect();
    assert_eq!(row.len(), header.len(), "{out}");
    assert_eq!(row[0], "seed_4_2_joint1_alone");
    assert_eq!(row[10], "yes");
    for (k, v) in header.iter().zip(&row).skip(1).take(9) {
        let x: f64 = v.parse().unwrap_or(f64::NAN);
        // The build may print as 0.0000 on a fast machine; the rest are well above rounding.
        assert!(
            x.is_finite() && (x > 0.0 || *k == "build_s"),
            "{k} = {v}\n{out}"
        );
    }
    assert!(out.contains("\ntotal: 1 scenarios, sim "), "{out}");
    assert!(
        out.contains("\nslowest: seed_4_2_joint1_alone at "),
        "{out}"
    );
    assert!(out.contains("target 30x real time: "), "{out}");
    assert!(
        out.ends_with("firmware: in-process; loop's plant speed: reference\n"),
        "{out}"
    );
}

#[test]
fn bench_agreement_shows_both_plant_speeds_and_their_differences() {
    let out = bench(&[
        "seed_4_2_joint1_alone",
        "beyond_table_cut_unknown_table",
        "--agreement",
    ]);
    let mut lines = out.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split_whitespace().collect();
    assert_eq!(
        header,
        [
            "scenario", "rms_ref", "rms_fast", "d_rms", "max_ref", "max_fast", "d_max", "d_place",
            "n_rms", "n_max", "outcome;", "contacts"
        ]
    );
    let row: Vec<&str> = lines.next().unwrap_or("").split_whitespace().collect();
    assert_eq!(row[0], "seed_4_2_joint1_alone", "{out}");
    let mm = |i: usize| row[i].parse::<f64>().unwrap_or(f64::NAN);
    assert!((mm(3) - (mm(2) - mm(1)).abs()).abs() < 2e-4, "{out}");
    assert!((mm(6) - (mm(5) - mm(4)).abs()).abs() < 2e-4, "{out}");
    // A microradian at the base moves this run's max: the reference's own sensitivity.
    assert!(mm(8) >= 0.0 && mm(9) > 0.0, "{out}");
    let cut = lines.next().unwrap_or("");
    assert!(
        cut.ends_with("collision; finger_left / table, finger_right / table"),
        "{out}"
    );
    assert!(out.contains("contacts differ in 0 of 2 scenarios"), "{out}");
    assert!(
        out.contains("\nthe reference nudged: largest |n_rms| "),
        "{out}"
    );
}

#[test]
fn bench_json_lines_carry_the_same_figures_and_the_totals() {
    let out = bench(&["seed_4_2_joint1_alone", "--repeat", "1", "--json"]);
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(lines.len(), 2, "{out}");
    let row = &lines[0];
    assert_eq!(row["scenario"], "seed_4_2_joint1_alone");
    let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    for k in [
        "sim_s",
        "wall_s",
        "factor",
        "plant_step_s",
        "plant_factor",
        "plant_us_per_step",
        "fast_us_per_step",
        "fast_speedup",
    ] {
        let v = num(row, k);
        assert!(v.is_finite() && v > 0.0, "{k} = {v}");
    }
    let ratio = num(row, "sim_s") / num(row, "wall_s");
    assert!((num(row, "factor") - ratio).abs() <= 1e-9 * ratio);
    let total = &lines[1]["total"];
    assert_eq!(total["scenarios"], 1);
    assert_eq!(total["slowest"], "seed_4_2_joint1_alone");
    assert_eq!(total["factor"], row["factor"]);
    assert_eq!(total["target"], 30.0);
    assert_eq!(
        total["target_met"].as_bool(),
        Some(num(row, "factor") >= 30.0)
    );
}

/// A sized symbol of a breakdown test image: section, name, offset, size, function or data.
struct Sym(&'static str, &'static str, u64, u64, SymbolKind);

/// Writes a 32-bit ARM ELF with the sections of `l` and the given sized symbols.
fn write_elf_symbols(path: &Path, l: Layout, symbols: &[Sym]) {
    let mut obj = Object::new(BinaryFormat::Elf, Architecture::Arm, Endianness::Little);
    let mut ids = Vec::new();
    for (name, kind, size) in [
        (".vector_table", SectionKind::ReadOnlyData, l.vector_table),
        (".text", SectionKind::Text, l.text),
        (".rodata", SectionKind::ReadOnlyData, l.rodata),
        (".data", SectionKind::Data, l.data),
        (".bss", SectionKind::UninitializedData, l.bss),
    ] {
        ids.push((name, add_section(&mut obj, name, kind, size)));
    }
    for Sym(section, name, at, size, kind) in symbols {
        let id = ids.iter().find(|(n, _)| n == section).expect("section").1;
        // Thumb functions carry bit 0 in their address, as the linker writes them.
        let value = if *kind == SymbolKind::Text {
            at | 1
        } else {
            *at
        };
        obj.add_symbol(Symbol {
            name: name.as_bytes().to_vec(),
            value,
            size: *size,
            kind: *kind,
            scope: SymbolScope::Linkage,
            weak: false,
            section: SymbolSection::Section(id),
            flags: SymbolFlags::None,
        });
    }
    std::fs::write(path, obj.write().expect("ELF written")).expect("ELF file");
}

/// The rows (first cell without backticks, bytes, share) of the markdown table under the
/// line that ends with `heading`.
fn markdown_rows(out: &str, heading: &str) -> Vec<(String, u64, String)> {
    let mut lines = out.lines().skip_while(|l| !l.ends_with(heading));
    assert!(lines.next().is_some(), "no `{heading}` in:\n{out}");
    lines
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split(" | ").map(str::trim).collect();
            assert_eq!(cells.len(), 3, "{l}");
            (
                cells[0].trim_matches('`').to_string(),
                cells[1].parse().expect("bytes"),
                cells[2].to_string(),
            )
        })
        .collect()
}

#[test]
fn breakdown_groups_flash_by_crate_and_module_and_adds_up_to_the_flash_figure() {
    let d = dir("breakdown");
    let elf = d.join("board.elf");
    let l = Layout {
        vector_table: 64,
        text: 1_000,
        rodata: 200,
        data: 16,
        bss: 32,
        uninit: 0,
    };
    use SymbolKind::{Data, Text};
    write_elf_symbols(
        &elf,
        l,
        &[
            // Legacy `lynx::ik::solve`.
            Sym(
                ".text",
                "_ZN4lynx2ik5solve17h0123456789abcdefE",
                0,
                300,
                Text,
            ),
            // v0 `lynx::ik::jacobian`.
            Sym(".text", "_RNvNtCs123_4lynx2ik8jacobian", 300, 150, Text),
            // v0 `<lynx::Fx as core::ops::Mul>::mul`: the implementing type's crate.
            Sym(
                ".text",
                "_RNvXCs123_4lynxNtCs123_4lynx2FxNtNtCs456_4core3ops3Mul3mul",
                450,
                100,
                Text,
            ),
            // Legacy `core::fmt::write` and `core::panicking::panic`.
            Sym(
                ".text",
                "_ZN4core3fmt5write17h0123456789abcdefE",
                560,
                200,
                Text,
            ),
            // Ends where `.text` does: a Thumb address read as is would lose its last byte.
            Sym(
                ".text",
                "_ZN4core9panicking5panic17h0123456789abcdefE",
                950,
                50,
                Text,
            ),
            // A compiler-builtins helper and its alias: counted once.
            Sym(".text", "__aeabi_uidiv", 820, 40, Text),
            Sym(".text", "__udivsi3", 820, 40, Text),
            // Read-only data of `lynx::ik`.
            Sym(
                ".rodata",
                "_ZN4lynx2ik5TABLE17h0123456789abcdefE",
                0,
                120,
                Data,
            ),
            // RAM only: not flash.
            Sym(".bss", "_ZN4lynx5STATE17h0123456789abcdefE", 0, 32, Data),
        ],
    );
    let o = size(&[p(&elf), "--breakdown", "--top", "5"]);
    let out = stdout(&o);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let flash = row(&out, "board")[6];
    assert_eq!(flash, 64 + 1_000 + 200 + 16);
    let crates = markdown_rows(&out, "by crate");
    let names: Vec<(&str, u64)> = crates.iter().map(|(n, b, _)| (n.as_str(), *b)).collect();
    let attributed = 300 + 150 + 100 + 120 + 200 + 50 + 40;
    assert_eq!(
        names,
        [
            ("lynx", 300 + 150 + 100 + 120),
            ("core", 200 + 50),
            ("compiler_builtins", 40),
            ("unattributed", flash - attributed),
            ("total", flash),
        ],
        "{out}"
    );
    assert_eq!(crates[0].2, "52.3 %", "{out}");
    let groups: u64 = crates[..crates.len() - 1].iter().map(|r| r.1).sum();
    assert_eq!(
        groups, flash,
        "crates and unattributed add up to the flash figure"
    );
    let modules = markdown_rows(&out, "by module");
    let names: Vec<(&str, u64)> = modules.iter().map(|(n, b, _)| (n.as_str(), *b)).collect();
    assert_eq!(
        names,
        [
            ("lynx::ik", 300 + 150 + 120),
            ("core::fmt", 200),
            ("lynx", 100),
            ("core::panicking", 50),
            ("compiler_builtins", 40),
            ("unattributed", flash - attributed),
            ("total", flash),
        ],
        "{out}"
    );
    let groups: u64 = modules[..modules.len() - 1].iter().map(|r| r.1).sum();
    assert_eq!(groups, flash);
    let top = markdown_rows(&out, "the 5 largest functions");
    let names: Vec<(&str, u64)> = top.iter().map(|(n, b, _)| (n.as_str(), *b)).collect();
    assert_eq!(
        names,
        [
            ("lynx::ik::solve", 300),
            ("core::fmt::write", 200),
            ("lynx::ik::jacobian", 150),
            ("<lynx::Fx as core::ops::Mul>::mul", 100),
            ("core::panicking::panic", 50),
        ],
        "{out}"
    );
}

#[test]
fn top_needs_breakdown() {
    let d = dir("top_alone");
    let elf = d.join("board.elf");
    write_elf(&elf, SMALL, &["main"]);
    let o = size(&[p(&elf), "--top", "5"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--breakdown"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
