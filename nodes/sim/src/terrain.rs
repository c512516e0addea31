//! Terrain state: a layered heightfield over the tray, rigid instances
//! (rocks, plates) and the hidden per-terrain material parameters.
//!
//! Each cell holds up to [`MAX_LAYERS`] layers of one material each over a
//! rigid base (tray floor, or Comet relief). Material moves with its
//! identity, so a Layers terrain shows its lower material once scooped, and
//! the volume of every material is conserved by carving, deposition and
//! relaxation (tested).

use crate::material::{MaterialId, MaterialLibrary};

pub const MAX_LAYERS: usize = 6;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Layer {
    pub material: MaterialId,
    /// m.
    pub thickness: f32,
}

/// A rigid sheet lying on the terrain (the cardboard sheet).
#[derive(Clone, Debug, PartialEq)]
pub struct Plate {
    pub material: MaterialId,
    pub center: [f64; 2],
    pub half_size: [f64; 2],
    pub yaw: f64,
    /// m, height of the plate's top surface.
    pub top: f64,
}

impl Plate {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.center[0], y - self.center[1]);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        u.abs() <= self.half_size[0] && v.abs() <= self.half_size[1]
    }
}

/// A rock as a partly buried ellipsoid.
#[derive(Clone, Debug, PartialEq)]
pub struct Rock {
    pub material: MaterialId,
    pub center: [f64; 3],
    /// m, semi-axes along its own x, y and z.
    pub radii: [f64; 3],
    pub yaw: f64,
    /// kg/m^3.
    pub density: f64,
}

impl Rock {
    /// Height of the rock's top at (x, y), if the point is over it.
    pub fn top_at(&self, x: f64, y: f64) -> Option<f64> {
        let (dx, dy) = (x - self.center[0], y - self.center[1]);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let (u, v) = (
            (c * dx + s * dy) / self.radii[0],
            (-s * dx + c * dy) / self.radii[1],
        );
        let r2 = u * u + v * v;
        (r2 < 1.0).then(|| self.center[2] + self.radii[2] * (1.0 - r2).sqrt())
    }

    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.radii[0] * self.radii[1] * self.radii[2]
    }

    /// Largest horizontal extent (what must fit the scoop's mouth).
    pub fn size(&self) -> f64 {
        2.0 * self.radii[0].max(self.radii[1])
    }
}

/// The per-terrain values of one material's properties: drawn from a seed
/// around the library's nominal values, never observed by the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct EffectiveMaterial {
    pub density: f64,
    pub friction_deg: f64,
    pub wall_friction_deg: f64,
    pub cohesion: f64,
    pub repose_deg: f64,
    pub intake: f64,
    pub lift_loss_mean: f64,
    pub lift_loss_sd: f64,
    /// 0..1, compaction (raises friction and penetration resistance).
    pub compaction: f64,
    pub jam: f64,
}

#[derive(Clone, Debug)]
pub struct Terrain {
    pub nx: usize,
    pub ny: usize,
    /// m.
    pub cell: f64,
    /// Rigid base height per cell (tray floor at 0, Comet relief above).
    pub base: Vec<f32>,
    /// Material of the rigid base where it is not the tray floor.
    pub base_material: Vec<Option<MaterialId>>,
    layers: Vec<[Layer; MAX_LAYERS]>,
    counts: Vec<u8>,
    /// Bumped where material was disturbed, so textures look rearranged.
    pub disturbance: Vec<u16>,
    pub plates: Vec<Plate>,
    pub rocks: Vec<Rock>,
    /// Indexed by MaterialId.
    pub materials: Vec<EffectiveMaterial>,
    /// Seed the terrain was made from (textures derive from it).
    pub seed: u64,
}

impl Terrain {
    /// An empty tray of `nx` x `ny` cells.
    pub fn empty(
        nx: usize,
        ny: usize,
        cell: f64,
        materials: Vec<EffectiveMaterial>,
        seed: u64,
    ) -> Self {
        let n = nx * ny;
        Self {
            nx,
            ny,
            cell,
            base: vec![0.0; n],
            base_material: vec![None; n],
            layers: vec![[Layer::default(); MAX_LAYERS]; n],
            counts: vec![0; n],
            disturbance: vec![0; n],
            plates: Vec::new(),
            rocks: Vec::new(),
            materials,
            seed,
        }
    }

