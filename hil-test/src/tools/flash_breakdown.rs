//! `lynx-hil size --breakdown`: where an image's flash goes, by crate, by module and by
//! function, from the ELF's symbol table.
//!
//! Only symbols in the sections the flash figure counts ([`FLASH_SECTIONS`]) and with a
//! size are attributed; where symbols overlap (aliases such as `__aeabi_uidiv` and
//! `__udivsi3`), the bytes go to the first, so that no byte is counted twice. What no symbol
//! covers (padding, literal pools between functions, the vector table's unnamed entries) is
//! reported as unattributed: crates plus unattributed add up to the flash `size` prints.
//!
//! Names are demangled with `rustc-demangle` (legacy and v0 symbols), without their hash.
//! A name's path gives its owner:
//! - a plain path `a::b::c::f`: crate `a`, module `a::b` (the first two segments of the
//!   item's parent, so a function at the crate root `a::f` is in module `a`);
//! - a trait or inherent impl, `<T as Trait>::f`, `<T>::f` or a path through
//!   `<impl Trait for T>` / `<impl T>`: the implementing type `T`'s crate, and as module
//!   the first two segments of `T`'s parent path (`a::b::T` gives `a::b`). When `T` has no
//!   crate (a primitive, a slice or tuple of them, a type parameter), the trait's;
//! - generic arguments do not count: `core::ptr::drop_in_place<a::T>` is `core`'s;
//! - unmangled names: compiler-builtins' helpers (`__aeabi_*`, the libgcc-style
//!   `__<op><mode><n>` such as `__udivmoddi4`, and the C routines it provides: `memcpy`,
//!   `memmove`, `memset`, `memcmp`, `fmaxf`, `fminf`, `fmodf`, ...) are
//!   `compiler_builtins`'s; cortex-m-rt's start-up and vector symbols are `cortex_m_rt`'s;
//!   the compiler's unnamed constants (`.Lanon.*`) are `(anonymous constants)`; any other
//!   (`main`, which `#[entry]` generates) is `(unmangled)`.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use anyhow::{Context, Result};
use object::{Object, ObjectSection, ObjectSymbol, SymbolKind};

use crate::bench::board_image::{FLASH_SECTIONS, Image, parse_elf, read_elf_bytes};

/// Default number of the largest functions listed.
pub const DEFAULT_TOP_FUNCTIONS: usize = 20;

/// The owner of an unmangled symbol no crate claims.
pub const UNMANGLED: &str = "(unmangled)";

/// cortex-m-rt's unmangled start-up, exception and vector-table symbols.
const CORTEX_M_RT: &[&str] = &[
    "Reset",
    "DefaultHandler",
    "DefaultHandler_",
    "DefaultPreInit",
    "HardFault",
    "_HardFault",
    "HardFaultTrampoline",
    "__pre_init",
    "__RESET_VECTOR",
    "__EXCEPTIONS",
    "__INTERRUPTS",
];

/// The owner of the compiler's unnamed constants (`.Lanon.*`: string literals, panic
/// locations), which no symbol name ties to a crate.
pub const ANONYMOUS: &str = "(anonymous constants)";

/// C library routines compiler-builtins provides on bare-metal targets.
const BUILTIN_C: &[&str] = &[
    "memcpy", "memmove", "memset", "memcmp", "bcmp", "strlen", "fmaxf", "fminf", "fmodf", "fmax",
    "fmin", "fmod",
];

/// The flash of one symbol, attributed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attributed {
    /// Demangled name without its hash.
    pub name: String,
    /// Owning crate.
    pub krate: String,
    /// Owning module (at most two path segments).
    pub module: String,
    /// Bytes attributed to this symbol (its size, less what an earlier symbol covered).
    pub bytes: u64,
    /// Whether the symbol is a function.
    pub function: bool,
}

/// Where one image's flash goes.
#[derive(Debug, Clone, PartialEq)]
pub struct Breakdown {
    /// The image's name.
    pub image: String,
    /// The image's flash (bytes), as [`crate::bench::board_image::Sections::flash`].
    pub flash: u64,
    /// Bytes per crate, largest first.
    pub crates: Vec<(String, u64)>,
    /// Bytes per module, largest first.
    pub modules: Vec<(String, u64)>,
    /// The largest functions (name, bytes), largest first.
    pub functions: Vec<(String, u64)>,
    /// Flash bytes no sized symbol covers.
    pub unattributed: u64,
}

