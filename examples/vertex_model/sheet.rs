//! A standard planar vertex model built from epimech's elements: a sheet read from
//! `vertices.csv`/`faces.csv` (the tyssue benchmark format, examples/data/tyssue/README.md),
//! with E = Σ_cells K_A/2 (A − A₀)² + Σ_edges Λ l + Σ_cells Γ/2 P², every geometric edge once.
//! Shared by the `vertex_model` example, its test and its bench.

use epimech_core::assembly::{Assembler, AssemblyError, ElementSet, Group};
use epimech_core::dofs::{DofError, DofMap};
use epimech_core::elements::{
    AreaCell, ElementError, LineTension, PerimeterCell, Stencil, Vector2,
};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// The geometry and parameters of one sheet, as read.
pub struct Sheet {
    pub vertices: Vec<Vector2<f64>>,
    /// Per cell, its vertex ids counter-clockwise.
    pub faces: Vec<Vec<usize>>,
    /// `params.txt` as key → value (non-numeric values are skipped).
    pub params: HashMap<String, f64>,
}

fn read(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

fn number<T: std::str::FromStr>(
    text: &str,
    what: &str,
    path: &Path,
    line: usize,
) -> Result<T, String> {
    text.trim()
        .parse()
        .map_err(|_| format!("{}:{line}: {what} `{text}` is not a number", path.display()))
}

/// Rows of a CSV file after its header, split at the first comma only.
fn rows(path: &Path, header: &str) -> Result<Vec<(usize, String, String)>, String> {
    let text = read(path)?;
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == header => {}
        other => {
            let found = other.map(|(_, h)| h).unwrap_or("");
            return Err(format!(
                "{}: header `{found}`, expected `{header}`",
                path.display()
            ));
        }
    }
    lines
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let (id, rest) = l
                .split_once(',')
                .ok_or_else(|| format!("{}:{}: no comma in `{l}`", path.display(), i + 1))?;
            Ok((i + 1, id.to_string(), rest.to_string()))
        })
        .collect()
}

impl Sheet {
    /// Reads `dir/vertices.csv`, `dir/faces.csv` and, if present, `dir/params.txt`.
    pub fn read(dir: &Path) -> Result<Self, String> {
        let vpath = dir.join("vertices.csv");
        let mut vertices = Vec::new();
        for (line, id, rest) in rows(&vpath, "vertex,x,y")? {
            let id: usize = number(&id, "vertex id", &vpath, line)?;
            if id != vertices.len() {
                return Err(format!(
                    "{}:{line}: vertex id {id}, expected {}",
                    vpath.display(),
                    vertices.len()
                ));
            }
            let (x, y) = rest
                .split_once(',')
                .ok_or_else(|| format!("{}:{line}: expected x,y", vpath.display()))?;
            vertices.push(Vector2::new(
                number(x, "x", &vpath, line)?,
                number(y, "y", &vpath, line)?,
            ));
        }
        let fpath = dir.join("faces.csv");
        let mut faces = Vec::new();
        for (line, id, rest) in rows(&fpath, "face,vertices")? {
            let id: usize = number(&id, "face id", &fpath, line)?;
            if id != faces.len() {
                return Err(format!(
                    "{}:{line}: face id {id}, expected {}",
                    fpath.display(),
                    faces.len()
                ));
            }
            let face = rest
                .split_whitespace()
                .map(|v| number::<usize>(v, "vertex id", &fpath, line))
                .collect::<Result<Vec<_>, _>>()?;
            if let Some(&bad) = face.iter().find(|&&v| v >= vertices.len()) {
                return Err(format!(
                    "{}:{line}: vertex {bad} is past the {} vertices",
                    fpath.display(),
                    vertices.len()
                ));
            }
            faces.push(face);
        }
        let ppath = dir.join("params.txt");
        let params = if ppath.exists() {
            read(&ppath)?
                .lines()
                .filter(|l| !l.trim_start().starts_with('#'))
                .filter_map(|l| l.split_once('='))
                .filter_map(|(k, v)| Some((k.trim().to_string(), v.trim().parse().ok()?)))
                .collect()
        } else {
            HashMap::new()
        };
        Ok(Self {
            vertices,
            faces,
            params,
        })
    }

    /// A parameter of `params.txt`, or an error naming it.
    pub fn param(&self, key: &str) -> Result<f64, String> {
        self.params
            .get(key)
            .copied()
            .ok_or_else(|| format!("params.txt has no numeric `{key}`"))
    }

