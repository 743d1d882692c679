//! The Newton driver over the element API: a host loop of single `step()`s, a linear solver
//! of the host's own behind the `LinearSolve` trait, a singular tangent reported as an error
//! under every globalisation, and the trust-region option on a non-convex energy.

use epimech_core::assembly::{Assembler, ElementSet, Group};
use epimech_core::dofs::DofMap;
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::{AreaCell, Bar, LineTension, PerimeterCell, Stencil, Vector2};
use epimech_core::linsolve::{LinearError, LinearSolver, TallyingSolver};
use epimech_core::materials::LinearSpring;
use epimech_core::newton::{
    solve, Globalisation, Newton, NewtonError, NewtonOptions, Status, System, SystemError,
};
use faer::sparse::SparseColMatRef;

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

/// A hexagon of area, perimeter and line-tension terms around a centre vertex, vertex 0
/// fixed and vertex 0 held in y (level with it): the vertex model in miniature, stretched so that the
/// area term's (A − A₀)∇²A makes the tangent indefinite at the start.
struct Rosette {
    areas: Group<AreaCell>,
    perimeters: Group<PerimeterCell>,
    edges: Group<LineTension>,
    x: Vec<Vector2<f64>>,
}

impl Rosette {
    fn new() -> Self {
        // Centre 6, ring 0..6; six triangles (6, k, k+1).
        let mut x: Vec<_> = (0..6)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 6.0;
                let r = 1.0 + 0.15 * ((3 * k) as f64).sin();
                v(r * t.cos(), r * t.sin())
            })
            .collect();
        x.push(v(0.1, -0.05));
        let (mut areas, mut perimeters, mut edges) = (Group::new(), Group::new(), Group::new());
        for k in 0..6 {
            let cell = [6, k, (k + 1) % 6];
            areas.push(AreaCell::new(2.0, 0.25, 3).unwrap(), Stencil::direct(&cell));
            perimeters.push(PerimeterCell::new(0.08, 3).unwrap(), Stencil::direct(&cell));
            edges.push(
                LineTension::new(0.04).unwrap(),
                Stencil::direct(&[k, (k + 1) % 6]),
            );
            edges.push(LineTension::new(0.04).unwrap(), Stencil::direct(&[6, k]));
        }
        Self {
            areas,
            perimeters,
            edges,
            x,
        }
    }

    fn sets(&self) -> [&dyn ElementSet; 3] {
        [&self.areas, &self.perimeters, &self.edges]
    }

    fn dofs(&self) -> DofMap {
        let mut fixed = vec![false; 14];
        fixed[6] = true; // vertex 3, x and y: level with vertex 0 (both on the x axis)
        fixed[7] = true;
        fixed[1] = true; // vertex 0, y
        DofMap::new(7, &fixed).unwrap()
    }
}

fn options(globalisation: Globalisation) -> NewtonOptions {
    NewtonOptions {
        rel_tol: 0.0,
        abs_tol: 1e-10,
        max_iterations: 200,
        globalisation,
        ..NewtonOptions::default()
    }
}

#[test]
fn a_host_loop_of_single_steps_retraces_solve() {
    let r = Rosette::new();
    let sets = r.sets();
    let opts = options(Globalisation::Energy);
    let mut asm = Assembler::new(r.dofs(), &sets).unwrap();
    let mut sys = ElementSystem::new(&mut asm, &sets, r.x.clone(), 0.0);
    let mut u = sys.unknowns();
    let u0 = u.clone();
    let report = solve(&mut sys, &mut u, &opts, &mut LinearSolver::new()).unwrap();
    assert!(report.converged && report.iterations() > 2, "{report:?}");
    let mut w = u0;
    let mut newton = Newton::new(sys.dim(), &opts);
    let mut linear = LinearSolver::new();
    let mut steps = 0;
    while newton.step(&mut sys, &mut w, &opts, &mut linear).unwrap() == Status::Stepped {
        steps += 1;
        assert!(steps <= opts.max_iterations);
    }
    assert_eq!(steps, report.iterations());
    assert_eq!(w, u);
    assert_eq!(newton.report, report);
}

#[test]
fn newton_runs_over_any_linear_solve() {
    let r = Rosette::new();
    let sets = r.sets();
    for g in [Globalisation::Energy, Globalisation::TrustRegion] {
        let mut asm = Assembler::new(r.dofs(), &sets).unwrap();
        let mut sys = ElementSystem::new(&mut asm, &sets, r.x.clone(), 0.0);
        let mut u = sys.unknowns();
        // A host's solver: the default one behind a wrapper that counts its calls.
        let mut linear = TallyingSolver::default();
        let report = solve(&mut sys, &mut u, &options(g), &mut linear).unwrap();
        let factorizations: usize = report.history.iter().map(|h| h.factorizations).sum();
        // Every factorisation the report counts went through the host's solver (plus the
        // definiteness check at the end when the last step was shifted).
        let calls = linear.factorising_calls();
        assert!(calls >= factorizations && calls <= factorizations + 2);
        assert_eq!(calls, linear.inner.numeric_count);
        // The rosette starts indefinite: the shifted path is exercised.
        assert!(report.history.iter().any(|h| h.shift > 0.0), "{g:?}");
    }
}

