//! Scenarios: each turns a spec into a ready model with its probes.
//!
//! - `uniaxial`: a block on rollers pulled (or pushed) from the top face.
//! - `three_point_bending`: the notched beam, one support fixed, the other a roller, the load pad
//!   driven down at mid-span.
//! - `lining_test`: a ring pressed from the crown, the invert supported (Fig. 14b).
//! - `lining_in_rock`: a ring in an elastic rock block whose faces are driven inward, horizontal
//!   over vertical velocity λ (Fig. 14c).

use crate::closed_form::{LinedOpening, PlaneElastic};
use crate::cluster::{ClusterTable, Fade};
use crate::geometry::{Geometry, Region, Shape};
use crate::heterogeneity::{place_aggregates, weibull, Uniform};
use crate::lattice::{Lattice, ABSENT};
use crate::law::Envelope;
use crate::material::{MacroMaterial, Plane};
use crate::model::{BcRule, BondClass, Dof, Model};
use crate::params::{micro_params, stiffness_half, QuasiBrittleFactors};
use crate::probe::{Pair, RingWatch, SlotSet};
use crate::spec::{InSituBoundary, LawSpec, ScenarioSpec, Spec, SpecError, UniaxialMode};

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
}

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

pub struct Built {
    pub model: Model,
    pub probes: Probes,
    pub materials: Vec<LatticeMaterial>,
    /// Reference loading speed (m/s) of the scenario, for the summary.
    pub load_velocity_m_s: f64,
    /// Plane used.
    pub plane: Plane,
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
        ScenarioSpec::Uniaxial(_) => build_uniaxial(spec),
        ScenarioSpec::ThreePointBending(_) => build_beam(spec),
        ScenarioSpec::LiningTest(_) => build_lining_test(spec),
        ScenarioSpec::LiningInRock(_) => build_lining_in_rock(spec),
    }
}

fn build_uniaxial(spec: &Spec) -> Result<Built, SpecError> {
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
    let notches: Vec<Shape> = if u.notch_depth_mm > 0.0 {
        // Between the two rows nearest to mid-height (the rows are centred in the box as
        // `Lattice::build` places them), so that no particle sits on the cut.
        let hl = d * 3f64.sqrt() / 2.0;
        let nrows = ((h / hl).round() as usize).max(1);
        let first_y = (h - (nrows as f64 - 1.0) * hl) / 2.0;
        let j = ((h / 2.0 - first_y) / hl).floor();
        let y = first_y + (j + 0.5) * hl;
        let a = u.notch_depth_mm * 1e-3;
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
    } else {
        Vec::new()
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
    let rules = vec![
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
    ];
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
    // the nominal width. Each bond crossing a horizontal line carries the stress over D/2.
    let jmid = nearest_in(&lat, [w / 2.0, h / 2.0], |_| true)
        .map(|s| row_of(&lat, s))
        .unwrap();
    let crossing: u32 = (jmid * lat.nx..(jmid + 1) * lat.nx)
        .map(|s| (lat.bond_present[s] >> 1 & 0b11).count_ones())
        .sum();
    let width_eff = crossing as f64 * lat.d / 2.0;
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
    let probes = Probes {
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
        section_m2: width_eff * spec.thickness_m(),
        ..Default::default()
    };
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v.abs(),
        plane: spec.plane(),
    })
}

