//! The scenarios on the irregular lattice (`lattice.kind: "irregular"`): the same specimen as
//! the regular lattice's, its nodes placed on the faces and the notches' flanks, bonded by a
//! Delaunay triangulation, with the vector-spring and volumetric mechanics
//! (`crate::irregular::volumetric`, docs/model.md). The probes are the regular scenario's, read
//! from nodes: boundary slots in node order, gauges between the nodes nearest to their points.
//!
//! The uniaxial block, the notched beam and the lining test so far; the lining in rock is refused
//! by `Spec::validate` with the field named.

use super::beam::{beam_probes, beam_rules, bearing_material, BeamShape, LatticeLigament};
use super::lining_test::{in_arc, lining_test_probes, lining_test_rules, RingShape};
use super::uniaxial::{block_probes, block_rules, side_notches};
use super::LatticeMaterial;
use super::{concrete_materials, Setup};
use crate::bond_graph::BondGraph;
use crate::geometry::{Geometry, Region, Shape};
use crate::irregular::step::FREE;
use crate::irregular::volumetric::{VolumetricModel, VolumetricOptions};
use crate::irregular::{mechanics::NodeMaterial, place_nodes_limited, triangulate, Bonds, Nodes};
use crate::model::BcRule;
use crate::params::QuasiBrittleFactors;
use crate::probe::{Pair, RingWatch};
use crate::spec::{LawSpec, QuasiBrittleSpec, ScenarioSpec, Spec, SpecError, UniaxialMode};

/// An irregular lattice ready to step: the model, each node's boundary rule (or `FREE`), the
/// rules, and the nodes of the boundary slots in node order.
pub struct IrregularBuilt {
    pub model: VolumetricModel,
    pub bc: Vec<u32>,
    pub rules: Vec<BcRule>,
    pub bc_nodes: Vec<u32>,
    /// The lattice as frames and exports draw it.
    pub graph: BondGraph,
    pub setup: Setup,
}

/// Build `spec` (validated) on the irregular lattice; `max_nodes` is the run's site limit.
pub fn build(spec: &Spec, max_nodes: usize) -> Result<IrregularBuilt, SpecError> {
    match &spec.scenario {
        ScenarioSpec::Uniaxial(_) => uniaxial(spec, max_nodes),
        ScenarioSpec::ThreePointBending(_) => beam(spec, max_nodes),
        ScenarioSpec::LiningTest(_) => lining_test(spec, max_nodes),
        other => Err(SpecError::single(
            "lattice.kind",
            format!(
                "the irregular lattice runs the uniaxial block, the beam and the lining test so far, not \"{}\"",
                other.kind()
            ),
        )),
    }
}

/// The uniaxial block: the bottom face on rollers (one node fixed at mid-width), the top face
/// driven along y; with notches, two line notches at mid-height whose flanks carry nodes, so the
/// ligament is the drawn one (w − 2a), not a row's.
fn uniaxial(spec: &Spec, max_nodes: usize) -> Result<IrregularBuilt, SpecError> {
    let ScenarioSpec::Uniaxial(u) = &spec.scenario else {
        unreachable!()
    };
    let q = quasi_brittle(spec)?;
    let (w, h) = (u.width_mm * 1e-3, u.height_mm * 1e-3);
    let d = spec.particle_size_mm * 1e-3;
    let t = spec.thickness_m();
    let bbox = [0.0, 0.0, w, h];
    let block = Shape::Rect {
        x0: 0.0,
        y0: 0.0,
        x1: w,
        y1: h,
    };
    let a = u.notch_depth_mm * 1e-3;
    let notches = if a > 0.0 {
        side_notches(w, a, d, 0.5 * h)
    } else {
        Vec::new()
    };
    // The names and envelopes the run reports (the summary, the page's legend); the irregular
    // bonds take their own envelopes from their lengths below.
    let (materials, _) = concrete_materials(spec, &block, bbox, w * h, &notches);
    let mut geom = Geometry {
        regions: vec![Region::solid(block, 0)],
    };
    geom.regions.extend(notches.into_iter().map(Region::cut));
    let nodes = place(spec, &geom, bbox, max_nodes)?;
    let bonds = triangulate(&nodes, &geom)?;
    let model = model_of(spec, q, &nodes, &bonds, &materials);
    let tension = u.mode == UniaxialMode::Tension;
    let sign = if tension { 1.0 } else { -1.0 };
    let v = u.load_velocity_mm_s * 1e-3 * sign;
    let rules = block_rules(u, v);
    // Face nodes sit on the faces to rounding; a hair's tolerance of D finds them.
    let eps = 1e-9 * d.max(1e-3);
    let on_bottom = |p: usize| nodes.y[p] <= eps;
    let on_top = |p: usize| nodes.y[p] >= h - eps;
    let anchor = nearest_node(&nodes, 0.5 * w, 0.0, on_bottom)
        .ok_or_else(|| SpecError::single("particle_size_mm", "no node on the bottom face"))?;
    let held = Boundary::of(nodes.len(), 2, |p| {
        if p == anchor {
            Some(1)
        } else if on_bottom(p) {
            Some(0)
        } else if on_top(p) {
            Some(2)
        } else {
            None
        }
    });
    if held.driven.is_empty() {
        return Err(SpecError::single(
            "particle_size_mm",
            "no node on the top face",
        ));
    }
    let nearest = |x: f64, y: f64| nearest_node(&nodes, x, y, |_| true).expect("nodes");
    let pair = |p: [f64; 2], q: [f64; 2], axis: usize| -> Pair {
        let (a, b) = (nearest(p[0], p[1]), nearest(q[0], q[1]));
        let coord = |k: usize| if axis == 0 { nodes.x[k] } else { nodes.y[k] };
        Pair {
            a,
            b,
            axis,
            base_m: coord(b) - coord(a),
        }
    };
    // The faces are straight and the notches' flanks carry nodes: the section is the drawn one.
    let section_m2 = (w - 2.0 * a.max(0.0)) * t;
    let probes = block_probes(
        held.driven.clone(),
        held.held.clone(),
        sign,
        [w, h],
        pair,
        section_m2,
    );
    Ok(held.built(
        spec,
        model,
        rules,
        (&nodes, &bonds),
        probes,
        materials,
        v.abs(),
    ))
}

