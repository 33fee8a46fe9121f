//! The step: one fused pass over the rows of the lattice.
//!
//! For row j the pass computes the cluster strain of row j+1, the forces of the bonds that row j
//! owns (E, NE, NW) with their damage, then gathers each particle's six bond forces, applies the
//! boundary conditions and local damping (Eqs. 24–26) and moves the row. Strains and bond forces
//! live only in two-row ring buffers. Displacements are double-buffered (read old, write new), so
//! rows can be split into chunks that run on different threads; each chunk recomputes the one row
//! of bonds below it that it needs (a halo) instead of waiting for its neighbour. Every particle
//! gathers its own forces in one fixed order, and every sum is taken per row and then reduced in
//! row order, so the result is bit-identical for any number of threads or chunks.

use crate::lattice::{Lattice, ABSENT, DIRS};
use crate::law::damage;
use crate::model::{Dof, Model, State, NO_BC};

/// Per-row energy increments and totals, reduced in row order after the step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RowSums {
    pub kinetic: f64,
    pub strain: f64,
    /// Work done by the prescribed-velocity boundaries in this step.
    pub external_work: f64,
    /// Energy removed by local damping in this step.
    pub damping: f64,
    /// Energy released by damage growth in this step.
    pub damage: f64,
}

impl RowSums {
    fn add(&mut self, o: &RowSums) {
        self.kinetic += o.kinetic;
        self.strain += o.strain;
        self.external_work += o.external_work;
        self.damping += o.damping;
        self.damage += o.damage;
    }
}

/// A bond that broke or left the strain clusters during a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BondEvent {
    /// Bond index `dir · sites + owner`.
    pub bond: u32,
    pub broke: bool,
    pub left_cluster: bool,
}

/// Bond class constants in the form the loop uses.
#[derive(Clone, Copy, Debug)]
pub struct KClass {
    pub kn: f64,
    pub ks: f64,
    pub uu: f64,
    pub d1: f64,
    pub d2: f64,
    pub suu: f64,
    pub sd1: f64,
    pub sd2: f64,
}

pub fn kernel_classes(model: &Model) -> Vec<KClass> {
    model
        .classes
        .iter()
        .map(|c| KClass {
            kn: c.kn,
            ks: c.ks,
            uu: c.normal.u_ultimate_m,
            d1: c.normal.delta1,
            d2: c.normal.delta2,
            suu: c.shear.u_ultimate_m,
            sd1: c.shear.delta1,
            sd2: c.shear.delta2,
        })
        .collect()
}

/// Smallest f32 not below x: stored damage never rounds down, so it never heals.
#[inline(always)]
pub fn f32_up(x: f64) -> f32 {
    let y = x as f32;
    if (y as f64) < x {
        y.next_up()
    } else {
        y
    }
}

/// The response of one bond: force on its owner (the reaction on the other end is the opposite),
/// its new stored damage, the elastic energy measure kn·un² + ks·|us|².
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn bond_response(
    c: &KClass,
    zeta: f64,
    d_old: f32,
    n: [f64; 2],
    du: [f64; 2],
    eb: [f64; 3],
    len: f64,
    shear_damage: bool,
) -> ([f64; 2], f32, f64) {
    let un = du[0] * n[0] + du[1] * n[1];
    // Shear deformation u_s = l (ε n − (nᵀ ε n) n) from the bond strain (Eq. 21 with the length).
    let tx = eb[0] * n[0] + eb[2] * n[1];
    let ty = eb[2] * n[0] + eb[1] * n[1];
    let tn = tx * n[0] + ty * n[1];
    let usx = len * (tx - tn * n[0]);
    let usy = len * (ty - tn * n[1]);
    let us2 = usx * usx + usy * usy;
    let mut dnew = damage(un, zeta * c.uu, c.d1, c.d2);
    if shear_damage {
        let ds = damage(us2.sqrt(), zeta * c.suu, c.sd1, c.sd2);
        if ds > dnew {
            dnew = ds;
        }
    }
    let d32 = if dnew > d_old as f64 {
        f32_up(dnew)
    } else {
        d_old
    };
    let keep = 1.0 - d32 as f64;
    let f = [
        keep * (c.kn * un * n[0] + c.ks * usx),
        keep * (c.kn * un * n[1] + c.ks * usy),
    ];
    (f, d32, c.kn * un * un + c.ks * us2)
}

