//! The binary frame encoding shared by the command line, the server's stream and the browser.
//! `docs/frames.md` is the contract; this module is its only implementation.
//!
//! All numbers little-endian. Every message starts with an 8-byte header:
//! `b"DLSM"`, version (u8 = 1), kind (u8), flags (u8), reserved (u8 = 0).
//!
//! - kind 1, **lattice**: `particles: u32, bonds: u32, particle_size_mm: f32`, then per particle
//!   `x_mm: f32, y_mm: f32, material: u8` (9 bytes), then per bond `a: u32, b: u32` (particle
//!   indices), either lattice's (`BondGraph`).
//! - kind 2, **keyframe**: `step: u64, time_s: f64, bonds: u32`, then per bond its damage as u8
//!   (0 intact, 1..=254 softening with D ≈ q/254, 255 broken). With flag bit 0: `particles: u32`,
//!   then per particle `ux_mm: f32, uy_mm: f32`.
//! - kind 3, **delta**: `step: u64, time_s: f64, base_step: u64, changes: u32`, then per change
//!   `bond: u32, damage: u8` (5 bytes) relative to the frame at `base_step`; flag bit 0 as above.

use crate::bond_graph::BondGraph;

pub const MAGIC: &[u8; 4] = b"DLSM";
pub const VERSION: u8 = 1;
pub const KIND_LATTICE: u8 = 1;
pub const KIND_KEYFRAME: u8 = 2;
pub const KIND_DELTA: u8 = 3;
pub const FLAG_DISPLACEMENTS: u8 = 1;

/// Damage quantised to a byte: 0 intact, 255 fully broken, softening in between.
pub fn quantise(d: f32) -> u8 {
    if d >= 1.0 {
        255
    } else if d <= 0.0 {
        0
    } else {
        ((d * 254.0).round() as u8).clamp(1, 254)
    }
}

fn header(out: &mut Vec<u8>, kind: u8, flags: u8) {
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[VERSION, kind, flags, 0]);
}

/// The static lattice: particle positions and bond end points, in the canonical orders.
pub fn encode_lattice(g: &BondGraph) -> Vec<u8> {
    let (np, nb) = (g.particles(), g.bonds());
    let mut out = Vec::with_capacity(20 + np * 9 + nb * 8);
    header(&mut out, KIND_LATTICE, 0);
    out.extend_from_slice(&(np as u32).to_le_bytes());
    out.extend_from_slice(&(nb as u32).to_le_bytes());
    out.extend_from_slice(&((g.d_m * 1e3) as f32).to_le_bytes());
    for p in 0..np {
        out.extend_from_slice(&((g.x[p] * 1e3) as f32).to_le_bytes());
        out.extend_from_slice(&((g.y[p] * 1e3) as f32).to_le_bytes());
        out.push(g.material[p]);
    }
    for e in 0..nb {
        out.extend_from_slice(&g.a[e].to_le_bytes());
        out.extend_from_slice(&g.b[e].to_le_bytes());
    }
    out
}

/// A damage snapshot: quantised damage per bond (canonical order) and optional displacements (mm).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub step: u64,
    pub time_s: f64,
    pub damage: Vec<u8>,
    pub displacement_mm: Option<Vec<[f32; 2]>>,
}

impl Snapshot {
    pub fn encode_keyframe(&self) -> Vec<u8> {
        let flags = if self.displacement_mm.is_some() {
            FLAG_DISPLACEMENTS
        } else {
            0
        };
        let mut out = Vec::with_capacity(32 + self.damage.len());
        header(&mut out, KIND_KEYFRAME, flags);
        out.extend_from_slice(&self.step.to_le_bytes());
        out.extend_from_slice(&self.time_s.to_le_bytes());
        out.extend_from_slice(&(self.damage.len() as u32).to_le_bytes());
        out.extend_from_slice(&self.damage);
        self.push_displacements(&mut out);
        out
    }