/// A sized symbol in a flash section, before overlaps are resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placed {
    /// Its section's index.
    pub section: usize,
    /// Its first address (a Thumb function's code address: bit 0 cleared).
    pub start: u64,
    /// Its size (bytes).
    pub size: u64,
    /// Its raw (mangled) name.
    pub name: String,
    /// Whether it is a function.
    pub function: bool,
}

/// Reads `image`'s symbol table and attributes its flash, listing the `top` largest
/// functions.
pub fn breakdown(image: &Image, top: usize) -> Result<Breakdown> {
    let bytes = read_elf_bytes(&image.path)?;
    let file = parse_elf(&image.path, &bytes)?;
    let attributed = attribute(&file)
        .with_context(|| format!("reading the symbols of {}", image.path.display()))?;
    Ok(summarise(image, &attributed, top))
}

/// The flash sections' address ranges, by section index.
fn flash_sections(file: &object::File<'_>) -> BTreeMap<usize, (u64, u64)> {
    let mut bounds = BTreeMap::new();
    for section in file.sections() {
        if FLASH_SECTIONS.contains(&section.name().unwrap_or("")) {
            let start = section.address();
            bounds.insert(section.index().0, (start, start + section.size()));
        }
    }
    bounds
}

/// Every sized symbol of a flash section (not the section and file symbols), in the
/// symbol table's order.
pub fn flash_symbols(file: &object::File<'_>) -> Result<Vec<Placed>> {
    let bounds = flash_sections(file);
    // Thumb function symbols carry the instruction set in bit 0 of their address.
    let thumb = file.architecture() == object::Architecture::Arm;
    let mut placed = Vec::new();
    for sym in file.symbols() {
        let Some(object::SectionIndex(section)) = sym.section_index() else {
            continue;
        };
        if sym.size() == 0
            || !bounds.contains_key(&section)
            || matches!(sym.kind(), SymbolKind::Section | SymbolKind::File)
        {
            continue;
        }
        let function = sym.kind() == SymbolKind::Text;
        let start = if function && thumb {
            sym.address() & !1
        } else {
            sym.address()
        };
        let name = sym.name().context("a symbol's name")?.to_string();
        placed.push(Placed {
            section,
            start,
            size: sym.size(),
            name,
            function,
        });
    }
    Ok(placed)
}

/// Every sized symbol of a flash section with the bytes it alone covers.
fn attribute(file: &object::File<'_>) -> Result<Vec<Attributed>> {
    let bounds = flash_sections(file);
    let mut placed = flash_symbols(file)?;
    // Larger first at one address, so that an alias never takes its target's bytes.
    placed.sort_by(|a, b| {
        (a.section, a.start, std::cmp::Reverse(a.size), &a.name).cmp(&(
            b.section,
            b.start,
            std::cmp::Reverse(b.size),
            &b.name,
        ))
    });
    let mut covered: BTreeMap<usize, u64> = BTreeMap::new();
    let mut out = Vec::new();
    for p in placed {
        let (lo, hi) = bounds[&p.section];
        let end = (p.start + p.size).min(hi);
        let cursor = covered.entry(p.section).or_insert(lo);
        let from = p.start.max(*cursor);
        if end <= from {
            continue;
        }
        *cursor = end;
        let (name, krate, module) = owner(&p.name);
        out.push(Attributed {
            name,
            krate,
            module,
            bytes: end - from,
            function: p.function,
        });
    }
    Ok(out)
}

