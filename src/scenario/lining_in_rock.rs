//! The lining in rock: a ring in an elastic rock block whose faces are driven inward (Fig.
//! 14c), by the far field of the lined opening or uniformly with σ_h / σ_v held at λ; or, with
//! the exterior boundary (the default), in a disc of rock with the infinite rock beyond.

use super::{
    assemble, concrete_materials, material_envelopes, row_of, row_range, slots_where, Built,
    LatticeMaterial, Probes,
};
use crate::closed_form::{LinedOpening, PlaneElastic};
use crate::exterior::ExteriorRock;
use crate::geometry::{Geometry, Region, Shape};
use crate::material::{MacroMaterial, Plane};
use crate::model::{BcRule, Dof, Model};
use crate::probe::{RingWatch, SlotSet};
use crate::spec::{InSituBoundary, LiningInRockSpec, ScenarioSpec, Spec, SpecError};

/// The far field per unit of a face's mean stress in the elastic solution, for σ_xx (right
/// face), σ_yy (top face) and σ_xy (top face, across it) in the lattice's frame: a face's reaction
/// times this is the in-situ stress it carries (the opening's perturbation leaves the faces ~10%
/// below it at 15 m); and the specimen's axes against the lattice's (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FarField {
    pub per_face_mean: [f64; 3],
    pub orientation_rad: f64,
}

/// The lining in rock's boundary rules for face velocities `vx` (left and right faces, inward)
/// and `vy` (bottom and top): rule index 3·(x: 0 free, 1 +vx, 2 −vx) + (y: 0 free, 1 +vy, 2 −vy).
pub fn in_situ_rules(vx: f64, vy: f64) -> Vec<BcRule> {
    let dof = |k: usize, vel: f64| match k {
        0 => Dof::Free,
        1 => Dof::Velocity(vel),
        _ => Dof::Velocity(-vel),
    };
    (0..9)
        .map(|r| BcRule {
            x: dof(r / 3, vx),
            y: dof(r % 3, vy),
        })
        .collect()
}

/// λ as the ratio of the in-situ stresses, σ_h / σ_v, held by the face velocities.
///
/// The faces of the major stress move at the scenario's velocity; the minor faces at a fraction
/// q of it. A block pressed on both axes answers dσ_minor / dσ_major = (β + q) / (1 + β q) with
/// β = ν / (1 − ν) in plane strain (ν in plane stress) of the rock, so a velocity ratio of λ gives
/// a stress ratio of (β + λ)/(1 + βλ): 0.60 at λ = 0.5 for granite, not 0.5. The controller
/// (`next_q`) takes q from that relation, aimed at the increment that brings the measured ratio
/// back to λ over the next few per cent of load: the relation is the rock's, and the measured
/// ratio corrects what the lining and the lattice add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StressRatio {
    /// λ = σ_h / σ_v asked for.
    pub lambda: f64,
    /// Velocity of the major faces (m/s).
    pub v_major_m_s: f64,
    /// Whether σ_h is the major stress (λ > 1).
    pub horizontal_major: bool,
    /// β of the relation above.
    pub beta: f64,
    /// q for a purely elastic, hole-free block: the run's start.
    pub feed_forward: f64,
}

impl StressRatio {
    /// Share of the current major stress over which `next_q` brings the ratio back.
    pub const HORIZON: f64 = 0.05;

    pub fn new(lambda: f64, v_major_m_s: f64, rock_nu: f64, plane: Plane) -> StressRatio {
        let beta = match plane {
            Plane::Strain => rock_nu / (1.0 - rock_nu),
            Plane::Stress => rock_nu,
        };
        let mut r = StressRatio {
            lambda,
            v_major_m_s,
            horizontal_major: lambda > 1.0,
            beta,
            feed_forward: 1.0,
        };
        r.feed_forward = r.q_for(r.minor_ratio());
        r
    }

    /// σ_minor / σ_major asked for: min(λ, 1/λ).
    pub fn minor_ratio(&self) -> f64 {
        if self.horizontal_major {
            1.0 / self.lambda
        } else {
            self.lambda
        }
    }

    /// The velocity ratio q whose stress increments have the ratio ρ (dσ_minor / dσ_major).
    pub fn q_for(&self, rho: f64) -> f64 {
        let b = self.beta;
        // ρ → 1/β asks for an infinite q; the cap lets the minor faces catch up at twice the
        // major's speed at most.
        ((rho - b) / (1.0 - rho * b).max(1e-3)).clamp(0.0, 2.0)
    }

