//! Jams and volumes by the ground a scoop sweeps. The commanded depth is
//! below the surface at the scoop's start point, so where the swept ground
//! rises ahead of it the blade cuts deeper than commanded: it meets more
//! soil (more to collect) and more resistance (more protective stops).
//! Every patch holds that ground: its heights are relative to the start
//! point and its rows run along the drag.

use std::fmt::Write as _;

use scoop_perception::PatchGeometry;

use crate::format::SplitData;

/// Rises within this of the start point's surface (mm) count as level.
pub const LEVEL_WITHIN_MM: f64 = 2.0;
/// Commanded depth bands (m): below the first, between, from the second.
pub const DEPTH_BANDS_M: [f64; 2] = [0.045, 0.06];

/// The ground the blade sweeps, from its start point: the drag's length
/// along it and the scoop's mouth across.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweptGround {
    pub length_m: f64,
    pub width_m: f64,
}

impl SweptGround {
    /// The drag of config/scoop.yaml and the mouth of config/sim.yaml.
    pub fn of(assets: &crate::SimAssets) -> Self {
        Self {
            length_m: assets.scoop.trajectory.drag_length,
            width_m: assets.sim.scoop.width,
        }
    }

    /// The mean height (mm) of the patch samples over the swept ground, above
    /// the start point's surface; `None` where the ground covers no sample.
    pub fn rise_mm(&self, patch_depth_m: &[f32], geometry: &PatchGeometry) -> Option<f64> {
        let (rows, cols) = (geometry.rows, geometry.cols);
        if patch_depth_m.len() != rows * cols {
            return None;
        }
        let along = |r: usize| (r as f64 + 0.5) * geometry.length / rows as f64;
        let across =
            |c: usize| (c as f64 + 0.5) * geometry.width / cols as f64 - geometry.width / 2.0;
        let (mut sum, mut n) = (0.0, 0usize);
        for r in (0..rows).filter(|&r| along(r) <= self.length_m) {
            for c in (0..cols).filter(|&c| across(c).abs() <= self.width_m / 2.0) {
                sum += patch_depth_m[r * cols + c] as f64;
                n += 1;
            }
        }
        (n > 0).then(|| 1000.0 * sum / n as f64)
    }
}

/// How the swept ground lies against the start point's surface; in
/// `Lie::ALL`'s order, which indexes the table's cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lie {
    Falling,
    Level,
    Rising,
}

impl Lie {
    pub const ALL: [Lie; 3] = [Lie::Falling, Lie::Level, Lie::Rising];

    pub fn of(rise_mm: f64) -> Lie {
        if rise_mm < -LEVEL_WITHIN_MM {
            Lie::Falling
        } else if rise_mm > LEVEL_WITHIN_MM {
            Lie::Rising
        } else {
            Lie::Level
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Lie::Falling => "falling",
            Lie::Level => "level",
            Lie::Rising => "rising",
        }
    }
}

/// Scoops of one (stiffness, depth band, lie) cell.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cell {
    pub scoops: usize,
    pub jammed: usize,
    /// Sum of the volumes of the scoops that did not jam (cm^3).
    held_cm3: f64,
}

impl Cell {
    pub fn jammed_share(&self) -> Option<f64> {
        (self.scoops > 0).then(|| self.jammed as f64 / self.scoops as f64)
    }

    /// Mean volume of the scoops that did not jam (cm^3).
    pub fn mean_unjammed_cm3(&self) -> Option<f64> {
        let ok = self.scoops - self.jammed;
        (ok > 0).then(|| self.held_cm3 / ok as f64)
    }
}

/// One split's scoops by stiffness (soft, hard), commanded depth band and
/// the lie of their swept ground.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweptGroundTable {
    /// [stiffness][depth band][lie].
    pub cells: [[[Cell; 3]; 3]; 2],
    /// Scoops whose patch covered none of the swept ground.
    pub left_out: usize,
}

fn depth_band(depth_m: f64) -> usize {
    DEPTH_BANDS_M.iter().filter(|&&b| depth_m >= b).count()
}

impl SweptGroundTable {
    pub fn of(data: &SplitData, geometry: &PatchGeometry, swept: &SweptGround) -> Self {
        let per_patch = geometry.rows * geometry.cols;
        let mut table = Self::default();
        for i in 0..data.len() {
            let patch = data.patch_depth.get(i * per_patch..(i + 1) * per_patch);
            let Some(rise) = patch.and_then(|p| swept.rise_mm(p, geometry)) else {
                table.left_out += 1;
                continue;
            };
            let a = data.actions[i];
            let hard = usize::from(a[4] >= 0.5);
            let cell = &mut table.cells[hard][depth_band(a[3] as f64)][Lie::of(rise) as usize];
            cell.scoops += 1;
            if data.status[i] == 1 {
                cell.jammed += 1;
            } else {
                cell.held_cm3 += data.volume_cm3[i] as f64;
            }
        }
        table
    }