/// Three-point bending: the regular beam's specimen with its notch drawn (nodes on its flanks and
/// tip, no ligament scaling), one support node fixed, the other on a roller (the beam turns on
/// them as on a lab's rollers), the top face's nodes within the pad's half-width of mid-span
/// driven down; the nodes within the bearing radius of a support elastic, as the regular beam's
/// bearing plates.
fn beam(spec: &Spec, max_nodes: usize) -> Result<IrregularBuilt, SpecError> {
    let ScenarioSpec::ThreePointBending(b) = &spec.scenario else {
        unreachable!()
    };
    let q = quasi_brittle(spec)?;
    let mm = 1e-3;
    let BeamShape {
        l,
        dep,
        span,
        nd,
        nw,
        d,
        bbox,
        beam,
        notch,
    } = BeamShape::of(spec, b);
    let (mut materials, _) =
        concrete_materials(spec, &beam, bbox, l * dep, std::slice::from_ref(&notch));
    let mut geom = Geometry {
        regions: vec![Region::solid(beam, 0)],
    };
    if nd > 0.0 {
        geom.regions.push(Region::cut(notch));
    }
    let mut nodes = place(spec, &geom, bbox, max_nodes)?;
    let (x_fixed, x_roller) = ((l - span) / 2.0, (l + span) / 2.0);
    let bearing = b.bearing_radius_mm.map(|r| r * mm).unwrap_or(1.5 * d);
    if bearing > 0.0 {
        let idx = materials.len() as u8;
        materials.push(bearing_material(&materials[0]));
        for p in 0..nodes.len() {
            let near = |x: f64| (nodes.x[p] - x).powi(2) + nodes.y[p].powi(2) <= bearing * bearing;
            if near(x_fixed) || near(x_roller) {
                nodes.material[p] = idx;
            }
        }
    }
    let bonds = triangulate(&nodes, &geom)?;
    let model = model_of(spec, q, &nodes, &bonds, &materials);
    let v = b.load_velocity_mm_s * mm;
    let eps = 1e-9 * d.max(1e-3);
    let on_bottom = |p: usize| nodes.y[p] <= eps;
    let on_top = |p: usize| nodes.y[p] >= dep - eps;
    let none = |what: &str| SpecError::single("particle_size_mm", format!("no node {what}"));
    let fixed =
        nearest_node(&nodes, x_fixed, 0.0, on_bottom).ok_or_else(|| none("on the bottom face"))?;
    let roller =
        nearest_node(&nodes, x_roller, 0.0, on_bottom).ok_or_else(|| none("on the bottom face"))?;
    let pad = d.max(5.0 * mm);
    let pad_centre =
        nearest_node(&nodes, l / 2.0, dep, on_top).ok_or_else(|| none("on the top face"))?;
    let held = Boundary::of(nodes.len(), 2, |p| {
        if p == fixed {
            Some(0)
        } else if p == roller {
            Some(1)
        } else if on_top(p) && (p == pad_centre || (nodes.x[p] - l / 2.0).abs() <= pad) {
            Some(2)
        } else {
            None
        }
    });
    // The CMOD between the bottom face's nodes nearest the notch's mouth, one either side.
    let mouth = |left: bool| {
        let x = l / 2.0 + if left { -0.5 } else { 0.5 } * nw;
        nearest_node(&nodes, x, 0.0, |p| {
            on_bottom(p) && (nodes.x[p] < l / 2.0) == left
        })
        .ok_or_else(|| SpecError::single("scenario.notch_width_mm", "no node beside the notch"))
    };
    let mouths = [mouth(true)?, mouth(false)?];
    // The gauge: horizontal, centred above the notch's tip.
    let yg = nd + b.gauge_offset_mm * mm;
    let gl = b.gauge_length_mm * mm;
    let gauge_end =
        |x: f64| nearest_node(&nodes, x, yg, |_| true).ok_or_else(|| none("at the gauge"));
    let gauge = [
        gauge_end(l / 2.0 - gl / 2.0)?,
        gauge_end(l / 2.0 + gl / 2.0)?,
    ];
    // The nodes sit on the notch's tip and the top face: the ligament is the drawn one.
    let ligament = (nd > 0.0).then_some(LatticeLigament {
        notch_tip_m: nd,
        top_face_m: dep,
    });
    let probes = beam_probes(
        held.driven.clone(),
        held.held.clone(),
        mouths,
        gauge,
        nodes.x[gauge[1]] - nodes.x[gauge[0]],
        ligament,
    );
    Ok(held.built(
        spec,
        model,
        beam_rules(v),
        (&nodes, &bonds),
        probes,
        materials,
        v,
    ))
}

