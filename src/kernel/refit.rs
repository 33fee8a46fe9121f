//! Cluster refits: when a bond's damage moves a particle's cluster, its strain weights are
//! refitted between steps, with the change of the elastic energy booked.

use super::bond::{bond_energy, deformation, KClass};
use super::strain::full_cluster_strain;
use super::{BondEvent, FULL_CLUSTER};
use crate::cluster::CustomCursor;
use crate::lattice::DIRS;
use crate::model::{Model, State};

/// A bond whose cluster weight changed gives both its ends new clusters (from the damage at the end
/// of the step, so that the next step's strain and forces use one set of weights). Returns the
/// change of the elastic energy of the bonds touching the refitted sites.
pub fn update_clusters(
    model: &Model,
    classes: &[KClass],
    st: &mut State,
    events: &[BondEvent],
) -> f64 {
    let lat = &model.lattice;
    let ns = lat.sites();
    // A site with several fading bonds is fitted once.
    let mut sites: Vec<usize> = events
        .iter()
        .filter(|e| e.cluster_changed)
        .flat_map(|e| {
            let b = e.bond as usize;
            let (k, s) = (b / ns, b % ns);
            [s, lat.neighbour(s, k)]
        })
        .collect();
    if sites.is_empty() {
        return 0.0;
    }
    sites.sort_unstable();
    sites.dedup();
    let bonds = bonds_of_sites(model, &sites);
    let before = bonds_energy(model, classes, st, &bonds);
    for &site in &sites {
        let (mask, w) = model.site_cluster(&st.damage, site);
        st.mask[site] = mask;
        st.custom.set(site, w);
    }
    let after = bonds_energy(model, classes, st, &bonds);
    after - before
}

/// The bonds with an end at one of `sites` (sorted), each once.
pub(super) fn bonds_of_sites(model: &Model, sites: &[usize]) -> Vec<usize> {
    let lat = &model.lattice;
    let mut bonds: Vec<usize> = sites
        .iter()
        .flat_map(|&s| {
            (0..6)
                .filter(move |&k| lat.has_bond(s, k))
                .map(move |k| lat.bond_index(s, k))
        })
        .collect();
    bonds.sort_unstable();
    bonds.dedup();
    bonds
}

/// The cluster strain of site `s` from the state's displacements, masks and weights (`custom`
/// walks forward: sites asked for must not decrease).
pub(super) fn site_strain<'a>(
    model: &'a Model,
    st: &'a State,
    custom: &mut CustomCursor<'a>,
    s: usize,
) -> [f64; 3] {
    let lat = &model.lattice;
    if !lat.is_present(s) {
        return [0.0; 3];
    }
    let w = model.weights(custom, s, st.mask[s]);
    if st.mask[s] == FULL_CLUSTER {
        let ux: [&[f64]; 6] = std::array::from_fn(|k| &st.ux[lat.neighbour(s, k)..][..1]);
        let uy: [&[f64]; 6] = std::array::from_fn(|k| &st.uy[lat.neighbour(s, k)..][..1]);
        return full_cluster_strain(w, &ux, &uy, 0);
    }
    let (mut gxx, mut gxy, mut gyx, mut gyy) = (0.0, 0.0, 0.0, 0.0);
    for (k, wk) in w.iter().enumerate() {
        let j = lat.neighbour(s, k);
        let (dx, dy) = (st.ux[j] - st.ux[s], st.uy[j] - st.uy[s]);
        gxx += wk[0] * dx;
        gxy += wk[1] * dx;
        gyx += wk[0] * dy;
        gyy += wk[1] * dy;
    }
    [gxx, gyy, 0.5 * (gxy + gyx)]
}

/// Σ ½ (1 − D)(k_n u_n² + k_s |u_s|²) (closed bonds: `bond_energy`) over `bonds`, at the state's displacements and clusters.
pub(super) fn bonds_energy(model: &Model, classes: &[KClass], st: &State, bonds: &[usize]) -> f64 {
    let lat = &model.lattice;
    let ns = lat.sites();
    let ends_of = |b: usize| {
        let (k, s) = (b / ns, b % ns);
        (k, s, lat.neighbour(s, k))
    };
    // Each end's strain once (a site ends up to six of these bonds), in increasing site order
    // so that one cursor walks the fading sites' weights.
    let mut ends: Vec<usize> = bonds
        .iter()
        .flat_map(|&b| {
            let (_, s, j) = ends_of(b);
            [s, j]
        })
        .collect();
    ends.sort_unstable();
    ends.dedup();
    let mut custom = st.custom.cursor(ends.first().copied().unwrap_or(0));
    let strains: Vec<[f64; 3]> = ends
        .iter()
        .map(|&s| site_strain(model, st, &mut custom, s))
        .collect();
    let strain = |s: usize| strains[ends.binary_search(&s).expect("an end")];
    bonds
        .iter()
        .map(|&b| {
            let (k, s, j) = ends_of(b);
            let (ei, ej) = (strain(s), strain(j));
            let es = std::array::from_fn(|c| ei[c] + ej[c]);
            let du = [st.ux[j] - st.ux[s], st.uy[j] - st.uy[s]];
            let c = &classes[model.bond_class[b] as usize];
            let (un, _, us2, _) = deformation(DIRS[k], du, es, lat.d, c.rot);
            bond_energy(c, 1.0 - st.damage[b] as f64, un, us2).0
        })
        .sum()
}
