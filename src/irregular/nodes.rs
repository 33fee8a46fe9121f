//! Node placement: face nodes on every outline, then interior nodes by random sequential
//! addition on a grid of cells.

use super::shapes::*;
use super::*;
use crate::geometry::{Geometry, Shape};
use crate::heterogeneity::Uniform;
use std::f64::consts::PI;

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

/// A uniform grid over the box with per-cell linked lists of node indices (`head`, `next`), cells
/// of side (minimum distance)/√2 so that a cell holds about one node.
pub(super) struct Grid {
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

/// Points from p to q (p included, q not) at the spacing nearest D that divides the segment.
pub(super) fn push_edge(p: [f64; 2], q: [f64; 2], d_m: f64, out: &mut Vec<[f64; 2]>) {
    let len = libm::hypot(q[0] - p[0], q[1] - p[1]);
    let n = ((len / d_m).round() as usize).max(1);
    for k in 0..n {
        let t = k as f64 / n as f64;
        out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
    }
}

pub(super) fn push_circle(cx: f64, cy: f64, r: f64, d_m: f64, out: &mut Vec<[f64; 2]>) {
    let n = circle_segments(r, d_m);
    for k in 0..n {
        let theta = 2.0 * PI * k as f64 / n as f64;
        out.push([cx + r * libm::cos(theta), cy + r * libm::sin(theta)]);
    }
}

/// A shape's face points in the order they are offered for keeping (see `place_nodes_limited`).
pub(super) fn outline(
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
        Shape::Polygon { points } if cut && points.len() == 2 => {
            thin_segment_outline(points[0], points[1], d_m, r_min, out);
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
pub(super) fn corners(shape: &Shape, cut: bool, r_min: f64, out: &mut Vec<[f64; 2]>) {
    match shape {
        &Shape::Rect { x0, y0, x1, y1 } if !(cut && (x1 - x0).min(y1 - y0) < r_min) => {
            out.extend([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
        }
        Shape::Polygon { points } if !(cut && points.len() == 2) => {
            out.extend(points.iter().copied())
        }
        _ => {}
    }
}

/// A line notch along any direction (a cut-out polygon of two points, from `a` to `b`): nodes on
/// both flanks, half the minimum distance from the line, and one beyond each end, as
/// `thin_cut_outline`'s; those outside the solid are dropped where face points are kept.
pub(super) fn thin_segment_outline(
    a: [f64; 2],
    b: [f64; 2],
    d_m: f64,
    r_min: f64,
    out: &mut Vec<[f64; 2]>,
) {
    let len = libm::hypot(b[0] - a[0], b[1] - a[1]);
    // NaN too: nothing to line.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(len > 0.0) {
        return;
    }
    let t = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
    let nrm = [-t[1], t[0]];
    let half = 0.5 * r_min * (1.0 + 1e-9);
    let beyond = (r_min * r_min - 0.25 * r_min * r_min).sqrt() * (1.0 + 1e-9);
    let at = |u: f64, v: f64| [a[0] + u * t[0] + v * nrm[0], a[1] + u * t[1] + v * nrm[1]];
    let n = ((len / d_m).round() as usize).max(1);
    for k in 0..=n {
        let u = len * k as f64 / n as f64;
        out.push(at(u, -half));
        out.push(at(u, half));
    }
    out.push(at(len + beyond, 0.0));
    out.push(at(-beyond, 0.0));
}

/// A notch thinner than the minimum distance: nodes on both flanks, half the minimum distance from
/// its centre line, and one beyond each end (see `place_nodes_limited`). The small factor keeps the
/// designed distances of exactly the minimum from being refused by rounding.
pub(super) fn thin_cut_outline(
    rect: [f64; 4],
    bbox: [f64; 4],
    d_m: f64,
    r_min: f64,
    out: &mut Vec<[f64; 2]>,
) {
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

/// The solids' bounding box within `bbox`, `None` without a solid.
pub(super) fn solid_extent(geom: &Geometry, bbox: [f64; 4]) -> Option<[f64; 4]> {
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
pub(super) fn solid_area(geom: &Geometry, bbox: [f64; 4], d_m: f64) -> f64 {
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