#[inline(always)]
fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// One degree of freedom through the integrator: returns the new velocity and adds to the sums.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn integrate_dof(
    dof: Dof,
    f: f64,
    v_old: f64,
    mass: f64,
    dt: f64,
    rate: f64,
    alpha: f64,
    sums: &mut RowSums,
) -> f64 {
    match dof {
        Dof::Free => {
            let damp = alpha * f.abs() * sgn(v_old);
            let v = v_old + (f - damp) * (dt / mass);
            sums.damping += damp * (0.5 * (v_old + v)) * dt;
            v
        }
        Dof::Fixed => 0.0,
        Dof::Velocity(v_ref) => {
            let v = v_ref * rate;
            // The boundary supplies the inertia change and balances the internal force.
            sums.external_work += (mass * (v - v_old) - f * dt) * (0.5 * (v_old + v));
            v
        }
    }
}

/// What the step needs besides the state.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    pub dt: f64,
    /// Loading-rate factor applied to every prescribed velocity.
    pub rate: f64,
    /// Local damping coefficient α.
    pub alpha: f64,
}

/// Everything a step produces besides the new state.
#[derive(Clone, Debug, Default)]
pub struct StepReport {
    pub sums: RowSums,
    /// Internal (bond) force on each boundary-condition particle, per bc slot.
    pub bc_force: Vec<[f64; 2]>,
    pub events: Vec<BondEvent>,
}

struct Scratch {
    s_cur: Vec<f64>,
    s_next: Vec<f64>,
    f_prev: Vec<f64>,
    f_cur: Vec<f64>,
    halo: Vec<f32>,
    events: Vec<BondEvent>,
}

impl Scratch {
    fn new(nx: usize) -> Scratch {
        Scratch {
            s_cur: vec![0.0; 3 * nx],
            s_next: vec![0.0; 3 * nx],
            f_prev: vec![0.0; 6 * nx],
            f_cur: vec![0.0; 6 * nx],
            halo: vec![0.0; 3 * nx],
            events: Vec::new(),
        }
    }
}

/// Read-only inputs of a step shared by all chunks.
struct Shared<'a> {
    model: &'a Model,
    classes: &'a [KClass],
    ux: &'a [f64],
    uy: &'a [f64],
    mask: &'a [u8],
    p: StepParams,
    shear_damage: bool,
}

/// The rows [r0, r1) a chunk owns, as mutable slices of the state.
struct ChunkMut<'a> {
    r0: usize,
    r1: usize,
    ux2: &'a mut [f64],
    uy2: &'a mut [f64],
    vx: &'a mut [f64],
    vy: &'a mut [f64],
    dmg: [&'a mut [f32]; 3],
    bcf: &'a mut [[f64; 2]],
    slot0: usize,
    rows: &'a mut [RowSums],
    scratch: &'a mut Scratch,
}

/// Cluster strain (εxx, εyy, εxy) of every site of row j into `out` (layout [comp][i]).
/// `n` values of `v` from `start`: the loops below index only such windows, so the bounds are
/// checked once per row instead of once per access.
#[inline(always)]
fn window(v: &[f64], start: usize, n: usize) -> &[f64] {
    &v[start..start + n]
}

