//! The irregular lattice's geometry (issue #25): nodes placed at random with a minimum distance,
//! boundary nodes on the specimen's faces, and bonds from a Delaunay triangulation restricted to
//! the solid, each with its Voronoi facet. Nothing uses it yet: the bond-list kernel, the
//! micro–macro relations and the spec's `lattice` section come later.
//!
//! Everything here is deterministic: the same geometry, D, ratio and seed give the same nodes and
//! bonds bit for bit, natively and on WASM (ChaCha8 numbers, libm's trigonometry, no hash maps, no
//! threads).

use crate::error::SpecError;
use crate::geometry::{Geometry, Shape};
use crate::heterogeneity::Uniform;
use std::f64::consts::PI;
use std::fmt;

/// Most nodes `place_nodes` builds (the server's site limit is far below it); `place_nodes_limited`
/// takes another.
pub const MAX_NODES: usize = 4_000_000;
/// `lattice.min_distance_ratio` must lie in (0.3, 0.95]: below, nodes may crowd to a third of D
/// apart and bonds' lengths spread widely; above, random addition jams far below the target density.
pub const MIN_DISTANCE_RATIO_RANGE: (f64, f64) = (0.3, 0.95);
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

/// `place_nodes_limited` with the limit `MAX_NODES`.
pub fn place_nodes(
    geom: &Geometry,
    bbox: [f64; 4],
    d_m: f64,
    min_distance_ratio: f64,
    seed: u64,
) -> Result<Nodes, IrregularError> {
    place_nodes_limited(geom, bbox, d_m, min_distance_ratio, seed, MAX_NODES)
}

/// Nodes for the specimen `geom` inside `bbox` = [xmin, ymin, xmax, ymax] (the box the regular
/// lattice would fill), at the regular lattice's density for particle size `d_m`, no two closer
/// than `min_distance_ratio` × D.
///
/// Faces first: the corners of every rectangle and polygon, then every cut-out's outline, every
/// solid's (the later, overriding ones first) and the box's own edges, sampled at a spacing as near D as divides the edge (a circle's nodes
/// exactly on it, a rectangle's at its corners). A face node is kept where it lies on the solid's
/// closure, inside the box and in no cut-out's interior, and at least the minimum distance from
/// the nodes kept before it. A cut-out thinner than the minimum distance (a line notch) cannot
/// hold nodes on both faces: its nodes stand on the two flanks, half the minimum distance either
/// side of its centre line, from one end to the other (clipped to the box), with one node beyond
/// each end on the centre line, the minimum distance from the flanks' last nodes. The bond between
/// the flanks' last nodes touches the notch's end and is cut, the bonds to the node beyond it are
/// not: the ligament starts where the notch is drawn.
///
/// Then interior nodes by random sequential addition over a grid of cells of side
/// (minimum distance)/√2: in passes over the cells still open, in a seeded random order, one
/// candidate each, uniform in the cell, kept when in the solid and the minimum distance from every
/// node; a cell is closed when it holds a node or has failed `CELL_ATTEMPTS` times. It stops at
/// the regular lattice's count over the solid's area or when no cell is open (at a ratio of 0.8
/// random addition jams just short of that density: see docs/model.md).
pub fn place_nodes_limited(
    geom: &Geometry,
    bbox: [f64; 4],
    d_m: f64,
    min_distance_ratio: f64,
    seed: u64,
    max_nodes: usize,
) -> Result<Nodes, IrregularError> {
    let (lo, hi) = MIN_DISTANCE_RATIO_RANGE;
    if !(min_distance_ratio > lo && min_distance_ratio <= hi) {
        return Err(IrregularError::MinDistanceRatio {
            found: min_distance_ratio,
        });
    }
    if !(d_m > 0.0 && d_m.is_finite()) {
        return Err(IrregularError::ParticleSize { found_m: d_m });
    }
    let extent = solid_extent(geom, bbox);
    let (width_m, height_m) = match extent {
        Some(e) => (e[2] - e[0], e[3] - e[1]),
        None => (0.0, 0.0),
    };
    // Three nodes across need two spacings.
    if !(width_m >= 2.0 * d_m && height_m >= 2.0 * d_m) {
        return Err(IrregularError::TooSmall {
            width_m,
            height_m,
            d_m,
        });
    }
    // The box's count first: the area sampling and the neighbour grid cover the whole box, so a
    // huge box is refused before either is allocated, whatever part of it is solid.
    let box_area = (bbox[2] - bbox[0]) * (bbox[3] - bbox[1]);
    let box_count = regular_density(d_m) * box_area;
    if box_count > 4.0 * max_nodes as f64 {
        return Err(IrregularError::TooManyNodes {
            estimated: box_count.min(usize::MAX as f64) as usize,
            limit: max_nodes,
        });
    }
    let solid_area_m2 = solid_area(geom, bbox, d_m);
    let target_f = regular_density(d_m) * solid_area_m2;
    let target_count = target_f.round() as usize;
    if target_count > max_nodes {
        return Err(IrregularError::TooManyNodes {
            estimated: target_count,
            limit: max_nodes,
        });
    }

    let r_min = min_distance_ratio * d_m;
    let tol = 1e-9 * d_m;
    let mut grid = Grid::new(bbox, r_min);
    let mut x = Vec::with_capacity(target_count + 16);
    let mut y = Vec::with_capacity(target_count + 16);
    let mut on_face = Vec::with_capacity(target_count + 16);
    let mut material = Vec::with_capacity(target_count + 16);

    // Face nodes, in the order of precedence.
    let [bx0, by0, bx1, by1] = bbox;
    let box_shape = Shape::Rect {
        x0: bx0,
        y0: by0,
        x1: bx1,
        y1: by1,
    };
    let cuts = geom
        .regions
        .iter()
        .filter(|r| r.cut)
        .map(|r| (&r.shape, true));
    let solids = geom.regions.iter().rev().filter(|r| !r.cut);
    let order: Vec<(&Shape, bool)> = cuts
        .chain(solids.map(|r| (&r.shape, false)))
        .chain(std::iter::once((&box_shape, false)))
        .collect();
    // Corners before edges: a specimen's corner is kept even where another outline passes near.
    let mut faces: Vec<[f64; 2]> = Vec::new();
    for &(shape, cut) in &order {
        corners(shape, cut, r_min, &mut faces);
    }
    for &(shape, cut) in &order {
        outline(shape, cut, bbox, d_m, r_min, &mut faces);
    }
    for [px, py] in faces {
        let Some(m) = face_material(geom, bbox, tol, px, py) else {
            continue;
        };
        if grid.near(&x, &y, px, py) {
            continue;
        }
        grid.insert(x.len() as u32, px, py);
        x.push(px);
        y.push(py);
        on_face.push(true);
        material.push(m);
    }

    // Interior nodes by random sequential addition, one candidate per open cell per pass.
    let mut rng = Uniform::new(seed, RNG_STREAM);
    let ncells = grid.head.len();
    let mut open: Vec<u32> = (0..ncells as u32)
        .filter(|&c| grid.head[c as usize] == EMPTY)
        .collect();
    let mut failures = vec![0u8; ncells];
    let mut next_open = Vec::with_capacity(open.len());
    while x.len() < target_count && !open.is_empty() {
        // Fisher–Yates with the stream's doubles: the order, and so the nodes, depend on the seed
        // alone.
        for i in (1..open.len()).rev() {
            let j = ((rng.next_f64() * (i + 1) as f64) as usize).min(i);
            open.swap(i, j);
        }
        next_open.clear();
        for &c in &open {
            if x.len() >= target_count {
                break;
            }
            let cu = c as usize;
            if grid.head[cu] != EMPTY {
                continue;
            }
            let (ci, cj) = (cu % grid.ncx, cu / grid.ncx);
            let px = grid.x0 + (ci as f64 + rng.next_f64()) * grid.cell;
            let py = grid.y0 + (cj as f64 + rng.next_f64()) * grid.cell;
            let inside = px >= bx0 && px <= bx1 && py >= by0 && py <= by1;
            let m = if inside {
                geom.material_at(px, py)
            } else {
                None
            };
            match m {
                Some(m) if !grid.near(&x, &y, px, py) => {
                    grid.insert(x.len() as u32, px, py);
                    x.push(px);
                    y.push(py);
                    on_face.push(false);
                    material.push(m);
                }
                _ => {
                    failures[cu] += 1;
                    if failures[cu] < CELL_ATTEMPTS {
                        next_open.push(c);
                    }
                }
            }
        }
        std::mem::swap(&mut open, &mut next_open);
    }

    // Morton order of the positions (ties by placement order): neighbours near in memory.
    let keys: Vec<u64> = (0..x.len()).map(|i| morton(bbox, x[i], y[i])).collect();
    let mut order: Vec<u32> = (0..x.len() as u32).collect();
    order.sort_by_key(|&i| (keys[i as usize], i));
    let pick_f = |v: &[f64]| order.iter().map(|&i| v[i as usize]).collect::<Vec<f64>>();
    Ok(Nodes {
        x: pick_f(&x),
        y: pick_f(&y),
        on_face: order.iter().map(|&i| on_face[i as usize]).collect(),
        material: order.iter().map(|&i| material[i as usize]).collect(),
        d_m,
        min_distance_m: r_min,
        solid_area_m2,
        target_count,
    })
}

