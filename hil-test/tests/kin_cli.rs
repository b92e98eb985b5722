//! `lynx-hil kin` as a user runs it: the built binary, its JSON, its exit status, its stderr.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_lynx-hil");
const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;

fn kin(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(BIN)
        .arg("kin")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the lynx-hil binary starts");
    child
        .stdin
        .take()
        .expect("stdin is piped")
        .write_all(stdin.as_bytes())
        .expect("stdin takes the input");
    child.wait_with_output().expect("lynx-hil finishes")
}

fn stdout_json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

fn single_json(args: &[&str]) -> Value {
    let out = kin(args, "");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), 1, "{args:?}");
    lines.into_iter().next().unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(floats).collect()
}

fn csv(values: &[f64]) -> String {
    // `{:?}` prints the shortest text that parses back to the same f64.
    values
        .iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// A failure that is reported, not a crash: exit status 1 and no panic message.
fn assert_clean_failure(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn fk_at_zero_puts_the_tool_at_a3_plus_d5_and_d1_plus_a2_facing_along_x() {
    let v = single_json(&["fk", "--q", "0,0,0,0,0", "--json"]);
    let pose = matrix(&v["pose"]);
    // The firmware's figures are f32: 1e-7 m covers their rounding.
    let want_origin = [0.255325, 0.0, 0.22225];
    let want_rotation = [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]];
    for r in 0..3 {
        assert!((pose[r][3] - want_origin[r]).abs() < 1e-7, "{pose:?}");
        for c in 0..3 {
            assert!((pose[r][c] - want_rotation[r][c]).abs() < 1e-12, "{pose:?}");
        }
    }
    assert_eq!(pose[3], vec![0.0, 0.0, 0.0, 1.0]);
    let tool = floats(&v["joint_origins"]["tool"]);
    assert_eq!(tool, vec![pose[0][3], pose[1][3], pose[2][3]]);
    let wrist = floats(&v["joint_origins"]["wrist"]);
    assert!((wrist[0] - 0.187325).abs() < 1e-7 && (wrist[2] - 0.22225).abs() < 1e-7);
}

#[test]
fn fk_table_shows_millimetres_and_degrees_in_named_columns() {
    let out = kin(&["fk", "--q", "0,0,0,0,0"], "");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let tool: Vec<&str> = text
        .lines()
        .find(|l| l.starts_with("tool "))
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(tool, ["tool", "255.325", "0.000", "222.250"]);
    assert!(text.contains("x_mm") && text.contains("q_deg"));
}

/// sqrt(det(J^T J)) = a2 a3 |c3| sqrt(K^2 + c234^2), K = s2 a2 + c23 a3 + c234 d5.
fn manipulability_closed_form(q: &[f64]) -> f64 {
    // The firmware's description holds f32 figures: use the same numbers.
    let (a2, a3, d5) = (0.14605f32 as f64, 0.187325f32 as f64, 0.068f32 as f64);
    let (q2, q23, q234) = (q[1], q[1] + q[2], q[1] + q[2] + q[3]);
    let k = q2.sin() * a2 + q23.cos() * a3 + q234.cos() * d5;
    a2 * a3 * q[2].cos().abs() * (k * k + q234.cos().powi(2)).sqrt()
}

#[test]
fn jacobian_batch_finds_the_seeds_singularities_line_by_line() {
    let cases: [([f64; 5], usize, &str); 4] = [
        ([0.0, 0.0, 0.0, 0.0, 0.0], 5, "none"),
        ([0.0, 0.0, HALF_PI, 0.0, 0.0], 3, "both"),
        ([0.0, 0.5, -HALF_PI, 0.0, 0.0], 4, "elbow"),
        ([1.0, 1.1, 1.2, 1.3, 1.4], 5, "none"),
    ];
    let input: String = cases
        .iter()
        .map(|(q, _, _)| format!("{{\"q\":[{}]}}\n", csv(q)))
        .collect();
    let out = kin(&["jacobian", "--batch", "-", "--json"], &input);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), cases.len());
    for (v, (q, rank, kind)) in lines.iter().zip(cases) {
        assert_eq!(floats(&v["q"]), q.to_vec());
        assert_eq!(v["rank"], rank, "{q:?}");
        assert_eq!(v["singularity"], kind, "{q:?}");
        let j = matrix(&v["jacobian"]);
        assert_eq!((j.len(), j[0].len()), (6, 5));
        let sv = floats(&v["singular_values"]);
        assert!(sv.windows(2).all(|w| w[0] >= w[1]), "{sv:?}");
        let m = v["manipulability"].as_f64().unwrap();
        let want = manipulability_closed_form(&q);
        assert!((m - want).abs() < 1e-12, "{q:?}: {m} vs {want}");
        // Column 1 at any q: (-s1 K, c1 K, 0 | 0, 0, 1).
        assert_eq!((j[2][0], j[3][0], j[4][0], j[5][0]), (0.0, 0.0, 0.0, 1.0));
    }
}

