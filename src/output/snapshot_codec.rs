//! The snapshot log's record: a [`Snapshot`] as plain little-endian numbers, each float
//! as its bits (exact, NaN included). Lengths come before their lists. Serde's CBOR was
//! the log's cost (2.8 % of the default run: a tag and a dispatch per number); this is a
//! copy. Decoding checks every length against the bytes left, so a damaged record is an
//! error, never a panic or a huge allocation.

use super::snapshot::{BarKind, BarSample, Snapshot};

/// `s` as a record.
pub fn encode(s: &Snapshot) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(size_hint(s)));
    w.f64(s.time_s);
    w.len(s.phase.len());
    w.0.extend_from_slice(s.phase.as_bytes());
    w.points(&s.centres);
    w.len(s.triangles.len());
    for t in &s.triangles {
        t.iter().for_each(|&i| w.len(i));
    }
    w.len(s.cells.len());
    s.cells.iter().for_each(|c| w.points(c));
    w.len(s.cell_area_ratio.len());
    s.cell_area_ratio.iter().for_each(|&r| w.f64(r));
    w.len(s.bars.len());
    for b in &s.bars {
        [b.a[0], b.a[1], b.b[0], b.b[1]]
            .iter()
            .for_each(|&x| w.f64(x));
        w.0.push(b.kind.code() as u8);
        w.f64(b.tension);
        w.f64(b.strain);
    }
    match &s.wound {
        None => w.0.push(0),
        Some(p) => {
            w.0.push(1);
            w.points(p);
        }
    }
    w.0
}

/// The snapshot of a record; the error says what does not fit.
pub fn decode(bytes: &[u8]) -> Result<Snapshot, String> {
    let mut r = Reader { bytes, at: 0 };
    let time_s = r.f64()?;
    let n = r.len(1)?;
    let phase = String::from_utf8(r.take(n)?.to_vec()).map_err(|e| format!("phase: {e}"))?;
    let centres = r.points()?;
    let n = r.len(24)?;
    let triangles = (0..n)
        .map(|_| Ok([r.index()?, r.index()?, r.index()?]))
        .collect::<Result<_, String>>()?;
    let n = r.len(8)?;
    let cells = (0..n).map(|_| r.points()).collect::<Result<_, _>>()?;
    let n = r.len(8)?;
    let cell_area_ratio = (0..n).map(|_| r.f64()).collect::<Result<_, _>>()?;
    let n = r.len(49)?;
    let bars = (0..n).map(|_| r.bar()).collect::<Result<_, _>>()?;
    let wound = match r.take(1)?[0] {
        0 => None,
        1 => Some(r.points()?),
        k => return Err(format!("wound flag {k} at byte {}", r.at - 1)),
    };
    if r.at != bytes.len() {
        return Err(format!("{} bytes past the snapshot", bytes.len() - r.at));
    }
    Ok(Snapshot {
        time_s,
        phase,
        centres,
        triangles,
        cells,
        cell_area_ratio,
        bars,
        wound,
    })
}

/// The bytes of `s`'s record, to allocate once.
fn size_hint(s: &Snapshot) -> usize {
    let corners: usize = s.cells.iter().map(Vec::len).sum();
    let wound = s.wound.as_ref().map_or(0, Vec::len);
    72 + s.phase.len()
        + 16 * (s.centres.len() + corners + wound)
        + 24 * s.triangles.len()
        + 16 * s.cells.len()
        + 49 * s.bars.len()
}

struct Writer(Vec<u8>);

