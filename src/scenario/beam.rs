//! Three-point bending: the notched beam, one support fixed, the other a roller, the load pad
//! driven down at mid-span; and where the lattice puts the notch's ligament.

use super::{
    assemble, concrete_materials, nearest_in, row_of, row_range, slots_where, slots_with_rule,
    Built, LatticeMaterial, Probes,
};
use crate::geometry::{Geometry, Region, Shape};
use crate::lattice::Lattice;
use crate::law::Envelope;
use crate::model::{BcRule, Dof};
use crate::probe::{Pair, SlotSet};
use crate::spec::{BeamSpec, ScenarioSpec, Spec, SpecError};

/// A notched beam's ligament as the lattice has it. A lattice can only cut a notch at the levels
/// where its bonds cross the notch's mid-line, spaced ~h/2, and a removed particle takes bonds up
/// to h above it; the top face is the top row's strip. So the ligament the particles carry differs
/// from the drawn depth − notch depth by up to a few millimetres at D = 10 mm, and the peak load
/// goes with its square (docs/model.md, particle size).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeLigament {
    /// Halfway between the highest cut and the lowest intact bond across the notch's mid-line (m).
    pub notch_tip_m: f64,
    /// The top row plus half a row spacing (m).
    pub top_face_m: f64,
}

impl LatticeLigament {
    pub fn depth_m(&self) -> f64 {
        self.top_face_m - self.notch_tip_m
    }
}

/// Where the lattice's bonds across the vertical line x = `x_mid` stop being cut, and its top
/// face; `None` without a cut bond below an intact one (no notch).
pub fn lattice_ligament(lat: &Lattice, x_mid: f64) -> Option<LatticeLigament> {
    // Every lattice bond slot across the line, present or not: (crossing height, intact).
    let mut crossings = Vec::new();
    for j in 1..lat.ny - 1 {
        for i in 1..lat.nx - 1 {
            let s = j * lat.nx + i;
            let a = lat.position(s);
            for k in 0..3 {
                let b = lat.position(lat.neighbour(s, k));
                if (a[0] - x_mid) * (b[0] - x_mid) < 0.0 {
                    let y = a[1] + (b[1] - a[1]) * (x_mid - a[0]) / (b[0] - a[0]);
                    crossings.push((y, lat.has_bond(s, k)));
                }
            }
        }
    }
    let lowest_intact = crossings
        .iter()
        .filter(|c| c.1)
        .map(|c| c.0)
        .fold(f64::INFINITY, f64::min);
    let highest_cut = crossings
        .iter()
        .filter(|c| !c.1 && c.0 < lowest_intact)
        .map(|c| c.0)
        .fold(f64::NEG_INFINITY, f64::max);
    let top_row = lat
        .particles()
        .map(|s| lat.position(s)[1])
        .fold(f64::NEG_INFINITY, f64::max);
    (highest_cut.is_finite() && lowest_intact.is_finite()).then_some(LatticeLigament {
        notch_tip_m: 0.5 * (highest_cut + lowest_intact),
        top_face_m: top_row + 0.5 * lat.h,
    })
}

/// The beam's specimen in metres, on either lattice: its length, depth, span, the notch's depth
/// and width, D, the lattice's box, the beam's outline and the notch's (from below the bottom
/// face to its tip).
pub(super) struct BeamShape {
    pub l: f64,
    pub dep: f64,
    pub span: f64,
    pub nd: f64,
    pub nw: f64,
    pub d: f64,
    pub bbox: [f64; 4],
    pub beam: Shape,
    pub notch: Shape,
}

impl BeamShape {
    pub fn of(spec: &Spec, b: &BeamSpec) -> BeamShape {
        let mm = 1e-3;
        let (l, dep, span) = (b.length_mm * mm, b.depth_mm * mm, b.span_mm * mm);
        let (nd, nw) = (b.notch_depth_mm * mm, b.notch_width_mm * mm);
        let d = spec.particle_size_mm * mm;
        BeamShape {
            l,
            dep,
            span,
            nd,
            nw,
            d,
            bbox: [0.0, 0.0, l, dep],
            beam: Shape::Rect {
                x0: 0.0,
                y0: 0.0,
                x1: l,
                y1: dep,
            },
            notch: Shape::Rect {
                x0: l / 2.0 - nw / 2.0,
                y0: -d,
                x1: l / 2.0 + nw / 2.0,
                y1: nd,
            },
        }
    }
}