/// Bonds of the irregular lattice (structure of arrays), sorted along a Morton curve of their
/// midpoints (ties by `a`, then `b`), with `a < b`.
#[derive(Clone, Debug, PartialEq)]
pub struct Bonds {
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    pub length_m: Vec<f64>,
    /// Length of the Voronoi facet between the two nodes (the dual edge; m).
    pub facet_m: Vec<f64>,
    /// Per node: its Voronoi cell's area within the kept triangles (m²), the half-diamonds
    /// ¼ l f of every edge it has, bonds and edges cut by a cut-out alike.
    pub node_area_m2: Vec<f64>,
    /// Kept triangles, three node indices each, counter-clockwise.
    pub triangles: Vec<u32>,
    /// Facets whose signed length came out negative (a pair of triangles that is not locally
    /// Delaunay after rounding); stored as their absolute.
    pub negative_facets: usize,
}

impl Bonds {
    pub fn len(&self) -> usize {
        self.a.len()
    }
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
}

/// The bonds of `nodes`: the Delaunay triangulation of all the nodes, restricted to the triangles
/// whose centroid lies in the solid (in a solid region, in no cut-out); its edges that cross no
/// cut-out are the bonds.
///
/// A face of a cut-out is a polygon of its nodes, and the bonds along it are kept: a rectangle's
/// interior is tested shrunk by 1e-9 D (a bond on its face touches it, `Shape::crosses` would cut
/// it), a circle's against the circle inscribed in its nodes' polygon (radius r cos(π/n), less
/// 1e-9 D; a chord between neighbouring face nodes passes through the sliver between the polygon
/// and the circle). Line notches, annuli and polygons are tested with `Shape::crosses` as they
/// are.
///
/// The facet of an edge with two kept triangles is the distance between their circumcentres
/// along the edge's normal, of one with a single kept triangle (on a face) the distance from the
/// circumcentre to the edge's midpoint along the normal: signed, it is ≥ 0 for a Delaunay pair, so
/// that Σ ½ l f over the edges is the kept triangles' area exactly. A triangle whose circumcentre
/// lies outside the solid (an obtuse angle opposite a face) takes the point of the triangle
/// nearest to it instead, for a face triangle its face edge's midpoint: the Voronoi diagram
/// clipped at the face, the sum still exact. A facet that still comes out negative (rounding on
/// co-circular nodes, a pair not locally Delaunay) is counted in `negative_facets` and stored as
/// its absolute value.
pub fn triangulate(nodes: &Nodes, geom: &Geometry) -> Result<Bonds, IrregularError> {
    let n = nodes.len();
    if nodes.y.len() != n || nodes.on_face.len() != n || nodes.material.len() != n {
        return Err(IrregularError::Triangulation {
            cause: "the node arrays have different lengths".into(),
        });
    }
    if n < 3 {
        return Err(IrregularError::Triangulation {
            cause: format!("{n} nodes, a triangle needs three"),
        });
    }
    if n > u32::MAX as usize - 1 {
        return Err(IrregularError::Triangulation {
            cause: format!("{n} nodes, more than a u32 index holds"),
        });
    }
    if let Some(i) = (0..n).find(|&i| !(nodes.x[i].is_finite() && nodes.y[i].is_finite())) {
        return Err(IrregularError::Triangulation {
            cause: format!("node {i} is not at a finite position"),
        });
    }
    let d_m = nodes.d_m;
    let tol = 1e-9 * d_m;
    let points: Vec<delaunator::Point> = (0..n)
        .map(|i| delaunator::Point {
            x: nodes.x[i],
            y: nodes.y[i],
        })
        .collect();
    let tri = delaunator::triangulate(&points);
    if tri.triangles.is_empty() {
        return Err(IrregularError::Triangulation {
            cause: format!("all {n} nodes lie on one line"),
        });
    }
    let nt = tri.triangles.len() / 3;
    let (xs, ys) = (&nodes.x, &nodes.y);
    let mut kept = vec![false; nt];
    let mut centre = vec![[0.0f64; 2]; nt];
    // +1 where a triangle runs counter-clockwise with y up, −1 where clockwise (delaunator's
    // "counter-clockwise" is with y down).
    let mut turn = vec![0.0f64; nt];
    for t in 0..nt {
        let [i, j, k] = [
            tri.triangles[3 * t],
            tri.triangles[3 * t + 1],
            tri.triangles[3 * t + 2],
        ];
        let twice_area = (xs[j] - xs[i]) * (ys[k] - ys[i]) - (ys[j] - ys[i]) * (xs[k] - xs[i]);
        // A sliver of (nearly) collinear nodes has no circumcentre worth the name.
        if twice_area.abs() <= 1e-10 * d_m * d_m {
            continue;
        }
        turn[t] = twice_area.signum();
        let cx = (xs[i] + xs[j] + xs[k]) / 3.0;
        let cy = (ys[i] + ys[j] + ys[k]) / 3.0;
        if geom.material_at(cx, cy).is_some() {
            kept[t] = true;
            centre[t] = circumcentre([xs[i], ys[i]], [xs[j], ys[j]], [xs[k], ys[k]]);
        }
    }
    if !kept.iter().any(|&k| k) {
        return Err(IrregularError::Triangulation {
            cause: "no triangle of the nodes lies in the solid".into(),
        });
    }
    // The Voronoi diagram clipped at the faces: a triangle whose circumcentre lies outside the
    // solid (an obtuse angle opposite a face, or a neighbour of such a triangle) takes the point of
    // the triangle nearest to it instead, for a face triangle the face edge's midpoint. The face
    // edge's facet is then zero, as the clipped diagram has it (the opposite node's cell reaches
    // the face between the edge's two nodes), the other facets end at the face instead of running
    // to a circumcentre that may lie many D outside, and Σ ½ l f stays the triangles' area.
    let hull = node_box(nodes);
    for t in (0..nt).filter(|&t| kept[t]) {
        let c = centre[t];
        let inside_hull = c[0] >= hull[0] && c[0] <= hull[2] && c[1] >= hull[1] && c[1] <= hull[3];
        if inside_hull && geom.material_at(c[0], c[1]).is_some() {
            continue;
        }
        let v = [0, 1, 2].map(|k| {
            let i = tri.triangles[3 * t + k];
            [xs[i], ys[i]]
        });
        let mut best = (f64::INFINITY, c);
        for k in 0..3 {
            let p = closest_on_segment(c, v[k], v[(k + 1) % 3]);
            let dist = (p[0] - c[0]).hypot(p[1] - c[1]);
            if dist < best.0 {
                best = (dist, p);
            }
        }
        centre[t] = best.1;
    }
    let cuts = face_cuts(geom, d_m, tol);
    let mut a = Vec::new();
    let mut b = Vec::new();
    let mut length_m = Vec::new();
    let mut facet_m = Vec::new();
    let mut node_area_m2 = vec![0.0; n];
    let mut negative_facets = 0;
    for e in 0..3 * nt {
        let t = e / 3;
        if !kept[t] {
            continue;
        }
        let twin = tri.halfedges[e];
        let twin_kept = twin != delaunator::EMPTY && kept[twin / 3];
        // Each edge once: from the lower half-edge of a kept pair.
        if twin_kept && twin < e {
            continue;
        }
        let i = tri.triangles[e];
        let j = tri.triangles[delaunator::next_halfedge(e)];
        let p = [xs[i], ys[i]];
        let q = [xs[j], ys[j]];
        let l = (q[0] - p[0]).hypot(q[1] - p[1]);
        // The left normal of i → j points into a counter-clockwise t.
        let normal = [-turn[t] * (q[1] - p[1]) / l, turn[t] * (q[0] - p[0]) / l];
        let other = if twin_kept {
            centre[twin / 3]
        } else {
            [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]
        };
        let c = centre[t];
        let signed = (c[0] - other[0]) * normal[0] + (c[1] - other[1]) * normal[1];
        if signed < 0.0 {
            negative_facets += 1;
        }
        let facet = signed.abs();
        node_area_m2[i] += 0.25 * l * facet;
        node_area_m2[j] += 0.25 * l * facet;
        if cuts.iter().any(|s| s.crosses(p, q)) {
            continue;
        }
        a.push(i.min(j) as u32);
        b.push(i.max(j) as u32);
        length_m.push(l);
        facet_m.push(facet);
    }
    let bbox = node_box(nodes);
    let keys: Vec<u64> = (0..a.len())
        .map(|k| {
            let (i, j) = (a[k] as usize, b[k] as usize);
            morton(bbox, (xs[i] + xs[j]) / 2.0, (ys[i] + ys[j]) / 2.0)
        })
        .collect();
    let mut order: Vec<u32> = (0..a.len() as u32).collect();
    order.sort_by_key(|&k| (keys[k as usize], a[k as usize], b[k as usize]));
    let triangles = (0..nt)
        .filter(|&t| kept[t])
        .flat_map(|t| {
            let [i, j, k] = [3 * t, 3 * t + 1, 3 * t + 2].map(|v| tri.triangles[v] as u32);
            if turn[t] > 0.0 {
                [i, j, k]
            } else {
                [i, k, j]
            }
        })
        .collect();
    Ok(Bonds {
        a: order.iter().map(|&k| a[k as usize]).collect(),
        b: order.iter().map(|&k| b[k as usize]).collect(),
        length_m: order.iter().map(|&k| length_m[k as usize]).collect(),
        facet_m: order.iter().map(|&k| facet_m[k as usize]).collect(),
        node_area_m2,
        triangles,
        negative_facets,
    })
}