/// The lining test: the ring with nodes on both its circles, the outer circle's nodes within the
/// pad's half-angle of the crown driven down, those within the bed's of the invert held
/// vertically, the node nearest the invert's outer point held both ways (as the regular test).
fn lining_test(spec: &Spec, max_nodes: usize) -> Result<IrregularBuilt, SpecError> {
    let ScenarioSpec::LiningTest(t) = &spec.scenario else {
        unreachable!()
    };
    let q = quasi_brittle(spec)?;
    let mm = 1e-3;
    let RingShape {
        ri,
        ro,
        d,
        c,
        bbox,
        ring,
        area_m2,
    } = RingShape::of(spec, t);
    let (materials, _) = concrete_materials(spec, &ring, bbox, area_m2, &[]);
    let geom = Geometry {
        regions: vec![Region::solid(ring, 0)],
    };
    let nodes = place(spec, &geom, bbox, max_nodes)?;
    let bonds = triangulate(&nodes, &geom)?;
    let model = model_of(spec, q, &nodes, &bonds, &materials);
    let polar = |p: usize| {
        let (dx, dy) = (nodes.x[p] - c[0], nodes.y[p] - c[1]);
        (libm::hypot(dx, dy), libm::atan2(dy, dx))
    };
    // The outer circle's nodes sit on it to rounding.
    let outer = |p: usize| nodes.on_face[p] && (polar(p).0 - ro).abs() < 1e-9 * ro;
    let half_pi = std::f64::consts::FRAC_PI_2;
    let pad = t.pad_half_angle_deg.to_radians();
    let bed = t
        .support_half_angle_deg
        .unwrap_or(t.pad_half_angle_deg)
        .to_radians();
    let invert = nearest_node(&nodes, c[0], c[1] - ro, outer)
        .ok_or_else(|| SpecError::single("particle_size_mm", "no node on the outer face"))?;
    let held = Boundary::of(nodes.len(), 0, |p| {
        if p == invert {
            Some(2)
        } else if outer(p) && in_arc(polar(p).1, half_pi, pad) {
            Some(0)
        } else if outer(p) && in_arc(polar(p).1, -half_pi, bed) {
            Some(1)
        } else {
            None
        }
    });
    if held.driven.is_empty() {
        return Err(SpecError::single(
            "scenario.pad_half_angle_deg",
            format!(
                "no node of the outer face lies within the pad at D = {} mm: widen the pad or take a smaller D",
                spec.particle_size_mm
            ),
        ));
    }
    let v = t.load_velocity_mm_s * mm;
    let probes = lining_test_probes(
        held.driven.clone(),
        held.held.clone(),
        2.0 * ro * libm::sin(pad),
        spec.thickness_m(),
        RingWatch::new(c, ri, ro, 0, d),
    );
    let rules = lining_test_rules(v);
    Ok(held.built(spec, model, rules, (&nodes, &bonds), probes, materials, v))
}

