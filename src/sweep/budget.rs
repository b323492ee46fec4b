//! What a sweep will need, computed in one place from its sizes (cells, force points, links, the fields
//! written), before anything is allocated or written: the memory its buffers hold (the axes, one chunk of
//! results in flight, the statistics and their ≤ 1.2·min candidates, the `.npy` writers' buffers), the bytes
//! its files take and the files it keeps open. The grid's size enters the memory only through the candidates'
//! budget: the chunks are computed one after another, so a sweep with `--fields none` streams in bounded memory. [`crate::sweep::config::SweepConfig::resolve`] checks the memory
//! before it builds the force points; the output directory's writer checks the disk ([`SweepSize::needs`]).

use std::path::Path;

use crate::spec::MEASURES;
use crate::util::budget::{product, Needs};
use crate::util::InputError;

use super::CANDIDATE_BUDGET;

/// Largest chunk of results either engine computes at once (bytes): the GPU kernel's buffer cap, which the f64
/// engine keeps to as well.
pub const CHUNK_BYTES: u64 = 256 << 20;
/// Largest chunk in cells.
pub const CHUNK_CELLS: u64 = 1 << 22;

/// The buffer each `.npy` writer holds (`fields.rs`).
pub const WRITER_BUFFER: u64 = 1 << 20;

/// The sizes that set what a sweep needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SweepSize {
    /// Cells of the grid (or of the shard), saturating.
    pub cells: u64,
    pub points: u64,
    pub links: u64,
    /// Measures written as `.npy` files per point and branch (0 with `--fields none`).
    pub measures_written: u64,
}

/// Fields per cell of the full layout (both branches, every point, the auxiliary fields).
pub fn fields_per_cell(points: u64) -> u64 {
    product(&[2 * MEASURES.len() as u64, points]).saturating_add(6)
}

/// Cells per chunk for `points` force points: as many as fit [`CHUNK_BYTES`] (at least one), at most
/// [`CHUNK_CELLS`].
pub fn chunk_cells(points: u64) -> u64 {
    (CHUNK_BYTES / product(&[4, fields_per_cell(points)]).max(1)).clamp(1, CHUNK_CELLS)
}

impl SweepSize {
    /// The `.npy` files written (masks and joints per branch, then the selected measures per point and branch).
    pub fn files(&self) -> u64 {
        if self.measures_written == 0 {
            return 0;
        }
        product(&[2, self.points, self.measures_written]).saturating_add(4)
    }

    /// Memory (bytes) held while the sweep runs, disk (bytes) its directory takes, and the files open at once.
    pub fn needs(&self) -> Needs {
        let per_cell = product(&[4, fields_per_cell(self.points)]);
        let chunk = product(&[self.cells.min(chunk_cells(self.points)), per_cell]);
        let stats = product(&[2 * MEASURES.len() as u64, self.points]);
        let candidates = product(&[stats, self.cells]).min(CANDIDATE_BUDGET as u64);
        let memory = [
            // a chunk being computed, one being reduced, and the f64 engine's per-block copies
            product(&[3, chunk]),
            product(&[stats, 160 + 8 * self.links]),
            product(&[4, candidates]),
            product(&[self.files(), WRITER_BUFFER]),
            product(&[32, self.points]),
        ]
        .iter()
        .fold(0u64, |a, &b| a.saturating_add(b));
        let fields = if self.measures_written == 0 {
            0
        } else {
            // masks (u8) and joints (f32 × n) per branch, then the measures (f32)
            product(&[2, self.cells, 1 + 4 * self.links]).saturating_add(product(&[
                8,
                self.points,
                self.measures_written,
                self.cells,
            ]))
        };
        let disk = fields
            .saturating_add(product(&[self.files(), 256]))
            // summary.json (a few kB per point), config.toml, arm.toml, run.json
            .saturating_add(product(&[4096, self.points]))
            .saturating_add(product(&[256, self.links]))
            .saturating_add(1 << 16);
        Needs {
            memory,
            disk,
            open_files: self.files(),
        }
    }

    /// Refuses a sweep whose buffers would not fit the memory available, naming `key` and `value`.
    pub fn check_memory(&self, key: &'static str, value: &str) -> Result<(), InputError> {
        Needs {
            disk: 0,
            ..self.needs()
        }
        .check(key, value, "the sweep", None)
    }