    #[inline]
    pub fn idx(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Cell containing tray point (x, y).
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if x < 0.0 || y < 0.0 {
            return None;
        }
        let (i, j) = ((x / self.cell) as usize, (y / self.cell) as usize);
        (i < self.nx && j < self.ny).then_some((i, j))
    }

    pub fn cell_center(&self, i: usize, j: usize) -> (f64, f64) {
        ((i as f64 + 0.5) * self.cell, (j as f64 + 0.5) * self.cell)
    }

    pub fn layers(&self, i: usize, j: usize) -> &[Layer] {
        let k = self.idx(i, j);
        &self.layers[k][..self.counts[k] as usize]
    }

    /// Height of the granular surface (rigid base plus layers).
    #[inline]
    pub fn surface(&self, i: usize, j: usize) -> f32 {
        let k = self.idx(i, j);
        self.base[k]
            + self.layers[k][..self.counts[k] as usize]
                .iter()
                .map(|l| l.thickness)
                .sum::<f32>()
    }

    pub fn top_material(&self, i: usize, j: usize) -> Option<MaterialId> {
        let k = self.idx(i, j);
        (self.counts[k] > 0).then(|| self.layers[k][self.counts[k] as usize - 1].material)
    }

    /// Surface height at a tray point, bilinear between cell centres;
    /// clamps to the tray.
    pub fn surface_at(&self, x: f64, y: f64) -> f64 {
        let u = (x / self.cell - 0.5).clamp(0.0, (self.nx - 1) as f64);
        let v = (y / self.cell - 0.5).clamp(0.0, (self.ny - 1) as f64);
        let (i, j) = (u.floor() as usize, v.floor() as usize);
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let (fu, fv) = (u - i as f64, v - j as f64);
        let h = |i, j| self.surface(i, j) as f64;
        (h(i, j) * (1.0 - fu) + h(i1, j) * fu) * (1.0 - fv)
            + (h(i, j1) * (1.0 - fu) + h(i1, j1) * fu) * fv
    }

    /// Height the scoop tip cannot go below at (x, y): the rigid base, a
    /// plate, or the tray floor outside the tray.
    pub fn rigid_floor_at(&self, x: f64, y: f64) -> f64 {
        let base = self
            .cell_of(x, y)
            .map(|(i, j)| self.base[self.idx(i, j)] as f64)
            .unwrap_or(0.0);
        self.plates
            .iter()
            .filter(|p| p.contains(x, y))
            .fold(base, |h, p| h.max(p.top))
    }

    /// Height of everything visible at cell (i, j): surface, plates and
    /// rocks. The plain reference (every instance checked); the renderer
    /// rasterises instances over their bounding boxes instead.
    pub fn visible_height_at_cell(&self, i: usize, j: usize) -> (f64, Visible) {
        let (x, y) = self.cell_center(i, j);
        let mut h = self.surface(i, j) as f64;
        let mut what = Visible::Surface;
        for (n, p) in self.plates.iter().enumerate() {
            if p.top > h && p.contains(x, y) {
                h = p.top;
                what = Visible::Plate(n);
            }
        }
        for (n, r) in self.rocks.iter().enumerate() {
            if let Some(t) = r.top_at(x, y) {
                if t > h {
                    h = t;
                    what = Visible::Rock(n);
                }
            }
        }
        (h, what)
    }

    /// The material the camera sees at tray point (x, y): a plate or rock
    /// standing above the surface, else the top layer, else the rigid
    /// base's own (None off the tray or over the bare tray floor).
    pub fn visible_material_at(&self, x: f64, y: f64) -> Option<MaterialId> {
        let (i, j) = self.cell_of(x, y)?;
        match self.visible_height_at_cell(i, j).1 {
            Visible::Plate(n) => Some(self.plates[n].material),
            Visible::Rock(n) => Some(self.rocks[n].material),
            Visible::Surface => self
                .top_material(i, j)
                .or(self.base_material[self.idx(i, j)]),
        }
    }

    /// Puts `thickness` of `material` on top of cell (i, j). A full stack
    /// without that material hands the deposit to the nearest cell that can
    /// take it, so no material is ever lost or merged into another.
    pub fn deposit(&mut self, i: usize, j: usize, material: MaterialId, thickness: f32) {
        if thickness <= 0.0 || self.try_deposit(i, j, material, thickness) {
            return;
        }
        for r in 1..self.nx.max(self.ny) {
            for (ci, cj) in ring(i, j, r, self.nx, self.ny) {
                if self.try_deposit(ci, cj, material, thickness) {
                    return;
                }
            }
        }
    }

