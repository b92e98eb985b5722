//! `lynx-hil kin`: the kinematics inspector.
//!
//! Runs the firmware's own kinematics (in `f64`) on configurations given on the command
//! line or as JSON lines, and prints the results as JSON (SI units: m, rad, s) or as an
//! aligned table for people (mm and degrees where the column name says so). The four
//! operations are forward kinematics, the Jacobian with its singularity analysis, the
//! position IK with every branch, and the inverse velocity kinematics (twist to joint rates).
//!
//! Batch mode reads one JSON object per line and answers one line per input line, flushed
//! as it goes, so it can be driven through a pipe. A line that fails is answered with
//! `{"line": n, "error": "...", "kind": "..."}` (and the message on stderr), the batch goes
//! on, and the exit status is non-zero at the end.

use std::fmt::{self, Write as _};
use std::fs::File;
use std::io::{self, BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use lynx_firmware::fk::{self, Pose};
use lynx_firmware::ik::{self, Base, Elbow, IkConfig, IkError};
use lynx_firmware::jacobian::{self, Twist};
use lynx_firmware::nalgebra::{Matrix3, Vector3};
use lynx_firmware::robot::{JOINTS, Joints, Robot};
use lynx_firmware::singularity::{self, Tolerances};
use lynx_firmware::twist::{self, Damping, Quality, SolveError, SolverConfig, Workspace};
use serde::Serialize;
use serde_json::{Map, Value};
use thiserror::Error;

mod args;
mod evaluate;
mod input;
mod line;
mod table;

pub use args::*;
pub use evaluate::*;
pub use input::*;
pub use line::*;
pub use table::*;

#[derive(Serialize)]
struct ErrorLine<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    line: Option<usize>,
    error: String,
    kind: &'a str,
}

/// Writes one answer (JSON line or table block) and flushes it.
fn emit(out: &mut dyn Write, output: &Output, json: bool, header: Option<usize>) -> Result<()> {
    if json {
        serde_json::to_writer(&mut *out, output).context("writing JSON output")?;
        writeln!(out)?;
    } else {
        if let Some(n) = header {
            writeln!(out, "line {n}:")?;
        }
        let table = render_table(output).context("formatting the table")?;
        write!(out, "{table}")?;
        if header.is_some() {
            writeln!(out)?;
        }
    }
    out.flush()?;
    Ok(())
}

/// Runs a batch: one answer per non-blank input line, flushed per line. Failures are
/// reported per line (JSON error object on `out` in JSON mode, the message on `err`) and
/// the batch goes on. Returns whether every line succeeded.
pub fn run_batch(
    op: Operation,
    input: &mut dyn BufRead,
    out: &mut dyn Write,
    err: &mut dyn Write,
    json: bool,
    default_damping: DampingChoice,
) -> Result<bool> {
    let mut all_ok = true;
    let mut buf = Vec::new();
    let mut n = 0usize;
    loop {
        buf.clear();
        let read = input
            .read_until(b'\n', &mut buf)
            .context("reading the batch input")?;
        if read == 0 {
            break;
        }
        n += 1;
        let result = match std::str::from_utf8(&buf) {
            Err(_) => Err(LineError::Input(InputError::NotUtf8)),
            Ok(text) if text.trim().is_empty() => continue,
            Ok(text) => parse_line(op, text.trim(), default_damping)
                .map_err(LineError::from)
                .and_then(|r| evaluate(&r)),
        };
        let written = match result {
            Ok(output) => emit(out, &output, json, Some(n)),
            Err(e) => {
                all_ok = false;
                writeln!(err, "line {n}: {e}")?;
                if json {
                    let line = ErrorLine {
                        line: Some(n),
                        error: e.to_string(),
                        kind: e.kind(),
                    };
                    serde_json::to_writer(&mut *out, &line)
                        .context("writing JSON output")
                        .and_then(|()| Ok(writeln!(out)?))
                        .and_then(|()| Ok(out.flush()?))
                } else {
                    Ok(())
                }
            }
        };
        if let Err(e) = written {
            if is_broken_pipe(&e) {
                // The reader went away: nobody is left to answer.
                return Ok(all_ok);
            }
            return Err(e);
        }
    }
    Ok(all_ok)
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe)
    })
}

