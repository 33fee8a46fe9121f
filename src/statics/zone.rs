//! The damage zone: the static solver iterates only where the specimen can change.
//!
//! A notched beam cracks in a narrow band above its notch; the rest of it stays elastic, so the
//! secant stiffness changes only in the rows of the particles near the crack. The zone is a slab
//! across the long axis, x_lo ≤ x ≤ x_hi, whose free dofs are a contiguous range [a0, a1) of
//! the solver's numbering (dofs are numbered along that axis). Every bond whose damage or shear
//! map has changed lies inside it, with two bond lengths to spare (a bond that fades out of its
//! ends' clusters changes the maps of the bonds at its ends). Then the blocks of K that couple
//! the outside, L = [0, a0) and R = [a1, n), to anything are those of the undamaged specimen,
//! and the equilibrium of the outside for given zone displacements is linear:
//!
//!   u_L = u_L⁰ + s φ_L − K_LL⁻¹ K_LZ Σδu_Z   (and the same for R),
//!
//! with φ the outside's response to the boundary moving at a fixed zone. The factor of the
//! undamaged stiffness in the forward numbering gives K_LL = L_L L_Lᵀ and the borders B_L =
//! K_ZL L_L⁻ᵀ as its leading rows (`Skyline::factor_leading`); the same factor in the reversed
//! numbering gives them for R. The damage iteration then works on the zone's Schur
//! complement S(D) = K_ZZ(D) − B_L B_Lᵀ − B_R B_Rᵀ, a profile matrix of the zone's size: its
//! steps are S(D₀)⁻¹ times the zone's residual, with the factor made when the zone was drawn
//! (`zone_solve`: the initial-stiffness method, Anderson-mixed), and of the outside it updates
//! only the few rows next to the zone that the zone's bonds read (a back-substitution stopped
//! early; the two sides on two threads where there are two). The whole outside is brought up
//! to date, and every bond checked, once the zone has settled: a bond outside that would
//! change widens the zone, and a residual outside (the second-order normal term, which the
//! linear elimination leaves out) is removed by one block solve. Growing the zone needs no new
//! factor: the leading rows of a Cholesky factor do not depend on the rows after them.
//!
//! Where the zone would hold most of the specimen (a uniformly loaded block), there is none and
//! the solver iterates every dof with one factor, as before.

use super::{both, lane_dot, Anderson, Skyline, StaticSolver, NONE};
use super::{ANDERSON_DEPTH, DAMAGE_TOL, FORCE_TOL};

/// Bonds (by their elastic load at peak) taken into the first zone: those that reach their peak
/// before this multiple of the load at which the first one does.
const ZONE_RISK: f64 = 2.0;
/// Spare width, in bond lengths, beyond what a changed bond needs when the zone is drawn or
/// widened. A widening costs a solve of the outside and a new factor of the zone, a wider zone
/// costs every iteration: on the D = 2 mm beam 1 (one widening, 1 805 zone dofs) took 35 s
/// where 4 (none, 2 327 dofs) took 42 s.
const ZONE_MARGIN: f64 = 1.0;
/// Largest force left outside the zone, as a fraction of the largest boundary force. The
/// elimination of the outside is linear and leaves its second-order normal term (~1e-3 of the
/// boundary force on a bent beam) to a solve of everything: with `FORCE_TOL` there, that residual
/// would be accepted just below the tolerance increment after increment, a systematic error
/// that moved the D = 5 mm beam's curve by −0.1 to −0.3%.
const OUTSIDE_TOL: f64 = 0.1 * FORCE_TOL;
/// A zone of more than this share of the free dofs is not worth its second factor.
const ZONE_MAX_SHARE: f64 = 0.6;

