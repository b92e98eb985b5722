//! The study's page, `<out>/index.html`: the pass rate, the error against each varied
//! parameter and a histogram of the position max (SVG files beside the page, drawn with
//! plotters), and the worst samples, each run again through the normal report path into
//! `<out>/worst/<index>/` so that its link opens a real run page.
//!
//! The worst samples are those that missed their expected outcome first, then the largest
//! position max, ties by index. The page holds no wall times: a merged study's page is the
//! unsharded run's page.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

use super::manifest::Manifest;
use super::results::{Row, numeric};
use crate::bench::choice::FirmwareChoice;
use crate::report::escape_html;
use crate::suite;

/// How many of the worst samples get a run page.
pub const WORST: usize = 5;

/// The samples ranked worst first.
pub fn worst(rows: &[Row]) -> Vec<&Row> {
    let mut v: Vec<&Row> = rows.iter().collect();
    v.sort_by(|a, b| {
        a.passed
            .cmp(&b.passed)
            .then(
                b.position_max
                    .unwrap_or(f64::INFINITY)
                    .total_cmp(&a.position_max.unwrap_or(f64::INFINITY)),
            )
            .then(a.index.cmp(&b.index))
    });
    v.truncate(WORST);
    v
}

fn mm(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{:.2}", v * 1e3))
}

/// Writes the plots, reruns the worst samples and writes `out/index.html`.
pub fn write(out: &Path, manifest: &Manifest, rows: &[Row]) -> Result<PathBuf> {
    let mut plots = Vec::new();
    for (i, key) in manifest.keys.iter().enumerate() {
        let Some(x) = numeric(rows, i) else { continue };
        let file = format!("scatter_{i}.svg");
        scatter(&out.join(&file), key, &x, rows)
            .with_context(|| format!("drawing {}", out.join(&file).display()))?;
        plots.push(file);
    }
    histogram(&out.join("histogram.svg"), rows)
        .with_context(|| format!("drawing {}", out.join("histogram.svg").display()))?;
    plots.push("histogram.svg".to_string());
    let worst = worst(rows);
    for r in &worst {
        rerun(out, r)?;
    }
    let passed = rows.iter().filter(|r| r.passed).count();
    let mut h = String::new();
    let title = escape_html(&format!(
        "Sweep {} over {}",
        manifest.name, manifest.scenario
    ));
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{title}</title>\n\
         <style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #ccc;padding:2px 8px}}</style></head><body>\n<h1>{title}</h1>"
    );
    let _ = writeln!(
        h,
        "<p>{passed} of {} samples met their expected outcome ({:.1} %). Master seed {}; \
         varied: {}. Data: <a href=\"results.csv\">results.csv</a>.</p>",
        rows.len(),
        100.0 * passed as f64 / rows.len().max(1) as f64,
        manifest.seed,
        escape_html(&manifest.keys.join(", "))
    );
    for p in &plots {
        let _ = writeln!(h, "<p><img src=\"{p}\" alt=\"{p}\"></p>");
    }
    let _ = writeln!(
        h,
        "<h2>The {WORST} worst samples</h2>\n<table><tr><th>sample</th><th>seed</th>{}\
         <th>outcome</th><th>position RMS (mm)</th><th>position max (mm)</th>\
         <th>scenario</th></tr>",
        manifest
            .keys
            .iter()
            .map(|k| format!("<th>{}</th>", escape_html(k)))
            .collect::<String>()
    );
    for r in worst {
        let stem = sample_stem(r);
        let _ = writeln!(
            h,
            "<tr><td><a href=\"worst/{stem}/{stem}/index.html\">{}</a></td><td>{}</td>{}\
             <td>{} (expected {})</td><td>{}</td><td>{}</td>\
             <td><code>{}</code></td></tr>",
            r.index,
            r.seed,
            r.values
                .iter()
                .map(|v| format!("<td>{}</td>", escape_html(v)))
                .collect::<String>(),
            escape_html(&r.actual),
            escape_html(&r.expected),
            mm(r.position_rms),
            mm(r.position_max),
            escape_html(&r.scenario_file)
        );
    }
    h.push_str(
        "</table>\n<p>Each sample runs again alone, as any scenario, from the repository's \
         root: <code>cargo run --release -- run DIR/samples/NNNN.toml</code>, DIR being this \
         folder.</p>\n</body></html>\n",
    );
    let path = out.join("index.html");
    std::fs::write(&path, h).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn sample_stem(r: &Row) -> String {
    Path::new(&r.scenario_file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("sample")
        .to_string()
}

/// Runs a sample again with the normal report path into `out/worst/<stem>/`.
fn rerun(out: &Path, r: &Row) -> Result<()> {
    let dir = out.join("worst").join(sample_stem(r));
    suite::run_with(
        &[out.join(&r.scenario_file)],
        &dir,
        false,
        &FirmwareChoice::InProcess,
    )
    .with_context(|| format!("running sample {} again for its report", r.index))?;
    Ok(())
}

fn bounds(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        });
    if lo > hi {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad)..(hi + pad)
}

/// Position max and RMS (mm) against one parameter's values.
fn scatter(path: &Path, key: &str, x: &[f64], rows: &[Row]) -> Result<()> {
    let max: Vec<(f64, f64)> = series(x, rows, |r| r.position_max);
    let rms: Vec<(f64, f64)> = series(x, rows, |r| r.position_rms);
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let y = bounds(max.iter().chain(&rms).map(|p| p.1).chain([0.0]));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Tool position error against {key}"),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(bounds(x.iter().copied()), y)?;
    chart
        .configure_mesh()
        .x_desc(key)
        .y_desc("position error (mm)")
        .draw()?;
    chart
        .draw_series(max.iter().map(|p| Circle::new(*p, 4, RED.filled())))?
        .label("max")
        .legend(|(x, y)| Circle::new((x, y), 4, RED.filled()));
    chart
        .draw_series(
            rms.iter()
                .map(|p| TriangleMarker::new(*p, 5, BLUE.filled())),
        )?
        .label("RMS")
        .legend(|(x, y)| TriangleMarker::new((x, y), 5, BLUE.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

fn series(x: &[f64], rows: &[Row], f: impl Fn(&Row) -> Option<f64>) -> Vec<(f64, f64)> {
    x.iter()
        .zip(rows)
        .filter_map(|(x, r)| f(r).map(|y| (*x, y * 1e3)))
        .collect()
}

/// Histogram of the position max (mm) in 20 bins.
fn histogram(path: &Path, rows: &[Row]) -> Result<()> {
    const BINS: usize = 20;
    let v: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.position_max)
        .map(|m| m * 1e3)
        .collect();
    let range = bounds(v.iter().copied());
    let width = (range.end - range.start) / BINS as f64;
    let mut counts = [0u32; BINS];
    for x in &v {
        let b = (((x - range.start) / width) as usize).min(BINS - 1);
        counts[b] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let root = SVGBackend::new(path, (800, 400)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Tool position max over the samples", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(range.clone(), 0u32..top + 1)?;
    chart
        .configure_mesh()
        .x_desc("position max (mm)")
        .y_desc("samples")
        .draw()?;
    chart.draw_series(counts.iter().enumerate().map(|(i, c)| {
        let x0 = range.start + i as f64 * width;
        Rectangle::new([(x0, 0), (x0 + width, *c)], BLUE.mix(0.6).filled())
    }))?;
    root.present()?;
    Ok(())
}