#[test]
fn jacobian_batch_through_a_pipe_answers_each_line_before_the_next_is_sent() {
    let mut child = Command::new(BIN)
        .args(["kin", "jacobian", "--batch", "-", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if tx.send(line.unwrap()).is_err() {
                break;
            }
        }
    });
    for (i, q3) in [0.0, HALF_PI, 0.3].iter().enumerate() {
        writeln!(stdin, "{{\"q\":[0,0,{q3:?},0,0]}}").unwrap();
        stdin.flush().unwrap();
        // stdin stays open: an answer can only come from a per-line flush.
        let line = rx
            .recv_timeout(Duration::from_secs(20))
            .unwrap_or_else(|_| panic!("no answer to line {} while the pipe is open", i + 1));
        let v: Value = serde_json::from_str(&line).unwrap();
        assert_eq!(floats(&v["q"])[2], *q3);
    }
    drop(stdin);
    assert!(child.wait().unwrap().success());
    reader.join().unwrap();
}

#[test]
fn batch_goes_on_past_bad_lines_and_fails_at_the_end() {
    let input =
        "{\"q\":[0,0,0,0,0]}\n{\"q\":[1,2,3,4]}\n\n{\"q\":[0,0,0,0,0\n{\"q\":[0,0.5,0,0,0]}\n";
    let out = kin(&["jacobian", "--batch", "-", "--json"], input);
    let stderr = assert_clean_failure(&out);
    let lines = stdout_json_lines(&out);
    // The blank line 3 is skipped; every other line is answered in order.
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0]["rank"], 5);
    assert_eq!(lines[1]["line"], 2);
    assert_eq!(lines[1]["kind"], "input");
    assert_eq!(lines[1]["error"], "\"q\" has 4 values, expected 5");
    assert_eq!(lines[2]["line"], 4);
    assert!(
        lines[2]["error"]
            .as_str()
            .unwrap()
            .starts_with("invalid JSON")
    );
    assert_eq!(floats(&lines[3]["q"])[1], 0.5);
    assert!(
        stderr.contains("line 2: \"q\" has 4 values, expected 5"),
        "{stderr}"
    );
    assert!(stderr.contains("line 4: invalid JSON"), "{stderr}");
}

#[test]
fn ik_of_fk_has_q_among_its_branches() {
    let configurations = [
        [0.3, 0.4, -0.6, 0.5, 0.2],
        [-1.0, 1.1, 1.2, -1.3, 1.4],
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1.3, -0.9, 0.7, 1.5, -1.9],
    ];
    for q in configurations {
        let fk = single_json(&["fk", "--q", &csv(&q), "--json"]);
        let flat: Vec<f64> = matrix(&fk["pose"]).concat();
        let ik = single_json(&["ik", "--pose", &csv(&flat), "--json"]);
        let branches = ik["branches"].as_array().unwrap();
        assert!(!branches.is_empty() && branches.len() <= 4);
        let hit = branches
            .iter()
            .find(|b| {
                floats(&b["q"])
                    .iter()
                    .zip(q)
                    .all(|(a, b)| (a - b).abs() < 1e-9)
            })
            .unwrap_or_else(|| panic!("{q:?} not among {branches:?}"));
        assert_eq!(hit["within_limits"], true);
        assert!(hit["violation"].is_null());
        // Every branch says whether it is within the limits, and why not.
        for b in branches {
            assert_eq!(b["within_limits"], b["violation"].is_null());
            assert!(matches!(b["base"].as_str(), Some("front" | "back")));
            assert!(matches!(b["elbow"].as_str(), Some("up" | "down")));
        }
    }
}