    /// Face velocities (vx, vy) at minor velocity ratio q.
    pub fn velocities(&self, q: f64) -> (f64, f64) {
        let (major, minor) = (self.v_major_m_s, q * self.v_major_m_s);
        if self.horizontal_major {
            (major, minor)
        } else {
            (minor, major)
        }
    }

    /// The next q from the measured boundary stresses (compression positive): the increment
    /// ratio that brings σ_minor to λ_minor σ_major once σ_major has grown by `HORIZON`.
    pub fn next_q(&self, sigma_v: f64, sigma_h: f64) -> f64 {
        let (major, minor) = if self.horizontal_major {
            (sigma_h, sigma_v)
        } else {
            (sigma_v, sigma_h)
        };
        if major.is_nan() || major <= 0.0 || !minor.is_finite() {
            return self.feed_forward;
        }
        let target = self.minor_ratio();
        let k = Self::HORIZON;
        let rho = target + (target * major - minor) / (k * major);
        self.q_for(rho)
    }
}

/// The lining (centre `c`) in rock of `rock_shape`, the opening cut out, assembled over `bbox`:
/// the model, its materials (the concrete's, then the rock's) and the rock's constants.
fn ring_in_rock(
    spec: &Spec,
    t: &LiningInRockSpec,
    c: [f64; 2],
    bbox: [f64; 4],
    rock_shape: Shape,
) -> Result<(Model, Vec<LatticeMaterial>, MacroMaterial), SpecError> {
    let mm = 1e-3;
    let (ri, ro) = (
        t.inner_radius_mm * mm,
        (t.inner_radius_mm + t.lining_thickness_mm) * mm,
    );
    let ring = Shape::Annulus {
        cx: c[0],
        cy: c[1],
        r_in: ri,
        r_out: ro,
    };
    let (mut mats, aggs) = concrete_materials(
        spec,
        &ring,
        bbox,
        std::f64::consts::PI * (ro * ro - ri * ri),
        &[],
    );
    let rock_m = t.rock.resolve();
    let rock_idx = mats.len() as u8;
    mats.push(material_envelopes(spec, "rock", &rock_m, 1.0));
    let mut geom = Geometry {
        regions: vec![Region::solid(rock_shape, rock_idx), Region::solid(ring, 0)],
    };
    geom.regions.extend(aggs);
    geom.regions.push(Region::cut(Shape::Circle {
        cx: c[0],
        cy: c[1],
        r: ri,
    }));
    let (model, mats) = assemble(spec, &geom, bbox, mats)?;
    Ok((model, mats, rock_m))
}