fn single_request(op: &KinOp) -> Result<Request, InputError> {
    let missing = |flag: &'static str| InputError::Missing {
        field: flag,
        example: "(see --help)",
    };
    Ok(match op {
        KinOp::Fk(a) => Request::Fk {
            q: a.joints.angles()?,
        },
        KinOp::Jacobian(a) => Request::Jacobian {
            q: a.joints.angles()?,
            qdot: a
                .qdot
                .as_deref()
                .map(|t| parse_list("--qdot", t))
                .transpose()?,
        },
        KinOp::Ik(a) => Request::Ik {
            pose: rows_from_flat(&parse_list(
                "--pose",
                a.pose.as_deref().ok_or_else(|| missing("--pose"))?,
            )?),
        },
        KinOp::Ivk(a) => Request::Ivk {
            q: a.joints.angles()?,
            xi: parse_list("--xi", a.xi.as_deref().ok_or_else(|| missing("--xi"))?)?,
            damping: DampingChoice::parse("--damping", &a.damping)?,
        },
    })
}

/// Runs `lynx-hil kin` on the process's standard streams. `Ok(FAILURE)` means some batch
/// line failed (already reported); `Err` is a failure of the whole command.
pub fn run(args: &KinArgs) -> Result<ExitCode> {
    let (op, io_args) = match &args.op {
        KinOp::Fk(a) => (Operation::Fk, &a.io),
        KinOp::Jacobian(a) => (Operation::Jacobian, &a.io),
        KinOp::Ik(a) => (Operation::Ik, &a.io),
        KinOp::Ivk(a) => (Operation::Ivk, &a.io),
    };
    let stdout = io::stdout();
    let mut out = stdout.lock();
    let Some(path) = &io_args.batch else {
        let output = evaluate(&single_request(&args.op)?)?;
        return match emit(&mut out, &output, io_args.json, None) {
            Err(e) if !is_broken_pipe(&e) => Err(e),
            _ => Ok(ExitCode::SUCCESS),
        };
    };
    let default_damping = match &args.op {
        KinOp::Ivk(a) => DampingChoice::parse("--damping", &a.damping)?,
        _ => DampingChoice::Default,
    };
    let stderr = io::stderr();
    let mut err = stderr.lock();
    let mut input: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(io::stdin().lock())
    } else {
        let file = File::open(path)
            .with_context(|| format!("cannot open batch file {}", path.display()))?;
        Box::new(BufReader::new(file))
    };
    let ok = run_batch(
        op,
        &mut input,
        &mut out,
        &mut err,
        io_args.json,
        default_damping,
    )?;
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn parse_list_names_the_field_the_value_and_the_count() {
        assert_eq!(
            parse_list::<5>("--q", "0, 1,-2,3e-1,4").unwrap(),
            [0.0, 1.0, -2.0, 0.3, 4.0]
        );
        assert_eq!(
            parse_list::<5>("--q", "1,2,3,4").unwrap_err().to_string(),
            "--q has 4 values, expected 5"
        );
        assert_eq!(
            parse_list::<5>("--q", "1,NaN,3,4,5")
                .unwrap_err()
                .to_string(),
            "--q value 2 is NaN, expected a finite number"
        );
        assert_eq!(
            parse_list::<5>("--q", "1,2,abc,4,5")
                .unwrap_err()
                .to_string(),
            "--q value 3 (\"abc\") is not a number"
        );
        assert!(matches!(
            parse_list::<5>("--q", "1,2,3,inf,5"),
            Err(InputError::NotFinite {
                index: 4,
                what: "infinite",
                ..
            })
        ));
    }

    #[test]
    fn batch_lines_are_validated_field_by_field() {
        let d = DampingChoice::Default;
        let e = |line: &str| {
            parse_line(Operation::Jacobian, line, d)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(e(r#"{"q":[1,2,3,4]}"#), "\"q\" has 4 values, expected 5");
        assert_eq!(
            e(r#"{"q":[1,2,"abc",4,5]}"#),
            "\"q\" value 3 (\"abc\") is not a number"
        );
        assert!(e(r#"{"q":[1,2,3"#).starts_with("invalid JSON"));
        assert!(e(r#"{"qq":[1,2,3,4,5]}"#).starts_with("unknown field \"qq\""));
        assert!(e(r#"{}"#).starts_with("missing field \"q\""));
        assert!(e(r#"[1,2,3,4,5]"#).starts_with("expected a JSON object"));
        // Another command's output fields pass through.
        let r = parse_line(
            Operation::Ik,
            r#"{"q":[0,0,0,0,0],"pose":[[0,0,1,0.1],[0,-1,0,0],[1,0,0,0.2],[0,0,0,1]],"joint_origins":{}}"#,
            d,
        )
        .unwrap();
        assert_eq!(
            r,
            Request::Ik {
                pose: [
                    [0.0, 0.0, 1.0, 0.1],
                    [0.0, -1.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0, 0.2],
                    [0.0, 0.0, 0.0, 1.0]
                ]
            }
        );
        let bad_row = parse_line(
            Operation::Ik,
            r#"{"pose":[[0,0,1,0.1],[0,-1,0],[1,0,0,0.2],[0,0,0,1]]}"#,
            d,
        )
        .unwrap_err();
        assert_eq!(
            bad_row.to_string(),
            "\"pose\" row 2 has 3 values, expected 4"
        );
    }

    #[test]
    fn damping_choices_map_to_the_solver_settings() {
        assert_eq!(
            DampingChoice::parse("--damping", "none").unwrap().config(),
            SolverConfig::least_squares()
        );
        assert_eq!(
            DampingChoice::parse("--damping", "damped")
                .unwrap()
                .config(),
            SolverConfig::damped()
        );
        let c = DampingChoice::parse("--damping", "0.05").unwrap().config();
        assert_eq!(
            c.damping,
            Damping::Adaptive {
                threshold: 0.05,
                max: 0.05
            }
        );
        for bad in ["0", "-1", "NaN", "lots"] {
            assert!(DampingChoice::parse("--damping", bad).is_err(), "{bad}");
        }
        let r = parse_line(
            Operation::Ivk,
            r#"{"q":[0,0,0,0,0],"xi":[0,0,0,0,0,0],"damping":0.03}"#,
            DampingChoice::None,
        )
        .unwrap();
        assert!(matches!(
            r,
            Request::Ivk {
                damping: DampingChoice::Adaptive(s),
                ..
            } if s == 0.03
        ));
    }

    #[test]
    fn jacobian_report_agrees_with_the_seeds_singular_cases() {
        let a = jacobian_report(&[0.0, 0.0, FRAC_PI_2, 0.0, 0.0], None);
        assert_eq!((a.rank, a.singularity), (3, "both"));
        let b = jacobian_report(&[0.0, 0.5, -FRAC_PI_2, 0.0, 0.0], None);
        assert_eq!((b.rank, b.singularity), (4, "elbow"));
        // Manipulability against the closed form a2 a3 |c3| sqrt(K^2 + c234^2).
        let q = [0.2, 0.3, 0.4, -0.5, 0.6];
        let r = jacobian_report(&q, None);
        let (a2, a3, d5) = (0.14605f64, 0.187325f64, 0.068f64);
        let k = q[1].sin() * a2 + (q[1] + q[2]).cos() * a3 + (q[1] + q[2] + q[3]).cos() * d5;
        let c234 = (q[1] + q[2] + q[3]).cos();
        let want = a2 * a3 * q[2].cos().abs() * (k * k + c234 * c234).sqrt();
        assert!(
            (r.manipulability - want).abs() < 1e-7 * want,
            "{}",
            r.manipulability
        );
    }

    #[test]
    fn tables_name_their_units() {
        let t = render_table(&Output::Fk(forward_kinematics(&[0.0; 5]))).unwrap();
        assert!(t.contains("x_mm") && t.contains("q_deg"));
        // The tool at q = 0: (a3 + d5, 0, d1 + a2) = (255.325, 0, 222.250) mm.
        let tool = t.lines().find(|l| l.starts_with("tool")).unwrap();
        let nums: Vec<f64> = tool
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(nums, vec![255.325, 0.0, 222.25]);
    }
}