/// The sums the DLSM's micro–macro relations take for an irregular lattice: Σ l² over the bonds
/// per unit area, globally and per node (each bond's l² split half and half between its ends, over
/// the node's Voronoi cell). Dimensionless; a regular triangular lattice gives 2√3 at every
/// interior node (three bonds of length D per cell of area (√3/2) D²).
#[derive(Clone, Debug, PartialEq)]
pub struct GeometricCoefficient {
    /// Σ l² over the bonds (m²).
    pub sum_l2_m2: f64,
    /// Σ of the nodes' cell areas (m²).
    pub area_m2: f64,
    /// sum_l2_m2 / area_m2.
    pub global: f64,
    /// Per node: Σ over its bonds of ½ l², over its cell area (0 for a node without one).
    pub per_node: Vec<f64>,
}

pub fn geometric_coefficient(nodes: &Nodes, bonds: &Bonds) -> GeometricCoefficient {
    let n = nodes.len();
    let mut half_l2 = vec![0.0; n];
    let mut sum_l2_m2 = 0.0;
    for k in 0..bonds.len() {
        let l2 = bonds.length_m[k] * bonds.length_m[k];
        sum_l2_m2 += l2;
        half_l2[bonds.a[k] as usize] += 0.5 * l2;
        half_l2[bonds.b[k] as usize] += 0.5 * l2;
    }
    let area_m2: f64 = bonds.node_area_m2.iter().sum();
    let per_node = (0..n)
        .map(|i| {
            let area = bonds.node_area_m2.get(i).copied().unwrap_or(0.0);
            if area > 0.0 {
                half_l2[i] / area
            } else {
                0.0
            }
        })
        .collect();
    GeometricCoefficient {
        sum_l2_m2,
        area_m2,
        global: if area_m2 > 0.0 {
            sum_l2_m2 / area_m2
        } else {
            0.0
        },
        per_node,
    }
}

