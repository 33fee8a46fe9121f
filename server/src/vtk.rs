//! The ParaView series of a finished job as a zip archive, written once to the job's directory.

use crate::files::{FrameReader, JobFiles};
use std::io::{self, BufWriter, Write};
use zip::write::SimpleFileOptions;

pub fn write_zip(files: &JobFiles, spec_json: &str, frames: u64) -> io::Result<()> {
    let invalid = |e: String| io::Error::new(io::ErrorKind::InvalidData, e);
    let spec = dlsm::Spec::from_json(spec_json).map_err(|e| invalid(e.to_string()))?;
    // The lattice is rebuilt from the spec (deterministic, either lattice) rather than stored a
    // second time.
    let graph = dlsm::sim::bond_graph_of(&spec).map_err(|e| invalid(e.to_string()))?;
    let tmp = files.dir.join("vtk.zip.partial");
    let mut zip = zip::ZipWriter::new(BufWriter::new(std::fs::File::create(&tmp)?));
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut reader = FrameReader::open(files)?;
    let mut entries = Vec::new();
    for n in 0..frames {
        let snap = reader.snapshot(n)?;
        let name = format!("vtk/frame_{n:06}.vtp");
        zip.start_file(name.as_str(), opts)
            .map_err(|e| invalid(e.to_string()))?;
        dlsm::export::write_vtp(&mut zip, &graph, &snap)?;
        entries.push((snap.time_s, name));
    }
    zip.start_file("frames.pvd", opts)
        .map_err(|e| invalid(e.to_string()))?;
    dlsm::export::write_pvd(&mut zip, &entries)?;
    zip.finish().map_err(|e| invalid(e.to_string()))?.flush()?;
    // Renamed into place only when complete, so a crash never leaves a truncated archive.
    std::fs::rename(tmp, files.vtk_zip())
}
