//! 2D shapes that make a specimen: solid regions with a material, and cut-outs (notches, the tunnel
//! void) that remove particles and every bond crossing them. Coordinates in metres.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Axis-aligned rectangle; a zero-width one is a line cut.
    Rect {
        x0: f64,
        y0: f64,
        x1: f64,
        y1: f64,
    },
    Circle {
        cx: f64,
        cy: f64,
        r: f64,
    },
    Annulus {
        cx: f64,
        cy: f64,
        r_in: f64,
        r_out: f64,
    },
    /// Simple polygon, vertices in order; one of two points is a line (a line cut along any
    /// direction, as a zero-width rectangle is one along x or y).
    Polygon {
        points: Vec<[f64; 2]>,
    },
}

impl Shape {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Rect { x0, y0, x1, y1 } => x >= *x0 && x <= *x1 && y >= *y0 && y <= *y1,
            Shape::Circle { cx, cy, r } => (x - cx).powi(2) + (y - cy).powi(2) <= r * r,
            Shape::Annulus {
                cx,
                cy,
                r_in,
                r_out,
            } => {
                let d2 = (x - cx).powi(2) + (y - cy).powi(2);
                d2 >= r_in * r_in && d2 <= r_out * r_out
            }
            Shape::Polygon { points } => point_in_polygon(points, x, y),
        }
    }

    /// Does the open segment a–b pass through the shape's interior (or touch a line cut)?
    pub fn crosses(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        match self {
            Shape::Rect { x0, y0, x1, y1 } => segment_hits_rect(a, b, *x0, *y0, *x1, *y1),
            Shape::Circle { cx, cy, r } => segment_circle_distance(a, b, *cx, *cy) < *r,
            Shape::Annulus { .. } => {
                // Cut-outs shaped as rings are not used by any scenario; fall back to the endpoints and
                // the midpoint.
                let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
                self.contains(a[0], a[1]) || self.contains(b[0], b[1]) || self.contains(m[0], m[1])
            }
            // A line: touching it is crossing it, as for a zero-width rectangle.
            Shape::Polygon { points } if points.len() == 2 => {
                segments_touch(a, b, points[0], points[1])
            }
            Shape::Polygon { points } => {
                if point_in_polygon(points, a[0], a[1]) || point_in_polygon(points, b[0], b[1]) {
                    return true;
                }
                let n = points.len();
                (0..n).any(|i| segments_intersect(a, b, points[i], points[(i + 1) % n]))
            }
        }
    }
}

/// A piece of the specimen: a solid of material `material`, or a cut-out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    pub shape: Shape,
    /// Index into the simulation's material list; ignored for cut-outs.
    pub material: u8,
    pub cut: bool,
}

impl Region {
    pub fn solid(shape: Shape, material: u8) -> Region {
        Region {
            shape,
            material,
            cut: false,
        }
    }
    pub fn cut(shape: Shape) -> Region {
        Region {
            shape,
            material: 0,
            cut: true,
        }
    }
}

/// The specimen: regions in order; a later solid region overrides an earlier one's material.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    pub regions: Vec<Region>,
}

impl Geometry {
    /// Material at a point, or `None` outside the specimen or inside a cut-out.
    pub fn material_at(&self, x: f64, y: f64) -> Option<u8> {
        let mut mat = None;
        for r in &self.regions {
            if r.cut {
                if r.shape.contains(x, y) {
                    return None;
                }
            } else if r.shape.contains(x, y) {
                mat = Some(r.material);
            }
        }
        mat
    }

    /// True when a bond from a to b would cross a cut-out.
    pub fn bond_cut(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        self.regions.iter().any(|r| r.cut && r.shape.crosses(a, b))
    }
}

fn point_in_polygon(points: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let n = points.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (xi, yi) = (points[i][0], points[i][1]);
        let (xj, yj) = (points[j][0], points[j][1]);
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn segments_intersect(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let d1 = cross(q1, q2, p1);
    let d2 = cross(q1, q2, p2);
    let d3 = cross(p1, p2, q1);
    let d4 = cross(p1, p2, q2);
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

/// Do the closed segments p1–p2 and q1–q2 meet (a touch counts; collinear ones where they
/// overlap)?
fn segments_touch(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let d1 = cross(q1, q2, p1);
    let d2 = cross(q1, q2, p2);
    let d3 = cross(p1, p2, q1);
    let d4 = cross(p1, p2, q2);
    if d1 == 0.0 && d2 == 0.0 {
        // On one line: do their extents along it overlap?
        let axis = if (q2[0] - q1[0]).abs() >= (q2[1] - q1[1]).abs() {
            0
        } else {
            1
        };
        let (plo, phi) = (p1[axis].min(p2[axis]), p1[axis].max(p2[axis]));
        let (qlo, qhi) = (q1[axis].min(q2[axis]), q1[axis].max(q2[axis]));
        return plo <= qhi && qlo <= phi;
    }
    d1 * d2 <= 0.0 && d3 * d4 <= 0.0
}

/// Liang–Barsky clipping of the segment against the closed rectangle; a touch of a degenerate
/// (zero-width) rectangle counts as a crossing so that a line notch cuts the bonds through it.
fn segment_hits_rect(a: [f64; 2], b: [f64; 2], x0: f64, y0: f64, x1: f64, y1: f64) -> bool {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (p, q) in [
        (-dx, a[0] - x0),
        (dx, x1 - a[0]),
        (-dy, a[1] - y0),
        (dy, y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    t1 > t0 || (x1 - x0) == 0.0 || (y1 - y0) == 0.0
}

fn segment_circle_distance(a: [f64; 2], b: [f64; 2], cx: f64, cy: f64) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((cx - a[0]) * dx + (cy - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let px = a[0] + t * dx - cx;
    let py = a[1] + t * dy - cy;
    (px * px + py * py).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_notch_cuts_crossing_segments_only() {
        let notch = Shape::Rect {
            x0: 0.5,
            y0: 0.0,
            x1: 0.5,
            y1: 1.0,
        };
        assert!(notch.crosses([0.0, 0.5], [1.0, 0.5]));
        assert!(!notch.crosses([0.0, 1.5], [1.0, 1.5]));
        assert!(!notch.crosses([0.6, 0.5], [1.0, 0.5]));
    }

    #[test]
    fn void_cuts_chords() {
        let c = Shape::Circle {
            cx: 0.0,
            cy: 0.0,
            r: 1.0,
        };
        assert!(c.crosses([-2.0, 0.0], [2.0, 0.0]));
        assert!(!c.crosses([-2.0, 1.5], [2.0, 1.5]));
    }
}