fn strain_row(sh: &Shared, j: usize, out: &mut [f64]) {
    let lat = &sh.model.lattice;
    let nx = lat.nx;
    out.fill(0.0);
    if j == 0 || j + 1 >= lat.ny {
        return;
    }
    let off = Lattice::offsets(nx, j % 2 == 1);
    let w = &sh.model.table.w;
    // Every slice below covers the row's real sites (columns 1..nx-1), shifted by a neighbour
    // offset; cutting them to one length up front lets the loop run without bounds checks.
    let n = nx - 2;
    let r0 = j * nx + 1;
    let at = |o: isize| (r0 as isize + o) as usize;
    let (ux0, uy0) = (&sh.ux[r0..r0 + n], &sh.uy[r0..r0 + n]);
    let nbx: [&[f64]; 6] = std::array::from_fn(|k| window(sh.ux, at(off[k]), n));
    let nby: [&[f64]; 6] = std::array::from_fn(|k| window(sh.uy, at(off[k]), n));
    let mask = &sh.mask[r0..r0 + n];
    let mat = &lat.site_material[r0..r0 + n];
    let (exx, rest) = out.split_at_mut(nx);
    let (eyy, exy) = rest.split_at_mut(nx);
    let (exx, eyy, exy) = (&mut exx[1..1 + n], &mut eyy[1..1 + n], &mut exy[1..1 + n]);
    for i in 0..n {
        if mat[i] == ABSENT {
            continue;
        }
        let wm = &w[mask[i] as usize];
        let (u0, v0) = (ux0[i], uy0[i]);
        let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..6 {
            let dx = nbx[k][i] - u0;
            let dy = nby[k][i] - v0;
            gxx += wm[k][0] * dx;
            gxy += wm[k][1] * dx;
            gyx += wm[k][0] * dy;
            gyy += wm[k][1] * dy;
        }
        exx[i] = gxx;
        eyy[i] = gyy;
        exy[i] = 0.5 * (gxy + gyx);
    }
}

