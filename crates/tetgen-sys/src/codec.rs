//! The little-endian binary files exchanged with the worker process: the input (switches and
//! PLC) and the output (a mesh or an error code). Every count is checked against the bytes
//! left before anything is allocated.

use crate::{Plc, Region, Switches, TetMesh, TetgenError};

const INPUT_MAGIC: &[u8; 8] = b"NAPETGI1";
const OUTPUT_MAGIC: &[u8; 8] = b"NAPETGO1";

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: usize) {
        self.0.extend_from_slice(&(v as u64).to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn opt(&mut self, v: Option<f64>) {
        self.f64(v.unwrap_or(f64::NAN));
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

fn corrupt(what: &str) -> TetgenError {
    TetgenError::Worker(format!("corrupt worker file: {what}"))
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], TetgenError> {
        let end = self
            .pos
            .checked_add(n)
            .ok_or_else(|| corrupt("length overflow"))?;
        let s = self
            .bytes
            .get(self.pos..end)
            .ok_or_else(|| corrupt("truncated"))?;
        self.pos = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], TetgenError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, TetgenError> {
        Ok(self.array::<1>()?[0])
    }
    fn u32(&mut self) -> Result<u32, TetgenError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn i32(&mut self) -> Result<i32, TetgenError> {
        Ok(i32::from_le_bytes(self.array()?))
    }
    fn f64(&mut self) -> Result<f64, TetgenError> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    fn opt(&mut self) -> Result<Option<f64>, TetgenError> {
        let v = self.f64()?;
        Ok(if v.is_nan() { None } else { Some(v) })
    }
    /// A count of items of at least `item_bytes` each that must fit in the bytes left.
    fn count(&mut self, item_bytes: usize) -> Result<usize, TetgenError> {
        let n = usize::try_from(u64::from_le_bytes(self.array()?))
            .map_err(|_| corrupt("count too large"))?;
        let need = n
            .checked_mul(item_bytes)
            .ok_or_else(|| corrupt("count too large"))?;
        if need > self.bytes.len() - self.pos {
            return Err(corrupt("count exceeds the file"));
        }
        Ok(n)
    }
    fn point(&mut self) -> Result<[f64; 3], TetgenError> {
        Ok([self.f64()?, self.f64()?, self.f64()?])
    }
    fn magic(&mut self, m: &[u8; 8]) -> Result<(), TetgenError> {
        if self.take(8)? != m {
            return Err(corrupt("bad magic"));
        }
        Ok(())
    }
    fn finish(&self) -> Result<(), TetgenError> {
        if self.pos != self.bytes.len() {
            return Err(corrupt("trailing bytes"));
        }
        Ok(())
    }
}

/// Serialises the worker's input.
pub(crate) fn encode_input(plc: &Plc, sw: &Switches) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(
        64 + plc.points.len() * 24 + plc.facets.len() * 16,
    ));
    w.0.extend_from_slice(INPUT_MAGIC);
    w.opt(sw.max_volume);
    w.opt(sw.radius_edge);
    w.opt(sw.min_dihedral_deg);
    w.opt(sw.tolerance);
    w.u8(u8::from(sw.preserve_surface)
        | u8::from(sw.region_attributes) << 1
        | u8::from(sw.quiet) << 2);
    w.u64(plc.points.len());
    for p in &plc.points {
        p.iter().for_each(|&c| w.f64(c));
    }
    w.u64(plc.facets.len());
    for f in &plc.facets {
        w.u32(f.len() as u32);
        f.iter().for_each(|&v| w.u32(v));
    }
    w.u64(plc.facet_markers.len());
    plc.facet_markers.iter().for_each(|&m| w.i32(m));
    w.u64(plc.holes.len());
    for p in &plc.holes {
        p.iter().for_each(|&c| w.f64(c));
    }
    w.u64(plc.regions.len());
    for r in &plc.regions {
        r.seed.iter().for_each(|&c| w.f64(c));
        w.f64(r.attribute);
        w.opt(r.max_volume);
    }
    w.0
}

/// Parses the worker's input.
pub(crate) fn decode_input(bytes: &[u8]) -> Result<(Plc, Switches), TetgenError> {
    let mut r = Reader { bytes, pos: 0 };
    r.magic(INPUT_MAGIC)?;
    let max_volume = r.opt()?;
    let radius_edge = r.opt()?;
    let min_dihedral_deg = r.opt()?;
    let tolerance = r.opt()?;
    let flags = r.u8()?;
    let sw = Switches {
        max_volume,
        radius_edge,
        min_dihedral_deg,
        tolerance,
        preserve_surface: flags & 1 != 0,
        region_attributes: flags & 2 != 0,
        quiet: flags & 4 != 0,
    };
    let n = r.count(24)?;
    let points = (0..n).map(|_| r.point()).collect::<Result<Vec<_>, _>>()?;
    let n = r.count(4)?;
    let mut facets = Vec::with_capacity(n);
    for _ in 0..n {
        let len = r.u32()? as usize;
        if len.checked_mul(4).is_none_or(|b| b > bytes.len() - r.pos) {
            return Err(corrupt("facet length exceeds the file"));
        }
        facets.push((0..len).map(|_| r.u32()).collect::<Result<Vec<_>, _>>()?);
    }
    let n = r.count(4)?;
    let facet_markers = (0..n).map(|_| r.i32()).collect::<Result<Vec<_>, _>>()?;
    let n = r.count(24)?;
    let holes = (0..n).map(|_| r.point()).collect::<Result<Vec<_>, _>>()?;
    let n = r.count(40)?;
    let mut regions = Vec::with_capacity(n);
    for _ in 0..n {
        regions.push(Region {
            seed: r.point()?,
            attribute: r.f64()?,
            max_volume: r.opt()?,
        });
    }
    r.finish()?;
    Ok((
        Plc {
            points,
            facets,
            facet_markers,
            holes,
            regions,
        },
        sw,
    ))
}

