//! The command line of `lynx-hil kin`: its operations and their arguments.

use super::*;

const KIN_AFTER_HELP: &str = r#"Units: JSON is SI (m, rad, m/s, rad/s). Tables show mm and degrees where the
column name says so (x_mm, q1_deg); JSON never does. The robot is the firmware's
description, whose figures are f32: d1 + a2 prints as 0.22225000709295273 m.

Batch mode (--batch FILE, '-' = stdin) reads one JSON object per line and prints
one JSON line (with --json) or one table block per input line, flushed per line.
Blank lines are skipped. Fields that other kin commands print (such as "pose" and
"joint_origins" from fk) are accepted and ignored, so `kin fk --json` can be piped
into `kin ik --batch -`; any other field is an error. A failed line prints
{"line": n, "error": "...", "kind": "..."} (kind: input, unreachable,
orientation_infeasible, not_a_rotation, not_finite, singular), the batch goes on,
and the exit status is 1 at the end. In single mode a failure is a message on
stderr and exit status 1.

Examples:
  lynx-hil kin fk --q 0,0,0,0,0
  lynx-hil kin jacobian --q 0,0,1.5707963267948966,0,0 --json
  echo '{"q":[1,1.1,1.2,1.3,1.4]}' | lynx-hil kin jacobian --batch - --json
  lynx-hil kin fk --q 0.3,0.4,-0.6,0.5,0.2 --json | lynx-hil kin ik --batch -
  lynx-hil kin ivk --q 1,1.1,1.2,1.3,1.4 --xi 0.1,0,0,0,0,0.2 --damping none"#;

/// Arguments of `lynx-hil kin`.
#[derive(Debug, Args)]
#[command(after_long_help = KIN_AFTER_HELP)]
pub struct KinArgs {
    /// The operation.
    #[command(subcommand)]
    pub op: KinOp,
}

/// One kinematics operation.
#[derive(Debug, Subcommand)]
pub enum KinOp {
    /// Forward kinematics: the tool pose and the joint origins.
    ///
    /// JSON: {"q", "pose" (4x4 homogeneous, row-major, m), "joint_origins" {"base",
    /// "shoulder", "elbow", "wrist", "tool"} (m, frame 0)}. Batch lines: {"q": [5 values]}.
    Fk(FkArgs),
    /// The 6x5 Jacobian, its singular values, rank, manipulability and singularity.
    ///
    /// Rows v_x, v_y, v_z, w_x, w_y, w_z in frame 0, reference point the tool point.
    /// JSON: {"q", "jacobian" (6 rows of 5), "singular_values" (largest first), "rank",
    /// "manipulability" (product of the singular values), "singularity"
    /// (none|elbow|wrist_over_base|both)}, plus "qdot" and "xi" = J qdot when joint rates
    /// are given. Batch lines: {"q": [5 values], "qdot": [5 values] (optional)}.
    Jacobian(JacobianArgs),
    /// Position inverse kinematics: every branch (base front/back, elbow up/down).
    ///
    /// JSON: {"pose", "branches": [{"q", "base" (front|back), "elbow" (up|down),
    /// "within_limits", "violation" (null or {"joint" (1-based), "value", "limit" (rad),
    /// "message"})}]}. Batch lines: {"pose": 4x4 rows or 16 numbers row-major}. An
    /// unreachable or infeasible pose is a failure of kind unreachable,
    /// orientation_infeasible, not_a_rotation or not_finite.
    Ik(IkArgs),
    /// Inverse velocity kinematics: joint rates for a tool twist, by (damped) least squares.
    ///
    /// JSON: {"q", "xi", "qdot" (rad/s), "residual" (xi - J qdot), "relative_residual",
    /// "sigma_min", "damping" (the lambda applied), "quality" (exact|degraded|infeasible)}.
    /// Batch lines: {"q": five numbers, "xi": six numbers, "damping": number or "none" (optional, default
    /// --damping)}. Plain least squares at a singular configuration fails with kind singular.
    Ivk(IvkArgs),
}

/// Output and batch options shared by every operation.
#[derive(Debug, Args)]
pub struct IoArgs {
    /// Print JSON (one line per result, SI units) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Read JSON lines from FILE ('-' = stdin) instead of the command-line values.
    #[arg(long, value_name = "FILE")]
    pub batch: Option<PathBuf>,
}

/// The joint angles of one configuration, as `--q` (not with `--batch`).
#[derive(Debug, Args)]
pub struct JointsArg {
    /// Joint angles q1..q5 (rad), comma-separated.
    #[arg(
        long,
        value_name = "Q1,..,Q5",
        allow_hyphen_values = true,
        required_unless_present = "batch",
        conflicts_with = "batch"
    )]
    pub q: Option<String>,
}

impl JointsArg {
    /// The angles, checked; the flag is required outside batch mode.
    pub fn angles(&self) -> Result<[f64; JOINTS], InputError> {
        let text = self.q.as_deref().ok_or(InputError::Missing {
            field: "--q",
            example: "(see --help)",
        })?;
        parse_list("--q", text)
    }
}

/// Arguments of `kin fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// The configuration.
    #[command(flatten)]
    pub joints: JointsArg,
    /// Output and batch options.
    #[command(flatten)]
    pub io: IoArgs,
}

/// Arguments of `kin jacobian`.
#[derive(Debug, Args)]
pub struct JacobianArgs {
    /// The configuration.
    #[command(flatten)]
    pub joints: JointsArg,
    /// Joint rates (rad/s), comma-separated: also prints the tool twist xi = J qdot.
    #[arg(
        long,
        value_name = "QD1,..,QD5",
        allow_hyphen_values = true,
        conflicts_with = "batch"
    )]
    pub qdot: Option<String>,
    /// Output and batch options.
    #[command(flatten)]
    pub io: IoArgs,
}

/// Arguments of `kin ik`.
#[derive(Debug, Args)]
pub struct IkArgs {
    /// The tool pose: 16 comma-separated numbers, the 4x4 homogeneous matrix row-major (m).
    #[arg(
        long,
        value_name = "R11,..,1",
        allow_hyphen_values = true,
        required_unless_present = "batch",
        conflicts_with = "batch"
    )]
    pub pose: Option<String>,
    /// Output and batch options.
    #[command(flatten)]
    pub io: IoArgs,
}

/// Arguments of `kin ivk`.
#[derive(Debug, Args)]
pub struct IvkArgs {
    /// The configuration.
    #[command(flatten)]
    pub joints: JointsArg,
    /// The tool twist v_x,v_y,v_z (m/s), w_x,w_y,w_z (rad/s) in frame 0.
    #[arg(
        long,
        value_name = "VX,..,WZ",
        allow_hyphen_values = true,
        required_unless_present = "batch",
        conflicts_with = "batch"
    )]
    pub xi: Option<String>,
    /// Damping: "none" (plain least squares), a number s > 0 (adaptive damping that starts
    /// at sigma_min = s and reaches lambda = s at the singularity), or "damped" (the
    /// firmware's default, 0.02). In batch mode a line's "damping" overrides it.
    #[arg(
        long,
        value_name = "none|S|damped",
        default_value = "damped",
        allow_hyphen_values = true
    )]
    pub damping: String,
    /// Output and batch options.
    #[command(flatten)]
    pub io: IoArgs,
}
