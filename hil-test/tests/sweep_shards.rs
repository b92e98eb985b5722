//! A tiny sweep run whole and as four merged shards gives the same results row for row, and
//! a sample run alone as a normal scenario gives exactly its row's figures.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use lynx_hil::bench::choice::FirmwareChoice;
use lynx_hil::sweep::merge::merge;
use lynx_hil::sweep::run::{Options, Swept, run};
use lynx_hil::sweep::sample::Shard;

/// Two grid points times four draws of two random parameters: 8 samples of the cheapest
/// shipped scenario that moves the plant (joint 1 alone for 0.6 s).
const SWEEP: &str = r#"
scenario = "seed_4_2_joint1_alone"
seed = 11
samples = 4

[[parameters]]
key = "plant.calibration_error_deg[1]"
grid = [0.0, 0.5]

[[parameters]]
key = "plant.start[0]"
distribution = "normal"
mean = 0.0
sd = 0.1
low = -0.15
high = 0.15

[[parameters]]
key = "faults.seed"
distribution = "integers"
low = 0
high = 1000
"#;

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sweep_shards")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The sweep file, written once (the tests run in parallel).
fn sweep_file() -> PathBuf {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let f = dir("file").join("tiny.toml");
        std::fs::write(&f, SWEEP).unwrap();
        f
    })
    .clone()
}

fn options(out: PathBuf, shard: Shard) -> Options {
    Options {
        out,
        jobs: Some(2),
        shard,
        progress: false,
    }
}

/// The whole sweep, run once for both tests.
fn whole() -> &'static (PathBuf, Swept) {
    static WHOLE: OnceLock<(PathBuf, Swept)> = OnceLock::new();
    WHOLE.get_or_init(|| {
        let out = dir("whole");
        let swept = run(&sweep_file(), &options(out.clone(), Shard::ALL)).unwrap();
        (out, swept)
    })
}

/// results.csv without its last column (the wall time, the one figure that varies).
fn without_wall_time(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .map(|l| &l[..l.rfind(',').unwrap()])
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn four_merged_shards_give_the_unsharded_results_row_for_row() {
    let (whole_dir, swept) = whole();
    assert_eq!(swept.outputs.rows.len(), 8);
    let file = sweep_file();
    let shards: Vec<PathBuf> = (0..4)
        .map(|i| {
            let out = dir(&format!("shard{i}"));
            let part = run(&file, &options(out.clone(), Shard { index: i, count: 4 })).unwrap();
            assert_eq!(part.outputs.rows.len(), 2);
            out
        })
        .collect();
    let merged_dir = dir("merged");
    let merged = merge(&merged_dir, &shards).unwrap();
    assert_eq!(merged.rows.len(), 8);
    assert_eq!(
        without_wall_time(&merged_dir.join("results.csv")),
        without_wall_time(&whole_dir.join("results.csv"))
    );
    for f in ["index.html", "sweep.json", "samples/0005.toml"] {
        assert_eq!(
            std::fs::read(merged_dir.join(f)).unwrap(),
            std::fs::read(whole_dir.join(f)).unwrap(),
            "{f}"
        );
    }
    // The samples differ from each other (the draws and the grid reached the scenario).
    let distinct: std::collections::BTreeSet<String> = swept
        .outputs
        .rows
        .iter()
        .map(|r| format!("{:?}", r.position_max))
        .collect();
    assert!(distinct.len() > 4, "{distinct:?}");
    // A shard missing is an error naming the first sample it held.
    let e = format!("{:#}", merge(&dir("short"), &shards[..3]).unwrap_err());
    assert!(e.contains("sample 3 of 8 is in none of the folders"), "{e}");
}

#[test]
fn a_sample_rerun_as_a_normal_scenario_gives_its_rows_figures_exactly() {
    let (whole_dir, swept) = whole();
    let row = &swept.outputs.rows[5];
    let out = dir("rerun");
    let result = lynx_hil::suite::run_with(
        &[whole_dir.join(&row.scenario_file)],
        &out,
        false,
        &FirmwareChoice::InProcess,
    )
    .unwrap();
    let s = &result.summaries[0];
    assert!(row.position_max.is_some());
    assert_eq!(s.position_rms, row.position_rms);
    assert_eq!(s.position_max, row.position_max);
    assert_eq!(s.orientation_max, row.orientation_max);
    assert_eq!(s.passed, row.passed);
    // The worst samples' pages the study links to exist.
    let page = std::fs::read_to_string(whole_dir.join("index.html")).unwrap();
    let link = page.split("href=\"worst/").nth(1).unwrap();
    let link = &link[..link.find('"').unwrap()];
    assert!(whole_dir.join("worst").join(link).is_file(), "{link}");
}

/// results.arrow read back, without its wall-time column.
#[cfg(feature = "arrow")]
fn arrow_without_wall_time(path: &Path) -> arrow_array::RecordBatch {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = arrow_ipc::reader::FileReader::try_new(file, None).unwrap();
    let batch = reader.next().unwrap().unwrap();
    assert!(reader.next().is_none());
    let keep: Vec<usize> = (0..batch.num_columns())
        .filter(|&i| batch.schema().field(i).name() != "wall_time_s")
        .collect();
    assert_eq!(keep.len() + 1, batch.num_columns());
    batch.project(&keep).unwrap()
}

#[cfg(feature = "arrow")]
#[test]
fn the_merged_arrow_file_holds_the_unsharded_columns() {
    let (whole_dir, swept) = whole();
    let file = sweep_file();
    let shards: Vec<PathBuf> = (0..2)
        .map(|i| {
            let out = dir(&format!("arrow_shard{i}"));
            run(&file, &options(out.clone(), Shard { index: i, count: 2 })).unwrap();
            out
        })
        .collect();
    let merged_dir = dir("arrow_merged");
    merge(&merged_dir, &shards).unwrap();
    let whole = arrow_without_wall_time(&whole_dir.join("results.arrow"));
    assert_eq!(whole.num_rows(), swept.outputs.rows.len());
    assert_eq!(
        arrow_without_wall_time(&merged_dir.join("results.arrow")),
        whole
    );
}
