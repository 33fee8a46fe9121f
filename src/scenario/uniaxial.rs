//! The uniaxial test: a block on rollers pulled (or pushed) from its top face, optionally
//! notched on both sides so that the crack forms away from the loaded faces.

use super::{
    assemble, concrete_materials, nearest_in, row_of, row_range, slots_where, slots_with_rule,
    Built, Probes,
};
use crate::geometry::{Geometry, Region, Shape};
use crate::model::{BcRule, Dof};
use crate::probe::{Pair, SlotSet};
use crate::spec::{ScenarioSpec, Spec, SpecError, UniaxialMode, UniaxialSpec};

/// The block's two side notches, either lattice's: zero-width cuts `a` deep from each face of a
/// block `w` wide at height `y`, each running D past its face.
pub(super) fn side_notches(w: f64, a: f64, d: f64, y: f64) -> Vec<Shape> {
    vec![
        Shape::Rect {
            x0: -d,
            y0: y,
            x1: a,
            y1: y,
        },
        Shape::Rect {
            x0: w - a,
            y0: y,
            x1: w + d,
            y1: y,
        },
    ]
}

/// The block's boundary rules, either lattice's: 0 the bottom face on rollers, 1 its anchor
/// fixed, 2 the top face driven at `v` (m/s) along y (clamped or free along x).
pub(super) fn block_rules(u: &UniaxialSpec, v: f64) -> Vec<BcRule> {
    vec![
        BcRule {
            x: Dof::Free,
            y: Dof::Fixed,
        },
        BcRule {
            x: Dof::Fixed,
            y: Dof::Fixed,
        },
        BcRule {
            x: if u.clamped { Dof::Fixed } else { Dof::Free },
            y: Dof::Velocity(v),
        },
    ]
}

/// The block's probes, either lattice's: the load through the top face's slots and its reaction
/// through the bottom's (`sign` 1 in tension), the axial and lateral gauges over the middle half
/// (`pair` finds the particles nearest two points along an axis), the section (m²).
pub(super) fn block_probes(
    top: Vec<usize>,
    bottom: Vec<usize>,
    sign: f64,
    [w, h]: [f64; 2],
    pair: impl Fn([f64; 2], [f64; 2], usize) -> Pair,
    section_m2: f64,
) -> Probes {
    Probes {
        applied: SlotSet {
            slots: top.clone(),
            axis: 1,
            sign: -sign,
        },
        reaction: SlotSet {
            slots: bottom,
            axis: 1,
            sign,
        },
        load_point: SlotSet {
            slots: top,
            axis: 1,
            sign: -sign,
        },
        axial: Some(pair([w / 2.0, 0.25 * h], [w / 2.0, 0.75 * h], 1)),
        lateral: Some(pair([0.25 * w, h / 2.0], [0.75 * w, h / 2.0], 0)),
        section_m2,
        ..Default::default()
    }
}

pub(super) fn build_uniaxial(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::Uniaxial(u) = &spec.scenario else {
        unreachable!()
    };
    let (w, h) = (u.width_mm * 1e-3, u.height_mm * 1e-3);
    let bbox = [0.0, 0.0, w, h];
    let block = Shape::Rect {
        x0: 0.0,
        y0: 0.0,
        x1: w,
        y1: h,
    };
    let d = spec.particle_size_mm * 1e-3;
    // The notches' line: between the two rows nearest to mid-height (the rows are centred in the
    // box as `Lattice::build` places them), so that no particle sits on the cut.
    let notch_y = (u.notch_depth_mm > 0.0).then(|| {
        let hl = d * 3f64.sqrt() / 2.0;
        let nrows = ((h / hl).round() as usize).max(1);
        let first_y = (h - (nrows as f64 - 1.0) * hl) / 2.0;
        let j = ((h / 2.0 - first_y) / hl).floor();
        first_y + (j + 0.5) * hl
    });
    let notches = match notch_y {
        Some(y) => side_notches(w, u.notch_depth_mm * 1e-3, d, y),
        None => Vec::new(),
    };
    let (mats, aggs) = concrete_materials(spec, &block, bbox, w * h, &notches);
    let mut geom = Geometry {
        regions: vec![Region::solid(block, 0)],
    };
    geom.regions.extend(aggs);
    geom.regions.extend(notches.into_iter().map(Region::cut));
    let (mut model, mats) = assemble(spec, &geom, bbox, mats)?;
    let lat = model.lattice.clone();
    let (jmin, jmax) = row_range(&lat);
    let v = u.load_velocity_mm_s
        * 1e-3
        * if u.mode == UniaxialMode::Tension {
            1.0
        } else {
            -1.0
        };
    let anchor = nearest_in(&lat, [w / 2.0, 0.0], |s| row_of(&lat, s) == jmin).unwrap();
    let rules = block_rules(u, v);
    model.set_bcs(rules, |s| {
        let j = row_of(&lat, s);
        if s == anchor {
            Some(1)
        } else if j == jmin {
            Some(0)
        } else if j == jmax {
            Some(2)
        } else {
            None
        }
    });
    let sign = if u.mode == UniaxialMode::Tension {
        1.0
    } else {
        -1.0
    };
    // The lattice's own cross-section: its zig-zag faces make it about half a particle narrower than
    // the nominal width. Each bond crossing a horizontal line carries the stress over D/2. Counted
    // above the row nearest to `y`; a notched block's stress is over its ligament, the bonds
    // across the notches' line.
    let section_at = |y: f64| -> f64 {
        let j = nearest_in(&lat, [w / 2.0, y], |_| true)
            .map(|s| row_of(&lat, s))
            .unwrap();
        let crossing: u32 = (j * lat.nx..(j + 1) * lat.nx)
            .map(|s| (lat.bond_present[s] >> 1 & 0b11).count_ones())
            .sum();
        crossing as f64 * lat.d / 2.0 * spec.thickness_m()
    };
    let section_m2 = match notch_y {
        Some(y) => section_at(y - lat.d * 3f64.sqrt() / 4.0),
        None => section_at(h / 2.0),
    };
    let top = slots_with_rule(&model, 2);
    let bottom = slots_where(&model, |_, r| r <= 1);
    // Gauges in the middle half, away from the loaded faces.
    let pair = |p: [f64; 2], q: [f64; 2], axis: usize| -> Pair {
        let a = nearest_in(&lat, p, |_| true).unwrap();
        let b = nearest_in(&lat, q, |_| true).unwrap();
        let base = lat.position(b)[axis] - lat.position(a)[axis];
        Pair {
            a,
            b,
            axis,
            base_m: base,
        }
    };
    let probes = block_probes(top, bottom, sign, [w, h], pair, section_m2);
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v.abs(),
        plane: spec.plane(),
    })
}