    /// Whether `material` can be put on cell (i, j) without overflowing to
    /// a neighbour: the top is the same material, or the stack has room.
    pub fn can_take(&self, i: usize, j: usize, material: MaterialId) -> bool {
        let k = self.idx(i, j);
        let n = self.counts[k] as usize;
        n < MAX_LAYERS || self.layers[k][..n].iter().any(|l| l.material == material)
    }

    fn try_deposit(&mut self, i: usize, j: usize, material: MaterialId, thickness: f32) -> bool {
        let k = self.idx(i, j);
        let n = self.counts[k] as usize;
        if n > 0 && self.layers[k][n - 1].material == material {
            self.layers[k][n - 1].thickness += thickness;
            return true;
        }
        if n < MAX_LAYERS {
            self.layers[k][n] = Layer {
                material,
                thickness,
            };
            self.counts[k] += 1;
            return true;
        }
        // A full stack (thin alternating layers pile up where materials
        // meet) takes the deposit into its highest layer of the same
        // material: the column's height and every material's volume stay
        // right, only the order within the column is approximated. Handing
        // it to a neighbour instead grew towers where many deposits queued.
        if let Some(layer) = self.layers[k][..n]
            .iter_mut()
            .rev()
            .find(|l| l.material == material)
        {
            layer.thickness += thickness;
            return true;
        }
        false
    }

    /// Removes up to `depth` from the top of cell (i, j), calling
    /// `taken(material, thickness)` for each layer it eats into. Returns the
    /// thickness removed.
    pub fn remove_top(
        &mut self,
        i: usize,
        j: usize,
        depth: f32,
        mut taken: impl FnMut(MaterialId, f32),
    ) -> f32 {
        let k = self.idx(i, j);
        let mut left = depth;
        while left > 0.0 && self.counts[k] > 0 {
            let n = self.counts[k] as usize - 1;
            let layer = &mut self.layers[k][n];
            let t = layer.thickness.min(left);
            layer.thickness -= t;
            left -= t;
            taken(layer.material, t);
            if layer.thickness <= 1e-7 {
                // A sliver below a micrometre is rounding; keep it with the
                // material so volumes still add up.
                if layer.thickness > 0.0 {
                    taken(layer.material, layer.thickness);
                    left -= layer.thickness;
                }
                self.counts[k] -= 1;
            }
        }
        if depth - left > 0.0 {
            self.disturbance[k] = self.disturbance[k].wrapping_add(1);
        }
        depth - left
    }

    /// Volume (m^3) of each material in the granular layers.
    pub fn material_volumes(&self, library: &MaterialLibrary) -> Vec<f64> {
        let mut v = vec![0.0; library.materials.len()];
        let area = self.cell * self.cell;
        for k in 0..self.layers.len() {
            for l in &self.layers[k][..self.counts[k] as usize] {
                v[l.material as usize] += l.thickness as f64 * area;
            }
        }
        v
    }

    /// Replaces the cells of `window` (i0, j0, i1, j1 exclusive) with those
    /// of `other`, which must have the same shape: undoes a scoop locally.
    pub fn restore_window(&mut self, other: &Terrain, window: (usize, usize, usize, usize)) {
        let (i0, j0, i1, j1) = window;
        for j in j0..j1.min(self.ny) {
            let (a, b) = (self.idx(i0, j), self.idx(i1.min(self.nx), j));
            self.layers[a..b].copy_from_slice(&other.layers[a..b]);
            self.counts[a..b].copy_from_slice(&other.counts[a..b]);
            self.disturbance[a..b].copy_from_slice(&other.disturbance[a..b]);
        }
        self.rocks.clone_from(&other.rocks);
        self.plates.clone_from(&other.plates);
    }
}

/// What is seen at a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Visible {
    Surface,
    Plate(usize),
    Rock(usize),
}

