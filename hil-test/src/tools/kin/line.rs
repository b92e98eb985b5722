//! Batch lines: one JSON object per line, read into a request of the batch's operation.

use super::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operation {
    /// `fk`.
    Fk,
    /// `jacobian`.
    Jacobian,
    /// `ik`.
    Ik,
    /// `ivk`.
    Ivk,
}

impl Operation {
    fn example(self) -> &'static str {
        match self {
            Operation::Fk => r#"{"q":[0,0,0,0,0]}"#,
            Operation::Jacobian => r#"{"q":[0,0,0,0,0],"qdot":[0,0,0,0,0]}"#,
            Operation::Ik => r#"{"pose":[[0,0,1,0.255325],[0,-1,0,0],[1,0,0,0.22225],[0,0,0,1]]}"#,
            Operation::Ivk => r#"{"q":[0,0,0,0,0],"xi":[0,0,0,0,0,0],"damping":"none"}"#,
        }
    }

    fn reads(self) -> &'static str {
        match self {
            Operation::Fk => r#""q""#,
            Operation::Jacobian => r#""q" and optionally "qdot""#,
            Operation::Ik => r#""pose""#,
            Operation::Ivk => r#""q", "xi" and optionally "damping""#,
        }
    }

    fn reads_field(self, key: &str) -> bool {
        match self {
            Operation::Fk => key == "q",
            Operation::Jacobian => matches!(key, "q" | "qdot"),
            Operation::Ik => key == "pose",
            Operation::Ivk => matches!(key, "q" | "xi" | "damping"),
        }
    }
}

/// Fields some kin command prints: accepted (and ignored) on input so that one command's
/// JSON can be piped into another.
const PASS_THROUGH: &[&str] = &[
    "q",
    "qdot",
    "xi",
    "pose",
    "joint_origins",
    "jacobian",
    "singular_values",
    "rank",
    "manipulability",
    "singularity",
    "branches",
    "residual",
    "relative_residual",
    "sigma_min",
    "damping",
    "quality",
];

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 40 {
        let head: String = s.chars().take(37).collect();
        format!("{head}...")
    } else {
        s
    }
}

fn json_list<const N: usize>(field: &str, v: &Value) -> Result<[f64; N], InputError> {
    let Some(items) = v.as_array() else {
        return Err(InputError::NotAList {
            field: field.to_string(),
            text: short(v),
            expected: N,
        });
    };
    if items.len() != N {
        return Err(InputError::Count {
            field: field.to_string(),
            got: items.len(),
            expected: N,
        });
    }
    let mut out = [0.0; N];
    for (i, (slot, item)) in out.iter_mut().zip(items).enumerate() {
        let x = item.as_f64().ok_or_else(|| InputError::NotANumber {
            field: field.to_string(),
            index: i + 1,
            text: short(item),
        })?;
        *slot = finite(field, i, x)?;
    }
    Ok(out)
}

fn json_pose(v: &Value) -> Result<[[f64; 4]; 4], InputError> {
    let nested = v
        .as_array()
        .and_then(|a| a.first())
        .is_some_and(Value::is_array);
    if !nested {
        return json_list::<16>("\"pose\"", v).map(|f| rows_from_flat(&f));
    }
    let rows = json_list_of_rows(v)?;
    Ok(rows)
}

fn json_list_of_rows(v: &Value) -> Result<[[f64; 4]; 4], InputError> {
    let items = v.as_array().map(Vec::as_slice).unwrap_or_default();
    if items.len() != 4 {
        return Err(InputError::Count {
            field: "\"pose\" (rows)".to_string(),
            got: items.len(),
            expected: 4,
        });
    }
    let mut out = [[0.0; 4]; 4];
    for (r, (slot, row)) in out.iter_mut().zip(items).enumerate() {
        *slot = json_list::<4>(&format!("\"pose\" row {}", r + 1), row)?;
    }
    Ok(out)
}

/// Parses one batch line (already known not to be blank) into a request.
pub fn parse_line(
    op: Operation,
    line: &str,
    default_damping: DampingChoice,
) -> Result<Request, InputError> {
    let value: Value = serde_json::from_str(line).map_err(|e| InputError::Json(e.to_string()))?;
    let Value::Object(map) = value else {
        return Err(InputError::NotAnObject {
            example: op.example(),
            text: short(&value),
        });
    };
    if let Some(e) = map.get("error") {
        return Err(InputError::Upstream(
            e.as_str().map_or_else(|| short(e), str::to_string),
        ));
    }
    for key in map.keys() {
        if !op.reads_field(key) && !PASS_THROUGH.contains(&key.as_str()) {
            return Err(InputError::Unknown {
                field: key.clone(),
                reads: op.reads(),
            });
        }
    }
    let need = |field: &'static str| -> Result<&Value, InputError> {
        map.get(field).ok_or(InputError::Missing {
            field,
            example: op.example(),
        })
    };
    Ok(match op {
        Operation::Fk => Request::Fk {
            q: json_list("\"q\"", need("q")?)?,
        },
        Operation::Jacobian => Request::Jacobian {
            q: json_list("\"q\"", need("q")?)?,
            qdot: optional(&map, "qdot")
                .map(|v| json_list("\"qdot\"", v))
                .transpose()?,
        },
        Operation::Ik => Request::Ik {
            pose: json_pose(need("pose")?)?,
        },
        Operation::Ivk => Request::Ivk {
            q: json_list("\"q\"", need("q")?)?,
            xi: json_list("\"xi\"", need("xi")?)?,
            damping: match optional(&map, "damping") {
                None => default_damping,
                Some(Value::String(s)) => DampingChoice::parse("\"damping\"", s)?,
                Some(Value::Number(n)) => {
                    DampingChoice::from_number("\"damping\"", n.as_f64().unwrap_or(f64::NAN))?
                }
                Some(other) => {
                    return Err(InputError::Damping {
                        field: "\"damping\"".to_string(),
                        text: short(other),
                    });
                }
            },
        },
    })
}

/// A field that is present and not null.
fn optional<'a>(map: &'a Map<String, Value>, field: &str) -> Option<&'a Value> {
    map.get(field).filter(|v| !v.is_null())
}
