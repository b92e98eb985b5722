//! The report files of a synthetic run: a circle in the y-z plane at x = 300 mm, tracked
//! 1 mm outside its radius, so every figure written is known in closed form.

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use lynx_firmware::link::State;
use lynx_hil::record::{FirmwareState, Outcome, RunRecord, Sample, Summary};
use lynx_hil::report::{
    INDEX_MD, MAX_PLOT_POINTS, draw_path, summary_table, timeseries_header, write_index, write_run,
};
use plotters::prelude::*;

const CENTRE: [f64; 3] = [0.3, 0.0, 0.12];
const RADIUS: f64 = 0.05;
/// The measured tool runs this far outside the reference circle (m).
const RADIAL_ERROR: f64 = 0.001;
const ORIENTATION_ERROR: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// The first samples are the approach: no Cartesian reference yet.
const APPROACH: usize = 10;

/// A folder of its own under the system temp dir, removed when dropped unless
/// `LYNX_REPORT_KEEP` is set (to look at the plots).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or_default();
        let dir =
            std::env::temp_dir().join(format!("lynx-report-{tag}-{}-{nanos}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("LYNX_REPORT_KEEP").is_some() {
            eprintln!("kept {}", self.0.display());
            return;
        }
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn summary(name: &str, title: &str, passed: bool) -> Summary {
    Summary {
        name: name.into(),
        title: title.into(),
        seed_section: "4.5.2".into(),
        expected: Outcome::Pass,
        actual: if passed { Outcome::Pass } else { Outcome::Fail },
        passed,
        notes: if passed {
            vec![]
        } else {
            vec!["position error 4.1 mm exceeds 2 mm".into()]
        },
        sim_time: 6.0,
        wall_time: 0.75,
        position_rms: Some(RADIAL_ERROR),
        position_max: Some(RADIAL_ERROR),
        orientation_max: Some(ORIENTATION_ERROR),
        min_clearance: Some(0.0421),
        contact_periods: 0,
        limit_excursion: 0.0,
        speed_ratio: 0.4,
        ticks: (300, 300),
        fault: None,
        faults_injected: None,
        preflight: None,
        metrics: BTreeMap::from([("angle_deg_joint3".to_owned(), 12.5)]),
        firmware: "in-process (f64)".into(),
        tick_cost: None,
        agreement: None,
        line: None,
        resources: None,
    }
}

fn point_on_circle(theta: f64, radius: f64) -> [f64; 3] {
    [
        CENTRE[0],
        CENTRE[1] + radius * theta.cos(),
        CENTRE[2] + radius * theta.sin(),
    ]
}

/// `n` samples 20 ms apart, one turn of the circle; `x_wobble` moves the tool off the
/// y-z plane (m) to exercise the top view.
fn circle_record(name: &str, n: usize, x_wobble: f64) -> RunRecord {
    let samples = (0..n)
        .map(|i| {
            let t = 0.02 * i as f64;
            let theta = TAU * i as f64 / (n - 1) as f64;
            let mut measured = point_on_circle(theta, RADIUS + RADIAL_ERROR);
            measured[0] += x_wobble * theta.sin();
            let q_ref: [f64; 5] = std::array::from_fn(|j| 0.3 * (theta + j as f64).sin());
            let qdot: [f64; 5] =
                std::array::from_fn(|j| 0.3 * (theta + j as f64).cos() * TAU / (0.02 * n as f64));
            let moving = i >= APPROACH;
            Sample {
                t,
                motion_t: if moving {
                    t - 0.02 * APPROACH as f64
                } else {
                    0.0
                },
                state: FirmwareState {
                    state: if moving { State::Running } else { State::Armed },
                    approach: false,
                },
                motion: moving.then_some(0),
                tool_ref: moving.then(|| point_on_circle(theta, RADIUS)),
                tool_measured: measured,
                tool_rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                position_error: moving.then_some(RADIAL_ERROR),
                orientation_error: moving.then_some(ORIENTATION_ERROR),
                q_ref: moving.then_some(q_ref),
                q_cmd: q_ref,
                q_measured: q_ref.map(|q| q - 0.01),
                qdot_cmd: qdot,
                qdot_measured: qdot.map(|v| 0.97 * v),
                torque: std::array::from_fn(|j| 0.1 * (j + 1) as f64),
                slowdown: if (100..130).contains(&i) { 0.6 } else { 1.0 },
                sigma_min: 0.05 + 0.02 * theta.cos(),
                clearance: (i % 2 == 0).then_some(0.0421 + 1e-4 * i as f64),
                contacts: 0,
                gripper_opening: 0.0,
                contact_points: Vec::new(),
                clearance_points: None,
                parts: Vec::new(),
            }
        })
        .collect();
    let kinematic_loop = (0..200)
        .map(|i| point_on_circle(TAU * f64::from(i) / 199.0, 0.8 * RADIUS))
        .collect();
    RunRecord {
        summary: summary(name, "Circle in the y-z plane, feed-forward IK", true),
        samples,
        paths: BTreeMap::from([("kinematic loop (Fig. 4)".to_owned(), kinematic_loop)]),
    }
}

fn names(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn write_run_writes_every_file_non_empty() {
    let tmp = TempDir::new("files");
    let files = write_run(&tmp.0, &circle_record("circle_yz", 300, 0.0)).unwrap();
    assert_eq!(
        names(&files),
        [
            "summary.json",
            "timeseries.csv",
            "path.svg",
            "path.png",
            "joints.svg",
            "joints.png",
            "error.svg",
            "error.png"
        ]
    );
    for f in &files {
        assert_eq!(f.parent(), Some(tmp.0.join("circle_yz").as_path()));
        let len = fs::metadata(f).unwrap().len();
        assert!(len > 100, "{} has {len} bytes", f.display());
    }
}

#[test]
fn timeseries_csv_has_a_row_per_sample_and_the_unit_header() {
    let tmp = TempDir::new("csv");
    write_run(&tmp.0, &circle_record("circle_yz", 300, 0.0)).unwrap();
    let text = fs::read_to_string(tmp.0.join("circle_yz/timeseries.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 301);
    assert_eq!(
        lines[0],
        "t_s,motion_t_s,state,x_ref_m,y_ref_m,z_ref_m,x_m,y_m,z_m,position_error_m,\
         orientation_error_rad,q1_ref_rad,q2_ref_rad,q3_ref_rad,q4_ref_rad,q5_ref_rad,\
         q1_cmd_rad,q2_cmd_rad,q3_cmd_rad,q4_cmd_rad,q5_cmd_rad,q1_rad,q2_rad,q3_rad,q4_rad,\
         q5_rad,qd1_cmd_rad_s,qd2_cmd_rad_s,qd3_cmd_rad_s,qd4_cmd_rad_s,qd5_cmd_rad_s,\
         qd1_rad_s,qd2_rad_s,qd3_rad_s,qd4_rad_s,qd5_rad_s,tau1_nm,tau2_nm,tau3_nm,tau4_nm,\
         tau5_nm,slowdown,sigma_min,clearance_m,contacts"
    );
    assert_eq!(timeseries_header().join(","), lines[0]);
    // Every row has as many cells as the header.
    let width = timeseries_header().len();
    assert!(lines.iter().all(|l| l.split(',').count() == width));
}

#[test]
fn timeseries_cells_parse_back_to_the_values_written() {
    let tmp = TempDir::new("cells");
    let record = circle_record("circle_yz", 300, 0.0);
    write_run(&tmp.0, &record).unwrap();
    let mut reader = csv::Reader::from_path(tmp.0.join("circle_yz/timeseries.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 300);

    let s = &record.samples[150];
    let r = &rows[150];
    let y: f64 = r[col("y_m")].parse().unwrap();
    assert_eq!(y, s.tool_measured[1]);
    let y_ref: f64 = r[col("y_ref_m")].parse().unwrap();
    assert_eq!(y_ref, CENTRE[1] + RADIUS * (TAU * 150.0 / 299.0).cos());
    let qd3: f64 = r[col("qd3_rad_s")].parse().unwrap();
    assert_eq!(qd3, s.qdot_measured[2]);
    assert_eq!(&r[col("state")], "Running");
    assert_eq!(&r[col("contacts")], "0");
    let err: f64 = r[col("position_error_m")].parse().unwrap();
    assert_eq!(err, RADIAL_ERROR);

    // None is an empty cell: no reference during the approach, no clearance on odd periods.
    assert_eq!(&rows[3][col("x_ref_m")], "");
    assert_eq!(&rows[3][col("q5_ref_rad")], "");
    assert_eq!(&rows[151][col("clearance_m")], "");
    let clearance: f64 = rows[150][col("clearance_m")].parse().unwrap();
    assert_eq!(clearance, 0.0421 + 1e-4 * 150.0);
}

#[test]
fn summary_json_round_trips_to_an_equal_summary() {
    let tmp = TempDir::new("json");
    let record = circle_record("circle_yz", 300, 0.0);
    write_run(&tmp.0, &record).unwrap();
    let text = fs::read_to_string(tmp.0.join("circle_yz/summary.json")).unwrap();
    // Pretty-printed: one field a line.
    assert!(text.contains("\n  \"name\": \"circle_yz\",\n"));
    let back: Summary = serde_json::from_str(&text).unwrap();
    assert_eq!(back, record.summary);
}

#[test]
fn svg_plots_carry_their_titles_axis_units_and_curves() {
    let tmp = TempDir::new("svg");
    write_run(&tmp.0, &circle_record("circle_yz", 300, 0.0)).unwrap();
    let run = tmp.0.join("circle_yz");
    let read = |f: &str| fs::read_to_string(run.join(f)).unwrap();
    let path = read("path.svg");
    assert!(path.contains("circle_yz: tool path in the y-z plane (x = 300 mm)"));
    assert!(path.contains("y (mm)") && path.contains("z (mm)"));
    assert!(path.contains("kinematic loop (Fig. 4)"));
    assert!(path.contains("<polyline") || path.contains("<path"));
    let joints = read("joints.svg");
    assert!(joints.contains("circle_yz: joint angles and rates"));
    assert!(joints.contains("q (deg)") && joints.contains("qdot (deg/s)"));
    assert!(joints.contains("<polyline") || joints.contains("<path"));
    let error = read("error.svg");
    assert!(error.contains("circle_yz: tracking error"));
    assert!(error.contains("position error (RMS 1.00 mm, max 1.00 mm)"));
    assert!(error.contains("position error (mm)") && error.contains("orientation error (deg)"));
    assert!(error.contains("<polyline") || error.contains("<path"));
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn png_plots_are_pngs_of_the_planned_sizes() {
    let tmp = TempDir::new("png");
    write_run(&tmp.0, &circle_record("circle_yz", 300, 0.0)).unwrap();
    let run = tmp.0.join("circle_yz");
    assert_eq!(png_size(&run.join("path.png")), (900, 700));
    assert_eq!(png_size(&run.join("joints.png")), (1000, 750));
    assert_eq!(png_size(&run.join("error.png")), (900, 600));
}

#[test]
fn path_motion_off_the_yz_plane_adds_a_top_view() {
    let tmp = TempDir::new("topview");
    write_run(&tmp.0, &circle_record("wobble", 300, 0.01)).unwrap();
    let svg = fs::read_to_string(tmp.0.join("wobble/path.svg")).unwrap();
    assert!(svg.contains("x (mm), top view"));
    assert_eq!(png_size(&tmp.0.join("wobble/path.png")), (1300, 650));
}

#[test]
fn path_panels_use_one_scale_on_both_axes() {
    for (wobble, panels) in [(0.0, 1), (0.01, 2)] {
        let record = circle_record("scale", 300, wobble);
        let mut buf = vec![0u8; 1300 * 700 * 3];
        let root = BitMapBackend::with_buffer(&mut buf, (1300, 700)).into_drawing_area();
        let scales = draw_path(&root, &record).unwrap();
        assert_eq!(scales.len(), panels);
        for s in scales {
            let ratio = s.x_px_per_mm / s.y_px_per_mm;
            assert!((ratio - 1.0).abs() < 0.01, "x/y scale ratio {ratio}");
        }
    }
}

#[test]
fn a_run_without_samples_still_gets_every_file() {
    let tmp = TempDir::new("empty");
    let mut record = circle_record("rejected", 300, 0.0);
    record.samples.clear();
    record.paths.clear();
    record.summary.actual = Outcome::PreflightReject;
    record.summary.position_rms = None;
    record.summary.position_max = None;
    let files = write_run(&tmp.0, &record).unwrap();
    assert_eq!(files.len(), 8);
    let csv = fs::read_to_string(tmp.0.join("rejected/timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1);
}

#[test]
fn a_name_that_leaves_the_report_folder_is_refused() {
    let tmp = TempDir::new("badname");
    let inner = tmp.0.join("inner");
    let record = circle_record("../escaped", 20, 0.0);
    let err = write_run(&inner, &record).unwrap_err();
    assert!(format!("{err:#}").contains("\"../escaped\""), "{err:#}");
    assert!(!tmp.0.join("escaped").exists());
}

#[test]
fn index_lists_each_scenario_with_its_verdict_and_escapes_titles() {
    let tmp = TempDir::new("index");
    let run = circle_record("circle_yz", 300, 0.0);
    write_run(&tmp.0, &run).unwrap();
    let summaries = vec![
        run.summary.clone(),
        summary(
            "line <fast>",
            "Line with <script>alert(1)</script> & co",
            false,
        ),
    ];
    let html_path = write_index(&tmp.0, &summaries).unwrap();
    assert_eq!(html_path, tmp.0.join("index.html"));
    let html = fs::read_to_string(&html_path).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<style>") && !html.contains("<script"));
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt; &amp; co"));
    assert!(html.contains("<a class=\"name\" href=\"circle_yz/\">circle_yz</a>"));
    assert!(html.contains("<a class=\"name\" href=\"line%20%3Cfast%3E/\">line &lt;fast&gt;</a>"));
    assert!(html.contains("<td class=\"pass\">PASS</td>"));
    assert!(html.contains("<td class=\"fail\">FAIL</td>"));
    assert!(html.contains("position error 4.1 mm exceeds 2 mm"));
    // The run written has a thumbnail; the other one has none on disk.
    assert!(html.contains("<img src=\"circle_yz/path.png\""));
    assert_eq!(html.matches("<img ").count(), 1);
    assert!(html.contains("1 passed</span> <span class=\"fail\">1 failed</span> of 2"));
    assert!(html.contains("simulated 12.00 s in 1.50 s wall time"));
    assert!(html.contains("<td class=\"num\">1.00</td>")); // RMS mm
    assert!(html.contains("<td class=\"num\">42.1</td>")); // min clearance mm
    let year = &html[html.find("Generated ").unwrap() + 10..][..4];
    assert!(year.parse::<u32>().unwrap() >= 2024, "{year}");

    let md = fs::read_to_string(tmp.0.join(INDEX_MD)).unwrap();
    assert!(md.contains("**1 passed, 1 failed** of 2 scenarios"));
    assert!(md.contains("| [circle\\_yz](circle_yz/) | 4.5.2 |"));
    assert!(md.contains("\\<script\\>"));
    assert!(md.contains("[![path of circle\\_yz](circle_yz/path.png)](circle_yz/path.png)"));
    assert!(md.contains("| **PASS** |") && md.contains("| **FAIL** |"));

    // Once the scenario's page and replay still exist, the index links and shows those.
    fs::write(tmp.0.join("circle_yz/index.html"), "page").unwrap();
    fs::write(tmp.0.join("circle_yz/replay.png"), "still").unwrap();
    let html = fs::read_to_string(write_index(&tmp.0, &summaries).unwrap()).unwrap();
    assert!(html.contains("<a class=\"name\" href=\"circle_yz/index.html\">circle_yz</a>"));
    assert!(html.contains("<a href=\"circle_yz/index.html\"><img src=\"circle_yz/replay.png\""));
    assert_eq!(html.matches("<img ").count(), 1);
}

#[test]
fn summary_table_has_a_header_and_one_aligned_line_per_summary() {
    let summaries = vec![
        summary("circle_yz", "a", true),
        summary("line_with_a_long_name", "b", false),
        summary("x", "c", true),
    ];
    let table = summary_table(&summaries);
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), summaries.len() + 1);
    assert!(lines[0].starts_with("name "));
    for (line, s) in lines[1..].iter().zip(&summaries) {
        let cells: Vec<&str> = line.split_whitespace().collect();
        let verdict = if s.passed { "PASS" } else { "FAIL" };
        let actual = if s.passed { "pass" } else { "fail" };
        assert_eq!(
            cells,
            [
                &s.name, "pass", actual, verdict, "1.00", "1.00", "42.1", "0.75"
            ]
        );
    }
    // Figures are right-aligned to one column edge.
    assert!(lines.iter().map(|l| l.len()).all(|n| n == lines[0].len()));
}

#[test]
fn writing_a_run_of_500_samples_stays_within_the_suite_budget() {
    let tmp = TempDir::new("timing");
    let record = circle_record("timing", 500, 0.0);
    let start = Instant::now();
    write_run(&tmp.0, &record).unwrap();
    let elapsed = start.elapsed();
    eprintln!(
        "write_run, 500 samples: {:.0} ms",
        elapsed.as_secs_f64() * 1e3
    );
    // ~20 runs share a 60 s budget with the simulation: a report must take well under 1 s
    // optimised; this bound leaves room for an unoptimised build on a busy machine.
    assert!(elapsed.as_secs_f64() < 10.0, "{elapsed:?}");
}

#[test]
fn summary_totals_count_verdicts_and_add_times() {
    let summaries = vec![
        summary("a", "a", true),
        summary("b", "b", false),
        summary("c", "c", true),
    ];
    assert_eq!(
        lynx_hil::report::summary_totals(&summaries),
        "3 scenarios: 2 passed, 1 failed; simulated 18.00 s in 2.25 s wall time"
    );
}

#[test]
fn index_shows_a_preflight_refusal_not_already_in_the_notes() {
    let tmp = TempDir::new("preflight");
    let mut s = summary("circle_psi", "Orientation circle", true);
    s.actual = Outcome::PreflightReject;
    s.expected = Outcome::PreflightReject;
    s.preflight = Some("q5 = 1.62 rad exceeds its upper limit 1.5 rad at t = 0.30 s".into());
    write_index(&tmp.0, &[s]).unwrap();
    let html = fs::read_to_string(tmp.0.join("index.html")).unwrap();
    assert!(html.contains(
        "<summary>1 note</summary><div>preflight: q5 = 1.62 rad exceeds its upper limit 1.5 rad at t = 0.30 s</div>"
    ));
    assert!(html.contains("<td>preflight_reject</td><td>preflight_reject</td>"));
}

#[test]
fn long_runs_are_thinned_for_drawing_but_kept_whole_in_the_csv() {
    let tmp = TempDir::new("long");
    let start = Instant::now();
    write_run(&tmp.0, &circle_record("long", 5000, 0.0)).unwrap();
    eprintln!(
        "write_run, 5000 samples: {:.0} ms",
        start.elapsed().as_secs_f64() * 1e3
    );
    let run = tmp.0.join("long");
    let csv = fs::read_to_string(run.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5001);
    for plot in ["path.svg", "joints.svg", "error.svg"] {
        let svg = fs::read_to_string(run.join(plot)).unwrap();
        let counts: Vec<usize> = svg
            .split("points=\"")
            .skip(1)
            .map(|rest| rest.split('"').next().unwrap().split_whitespace().count())
            .collect();
        let most = counts.iter().copied().max().unwrap();
        assert!(
            most <= MAX_PLOT_POINTS + 2,
            "{plot}: a curve of {most} points"
        );
        // Thinned, not starved: the longest curve keeps most of its budget.
        assert!(
            most >= MAX_PLOT_POINTS / 2,
            "{plot}: longest curve {most} points"
        );
    }
}
