//! A board's firmware image as its ELF file says: the sections that take flash and RAM, the
//! functions linked (for soft double-precision helpers, `core::fmt` code and panics), read
//! with the `object` crate. The QEMU port reads the statics and the flash it reports;
//! `lynx-hil size` checks budgets.

use std::path::{Component, Path, PathBuf};

use object::{Object, ObjectSection, ObjectSymbol};

/// Why an image could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file does not exist.
    #[error("image file {} is missing", path.display())]
    Missing {
        /// The file asked for.
        path: PathBuf,
    },
    /// The file exists but could not be read.
    #[error("reading image file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is not an ELF object the reader understands.
    #[error("image file {} is not a readable ELF file: {reason}", path.display())]
    NotElf {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        reason: String,
    },
}

/// Sizes (bytes) of the sections cortex-m-rt's `link.x` lays out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sections {
    /// `.vector_table` (flash).
    pub vector_table: u64,
    /// `.text` (flash).
    pub text: u64,
    /// `.rodata` (flash).
    pub rodata: u64,
    /// `.data` (flash for its initial values, RAM at run time).
    pub data: u64,
    /// `.bss` (RAM).
    pub bss: u64,
    /// `.uninit` (RAM).
    pub uninit: u64,
    /// `.gnu.sgstubs` (flash; not a table column, it is empty unless TrustZone is used).
    pub sgstubs: u64,
    /// `.boot2` (flash: the RP2040's second-stage bootloader in the first 256 bytes; not a
    /// table column, it is empty on other chips).
    pub boot2: u64,
}

impl Sections {
    /// Flash used: vector table, code, read-only data, the initial values of `.data` (and
    /// `.gnu.sgstubs`, `.boot2`).
    pub fn flash(&self) -> u64 {
        self.vector_table + self.text + self.rodata + self.data + self.sgstubs + self.boot2
    }

    /// RAM used before any stack: `.data + .bss + .uninit`.
    pub fn static_ram(&self) -> u64 {
        self.data + self.bss + self.uninit
    }
}

/// One firmware image as read from its ELF file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Name in tables and snapshots (see [`image_name`]).
    pub name: String,
    /// The ELF file.
    pub path: PathBuf,
    /// Section sizes.
    pub sections: Sections,
    /// Soft-double-precision helper symbols present, sorted, without repeats.
    pub soft_double: Vec<String>,
    /// `core::fmt` functions present (see [`is_formatting`]), demangled without their hash,
    /// sorted, without repeats.
    pub formatting: Vec<String>,
    /// `core::panicking` functions present (see [`is_panicking`]), demangled without their
    /// hash, sorted, without repeats.
    pub panicking: Vec<String>,
    /// Non-empty allocated sections outside the layout above (name, bytes): not counted.
    pub uncounted: Vec<(String, u64)>,
}

/// The generic (not ARM EABI) compiler-builtins helpers that do double-precision
/// arithmetic, comparisons or conversions in software.
const SOFT_DOUBLE_GENERIC: &[&str] = &[
    "__adddf3",
    "__subdf3",
    "__muldf3",
    "__divdf3",
    "__negdf2",
    "__powidf2",
    "__extendsfdf2",
    "__extendhfdf2",
    "__truncdfsf2",
    "__truncdfhf2",
    "__extenddftf2",
    "__trunctfdf2",
    "__fixdfsi",
    "__fixdfdi",
    "__fixdfti",
    "__fixunsdfsi",
    "__fixunsdfdi",
    "__fixunsdfti",
    "__floatsidf",
    "__floatdidf",
    "__floattidf",
    "__floatunsidf",
    "__floatundidf",
    "__floatuntidf",
    "__eqdf2",
    "__nedf2",
    "__ltdf2",
    "__ledf2",
    "__gtdf2",
    "__gedf2",
    "__unorddf2",
    "__cmpdf2",
];

/// True when `name` is a soft-double-precision helper: every ARM EABI `__aeabi_d*` and
/// `__aeabi_cd*` routine, the EABI conversions to double (`__aeabi_f2d`, `__aeabi_i2d`,
/// `__aeabi_ui2d`, `__aeabi_l2d`, `__aeabi_ul2d`), and the generic `...df...` helpers.
pub fn is_soft_double(name: &str) -> bool {
    if let Some(rest) = name.strip_prefix("__aeabi_") {
        return rest.starts_with('d') || rest.starts_with("cd") || rest.ends_with("2d");
    }
    SOFT_DOUBLE_GENERIC.contains(&name)
}

/// True when the demangled symbol `name` (without its hash) is `core::fmt` code: a function
/// of the module or a method of one of its types (`<core::fmt::Formatter>::pad_integral`),
/// or an implementation of one of its traits (`<u32 as core::fmt::Display>::fmt`, and the
/// firmware's own `Display` impls). A firmware that never prints links it only
/// through panic sites whose messages take arguments (index out of range, `expect`).
pub fn is_formatting(name: &str) -> bool {
    name.starts_with("core::fmt::")
        || name.starts_with("<core::fmt::")
        || name.contains(" as core::fmt::")
}

