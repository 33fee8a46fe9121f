//! The lining load test: a ring pressed from the crown, the invert supported (Fig. 14b).

use super::{
    assemble, concrete_materials, nearest_in, slots_where, slots_with_rule, Built, Probes,
};
use crate::geometry::{Geometry, Region, Shape};
use crate::model::{BcRule, Dof};
use crate::probe::{RingWatch, SlotSet};
use crate::spec::{LiningTestSpec, ScenarioSpec, Spec, SpecError};

/// The lining test's ring in metres, on either lattice: its radii, D, its centre (the box's
/// middle), the lattice's box, its outline and its area.
pub(super) struct RingShape {
    pub ri: f64,
    pub ro: f64,
    pub d: f64,
    pub c: [f64; 2],
    pub bbox: [f64; 4],
    pub ring: Shape,
    pub area_m2: f64,
}

impl RingShape {
    pub fn of(spec: &Spec, t: &LiningTestSpec) -> RingShape {
        let mm = 1e-3;
        let (ri, ro) = (
            t.inner_radius_mm * mm,
            (t.inner_radius_mm + t.lining_thickness_mm) * mm,
        );
        RingShape {
            ri,
            ro,
            d: spec.particle_size_mm * mm,
            c: [ro, ro],
            bbox: [0.0, 0.0, 2.0 * ro, 2.0 * ro],
            ring: Shape::Annulus {
                cx: ro,
                cy: ro,
                r_in: ri,
                r_out: ro,
            },
            area_m2: std::f64::consts::PI * (ro * ro - ri * ri),
        }
    }
}

pub(super) fn build_lining_test(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::LiningTest(t) = &spec.scenario else {
        unreachable!()
    };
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
    let (mats, aggs) = concrete_materials(spec, &ring, bbox, area_m2, &[]);
    let mut geom = Geometry {
        regions: vec![Region::solid(ring, 0)],
    };
    geom.regions.extend(aggs);
    let (mut model, mats) = assemble(spec, &geom, bbox, mats)?;
    let lat = model.lattice.clone();
    let v = t.load_velocity_mm_s * mm;
    let pad = t.pad_half_angle_deg.to_radians();
    let support = t
        .support_half_angle_deg
        .unwrap_or(t.pad_half_angle_deg)
        .to_radians();
    let polar = |s: usize| {
        let p = lat.position(s);
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        ((dx * dx + dy * dy).sqrt(), libm::atan2(dy, dx))
    };
    let outer = |s: usize| polar(s).0 > ro - 1.01 * d;
    let half_pi = std::f64::consts::FRAC_PI_2;
    let invert = nearest_in(&lat, [c[0], c[1] - ro], |_| true).unwrap();
    model.set_bcs(lining_test_rules(v), |s| {
        if s == invert {
            Some(2)
        } else if outer(s) && in_arc(polar(s).1, half_pi, pad) {
            Some(0)
        } else if outer(s) && in_arc(polar(s).1, -half_pi, support) {
            Some(1)
        } else {
            None
        }
    });
    let load = slots_with_rule(&model, 0);
    let supports = slots_where(&model, |_, r| r >= 1);
    let probes = lining_test_probes(
        load,
        supports,
        2.0 * ro * libm::sin(pad),
        spec.thickness_m(),
        RingWatch::new(c, ri, ro, 0, d),
    );
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v,
        plane: spec.plane(),
    })
}

/// Whether the angle `a` (rad) lies within `half` of `centre`.
pub(super) fn in_arc(a: f64, centre: f64, half: f64) -> bool {
    let diff = (a - centre + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
        - std::f64::consts::PI;
    diff.abs() <= half
}

/// The lining test's rules, on either lattice: 0 the pad driven down at `v_m_s`, 1 the bed, 2 the
/// invert's particle held.
pub(super) fn lining_test_rules(v_m_s: f64) -> Vec<BcRule> {
    vec![
        BcRule {
            x: Dof::Free,
            y: Dof::Velocity(-v_m_s),
        },
        BcRule {
            x: Dof::Free,
            y: Dof::Fixed,
        },
        BcRule {
            x: Dof::Fixed,
            y: Dof::Fixed,
        },
    ]
}

/// The lining test's probes, on either lattice: the pad's slots, the bed's, the pad's stress over
/// its chord `width_m` × the thickness, and the ring's watch.
pub(super) fn lining_test_probes(
    load: Vec<usize>,
    supports: Vec<usize>,
    width_m: f64,
    thickness_m: f64,
    ring: RingWatch,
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
        stress_area_m2: width_m * thickness_m,
        ring: Some(ring),
        ..Default::default()
    }
}
