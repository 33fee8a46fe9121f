//! Distances to the specimen's shapes, the faces' materials and cuts, and the Morton order.

use super::*;
use crate::geometry::{Geometry, Shape};
use std::f64::consts::PI;

/// Signed distance to a shape's boundary: negative inside, positive outside (m). A zero-width
/// rectangle is a segment: zero on it, positive elsewhere.
pub(super) fn signed_distance(shape: &Shape, x: f64, y: f64) -> f64 {
    match shape {
        &Shape::Rect { x0, y0, x1, y1 } => {
            let dx = (x0 - x).max(x - x1);
            let dy = (y0 - y).max(y - y1);
            if dx <= 0.0 && dy <= 0.0 {
                dx.max(dy)
            } else {
                libm::hypot(dx.max(0.0), dy.max(0.0))
            }
        }
        &Shape::Circle { cx, cy, r } => libm::hypot(x - cx, y - cy) - r,
        &Shape::Annulus {
            cx,
            cy,
            r_in,
            r_out,
        } => {
            let d = libm::hypot(x - cx, y - cy);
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

pub(super) fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let c = closest_on_segment(p, a, b);
    libm::hypot(p[0] - c[0], p[1] - c[1])
}

pub(super) fn closest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * dx, a[1] + t * dy]
}

/// A line: a zero-width rectangle, or a polygon of two points (a line along any direction).
pub(super) fn is_segment(shape: &Shape) -> bool {
    match shape {
        &Shape::Rect { x0, y0, x1, y1 } => x1 - x0 == 0.0 || y1 - y0 == 0.0,
        Shape::Polygon { points } => points.len() == 2,
        _ => false,
    }
}

/// Material of a face node: on the closure of a solid (the last one wins, as in
/// `Geometry::material_at`), inside the box, in no cut-out's interior and on no line cut (every
/// bond of a node on a line cut would touch it and be cut). Within `tol`.
pub(super) fn face_material(
    geom: &Geometry,
    bbox: [f64; 4],
    tol: f64,
    x: f64,
    y: f64,
) -> Option<u8> {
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
pub(super) fn face_cuts(geom: &Geometry, d_m: f64, tol: f64) -> Vec<Shape> {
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

pub(super) fn node_box(nodes: &Nodes) -> [f64; 4] {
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
pub(super) fn morton(bbox: [f64; 4], x: f64, y: f64) -> u64 {
    let scale = (1u64 << 21) as f64 - 1.0;
    let q = |v: f64, lo: f64, hi: f64| {
        let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.0 };
        (t.clamp(0.0, 1.0) * scale) as u64
    };
    spread(q(x, bbox[0], bbox[2])) | (spread(q(y, bbox[1], bbox[3])) << 1)
}

/// The low 32 bits of v, one zero bit between each.
pub(super) fn spread(v: u64) -> u64 {
    let mut v = v & 0xffff_ffff;
    v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
    v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
    v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    v = (v | (v << 2)) & 0x3333_3333_3333_3333;
    (v | (v << 1)) & 0x5555_5555_5555_5555
}

/// Segments a circle of radius r is sampled with: the count nearest 2πr/D, at least three.
pub(super) fn circle_segments(r: f64, d_m: f64) -> usize {
    ((2.0 * PI * r / d_m).round() as usize).max(3)
}