pub(super) struct Zone {
    x_lo: f64,
    x_hi: f64,
    /// The zone's free dofs.
    a0: usize,
    a1: usize,
    /// Per bond: its set, with two bond lengths to spare, lies in the zone (it may change).
    pub(super) inside: Vec<bool>,
    /// The factor of S(D₀) = K_ZZ(D₀) − B_L B_Lᵀ − B_R B_Rᵀ at the damage D₀ when the zone was
    /// drawn.
    sky: Skyline,
    /// Per dof: the outside free dofs' displacement per unit load parameter at a fixed zone.
    phi: Vec<f64>,
    /// Displacements when the outside was last brought up to date (per dof), and the zone's
    /// change since (per zone dof).
    u_out: Vec<f64>,
    sigma: Vec<f64>,
    /// The lowest forward / reversed row outside that a zone bond reads.
    win_l: usize,
    win_r: usize,
    scratch_l: Vec<f64>,
    scratch_r: Vec<f64>,
    /// Zone rows with a border on the left / right outside.
    l_rows: Vec<u32>,
    r_rows: Vec<u32>,
}

impl StaticSolver {
    /// The range of the long-axis coordinate over bond b's particle set.
    fn set_extent(&self, b: usize) -> (f64, f64) {
        let (s0, s1) = (self.g_start[b] as usize, self.g_start[b + 1] as usize);
        self.g_part[s0..s1]
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &q| {
                let x = self.xpos[q as usize];
                (lo.min(x), hi.max(x))
            })
    }

    /// The first zone's range, while the stored deformations are the elastic response per unit
    /// load parameter and `s_first` is the load at which the first bond peaks.
    pub(super) fn first_zone(&self, s_first: f64) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for (b, bd) in self.bonds.iter().enumerate() {
            let c = &self.classes[bd.class as usize];
            let mut s_b = f64::INFINITY;
            if self.un[b] > 0.0 {
                s_b = c.d1 * bd.zeta * c.uu / self.un[b];
            }
            if self.shear_damage && self.us2[b] > 0.0 {
                s_b = s_b.min(c.sd1 * bd.zeta * c.suu / self.us2[b].sqrt());
            }
            if s_b <= ZONE_RISK * s_first {
                let (l, h) = self.set_extent(b);
                lo = lo.min(l);
                hi = hi.max(h);
            }
        }
        if lo > hi {
            return None;
        }
        let m = (2.0 + ZONE_MARGIN) * self.len;
        Some((lo - m, hi + m))
    }

    /// Draws the zone x_lo ≤ x ≤ x_hi (never narrower than the last), or gives it up where it
    /// would hold most of the specimen. The outside must be up to date.
    pub(super) fn make_zone(&mut self, x_lo: f64, x_hi: f64) -> Result<(), String> {
        let nf = self.free_dofs.len();
        let px = |fi: usize| self.xpos[self.free_dofs[fi] as usize / 2];
        let a0 = (0..nf).position(|fi| px(fi) >= x_lo).unwrap_or(nf);
        let a1 = (0..nf).position(|fi| px(fi) > x_hi).unwrap_or(nf);
        if (a1 - a0) as f64 > ZONE_MAX_SHARE * nf as f64 {
            // One factor of everything from now on (refactored at the current damage).
            if self.zone.take().is_some() {
                self.factored_at = None;
            }
            self.stats.zone_dofs = 0;
            self.zone_bonds = Vec::new();
            self.rev = None;
            return Ok(());
        }
        let r_end = nf - a1;
        if self.rev.is_none() && 2 * self.stats.profile_entries as usize > self.max_profile_entries
        {
            // No room for the reversed factor: iterate everything, as without a zone.
            return Ok(());
        }
        if self.rev.is_none() {
            self.rev = Some(self.reversed_factor(r_end)?);
        }
        // Which bonds the zone reads, and which may change.
        let two = 2.0 * self.len;
        let mut bonds = Vec::new();
        let mut inside = vec![false; self.bonds.len()];
        for (b, ins) in inside.iter_mut().enumerate() {
            let (lo, hi) = self.set_extent(b);
            if hi >= x_lo && lo <= x_hi {
                bonds.push(b as u32);
                *ins = lo - two >= x_lo && hi + two <= x_hi;
            }
        }
        let (mut win_l, mut win_r) = (a0, r_end);
        for &b in &bonds {
            let (s0, s1) = (
                self.g_start[b as usize] as usize,
                self.g_start[b as usize + 1] as usize,
            );
            for &q in &self.g_part[s0..s1] {
                for a in 0..2 {
                    let fi = self.free_of[2 * q as usize + a];
                    if fi == NONE {
                        continue;
                    }
                    let fi = fi as usize;
                    if fi < a0 {
                        win_l = win_l.min(fi);
                    } else if fi >= a1 {
                        win_r = win_r.min(nf - 1 - fi);
                    }
                }
            }
        }
        // S's profile: K_ZZ's, and the fill of the borders' products.
        let fwd = &self.sky;
        let rev = self.rev.as_ref().expect("made above");
        let nz = a1 - a0;
        let has_l = |z: usize| !fwd.border(a0 + z, a0).1.is_empty();
        let has_r = |z: usize| !rev.border(nf - 1 - (a0 + z), r_end).1.is_empty();
        let zl_min = (0..nz).find(|&z| has_l(z));
        let zr_min = (0..nz).find(|&z| has_r(z));
        let first: Vec<usize> = (0..nz)
            .map(|z| {
                let mut f = fwd.first_of(a0 + z).max(a0) - a0;
                if let Some(m) = zl_min.filter(|_| has_l(z)) {
                    f = f.min(m);
                }
                if let Some(m) = zr_min.filter(|_| has_r(z)) {
                    f = f.min(m);
                }
                f
            })
            .collect();
        let mut sky = Skyline::new(first.clone());
        for (z, &fz) in first.iter().enumerate() {
            for z2 in fz..=z {
                let mut v = 0.0;
                let (fr, br) = fwd.border(a0 + z, a0);
                let (fc, bc) = fwd.border(a0 + z2, a0);
                if !br.is_empty() && !bc.is_empty() {
                    let k0 = fr.max(fc);
                    v -= lane_dot(&br[k0 - fr..], &bc[k0 - fc..]);
                }
                let (fr, br) = rev.border(nf - 1 - (a0 + z), r_end);
                let (fc, bc) = rev.border(nf - 1 - (a0 + z2), r_end);
                if !br.is_empty() && !bc.is_empty() {
                    let k0 = fr.max(fc);
                    v -= lane_dot(&br[k0 - fr..], &bc[k0 - fc..]);
                }
                if v != 0.0 {
                    sky.add(z, z2, v);
                }
            }
        }
        let l_rows: Vec<u32> = (0..nz).filter(|&z| has_l(z)).map(|z| z as u32).collect();
        let r_rows: Vec<u32> = (0..nz).filter(|&z| has_r(z)).map(|z| z as u32).collect();
        // The outside's response to the boundary at a fixed zone: K_OO φ = −K_OB v.
        let mut y = vec![0.0; self.u.len()];
        self.apply(&self.v_presc, &mut y);
        let (fwd, rev) = (&self.sky, self.rev.as_ref().expect("made above"));
        let free = &self.free_dofs;
        let (rl, rr) = both(
            &self.side_worker,
            || {
                let mut r: Vec<f64> = (0..a0).map(|fi| -y[free[fi] as usize]).collect();
                fwd.forward_leading(&mut r, a0);
                fwd.backward_leading(&mut r, a0, 0);
                r
            },
            || {
                let mut r: Vec<f64> = (0..r_end).map(|c| -y[free[nf - 1 - c] as usize]).collect();
                rev.forward_leading(&mut r, r_end);
                rev.backward_leading(&mut r, r_end, 0);
                r
            },
        );
        let mut phi = vec![0.0; self.u.len()];
        for (fi, v) in rl.into_iter().enumerate() {
            phi[self.free_dofs[fi] as usize] = v;
        }
        for (c, v) in rr.into_iter().enumerate() {
            phi[self.free_dofs[nf - 1 - c] as usize] = v;
        }
        if self.trace {
            eprintln!(
                "zone x {x_lo:.4e}..{x_hi:.4e}: dofs {a0}..{a1} of {nf}, {} bonds, windows {} / {}",
                bonds.len(),
                a0 - win_l,
                r_end - win_r
            );
        }
        self.zone_bonds = bonds;
        self.stats.zone_dofs = nz as u64;
        self.add_zone_stiffness(&mut sky, a0);
        let res = sky.factor();
        self.stats.factorizations += 1;
        res.map_err(|z| self.singular(a0 + z))?;
        self.zone = Some(Box::new(Zone {
            x_lo,
            x_hi,
            a0,
            a1,
            inside,
            sky,
            phi,
            u_out: self.u.clone(),
            sigma: vec![0.0; nz],
            win_l,
            win_r,
            scratch_l: vec![0.0; a0],
            scratch_r: vec![0.0; r_end],
            l_rows,
            r_rows,
        }));
        Ok(())
    }

    /// The current (undamaged) stiffness in the reversed numbering, factored on its leading
    /// `end` rows with the borders of the rest.
    fn reversed_factor(&self, end: usize) -> Result<Skyline, String> {
        let nf = self.free_dofs.len();
        // Row r' = n − 1 − fi reaches down to n − 1 − (the highest dof fi couples to).
        let mut high = vec![0usize; self.xpos.len()];
        for b in 0..self.bonds.len() {
            let (s0, s1) = (self.g_start[b] as usize, self.g_start[b + 1] as usize);
            let set = &self.g_part[s0..s1];
            let top = set
                .iter()
                .flat_map(|&q| {
                    [
                        self.free_of[2 * q as usize],
                        self.free_of[2 * q as usize + 1],
                    ]
                })
                .filter(|&f| f != NONE)
                .max()
                .unwrap_or(0) as usize;
            for &q in set {
                high[q as usize] = high[q as usize].max(top);
            }
        }
        let first: Vec<usize> = (0..nf)
            .map(|r| {
                let fi = nf - 1 - r;
                let p = self.free_dofs[fi] as usize / 2;
                nf - 1 - high[p].max(fi)
            })
            .collect();
        let mut rev = Skyline::new(first);
        let mut dofs = Vec::with_capacity(28);
        let mut gcol = Vec::with_capacity(28);
        for b in 0..self.bonds.len() {
            self.bond_stiffness(b, &mut dofs, &mut gcol, |r, c, v| {
                rev.add(nf - 1 - c, nf - 1 - r, v)
            });
        }
        for r in 0..nf {
            rev.add(r, r, self.ground);
        }
        rev.factor_leading(end)
            .map_err(|row| self.singular(nf - 1 - row))?;
        Ok(rev)
    }

    /// Adds K_ZZ(D) at the current damage (the zone's bonds, and the grounding) to `sky`.
    fn add_zone_stiffness(&self, sky: &mut Skyline, a0: usize) {
        let nz = sky.dim();
        let mut dofs = Vec::with_capacity(28);
        let mut gcol = Vec::with_capacity(28);
        for &b in &self.zone_bonds {
            self.bond_stiffness(b as usize, &mut dofs, &mut gcol, |r, c, v| {
                if c >= a0 && r < a0 + nz {
                    sky.add(r - a0, c - a0, v);
                }
            });
        }
        for z in 0..nz {
            sky.add(z, z, self.ground);
        }
    }

    /// The damage iteration's step over the zone: S(D₀)⁻¹ rhs with the factor of the zone's
    /// stiffness at the damage D₀ it had when it was drawn (the initial-stiffness method), not
    /// the secant S(D) at the current damage. The iteration's rate is set by the damage's
    /// response to the step, not by the step's accuracy: on the D = 2 mm beam the stale factor
    /// took 6 435 iterations where CG on S(D) to 1e-2 (refactored after 4 CG iterations) took
    /// 5 649 with 12 303 CG iterations and 16 factors, and refactoring after every cut-back took
    /// more; each step is one pair of triangular solves (docs/performance.md).
    fn zone_solve(&self, mut rhs: Vec<f64>) -> Vec<f64> {
        self.zone.as_ref().expect("zone").sky.solve(&mut rhs);
        rhs
    }

    /// The outside's displacements from the zone's change since the last update: the rows the
    /// zone's bonds read, or with `whole` every row (and then that is the new reference). The
    /// two sides on two threads where the solver has a second.
    fn follow_outside(&mut self, whole: bool) {
        let mut zone = self.zone.take().expect("zone");
        let nf = self.free_dofs.len();
        let (a0, a1) = (zone.a0, zone.a1);
        let r_end = nf - a1;
        let (stop_l, stop_r) = if whole {
            (0, 0)
        } else {
            (zone.win_l, zone.win_r)
        };
        {
            let Zone {
                scratch_l,
                scratch_r,
                l_rows,
                r_rows,
                sigma,
                ..
            } = &mut *zone;
            let (fwd, rev) = (&self.sky, self.rev.as_ref().expect("zone"));
            let sigma = &*sigma;
            both(
                &self.side_worker,
                || outside_change(fwd, a0, l_rows, |z| a0 + z, sigma, scratch_l, stop_l),
                || {
                    let row = |z| nf - 1 - (a0 + z);
                    outside_change(rev, r_end, r_rows, row, sigma, scratch_r, stop_r)
                },
            );
        }
        for (fi, &v) in zone.scratch_l.iter().enumerate().skip(stop_l) {
            let d = self.free_dofs[fi] as usize;
            self.u[d] = zone.u_out[d] + v;
        }
        for (c, &v) in zone.scratch_r.iter().enumerate().skip(stop_r) {
            let d = self.free_dofs[nf - 1 - c] as usize;
            self.u[d] = zone.u_out[d] + v;
        }
        if whole {
            zone.u_out.clone_from(&self.u);
            zone.sigma.iter_mut().for_each(|v| *v = 0.0);
        }
        self.zone = Some(zone);
    }

    /// Takes the current displacements as the outside's reference (they must be in equilibrium
    /// outside, as a converged increment's are).
    pub(super) fn zone_reset(&mut self) {
        if let Some(zone) = self.zone.as_mut() {
            zone.u_out.clone_from(&self.u);
            zone.sigma.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// K δ = rhs over every free dof by block elimination: the outside's factors (exact), the
    /// zone's Schur complement by its factor (as in [`Self::zone_solve`]).
    fn block_solve(&self, rhs: &[f64]) -> Vec<f64> {
        let nf = self.free_dofs.len();
        let (a0, a1) = {
            let z = self.zone.as_ref().expect("zone");
            (z.a0, z.a1)
        };
        let r_end = nf - a1;
        let (fwd, rev) = (&self.sky, self.rev.as_ref().expect("zone"));
        let (yl, yr) = both(
            &self.side_worker,
            || {
                let mut y = rhs[..a0].to_vec();
                fwd.forward_leading(&mut y, a0);
                y
            },
            || {
                let mut y: Vec<f64> = (0..r_end).map(|c| rhs[nf - 1 - c]).collect();
                rev.forward_leading(&mut y, r_end);
                y
            },
        );
        let t: Vec<f64> = (a0..a1)
            .map(|fi| {
                let (fr, br) = fwd.border(fi, a0);
                let (fc, bc) = rev.border(nf - 1 - fi, r_end);
                rhs[fi] - lane_dot(br, &yl[fr..a0]) - lane_dot(bc, &yr[fc..r_end])
            })
            .collect();
        let xz = self.zone_solve(t);
        let zone = self.zone.as_ref().expect("zone");
        let (mut yl, mut yr) = (yl, yr);
        both(
            &self.side_worker,
            || {
                sub_border_product(fwd, a0, &zone.l_rows, |z| a0 + z, &xz, &mut yl);
                fwd.backward_leading(&mut yl, a0, 0);
            },
            || {
                let row = |z| nf - 1 - (a0 + z);
                sub_border_product(rev, r_end, &zone.r_rows, row, &xz, &mut yr);
                rev.backward_leading(&mut yr, r_end, 0);
            },
        );
        let mut out = yl;
        out.extend_from_slice(&xz);
        out.extend(yr.iter().rev());
        out
    }

    /// Widens the zone over the bonds that changed outside it (the outside brought up to date
    /// first, at the old zone).
    fn widen(&mut self, escaped: &[u32]) -> Result<(), String> {
        self.follow_outside(true);
        self.stats.zone_widenings += 1;
        let zone = self.zone.as_ref().expect("zone");
        let (mut lo, mut hi) = (zone.x_lo, zone.x_hi);
        let m = (2.0 + ZONE_MARGIN) * self.len;
        for &b in escaped {
            let (l, h) = self.set_extent(b as usize);
            lo = lo.min(l - m);
            hi = hi.max(h + m);
        }
        self.make_zone(lo, hi)
    }

    /// [`StaticSolver::equilibrate`] with a damage zone: the boundary moved to `tau`, the zone
    /// iterated to equilibrium with the outside following it, then everything checked.
    pub(super) fn equilibrate_zone(
        &mut self,
        tau: f64,
        max_iterations: usize,
        ratchet: bool,
    ) -> Result<bool, String> {
        let ds = tau - self.s;
        for (d, &v) in self.v_presc.iter().enumerate() {
            if v != 0.0 {
                self.u[d] += ds * v;
            }
        }
        {
            let zone = self.zone.as_mut().expect("zone");
            for (d, &p) in zone.phi.iter().enumerate() {
                if p != 0.0 {
                    zone.u_out[d] += ds * p;
                    self.u[d] = zone.u_out[d];
                }
            }
            if let Some((ds_prev, du)) = &self.last_step {
                let f = ds / ds_prev;
                for (z, fi) in (zone.a0..zone.a1).enumerate() {
                    let delta = f * du[fi];
                    self.u[self.free_dofs[fi] as usize] += delta;
                    zone.sigma[z] += delta;
                }
            }
        }
        self.follow_outside(false);
        self.s = tau;
        let mut mix = Anderson::new(ANDERSON_DEPTH);
        let start = self.stats.iterations;
        let mut escaped = Vec::new();
        // Set when the zone has settled: the next pass evaluates every bond.
        let mut check_all = false;
        for it in 0..max_iterations {
            if check_all {
                // Not a damage iteration (the stride plan counts those): a check.
                self.stats.full_checks += 1;
                self.follow_outside(true);
                // The gradient stores every bond's deformation on the way, which the damage
                // check below reads; it is redone only if some damage moves.
                self.gradient();
            } else {
                self.stats.iterations += 1;
                if it > 0 {
                    let bonds = std::mem::take(&mut self.zone_bonds);
                    for &b in &bonds {
                        self.deform_bond(b as usize);
                    }
                    self.zone_bonds = bonds;
                }
            }
            let change = if it == 0 {
                0.0
            } else {
                escaped.clear();
                let bonds = std::mem::take(&mut self.zone_bonds);
                let only = (!check_all).then_some(&bonds[..]);
                let change = self.grow_damage_of(only, ratchet, &mut escaped);
                self.zone_bonds = bonds;
                change
            };
            if !escaped.is_empty() {
                self.widen(&escaped)?;
                mix = Anderson::new(ANDERSON_DEPTH);
                check_all = false;
                if self.zone.is_none() {
                    // The zone gave way to iterating everything: go on that way.
                    return self.iterate_all(it + 1, max_iterations, ratchet);
                }
            }
            let (a0, a1) = {
                let z = self.zone.as_ref().expect("zone");
                (z.a0, z.a1)
            };
            if check_all {
                if change > 0.0 {
                    self.gradient();
                }
                let (r_free, r_presc) = self.residuals();
                self.r_presc_last = r_presc;
                let r_out = (0..a0)
                    .chain(a1..self.free_dofs.len())
                    .map(|fi| self.grad[self.free_dofs[fi] as usize].abs())
                    .fold(0.0f64, f64::max);
                if self.trace {
                    eprintln!(
                        "  it {it} all: change {change:.3e} r_free {r_free:.3e} r_out {r_out:.3e} r_presc {r_presc:.3e}"
                    );
                }
                if change <= DAMAGE_TOL
                    && r_free <= FORCE_TOL * r_presc
                    && r_out <= OUTSIDE_TOL * r_presc
                {
                    self.last_iterations = self.stats.iterations - start;
                    return Ok(true);
                }
                check_all = false;
                if r_out > OUTSIDE_TOL * r_presc {
                    // Off equilibrium outside (the second-order term): one solve of everything.
                    let rhs: Vec<f64> = self
                        .free_dofs
                        .iter()
                        .map(|&d| -self.grad[d as usize])
                        .collect();
                    self.stats.outside_solves += 1;
                    let step = self.block_solve(&rhs);
                    for (fi, &d) in self.free_dofs.iter().enumerate() {
                        self.u[d as usize] += step[fi];
                    }
                    self.zone_reset();
                    mix = Anderson::new(ANDERSON_DEPTH);
                    continue;
                }
            } else {
                if self.r_presc_last == 0.0 {
                    // No bond outside evaluated yet (the first increments): the zone's bonds
                    // reach the boundary only where the zone holds it (a Weibull beam's weakest
                    // bonds may lie away from the load point), so the boundary force, the scale
                    // of the force tolerance, is taken from every bond. It was taken as 0: no
                    // increment could settle, each ran into the snap-through's 2 000 iterations.
                    self.gradient();
                    self.r_presc_last = self.residuals().1;
                }
                let mut g = std::mem::take(&mut self.grad);
                g.iter_mut().for_each(|v| *v = 0.0);
                let bonds = std::mem::take(&mut self.zone_bonds);
                for &b in &bonds {
                    self.gradient_bond(b as usize, &mut g);
                }
                self.zone_bonds = bonds;
                for fi in a0..a1 {
                    let d = self.free_dofs[fi] as usize;
                    g[d] += self.ground * self.u[d];
                }
                self.grad = g;
                let r_zone = (a0..a1)
                    .map(|fi| self.grad[self.free_dofs[fi] as usize].abs())
                    .fold(0.0f64, f64::max);
                let r_presc = self.r_presc_last;
                if self.trace {
                    eprintln!(
                        "  it {it} change {change:.3e} r_zone {r_zone:.3e} r_presc {r_presc:.3e}"
                    );
                }
                if it > 0 && change <= DAMAGE_TOL && r_zone <= FORCE_TOL * r_presc {
                    check_all = true;
                    continue;
                }
            }
            let rhs: Vec<f64> = (a0..a1)
                .map(|fi| -self.grad[self.free_dofs[fi] as usize])
                .collect();
            let step = self.zone_solve(rhs);
            let x: Vec<f64> = (a0..a1)
                .map(|fi| self.u[self.free_dofs[fi] as usize])
                .collect();
            let next = mix.next(&x, &step);
            {
                let zone = self.zone.as_mut().expect("zone");
                for z in 0..next.len() {
                    let d = self.free_dofs[a0 + z] as usize;
                    zone.sigma[z] += next[z] - x[z];
                    self.u[d] = next[z];
                }
            }
            self.follow_outside(false);
        }
        // Not settled: leave a state that is whole (the caller retries or accepts it).
        self.follow_outside(true);
        self.gradient();
        Ok(false)
    }
}

/// y −= Σ_z B_zᵀ x_z over the zone rows `rows` that have a border on this side of the outside
/// (the factor's leading `end` rows; `row_of` gives a zone row's row in it).
fn sub_border_product(
    f: &Skyline,
    end: usize,
    rows: &[u32],
    row_of: impl Fn(usize) -> usize,
    x: &[f64],
    y: &mut [f64],
) {
    for &z in rows {
        let (fr, br) = f.border(row_of(z as usize), end);
        let xz = x[z as usize];
        for (yk, &l) in y[fr..end].iter_mut().zip(br) {
            *yk -= l * xz;
        }
    }
}

/// y = −K_OO⁻¹ K_OZ σ on one side of the outside, from its last row down to row `stop` (the
/// rows below are not computed): −L_O⁻ᵀ B_Oᵀ σ, the back-substitution stopped early.
fn outside_change(
    f: &Skyline,
    end: usize,
    rows: &[u32],
    row_of: impl Fn(usize) -> usize,
    sigma: &[f64],
    y: &mut [f64],
    stop: usize,
) {
    if end == 0 {
        return;
    }
    y.iter_mut().for_each(|v| *v = 0.0);
    sub_border_product(f, end, rows, row_of, sigma, y);
    f.backward_leading(y, end, stop);
}