    fn band_label(band: usize) -> String {
        let cm = |m: f64| format!("{:.1}", 100.0 * m);
        match band {
            0 => format!("< {} cm", cm(DEPTH_BANDS_M[0])),
            1 => format!("{}-{} cm", cm(DEPTH_BANDS_M[0]), cm(DEPTH_BANDS_M[1])),
            _ => format!(">= {} cm", cm(DEPTH_BANDS_M[1])),
        }
    }

    /// A Markdown table (no heading) and CSV rows under `split`.
    pub fn write(&self, split: &str, md: &mut String, csv: &mut String) {
        let _ = writeln!(
            md,
            "| stiffness | commanded depth | scoops: falling | level | rising | jammed: falling | level | rising | unjammed mean cm^3: falling | level | rising |\n|---|---|---|---|---|---|---|---|---|---|---|"
        );
        let share = |c: &Cell| c.jammed_share().map_or("-".into(), |s| format!("{s:.2}"));
        let mean = |c: &Cell| {
            c.mean_unjammed_cm3()
                .map_or("-".into(), |m| format!("{m:.1}"))
        };
        for (s, stiffness) in ["soft", "hard"].iter().enumerate() {
            for band in 0..3 {
                let row = &self.cells[s][band];
                let _ = writeln!(
                    md,
                    "| {stiffness} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    Self::band_label(band),
                    row[0].scoops,
                    row[1].scoops,
                    row[2].scoops,
                    share(&row[0]),
                    share(&row[1]),
                    share(&row[2]),
                    mean(&row[0]),
                    mean(&row[1]),
                    mean(&row[2]),
                );
                for (lie, cell) in Lie::ALL.iter().zip(row) {
                    let _ = writeln!(
                        csv,
                        "{split},{stiffness},{band},{},{},{},{}",
                        lie.name(),
                        cell.scoops,
                        cell.jammed,
                        cell.mean_unjammed_cm3()
                            .map_or(String::new(), |m| format!("{m:.3}"))
                    );
                }
            }
        }
    }
}

pub const CSV_HEADER: &str = "split,stiffness,depth_band,lie,scoops,jammed,mean_unjammed_cm3";

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> PatchGeometry {
        PatchGeometry {
            rows: 4,
            cols: 4,
            length: 0.16,
            width: 0.12,
        }
    }

    #[test]
    fn the_rise_reads_only_the_ground_the_blade_sweeps() {
        // Rows are 4 cm apart along the drag (centres 2, 6, 10, 14 cm),
        // columns 3 cm apart across (centres -4.5, -1.5, 1.5, 4.5 cm): a
        // 6 cm drag of an 8 cm mouth sweeps rows 0-1 and columns 1-2.
        let swept = SweptGround {
            length_m: 0.06,
            width_m: 0.08,
        };
        let mut patch = vec![0.5f32; 16];
        for r in 0..2 {
            for c in 1..3 {
                patch[r * 4 + c] = 0.01 * (r + 1) as f32;
            }
        }
        let rise = swept.rise_mm(&patch, &geometry()).unwrap();
        assert!((rise - 15.0).abs() < 1e-4, "{rise}");
        assert_eq!(swept.rise_mm(&patch[..15], &geometry()), None);
        let nothing = SweptGround {
            length_m: 0.01,
            width_m: 0.08,
        };
        assert_eq!(nothing.rise_mm(&patch, &geometry()), None);
    }

    #[test]
    fn scoops_fall_into_their_stiffness_depth_and_lie() {
        let swept = SweptGround {
            length_m: 0.06,
            width_m: 0.08,
        };
        let patch = |h: f32| vec![h; 16];
        // (depth, hard, ground height m, jammed, volume)
        let scoops = [
            (0.07, 1.0, 0.010, 1, 0.0),
            (0.07, 1.0, 0.010, 0, 120.0),
            (0.07, 1.0, 0.010, 0, 80.0),
            (0.07, 1.0, -0.010, 0, 40.0),
            (0.03, 0.0, 0.001, 0, 20.0),
        ];
        let mut data = SplitData::default();
        for (depth, hard, h, jam, v) in scoops {
            data.actions.push([0.4, 0.3, 0.0, depth, hard]);
            data.patch_depth.extend(patch(h));
            data.status.push(jam);
            data.volume_cm3.push(v);
        }
        let t = SweptGroundTable::of(&data, &geometry(), &swept);
        let rising = t.cells[1][2][2];
        assert_eq!((rising.scoops, rising.jammed), (3, 1));
        assert_eq!(rising.mean_unjammed_cm3(), Some(100.0));
        assert!((rising.jammed_share().unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(t.cells[1][2][0].scoops, 1);
        assert_eq!(t.cells[0][0][1].scoops, 1);
        assert_eq!(t.cells[0][1][1].jammed_share(), None);
        let (mut md, mut csv) = (String::new(), String::new());
        t.write("test", &mut md, &mut csv);
        assert!(
            md.contains("| hard | >= 6.0 cm | 1 | 0 | 3 | 0.00 | - | 0.33 | 40.0 | - | 100.0 |"),
            "{md}"
        );
        assert!(csv.contains("test,hard,2,rising,3,1,100.000"), "{csv}");
        assert_eq!(csv.lines().count(), 18);
    }
}
