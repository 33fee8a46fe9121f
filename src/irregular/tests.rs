use super::nodes::*;
use super::shapes::*;
use super::triangulate::*;
use super::*;
use crate::geometry::{Geometry, Region, Shape};
use std::f64::consts::PI;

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

/// A line notch along any direction is a cut-out polygon of two points: along x it gives the very
/// lattice of the zero-width rectangle (the same nodes, the same bonds: a bond through its tip is
/// cut as the rectangle cuts it), and turned by 30° no bond crosses it and its flanks are lined
/// with nodes.
#[test]
fn a_line_notch_along_any_direction_cuts_as_the_axis_aligned_one() {
    let d = 5.0 * MM;
    let (side, depth, mid) = (0.1, 0.015, 0.05);
    let with_notch = |notch: Shape| Geometry {
        regions: vec![
            Region::solid(rect(0.0, 0.0, side, side), 0),
            Region::cut(notch),
        ],
    };
    let bbox = [0.0, 0.0, side, side];
    let (rn, rb) = lattice(&with_notch(rect(-d, mid, depth, mid)), bbox, d, 3);
    let line = Shape::Polygon {
        points: vec![[-d, mid], [depth, mid]],
    };
    let (pn, pb) = lattice(&with_notch(line), bbox, d, 3);
    assert_eq!(rn.len(), pn.len());
    assert_eq!((&rb.a, &rb.b), (&pb.a, &pb.b), "the bonds differ");
    // Turned by 30° about the block's centre, from beyond the left face to 15 mm in.
    let (s, c) = (30f64.to_radians().sin(), 30f64.to_radians().cos());
    let at = |u: f64| [mid + (u - mid) * c, mid + (u - mid) * s];
    let turned = Shape::Polygon {
        points: vec![at(-d), at(depth)],
    };
    let (nodes, bonds) = lattice(&with_notch(turned.clone()), bbox, d, 3);
    let mut flank = 0;
    for k in 0..bonds.len() {
        let (i, j) = (bonds.a[k] as usize, bonds.b[k] as usize);
        let (p, q) = ([nodes.x[i], nodes.y[i]], [nodes.x[j], nodes.y[j]]);
        assert!(!turned.crosses(p, q), "bond {p:?}–{q:?} crosses the notch");
    }
    for i in 0..nodes.len() {
        // Distance across the line and position along it.
        let (dx, dy) = (nodes.x[i] - mid, nodes.y[i] - mid);
        let (u, v) = (mid + dx * c + dy * s, -dx * s + dy * c);
        if nodes.on_face[i] && (v.abs() - 0.4 * d).abs() < 1e-6 && u > 0.0 && u <= depth + 1e-9 {
            flank += 1;
        }
    }
    assert!(flank >= 6, "{flank} nodes on the turned notch's flanks");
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
