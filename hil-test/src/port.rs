//! The boundary between the harness and a firmware: bytes in, bytes out, once per control
//! period. The harness never calls the firmware's kinematics through it; a firmware behind
//! a socket (an emulator or a real board) is another implementation of [`FirmwarePort`].

use anyhow::Result;
use lynx_firmware::firmware::{ByteSink, Firmware, SinkFull};
use lynx_firmware::link::ScalarKind;
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::scalar::{Fixed, Real};
use lynx_firmware::servo::Calibration;

use std::path::PathBuf;

use crate::qemu::{Board, QemuPort};
use crate::scenario::ScalarChoice;

/// What one control period of a firmware produced.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct PeriodOutput {
    /// Bytes on the host port (framed replies).
    pub host: Vec<u8>,
    /// Bytes on the servo port (SSC-32 commands).
    pub servo: Vec<u8>,
    /// What the period cost the firmware, as the board measured it (instructions), if it
    /// measures.
    pub cost: Option<u32>,
}

/// Memory a board's firmware used, as the board measured it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Resources {
    /// Most stack bytes in use at any time since boot (painted stack).
    pub stack_peak: u32,
    /// Bytes reserved for the stack.
    pub stack_size: u32,
    /// Statics in RAM (`.data + .bss + .uninit` of the image).
    #[serde(default)]
    pub static_ram: u64,
    /// Flash the image takes (`.vector_table + .text + .rodata + .data`).
    #[serde(default)]
    pub flash: u64,
}

impl Resources {
    /// RAM in use at the stack's high-water mark: statics plus the deepest stack.
    pub fn ram_peak(&self) -> u64 {
        self.static_ram + u64::from(self.stack_peak)
    }
}

/// A firmware the harness can drive: one call per control period.
pub trait FirmwarePort {
    /// Delivers the host bytes of this period and returns what the firmware sent.
    fn period(&mut self, to_firmware: &[u8]) -> Result<PeriodOutput>;
    /// What runs behind the port (for reports).
    fn describe(&self) -> String;
    /// The memory used so far, when the firmware runs on a board that measures it.
    fn resources(&mut self) -> Result<Option<Resources>> {
        Ok(None)
    }
}

/// The command-line choice of firmware (`--firmware`, `--elf`), shared by `run` and `bench`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FirmwareArgs {
    /// Which firmware to drive: this process's (in the scenario's scalar), or the board
    /// binary in QEMU (qemu-m4f: Cortex-M4F in f32; qemu-m0: Cortex-M0 in fixed point),
    /// checked period by period against the in-process firmware in the same scalar.
    #[arg(long, value_enum, default_value_t = FirmwareArg::InProcess)]
    pub firmware: FirmwareArg,
    /// The board binary (default: where its build command puts it).
    #[arg(long, value_name = "ELF")]
    pub elf: Option<PathBuf>,
}

/// The values of `--firmware`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum FirmwareArg {
    /// The firmware in this process.
    #[default]
    InProcess,
    /// MPS2-AN386 in QEMU (Cortex-M4F, f32).
    QemuM4f,
    /// MPS2-AN385 in QEMU (Cortex-M0 instruction set, fixed point).
    QemuM0,
}

impl FirmwareArgs {
    /// The firmware these arguments name; a board's binary must exist (the error names the
    /// command that builds it).
    pub fn choice(&self) -> Result<FirmwareChoice> {
        let board = match self.firmware {
            FirmwareArg::InProcess => return Ok(FirmwareChoice::InProcess),
            FirmwareArg::QemuM4f => Board::M4f,
            FirmwareArg::QemuM0 => Board::M0,
        };
        let elf = self.elf.clone().unwrap_or_else(|| board.default_elf());
        board.check_binary(&elf)?;
        Ok(FirmwareChoice::Qemu { board, elf })
    }
}

/// Which firmware a run drives.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum FirmwareChoice {
    /// The firmware in this process, in the scenario's scalar.
    #[default]
    InProcess,
    /// The firmware on an emulated board (its scalar is the board's).
    Qemu {
        /// The board.
        board: Board,
        /// Its binary.
        elf: PathBuf,
    },
}

impl FirmwareChoice {
    /// The scalar a run with this firmware computes in, given the scenario's.
    pub fn scalar(&self, scenario: ScalarChoice) -> ScalarChoice {
        match self {
            FirmwareChoice::InProcess => scenario,
            FirmwareChoice::Qemu { board, .. } => board.scalar(),
        }
    }

    /// Starts a fresh firmware (power-up state).
    pub fn start(&self, scenario: ScalarChoice) -> Result<Box<dyn FirmwarePort>> {
        match self {
            FirmwareChoice::InProcess => in_process(scenario),
            FirmwareChoice::Qemu { board, elf } => Ok(Box::new(QemuPort::start(*board, elf)?)),
        }
    }

    /// A short name for reports: `in-process` or the board's.
    pub fn name(&self) -> &'static str {
        match self {
            FirmwareChoice::InProcess => "in-process",
            FirmwareChoice::Qemu { board, .. } => board.name(),
        }
    }
}

struct VecSink<'a>(&'a mut Vec<u8>);

impl ByteSink for VecSink<'_> {
    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), SinkFull> {
        self.0.extend_from_slice(bytes);
        Ok(())
    }
}

/// The firmware running in this process.
pub struct InProcess<T: Real> {
    firmware: Firmware<T>,
    scalar: &'static str,
}

impl<T: Real> InProcess<T> {
    /// A fresh firmware (power-up state) for the Lynx with the Legend calibration.
    pub fn new(kind: ScalarKind, scalar: &'static str) -> Result<Self> {
        let firmware = Firmware::new(&RobotDescription::LYNX, &Calibration::LEGEND, kind)
            .map_err(|e| anyhow::anyhow!("firmware: {e}"))?;
        Ok(InProcess { firmware, scalar })
    }
}

impl<T: Real> FirmwarePort for InProcess<T> {
    fn period(&mut self, to_firmware: &[u8]) -> Result<PeriodOutput> {
        let mut out = PeriodOutput::default();
        self.firmware.poll(
            to_firmware,
            &mut VecSink(&mut out.host),
            &mut VecSink(&mut out.servo),
        );
        Ok(out)
    }

    fn describe(&self) -> String {
        format!("in-process firmware ({})", self.scalar)
    }
}

/// The in-process firmware in the scenario's scalar.
pub fn in_process(scalar: ScalarChoice) -> Result<Box<dyn FirmwarePort>> {
    Ok(match scalar {
        ScalarChoice::F64 => Box::new(InProcess::<f64>::new(ScalarKind::F64, "f64")?),
        ScalarChoice::F32 => Box::new(InProcess::<f32>::new(ScalarKind::F32, "f32")?),
        ScalarChoice::Fixed => Box::new(InProcess::<Fixed>::new(ScalarKind::Fixed, "I16F16")?),
    })
}
