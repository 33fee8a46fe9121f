//! The specimen and how it is loaded: one of four scenarios, each with its geometry.

use super::check::{check_material, Checker};
use super::material::MaterialSpec;
use crate::material::{Grade, Plane};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ScenarioSpec {
    Uniaxial(UniaxialSpec),
    ThreePointBending(BeamSpec),
    LiningTest(LiningTestSpec),
    LiningInRock(LiningInRockSpec),
}

impl ScenarioSpec {
    pub fn kind(&self) -> &'static str {
        match self {
            ScenarioSpec::Uniaxial(_) => "uniaxial",
            ScenarioSpec::ThreePointBending(_) => "three_point_bending",
            ScenarioSpec::LiningTest(_) => "lining_test",
            ScenarioSpec::LiningInRock(_) => "lining_in_rock",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum UniaxialMode {
    #[default]
    Tension,
    Compression,
}

/// A virtual lab test on a rectangular block: the bottom face on rollers, the top face pulled or pushed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UniaxialSpec {
    pub width_mm: f64,
    pub height_mm: f64,
    pub thickness_mm: f64,
    pub mode: UniaxialMode,
    pub load_velocity_mm_s: f64,
    /// Depth of two line notches cut into the side faces between the two rows of particles
    /// nearest to mid-height (mm); 0 = none. They make the crack of a tension test run straight
    /// across the ligament between their tips (the reference for `energy_regularised`).
    pub notch_depth_mm: f64,
    /// The pulled face is held horizontally too (glued platens) instead of on rollers: after a
    /// crack has formed the two halves cannot slide past each other.
    pub clamped: bool,
}

impl Default for UniaxialSpec {
    fn default() -> Self {
        UniaxialSpec {
            width_mm: 100.0,
            height_mm: 200.0,
            thickness_mm: 100.0,
            mode: UniaxialMode::Tension,
            load_velocity_mm_s: 10.0,
            notch_depth_mm: 0.0,
            clamped: false,
        }
    }
}

/// The paper's notched beam (Dong et al. 2016 geometry, docs/equations.md defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeamSpec {
    pub length_mm: f64,
    pub depth_mm: f64,
    pub span_mm: f64,
    pub notch_depth_mm: f64,
    pub notch_width_mm: f64,
    pub thickness_mm: f64,
    pub load_velocity_mm_s: f64,
    /// Strain gauge centre above the notch tip (mm).
    pub gauge_offset_mm: f64,
    /// Strain gauge base length (mm).
    pub gauge_length_mm: f64,
    /// Radius of the elastic zones around the supports and the load pad (mm), standing for the
    /// steel bearing plates of a lab test so that the beam does not crush locally; default 1.5 D.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bearing_radius_mm: Option<f64>,
}

impl Default for BeamSpec {
    fn default() -> Self {
        BeamSpec {
            length_mm: 500.0,
            depth_mm: 100.0,
            span_mm: 400.0,
            notch_depth_mm: 40.0,
            notch_width_mm: 2.0,
            thickness_mm: 100.0,
            load_velocity_mm_s: 1.0,
            gauge_offset_mm: 10.0,
            gauge_length_mm: 20.0,
            bearing_radius_mm: None,
        }
    }
}

/// A concrete ring loaded from the top, bottom fixed (the paper's Section 4, Fig. 14b).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiningTestSpec {
    pub inner_radius_mm: f64,
    pub lining_thickness_mm: f64,
    /// Out-of-plane length of the lining segment (mm).
    pub thickness_mm: f64,
    pub load_velocity_mm_s: f64,
    /// Half-angle of the loading pad at the crown (degrees).
    pub pad_half_angle_deg: f64,
    /// Half-angle of the support at the invert (degrees); default: the pad's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub support_half_angle_deg: Option<f64>,
}

impl Default for LiningTestSpec {
    fn default() -> Self {
        LiningTestSpec {
            inner_radius_mm: 2700.0,
            lining_thickness_mm: 300.0,
            thickness_mm: 1000.0,
            load_velocity_mm_s: 5.0,
            pad_half_angle_deg: 8.0,
            support_half_angle_deg: None,
        }
    }
}