/// True when the demangled symbol `name` (without its hash) is one of `core::panicking`'s
/// functions (`panic_fmt`, `panic_bounds_check`, `panic_const::panic_const_div_by_zero`...):
/// every panic passes through one, so an image without them has no panic site.
pub fn is_panicking(name: &str) -> bool {
    name.starts_with("core::panicking::")
}

/// The name of the image in `path`: its file stem, prefixed by `<triple>/` when the path
/// is laid out as cargo lays out cross builds (`target/<triple>/<profile>/.../<file>`),
/// so that the same binary built for two targets gets two names.
pub fn image_name(path: &Path) -> String {
    let stem = path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into(),
    );
    let parts: Vec<&std::ffi::OsStr> = path
        .components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s),
            _ => None,
        })
        .collect();
    let triple = parts
        .iter()
        .rposition(|p| *p == "target")
        // A triple directory holds a profile directory that holds the file.
        .filter(|&i| parts.len() >= i + 4)
        .and_then(|i| parts.get(i + 1))
        .map(|p| p.to_string_lossy())
        .filter(|p| p.matches('-').count() >= 2);
    match triple {
        Some(t) => format!("{t}/{stem}"),
        None => stem,
    }
}

/// The bytes of the ELF file at `path`.
pub fn read_elf_bytes(path: &Path) -> Result<Vec<u8>, ReadError> {
    std::fs::read(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            ReadError::Missing {
                path: path.to_path_buf(),
            }
        } else {
            ReadError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
    })
}

/// `bytes` (read from `path`) parsed as an ELF object.
pub fn parse_elf<'a>(path: &Path, bytes: &'a [u8]) -> Result<object::File<'a>, ReadError> {
    let not_elf = |reason: String| ReadError::NotElf {
        path: path.to_path_buf(),
        reason,
    };
    let file = object::File::parse(bytes).map_err(|e| not_elf(e.to_string()))?;
    if file.format() != object::BinaryFormat::Elf {
        return Err(not_elf(format!("format {:?}", file.format())));
    }
    Ok(file)
}

/// The sections [`Sections::flash`] counts, by name.
pub const FLASH_SECTIONS: &[&str] = &[
    ".vector_table",
    ".text",
    ".rodata",
    ".data",
    ".gnu.sgstubs",
    ".boot2",
];

/// Reads the section sizes and soft-double symbols of one ELF file.
pub fn read_image(path: &Path) -> Result<Image, ReadError> {
    let bytes = read_elf_bytes(path)?;
    let file = parse_elf(path, &bytes)?;
    let mut s = Sections::default();
    let mut uncounted = Vec::new();
    for section in file.sections() {
        let slot = match section.name() {
            Ok(".vector_table") => &mut s.vector_table,
            Ok(".text") => &mut s.text,
            Ok(".rodata") => &mut s.rodata,
            Ok(".data") => &mut s.data,
            Ok(".bss") => &mut s.bss,
            Ok(".uninit") => &mut s.uninit,
            Ok(".gnu.sgstubs") => &mut s.sgstubs,
            Ok(".boot2") => &mut s.boot2,
            name => {
                let alloc = matches!(section.flags(),
                    object::SectionFlags::Elf { sh_flags, .. } if sh_flags.0 & object::elf::SHF_ALLOC.0 != 0);
                if alloc && section.size() > 0 {
                    uncounted.push((name.unwrap_or("?").to_string(), section.size()));
                }
                continue;
            }
        };
        // Summed: a relocatable object may hold several sections of one name.
        *slot += section.size();
    }
    let mut soft: Vec<String> = file
        .symbols()
        .chain(file.dynamic_symbols())
        .filter_map(|sym| sym.name().ok())
        .filter(|n| is_soft_double(n))
        .map(str::to_string)
        .collect();
    soft.sort();
    soft.dedup();
    let functions: Vec<String> = file
        .symbols()
        .filter(|sym| sym.kind() == object::SymbolKind::Text)
        .filter_map(|sym| sym.name().ok())
        .filter_map(|raw| rustc_demangle::try_demangle(raw).ok())
        .map(|d| format!("{d:#}"))
        .collect();
    let named = |keep: fn(&str) -> bool| {
        let mut names: Vec<String> = functions.iter().filter(|n| keep(n)).cloned().collect();
        names.sort();
        names.dedup();
        names
    };
    Ok(Image {
        name: image_name(path),
        path: path.to_path_buf(),
        sections: s,
        soft_double: soft,
        formatting: named(is_formatting),
        panicking: named(is_panicking),
        uncounted,
    })
}