/// Forces of the bonds owned by row j (directions `k0..3`) into `out` (layout [dir][comp][i]).
/// `dmg` holds the row's stored damage per direction and is updated; sums and events are recorded
/// only when `own` is set (a halo row belongs to another chunk).
#[allow(clippy::too_many_arguments)]
fn bond_row(
    sh: &Shared,
    j: usize,
    k0: usize,
    s_cur: &[f64],
    s_next: &[f64],
    dmg: [&mut [f32]; 3],
    out: &mut [f64],
    own: Option<(&mut RowSums, &mut Vec<BondEvent>)>,
) {
    let m = sh.model;
    let lat = &m.lattice;
    let nx = lat.nx;
    let ns = lat.sites();
    out.fill(0.0);
    if j == 0 || j + 1 >= lat.ny {
        return;
    }
    let off = Lattice::offsets(nx, j % 2 == 1);
    let (ux, uy) = (sh.ux, sh.uy);
    let d = lat.d;
    let exit = m.cluster_exit_damage;
    let mut se = 0.0;
    let mut dd = 0.0;
    let mut events = Vec::new();
    let [d0, d1, d2] = dmg;
    let mut dmg_dirs = [d0, d1, d2];
    let n_real = nx - 2;
    let r0 = j * nx + 1;
    for (k, dk) in dmg_dirs.iter_mut().enumerate().skip(k0) {
        let n = DIRS[k];
        let (fx_out, fy_out) = out[2 * k * nx..2 * (k + 1) * nx].split_at_mut(nx);
        let (fx_out, fy_out) = (&mut fx_out[1..1 + n_real], &mut fy_out[1..1 + n_real]);
        // The neighbour's strain: same row for E, next row for NE/NW; its column is i + shift.
        let (nb_strain, shift) = if k == 0 {
            (s_cur, 1isize)
        } else {
            (s_next, off[k] - nx as isize)
        };
        let nb0 = (1 + shift) as usize;
        let (nsx, nsy, nsxy) = (
            &nb_strain[nb0..nb0 + n_real],
            &nb_strain[nx + nb0..nx + nb0 + n_real],
            &nb_strain[2 * nx + nb0..2 * nx + nb0 + n_real],
        );
        let (csx, csy, csxy) = (
            &s_cur[1..1 + n_real],
            &s_cur[nx + 1..nx + 1 + n_real],
            &s_cur[2 * nx + 1..2 * nx + 1 + n_real],
        );
        let t0 = (r0 as isize + off[k]) as usize;
        let (uxs, uys) = (&ux[r0..r0 + n_real], &uy[r0..r0 + n_real]);
        let (uxt, uyt) = (&ux[t0..t0 + n_real], &uy[t0..t0 + n_real]);
        let b0 = k * ns + r0;
        let (cls, zeta) = (&m.bond_class[b0..b0 + n_real], &m.zeta[b0..b0 + n_real]);
        let dk = &mut dk[1..1 + n_real];
        // Missing bonds are stored fully broken, so they need no test here: their force is zero,
        // they add no energy and raise no event.
        for i in 0..n_real {
            let eb = [
                0.5 * (csx[i] + nsx[i]),
                0.5 * (csy[i] + nsy[i]),
                0.5 * (csxy[i] + nsxy[i]),
            ];
            let c = &sh.classes[cls[i] as usize];
            let d_old = dk[i];
            let (f, d_new, e) = bond_response(
                c,
                zeta[i] as f64,
                d_old,
                n,
                [uxt[i] - uxs[i], uyt[i] - uys[i]],
                eb,
                d,
                sh.shear_damage,
            );
            dk[i] = d_new;
            fx_out[i] = f[0];
            fy_out[i] = f[1];
            se += 0.5 * (1.0 - d_new as f64) * e;
            if d_new > d_old {
                dd += 0.5 * (d_new as f64 - d_old as f64) * e;
                let broke = d_new >= 1.0;
                let left = d_new as f64 >= exit && (d_old as f64) < exit;
                if broke || left {
                    events.push(BondEvent {
                        bond: (b0 + i) as u32,
                        broke,
                        left_cluster: left,
                    });
                }
            }
        }
    }
    if let Some((sums, ev)) = own {
        sums.strain += se;
        sums.damage += dd;
        ev.extend_from_slice(&events);
    }
}

