//! Exports: a ParaView series (`.vtp` per frame — particles with displacement, bonds with damage —
//! and a `.pvd` index). Written to any `std::io::Write`, never from the hot loop.

use crate::bond_graph::BondGraph;
use crate::frame::Snapshot;
use std::io::{self, Write};

/// One frame as VTK XML PolyData (ASCII): points in mm, `displacement_mm` per point, `damage` per
/// bond (line cell).
pub fn write_vtp(w: &mut impl Write, g: &BondGraph, snap: &Snapshot) -> io::Result<()> {
    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        w,
        r#"<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">"#
    )?;
    writeln!(w, "<PolyData>")?;
    writeln!(
        w,
        r#"<Piece NumberOfPoints="{}" NumberOfLines="{}">"#,
        g.particles(),
        g.bonds()
    )?;
    writeln!(w, "<Points>")?;
    writeln!(
        w,
        r#"<DataArray type="Float32" NumberOfComponents="3" format="ascii">"#
    )?;
    for p in 0..g.particles() {
        writeln!(w, "{} {} 0", g.x[p] * 1e3, g.y[p] * 1e3)?;
    }
    writeln!(w, "</DataArray>\n</Points>")?;
    if let Some(u) = &snap.displacement_mm {
        writeln!(w, r#"<PointData Vectors="displacement_mm">"#)?;
        writeln!(
            w,
            r#"<DataArray type="Float32" Name="displacement_mm" NumberOfComponents="3" format="ascii">"#
        )?;
        for d in u {
            writeln!(w, "{} {} 0", d[0], d[1])?;
        }
        writeln!(w, "</DataArray>\n</PointData>")?;
    }
    writeln!(w, r#"<CellData Scalars="damage">"#)?;
    writeln!(
        w,
        r#"<DataArray type="Float32" Name="damage" format="ascii">"#
    )?;
    for q in &snap.damage {
        let d = if *q == 255 { 1.0 } else { *q as f32 / 254.0 };
        writeln!(w, "{d}")?;
    }
    writeln!(w, "</DataArray>\n</CellData>")?;
    writeln!(w, "<Lines>")?;
    writeln!(
        w,
        r#"<DataArray type="Int32" Name="connectivity" format="ascii">"#
    )?;
    for e in 0..g.bonds() {
        writeln!(w, "{} {}", g.a[e], g.b[e])?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(
        w,
        r#"<DataArray type="Int32" Name="offsets" format="ascii">"#
    )?;
    for i in 0..g.bonds() {
        writeln!(w, "{}", 2 * (i + 1))?;
    }
    writeln!(
        w,
        "</DataArray>\n</Lines>\n</Piece>\n</PolyData>\n</VTKFile>"
    )?;
    Ok(())
}

/// The `.pvd` collection listing frames as (time_s, file name).
pub fn write_pvd(w: &mut impl Write, frames: &[(f64, String)]) -> io::Result<()> {
    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        w,
        r#"<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">"#
    )?;
    writeln!(w, "<Collection>")?;
    for (t, f) in frames {
        writeln!(
            w,
            r#"<DataSet timestep="{t}" group="" part="0" file="{f}"/>"#
        )?;
    }
    writeln!(w, "</Collection>\n</VTKFile>")?;
    Ok(())
}
