//! Scenarios: each turns a spec into a ready model with its probes, one file each:
//!
//! - `uniaxial`: a block on rollers pulled (or pushed) from the top face.
//! - `beam` (`three_point_bending`): the notched beam, one support fixed, the other a roller, the
//!   load pad driven down at mid-span.
//! - `lining_test`: a ring pressed from the crown, the invert supported (Fig. 14b).
//! - `lining_in_rock`: a ring in an elastic rock block whose faces are driven inward with
//!   σ_h / σ_v = λ (Fig. 14c).
//!
//! - `irregular`: the same specimens on the irregular lattice (the uniaxial block and the beam so far).
//!
//! Here what they share: the lattice's materials and bond classes (`assemble`), the probes,
//! and finding particles and boundary slots.

mod beam;
pub mod irregular;
mod lining_in_rock;
mod lining_test;
mod uniaxial;

pub use beam::{lattice_ligament, LatticeLigament};
pub use lining_in_rock::{in_situ_rules, FarField, StressRatio};

use crate::cluster::{ClusterTable, Fade};
use crate::geometry::{Geometry, Region, Shape};
use crate::heterogeneity::{place_aggregates, weibull, Uniform};
use crate::lattice::Lattice;
use crate::law::Envelope;
use crate::material::{MacroMaterial, Plane};
use crate::model::{BondClass, Model};
use crate::params::{micro_params, stiffness_half, QuasiBrittleFactors};
use crate::probe::{Pair, RingWatch, SlotSet};
use crate::spec::{LawSpec, ScenarioSpec, Spec, SpecError};

/// A material as the lattice uses it: elastic constants and failure envelopes.
#[derive(Clone, Debug)]
pub struct LatticeMaterial {
    pub name: String,
    pub macro_: MacroMaterial,
    pub normal: Envelope,
    pub shear: Envelope,
}

/// What each scenario measures.
#[derive(Clone, Debug, Default)]
pub struct Probes {
    /// The prescribed-velocity particles where the load goes in (applied load).
    pub applied: SlotSet,
    /// The supports whose reaction is the reported load.
    pub reaction: SlotSet,
    /// Load-point displacement (positive along the load).
    pub load_point: SlotSet,
    pub cmod: Option<Pair>,
    pub gauge: Option<Pair>,
    /// Uniaxial: axial and lateral strain gauges and the cross-section (m²).
    pub axial: Option<Pair>,
    pub lateral: Option<Pair>,
    pub section_m2: f64,
    /// Linings: the boundary stress is the reaction over this area (m²).
    pub stress_area_m2: f64,
    /// Lining in rock: horizontal in-situ stress from these slots.
    pub horizontal: Option<SlotSet>,
    pub ring: Option<RingWatch>,
    /// Beam: the ligament as the lattice cut it (see [`lattice_ligament`]).
    pub lattice_ligament: Option<LatticeLigament>,
    /// Lining in rock: how the boundary holds σ_h / σ_v at λ.
    pub stress_ratio: Option<StressRatio>,
    /// Lining in rock with the far-field boundary: how the faces' reactions read as the far field.
    pub far_field: Option<FarField>,
    /// Lining in rock: the top face's reaction across it (the shear a turned far field puts on it).
    pub top_shear: Option<SlotSet>,
    /// Lining in rock with the exterior boundary: the rock beyond the modelled disc.
    pub exterior: Option<crate::exterior::ExteriorRock>,
}

pub struct Built {
    pub model: Model,
    pub probes: Probes,
    pub materials: Vec<LatticeMaterial>,
    /// Reference loading speed (m/s) of the scenario, for the summary.
    pub load_velocity_m_s: f64,
    /// Plane used.
    pub plane: Plane,
}

/// What a scenario puts around its lattice, whichever lattice: the probes (in its boundary slots
/// and particles), the materials, the loading speed and the plane.
pub struct Setup {
    pub probes: Probes,
    pub materials: Vec<LatticeMaterial>,
    /// Reference loading speed (m/s) of the scenario, for the summary.
    pub load_velocity_m_s: f64,
    pub plane: Plane,
}

impl Built {
    /// The regular lattice's model, and the rest.
    pub fn into_parts(self) -> (Model, Setup) {
        let setup = Setup {
            probes: self.probes,
            materials: self.materials,
            load_velocity_m_s: self.load_velocity_m_s,
            plane: self.plane,
        };
        (self.model, setup)
    }
}

pub use crate::spec::default_stop;