impl Writer {
    fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_bits().to_le_bytes());
    }

    fn len(&mut self, n: usize) {
        self.0.extend_from_slice(&(n as u64).to_le_bytes());
    }

    fn points(&mut self, p: &[[f64; 2]]) {
        self.len(p.len());
        for q in p {
            self.f64(q[0]);
            self.f64(q[1]);
        }
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| {
            format!(
                "{n} bytes wanted at byte {} of {}",
                self.at,
                self.bytes.len()
            )
        })?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn u64(&mut self) -> Result<u64, String> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes taken")))
    }

    fn f64(&mut self) -> Result<f64, String> {
        self.u64().map(f64::from_bits)
    }

    fn index(&mut self) -> Result<usize, String> {
        let at = self.at;
        usize::try_from(self.u64()?).map_err(|_| format!("an index too large at byte {at}"))
    }

    /// A list's length, of items at least `item` bytes each, checked against the bytes
    /// left so that a damaged length cannot ask for more than the record holds.
    fn len(&mut self, item: usize) -> Result<usize, String> {
        let at = self.at;
        let n = self.index()?;
        let left = self.bytes.len() - self.at;
        if n.checked_mul(item).is_none_or(|b| b > left) {
            return Err(format!(
                "a list of {n} at byte {at}, with {left} bytes left"
            ));
        }
        Ok(n)
    }

    fn points(&mut self) -> Result<Vec<[f64; 2]>, String> {
        let n = self.len(16)?;
        (0..n).map(|_| Ok([self.f64()?, self.f64()?])).collect()
    }

    fn bar(&mut self) -> Result<BarSample, String> {
        let (a, b) = ([self.f64()?, self.f64()?], [self.f64()?, self.f64()?]);
        let code = i32::from(self.take(1)?[0]);
        let kind = [BarKind::Nodal, BarKind::Vertex, BarKind::WoundEdge]
            .into_iter()
            .find(|k| k.code() == code)
            .ok_or_else(|| format!("bar kind {code} at byte {}", self.at - 1))?;
        Ok(BarSample {
            a,
            b,
            kind,
            tension: self.f64()?,
            strain: self.f64()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap() -> Snapshot {
        let bar = |kind, t: f64| BarSample {
            a: [t, -0.0],
            b: [f64::MIN_POSITIVE, 1e300],
            kind,
            tension: t,
            strain: f64::NAN,
        };
        Snapshot {
            time_s: 1.0 / 3.0,
            phase: "closure ü".into(),
            centres: vec![[0.0, 1.0], [f64::INFINITY, -2.5]],
            triangles: vec![[0, 1, 0], [1, 1, usize::MAX >> 1]],
            cells: vec![vec![[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]], vec![]],
            cell_area_ratio: vec![f64::NAN, 0.9],
            bars: vec![
                bar(BarKind::Nodal, 0.5),
                bar(BarKind::Vertex, -1e-300),
                bar(BarKind::WoundEdge, 7.0),
            ],
            wound: Some(vec![[1.0, 2.0]]),
        }
    }

    /// `{:?}` compares exactly, NaN included.
    fn text(s: &Snapshot) -> String {
        format!("{s:?}")
    }

    #[test]
    fn a_record_gives_back_its_snapshot_bit_for_bit() {
        let s = snap();
        let bytes = encode(&s);
        assert!(bytes.len() <= size_hint(&s));
        let back = decode(&bytes).unwrap();
        assert_eq!(text(&back), text(&s));
        assert_eq!(back.centres[0][1].to_bits(), s.centres[0][1].to_bits());
        let none = Snapshot {
            wound: None,
            ..Snapshot::default()
        };
        assert_eq!(text(&decode(&encode(&none)).unwrap()), text(&none));
    }

    /// Every cut of a record, a record with bytes past its end, and one whose lengths or
    /// codes are damaged is an error, not a panic.
    #[test]
    fn a_damaged_record_is_an_error() {
        let bytes = encode(&snap());
        for n in 0..bytes.len() {
            assert!(decode(&bytes[..n]).is_err(), "cut at {n}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).unwrap_err().contains("past the snapshot"));
        for at in [8, 8 + 8 + "closure ü".len()] {
            let mut bad = bytes.clone();
            bad[at + 7] = 0x7f;
            assert!(decode(&bad).unwrap_err().contains("a list of"), "at {at}");
        }
        let mut bad = bytes;
        let wound_flag = bad.len() - 8 - 16 - 1;
        bad[wound_flag] = 9;
        assert!(decode(&bad).unwrap_err().contains("wound flag 9"));
    }
}