fn build_beam(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::ThreePointBending(b) = &spec.scenario else {
        unreachable!()
    };
    let mm = 1e-3;
    let (l, dep, span) = (b.length_mm * mm, b.depth_mm * mm, b.span_mm * mm);
    let (nd, nw) = (b.notch_depth_mm * mm, b.notch_width_mm * mm);
    let d = spec.particle_size_mm * mm;
    let bbox = [0.0, 0.0, l, dep];
    let beam = Shape::Rect {
        x0: 0.0,
        y0: 0.0,
        x1: l,
        y1: dep,
    };
    let notch = Shape::Rect {
        x0: l / 2.0 - nw / 2.0,
        y0: -d,
        x1: l / 2.0 + nw / 2.0,
        y1: nd,
    };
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
        let mut plate = mats[0].clone();
        plate.name = "bearing".into();
        plate.normal = Envelope::ELASTIC;
        plate.shear = Envelope::ELASTIC;
        plate.macro_.elastic = true;
        mats.push(plate);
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
    let rules = vec![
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
            y: Dof::Velocity(-v),
        },
    ];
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
    let probes = Probes {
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
            base_m: lat.position(gb)[0] - lat.position(ga)[0],
        }),
        lattice_ligament: lattice_ligament(&lat, l / 2.0),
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

fn build_lining_test(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::LiningTest(t) = &spec.scenario else {
        unreachable!()
    };
    let mm = 1e-3;
    let (ri, ro) = (
        t.inner_radius_mm * mm,
        (t.inner_radius_mm + t.lining_thickness_mm) * mm,
    );
    let d = spec.particle_size_mm * mm;
    let c = [ro, ro];
    let bbox = [0.0, 0.0, 2.0 * ro, 2.0 * ro];
    let ring = Shape::Annulus {
        cx: c[0],
        cy: c[1],
        r_in: ri,
        r_out: ro,
    };
    let (mats, aggs) = concrete_materials(
        spec,
        &ring,
        bbox,
        std::f64::consts::PI * (ro * ro - ri * ri),
        &[],
    );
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
    let in_arc = |s: usize, centre: f64, half: f64| {
        let a = polar(s).1;
        let diff = (a - centre + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        diff.abs() <= half
    };
    let half_pi = std::f64::consts::FRAC_PI_2;
    let invert = nearest_in(&lat, [c[0], c[1] - ro], |_| true).unwrap();
    let rules = vec![
        BcRule {
            x: Dof::Free,
            y: Dof::Velocity(-v),
        },
        BcRule {
            x: Dof::Free,
            y: Dof::Fixed,
        },
        BcRule {
            x: Dof::Fixed,
            y: Dof::Fixed,
        },
    ];
    model.set_bcs(rules, |s| {
        if s == invert {
            Some(2)
        } else if outer(s) && in_arc(s, half_pi, pad) {
            Some(0)
        } else if outer(s) && in_arc(s, -half_pi, support) {
            Some(1)
        } else {
            None
        }
    });
    let load = slots_with_rule(&model, 0);
    let supports = slots_where(&model, |_, r| r >= 1);
    let width = 2.0 * ro * libm::sin(pad);
    let probes = Probes {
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
        stress_area_m2: width * spec.thickness_m(),
        ring: Some(RingWatch::new(c, ri, ro, 0, d)),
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

fn build_lining_in_rock(spec: &Spec) -> Result<Built, SpecError> {
    let ScenarioSpec::LiningInRock(t) = &spec.scenario else {
        unreachable!()
    };
    let mm = 1e-3;
    let (ri, ro) = (
        t.inner_radius_mm * mm,
        (t.inner_radius_mm + t.lining_thickness_mm) * mm,
    );
    let b = t.block_size_mm * mm;
    let c = [b / 2.0, b / 2.0];
    let bbox = [0.0, 0.0, b, b];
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
        regions: vec![
            Region::solid(
                Shape::Rect {
                    x0: 0.0,
                    y0: 0.0,
                    x1: b,
                    y1: b,
                },
                rock_idx,
            ),
            Region::solid(ring, 0),
        ],
    };
    geom.regions.extend(aggs);
    geom.regions.push(Region::cut(Shape::Circle {
        cx: c[0],
        cy: c[1],
        r: ri,
    }));
    let (mut model, mats) = assemble(spec, &geom, bbox, mats)?;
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
    let _ = ABSENT;
    Ok(Built {
        model,
        probes,
        materials: mats,
        load_velocity_m_s: v,
        plane: spec.plane(),
    })
}