pub(super) fn build_lining_in_rock(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::LiningInRock(t) = &spec.scenario else {
        unreachable!()
    };
    if t.boundary == InSituBoundary::Exterior {
        return build_in_exterior_rock(spec, t);
    }
    let mm = 1e-3;
    let (ri, ro) = (
        t.inner_radius_mm * mm,
        (t.inner_radius_mm + t.lining_thickness_mm) * mm,
    );
    let b = t.block_size_mm * mm;
    let c = [b / 2.0, b / 2.0];
    let bbox = [0.0, 0.0, b, b];
    let rock_shape = Shape::Rect {
        x0: 0.0,
        y0: 0.0,
        x1: b,
        y1: b,
    };
    let (mut model, mats, rock_m) = ring_in_rock(spec, t, c, bbox, rock_shape)?;
    let lat = model.lattice.clone();
    let v = t.load_velocity_mm_s * mm;
    let ratio = StressRatio::new(t.lambda, v, rock_m.poisson_ratio, spec.plane());
    let (jmin, jmax) = row_range(&lat);
    // Outermost particles of each row form the left/right faces.
    let mut first = vec![usize::MAX; lat.ny];
    let mut last = vec![0usize; lat.ny];
    for s in lat.particles() {
        let j = row_of(&lat, s);
        first[j] = first[j].min(s);
        last[j] = last[j].max(s);
    }
    // Per face particle: 3·(x: 0 none, 1 left, 2 right) + (y: 0 none, 1 bottom, 2 top).
    let face = |s: usize| {
        let j = row_of(&lat, s);
        let xk = if s == first[j] {
            1
        } else if s == last[j] {
            2
        } else {
            0
        };
        let yk = if j == jmin {
            1
        } else if j == jmax {
            2
        } else {
            0
        };
        (xk, yk)
    };
    let faces: Vec<(usize, usize, usize)> = lat
        .particles()
        .map(|s| (s, face(s)))
        .filter(|(_, (xk, yk))| xk + yk > 0)
        .map(|(s, (xk, yk))| (s, xk, yk))
        .collect();
    let mut far_field = None;
    let stress_ratio = match t.boundary {
        InSituBoundary::Uniform => {
            let (vx, vy) = ratio.velocities(ratio.feed_forward);
            model.set_bcs(in_situ_rules(vx, vy), |s| {
                let (xk, yk) = face(s);
                (xk + yk > 0).then_some((3 * xk + yk) as u16)
            });
            Some(ratio)
        }
        InSituBoundary::Exterior => unreachable!("built by build_in_exterior_rock"),
        InSituBoundary::FarField => {
            let lining = spec.material.resolve();
            let plane = spec.plane();
            let opening = LinedOpening {
                inner_radius_m: ri,
                outer_radius_m: ro,
                lining: PlaneElastic::new(lining.youngs_modulus_pa, lining.poisson_ratio, plane),
                rock: PlaneElastic::new(rock_m.youngs_modulus_pa, rock_m.poisson_ratio, plane),
            };
            // Per unit p_v, scaled so that the top face's middle moves at the velocity. With the
            // lattice turned by φ against the specimen, the far field turns by −φ against the
            // lattice, whose frame the block and its faces keep (the far-field boundary does
            // not care for the block's shape).
            let unit = opening.solve(1.0, t.lambda);
            let phi = spec.lattice.orientation_deg.to_radians();
            let top_mid = unit.displacement_xy(0.0, b / 2.0)[1].abs();
            let scale = if top_mid > 0.0 { v / top_mid } else { 0.0 };
            let rules: Vec<BcRule> = faces
                .iter()
                .map(|&(s, _, _)| {
                    let p = lat.position(s);
                    let u = unit.displacement_turned(p[0] - c[0], p[1] - c[1], phi);
                    BcRule {
                        x: Dof::Velocity(scale * u[0]),
                        y: Dof::Velocity(scale * u[1]),
                    }
                })
                .collect();
            if rules.len() > u16::MAX as usize {
                return Err(SpecError::single(
                    "particle_size_mm",
                    format!(
                        "the block's faces hold {} particles, more than the far-field boundary takes ({}); use a larger particle_size_mm or a smaller block_size_mm",
                        rules.len(),
                        u16::MAX
                    ),
                ));
            }
            let index: std::collections::HashMap<usize, u16> = faces
                .iter()
                .enumerate()
                .map(|(k, &(s, _, _))| (s, k as u16))
                .collect();
            model.set_bcs(rules, |s| index.get(&s).copied());
            // The faces' mean stresses per unit far field, at the rows and columns the face
            // particles sit on: what turns a face's reaction into the far field it carries.
            let top_y = lat.position(faces.iter().map(|f| f.0).max().unwrap())[1] - c[1];
            let right_x = faces
                .iter()
                .map(|f| lat.position(f.0)[0] - c[0])
                .fold(f64::MIN, f64::max);
            let [fv, fh, fs] = unit.face_means(b / 2.0, top_y, right_x, phi);
            // The far field in the lattice's frame (compression positive), R diag(λ, 1) Rᵀ.
            let (cp, sp) = (libm::cos(phi), libm::sin(phi));
            let f = [
                t.lambda * cp * cp + sp * sp,
                t.lambda * sp * sp + cp * cp,
                (t.lambda - 1.0) * cp * sp,
            ];
            far_field = Some(FarField {
                per_face_mean: [
                    f[0] / fh,
                    f[1] / fv,
                    if fs.abs() > 1e-9 { f[2] / fs } else { 1.0 },
                ],
                orientation_rad: phi,
            });
            None
        }
    };
    let face_of: std::collections::HashMap<u32, (usize, usize)> = faces
        .iter()
        .map(|&(s, xk, yk)| (s as u32, (xk, yk)))
        .collect();
    let top = slots_where(&model, |s, _| {
        face_of.get(&(s as u32)).is_some_and(|f| f.1 == 2)
    });
    let right = slots_where(&model, |s, _| {
        face_of.get(&(s as u32)).is_some_and(|f| f.0 == 2)
    });
    let top_shear = SlotSet {
        slots: top.clone(),
        axis: 0,
        sign: 1.0,
    };
    let area = b * spec.thickness_m();
    let probes = Probes {
        applied: SlotSet {
            slots: top.clone(),
            axis: 1,
            sign: 1.0,
        },
        reaction: SlotSet {
            slots: top.clone(),
            axis: 1,
            sign: 1.0,
        },
        load_point: SlotSet {
            slots: top,
            axis: 1,
            sign: 1.0,
        },
        horizontal: Some(SlotSet {
            slots: right,
            axis: 0,
            sign: 1.0,
        }),
        stress_area_m2: area,
        ring: Some(RingWatch {
            orientation_rad: spec.lattice.orientation_deg.to_radians(),
            ..RingWatch::new(c, ri, ro, 0, spec.particle_size_mm * mm)
        }),
        stress_ratio,
        far_field,
        top_shear: Some(top_shear),
        ..Default::default()
    };
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v,
        plane: spec.plane(),
    })
}