    /// Every geometric edge once, as (smaller id, larger id), in ascending order.
    pub fn edges(&self) -> Vec<[usize; 2]> {
        let set: BTreeSet<[usize; 2]> = self
            .faces
            .iter()
            .flat_map(|f| (0..f.len()).map(move |k| [f[k], f[(k + 1) % f.len()]]))
            .map(|[a, b]| [a.min(b), a.max(b)])
            .collect();
        set.into_iter().collect()
    }

    /// The unknowns less the three rigid-body components: the leftmost vertex a in x and y,
    /// and in y a vertex b at least half the sheet's width to the right of a, the one most
    /// nearly level with it. E is invariant under rigid motions, so this changes neither
    /// the energy nor its minimum, and it makes the Hessian at a minimum positive definite.
    ///
    /// b level with a matters: the constraint y_b = const then holds at any size of the
    /// sheet, while a b far above or below a would stop the sheet from shrinking past the
    /// point where b sits straight above a (there the reaction on y_b cannot vanish).
    pub fn rigid_body_dofs(&self) -> Result<DofMap, DofError> {
        let v = &self.vertices;
        let n = v.len();
        let by =
            |f: &dyn Fn(usize) -> f64| (0..n).min_by(|&i, &j| f(i).total_cmp(&f(j))).unwrap_or(0);
        let a = by(&|i| v[i].x);
        let width = v[by(&|i| -v[i].x)].x - v[a].x;
        let b = by(&|i| {
            if v[i].x - v[a].x >= 0.5 * width {
                (v[i].y - v[a].y).abs()
            } else {
                f64::INFINITY
            }
        });
        let mut fixed = vec![false; 2 * n];
        fixed[2 * a] = true;
        fixed[2 * a + 1] = true;
        fixed[2 * b + 1] = true;
        DofMap::new(n, &fixed)
    }
}

/// The energy parameters: K_A, A₀, Λ, Γ.
#[derive(Clone, Copy, Debug)]
pub struct Parameters {
    pub area_modulus: f64,
    pub preferred_area: f64,
    pub line_tension: f64,
    pub contractility: f64,
}

impl Parameters {
    /// K_A, A0 and the set's Λ and Γ from the sheet's params.txt (set `S` or `F`).
    pub fn from_sheet(sheet: &Sheet, set: &str) -> Result<Self, String> {
        Ok(Self {
            area_modulus: sheet.param("K_A")?,
            preferred_area: sheet.param("A0")?,
            line_tension: sheet.param(&format!("{set}.Lambda"))?,
            contractility: sheet.param(&format!("{set}.Gamma"))?,
        })
    }
}

/// The three element groups of the energy.
pub struct VertexModel {
    pub areas: Group<AreaCell>,
    pub perimeters: Group<PerimeterCell>,
    pub edges: Group<LineTension>,
}

impl VertexModel {
    pub fn new(sheet: &Sheet, p: &Parameters) -> Result<Self, ElementError> {
        let (mut areas, mut perimeters, mut edges) = (Group::new(), Group::new(), Group::new());
        // AreaCell's energy is ½λ((A − A₀)/A₀)²: λ = K_A A₀² makes it ½K_A(A − A₀)².
        let penalty = p.area_modulus * p.preferred_area * p.preferred_area;
        for f in &sheet.faces {
            areas.push(
                AreaCell::new(penalty, p.preferred_area, f.len())?,
                Stencil::direct(f),
            );
            perimeters.push(
                PerimeterCell::new(p.contractility, f.len())?,
                Stencil::direct(f),
            );
        }
        for e in sheet.edges() {
            edges.push(LineTension::new(p.line_tension)?, Stencil::direct(&e));
        }
        Ok(Self {
            areas,
            perimeters,
            edges,
        })
    }

    pub fn sets(&self) -> [&dyn ElementSet; 3] {
        [&self.areas, &self.perimeters, &self.edges]
    }

    /// max |∂E/∂x| over every component of every vertex, fixed ones included.
    pub fn full_gradient_norm(&self, x: &[Vector2<f64>]) -> Result<f64, AssemblyError> {
        let sets = self.sets();
        let mut asm = Assembler::new(DofMap::all_free(x.len()), &sets)?;
        let mut g = vec![0.0; 2 * x.len()];
        asm.residual(&sets, x, 0.0, &mut g)?;
        Ok(g.iter().fold(0.0, |m, v| m.max(v.abs())))
    }
}