fn material_envelopes(
    spec: &Spec,
    name: &str,
    m: &MacroMaterial,
    strength_ratio: f64,
) -> LatticeMaterial {
    let d = spec.particle_size_mm * 1e-3;
    let (normal, shear) = if m.elastic {
        (Envelope::ELASTIC, Envelope::ELASTIC)
    } else {
        match &spec.law {
            LawSpec::Brittle(b) => (
                Envelope::brittle(b.u_ultimate_mm * 1e-3 * strength_ratio),
                b.u_shear_ultimate_mm
                    .map(|u| Envelope::brittle(u * 1e-3 * strength_ratio))
                    .unwrap_or(Envelope::ELASTIC),
            ),
            LawSpec::QuasiBrittle(q) => {
                let mut mm = *m;
                mm.tensile_strength_pa *= strength_ratio;
                let f = QuasiBrittleFactors {
                    gamma: q.gamma,
                    theta: q.theta,
                    xi: q.xi,
                };
                let p = micro_params(&mm, d, &f);
                let mut env = Envelope::quasi_brittle(p.u_ultimate_m, p.delta1, p.delta2);
                if q.energy_regularised {
                    env = regularise(env, &mm, spec.plane(), d, spec.thickness_m());
                }
                (
                    env,
                    if q.shear_damage {
                        env
                    } else {
                        Envelope::ELASTIC
                    },
                )
            }
        }
    };
    LatticeMaterial {
        name: name.to_string(),
        macro_: *m,
        normal,
        shear,
    }
}

/// Rescale the softening branch so that a straight crack dissipates G_F per unit area.
///
/// A straight crack along the lattice rows cuts the NE and NW bonds of one row: 2 bonds per D of
/// length, each taken through its whole envelope (its normal deformation reaches u′ whatever its
/// angle), so it dissipates 2 k_n A / (D t) per area, with A the area under the envelope per unit
/// stiffness. With the paper's law that is 1.17 G_F for C20 at ν = 0.2 (docs/equations.md's estimate
/// (4/3)·γ/(1 − ν) gives 1.33; measured on a notched tension block: 1.17, docs/model.md). Only the
/// elastic part is tied to the particle size, so the post-peak deformations are stretched or
/// shrunk about the peak by the factor that brings the total to G_F. A crack across the rows cuts
/// 4/√3 bonds per D instead (15% more): a regular lattice's fracture energy depends on the crack's
/// direction.
fn regularise(env: Envelope, m: &MacroMaterial, plane: Plane, d: f64, thickness: f64) -> Envelope {
    let kn = 2.0 * stiffness_half(m.youngs_modulus_pa, m.poisson_ratio, plane, thickness).0;
    let u1 = env.delta1 * env.u_ultimate_m;
    let u2 = env.delta2 * env.u_ultimate_m;
    let uu = env.u_ultimate_m;
    // Energy under the envelope (per unit stiffness): elastic triangle + softening trapezoids.
    let elastic = 0.5 * u1 * u1;
    let soft = 0.5 * (1.0 + crate::params::BETA) * u1 * (u2 - u1)
        + 0.5 * crate::params::BETA * u1 * (uu - u2);
    let target = m.fracture_energy_n_m * d * thickness / (2.0 * kn);
    let c = ((target - elastic) / soft).max(1e-3);
    let u2n = u1 + c * (u2 - u1);
    let uun = u1 + c * (uu - u1);
    Envelope::quasi_brittle(uun, u1 / uun, u2n / uun)
}

/// Bond classes for every pair of materials: sum-of-halves stiffness, the weaker one's law; then
/// the void class of missing bonds.
fn bond_classes(mats: &[LatticeMaterial], plane: Plane, thickness: f64) -> Vec<BondClass> {
    let n = mats.len();
    let mut classes = Vec::with_capacity(n * n);
    for a in mats {
        for b in mats {
            let (ha_n, ha_s) = stiffness_half(
                a.macro_.youngs_modulus_pa,
                a.macro_.poisson_ratio,
                plane,
                thickness,
            );
            let (hb_n, hb_s) = stiffness_half(
                b.macro_.youngs_modulus_pa,
                b.macro_.poisson_ratio,
                plane,
                thickness,
            );
            let weaker = if a.normal.u_peak() <= b.normal.u_peak() {
                a
            } else {
                b
            };
            classes.push(BondClass {
                kn: ha_n + hb_n,
                ks: ha_s + hb_s,
                normal: weaker.normal,
                shear: weaker.shear,
            });
        }
    }
    // The void class of missing bonds (`assemble`), last.
    classes.push(BondClass {
        kn: 0.0,
        ks: 0.0,
        normal: Envelope::ELASTIC,
        shear: Envelope::ELASTIC,
    });
    classes
}