/// Groups attributed symbols by crate and module and picks the `top` largest functions.
fn summarise(image: &Image, attributed: &[Attributed], top: usize) -> Breakdown {
    let mut crates = BTreeMap::new();
    let mut modules = BTreeMap::new();
    for a in attributed {
        *crates.entry(a.krate.clone()).or_insert(0) += a.bytes;
        *modules.entry(a.module.clone()).or_insert(0) += a.bytes;
    }
    let mut functions: Vec<(String, u64)> = attributed
        .iter()
        .filter(|a| a.function)
        .map(|a| (a.name.clone(), a.bytes))
        .collect();
    functions = largest_first(functions);
    functions.truncate(top);
    let flash = image.sections.flash();
    let total: u64 = attributed.iter().map(|a| a.bytes).sum();
    Breakdown {
        image: image.name.clone(),
        flash,
        crates: largest_first(crates.into_iter().collect()),
        modules: largest_first(modules.into_iter().collect()),
        functions,
        // Attribution stays inside the flash sections, so it never exceeds their sum.
        unattributed: flash.saturating_sub(total),
    }
}

fn largest_first(mut v: Vec<(String, u64)>) -> Vec<(String, u64)> {
    v.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    v
}

/// The demangled name (without hash), crate and module of the symbol `raw`.
pub fn owner(raw: &str) -> (String, String, String) {
    let Ok(demangled) = rustc_demangle::try_demangle(raw) else {
        let krate = unmangled_owner(raw).to_string();
        return (raw.to_string(), krate.clone(), krate);
    };
    let name = format!("{demangled:#}");
    let (krate, module) = path_owner(&name);
    (name, krate, module)
}

fn unmangled_owner(name: &str) -> &'static str {
    if CORTEX_M_RT.contains(&name) {
        "cortex_m_rt"
    } else if name.starts_with(".L") {
        ANONYMOUS
    } else if name.starts_with("__aeabi_") || is_libgcc_helper(name) || BUILTIN_C.contains(&name) {
        "compiler_builtins"
    } else {
        UNMANGLED
    }
}

/// libgcc's helper naming, which compiler-builtins follows: `__` + lowercase letters, ending
/// in the operand count (`__udivmoddi4`, `__clzsi2`, `__adddf3`).
fn is_libgcc_helper(name: &str) -> bool {
    name.strip_prefix("__").is_some_and(|rest| {
        rest.ends_with(|c: char| c.is_ascii_digit())
            && rest
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit())
    })
}

/// Crate and module of a demangled path (see the module documentation).
fn path_owner(name: &str) -> (String, String) {
    let segments = split_path(name);
    // The last impl block on the path names the implementing type.
    let impl_at = segments.iter().rposition(|s| s.starts_with('<'));
    let owner_path = match impl_at {
        Some(i) => impl_owner(&segments[i]),
        None => segments[..segments.len().saturating_sub(1)]
            .iter()
            .map(|s| strip_generics(s).to_string())
            .collect(),
    };
    let owner_path = if owner_path.is_empty() {
        vec![strip_generics(&segments[0]).to_string()]
    } else {
        owner_path
    };
    let module = owner_path[..owner_path.len().min(2)].join("::");
    (owner_path[0].clone(), module)
}

/// The parent path of the implementing type of `<T as Trait>`, `<T>`, `<impl Trait for T>`
/// or `<impl T>` (the trait's parent when `T` has no crate).
fn impl_owner(segment: &str) -> Vec<String> {
    let inner = segment
        .strip_prefix('<')
        .and_then(|s| s.strip_suffix('>'))
        .unwrap_or(segment);
    let (ty, tr) = if let Some(body) = inner.strip_prefix("impl ") {
        match split_top(body, " for ") {
            Some((tr, ty)) => (ty, Some(tr)),
            None => (body, None),
        }
    } else {
        match split_top(inner, " as ") {
            Some((ty, tr)) => (ty, Some(tr)),
            None => (inner, None),
        }
    };
    let parent = |t: &str| {
        let path = type_path(t);
        (path.len() >= 2).then(|| path[..path.len() - 1].to_vec())
    };
    parent(ty)
        .or_else(|| tr.and_then(parent))
        .unwrap_or_default()
}

/// The leading path of a type, past references, pointers, `dyn` and an array's bracket:
/// `&mut a::b::T<u8>` gives `[a, b, T]`, `u32` gives `[u32]`.
fn type_path(ty: &str) -> Vec<String> {
    let mut t = ty.trim();
    loop {
        let before = t;
        for prefix in [
            "&", "mut ", "*const ", "*mut ", "dyn ", "[", "'_ ", "'static ",
        ] {
            t = t.strip_prefix(prefix).unwrap_or(t).trim_start();
        }
        if t == before {
            break;
        }
    }
    let end = t
        .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
        .unwrap_or(t.len());
    t[..end]
        .split("::")
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect()
}