/// The spec's law: the irregular lattice takes the quasi-brittle one only.
fn quasi_brittle(spec: &Spec) -> Result<&QuasiBrittleSpec, SpecError> {
    match &spec.law {
        LawSpec::QuasiBrittle(q) => Ok(q),
        _ => Err(SpecError::single(
            "law.kind",
            "the irregular lattice takes the quasi-brittle law",
        )),
    }
}

/// The nodes of `geom` at the spec's D and minimum distance, by its lattice seed (the spec's own
/// if it has none).
fn place(
    spec: &Spec,
    geom: &Geometry,
    bbox: [f64; 4],
    max_nodes: usize,
) -> Result<Nodes, SpecError> {
    Ok(place_nodes_limited(
        geom,
        bbox,
        spec.particle_size_mm * 1e-3,
        spec.lattice.min_distance_ratio,
        spec.lattice.seed.unwrap_or(spec.seed),
        max_nodes,
    )?)
}

/// Each node's boundary rule (or `FREE`), the boundary slots' nodes in node order, and the slots
/// split into the driven rule's and the others'.
struct Boundary {
    bc: Vec<u32>,
    bc_nodes: Vec<u32>,
    driven: Vec<usize>,
    held: Vec<usize>,
}

impl Boundary {
    fn of(nodes: usize, driven_rule: u32, rule_of: impl Fn(usize) -> Option<u32>) -> Boundary {
        let mut b = Boundary {
            bc: vec![FREE; nodes],
            bc_nodes: Vec::new(),
            driven: Vec::new(),
            held: Vec::new(),
        };
        for p in 0..nodes {
            let Some(rule) = rule_of(p) else { continue };
            b.bc[p] = rule;
            let slot = b.bc_nodes.len();
            if rule == driven_rule {
                b.driven.push(slot);
            } else {
                b.held.push(slot);
            }
            b.bc_nodes.push(p as u32);
        }
        b
    }

    /// The lattice ready to step, with its probes and its loading speed (m/s).
    #[allow(clippy::too_many_arguments)]
    fn built(
        self,
        spec: &Spec,
        model: VolumetricModel,
        rules: Vec<BcRule>,
        (nodes, bonds): (&Nodes, &Bonds),
        probes: super::Probes,
        materials: Vec<LatticeMaterial>,
        load_velocity_m_s: f64,
    ) -> IrregularBuilt {
        IrregularBuilt {
            model,
            bc: self.bc,
            rules,
            bc_nodes: self.bc_nodes,
            graph: graph_of(nodes, bonds),
            setup: Setup {
                probes,
                materials,
                load_velocity_m_s,
                plane: spec.plane(),
            },
        }
    }
}

/// The model of `nodes` and `bonds` with the scenario's materials: concrete with the quasi-brittle
/// law's factors, an elastic material (the beam's bearings) that never fails.
fn model_of(
    spec: &Spec,
    q: &QuasiBrittleSpec,
    nodes: &Nodes,
    bonds: &Bonds,
    materials: &[LatticeMaterial],
) -> VolumetricModel {
    let factors = QuasiBrittleFactors {
        gamma: q.gamma,
        theta: q.theta,
        xi: q.xi,
    };
    let node_materials: Vec<NodeMaterial> = materials
        .iter()
        .map(|m| {
            if m.macro_.elastic {
                NodeMaterial {
                    macro_: m.macro_,
                    law: None,
                }
            } else {
                NodeMaterial::concrete(m.macro_, &factors)
            }
        })
        .collect();
    let (closure, friction) = spec.law.contact();
    VolumetricModel::new(
        nodes,
        bonds,
        &node_materials,
        VolumetricOptions {
            plane: spec.plane(),
            thickness_m: spec.thickness_m(),
            energy_regularised: q.energy_regularised,
            closure,
            friction,
        },
    )
}

fn graph_of(nodes: &Nodes, bonds: &Bonds) -> BondGraph {
    BondGraph {
        x: nodes.x.clone(),
        y: nodes.y.clone(),
        material: nodes.material.clone(),
        a: bonds.a.clone(),
        b: bonds.b.clone(),
        d_m: nodes.d_m,
    }
}

/// The node of `nodes` nearest (x, y) among those `pred` keeps (the lowest index on a tie).
fn nearest_node(nodes: &Nodes, x: f64, y: f64, pred: impl Fn(usize) -> bool) -> Option<usize> {
    (0..nodes.len()).filter(|&p| pred(p)).min_by(|&i, &j| {
        let di = (nodes.x[i] - x).powi(2) + (nodes.y[i] - y).powi(2);
        let dj = (nodes.x[j] - x).powi(2) + (nodes.y[j] - y).powi(2);
        di.total_cmp(&dj).then(i.cmp(&j))
    })
}
