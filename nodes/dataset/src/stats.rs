//! The calibration report: volume distributions per material and per
//! composition, compared with the paper's training-set targets
//! (mean ~31.3 cm^3, max ~260.8 cm^3), as Markdown, CSV and a PNG histogram.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::format::{Dataset, DatasetError};
use crate::protocol::Split;
use crate::swept_ground::{self, SweptGround, SweptGroundTable};

pub const PAPER_TRAIN_MEAN_CM3: f64 = 31.3;
pub const PAPER_TRAIN_MAX_CM3: f64 = 260.8;

#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
    pub zero_fraction: f64,
    pub jammed_fraction: f64,
}

pub fn summarise(volumes: &[f32], status: &[u8]) -> Summary {
    if volumes.is_empty() {
        return Summary::default();
    }
    let mut v: Vec<f64> = volumes.iter().map(|x| *x as f64).collect();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Summary {
        n: v.len(),
        mean: v.iter().sum::<f64>() / v.len() as f64,
        median: q(0.5),
        p90: q(0.9),
        max: *v.last().unwrap_or(&0.0),
        zero_fraction: v.iter().filter(|x| **x < 1.0).count() as f64 / v.len() as f64,
        jammed_fraction: status.iter().filter(|s| **s == 1).count() as f64
            / status.len().max(1) as f64,
    }
}

fn row(out: &mut String, csv: &mut String, group: &str, s: &Summary) {
    let _ = writeln!(
        out,
        "| {group} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} % | {:.0} % |",
        s.n,
        s.mean,
        s.median,
        s.p90,
        s.max,
        100.0 * s.zero_fraction,
        100.0 * s.jammed_fraction
    );
    let _ = writeln!(
        csv,
        "{group},{},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4}",
        s.n, s.mean, s.median, s.p90, s.max, s.zero_fraction, s.jammed_fraction
    );
}