/// A concrete ring in an elastic rock block, outer boundaries driven inward (Section 4, Fig. 14c).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiningInRockSpec {
    pub inner_radius_mm: f64,
    pub lining_thickness_mm: f64,
    /// Side of the square rock block (mm).
    pub block_size_mm: f64,
    pub thickness_mm: f64,
    /// λ = σ_h / σ_v, the ratio of the horizontal to the vertical in-situ stress.
    pub lambda: f64,
    /// Velocity of the faces of the major in-situ stress (mm/s); with `far_field`, of the top
    /// face's middle.
    pub load_velocity_mm_s: f64,
    pub rock: MaterialSpec,
    /// How the block's faces are driven (docs/model.md, "Lining in rock").
    pub boundary: InSituBoundary,
    /// With `exterior`: the rock modelled around the lining (mm of rock beyond its outer face);
    /// the rock beyond is the exterior's.
    pub rock_annulus_mm: f64,
}

/// The lining in rock's outer boundary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InSituBoundary {
    /// Every face particle moves as the infinite rock around the elastic lined opening would
    /// under far-field stresses p_v and λ p_v (`closed_form`): the block answers as an infinite
    /// one while the lining is elastic, whatever its size.
    FarField,
    /// Each face moves as a whole, inward on rollers, the minor faces' speed adjusted from the
    /// reactions to hold σ_h / σ_v at λ (the paper's velocity boundary): the hole softens a
    /// finite block, so the lining feels more than the faces' stress (1.8× at 15 m).
    Uniform,
    /// No block: the lattice holds the lining and `rock_annulus_mm` of rock, and the infinite
    /// elastic rock beyond pulls on the annulus's outermost particles with its far field and its
    /// own stiffness (`src/exterior.rs`). σ_v and σ_h = λ σ_v are the far field itself, driven
    /// at the rate the far-field block of `block_size_mm` would see; the rock beyond stays
    /// elastic while the lining cracks. The default: it needs no block-size study and, with
    /// the elastic start, is the fastest (docs/model.md, "Lining in rock").
    #[default]
    Exterior,
}

impl Default for LiningInRockSpec {
    fn default() -> Self {
        LiningInRockSpec {
            inner_radius_mm: 2700.0,
            lining_thickness_mm: 300.0,
            block_size_mm: 15000.0,
            thickness_mm: 1000.0,
            lambda: 1.0,
            load_velocity_mm_s: 5.0,
            rock: MaterialSpec {
                grade: Some(Grade::Granite),
                ..MaterialSpec::empty()
            },
            boundary: InSituBoundary::Exterior,
            rock_annulus_mm: 1000.0,
        }
    }
}