/// `s` split at the first `sep` outside any brackets.
fn split_top<'a>(s: &'a str, sep: &str) -> Option<(&'a str, &'a str)> {
    let mut depth = 0i32;
    let mut prev = ' ';
    for (i, c) in s.char_indices() {
        match c {
            '<' | '(' | '[' | '{' => depth += 1,
            // `->` in a function pointer type is no bracket.
            '>' if prev != '-' => depth -= 1,
            ')' | ']' | '}' => depth -= 1,
            _ if depth == 0 && s[i..].starts_with(sep) => {
                return Some((&s[..i], &s[i + sep.len()..]));
            }
            _ => {}
        }
        prev = c;
    }
    None
}

/// The `::`-separated segments of a demangled path, brackets kept whole.
fn split_path(name: &str) -> Vec<String> {
    let mut segments = Vec::new();
    let mut rest = name;
    while let Some((head, tail)) = split_top(rest, "::") {
        segments.push(head.to_string());
        rest = tail;
    }
    segments.push(rest.to_string());
    segments
}

/// A path segment without its generic arguments: `Vec<u8>` gives `Vec`.
fn strip_generics(segment: &str) -> &str {
    if segment.starts_with('<') {
        return segment;
    }
    segment.split('<').next().unwrap_or(segment)
}

/// The breakdown as markdown tables: by crate, by module, and the largest functions.
pub fn tables(b: &Breakdown) -> String {
    let mut t = String::new();
    let groups = |what: &str, rows: &[(String, u64)], t: &mut String| {
        let _ = writeln!(t, "\n{}: flash {} B by {what}\n", b.image, b.flash);
        let mut body: Vec<[String; 3]> = rows
            .iter()
            .map(|(n, bytes)| [format!("`{n}`"), bytes.to_string(), share(*bytes, b.flash)])
            .collect();
        body.push([
            "unattributed".into(),
            b.unattributed.to_string(),
            share(b.unattributed, b.flash),
        ]);
        body.push(["total".into(), b.flash.to_string(), share(b.flash, b.flash)]);
        t.push_str(&markdown([what, "bytes", "share"], &body));
    };
    groups("crate", &b.crates, &mut t);
    groups("module", &b.modules, &mut t);
    let _ = writeln!(
        t,
        "\n{}: the {} largest functions\n",
        b.image,
        b.functions.len()
    );
    let body: Vec<[String; 3]> = b
        .functions
        .iter()
        .map(|(n, bytes)| [format!("`{n}`"), bytes.to_string(), share(*bytes, b.flash)])
        .collect();
    t.push_str(&markdown(["function", "bytes", "share"], &body));
    t
}

fn share(part: u64, whole: u64) -> String {
    let pct = if whole == 0 {
        0.0
    } else {
        part as f64 * 100.0 / whole as f64
    };
    format!("{pct:.1} %")
}

