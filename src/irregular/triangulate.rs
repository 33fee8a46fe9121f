//! Bonds from a Delaunay triangulation of the nodes restricted to the solid, each with its
//! Voronoi facet, and the geometric coefficient Σ l² per area.

use super::shapes::*;
use super::*;
use crate::geometry::Geometry;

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
            let dist = libm::hypot(p[0] - c[0], p[1] - c[1]);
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
        let l = libm::hypot(q[0] - p[0], q[1] - p[1]);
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

/// Circumcentre of a triangle of positive area, computed from its first vertex for precision.
pub(super) fn circumcentre(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> [f64; 2] {
    let (bx, by) = (b[0] - a[0], b[1] - a[1]);
    let (cx, cy) = (c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    [
        a[0] + (cy * b2 - by * c2) / d,
        a[1] + (bx * c2 - cx * b2) / d,
    ]
}
