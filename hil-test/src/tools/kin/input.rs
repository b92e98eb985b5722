//! Numbers from the command line: lists, poses and damping choices, checked field by field,
//! and the errors of a refused input or of a request without an answer.

use super::*;

/// Why an input was refused. Each message names the field, the value and the limit.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InputError {
    /// A list has the wrong number of values.
    #[error("{field} has {got} values, expected {expected}")]
    Count {
        /// The field, as the user wrote it (`--q`, `"q"`, `"pose" row 2`).
        field: String,
        /// How many values it has.
        got: usize,
        /// How many it must have.
        expected: usize,
    },
    /// A value is NaN or infinite.
    #[error("{field} value {index} is {what}, expected a finite number")]
    NotFinite {
        /// The field.
        field: String,
        /// 1-based position in the list.
        index: usize,
        /// `NaN` or `infinite`.
        what: &'static str,
    },
    /// A value is not a number at all.
    #[error("{field} value {index} ({text}) is not a number")]
    NotANumber {
        /// The field.
        field: String,
        /// 1-based position in the list.
        index: usize,
        /// The offending text.
        text: String,
    },
    /// A field must be a list and is not.
    #[error("{field} is {text}, expected a list of {expected} numbers")]
    NotAList {
        /// The field.
        field: String,
        /// The value found.
        text: String,
        /// How many numbers the list must have.
        expected: usize,
    },
    /// The last row of a homogeneous matrix is not (0, 0, 0, 1).
    #[error("{field} row 4 is {row:?}, expected [0, 0, 0, 1] (within {tolerance:e})")]
    NotHomogeneous {
        /// The field.
        field: String,
        /// The row found.
        row: [f64; 4],
        /// Largest accepted deviation.
        tolerance: f64,
    },
    /// The damping setting is neither a positive number nor a keyword.
    #[error("{field} is {text}, expected \"none\", \"damped\" or a number > 0")]
    Damping {
        /// The field.
        field: String,
        /// The value found.
        text: String,
    },
    /// The line is not valid JSON.
    #[error("invalid JSON ({0})")]
    Json(String),
    /// The line is not valid UTF-8.
    #[error("not UTF-8 text")]
    NotUtf8,
    /// The line is JSON but not an object.
    #[error("expected a JSON object such as {example}, got {text}")]
    NotAnObject {
        /// What a valid line looks like.
        example: &'static str,
        /// What was found (shortened).
        text: String,
    },
    /// A required field is missing.
    #[error("missing field \"{field}\" (expected an object such as {example})")]
    Missing {
        /// The field.
        field: &'static str,
        /// What a valid line looks like.
        example: &'static str,
    },
    /// A field that no kin command reads or writes.
    #[error("unknown field \"{field}\" (this command reads {reads})")]
    Unknown {
        /// The field.
        field: String,
        /// The fields the command reads.
        reads: &'static str,
    },
    /// The line is an upstream command's error report.
    #[error("the input line reports an upstream error: {0}")]
    Upstream(String),
}

/// Why a well-formed request has no answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinError {
    /// The position IK refused the pose.
    #[error("{0}")]
    Ik(IkError),
    /// The velocity solver refused the request.
    #[error("{error}{limit}", error = .0, limit = singular_limit(.0))]
    Solve(SolveError),
}

impl KinError {
    /// A short machine-readable name of the failure, for the `"kind"` field.
    pub fn kind(&self) -> &'static str {
        match self {
            KinError::Ik(IkError::NotFinite { .. })
            | KinError::Solve(SolveError::NotFinite { .. }) => "not_finite",
            KinError::Ik(IkError::NotARotation { .. }) => "not_a_rotation",
            KinError::Ik(IkError::Unreachable { .. }) => "unreachable",
            KinError::Ik(IkError::OrientationInfeasible { .. }) => "orientation_infeasible",
            KinError::Ik(IkError::OutsideLimits(_)) => "outside_limits",
            KinError::Solve(SolveError::NegativeWeight { .. }) => "negative_weight",
            KinError::Solve(SolveError::Singular { .. }) => "singular",
        }
    }
}