    /// Refuses a sweep whose files would not fit the free space at `out` (or need more open files than
    /// allowed), naming `key` and `value`.
    pub fn check_output(
        &self,
        key: &'static str,
        value: &str,
        out: &Path,
    ) -> Result<(), InputError> {
        Needs {
            memory: 0,
            ..self.needs()
        }
        .check(key, value, "the sweep", Some(out))
    }
}

impl SweepSize {
    /// Refuses a sweep whose fields are held in memory rather than written (the Python module's
    /// `SweepResult`), naming `key` and `value`: the run's buffers plus the fields' bytes.
    pub fn check_held(&self, key: &'static str, value: &str) -> Result<(), InputError> {
        let n = self.needs();
        Needs {
            memory: n.memory.saturating_add(n.disk),
            disk: 0,
            open_files: 0,
        }
        .check(key, value, "the sweep with its fields in memory", None)
    }
}

/// The sizes that set what a manifold sweep needs (`crate::sweep::manifold`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ManifoldSize {
    /// Grid cells and samples (cells × seeds), saturating.
    pub cells: u64,
    pub samples: u64,
    pub points: u64,
    pub joints: u64,
    /// Samples per chunk.
    pub chunk: u64,
    /// Measures written as `.npy` files per point (0 with `--fields none`).
    pub measures_written: u64,
    /// PNGs drawn (each at most [`PNG_BYTES`]).
    pub pictures: u64,
}

/// An upper bound of one picture's file.
pub const PNG_BYTES: u64 = 4 << 20;

impl ManifoldSize {
    /// The `.npy` files written (status and q, then the selected measures per point).
    pub fn files(&self) -> u64 {
        if self.measures_written == 0 {
            return 0;
        }
        product(&[self.points, self.measures_written]).saturating_add(2)
    }

    /// Memory held while the sweep runs (two chunks of results, the engine's f64 rows, the per-cell minima and
    /// the statistics), the bytes its directory takes, and the files open at once.
    pub fn needs(&self) -> Needs {
        let stats = product(&[MEASURES.len() as u64, self.points]);
        let per_sample = product(&[4, stats])
            .saturating_add(product(&[12, self.joints]))
            .saturating_add(64);
        let memory = [
            product(&[3, self.chunk.min(self.samples), per_sample]),
            product(&[4, stats, self.cells]),
            product(&[stats, 64 + 4 * self.joints]),
        ]
        .iter()
        .fold(0u64, |a, &b| a.saturating_add(b));
        let fields = if self.measures_written == 0 {
            0
        } else {
            product(&[self.samples, 1 + 4 * self.joints]).saturating_add(product(&[
                4,
                self.points,
                self.measures_written,
                self.samples,
            ]))
        };
        let disk = fields
            .saturating_add(product(&[self.files(), 256]))
            .saturating_add(product(&[self.pictures, PNG_BYTES]))
            .saturating_add(product(&[8192, self.points]))
            .saturating_add(1 << 16);
        Needs {
            memory,
            disk,
            open_files: self.files(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(cells: u64, points: u64, measures: u64) -> SweepSize {
        SweepSize {
            cells,
            points,
            links: 4,
            measures_written: measures,
        }
    }

    #[test]
    fn the_disk_estimate_covers_the_files_a_sweep_writes() {
        // the fields alone: 2 × (cells · (1 + 16)) + 2 · 1 · 5 · 4 · cells bytes
        let s = paper(512 * 512, 1, 5);
        let fields = 2 * 512 * 512 * 17 + 40 * 512 * 512;
        let n = s.needs();
        assert!(n.disk >= fields && n.disk < fields + (1 << 20), "{n:?}");
        assert_eq!(n.open_files, 14);
        assert_eq!(paper(512 * 512, 1, 0).needs().open_files, 0);
    }

    #[test]
    fn memory_is_bounded_by_the_chunk_whatever_the_grid() {
        // both grids larger than one chunk
        let small = paper(1 << 30, 1, 0).needs().memory;
        let huge = paper(1 << 50, 1, 0).needs().memory;
        // only the candidates grow, up to their budget
        assert!(
            huge - small <= 4 * CANDIDATE_BUDGET as u64,
            "{small} {huge}"
        );
        assert_eq!(chunk_cells(1), CHUNK_CELLS.min(CHUNK_BYTES / (4 * 16)));
        assert_eq!(chunk_cells(u64::MAX), 1);
        assert_eq!(paper(u64::MAX, u64::MAX, 5).needs().disk, u64::MAX);
    }
}