/// Cells at Chebyshev distance exactly `r` from (i, j), inside the grid.
fn ring(
    i: usize,
    j: usize,
    r: usize,
    nx: usize,
    ny: usize,
) -> impl Iterator<Item = (usize, usize)> {
    let (i, j, r) = (i as i64, j as i64, r as i64);
    (-r..=r)
        .flat_map(move |dj| (-r..=r).map(move |di| (di, dj)))
        .filter(move |(di, dj)| di.abs().max(dj.abs()) == r)
        .map(move |(di, dj)| (i + di, j + dj))
        .filter(move |(a, b)| *a >= 0 && *b >= 0 && (*a as usize) < nx && (*b as usize) < ny)
        .map(|(a, b)| (a as usize, b as usize))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat() -> EffectiveMaterial {
        EffectiveMaterial {
            density: 1500.0,
            friction_deg: 34.0,
            wall_friction_deg: 22.0,
            cohesion: 0.0,
            repose_deg: 33.0,
            intake: 1.0,
            lift_loss_mean: 0.02,
            lift_loss_sd: 0.01,
            compaction: 0.5,
            jam: 0.0,
        }
    }

    #[test]
    fn the_visible_material_is_what_stands_highest() {
        let mut t = Terrain::empty(10, 10, 0.01, vec![mat(), mat(), mat(), mat()], 0);
        t.deposit(2, 2, 0, 0.02);
        t.deposit(2, 2, 1, 0.01);
        assert_eq!(t.visible_material_at(0.025, 0.025), Some(1));
        // Bare tray floor, and off the tray.
        assert_eq!(t.visible_material_at(0.085, 0.085), None);
        assert_eq!(t.visible_material_at(-0.01, 0.02), None);
        // A rock standing out of the layers hides them; a buried one does not.
        t.rocks.push(Rock {
            material: 2,
            center: [0.025, 0.025, 0.0],
            radii: [0.01, 0.01, 0.05],
            yaw: 0.0,
            density: 2650.0,
        });
        assert_eq!(t.visible_material_at(0.025, 0.025), Some(2));
        t.rocks[0].center[2] = -0.04;
        assert_eq!(t.visible_material_at(0.025, 0.025), Some(1));
        // A plate above everything.
        t.plates.push(Plate {
            material: 3,
            center: [0.025, 0.025],
            half_size: [0.01, 0.01],
            yaw: 0.0,
            top: 0.1,
        });
        assert_eq!(t.visible_material_at(0.025, 0.025), Some(3));
    }

    #[test]
    fn deposit_and_remove_keep_identity() {
        let mut t = Terrain::empty(4, 4, 0.01, vec![mat(), mat()], 0);
        t.deposit(1, 1, 0, 0.05);
        t.deposit(1, 1, 1, 0.02);
        assert!((t.surface(1, 1) - 0.07).abs() < 1e-6);
        assert_eq!(t.top_material(1, 1), Some(1));
        let mut got = vec![0.0f32; 2];
        let removed = t.remove_top(1, 1, 0.03, |m, dz| got[m as usize] += dz);
        assert!((removed - 0.03).abs() < 1e-6);
        assert!((got[1] - 0.02).abs() < 1e-6 && (got[0] - 0.01).abs() < 1e-6);
        assert_eq!(t.top_material(1, 1), Some(0));
    }

    #[test]
    fn full_stacks_absorb_known_materials_and_overflow_others() {
        let mut t = Terrain::empty(3, 3, 0.01, vec![mat(), mat(), mat()], 0);
        for n in 0..MAX_LAYERS {
            t.deposit(1, 1, (n % 2) as u8, 0.001);
        }
        assert_eq!(t.layers(1, 1).len(), MAX_LAYERS);
        // A material already in the column joins its highest layer.
        t.deposit(1, 1, 0, 0.002);
        assert_eq!(t.layers(1, 1).len(), MAX_LAYERS);
        assert!((t.surface(1, 1) - 0.008).abs() < 1e-6);
        // One not in it goes to a neighbour; nothing is lost.
        t.deposit(1, 1, 2, 0.003);
        let cells: Vec<(usize, usize)> = (0..3).flat_map(|j| (0..3).map(move |i| (i, j))).collect();
        let total: f32 = cells
            .iter()
            .flat_map(|&(i, j)| t.layers(i, j).iter().map(|l| l.thickness))
            .sum();
        assert!((total - 0.011).abs() < 1e-6, "{total}");
        assert!(cells
            .iter()
            .any(|&(i, j)| (i, j) != (1, 1) && t.top_material(i, j) == Some(2)));
    }
}