#[test]
fn both_energy_globalisations_reach_the_same_minimum() {
    let r = Rosette::new();
    let sets = r.sets();
    let mut energies = Vec::new();
    for g in [Globalisation::Energy, Globalisation::TrustRegion] {
        let mut asm = Assembler::new(r.dofs(), &sets).unwrap();
        let mut sys = ElementSystem::new(&mut asm, &sets, r.x.clone(), 0.0);
        let mut u = sys.unknowns();
        let e0 = sys.energy(&u).unwrap();
        let report = solve(&mut sys, &mut u, &options(g), &mut LinearSolver::new())
            .unwrap_or_else(|e| panic!("{g:?}: {e}"));
        // Descent: the energy never rises along the accepted iterates.
        let mut last = e0;
        for h in &report.history {
            assert!(h.energy <= last + 1e-12, "{g:?}: {} after {last}", h.energy);
            last = h.energy;
        }
        assert!(report.final_residual <= 1e-10);
        energies.push(report.energy);
    }
    assert!(
        (energies[0] - energies[1]).abs() <= 1e-12 * energies[0].abs(),
        "{energies:?}"
    );
}

#[test]
fn a_singular_tangent_is_an_error_under_every_globalisation() {
    // A stretched spring with nothing held: translations and the rotation are null modes.
    let mut springs = Group::new();
    springs.push(
        Bar::new(
            LinearSpring {
                stiffness: 1.0,
                rest_length: 1.0,
            },
            (),
        )
        .unwrap(),
        Stencil::direct(&[0, 1]),
    );
    springs.push(
        Bar::new(
            LinearSpring {
                stiffness: 2.0,
                rest_length: 1.0,
            },
            (),
        )
        .unwrap(),
        Stencil::direct(&[1, 2]),
    );
    let sets: [&dyn ElementSet; 1] = [&springs];
    let x = vec![v(0.0, 0.0), v(1.3, 0.1), v(2.5, -0.2)];
    for g in [
        Globalisation::Energy,
        Globalisation::Residual,
        Globalisation::TrustRegion,
    ] {
        let mut asm = Assembler::new(DofMap::all_free(3), &sets).unwrap();
        let mut sys = ElementSystem::new(&mut asm, &sets, x.clone(), 0.0);
        let mut u = sys.unknowns();
        let result = solve(&mut sys, &mut u, &options(g), &mut LinearSolver::new());
        assert!(
            matches!(
                result,
                Err(NewtonError::Linear {
                    source: LinearError::Singular(_),
                    ..
                })
            ),
            "{g:?}: {result:?}"
        );
    }
}

#[test]
fn wrong_unknown_count_is_an_error() {
    let r = Rosette::new();
    let sets = r.sets();
    let mut asm = Assembler::new(r.dofs(), &sets).unwrap();
    let mut sys = ElementSystem::new(&mut asm, &sets, r.x.clone(), 0.0);
    let mut u = vec![0.0; sys.dim() - 1];
    let result = solve(
        &mut sys,
        &mut u,
        &NewtonOptions::default(),
        &mut LinearSolver::new(),
    );
    assert!(matches!(result, Err(NewtonError::Dimension { len, dim }) if len + 1 == dim));
}

#[test]
fn globalisation_names_parse_and_unknown_ones_are_refused() {
    for (name, g) in [
        ("energy", Globalisation::Energy),
        ("residual", Globalisation::Residual),
        ("trust-region", Globalisation::TrustRegion),
    ] {
        assert_eq!(name.parse::<Globalisation>(), Ok(g));
    }
    let err = "newton".parse::<Globalisation>().unwrap_err();
    assert!(err.contains("newton"), "{err}");
}

/// W = ½x² + ¼(y² − 1)² from (1, 0): the energy is even in y, so every shifted Newton
/// direction keeps y = 0, and there the iteration converges to the saddle (0, 0), where
/// K = diag(1, −1). Before session 5 this ended as `NotAMinimum`; a step along the unstable
/// mode now carries it to a minimum (0, ±1).
struct SymmetricSaddle {
    k: faer::sparse::SparseColMat<usize, f64>,
}

/// A dense 2 × 2 pattern, values zero, for the two-unknown systems below.
fn dense_2x2() -> faer::sparse::SparseColMat<usize, f64> {
    let entries: Vec<_> = (0..2)
        .flat_map(|j| (0..2).map(move |i| faer::sparse::Triplet::new(i, j, 0.0)))
        .collect();
    faer::sparse::SparseColMat::try_new_from_triplets(2, 2, &entries).unwrap()
}

