//! The irregular lattice's geometry (issue #25): nodes placed at random with a minimum distance,
//! boundary nodes on the specimen's faces, and bonds from a Delaunay triangulation restricted to
//! the solid, each with its Voronoi facet (`nodes`, `triangulate`, `shapes`); its springs, masses
//! and strain clusters (`mechanics`); the bond-list step (`step`); and its elastic equilibrium
//! (`elastic`); the vector-spring and volumetric mechanics (`volumetric`) that a run with
//! `lattice.kind: "irregular"` steps (`crate::scenario::irregular`, `crate::sim::Engine`).
//!
//! Everything here is deterministic: the same geometry, D, ratio and seed give the same nodes and
//! bonds bit for bit, natively and on WASM (ChaCha8 numbers, libm's trigonometry, no hash maps, no
//! threads).

use crate::error::SpecError;
use std::fmt;

/// Most nodes `place_nodes` builds (the server's site limit is far below it); `place_nodes_limited`
/// takes another.
pub const MAX_NODES: usize = 4_000_000;
pub use crate::spec::MIN_DISTANCE_RATIO_RANGE;
/// The random stream of node placement (the aggregates draw stream 2 of the same seed).
const RNG_STREAM: u64 = 25;
/// Failed candidates a grid cell may have before it is given up as covered.
const CELL_ATTEMPTS: u8 = 48;
/// Marks an empty slot in the neighbour grid's linked lists.
const EMPTY: u32 = u32::MAX;

/// A refused irregular lattice, each naming the spec field to change.
#[derive(Clone, Debug, PartialEq)]
pub enum IrregularError {
    /// `lattice.min_distance_ratio` outside (0.3, 0.95].
    MinDistanceRatio { found: f64 },
    /// D not a positive finite length.
    ParticleSize { found_m: f64 },
    /// The solid's extent (its bounding box within the lattice's) is under 2 D in some direction.
    TooSmall {
        width_m: f64,
        height_m: f64,
        d_m: f64,
    },
    /// The regular lattice's density over the solid's area asks for more nodes than allowed.
    TooManyNodes { estimated: usize, limit: usize },
    /// The Delaunay triangulation gave nothing usable; `cause` says why.
    Triangulation { cause: String },
}

impl IrregularError {
    /// The spec field the error names.
    pub fn field(&self) -> &'static str {
        match self {
            IrregularError::MinDistanceRatio { .. } => "lattice.min_distance_ratio",
            IrregularError::ParticleSize { .. }
            | IrregularError::TooSmall { .. }
            | IrregularError::TooManyNodes { .. } => "particle_size_mm",
            IrregularError::Triangulation { .. } => "lattice",
        }
    }

    fn message(&self) -> String {
        let (lo, hi) = MIN_DISTANCE_RATIO_RANGE;
        match self {
            IrregularError::MinDistanceRatio { found } => {
                format!("must lie in ({lo}, {hi}], found {found}")
            }
            IrregularError::ParticleSize { found_m } => {
                format!("must be a positive length, found {} mm", found_m * 1e3)
            }
            IrregularError::TooSmall {
                width_m,
                height_m,
                d_m,
            } => format!(
                "the specimen ({:.3} × {:.3} mm) is too small for three nodes across at D = {} mm \
                 (it needs at least 2 D = {} mm each way)",
                width_m * 1e3,
                height_m * 1e3,
                d_m * 1e3,
                2.0 * d_m * 1e3
            ),
            IrregularError::TooManyNodes { estimated, limit } => format!(
                "the irregular lattice would have about {estimated} nodes, over the limit of {limit}"
            ),
            IrregularError::Triangulation { cause } => {
                format!("the irregular lattice cannot be triangulated: {cause}")
            }
        }
    }
}

impl fmt::Display for IrregularError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field(), self.message())
    }
}

impl std::error::Error for IrregularError {}

impl From<IrregularError> for SpecError {
    fn from(e: IrregularError) -> SpecError {
        SpecError::single(e.field(), e.message())
    }
}

/// The irregular lattice's nodes (structure of arrays), sorted along a Morton curve of their
/// positions so that neighbours are near in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Nodes {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Placed on a face of the specimen (a solid's outline, a cut-out's, the lattice's box).
    pub on_face: Vec<bool>,
    /// Material index, as the regular lattice's `site_material`.
    pub material: Vec<u8>,
    /// The particle size D the nodes were placed for (m).
    pub d_m: f64,
    /// No two nodes are closer than this (m): `min_distance_ratio` × D.
    pub min_distance_m: f64,
    /// The solid's area as sampled for the target count (m²).
    pub solid_area_m2: f64,
    /// The regular lattice's count over that area, 2/(√3 D²) × area.
    pub target_count: usize,
}

impl Nodes {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Nodes per unit solid area over the regular lattice's, 2/(√3 D²).
    pub fn density_ratio(&self) -> f64 {
        self.len() as f64 / (regular_density(self.d_m) * self.solid_area_m2)
    }
}

/// The regular triangular lattice's particles per m²: one per D × (√3/2) D cell.
pub fn regular_density(d_m: f64) -> f64 {
    2.0 / (3f64.sqrt() * d_m * d_m)
}

pub mod calibration;
pub mod elastic;
pub mod mechanics;
mod nodes;
mod passes;
mod shapes;
pub mod step;
mod triangulate;
pub mod volumetric;

pub use nodes::{place_nodes, place_nodes_limited};
pub use triangulate::{geometric_coefficient, triangulate, Bonds, GeometricCoefficient};

#[cfg(test)]
mod tests;