/// The limit behind a refused singular solve, which the firmware's message leaves implicit.
fn singular_limit(e: &SolveError) -> String {
    match e {
        SolveError::Singular { .. } => format!(
            " (plain least squares needs sigma_min >= {:e})",
            SolverConfig::<f64>::least_squares().singular_tolerance
        ),
        _ => String::new(),
    }
}

/// A failure of one request: bad input or no answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LineError {
    /// The input was refused before any computation.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The computation refused the request.
    #[error(transparent)]
    Kin(#[from] KinError),
}

impl LineError {
    /// `input` for refused input, else the [`KinError::kind`].
    pub fn kind(&self) -> &'static str {
        match self {
            LineError::Input(_) => "input",
            LineError::Kin(e) => e.kind(),
        }
    }
}

/// How the velocity solver is damped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampingChoice {
    /// `SolverConfig::damped()`, the firmware's default.
    Default,
    /// Plain least squares.
    None,
    /// Adaptive damping with this threshold and maximum.
    Adaptive(f64),
}

impl DampingChoice {
    /// Parses `none`, `damped` or a positive number; `field` names the input in errors.
    pub fn parse(field: &str, text: &str) -> Result<Self, InputError> {
        let t = text.trim();
        match t {
            "none" => return Ok(DampingChoice::None),
            "damped" => return Ok(DampingChoice::Default),
            _ => {}
        }
        match t.parse::<f64>() {
            Ok(s) => Self::from_number(field, s),
            Err(_) => Err(InputError::Damping {
                field: field.to_string(),
                text: format!("{t:?}"),
            }),
        }
    }

    pub(super) fn from_number(field: &str, s: f64) -> Result<Self, InputError> {
        if s.is_finite() && s > 0.0 {
            Ok(DampingChoice::Adaptive(s))
        } else {
            Err(InputError::Damping {
                field: field.to_string(),
                text: s.to_string(),
            })
        }
    }

    /// The solver settings this choice stands for.
    pub fn config(&self) -> SolverConfig<f64> {
        match *self {
            DampingChoice::Default => SolverConfig::damped(),
            DampingChoice::None => SolverConfig::least_squares(),
            DampingChoice::Adaptive(s) => SolverConfig {
                damping: Damping::Adaptive {
                    threshold: s,
                    max: s,
                },
                ..SolverConfig::damped()
            },
        }
    }
}

/// Parses `n` comma-separated finite numbers; `field` names the input in errors (`--q`).
pub fn parse_list<const N: usize>(field: &str, text: &str) -> Result<[f64; N], InputError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(InputError::Count {
            field: field.to_string(),
            got: parts.len(),
            expected: N,
        });
    }
    let mut out = [0.0; N];
    for (i, (slot, part)) in out.iter_mut().zip(parts).enumerate() {
        let v = part.parse::<f64>().map_err(|_| InputError::NotANumber {
            field: field.to_string(),
            index: i + 1,
            text: format!("{part:?}"),
        })?;
        *slot = finite(field, i, v)?;
    }
    Ok(out)
}

pub(super) fn finite(field: &str, i: usize, v: f64) -> Result<f64, InputError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(InputError::NotFinite {
            field: field.to_string(),
            index: i + 1,
            what: if v.is_nan() { "NaN" } else { "infinite" },
        })
    }
}

/// Largest deviation of a pose's last row from (0, 0, 0, 1).
const HOMOGENEOUS_TOLERANCE: f64 = 1e-9;

/// Checks the last row and splits a row-major 4x4 matrix into a pose.
pub fn pose_from_rows(field: &str, m: &[[f64; 4]; 4]) -> Result<Pose<f64>, InputError> {
    let last = m[3];
    let dev = last
        .iter()
        .zip([0.0, 0.0, 0.0, 1.0])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    if dev > HOMOGENEOUS_TOLERANCE {
        return Err(InputError::NotHomogeneous {
            field: field.to_string(),
            row: last,
            tolerance: HOMOGENEOUS_TOLERANCE,
        });
    }
    Ok(Pose {
        rotation: Matrix3::from_fn(|r, c| m[r][c]),
        translation: Vector3::new(m[0][3], m[1][3], m[2][3]),
    })
}

pub(super) fn rows_from_flat(v: &[f64; 16]) -> [[f64; 4]; 4] {
    std::array::from_fn(|r| std::array::from_fn(|c| v[4 * r + c]))
}