#[test]
fn ik_refuses_unreachable_and_infeasible_poses_per_line_in_batch() {
    let reachable = "{\"pose\":[[0,0,1,0.255325],[0,-1,0,0],[1,0,0,0.22225],[0,0,0,1]]}";
    let too_far = "{\"pose\":[[0,0,1,0.6],[0,-1,0,0],[1,0,0,0.2],[0,0,0,1]]}";
    // The approach axis along +y0 while the wrist centre is on +x0: out of the arm's plane.
    let sideways = "{\"pose\":[[1,0,0,0.2],[0,0,1,0],[0,-1,0,0.2],[0,0,0,1]]}";
    let input = format!("{too_far}\n{reachable}\n{sideways}\n");
    let out = kin(&["ik", "--batch", "-", "--json"], &input);
    assert_clean_failure(&out);
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["kind"], "unreachable");
    assert!(
        lines[0]["error"].as_str().unwrap().contains("mm beyond"),
        "{}",
        lines[0]
    );
    assert!(lines[1]["branches"].as_array().unwrap().len() >= 2);
    assert_eq!(lines[2]["kind"], "orientation_infeasible");

    // Single mode: an error exit that says why.
    let pose = "0,0,1,0.6,0,-1,0,0,1,0,0,0.2,0,0,0,1";
    let stderr = assert_clean_failure(&kin(&["ik", "--pose", pose], ""));
    assert!(stderr.contains("unreachable"), "{stderr}");
}

#[test]
fn ivk_without_damping_recovers_the_seeds_table_1_joint_rates() {
    let q = [1.0, 1.1, 1.2, 1.3, 1.4];
    let qdot = [0.5, 1.0, 1.5, 2.5, 3.0];
    let jv = single_json(&["jacobian", "--q", &csv(&q), "--json"]);
    let j = matrix(&jv["jacobian"]);
    let xi: Vec<f64> = j
        .iter()
        .map(|row| row.iter().zip(qdot).map(|(a, b)| a * b).sum())
        .collect();
    // The command's own forward velocity agrees with the product above.
    let fwd = single_json(&["jacobian", "--q", &csv(&q), "--qdot", &csv(&qdot), "--json"]);
    for (a, b) in floats(&fwd["xi"]).iter().zip(&xi) {
        assert!((a - b).abs() < 1e-15, "{a} vs {b}");
    }
    let v = single_json(&[
        "ivk",
        "--q",
        &csv(&q),
        "--xi",
        &csv(&xi),
        "--damping",
        "none",
        "--json",
    ]);
    for (got, want) in floats(&v["qdot"]).iter().zip(qdot) {
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
    assert_eq!(v["quality"], "exact");
    assert_eq!(v["damping"], 0.0);
    assert!(v["relative_residual"].as_f64().unwrap() < 1e-12);
    // sigma_min equals the smallest singular value the jacobian command reports.
    let sv = floats(&jv["singular_values"]);
    assert!((v["sigma_min"].as_f64().unwrap() - sv[4]).abs() < 1e-9);
}

#[test]
fn ivk_batch_damps_at_the_elbow_singularity_and_refuses_it_undamped() {
    let line = |damping: &str| {
        format!(
            "{{\"q\":[0,0.5,{},0.3,0],\"xi\":[0.1,0,0.05,0,0.2,0],\"damping\":{damping}}}\n",
            -HALF_PI
        )
    };
    let input = format!("{}{}{}", line("\"none\""), line("0.02"), line("0.05"));
    let out = kin(&["ivk", "--batch", "-", "--json"], &input);
    let stderr = assert_clean_failure(&out);
    let lines = stdout_json_lines(&out);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["kind"], "singular");
    assert!(stderr.contains("line 1: J^T J is singular"), "{stderr}");
    assert!(stderr.contains("needs sigma_min >= 1e-4"), "{stderr}");
    // At sigma_min = 0 the adaptive damping is at its maximum, which the number sets.
    for (v, lambda) in lines[1..].iter().zip([0.02, 0.05]) {
        let d = v["damping"].as_f64().unwrap();
        assert!((d - lambda).abs() < 1e-6, "{v}");
        assert_ne!(v["quality"], "exact");
        let qdot = floats(&v["qdot"]);
        let norm = qdot.iter().map(|x| x * x).sum::<f64>().sqrt();
        // DLS bound |qdot| <= |xi| / (2 lambda).
        let xi_norm = (0.1f64.powi(2) + 0.05f64.powi(2) + 0.2f64.powi(2)).sqrt();
        assert!(norm <= xi_norm / (2.0 * lambda) + 1e-9, "{norm}");
    }
}