/// A uniform grid over the box with per-cell linked lists of node indices (`head`, `next`), cells
/// of side (minimum distance)/√2 so that a cell holds about one node.
struct Grid {
    x0: f64,
    y0: f64,
    cell: f64,
    ncx: usize,
    ncy: usize,
    r2: f64,
    /// Cells each way a node within the minimum distance may be.
    reach: usize,
    head: Vec<u32>,
    next: Vec<u32>,
}

impl Grid {
    fn new(bbox: [f64; 4], r_min: f64) -> Grid {
        let cell = r_min / 2f64.sqrt();
        let ncx = (((bbox[2] - bbox[0]) / cell).ceil() as usize).max(1);
        let ncy = (((bbox[3] - bbox[1]) / cell).ceil() as usize).max(1);
        Grid {
            x0: bbox[0],
            y0: bbox[1],
            cell,
            ncx,
            ncy,
            r2: r_min * r_min,
            reach: (r_min / cell).ceil() as usize,
            head: vec![EMPTY; ncx * ncy],
            next: Vec::new(),
        }
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let ci = ((x - self.x0) / self.cell).floor().max(0.0) as usize;
        let cj = ((y - self.y0) / self.cell).floor().max(0.0) as usize;
        (ci.min(self.ncx - 1), cj.min(self.ncy - 1))
    }

    fn insert(&mut self, node: u32, x: f64, y: f64) {
        let (ci, cj) = self.cell_of(x, y);
        let c = cj * self.ncx + ci;
        if self.next.len() <= node as usize {
            self.next.resize(node as usize + 1, EMPTY);
        }
        self.next[node as usize] = self.head[c];
        self.head[c] = node;
    }

    /// Is a node closer than the minimum distance to (x, y)?
    fn near(&self, xs: &[f64], ys: &[f64], x: f64, y: f64) -> bool {
        let (ci, cj) = self.cell_of(x, y);
        let (i0, i1) = (
            ci.saturating_sub(self.reach),
            (ci + self.reach).min(self.ncx - 1),
        );
        let (j0, j1) = (
            cj.saturating_sub(self.reach),
            (cj + self.reach).min(self.ncy - 1),
        );
        for cj in j0..=j1 {
            for ci in i0..=i1 {
                let mut k = self.head[cj * self.ncx + ci];
                while k != EMPTY {
                    let (dx, dy) = (xs[k as usize] - x, ys[k as usize] - y);
                    if dx * dx + dy * dy < self.r2 {
                        return true;
                    }
                    k = self.next[k as usize];
                }
            }
        }
        false
    }
}

/// Segments a circle of radius r is sampled with: the count nearest 2πr/D, at least three.
fn circle_segments(r: f64, d_m: f64) -> usize {
    ((2.0 * PI * r / d_m).round() as usize).max(3)
}

/// Points from p to q (p included, q not) at the spacing nearest D that divides the segment.
fn push_edge(p: [f64; 2], q: [f64; 2], d_m: f64, out: &mut Vec<[f64; 2]>) {
    let len = (q[0] - p[0]).hypot(q[1] - p[1]);
    let n = ((len / d_m).round() as usize).max(1);
    for k in 0..n {
        let t = k as f64 / n as f64;
        out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
    }
}

fn push_circle(cx: f64, cy: f64, r: f64, d_m: f64, out: &mut Vec<[f64; 2]>) {
    let n = circle_segments(r, d_m);
    for k in 0..n {
        let theta = 2.0 * PI * k as f64 / n as f64;
        out.push([cx + r * libm::cos(theta), cy + r * libm::sin(theta)]);
    }
}

/// A shape's face points in the order they are offered for keeping (see `place_nodes_limited`).
fn outline(
    shape: &Shape,
    cut: bool,
    bbox: [f64; 4],
    d_m: f64,
    r_min: f64,
    out: &mut Vec<[f64; 2]>,
) {
    match shape {
        &Shape::Rect { x0, y0, x1, y1 } => {
            let (w, h) = (x1 - x0, y1 - y0);
            if cut && w.min(h) < r_min {
                thin_cut_outline([x0, y0, x1, y1], bbox, d_m, r_min, out);
            } else {
                let c = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
                for k in 0..4 {
                    push_edge(c[k], c[(k + 1) % 4], d_m, out);
                }
            }
        }
        &Shape::Circle { cx, cy, r } => push_circle(cx, cy, r, d_m, out),
        &Shape::Annulus {
            cx,
            cy,
            r_in,
            r_out,
        } => {
            push_circle(cx, cy, r_out, d_m, out);
            push_circle(cx, cy, r_in, d_m, out);
        }
        Shape::Polygon { points } => {
            let n = points.len();
            for k in 0..n {
                push_edge(points[k], points[(k + 1) % n], d_m, out);
            }
        }
    }
}

/// A rectangle's corners and a polygon's vertices (not those of a notch thinner than the minimum
/// distance, whose nodes stand beside it).
fn corners(shape: &Shape, cut: bool, r_min: f64, out: &mut Vec<[f64; 2]>) {
    match shape {
        &Shape::Rect { x0, y0, x1, y1 } if !(cut && (x1 - x0).min(y1 - y0) < r_min) => {
            out.extend([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
        }
        Shape::Polygon { points } => out.extend(points.iter().copied()),
        _ => {}
    }
}

/// A notch thinner than the minimum distance: nodes on both flanks, half the minimum distance from
/// its centre line, and one beyond each end (see `place_nodes_limited`). The small factor keeps the
/// designed distances of exactly the minimum from being refused by rounding.
fn thin_cut_outline(rect: [f64; 4], bbox: [f64; 4], d_m: f64, r_min: f64, out: &mut Vec<[f64; 2]>) {
    let [x0, y0, x1, y1] = rect;
    let half = 0.5 * r_min * (1.0 + 1e-9);
    let beyond = (r_min * r_min - 0.25 * r_min * r_min).sqrt() * (1.0 + 1e-9);
    // Along the notch's long axis (u) and across it (v); `to_xy` maps back.
    let vertical = (x1 - x0) <= (y1 - y0);
    let (u0, u1, v, box_u0, box_u1) = if vertical {
        (y0, y1, 0.5 * (x0 + x1), bbox[1], bbox[3])
    } else {
        (x0, x1, 0.5 * (y0 + y1), bbox[0], bbox[2])
    };
    let to_xy = |u: f64, v: f64| if vertical { [v, u] } else { [u, v] };
    let (ua, ub) = (u0.max(box_u0), u1.min(box_u1));
    if ua > ub {
        return;
    }
    let n = (((ub - ua) / d_m).round() as usize).max(1);
    for k in 0..=n {
        let u = ua + (ub - ua) * k as f64 / n as f64;
        out.push(to_xy(u, v - half));
        out.push(to_xy(u, v + half));
    }
    out.push(to_xy(ub + beyond, v));
    out.push(to_xy(ua - beyond, v));
}

/// Signed distance to a shape's boundary: negative inside, positive outside (m). A zero-width
/// rectangle is a segment: zero on it, positive elsewhere.
fn signed_distance(shape: &Shape, x: f64, y: f64) -> f64 {
    match shape {
        &Shape::Rect { x0, y0, x1, y1 } => {
            let dx = (x0 - x).max(x - x1);
            let dy = (y0 - y).max(y - y1);
            if dx <= 0.0 && dy <= 0.0 {
                dx.max(dy)
            } else {
                dx.max(0.0).hypot(dy.max(0.0))
            }
        }
        &Shape::Circle { cx, cy, r } => (x - cx).hypot(y - cy) - r,
        &Shape::Annulus {
            cx,
            cy,
            r_in,
            r_out,
        } => {
            let d = (x - cx).hypot(y - cy);
            (r_in - d).max(d - r_out)
        }
        Shape::Polygon { points } => {
            let n = points.len();
            let dmin = (0..n)
                .map(|k| point_segment_distance([x, y], points[k], points[(k + 1) % n]))
                .fold(f64::INFINITY, f64::min);
            if shape.contains(x, y) {
                -dmin
            } else {
                dmin
            }
        }
    }
}

fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let c = closest_on_segment(p, a, b);
    (p[0] - c[0]).hypot(p[1] - c[1])
}

fn closest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * dx, a[1] + t * dy]
}