/// Sum the six bond forces of each particle of row j, apply boundary conditions, damping, move.
fn integrate_row(sh: &Shared, j: usize, f_cur: &[f64], f_prev: &[f64], c: &mut ChunkMut) {
    let m = sh.model;
    let lat = &m.lattice;
    let nx = lat.nx;
    let odd = j % 2 == 1;
    let p = sh.p;
    let base = c.r0 * nx;
    let sums = &mut c.rows[j - c.r0];
    // Row j-1 neighbours: SW owns the NE bond into this site, SE owns the NW bond.
    let (sw, se) = if odd { (1usize, 2usize) } else { (0, 1) };
    let n = nx - 2;
    let r0 = j * nx + 1;
    // Slices of the row's real sites: own bonds at column i, the west neighbour's E bond at i-1,
    // the SW/SE neighbours' NE/NW bonds in the row below.
    let col = |buf, comp: usize, from: usize| window(buf, comp * nx + from, n);
    let (fex, fey) = (col(f_cur, 0, 1), col(f_cur, 1, 1));
    let (fwx, fwy) = (col(f_cur, 0, 0), col(f_cur, 1, 0));
    let (fnex, fney) = (col(f_cur, 2, 1), col(f_cur, 3, 1));
    let (fnwx, fnwy) = (col(f_cur, 4, 1), col(f_cur, 5, 1));
    let (pnex, pney) = (col(f_prev, 2, sw), col(f_prev, 3, sw));
    let (pnwx, pnwy) = (col(f_prev, 4, se), col(f_prev, 5, se));
    let mat = &lat.site_material[r0..r0 + n];
    let bc = &m.bc_slot[r0..r0 + n];
    let (ux, uy) = (&sh.ux[r0..r0 + n], &sh.uy[r0..r0 + n]);
    let l0 = r0 - base;
    let (vxs, vys) = (&mut c.vx[l0..l0 + n], &mut c.vy[l0..l0 + n]);
    let (ux2, uy2) = (&mut c.ux2[l0..l0 + n], &mut c.uy2[l0..l0 + n]);
    for i in 0..n {
        let mt = mat[i];
        if mt == ABSENT {
            continue;
        }
        let fx = fex[i] - fwx[i] + fnex[i] + fnwx[i] - pnex[i] - pnwx[i];
        let fy = fey[i] - fwy[i] + fney[i] + fnwy[i] - pney[i] - pnwy[i];
        let mass = m.mass[mt as usize];
        let slot = bc[i];
        let (vxo, vyo) = (vxs[i], vys[i]);
        let (vx, vy) = if slot == NO_BC {
            (
                integrate_dof(Dof::Free, fx, vxo, mass, p.dt, p.rate, p.alpha, sums),
                integrate_dof(Dof::Free, fy, vyo, mass, p.dt, p.rate, p.alpha, sums),
            )
        } else {
            c.bcf[slot as usize - c.slot0] = [fx, fy];
            let rule = m.bc_rules[m.bc_sites[slot as usize].1 as usize];
            (
                integrate_dof(rule.x, fx, vxo, mass, p.dt, p.rate, p.alpha, sums),
                integrate_dof(rule.y, fy, vyo, mass, p.dt, p.rate, p.alpha, sums),
            )
        };
        vxs[i] = vx;
        vys[i] = vy;
        ux2[i] = ux[i] + vx * p.dt;
        uy2[i] = uy[i] + vy * p.dt;
        sums.kinetic += 0.5 * mass * (vx * vx + vy * vy);
    }
}

fn run_chunk(sh: &Shared, c: &mut ChunkMut) {
    let nx = sh.model.lattice.nx;
    let r0 = c.r0;
    // Halo: the bonds of row r0-1 (owned by the chunk below) pulling on row r0.
    {
        let sc = &mut *c.scratch;
        strain_row(sh, r0 - 1, &mut sc.s_next);
        strain_row(sh, r0, &mut sc.s_cur);
        let (h0, rest) = sc.halo.split_at_mut(nx);
        let (h1, h2) = rest.split_at_mut(nx);
        bond_row(
            sh,
            r0 - 1,
            1,
            &sc.s_next,
            &sc.s_cur,
            [h0, h1, h2],
            &mut sc.f_prev,
            None,
        );
    }
    for j in r0..c.r1 {
        let l0 = (j - r0) * nx;
        {
            let sc = &mut *c.scratch;
            strain_row(sh, j + 1, &mut sc.s_next);
            let [d0, d1, d2] = &mut c.dmg;
            let dm = [
                &mut d0[l0..l0 + nx],
                &mut d1[l0..l0 + nx],
                &mut d2[l0..l0 + nx],
            ];
            let sums = &mut c.rows[j - r0];
            bond_row(
                sh,
                j,
                0,
                &sc.s_cur,
                &sc.s_next,
                dm,
                &mut sc.f_cur,
                Some((sums, &mut sc.events)),
            );
        }
        let (f_cur, f_prev) = {
            let sc = &mut *c.scratch;
            (
                std::mem::take(&mut sc.f_cur),
                std::mem::take(&mut sc.f_prev),
            )
        };
        integrate_row(sh, j, &f_cur, &f_prev, c);
        let sc = &mut *c.scratch;
        // The current row's bonds become the next row's "below" bonds.
        sc.f_prev = f_cur;
        sc.f_cur = f_prev;
        std::mem::swap(&mut sc.s_cur, &mut sc.s_next);
    }
}

