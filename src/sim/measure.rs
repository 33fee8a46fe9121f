//! What the probes read, in the curves' units: loads, stresses, the linings' in-situ stresses,
//! the energy balance.

use super::Simulation;
use crate::spec::ScenarioSpec;

/// The energies booked over the run (J), and the balance's worst error so far.
#[derive(Clone, Debug, Default)]
pub(super) struct EnergyBook {
    pub external: f64,
    pub damping: f64,
    pub damage: f64,
    pub refit: f64,
    /// Strain and kinetic energy at the last step that summed them (every check and curve point).
    pub strain: f64,
    pub kinetic: f64,
    pub balance_max: f64,
}

impl Simulation {
    pub(super) fn load_kn(&self) -> f64 {
        self.setup.probes.reaction.force(&self.report.bc_force) / 1e3
    }

    pub(super) fn applied_kn(&self) -> f64 {
        self.setup.probes.applied.force(&self.report.bc_force) / 1e3
    }

    /// Scenario stress (MPa): axial stress of the block, pad stress of the lining test, the major
    /// in-situ stress of the lining in rock.
    pub(super) fn stress_mpa(&self) -> f64 {
        let p = &self.setup.probes;
        match &self.spec.scenario {
            ScenarioSpec::Uniaxial(_) => {
                p.reaction.force(&self.report.bc_force) / p.section_m2 / 1e6
            }
            ScenarioSpec::LiningTest(_) => {
                p.reaction.force(&self.report.bc_force) / p.stress_area_m2 / 1e6
            }
            ScenarioSpec::LiningInRock(_) => self.in_situ_mpa().map_or(f64::NAN, |s| s.0),
            ScenarioSpec::ThreePointBending(_) => f64::NAN,
        }
    }

    /// Lining in rock: the vertical and horizontal in-situ stresses (σ_v, σ_h), MPa, compression
    /// positive, from the reactions on the top and right faces over the faces' areas; with the
    /// far-field boundary, the far field those reactions carry (`Probes::far_field`).
    pub(super) fn in_situ_mpa(&self) -> Option<(f64, f64)> {
        let p = &self.setup.probes;
        if let Some(ext) = &p.exterior {
            let p_v = ext.pa_per_s * self.control.loaded_s / 1e6;
            return Some((p_v, ext.lambda * p_v));
        }
        let h = p.horizontal.as_ref()?;
        let bc = &self.report.bc_force;
        let to_mpa = |f: f64| f / p.stress_area_m2 / 1e6;
        let Some(ff) = p.far_field else {
            return Some((to_mpa(p.reaction.force(bc)), to_mpa(h.force(bc))));
        };
        let [kx, ky, kxy] = ff.per_face_mean;
        let (sxx, syy) = (kx * to_mpa(h.force(bc)), ky * to_mpa(p.reaction.force(bc)));
        if ff.orientation_rad == 0.0 {
            return Some((syy, sxx));
        }
        let sxy = kxy * p.top_shear.as_ref().map_or(0.0, |t| to_mpa(t.force(bc)));
        // Into the specimen's axes: e_v = (−sin φ, cos φ), e_h = (cos φ, sin φ).
        let (c, s) = (libm::cos(ff.orientation_rad), libm::sin(ff.orientation_rad));
        Some((
            s * s * sxx + c * c * syy - 2.0 * c * s * sxy,
            c * c * sxx + s * s * syy + 2.0 * c * s * sxy,
        ))
    }

    /// The stress the `stress_MPa` stop reads: the lining in rock's major in-situ stress (the
    /// paper's cap of 60 MPa is on the larger one), else the scenario's stress.
    pub(super) fn stop_stress_mpa(&self) -> f64 {
        match self.in_situ_mpa() {
            Some((v, h)) => v.max(h),
            None => self.stress_mpa(),
        }
    }

    pub(super) fn energy_error(&self) -> f64 {
        let e = &self.energy;
        let stored = self.energy.strain + self.energy.kinetic + e.damage + e.damping;
        // The refits' energy is the model's own, put in (or taken out) without a force: counted
        // on the supply side, and reported on its own so it cannot hide a leak.
        if e.external.abs() > 0.0 {
            (e.external + e.refit - stored).abs() / e.external.abs()
        } else {
            0.0
        }
    }

    /// External work at the peak so far (for deciding when the balance is meaningful).
    pub(super) fn peak_work_scale(&self) -> f64 {
        self.stopping.peak.2.max(1e-30)
    }
}