/// Writes stats.md, stats.csv, swept_ground.csv and volume_histogram.png
/// into `out`; returns the Markdown. `swept` is the ground a scoop's blade
/// sweeps (the drag's length, the mouth's width), for the table of jams and
/// volumes by how that ground lies.
pub fn report(dataset: &Dataset, swept: &SweptGround, out: &Path) -> Result<String, DatasetError> {
    std::fs::create_dir_all(out).map_err(|error| DatasetError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    let mut md = String::new();
    let mut csv = String::from(
        "group,n,mean_cm3,median_cm3,p90_cm3,max_cm3,empty_fraction,jammed_fraction\n",
    );
    let _ = writeln!(
        md,
        "# Dataset statistics\n\nDataset `{}` (seed {}, config {}).\n",
        dataset.dir.display(),
        dataset.manifest.seed,
        &dataset.manifest.config_hash[..12]
    );
    let _ = writeln!(md, "Paper targets for the training set: mean {PAPER_TRAIN_MEAN_CM3} cm^3, max {PAPER_TRAIN_MAX_CM3} cm^3.\n");
    let mut train_volumes = Vec::new();
    let mut all_volumes = Vec::new();
    let mut swept_md = String::new();
    let mut swept_csv = format!("{}\n", swept_ground::CSV_HEADER);
    for split in Split::ALL {
        let Some(entry) = dataset.manifest.splits.get(split.name()) else {
            continue;
        };
        let data = dataset.split(split)?;
        let _ = writeln!(
            md,
            "## {} ({} scoops on {} terrains)\n",
            split.name(),
            data.len(),
            entry.terrains.len()
        );
        let _ = writeln!(md, "| group | n | mean cm^3 | median | p90 | max | empty | jammed |\n|---|---|---|---|---|---|---|---|");
        row(
            &mut md,
            &mut csv,
            &format!("{}/all", split.name()),
            &summarise(&data.volume_cm3, &data.status),
        );
        // Per composition.
        let mut comps: Vec<String> = entry
            .terrains
            .iter()
            .map(|t| t.composition.name().to_string())
            .collect();
        comps.sort();
        comps.dedup();
        for c in &comps {
            let idx: Vec<usize> = (0..data.len())
                .filter(|&i| entry.terrains[data.terrain[i] as usize].composition.name() == c)
                .collect();
            let v: Vec<f32> = idx.iter().map(|&i| data.volume_cm3[i]).collect();
            let s: Vec<u8> = idx.iter().map(|&i| data.status[i]).collect();
            row(
                &mut md,
                &mut csv,
                &format!("{}/{c}", split.name()),
                &summarise(&v, &s),
            );
        }
        // Per material, from Single terrains (where the material is known).
        for t in entry
            .terrains
            .iter()
            .filter(|t| t.composition == scoop_sim::recipe::Composition::Single)
        {
            let idx = data.scoops_of(t.index);
            let v: Vec<f32> = idx.iter().map(|&i| data.volume_cm3[i]).collect();
            let s: Vec<u8> = idx.iter().map(|&i| data.status[i]).collect();
            row(
                &mut md,
                &mut csv,
                &format!("{}/single:{}", split.name(), t.materials.join("+")),
                &summarise(&v, &s),
            );
        }
        let _ = writeln!(md);
        let _ = writeln!(swept_md, "### {}\n", split.name());
        SweptGroundTable::of(&data, &dataset.manifest.patch, swept).write(
            split.name(),
            &mut swept_md,
            &mut swept_csv,
        );
        let _ = writeln!(swept_md);
        all_volumes.extend_from_slice(&data.volume_cm3);
        if split == Split::Train {
            train_volumes = data.volume_cm3.clone();
        }
    }
    if !train_volumes.is_empty() {
        let s = summarise(&train_volumes, &[]);
        let _ = writeln!(
            md,
            "Training set vs paper: mean {:.1} cm^3 (paper {PAPER_TRAIN_MEAN_CM3}), max {:.1} cm^3 (paper {PAPER_TRAIN_MAX_CM3}).\n",
            s.mean, s.max
        );
    }
    let _ = writeln!(
        md,
        "## Jams and volume by the ground the blade sweeps\n\nThe commanded depth is below the surface at the scoop's start point, so where the ground the blade sweeps ({:.0} cm of drag, the {:.0} cm mouth) rises ahead of it the blade cuts deeper than commanded: more soil to collect, more resistance. Its lie is the mean height of the patch over that ground above the start point: falling below -{lvl} mm, rising above +{lvl} mm, level between (`swept_ground.csv`).\n\n{swept_md}",
        100.0 * swept.length_m,
        100.0 * swept.width_m,
        lvl = swept_ground::LEVEL_WITHIN_MM,
    );
    // The training set's histogram, or every scoop's when there is none.
    let (volumes, title) = if train_volumes.is_empty() {
        (&all_volumes, "All scoop volumes (simulated)")
    } else {
        (&train_volumes, "Training scoop volumes (simulated)")
    };
    if !volumes.is_empty() {
        histogram(volumes, title, &out.join("volume_histogram.png")).map_err(|reason| {
            DatasetError::Tensors {
                path: out.join("volume_histogram.png"),
                reason,
            }
        })?;
        let _ = writeln!(md, "![volume histogram](volume_histogram.png)");
    }
    let write = |name: &str, text: &str| {
        let path: PathBuf = out.join(name);
        std::fs::write(&path, text).map_err(|error| DatasetError::Io { path, error })
    };
    write("stats.md", &md)?;
    write("stats.csv", &csv)?;
    write("swept_ground.csv", &swept_csv)?;
    Ok(md)
}

/// Font for plot text: DejaVu Sans from the system (Debian's fonts-dejavu-core,
/// which scripts/setup.sh installs).
pub fn register_font() -> Result<(), String> {
    static ONCE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        let candidates = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
        ];
        let path = candidates
            .iter()
            .find(|p| Path::new(p).exists())
            .ok_or("DejaVuSans.ttf not found (install fonts-dejavu-core)")?;
        let bytes: &'static [u8] = Box::leak(
            std::fs::read(path)
                .map_err(|e| e.to_string())?
                .into_boxed_slice(),
        );
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "font did not load".to_string())
    })
    .clone()
}

fn histogram(volumes: &[f32], title: &str, path: &Path) -> Result<(), String> {
    register_font()?;
    let bins = 30usize;
    let max = volumes
        .iter()
        .copied()
        .fold(1.0f32, f32::max)
        .max(PAPER_TRAIN_MAX_CM3 as f32);
    let width = max / bins as f32;
    let mut counts = vec![0u32; bins];
    for v in volumes {
        counts[((v / width) as usize).min(bins - 1)] += 1;
    }
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let top = counts.iter().copied().max().unwrap_or(1) as f32 * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f32..max, 0f32..top)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("volume [cm^3]")
        .y_desc("scoops")
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(counts.iter().enumerate().map(|(i, c)| {
            let x0 = i as f32 * width;
            Rectangle::new(
                [(x0, 0.0), (x0 + width * 0.95, *c as f32)],
                BLUE.mix(0.6).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    let mean = volumes.iter().sum::<f32>() / volumes.len().max(1) as f32;
    for (x, color, label) in [
        (mean, RED, "ours: mean"),
        (PAPER_TRAIN_MEAN_CM3 as f32, BLACK, "paper: mean"),
    ] {
        chart
            .draw_series(LineSeries::new([(x, 0.0), (x, top)], color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(format!("{label} {x:.1}"))
            .legend(move |(a, b)| PathElement::new([(a, b), (a + 20, b)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}