fn split_rows<'a, T>(mut v: &'a mut [T], bounds: &[(usize, usize)], nx: usize) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len());
    let mut at = 0;
    for &(r0, r1) in bounds {
        let (_, rest) = v.split_at_mut(r0 * nx - at);
        let (mine, rest) = rest.split_at_mut((r1 - r0) * nx);
        out.push(mine);
        v = rest;
        at = r1 * nx;
    }
    out
}

/// Runs steps on a model; owns the second displacement buffer and the per-chunk scratch.
pub struct Stepper {
    classes: Vec<KClass>,
    shear_damage: bool,
    chunks: Vec<(usize, usize)>,
    scratch: Vec<Scratch>,
    ux2: Vec<f64>,
    uy2: Vec<f64>,
    rows: Vec<RowSums>,
    row_slot: Vec<usize>,
    #[cfg(feature = "parallel")]
    pool: Option<rayon::ThreadPool>,
}

/// Below this many sites a step is too short to share between threads.
pub const MIN_SITES_PER_CHUNK: usize = 12_000;

impl Stepper {
    /// `threads` = 0 uses all cores. The chunking never changes the result.
    pub fn new(model: &Model, threads: usize) -> Stepper {
        let lat = &model.lattice;
        #[cfg(feature = "parallel")]
        let threads = if threads == 0 {
            rayon::current_num_threads()
        } else {
            threads
        };
        #[cfg(not(feature = "parallel"))]
        let threads = {
            let _ = threads;
            1
        };
        let real_rows = lat.ny - 2;
        let by_size = (lat.sites() / MIN_SITES_PER_CHUNK).max(1);
        let n = threads.min(by_size).min((real_rows / 2).max(1)).max(1);
        Self::with_chunks(model, n, threads)
    }

    /// Explicit chunk count (tests use it to show the chunking does not change the answer).
    pub fn with_chunks(model: &Model, chunks: usize, threads: usize) -> Stepper {
        let lat = &model.lattice;
        let real_rows = lat.ny - 2;
        let n = chunks.clamp(1, real_rows.max(1));
        let bounds: Vec<(usize, usize)> = (0..n)
            .map(|c| (1 + c * real_rows / n, 1 + (c + 1) * real_rows / n))
            .filter(|(a, b)| b > a)
            .collect();
        #[cfg(feature = "parallel")]
        let pool = if threads > 1 && bounds.len() > 1 {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .ok()
        } else {
            None
        };
        #[cfg(not(feature = "parallel"))]
        let _ = threads;
        Stepper {
            classes: kernel_classes(model),
            shear_damage: model.classes.iter().any(|c| !c.shear.is_elastic()),
            scratch: bounds.iter().map(|_| Scratch::new(lat.nx)).collect(),
            chunks: bounds,
            ux2: vec![0.0; lat.sites()],
            uy2: vec![0.0; lat.sites()],
            rows: vec![RowSums::default(); lat.ny],
            row_slot: model.row_slot_start(),
            #[cfg(feature = "parallel")]
            pool,
        }
    }

    pub fn chunks(&self) -> usize {
        self.chunks.len()
    }

    /// Bytes of scratch state this stepper holds besides the model and state.
    pub fn bytes(&self) -> usize {
        (self.ux2.len() + self.uy2.len()) * 8
            + self
                .scratch
                .iter()
                .map(|s| (s.s_cur.len() * 2 + s.f_cur.len() * 2) * 8 + s.halo.len() * 4)
                .sum::<usize>()
    }