fn is_segment(shape: &Shape) -> bool {
    matches!(shape, &Shape::Rect { x0, y0, x1, y1 } if x1 - x0 == 0.0 || y1 - y0 == 0.0)
}

/// Material of a face node: on the closure of a solid (the last one wins, as in
/// `Geometry::material_at`), inside the box, in no cut-out's interior and on no line cut (every
/// bond of a node on a line cut would touch it and be cut). Within `tol`.
fn face_material(geom: &Geometry, bbox: [f64; 4], tol: f64, x: f64, y: f64) -> Option<u8> {
    if x < bbox[0] - tol || x > bbox[2] + tol || y < bbox[1] - tol || y > bbox[3] + tol {
        return None;
    }
    let mut mat = None;
    for r in &geom.regions {
        let sd = signed_distance(&r.shape, x, y);
        if r.cut {
            let blocks = if is_segment(&r.shape) {
                sd <= tol
            } else {
                sd < -tol
            };
            if blocks {
                return None;
            }
        } else if sd <= tol {
            mat = Some(r.material);
        }
    }
    mat
}

/// The cut-outs as the bond test takes them, each face a polygon of its nodes (see `triangulate`).
fn face_cuts(geom: &Geometry, d_m: f64, tol: f64) -> Vec<Shape> {
    geom.regions
        .iter()
        .filter(|r| r.cut)
        .map(|r| match r.shape {
            Shape::Rect { x0, y0, x1, y1 } if !is_segment(&r.shape) => {
                let (sx, sy) = (tol.min(0.25 * (x1 - x0)), tol.min(0.25 * (y1 - y0)));
                Shape::Rect {
                    x0: x0 + sx,
                    y0: y0 + sy,
                    x1: x1 - sx,
                    y1: y1 - sy,
                }
            }
            Shape::Circle { cx, cy, r } => Shape::Circle {
                cx,
                cy,
                r: r * libm::cos(PI / circle_segments(r, d_m) as f64) - tol,
            },
            ref s => s.clone(),
        })
        .collect()
}

/// The solids' bounding box within `bbox`, `None` without a solid.
fn solid_extent(geom: &Geometry, bbox: [f64; 4]) -> Option<[f64; 4]> {
    let mut ext: Option<[f64; 4]> = None;
    for r in geom.regions.iter().filter(|r| !r.cut) {
        let s = match &r.shape {
            &Shape::Rect { x0, y0, x1, y1 } => [x0, y0, x1, y1],
            &Shape::Circle { cx, cy, r } => [cx - r, cy - r, cx + r, cy + r],
            &Shape::Annulus { cx, cy, r_out, .. } => {
                [cx - r_out, cy - r_out, cx + r_out, cy + r_out]
            }
            Shape::Polygon { points } => points.iter().fold(
                [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ],
                |e, p| {
                    [
                        e[0].min(p[0]),
                        e[1].min(p[1]),
                        e[2].max(p[0]),
                        e[3].max(p[1]),
                    ]
                },
            ),
        };
        let s = [
            s[0].max(bbox[0]),
            s[1].max(bbox[1]),
            s[2].min(bbox[2]),
            s[3].min(bbox[3]),
        ];
        if s[2] < s[0] || s[3] < s[1] {
            continue;
        }
        ext = Some(match ext {
            None => s,
            Some(e) => [
                e[0].min(s[0]),
                e[1].min(s[1]),
                e[2].max(s[2]),
                e[3].max(s[3]),
            ],
        });
    }
    ext
}

/// The solid's area in the box by the midpoint rule on a grid of D/4 (coarser where that would
/// take over 16 million samples): exact for rectangles on the grid, within a fraction of a percent
/// for the circles of the scenarios.
fn solid_area(geom: &Geometry, bbox: [f64; 4], d_m: f64) -> f64 {
    let (w, h) = (bbox[2] - bbox[0], bbox[3] - bbox[1]);
    let step = (0.25 * d_m).max((w * h / 16e6).sqrt());
    let nx = ((w / step).ceil() as usize).max(1);
    let ny = ((h / step).ceil() as usize).max(1);
    let (sx, sy) = (w / nx as f64, h / ny as f64);
    let mut count = 0usize;
    for j in 0..ny {
        let y = bbox[1] + (j as f64 + 0.5) * sy;
        for i in 0..nx {
            if geom
                .material_at(bbox[0] + (i as f64 + 0.5) * sx, y)
                .is_some()
            {
                count += 1;
            }
        }
    }
    count as f64 * sx * sy
}

fn node_box(nodes: &Nodes) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for i in 0..nodes.len() {
        b = [
            b[0].min(nodes.x[i]),
            b[1].min(nodes.y[i]),
            b[2].max(nodes.x[i]),
            b[3].max(nodes.y[i]),
        ];
    }
    b
}

/// Morton (Z-order) key of a point, 21 bits per axis over the box.
fn morton(bbox: [f64; 4], x: f64, y: f64) -> u64 {
    let scale = (1u64 << 21) as f64 - 1.0;
    let q = |v: f64, lo: f64, hi: f64| {
        let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.0 };
        (t.clamp(0.0, 1.0) * scale) as u64
    };
    spread(q(x, bbox[0], bbox[2])) | (spread(q(y, bbox[1], bbox[3])) << 1)
}

/// The low 32 bits of v, one zero bit between each.
fn spread(v: u64) -> u64 {
    let mut v = v & 0xffff_ffff;
    v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
    v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
    v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    v = (v | (v << 2)) & 0x3333_3333_3333_3333;
    (v | (v << 1)) & 0x5555_5555_5555_5555
}