impl ScenarioSpec {
    /// The geometry's fields; `d` is the particle size (mm), which must fit the specimen.
    pub(super) fn check(&self, c: &mut Checker, d: f64, plane: Plane) {
        match self {
            ScenarioSpec::Uniaxial(s) => {
                c.range("scenario.width_mm", s.width_mm, 0.0, 1e6, false, "mm");
                c.range("scenario.height_mm", s.height_mm, 0.0, 1e6, false, "mm");
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                c.range(
                    "scenario.notch_depth_mm",
                    s.notch_depth_mm,
                    0.0,
                    0.4 * s.width_mm.max(0.0),
                    true,
                    "mm (each side; at most 0.4 × width_mm)",
                );
                if d.is_finite() && d > 0.0 && (s.width_mm < 4.0 * d || s.height_mm < 4.0 * d) {
                    c.err(
                    "particle_size_mm",
                    format!("the block must be at least 4 particles wide and high: particle_size_mm ≤ {}", s.width_mm.min(s.height_mm) / 4.0),
                );
                }
            }
            ScenarioSpec::ThreePointBending(s) => {
                c.range("scenario.length_mm", s.length_mm, 0.0, 1e6, false, "mm");
                c.range("scenario.depth_mm", s.depth_mm, 0.0, 1e6, false, "mm");
                c.range(
                    "scenario.span_mm",
                    s.span_mm,
                    0.0,
                    s.length_mm.max(0.0),
                    false,
                    "mm (at most length_mm)",
                );
                c.range(
                    "scenario.notch_depth_mm",
                    s.notch_depth_mm,
                    0.0,
                    0.9 * s.depth_mm.max(0.0),
                    true,
                    "mm (at most 0.9 × depth_mm)",
                );
                c.range(
                    "scenario.notch_width_mm",
                    s.notch_width_mm,
                    0.0,
                    0.2 * s.span_mm.max(0.0),
                    true,
                    "mm (at most 0.2 × span_mm)",
                );
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                c.range(
                    "scenario.gauge_offset_mm",
                    s.gauge_offset_mm,
                    0.0,
                    (s.depth_mm - s.notch_depth_mm).max(0.0),
                    true,
                    "mm (inside the ligament)",
                );
                c.range(
                    "scenario.gauge_length_mm",
                    s.gauge_length_mm,
                    0.0,
                    s.span_mm.max(0.0),
                    false,
                    "mm",
                );
                if d.is_finite() && d > 0.0 && s.depth_mm - s.notch_depth_mm < 3.0 * d {
                    c.err(
                    "particle_size_mm",
                    format!(
                        "the ligament above the notch must hold at least 3 particles: particle_size_mm ≤ {:.3}",
                        (s.depth_mm - s.notch_depth_mm) / 3.0
                    ),
                );
                }
            }
            ScenarioSpec::LiningTest(s) => {
                c.range(
                    "scenario.inner_radius_mm",
                    s.inner_radius_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.lining_thickness_mm",
                    s.lining_thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                c.range(
                    "scenario.pad_half_angle_deg",
                    s.pad_half_angle_deg,
                    0.0,
                    45.0,
                    false,
                    "degrees",
                );
                if let Some(a) = s.support_half_angle_deg {
                    c.range(
                        "scenario.support_half_angle_deg",
                        a,
                        0.0,
                        90.0,
                        false,
                        "degrees",
                    );
                }
                if d.is_finite() && d > 0.0 && s.lining_thickness_mm < 3.0 * d {
                    c.err(
                    "particle_size_mm",
                    format!("the lining must be at least 3 particles thick: particle_size_mm ≤ {:.3}", s.lining_thickness_mm / 3.0),
                );
                }
            }
            ScenarioSpec::LiningInRock(s) => {
                c.range(
                    "scenario.inner_radius_mm",
                    s.inner_radius_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range(
                    "scenario.lining_thickness_mm",
                    s.lining_thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                let outer = s.inner_radius_mm + s.lining_thickness_mm;
                // The rock must reach at least one lining radius past the lining on every side:
                // closer, the boundary's own stress field is what the lining feels.
                let margin = 4.0 * outer;
                c.range(
                "scenario.block_size_mm",
                s.block_size_mm,
                margin,
                1e7,
                true,
                &format!("mm (twice the lining's outer diameter, {margin} mm, leaves one lining radius of rock on each side)"),
            );
                c.range(
                    "scenario.thickness_mm",
                    s.thickness_mm,
                    0.0,
                    1e6,
                    false,
                    "mm",
                );
                c.range("scenario.lambda", s.lambda, 0.0, 10.0, false, "");
                c.range(
                    "scenario.load_velocity_mm_s",
                    s.load_velocity_mm_s,
                    0.0,
                    1e4,
                    false,
                    "mm/s",
                );
                check_material(c, "scenario.rock", &s.rock.resolve(), plane);
                if s.boundary == InSituBoundary::Exterior {
                    // Three particles of rock at least, so that the ring the exterior pulls on
                    // is rock and the lining's outer face has rock around it.
                    let least = if d.is_finite() && d > 0.0 {
                        3.0 * d
                    } else {
                        0.0
                    };
                    c.range(
                        "scenario.rock_annulus_mm",
                        s.rock_annulus_mm,
                        least,
                        1e6,
                        true,
                        "mm (at least three particles of rock around the lining)",
                    );
                }
                if d.is_finite() && d > 0.0 && s.lining_thickness_mm < 3.0 * d {
                    c.err(
                    "particle_size_mm",
                    format!("the lining must be at least 3 particles thick: particle_size_mm ≤ {:.3}", s.lining_thickness_mm / 3.0),
                );
                }
            }
        }
    }
}
