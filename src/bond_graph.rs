//! The lattice as it is drawn and exported, whichever lattice it is: particles' positions and
//! materials, and each bond's two particles, in the canonical orders of frames and exports
//! (docs/frames.md). The regular lattice's are its present sites in site order and its bonds by
//! owner then direction; the irregular lattice's are its nodes and bonds in their own order.

use crate::lattice::Lattice;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct BondGraph {
    /// Particle positions (m).
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Material index per particle.
    pub material: Vec<u8>,
    /// Bond end points, particle indices into the arrays above.
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    /// The particle size D (m).
    pub d_m: f64,
}

impl BondGraph {
    pub fn of_lattice(lat: &Lattice) -> BondGraph {
        let mut index = vec![u32::MAX; lat.sites()];
        let mut g = BondGraph {
            d_m: lat.d,
            ..BondGraph::default()
        };
        for (k, s) in lat.particles().enumerate() {
            index[s] = k as u32;
            let p = lat.position(s);
            g.x.push(p[0]);
            g.y.push(p[1]);
            g.material.push(lat.site_material[s]);
        }
        for (_, s, k) in lat.bonds() {
            g.a.push(index[s]);
            g.b.push(index[lat.neighbour(s, k)]);
        }
        g
    }

    pub fn particles(&self) -> usize {
        self.x.len()
    }

    pub fn bonds(&self) -> usize {
        self.a.len()
    }
}