pub(super) fn build_beam(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::ThreePointBending(b) = &spec.scenario else {
        unreachable!()
    };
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
    let (mut mats, aggs) =
        concrete_materials(spec, &beam, bbox, l * dep, std::slice::from_ref(&notch));
    let mut geom = Geometry {
        regions: vec![Region::solid(beam, 0)],
    };
    geom.regions.extend(aggs);
    // Bearing plates: elastic zones of the same stiffness around the supports. Only there: an
    // unbreakable zone under the load pad would hold the two halves together like a hinge after
    // the crack has crossed the ligament.
    let bearing = b.bearing_radius_mm.map(|r| r * mm).unwrap_or(1.5 * d);
    if bearing > 0.0 {
        let idx = mats.len() as u8;
        mats.push(bearing_material(&mats[0]));
        for x in [(l - span) / 2.0, (l + span) / 2.0] {
            geom.regions.push(Region::solid(
                Shape::Circle {
                    cx: x,
                    cy: 0.0,
                    r: bearing,
                },
                idx,
            ));
        }
    }
    if nd > 0.0 {
        geom.regions.push(Region::cut(notch));
    }
    let (mut model, mats) = assemble(spec, &geom, bbox, mats)?;
    let lat = model.lattice.clone();
    let (jmin, jmax) = row_range(&lat);
    let pad = d.max(5.0 * mm);
    let x_fixed = (l - span) / 2.0;
    let x_roller = (l + span) / 2.0;
    let v = b.load_velocity_mm_s * mm;
    let rules = beam_rules(v);
    let near = |s: usize, x: f64| (lat.position(s)[0] - x).abs() <= pad;
    // The load pad gets at least its nearest particle.
    let nearest_row =
        |x: f64, j: usize| nearest_in(&lat, [x, 0.0], |s| row_of(&lat, s) == j).unwrap();
    let (f0, r0, p0) = (
        nearest_row(x_fixed, jmin),
        nearest_row(x_roller, jmin),
        nearest_row(l / 2.0, jmax),
    );
    model.set_bcs(rules, |s| {
        let j = row_of(&lat, s);
        // A support is one particle, so the beam can rotate on it as on a lab roller; several
        // fixed particles would clamp it and crack the bottom face beside the support.
        if s == f0 {
            Some(0)
        } else if s == r0 {
            Some(1)
        } else if j == jmax && (s == p0 || near(s, l / 2.0)) {
            Some(2)
        } else {
            None
        }
    });
    let load = slots_with_rule(&model, 2);
    let supports = slots_where(&model, |_, r| r <= 1);
    // CMOD: the bottom-row particles either side of the notch mouth.
    let mouth_l = nearest_in(&lat, [l / 2.0 - nw / 2.0, 0.0], |s| {
        row_of(&lat, s) == jmin && lat.position(s)[0] < l / 2.0 - nw / 2.0
    })
    .ok_or_else(|| SpecError::single("scenario.notch_width_mm", "no particle left of the notch"))?;
    let mouth_r = nearest_in(&lat, [l / 2.0 + nw / 2.0, 0.0], |s| {
        row_of(&lat, s) == jmin && lat.position(s)[0] > l / 2.0 + nw / 2.0
    })
    .ok_or_else(|| {
        SpecError::single("scenario.notch_width_mm", "no particle right of the notch")
    })?;
    // Strain gauge: horizontal, centred above the notch tip, both ends in one row.
    let yg = nd + b.gauge_offset_mm * mm;
    let gl = b.gauge_length_mm * mm;
    let g_mid = nearest_in(&lat, [l / 2.0, yg], |_| true).unwrap();
    let jg = row_of(&lat, g_mid);
    let ga = nearest_in(&lat, [l / 2.0 - gl / 2.0, yg], |s| row_of(&lat, s) == jg).unwrap();
    let gb = nearest_in(&lat, [l / 2.0 + gl / 2.0, yg], |s| row_of(&lat, s) == jg).unwrap();
    let probes = beam_probes(
        load,
        supports,
        [mouth_l, mouth_r],
        [ga, gb],
        lat.position(gb)[0] - lat.position(ga)[0],
        lattice_ligament(&lat, l / 2.0),
    );
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v,
        plane: spec.plane(),
    })
}

/// The bearing plates' material: the concrete's stiffness, elastic (it never cracks).
pub(super) fn bearing_material(concrete: &LatticeMaterial) -> LatticeMaterial {
    let mut plate = concrete.clone();
    plate.name = "bearing".into();
    plate.normal = Envelope::ELASTIC;
    plate.shear = Envelope::ELASTIC;
    plate.macro_.elastic = true;
    plate
}

/// The beam's boundary rules, on either lattice: 0 the fixed support, 1 the roller, 2 the load
/// pad driven down at `v_m_s`.
pub(super) fn beam_rules(v_m_s: f64) -> Vec<BcRule> {
    vec![
        BcRule {
            x: Dof::Fixed,
            y: Dof::Fixed,
        },
        BcRule {
            x: Dof::Free,
            y: Dof::Fixed,
        },
        BcRule {
            x: Dof::Free,
            y: Dof::Velocity(-v_m_s),
        },
    ]
}

/// The beam's probes, on either lattice: the pad's slots, the supports' slots, the CMOD between
/// the particles either side of the notch's mouth, the gauge above the tip (its two particles and
/// their distance), and the ligament the stress is over.
pub(super) fn beam_probes(
    load: Vec<usize>,
    supports: Vec<usize>,
    [mouth_l, mouth_r]: [usize; 2],
    [ga, gb]: [usize; 2],
    gauge_base_m: f64,
    ligament: Option<LatticeLigament>,
) -> Probes {
    Probes {
        applied: SlotSet {
            slots: load.clone(),
            axis: 1,
            sign: 1.0,
        },
        reaction: SlotSet {
            slots: supports,
            axis: 1,
            sign: -1.0,
        },
        load_point: SlotSet {
            slots: load,
            axis: 1,
            sign: 1.0,
        },
        cmod: Some(Pair {
            a: mouth_l,
            b: mouth_r,
            axis: 0,
            base_m: 1.0,
        }),
        gauge: Some(Pair {
            a: ga,
            b: gb,
            axis: 0,
            base_m: gauge_base_m,
        }),
        lattice_ligament: ligament,
        ..Default::default()
    }
}