    /// The changes since `base` (same lattice).
    pub fn encode_delta(&self, base: &Snapshot) -> Vec<u8> {
        let flags = if self.displacement_mm.is_some() {
            FLAG_DISPLACEMENTS
        } else {
            0
        };
        let changes: Vec<(u32, u8)> = self
            .damage
            .iter()
            .zip(&base.damage)
            .enumerate()
            .filter(|(_, (a, b))| a != b)
            .map(|(i, (a, _))| (i as u32, *a))
            .collect();
        let mut out = Vec::with_capacity(40 + changes.len() * 5);
        header(&mut out, KIND_DELTA, flags);
        out.extend_from_slice(&self.step.to_le_bytes());
        out.extend_from_slice(&self.time_s.to_le_bytes());
        out.extend_from_slice(&base.step.to_le_bytes());
        out.extend_from_slice(&(changes.len() as u32).to_le_bytes());
        for (i, q) in changes {
            out.extend_from_slice(&i.to_le_bytes());
            out.push(q);
        }
        self.push_displacements(&mut out);
        out
    }

    fn push_displacements(&self, out: &mut Vec<u8>) {
        if let Some(u) = &self.displacement_mm {
            out.extend_from_slice(&(u.len() as u32).to_le_bytes());
            for p in u {
                out.extend_from_slice(&p[0].to_le_bytes());
                out.extend_from_slice(&p[1].to_le_bytes());
            }
        }
    }
}

/// Errors reading a frame.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FrameError {
    #[error("not a DLSM frame (bad magic or version)")]
    BadHeader,
    #[error("frame truncated")]
    Truncated,
    #[error("delta frame does not apply: {0}")]
    Mismatch(&'static str),
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], FrameError> {
        let end = self.at.checked_add(n).ok_or(FrameError::Truncated)?;
        let s = self.b.get(self.at..end).ok_or(FrameError::Truncated)?;
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, FrameError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64, FrameError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f32(&mut self) -> Result<f32, FrameError> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, FrameError> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
}

/// Decode a keyframe, or apply a delta to `base` (which must be the frame at its `base_step`).
pub fn decode(bytes: &[u8], base: Option<&Snapshot>) -> Result<Snapshot, FrameError> {
    let mut r = Reader { b: bytes, at: 0 };
    let h = r.take(8)?;
    if &h[..4] != MAGIC || h[4] != VERSION {
        return Err(FrameError::BadHeader);
    }
    let (kind, flags) = (h[5], h[6]);
    let step = r.u64()?;
    let time_s = r.f64()?;
    let damage = match kind {
        KIND_KEYFRAME => {
            let n = r.u32()? as usize;
            r.take(n)?.to_vec()
        }
        KIND_DELTA => {
            let base_step = r.u64()?;
            let base = base.ok_or(FrameError::Mismatch("no base frame"))?;
            if base.step != base_step {
                return Err(FrameError::Mismatch("base step differs"));
            }
            let mut d = base.damage.clone();
            let n = r.u32()? as usize;
            for _ in 0..n {
                let i = r.u32()? as usize;
                let q = r.take(1)?[0];
                *d.get_mut(i)
                    .ok_or(FrameError::Mismatch("bond index out of range"))? = q;
            }
            d
        }
        _ => return Err(FrameError::BadHeader),
    };
    let displacement_mm = if flags & FLAG_DISPLACEMENTS != 0 {
        let n = r.u32()? as usize;
        let mut v = Vec::with_capacity(n.min(1 << 24));
        for _ in 0..n {
            v.push([r.f32()?, r.f32()?]);
        }
        Some(v)
    } else {
        None
    };
    Ok(Snapshot {
        step,
        time_s,
        damage,
        displacement_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyframe_and_delta_round_trip() {
        let a = Snapshot {
            step: 10,
            time_s: 1e-3,
            damage: vec![0, 5, 255, 0],
            displacement_mm: Some(vec![[0.1, -0.2]; 3]),
        };
        let b = Snapshot {
            step: 20,
            time_s: 2e-3,
            damage: vec![0, 9, 255, 255],
            displacement_mm: Some(vec![[0.3, -0.4]; 3]),
        };
        assert_eq!(decode(&a.encode_keyframe(), None).unwrap(), a);
        let delta = b.encode_delta(&a);
        assert_eq!(decode(&delta, Some(&a)).unwrap(), b);
        assert_eq!(
            decode(&delta, Some(&b)),
            Err(FrameError::Mismatch("base step differs"))
        );
        assert_eq!(decode(&delta[..20], Some(&a)), Err(FrameError::Truncated));
    }

    #[test]
    fn quantise_keeps_intact_and_broken_apart_from_softening() {
        assert_eq!(quantise(0.0), 0);
        assert_eq!(quantise(1e-6), 1);
        assert_eq!(quantise(0.999_999), 254);
        assert_eq!(quantise(1.0), 255);
    }
}