impl SymmetricSaddle {
    fn new() -> Self {
        Self { k: dense_2x2() }
    }
}

impl System for SymmetricSaddle {
    fn dim(&self) -> usize {
        2
    }
    fn residual(&mut self, u: &[f64], r: &mut [f64]) -> Result<f64, SystemError> {
        let (x, y) = (u[0], u[1]);
        r[0] = x;
        r[1] = y * (y * y - 1.0);
        Ok(0.5 * x * x + 0.25 * (y * y - 1.0).powi(2))
    }
    fn tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Result<(f64, SparseColMatRef<'_, usize, f64>), SystemError> {
        let w = self.residual(u, r)?;
        // Column-major 2 × 2: (0,0), (1,0), (0,1), (1,1).
        self.k
            .val_mut()
            .copy_from_slice(&[1.0, 0.0, 0.0, 3.0 * u[1] * u[1] - 1.0]);
        Ok((w, self.k.as_ref()))
    }
    fn pattern_id(&self) -> u64 {
        1
    }
}

#[test]
fn a_symmetric_saddle_is_left_along_its_unstable_mode() {
    for g in [Globalisation::Energy, Globalisation::TrustRegion] {
        let mut sys = SymmetricSaddle::new();
        let mut u = vec![1.0, 0.0];
        let report = solve(&mut sys, &mut u, &options(g), &mut LinearSolver::new());
        match &report {
            Ok(r) => println!("{g:?}: {u:?} after {} iterations", r.iterations()),
            Err(e) => println!("{g:?}: {e}"),
        }
        let report = report.unwrap();
        assert!(report.converged);
        assert!(
            u[0].abs() < 1e-8 && (u[1].abs() - 1.0).abs() < 1e-8,
            "{g:?}: {u:?}"
        );
        assert!(report.energy < 1e-15);
    }
}

/// Two unknowns coupled by a stiff spring, k (x − y)², and a soft double well along
/// s = (x + y)/√2, ¼s⁴ − ½s²: at s ≈ 0 the tangent's soft mode has the generalised
/// eigenvalue −1/k of D^{-1/2}KD^{-1/2}, D = diag K ≈ k, the shape of a free edge whose arc
/// vertices carry no tension yet (docs/MODEL.md §10). A shift of τ leaves the hilltop by a
/// factor 1 + 1/(τk − 1) per iteration.
struct SoftHilltop {
    stiffness: f64,
    k: faer::sparse::SparseColMat<usize, f64>,
}

impl SoftHilltop {
    fn new(stiffness: f64) -> Self {
        Self {
            stiffness,
            k: dense_2x2(),
        }
    }

    fn soft(u: &[f64]) -> f64 {
        (u[0] + u[1]) / std::f64::consts::SQRT_2
    }
}

impl System for SoftHilltop {
    fn dim(&self) -> usize {
        2
    }
    fn residual(&mut self, u: &[f64], r: &mut [f64]) -> Result<f64, SystemError> {
        let (d, s) = (u[0] - u[1], Self::soft(u));
        let ds = (s * s * s - s) / std::f64::consts::SQRT_2;
        r[0] = 2.0 * self.stiffness * d + ds;
        r[1] = -2.0 * self.stiffness * d + ds;
        Ok(self.stiffness * d * d + 0.25 * s.powi(4) - 0.5 * s * s)
    }
    fn tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Result<(f64, SparseColMatRef<'_, usize, f64>), SystemError> {
        let w = self.residual(u, r)?;
        let s = Self::soft(u);
        let (kd, ks) = (2.0 * self.stiffness, 0.5 * (3.0 * s * s - 1.0));
        let (diag, off) = (kd + ks, ks - kd);
        self.k.val_mut().copy_from_slice(&[diag, off, off, diag]);
        Ok((w, self.k.as_ref()))
    }
    fn pattern_id(&self) -> u64 {
        1
    }
}

#[test]
fn a_soft_hilltop_is_left_with_shifts_below_the_first_grid_shift() {
    // The grid's first shift 10⁻³ against k = 10⁶ grows s by 1.001 per iteration: about
    // 7000 iterations from s = 10⁻³ to the well. The warm start may go below it.
    let mut sys = SoftHilltop::new(1e6);
    let s0 = 1e-3 / std::f64::consts::SQRT_2;
    let mut u = vec![s0, s0];
    let opts = NewtonOptions {
        max_iterations: 60,
        ..options(Globalisation::Energy)
    };
    let report = solve(&mut sys, &mut u, &opts, &mut LinearSolver::new()).unwrap();
    let shifts: Vec<f64> = report.history.iter().map(|h| h.shift).collect();
    println!("{} iterations, shifts {shifts:?}", report.iterations());
    assert!(report.converged);
    assert!((SoftHilltop::soft(&u).abs() - 1.0).abs() < 1e-8, "{u:?}");
    assert!(shifts.iter().any(|&t| t > 0.0 && t < 1e-4), "{shifts:?}");
}