/// A markdown table, columns padded to their widest cell, the figures right-aligned.
fn markdown(head: [&str; 3], body: &[[String; 3]]) -> String {
    let mut w = head.map(str::len);
    for row in body {
        for (wi, cell) in w.iter_mut().zip(row) {
            *wi = (*wi).max(cell.len());
        }
    }
    let [w0, w1, w2] = w;
    let mut t = format!(
        "| {:<w0$} | {:>w1$} | {:>w2$} |\n",
        head[0], head[1], head[2]
    );
    let _ = writeln!(
        t,
        "|:{}|{}:|{}:|",
        "-".repeat(w0 + 1),
        "-".repeat(w1 + 1),
        "-".repeat(w2 + 1)
    );
    for [a, b, c] in body {
        let _ = writeln!(t, "| {a:<w0$} | {b:>w1$} | {c:>w2$} |");
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn owned(raw: &str) -> (String, String, String) {
        owner(raw)
    }

    #[test]
    fn legacy_and_v0_paths_give_their_first_segments() {
        assert_eq!(
            owned("_ZN13lynx_firmware2ik5solve17h1c3e9a70f7ffab14E"),
            (
                "lynx_firmware::ik::solve".into(),
                "lynx_firmware".into(),
                "lynx_firmware::ik".into()
            )
        );
        // A function at the crate root is in the crate's own module.
        let (_, krate, module) = owned("_ZN10lynx_board12run_one_line17h70fdad84721247b9E");
        assert_eq!(
            (krate.as_str(), module.as_str()),
            ("lynx_board", "lynx_board")
        );
        let (name, krate, module) = owned("_RNvNtCs1a2b3c_4core3fmt5write");
        assert_eq!(name, "core::fmt::write");
        assert_eq!((krate.as_str(), module.as_str()), ("core", "core::fmt"));
    }

    #[test]
    fn impls_belong_to_the_implementing_type() {
        // Legacy: a trait impl of a foreign trait.
        let (name, krate, module) = owned(
            "_ZN66_$LT$lynx_firmware..fixed..Fx$u20$as$u20$core..ops..arith..Mul$GT$3mul17h0123456789abcdefE",
        );
        assert_eq!(
            name,
            "<lynx_firmware::fixed::Fx as core::ops::arith::Mul>::mul"
        );
        assert_eq!(
            (krate.as_str(), module.as_str()),
            ("lynx_firmware", "lynx_firmware::fixed")
        );
        // Legacy: `<impl Trait for Type>` inside a path.
        let (name, krate, module) = owned(
            "_ZN13lynx_firmware10trajectory3law119_$LT$impl$u20$lynx_firmware..trajectory..Trajectory$LT$T$GT$$u20$for$u20$lynx_firmware..trajectory..Motion$LT$T$GT$$GT$6sample17hda43f57ad664fe21E",
        );
        assert!(name.ends_with(">::sample"), "{name}");
        assert_eq!(
            (krate.as_str(), module.as_str()),
            ("lynx_firmware", "lynx_firmware::trajectory")
        );
        // v0: `<lynx::Fx as core::ops::Mul>::mul`, the type at the crate root.
        let (name, krate, module) =
            owned("_RNvXCs123_4lynxNtCs123_4lynx2FxNtNtCs456_4core3ops3Mul3mul");
        assert_eq!(name, "<lynx::Fx as core::ops::Mul>::mul");
        assert_eq!((krate.as_str(), module.as_str()), ("lynx", "lynx"));
        // A primitive's impl is the trait's crate's.
        let (name, krate, module) =
            owned("_RNvXs1i_NtCseold96UKqg_4core3fmtReNtB6_7Display3fmtB8_");
        assert_eq!(name, "<&str as core::fmt::Display>::fmt");
        assert_eq!((krate.as_str(), module.as_str()), ("core", "core::fmt"));
    }

    #[test]
    fn generic_arguments_do_not_move_a_function() {
        assert_eq!(
            path_owner("core::ptr::drop_in_place<lynx::Big<u8>>"),
            ("core".into(), "core::ptr".into())
        );
        assert_eq!(
            path_owner("lynx::firmware::Firmware<T>::poll"),
            ("lynx".into(), "lynx::firmware".into())
        );
    }

    #[test]
    fn unmangled_helpers_go_to_compiler_builtins_and_cortex_m_rt() {
        for n in [
            "__aeabi_uidiv",
            "__udivmoddi4",
            "__clzsi2",
            "memcmp",
            "fminf",
        ] {
            assert_eq!(owned(n).1, "compiler_builtins", "{n}");
        }
        for n in ["Reset", "__RESET_VECTOR", "DefaultHandler_"] {
            assert_eq!(owned(n).1, "cortex_m_rt", "{n}");
        }
        assert_eq!(
            owned("main"),
            ("main".into(), UNMANGLED.into(), UNMANGLED.into())
        );
        assert_eq!(owned("__cpsid").1, UNMANGLED);
        assert_eq!(
            owned(".Lanon.08db852e03dc71a8196465ef67509187.3").1,
            ANONYMOUS
        );
    }
}