/// Build lattice, classes, masses and heterogeneity for a geometry; BCs are set by the caller.
fn assemble(
    spec: &Spec,
    geom: &Geometry,
    bbox: [f64; 4],
    mats: Vec<LatticeMaterial>,
) -> Result<(Model, Vec<LatticeMaterial>), SpecError> {
    let d = spec.particle_size_mm * 1e-3;
    let thickness = spec.thickness_m();
    let plane = spec.plane();
    let lat = Lattice::build(geom, d, bbox);
    if lat.count_particles() < 16 {
        return Err(SpecError::single(
            "particle_size_mm",
            format!(
                "the specimen holds only {} particles; use a smaller particle size",
                lat.count_particles()
            ),
        ));
    }
    let ns = lat.sites();
    let nm = mats.len();
    // A missing bond (to no particle, across a notch or an opening) is of the void class, which
    // has no stiffness: stored broken, it carries nothing in tension, and being of no material,
    // nothing in compression either when crack closure makes broken bonds carry contact.
    let void = (nm * nm) as u8;
    let mut bond_class = vec![void; 3 * ns];
    let mut zeta = vec![1f32; 3 * ns];
    let mut weib = spec
        .heterogeneity
        .weibull_m
        .map(|m| (Uniform::new(spec.seed, 1), m));
    for s in 0..ns {
        for k in 0..3 {
            if lat.bond_present[s] & (1 << k) == 0 {
                continue;
            }
            let t = lat.neighbour(s, k);
            let (a, b) = (lat.site_material[s] as usize, lat.site_material[t] as usize);
            bond_class[k * ns + s] = (a * nm + b) as u8;
            if let Some((u, m)) = weib.as_mut() {
                zeta[k * ns + s] = weibull(u.next_f64(), *m) as f32;
            }
        }
    }
    let cell_area = d * d * 3f64.sqrt() / 2.0;
    let model = Model {
        thickness_m: thickness,
        classes: bond_classes(&mats, plane, thickness),
        bond_class,
        zeta,
        mass: mats
            .iter()
            .map(|m| m.macro_.density_kg_m3 * cell_area * thickness)
            .collect(),
        bc_rules: Vec::new(),
        bc_slot: Vec::new(),
        bc_sites: Vec::new(),
        table: ClusterTable::new(d),
        fade: Fade::new(
            spec.solver.cluster_exit_damage,
            spec.solver.cluster_fade_width,
        ),
        bond_kinematics: spec.solver.bond_kinematics,
        shear_force: spec.solver.shear_force,
        contact: {
            let (closure, friction) = spec.law.contact();
            crate::model::Contact { closure, friction }
        },
        lattice: lat,
    };
    Ok((model, mats))
}

/// Mortar (and, with aggregates, aggregate) materials and the aggregate regions.
fn concrete_materials(
    spec: &Spec,
    solid: &Shape,
    bbox: [f64; 4],
    area: f64,
    avoid: &[Shape],
) -> (Vec<LatticeMaterial>, Vec<Region>) {
    let m = spec.material.resolve();
    let mut mats = vec![material_envelopes(spec, "concrete", &m, 1.0)];
    let mut regions = Vec::new();
    if let Some(a) = &spec.heterogeneity.aggregates {
        mats[0].name = "mortar".into();
        mats.push(material_envelopes(spec, "aggregate", &m, a.strength_ratio));
        let dia = a.diameter_mm * 1e-3;
        let centres = place_aggregates(spec.seed, bbox, area, dia, a.area_fraction, |x, y, r| {
            // Whole aggregate inside the specimen and clear of cut-outs.
            let ring = (0..8).all(|q| {
                let t = q as f64 * std::f64::consts::FRAC_PI_4;
                solid.contains(x + r * libm::cos(t), y + r * libm::sin(t))
            });
            ring && avoid.iter().all(|c| {
                !c.crosses([x - r, y], [x + r, y])
                    && !c.crosses([x, y - r], [x, y + r])
                    && !c.contains(x, y)
            })
        });
        for c in centres {
            regions.push(Region::solid(
                Shape::Circle {
                    cx: c[0],
                    cy: c[1],
                    r: dia / 2.0,
                },
                1,
            ));
        }
    }
    (mats, regions)
}

fn nearest_in(lat: &Lattice, p: [f64; 2], pred: impl Fn(usize) -> bool) -> Option<usize> {
    lat.particles().filter(|&s| pred(s)).min_by(|&a, &b| {
        let da = dist2(lat.position(a), p);
        let db = dist2(lat.position(b), p);
        da.partial_cmp(&db).unwrap().then(a.cmp(&b))
    })
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn row_of(lat: &Lattice, s: usize) -> usize {
    s / lat.nx
}

/// Lowest and highest rows holding particles.
fn row_range(lat: &Lattice) -> (usize, usize) {
    let rows: Vec<usize> = lat.particles().map(|s| row_of(lat, s)).collect();
    (*rows.iter().min().unwrap(), *rows.iter().max().unwrap())
}

fn slots_with_rule(model: &Model, rule: u16) -> Vec<usize> {
    model
        .bc_sites
        .iter()
        .enumerate()
        .filter(|(_, &(_, r))| r == rule)
        .map(|(k, _)| k)
        .collect()
}

fn slots_where(model: &Model, pred: impl Fn(usize, u16) -> bool) -> Vec<usize> {
    model
        .bc_sites
        .iter()
        .enumerate()
        .filter(|(_, &(s, r))| pred(s as usize, r))
        .map(|(k, _)| k)
        .collect()
}

pub fn build(spec: &Spec) -> Result<Built, SpecError> {
    match &spec.scenario {
        ScenarioSpec::Uniaxial(_) => uniaxial::build_uniaxial(spec),
        ScenarioSpec::ThreePointBending(_) => beam::build_beam(spec),
        ScenarioSpec::LiningTest(_) => lining_test::build_lining_test(spec),
        ScenarioSpec::LiningInRock(_) => lining_in_rock::build_lining_in_rock(spec),
    }
}