    /// Advance the state by one time step.
    pub fn step(&mut self, model: &Model, st: &mut State, p: StepParams, report: &mut StepReport) {
        let lat = &model.lattice;
        let nx = lat.nx;
        let ns = lat.sites();
        report.bc_force.resize(model.bc_sites.len(), [0.0; 2]);
        for r in self.rows.iter_mut() {
            *r = RowSums::default();
        }
        // Halo copies of the damage of each chunk's row below, taken before anyone writes.
        for (c, &(r0, _)) in self.chunks.iter().enumerate() {
            let h = &mut self.scratch[c].halo;
            for k in 0..3 {
                let a = k * ns + (r0 - 1) * nx;
                h[k * nx..(k + 1) * nx].copy_from_slice(&st.damage[a..a + nx]);
            }
            self.scratch[c].events.clear();
        }
        let sh = Shared {
            model,
            classes: &self.classes,
            ux: &st.ux,
            uy: &st.uy,
            mask: &st.mask,
            p,
            shear_damage: self.shear_damage,
        };
        let bounds = &self.chunks;
        let (dm0, rest) = st.damage.split_at_mut(ns);
        let (dm1, dm2) = rest.split_at_mut(ns);
        let mut ux2 = split_rows(&mut self.ux2, bounds, nx).into_iter();
        let mut uy2 = split_rows(&mut self.uy2, bounds, nx).into_iter();
        let mut vx = split_rows(&mut st.vx, bounds, nx).into_iter();
        let mut vy = split_rows(&mut st.vy, bounds, nx).into_iter();
        let mut d0 = split_rows(dm0, bounds, nx).into_iter();
        let mut d1 = split_rows(dm1, bounds, nx).into_iter();
        let mut d2 = split_rows(dm2, bounds, nx).into_iter();
        let mut rows = split_rows(&mut self.rows, bounds, 1).into_iter();
        let slot_bounds: Vec<(usize, usize)> = bounds
            .iter()
            .map(|&(a, b)| (self.row_slot[a], self.row_slot[b]))
            .collect();
        let mut bcf = split_rows(&mut report.bc_force, &slot_bounds, 1).into_iter();
        let mut scratch = self.scratch.iter_mut();
        let mut work: Vec<ChunkMut> = Vec::with_capacity(bounds.len());
        for (c, &(r0, r1)) in bounds.iter().enumerate() {
            work.push(ChunkMut {
                r0,
                r1,
                ux2: ux2.next().unwrap(),
                uy2: uy2.next().unwrap(),
                vx: vx.next().unwrap(),
                vy: vy.next().unwrap(),
                dmg: [d0.next().unwrap(), d1.next().unwrap(), d2.next().unwrap()],
                bcf: bcf.next().unwrap(),
                slot0: slot_bounds[c].0,
                rows: rows.next().unwrap(),
                scratch: scratch.next().unwrap(),
            });
        }
        #[cfg(feature = "parallel")]
        {
            if let Some(pool) = &self.pool {
                use rayon::prelude::*;
                pool.install(|| work.par_iter_mut().for_each(|c| run_chunk(&sh, c)));
            } else {
                work.iter_mut().for_each(|c| run_chunk(&sh, c));
            }
        }
        #[cfg(not(feature = "parallel"))]
        work.iter_mut().for_each(|c| run_chunk(&sh, c));
        drop(work);
        std::mem::swap(&mut st.ux, &mut self.ux2);
        std::mem::swap(&mut st.uy, &mut self.uy2);
        let mut total = RowSums::default();
        for r in &self.rows {
            total.add(r);
        }
        report.sums = total;
        report.events.clear();
        for sc in &self.scratch {
            report.events.extend_from_slice(&sc.events);
        }
        apply_cluster_exits(lat, &mut st.mask, &report.events);
        st.step += 1;
        st.time_s += p.dt;
    }
}

/// A bond leaving the clusters removes each end from the other's cluster.
pub fn apply_cluster_exits(lat: &Lattice, mask: &mut [u8], events: &[BondEvent]) {
    let ns = lat.sites();
    for e in events.iter().filter(|e| e.left_cluster) {
        let b = e.bond as usize;
        let (k, s) = (b / ns, b % ns);
        mask[s] &= !(1 << k);
        let t = lat.neighbour(s, k);
        mask[t] &= !(1 << (k + 3));
    }
}