/// Serialises the worker's result.
pub(crate) fn encode_output(result: &Result<TetMesh, TetgenError>) -> Vec<u8> {
    let mut w = Writer(Vec::new());
    w.0.extend_from_slice(OUTPUT_MAGIC);
    match result {
        Ok(m) => {
            w.i32(0);
            w.u64(m.points.len());
            for p in &m.points {
                p.iter().for_each(|&c| w.f64(c));
            }
            w.u64(m.tets.len());
            for t in &m.tets {
                t.iter().for_each(|&v| w.u32(v));
            }
            w.u64(m.attributes_per_tet);
            w.u64(m.tet_attributes.len());
            m.tet_attributes.iter().for_each(|&a| w.f64(a));
            w.u64(m.boundary_faces.len());
            for f in &m.boundary_faces {
                f.iter().for_each(|&v| w.u32(v));
            }
            w.u64(m.boundary_markers.len());
            m.boundary_markers.iter().for_each(|&v| w.i32(v));
        }
        Err(e) => {
            w.i32(e.to_code());
            let msg = e.to_string();
            w.u64(msg.len());
            w.0.extend_from_slice(msg.as_bytes());
        }
    }
    w.0
}

/// Parses the worker's result.
pub(crate) fn decode_output(bytes: &[u8]) -> Result<TetMesh, TetgenError> {
    let mut r = Reader { bytes, pos: 0 };
    r.magic(OUTPUT_MAGIC)?;
    let code = r.i32()?;
    if code != 0 {
        let n = r.count(1)?;
        let msg = String::from_utf8_lossy(r.take(n)?).into_owned();
        r.finish()?;
        return Err(match code {
            1001 => TetgenError::NoTetrahedra,
            1002 => TetgenError::InvalidInput(
                msg.strip_prefix("invalid TetGen input: ")
                    .unwrap_or(&msg)
                    .to_string(),
            ),
            1003 => TetgenError::Worker(msg),
            c => TetgenError::from_code(c),
        });
    }
    let n = r.count(24)?;
    let points = (0..n).map(|_| r.point()).collect::<Result<Vec<_>, _>>()?;
    let n = r.count(16)?;
    let tets = (0..n)
        .map(|_| Ok([r.u32()?, r.u32()?, r.u32()?, r.u32()?]))
        .collect::<Result<Vec<_>, TetgenError>>()?;
    let attributes_per_tet = r.count(0)?;
    let n = r.count(8)?;
    let tet_attributes = (0..n).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?;
    let n = r.count(12)?;
    let boundary_faces = (0..n)
        .map(|_| Ok([r.u32()?, r.u32()?, r.u32()?]))
        .collect::<Result<Vec<_>, TetgenError>>()?;
    let n = r.count(4)?;
    let boundary_markers = (0..n).map(|_| r.i32()).collect::<Result<Vec<_>, _>>()?;
    r.finish()?;
    let np = points.len();
    let in_range = |v: &u32| (*v as usize) < np;
    if !tets.iter().flatten().all(in_range)
        || !boundary_faces.iter().flatten().all(in_range)
        || tet_attributes.len() != attributes_per_tet.saturating_mul(tets.len())
        || boundary_markers.len() != boundary_faces.len()
    {
        return Err(corrupt("inconsistent mesh"));
    }
    Ok(TetMesh {
        points,
        tets,
        tet_attributes,
        attributes_per_tet,
        boundary_faces,
        boundary_markers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_round_trips() {
        let plc = Plc {
            points: vec![[0.0, 1.0, 2.0], [3.0, 4.0, 5.5]],
            facets: vec![vec![0, 1, 0], vec![1, 0, 1, 0]],
            facet_markers: vec![3, -4],
            holes: vec![[9.0, 8.0, 7.0]],
            regions: vec![Region {
                seed: [1.0, 1.0, 1.0],
                attribute: 2.0,
                max_volume: Some(0.5),
            }],
        };
        let sw = Switches {
            max_volume: Some(1.5),
            radius_edge: Some(2.0),
            min_dihedral_deg: None,
            preserve_surface: true,
            region_attributes: false,
            tolerance: Some(1e-9),
            quiet: true,
        };
        let (p2, s2) = decode_input(&encode_input(&plc, &sw)).unwrap();
        assert_eq!(p2, plc);
        assert_eq!(s2, sw);
    }

    #[test]
    fn output_round_trips_and_truncation_is_caught() {
        let m = TetMesh {
            points: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            tets: vec![[0, 1, 2, 3]],
            tet_attributes: vec![5.0],
            attributes_per_tet: 1,
            boundary_faces: vec![[0, 2, 1]],
            boundary_markers: vec![1],
        };
        let bytes = encode_output(&Ok(m.clone()));
        assert_eq!(decode_output(&bytes).unwrap(), m);
        for cut in [0, 7, 12, bytes.len() - 1] {
            assert!(decode_output(&bytes[..cut]).is_err());
        }
        let err = encode_output(&Err(TetgenError::SelfIntersection));
        assert!(matches!(
            decode_output(&err),
            Err(TetgenError::SelfIntersection)
        ));
    }

    #[test]
    fn huge_counts_do_not_allocate() {
        let mut bytes = INPUT_MAGIC.to_vec();
        bytes.extend_from_slice(&[0u8; 33]);
        bytes.extend_from_slice(&u64::MAX.to_le_bytes());
        assert!(decode_input(&bytes).is_err());
    }
}