/// Circumcentre of a triangle of positive area, computed from its first vertex for precision.
fn circumcentre(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> [f64; 2] {
    let (bx, by) = (b[0] - a[0], b[1] - a[1]);
    let (cx, cy) = (c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    [
        a[0] + (cy * b2 - by * c2) / d,
        a[1] + (bx * c2 - cx * b2) / d,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Region;

    const MM: f64 = 1e-3;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Shape {
        Shape::Rect { x0, y0, x1, y1 }
    }

    /// A block of w × h mm from the origin.
    fn block(w_mm: f64, h_mm: f64) -> (Geometry, [f64; 4]) {
        let (w, h) = (w_mm * MM, h_mm * MM);
        (
            Geometry {
                regions: vec![Region::solid(rect(0.0, 0.0, w, h), 0)],
            },
            [0.0, 0.0, w, h],
        )
    }

    /// The 200 × 100 mm beam with a 40 mm line notch from the bottom at mid-span, cut as
    /// `scenario::beam` cuts it (from D below the bottom face up to the tip).
    fn notched_beam(d: f64) -> (Geometry, [f64; 4], Shape) {
        let (mut geom, bbox) = block(200.0, 100.0);
        let notch = rect(0.1, -d, 0.1, 0.04);
        geom.regions.push(Region::cut(notch.clone()));
        (geom, bbox, notch)
    }

    /// A ring: solid circle of radius `r_out`, opening of radius `r_in`, centred in its box.
    fn ring(r_in: f64, r_out: f64) -> (Geometry, [f64; 4]) {
        let (cx, cy) = (r_out, r_out);
        (
            Geometry {
                regions: vec![
                    Region::solid(Shape::Circle { cx, cy, r: r_out }, 0),
                    Region::cut(Shape::Circle { cx, cy, r: r_in }),
                ],
            },
            [0.0, 0.0, 2.0 * r_out, 2.0 * r_out],
        )
    }

    fn lattice(geom: &Geometry, bbox: [f64; 4], d: f64, seed: u64) -> (Nodes, Bonds) {
        let nodes = place_nodes(geom, bbox, d, 0.8, seed).expect("nodes");
        let bonds = triangulate(&nodes, geom).expect("bonds");
        (nodes, bonds)
    }

    #[test]
    fn nodes_keep_the_minimum_distance() {
        let d = 5.0 * MM;
        let (mut geom, bbox, _) = notched_beam(d);
        geom.regions.push(Region::cut(Shape::Circle {
            cx: 0.05,
            cy: 0.05,
            r: 0.02,
        }));
        for ratio in [0.5, 0.8, 0.95] {
            let nodes = place_nodes(&geom, bbox, d, ratio, 7).expect("nodes");
            let r2 = nodes.min_distance_m * nodes.min_distance_m;
            let mut closest = f64::INFINITY;
            for i in 0..nodes.len() {
                for j in i + 1..nodes.len() {
                    let (dx, dy) = (nodes.x[i] - nodes.x[j], nodes.y[i] - nodes.y[j]);
                    closest = closest.min(dx * dx + dy * dy);
                }
            }
            assert!(
                closest >= r2,
                "ratio {ratio}: closest pair {:.6} D apart, minimum {ratio}",
                closest.sqrt() / d
            );
            assert!(
                nodes.len() > 300,
                "ratio {ratio}: only {} nodes",
                nodes.len()
            );
        }
    }

    #[test]
    fn node_density_is_the_regular_lattices_within_ten_percent() {
        let d = 5.0 * MM;
        let (geom, bbox) = block(200.0, 100.0);
        let nodes = place_nodes(&geom, bbox, d, 0.8, 1).expect("nodes");
        let ratio = nodes.density_ratio();
        assert!(
            (ratio - 1.0).abs() < 0.10,
            "{} nodes against the regular lattice's {:.1} over {:.6} m²: ratio {ratio:.4}",
            nodes.len(),
            regular_density(d) * nodes.solid_area_m2,
            nodes.solid_area_m2
        );
        // The area is sampled exactly for a block on the grid.
        assert!((nodes.solid_area_m2 - 0.02).abs() < 1e-12);
        // Below the jamming ratio the target is reached exactly.
        let dense = place_nodes(&geom, bbox, d, 0.6, 1).expect("nodes");
        assert_eq!(dense.len(), dense.target_count);
    }

    #[test]
    fn nodes_on_a_circular_opening_lie_on_its_circle() {
        let d = 5.0 * MM;
        let (r_in, r_out) = (0.1, 0.15);
        let (geom, bbox) = ring(r_in, r_out);
        let nodes = place_nodes(&geom, bbox, d, 0.8, 3).expect("nodes");
        let mut on_opening = 0;
        for i in 0..nodes.len() {
            let r = (nodes.x[i] - r_out).hypot(nodes.y[i] - r_out);
            if nodes.on_face[i] && (r - r_in).abs() < 0.5 * d {
                on_opening += 1;
                assert!((r - r_in).abs() < 1e-12 * r_in, "face node at r = {r}");
            }
            assert!(
                r >= r_in * (1.0 - 1e-12),
                "node inside the opening at r = {r}"
            );
        }
        let expected = 2.0 * PI * r_in / d;
        assert!(
            (on_opening as f64 / expected - 1.0).abs() < 0.10,
            "{on_opening} nodes on the opening, 2πR/D = {expected:.1}"
        );
    }

    #[test]
    fn no_bond_crosses_a_line_notch_and_bonds_line_its_flanks_and_tip() {
        let d = 5.0 * MM;
        let (geom, bbox, notch) = notched_beam(d);
        let (nodes, bonds) = lattice(&geom, bbox, d, 11);
        let (xn, tip) = (0.1, 0.04);
        let (mut left, mut right, mut over_tip) = (0, 0, 0);
        for k in 0..bonds.len() {
            let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
            let (p, q) = ([nodes.x[i], nodes.y[i]], [nodes.x[j], nodes.y[j]]);
            assert!(!notch.crosses(p, q), "bond {p:?}–{q:?} crosses the notch");
            let beside = |side: f64| {
                [p, q].iter().all(|e| {
                    let off = side * (e[0] - xn);
                    off > 0.0 && off < 0.5 * d && e[1] <= tip + 1e-12
                })
            };
            left += beside(-1.0) as usize;
            right += beside(1.0) as usize;
            // Bonds across the notch's line just above its tip: the ligament starts at it.
            // (An end on the line counts: the node beyond the tip stands on it.)
            if (p[0] - xn) * (q[0] - xn) <= 0.0 && p[0] != q[0] {
                let t = (xn - p[0]) / (q[0] - p[0]);
                let y_cross = p[1] + t * (q[1] - p[1]);
                assert!(
                    y_cross > tip,
                    "a bond crosses the notch line at y = {y_cross}"
                );
                if y_cross < tip + d {
                    over_tip += 1;
                }
            }
        }
        // 40 mm of flank at D = 5 mm: eight bonds along each.
        assert!(
            left >= 8 && right >= 8,
            "flank bonds: {left} left, {right} right"
        );
        assert!(
            over_tip >= 1,
            "no bond across the notch line within D above its tip"
        );
        let tip_node = (0..nodes.len())
            .find(|&i| (nodes.x[i] - xn).abs() < 1e-12 && (nodes.y[i] - tip).abs() < d)
            .expect("a node on the notch line beyond its tip");
        let tip_bonds = (0..bonds.len())
            .filter(|&k| bonds.a[k] as usize == tip_node || bonds.b[k] as usize == tip_node)
            .count();
        assert!(tip_bonds >= 3, "the tip node has {tip_bonds} bonds");
    }

    #[test]
    fn no_bond_or_triangle_lies_in_a_circular_opening() {
        let d = 5.0 * MM;
        let (r_in, r_out) = (0.1, 0.15);
        let (geom, bbox) = ring(r_in, r_out);
        let (nodes, bonds) = lattice(&geom, bbox, d, 5);
        let c = [r_out, r_out];
        let inscribed = r_in * (PI / circle_segments(r_in, d) as f64).cos();
        let on_opening = |i: usize| {
            nodes.on_face[i] && ((nodes.x[i] - c[0]).hypot(nodes.y[i] - c[1]) - r_in).abs() < 1e-9
        };
        let mut chords = 0;
        for k in 0..bonds.len() {
            let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
            let (p, q) = ([nodes.x[i], nodes.y[i]], [nodes.x[j], nodes.y[j]]);
            let dist = point_segment_distance(c, p, q);
            assert!(
                dist > inscribed - 1e-9,
                "bond {p:?}–{q:?} passes {dist} from the centre, inside the face polygon"
            );
            chords += (on_opening(i) && on_opening(j)) as usize;
        }
        // The opening's face is a closed polygon of bonds, one chord per face node.
        let face_nodes = (0..nodes.len()).filter(|&i| on_opening(i)).count();
        assert_eq!(chords, face_nodes, "chords along the opening's face");
        for t in bonds.triangles.chunks(3) {
            let (cx, cy) = (
                t.iter().map(|&v| nodes.x[v as usize]).sum::<f64>() / 3.0,
                t.iter().map(|&v| nodes.y[v as usize]).sum::<f64>() / 3.0,
            );
            let r = (cx - c[0]).hypot(cy - c[1]);
            assert!(r > r_in && r < r_out, "kept triangle centred at r = {r}");
        }
    }

    /// Σ ½ l f over the bonds against the solid's area.
    fn facet_area(bonds: &Bonds) -> f64 {
        (0..bonds.len())
            .map(|k| 0.5 * bonds.length_m[k] * bonds.facet_m[k])
            .sum()
    }

    #[test]
    fn voronoi_facets_tile_the_solid() {
        let d = 5.0 * MM;
        let (geom, bbox) = block(200.0, 100.0);
        let (_, bonds) = lattice(&geom, bbox, d, 2);
        let area = 0.02;
        let closure = facet_area(&bonds) / area;
        assert!(
            (closure - 1.0).abs() < 0.02,
            "block: Σ ½ l f = {closure:.6} × area ({} negative facets)",
            bonds.negative_facets
        );
        // The sum is the kept triangles' area, the block's exactly.
        assert!((closure - 1.0).abs() < 1e-9, "block: {closure}");
        // At 0.6 obtuse angles opposite the faces are common: clipped at the faces, the sum
        // stays the block's area.
        let nodes = place_nodes(&geom, bbox, d, 0.6, 2).expect("nodes");
        let bonds = triangulate(&nodes, &geom).expect("bonds");
        let closure = facet_area(&bonds) / area;
        assert_eq!(bonds.negative_facets, 0);
        assert!((closure - 1.0).abs() < 1e-9, "block at 0.6: {closure}");
        let (r_in, r_out) = (0.1, 0.15);
        let (geom, bbox) = ring(r_in, r_out);
        let (_, bonds) = lattice(&geom, bbox, d, 2);
        let area = PI * (r_out * r_out - r_in * r_in);
        let closure = facet_area(&bonds) / area;
        assert!(
            (closure - 1.0).abs() < 0.02,
            "ring: Σ ½ l f = {closure:.6} × area ({} negative facets)",
            bonds.negative_facets
        );
        let cells: f64 = bonds.node_area_m2.iter().sum();
        assert!(
            (cells / area - 1.0).abs() < 0.02,
            "ring cells: {}",
            cells / area
        );
    }

    #[test]
    fn regular_nodes_give_the_hexagonal_facet_and_coefficient() {
        // A patch of the regular triangular lattice: interior bonds D long, facets D/√3 (the
        // hexagonal cell's side), Σ l² per area 2√3.
        let d = 5.0 * MM;
        let h = d * 3f64.sqrt() / 2.0;
        let (cols, rows) = (20, 20);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for j in 0..rows {
            for i in 0..cols {
                x.push(i as f64 * d + if j % 2 == 1 { 0.5 * d } else { 0.0 });
                y.push(j as f64 * h);
            }
        }
        let n = x.len();
        let nodes = Nodes {
            x,
            y,
            on_face: vec![false; n],
            material: vec![0; n],
            d_m: d,
            min_distance_m: 0.8 * d,
            solid_area_m2: 0.0,
            target_count: n,
        };
        let geom = Geometry {
            regions: vec![Region::solid(
                rect(0.0, 0.0, (cols as f64 - 0.5) * d, (rows - 1) as f64 * h),
                0,
            )],
        };
        let bonds = triangulate(&nodes, &geom).expect("bonds");
        let inner = |i: usize| {
            let (ci, cj) = (i % cols, i / cols);
            ci >= 3 && ci < cols - 3 && cj >= 3 && cj < rows - 3
        };
        let mut checked = 0;
        for k in 0..bonds.len() {
            if inner(bonds.a[k] as usize) && inner(bonds.b[k] as usize) {
                assert!(
                    (bonds.length_m[k] - d).abs() < 1e-12,
                    "{}",
                    bonds.length_m[k]
                );
                assert!(
                    (bonds.facet_m[k] - d / 3f64.sqrt()).abs() < 1e-12,
                    "facet {} D",
                    bonds.facet_m[k] / d
                );
                checked += 1;
            }
        }
        assert!(checked > 500, "{checked} interior bonds");
        let coef = geometric_coefficient(&nodes, &bonds);
        for i in (0..n).filter(|&i| inner(i)) {
            assert!(
                (coef.per_node[i] - 2.0 * 3f64.sqrt()).abs() < 1e-9,
                "node {i}: {}",
                coef.per_node[i]
            );
        }
    }

    #[test]
    fn geometric_coefficient_sums_agree_per_node_and_globally() {
        let d = 5.0 * MM;
        let (geom, bbox, _) = notched_beam(d);
        let (nodes, bonds) = lattice(&geom, bbox, d, 4);
        let coef = geometric_coefficient(&nodes, &bonds);
        let from_nodes: f64 = (0..nodes.len())
            .map(|i| coef.per_node[i] * bonds.node_area_m2[i])
            .sum();
        assert!((from_nodes / coef.sum_l2_m2 - 1.0).abs() < 1e-12);
        assert!(
            (coef.area_m2 / 0.02 - 1.0).abs() < 0.02,
            "cells {}",
            coef.area_m2
        );
        // An irregular lattice at the regular density sits near the regular 2√3.
        assert!(
            (coef.global / (2.0 * 3f64.sqrt()) - 1.0).abs() < 0.25,
            "Σ l² / A = {}",
            coef.global
        );
    }

    #[test]
    fn scenario_geometries_give_every_node_bonds_and_close_the_area() {
        let d = 5.0 * MM;
        // The beam as `scenario::beam` builds it: bearing plates (solid circles) centred on the
        // bottom face, a few aggregates, the line notch cut last.
        let (mut beam, beam_box, notch) = notched_beam(d);
        beam.regions.pop();
        for x in [0.01, 0.19] {
            beam.regions.push(Region::solid(
                Shape::Circle {
                    cx: x,
                    cy: 0.0,
                    r: 1.5 * d,
                },
                2,
            ));
        }
        for (cx, cy) in [(0.05, 0.05), (0.15, 0.07), (0.11, 0.045)] {
            beam.regions
                .push(Region::solid(Shape::Circle { cx, cy, r: 1.6 * d }, 1));
        }
        beam.regions.push(Region::cut(notch));
        // The lining in rock: a rock block, the lining's annulus, the opening.
        let (cx, cy) = (0.3, 0.3);
        let rock = Geometry {
            regions: vec![
                Region::solid(rect(0.0, 0.0, 0.6, 0.6), 1),
                Region::solid(
                    Shape::Annulus {
                        cx,
                        cy,
                        r_in: 0.1,
                        r_out: 0.13,
                    },
                    0,
                ),
                Region::cut(Shape::Circle { cx, cy, r: 0.1 }),
            ],
        };
        let rock_box = [0.0, 0.0, 0.6, 0.6];
        let rock_area = 0.36 - PI * 0.01;
        for (name, geom, bbox, area) in [
            ("beam", &beam, beam_box, 0.02),
            ("lining in rock", &rock, rock_box, rock_area),
        ] {
            let (nodes, bonds) = lattice(geom, bbox, d, 9);
            let mut degree = vec![0usize; nodes.len()];
            for k in 0..bonds.len() {
                degree[bonds.a[k] as usize] += 1;
                degree[bonds.b[k] as usize] += 1;
            }
            let lonely = (0..nodes.len()).filter(|&i| degree[i] < 2).count();
            assert_eq!(
                lonely, 0,
                "{name}: {lonely} nodes with fewer than two bonds"
            );
            // No facet runs off to a far circumcentre (a node near a face made one 131 D long
            // before the diagram was clipped at the faces).
            let longest = bonds.facet_m.iter().fold(0.0f64, |m, &f| m.max(f));
            assert!(
                longest < 3.0 * d,
                "{name}: a facet {:.2} D long",
                longest / d
            );
            let cells: f64 = bonds.node_area_m2.iter().sum();
            assert!(
                (cells / area - 1.0).abs() < 0.02,
                "{name}: cells {:.5} × area",
                cells / area
            );
            // Materials follow the regions: the lining's and the aggregates' nodes are there.
            for m in [0u8, 1] {
                assert!(
                    nodes.material.contains(&m),
                    "{name}: no node of material {m}"
                );
            }
        }
    }

    #[test]
    fn same_seed_same_lattice_another_seed_another() {
        let d = 5.0 * MM;
        let (geom, bbox, _) = notched_beam(d);
        let (n1, b1) = lattice(&geom, bbox, d, 42);
        let (n2, b2) = lattice(&geom, bbox, d, 42);
        assert_eq!(n1, n2);
        assert_eq!(b1, b2);
        let (n3, b3) = lattice(&geom, bbox, d, 43);
        assert_ne!(n1.x, n3.x);
        assert_ne!(b1.a, b3.a);
        // Faces do not depend on the seed.
        let faces = |n: &Nodes| {
            (0..n.len())
                .filter(|&i| n.on_face[i])
                .map(|i| (n.x[i].to_bits(), n.y[i].to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(faces(&n1), faces(&n3));
    }

    #[test]
    fn bad_input_is_refused_naming_its_field() {
        let d = 5.0 * MM;
        let (geom, bbox) = block(200.0, 100.0);
        for ratio in [0.2, 1.0, 0.3, f64::NAN] {
            let e = place_nodes(&geom, bbox, d, ratio, 1).expect_err("refused");
            assert_eq!(e.field(), "lattice.min_distance_ratio");
            assert!(e.to_string().contains("(0.3, 0.95]"), "{e}");
        }
        assert!(place_nodes(&geom, bbox, d, 0.95, 1).is_ok());
        let (small, small_box) = block(2.0, 2.0);
        let e = place_nodes(&small, small_box, d, 0.8, 1).expect_err("refused");
        assert!(matches!(e, IrregularError::TooSmall { .. }), "{e:?}");
        assert!(
            e.to_string().contains("too small for three nodes across"),
            "{e}"
        );
        assert!(e.to_string().contains("2.000 × 2.000 mm"), "{e}");
        let e = place_nodes_limited(&geom, bbox, d, 0.8, 1, 100).expect_err("refused");
        assert!(
            matches!(e, IrregularError::TooManyNodes { limit: 100, .. }),
            "{e:?}"
        );
        let spec_error: SpecError = e.into();
        assert_eq!(spec_error.errors[0].field, "particle_size_mm");
        let e = place_nodes(&geom, bbox, 0.0, 0.8, 1).expect_err("refused");
        assert_eq!(e.field(), "particle_size_mm");
    }

    #[test]
    fn degenerate_nodes_are_an_error_not_a_panic() {
        let (geom, _) = block(200.0, 100.0);
        let line = |n: usize| Nodes {
            x: (0..n).map(|i| i as f64 * 0.005).collect(),
            y: vec![0.05; n],
            on_face: vec![false; n],
            material: vec![0; n],
            d_m: 0.005,
            min_distance_m: 0.004,
            solid_area_m2: 0.02,
            target_count: n,
        };
        for n in [0, 2, 10] {
            let e = triangulate(&line(n), &geom).expect_err("refused");
            assert_eq!(e.field(), "lattice");
            assert!(matches!(e, IrregularError::Triangulation { .. }), "{e}");
        }
        let mut nan = line(10);
        nan.y[3] = f64::NAN;
        assert!(triangulate(&nan, &geom).is_err());
        // Triangles outside the solid only.
        let mut outside = line(10);
        outside.y = (0..10).map(|i| 1.0 + (i % 2) as f64 * 0.004).collect();
        assert!(triangulate(&outside, &geom).is_err());
    }
}
