//! The tissue as tables with stable ids, the layout users of vertex-model codes (tyssue)
//! work with: cells, vertices, junction edges (vertex and wound-edge bars) and nodal bonds
//! (centre to centre).
//!
//! Cell ids are the cells' indices in the tissue as built: ablation removes cells but the
//! survivors keep their ids (the session maps current indices to them). A vertex of the
//! cell-centre triangulation is named by its three cells (`t:a-b-c`, ids sorted) and a
//! boundary vertex by the model's own boundary identifier (`b:42`), so both survive
//! topology changes as long as the vertex itself does.

use epimech::model::{BarRole, Tissue, VertexKey};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::IntoPyObjectExt;
use std::collections::BTreeMap;

/// The stable name of a vertex; `ids` maps current cell indices to cell ids.
fn vertex_id(key: &VertexKey, ids: &[usize]) -> String {
    match key {
        VertexKey::Tri(t) => {
            let mut c = t.map(|i| ids[i]);
            c.sort_unstable();
            format!("t:{}-{}-{}", c[0], c[1], c[2])
        }
        VertexKey::Free(b) => format!("b:{b}"),
    }
}

fn floats(py: Python<'_>, v: Vec<f64>) -> PyResult<PyObject> {
    v.into_pyarray(py).into_py_any(py)
}

fn ints(py: Python<'_>, v: Vec<i64>) -> PyResult<PyObject> {
    v.into_pyarray(py).into_py_any(py)
}

/// Cells: `id`, `x`, `y` (centre), `area`, `area_ratio` (A/A₀).
pub fn cells(py: Python<'_>, t: &Tissue, ids: &[usize]) -> PyResult<PyObject> {
    let b = &t.system;
    let d = PyDict::new(py);
    d.set_item("id", ints(py, ids.iter().map(|&i| i as i64).collect())?)?;
    d.set_item(
        "x",
        floats(py, b.x[..b.n_cells].iter().map(|p| p.x).collect())?,
    )?;
    d.set_item(
        "y",
        floats(py, b.x[..b.n_cells].iter().map(|p| p.y).collect())?,
    )?;
    let (mut area, mut ratio) = (Vec::new(), Vec::new());
    for (i, c) in b.cells.elements.iter().enumerate() {
        let a = epimech::elements::polygon_area(&b.cells.points(i, &b.x));
        area.push(a);
        ratio.push(a / c.reference_area);
    }
    d.set_item("area", floats(py, area)?)?;
    d.set_item("area_ratio", floats(py, ratio)?)?;
    d.into_py_any(py)
}

/// Vertices: `id`, `x`, `y`, `boundary` (an independent boundary vertex rather than a
/// triangle's), each once, sorted by id.
pub fn vertices(py: Python<'_>, t: &Tissue, ids: &[usize]) -> PyResult<PyObject> {
    let b = &t.system;
    let mut at: BTreeMap<String, ([f64; 2], bool)> = BTreeMap::new();
    for (i, keys) in b.vertex_keys.iter().enumerate() {
        let (a, z) = b.vertex.elements[i].end_points(&b.vertex.points(i, &b.x));
        for (k, q) in [(&keys.0, a), (&keys.1, z)] {
            let free = matches!(k, VertexKey::Free(_));
            at.insert(vertex_id(k, ids), ([q.x, q.y], free));
        }
    }
    let d = PyDict::new(py);
    d.set_item("x", floats(py, at.values().map(|v| v.0[0]).collect())?)?;
    d.set_item("y", floats(py, at.values().map(|v| v.0[1]).collect())?)?;
    d.set_item("boundary", at.values().map(|v| v.1).collect::<Vec<_>>())?;
    d.set_item("id", at.into_keys().collect::<Vec<_>>())?;
    d.into_py_any(py)
}

/// Force, strain and length of the nodal bars (`nodal`) or of the vertex bars, in the
/// order of their group: the snapshot lists the nodal bars first, then the vertex bars.
fn mechanics(t: &Tissue, nodal: bool) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let snap = t.snapshot(0.0, "");
    let n = t.system.nodal.elements.len();
    let bars = if nodal {
        &snap.bars[..n]
    } else {
        &snap.bars[n..]
    };
    let length = |b: &epimech::output::BarSample| (b.b[0] - b.a[0]).hypot(b.b[1] - b.a[1]);
    (
        bars.iter().map(|b| b.tension).collect(),
        bars.iter().map(|b| b.strain).collect(),
        bars.iter().map(length).collect(),
    )
}

/// Junction edges (the vertex bars): `id` (`srce|trgt`), `srce`, `trgt` (vertex ids),
/// `kind` ("junction", "spoke", "arc", "wound_edge"), `cell` (the cell an arc bounds, -1
/// otherwise), `tension`, `strain`, `length`.
pub fn edges(py: Python<'_>, t: &Tissue, ids: &[usize]) -> PyResult<PyObject> {
    let b = &t.system;
    let (tension, strain, length) = mechanics(t, false);
    let (mut id, mut srce, mut trgt, mut kind, mut cell) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (keys, role) in b.vertex_keys.iter().zip(&b.vertex_roles) {
        let (s, e) = (vertex_id(&keys.0, ids), vertex_id(&keys.1, ids));
        id.push(format!("{s}|{e}"));
        srce.push(s);
        trgt.push(e);
        let (k, c) = match role {
            BarRole::Interior => ("junction", -1),
            BarRole::Spoke => ("spoke", -1),
            BarRole::Arc { wound, cell } => {
                (if *wound { "wound_edge" } else { "arc" }, ids[*cell] as i64)
            }
        };
        kind.push(k);
        cell.push(c);
    }
    let d = PyDict::new(py);
    d.set_item("id", id)?;
    d.set_item("srce", srce)?;
    d.set_item("trgt", trgt)?;
    d.set_item("kind", kind)?;
    d.set_item("cell", ints(py, cell)?)?;
    d.set_item("tension", floats(py, tension)?)?;
    d.set_item("strain", floats(py, strain)?)?;
    d.set_item("length", floats(py, length)?)?;
    d.into_py_any(py)
}

/// Nodal bonds (centre-to-centre bars): `cell_a` < `cell_b` (cell ids), `tension`,
/// `strain`, `length`.
pub fn bonds(py: Python<'_>, t: &Tissue, ids: &[usize]) -> PyResult<PyObject> {
    let b = &t.system;
    let (tension, strain, length) = mechanics(t, true);
    let pairs: Vec<(i64, i64)> = b
        .nodal_keys
        .iter()
        .map(|&(i, j)| {
            let (a, c) = (ids[i] as i64, ids[j] as i64);
            (a.min(c), a.max(c))
        })
        .collect();
    let d = PyDict::new(py);
    d.set_item("cell_a", ints(py, pairs.iter().map(|p| p.0).collect())?)?;
    d.set_item("cell_b", ints(py, pairs.iter().map(|p| p.1).collect())?)?;
    d.set_item("tension", floats(py, tension)?)?;
    d.set_item("strain", floats(py, strain)?)?;
    d.set_item("length", floats(py, length)?)?;
    d.into_py_any(py)
}