/// The lining and `rock_annulus_mm` of rock in a disc, the infinite rock beyond as the
/// exterior's forces on the disc's outermost particles.
fn build_in_exterior_rock(spec: &Spec, t: &LiningInRockSpec) -> Result<Built, SpecError> {
    let mm = 1e-3;
    let (ri, ro) = (
        t.inner_radius_mm * mm,
        (t.inner_radius_mm + t.lining_thickness_mm) * mm,
    );
    let rb = ro + t.rock_annulus_mm * mm;
    let d = spec.particle_size_mm * mm;
    // A margin of a particle around the disc, so that its edge is the disc's, not the box's.
    let half = rb + d;
    let c = [half, half];
    let bbox = [0.0, 0.0, 2.0 * half, 2.0 * half];
    let rock_shape = Shape::Circle {
        cx: c[0],
        cy: c[1],
        r: rb,
    };
    let (mut model, mats, rock_m) = ring_in_rock(spec, t, c, bbox, rock_shape)?;
    let lat = model.lattice.clone();
    // The disc's outermost particles: rock, in the outer half of the annulus, with a bond missing.
    let ring_sites: Vec<(u32, f64, f64)> = lat
        .particles()
        .filter_map(|s| {
            let p = lat.position(s);
            let (x, y) = (p[0] - c[0], p[1] - c[1]);
            let outer = libm::hypot(x, y) > 0.5 * (ro + rb);
            let open = (0..6).any(|k| !lat.has_bond(s, k));
            (outer && open).then_some((s as u32, x, y))
        })
        .collect();
    if ring_sites.len() < 16 || ring_sites.len() > u16::MAX as usize {
        return Err(SpecError::single(
            "particle_size_mm",
            format!(
                "the rock's outer ring holds {} particles; the exterior boundary takes 16 to {}: change particle_size_mm or scenario.rock_annulus_mm",
                ring_sites.len(),
                u16::MAX
            ),
        ));
    }
    let plane = spec.plane();
    let lining = spec.material.resolve();
    let rock = PlaneElastic::new(rock_m.youngs_modulus_pa, rock_m.poisson_ratio, plane);
    // The rate: σ_v grows as fast as it would in the far-field block of `block_size_mm` whose top
    // face's middle moves at the scenario's velocity (the same in-situ stress rate either way).
    let opening = LinedOpening {
        inner_radius_m: ri,
        outer_radius_m: ro,
        lining: PlaneElastic::new(lining.youngs_modulus_pa, lining.poisson_ratio, plane),
        rock,
    };
    let top_mid = opening
        .solve(1.0, t.lambda)
        .displacement_xy(0.0, 0.5 * t.block_size_mm * mm)[1]
        .abs();
    let v = t.load_velocity_mm_s * mm;
    let pa_per_s = if top_mid > 0.0 { v / top_mid } else { 0.0 };
    let phi = spec.lattice.orientation_deg.to_radians();
    let exterior = ExteriorRock::new(
        &ring_sites,
        rock,
        t.lambda,
        phi,
        spec.thickness_m(),
        pa_per_s,
    );
    let index: std::collections::HashMap<usize, u16> = ring_sites
        .iter()
        .enumerate()
        .map(|(k, r)| (r.0 as usize, k as u16))
        .collect();
    model.set_bcs(exterior.rules(), |s| index.get(&s).copied());
    // The load the rock puts through the disc's top and right halves (N): what the curve's load
    // column reads; the in-situ stresses are the far field itself.
    let half_of = |axis: usize| {
        slots_where(&model, |s, _| {
            let p = lat.position(s);
            p[axis] > c[axis]
        })
    };
    let (top, right) = (half_of(1), half_of(0));
    let at = |slots: &Vec<usize>, axis: usize| SlotSet {
        slots: slots.clone(),
        axis,
        sign: 1.0,
    };
    let probes = Probes {
        applied: at(&top, 1),
        reaction: at(&top, 1),
        load_point: at(&top, 1),
        horizontal: Some(at(&right, 0)),
        stress_area_m2: 2.0 * exterior.radius_m * spec.thickness_m(),
        ring: Some(RingWatch {
            orientation_rad: phi,
            ..RingWatch::new(c, ri, ro, 0, d)
        }),
        exterior: Some(exterior),
        ..Default::default()
    };
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v,
        plane,
    })
}