#[test]
fn bad_command_line_values_name_the_problem_without_a_panic() {
    let cases: [(&[&str], &str); 7] = [
        (&["fk", "--q", "1,2,3,4"], "--q has 4 values, expected 5"),
        (&["jacobian", "--q", "1,NaN,3,4,5"], "--q value 2 is NaN"),
        (
            &["fk", "--q", "1,2,abc,4,5"],
            "--q value 3 (\"abc\") is not a number",
        ),
        (
            &["jacobian", "--q", "0,0,0,0,inf"],
            "--q value 5 is infinite",
        ),
        (
            &["ivk", "--q", "0,0,0,0,0", "--xi", "1,2,3"],
            "--xi has 3 values, expected 6",
        ),
        (
            &[
                "ivk",
                "--q",
                "0,0,0,0,0",
                "--xi",
                "0,0,0,0,0,0",
                "--damping",
                "-1",
            ],
            "--damping is -1, expected \"none\", \"damped\" or a number > 0",
        ),
        (
            &["ik", "--pose", "1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,2"],
            "pose row 4 is [0.0, 0.0, 0.0, 2.0], expected [0, 0, 0, 1]",
        ),
    ];
    for (args, message) in cases {
        let stderr = assert_clean_failure(&kin(args, ""));
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}

#[test]
fn bad_batch_lines_name_the_line_and_the_field_without_a_panic() {
    let cases = [
        (
            "{\"q\":[1,2,3,4]}",
            "line 1: \"q\" has 4 values, expected 5",
        ),
        (
            "{\"q\":[1,\"abc\",3,4,5]}",
            "line 1: \"q\" value 2 (\"abc\") is not a number",
        ),
        ("{\"q\":[1,2,NaN,4,5]}", "line 1: invalid JSON"),
        ("not json", "line 1: invalid JSON"),
        ("{\"qq\":[0,0,0,0,0]}", "line 1: unknown field \"qq\""),
        (
            "{\"q\":\"0,0,0,0,0\"}",
            "line 1: \"q\" is \"0,0,0,0,0\", expected a list of 5 numbers",
        ),
    ];
    for (line, message) in cases {
        let stderr = assert_clean_failure(&kin(&["fk", "--batch", "-"], &format!("{line}\n")));
        assert!(stderr.contains(message), "{line}: {stderr}");
    }
    let missing = kin(&["fk", "--batch", "/nonexistent/lines.jsonl"], "");
    let stderr = assert_clean_failure(&missing);
    assert!(
        stderr.contains("cannot open batch file /nonexistent/lines.jsonl"),
        "{stderr}"
    );
}

#[test]
fn help_documents_units_batch_format_and_every_operation() {
    let out = Command::new(BIN).args(["kin", "--help"]).output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for word in ["fk", "jacobian", "ik", "ivk", "SI", "--batch", "stdin"] {
        assert!(help.contains(word), "{word} missing from:\n{help}");
    }
    let out = Command::new(BIN)
        .args(["kin", "ivk", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for word in ["--damping", "none", "relative_residual", "quality"] {
        assert!(help.contains(word), "{word} missing from:\n{help}");
    }
}
