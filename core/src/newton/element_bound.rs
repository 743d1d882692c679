//! The element-wise step bound of the `energy` globalisation: where the full Newton step
//! fails the Armijo test because a few elements' energies leave their quadratic models
//! (an edge driven through zero length, where Λl has a kink), those elements' unknowns are
//! damped — their diagonal of K raised by a factor μ, kept from one iteration to the next
//! and decaying where steps succeed — and the step is solved again, instead of cutting the
//! step of every unknown by the line search. An ellipsoidal trust region whose scale is set
//! per element by how well that element's model predicted its own energy.

use super::line_search::{direction, Direction};
use super::{Iteration, Newton, NewtonError, NewtonOptions, System, Test};
use crate::linsolve::{
    diagonal_positions, solve_diagonal_update, Factorization, LinearError, LinearSolve, ShiftScan,
};
use faer::sparse::SparseColMatRef;
use std::collections::BTreeMap;

/// The damping factor a part gets when it is first flagged, and the factor it grows by at
/// each further failure in one iteration.
const MU_START: f64 = 1.0;
const MU_GROWTH: f64 = 10.0;
/// Factor μ shrinks by after a full step is accepted, and below which it is dropped.
const MU_DECAY: f64 = 0.01;
const MU_DROP: f64 = 1e-4;
/// Re-solves with raised damping allowed in one iteration before the line search takes
/// over: μ up to 10⁶ of the part's own stiffness.
const RETRIES: usize = 6;
/// A part is flagged when its model error is at least this fraction of the largest one,
/// and the largest is at least [`KINK_SHARE`] of the predicted decrease: the failure is
/// carried by a few parts, not spread over the whole model.
const FLAG_FRACTION: f64 = 0.1;
const KINK_SHARE: f64 = 0.1;
/// More flagged parts than this share of all means a smooth misfit (a step too long for
/// the whole model), which the line search handles.
const MAX_FLAGGED_SHARE: f64 = 0.05;

/// The damping per part, carried between iterations.
#[derive(Clone, Debug, Default)]
pub(super) struct Damping {
    mu: BTreeMap<usize, f64>,
}

impl Damping {
    /// Whether any part is damped.
    fn is_active(&self) -> bool {
        !self.mu.is_empty()
    }

    fn clear(&mut self) {
        self.mu.clear();
    }

    fn decay(&mut self) {
        self.mu.retain(|_, m| {
            *m *= MU_DECAY;
            *m >= MU_DROP
        });
    }

    /// K with each unknown's diagonal entry raised by μ|K_ii|, μ the largest of the
    /// damped parts it belongs to.
    fn apply<S: System + ?Sized>(
        &self,
        system: &S,
        k: SparseColMatRef<'_, usize, f64>,
        diagonal: &[usize],
        values: &mut [f64],
    ) {
        values.copy_from_slice(k.val());
        let mut per_unknown = vec![0.0f64; diagonal.len()];
        let mut unknowns = Vec::new();
        for (&p, &mu) in &self.mu {
            unknowns.clear();
            system.part_unknowns(p, &mut unknowns);
            for &i in &unknowns {
                per_unknown[i] = per_unknown[i].max(mu);
            }
        }
        for (&pos, &mu) in diagonal.iter().zip(&per_unknown) {
            values[pos] += mu * values[pos].abs();
        }
    }

    /// Raises μ on the parts that carry the model's failure along `du`; false when none
    /// does (the misfit is smooth, or spread over many parts).
    fn flag(&mut self, errors: &[f64], predicted: f64) -> bool {
        let largest = errors.iter().fold(0.0f64, |m, &e| m.max(e));
        if largest.is_nan() || largest <= KINK_SHARE * predicted.abs() {
            return false;
        }
        let flagged: Vec<usize> = (0..errors.len())
            .filter(|&p| errors[p] >= FLAG_FRACTION * largest)
            .collect();
        if flagged.len() as f64 > MAX_FLAGGED_SHARE * errors.len() as f64 + 4.0 {
            return false;
        }
        for p in flagged {
            // A part damped already grows from its own (decayed) μ: flooring it at
            // MU_START again made μ cycle 1 → 0.01 → 1 where the part's step at 0.01 still
            // failed, holding its unknowns at about half their Newton step for as long as
            // the solve went on (a Δt = 0 solve of the wound model stopped at 30 iterations
            // so; docs/MODEL.md §10).
            match self.mu.get_mut(&p) {
                Some(mu) => *mu *= MU_GROWTH,
                None => {
                    self.mu.insert(p, MU_START);
                }
            }
        }
        true
    }
}

/// The matrix F of an iteration's last factorisation at τ = 0 (a damped K or K_c) and the
/// direction F⁻¹(−R) it gave.
struct Factored {
    values: Vec<f64>,
    du: Vec<f64>,
}

impl Factored {
    /// Under `convexify`, after a direction `dir` of the matrix with `values`: that matrix
    /// where it was factorised at τ = 0, none where it was shifted, and as it was where no
    /// factorisation was done (a re-solve: the last factor is still F).
    fn keep(f: &mut Option<Self>, convexify: bool, dir: &Direction, values: &[f64]) {
        if convexify && dir.factorizations > 0 {
            *f = (dir.shift == 0.0).then(|| Self {
                values: values.to_vec(),
                du: dir.du.clone(),
            });
        }
    }
}

/// The tangent K and the damped K of an iteration's attempt.
type KAndDamped<'a> = (
    SparseColMatRef<'a, usize, f64>,
    SparseColMatRef<'a, usize, f64>,
);

/// What the damped tangent gives at τ = 0 under `convexify`.
enum Unshifted {
    Direction(Direction),
    /// The convexified tangent's values: the attempt is redone on them.
    Convex(Vec<f64>),
    /// The system has no convexified tangent: the shift scan decides.
    Shift,
}

impl Newton {
    /// One iteration of the `energy` globalisation with the element-wise step bound.
    ///
    /// The damping an iteration along the convexified tangent raised is not carried into
    /// the next ([`NewtonOptions::convexify`]): a convexified step has no global shift, so
    /// it is long, and many cells leave their exact quadratic models along it (the area
    /// energy is quartic in the coordinates); carried, those parts' μ of 1–100 decayed only
    /// ×0.01 per first-try step and held the tail at steps of 0.01–0.06 (1589-cell sheet:
    /// 42 iterations to within 1e-6 of E_min, 23 without the carry; docs/PERFORMANCE.md,
    /// session 14). Within the iteration the bound works as before.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn bounded_step<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        k: SparseColMatRef<'_, usize, f64>,
        pattern: u64,
        options: &NewtonOptions,
        linear: &mut L,
        test: &Test,
    ) -> Result<Iteration, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        if self.report.history.last().is_some_and(|h| h.convexified) {
            self.damping.clear();
        }
        let diagonal = diagonal_positions(k).map_err(|e| self.linear_error(e))?;
        let mut values = vec![0.0; k.val().len()];
        let mut errors = vec![0.0; system.parts()];
        let (mut factorizations, mut evaluations) = (0, 0);
        let mut attempt = 0;
        let mut scan = self.shift_scan(options);
        // The convexified tangent's values, once K (damped) has failed at τ = 0.
        let mut convex: Option<Vec<f64>> = None;
        // Under `convexify`: the re-solve from the last factor (see `resolved`).
        let mut factored: Option<Factored> = None;
        loop {
            let base = match &convex {
                Some(v) => SparseColMatRef::new(k.symbolic(), v),
                None => k,
            };
            self.damping.apply(system, base, &diagonal, &mut values);
            let damped = SparseColMatRef::new(k.symbolic(), &values);
            let (found, failed) = self.unshifted_attempt(
                system,
                u,
                (k, damped),
                (linear, pattern),
                options,
                (factored.as_ref(), &diagonal),
                convex.is_some(),
            )?;
            factorizations += failed;
            let mut dir = match found {
                Unshifted::Direction(dir) => dir,
                Unshifted::Convex(v) => {
                    convex = Some(v);
                    continue;
                }
                Unshifted::Shift => self.scan_direction(linear, pattern, damped, test, &scan)?,
            };
            Factored::keep(&mut factored, options.convexify, &dir, &values);
            self.mark(&mut dir, convex.is_some(), &mut scan);
            factorizations += dir.factorizations;
            if attempt == RETRIES {
                return self.finish(system, u, dir, options, test, factorizations, evaluations);
            }
            if let Some(mut it) = self.first_try(system, u, &dir, options, test, attempt)? {
                it.factorizations = factorizations;
                it.evaluations += evaluations;
                return Ok(it);
            }
            evaluations += 1;
            if !self.flag_parts(system, u, &dir.du, &mut errors)? {
                return self.finish(system, u, dir, options, test, factorizations, evaluations);
            }
            attempt += 1;
        }
    }

    /// The damped matrix's direction without a shift, with the failed factorisations
    /// counted: the re-solve from the last factor at τ = 0 (`last`: that factor's matrix,
    /// and K's diagonal positions) where it applies; else, under `convexify` while the
    /// iteration is not yet `convexified`, the damped K's own factorisation at τ = 0 or the
    /// convexified tangent's values to redo the attempt on; else the shift scan decides.
    #[allow(clippy::too_many_arguments)]
    fn unshifted_attempt<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        matrices: KAndDamped<'_>,
        (linear, pattern): (&mut L, u64),
        options: &NewtonOptions,
        (last, diagonal): (Option<&Factored>, &[usize]),
        convexified: bool,
    ) -> Result<(Unshifted, usize), NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        let damped = matrices.1;
        if let Some(dir) = self.resolved(last, linear, pattern, damped, diagonal)? {
            return Ok((Unshifted::Direction(dir), 0));
        }
        if options.convexify && !self.no_convex_tangent && !convexified {
            let project = options.project_hessians;
            return self.unshifted_or_convex(system, u, matrices, linear, pattern, project);
        }
        Ok((Unshifted::Shift, 0))
    }

    /// The direction of the shift scan on `damped`.
    fn scan_direction<L: LinearSolve + ?Sized>(
        &mut self,
        linear: &mut L,
        pattern: u64,
        damped: SparseColMatRef<'_, usize, f64>,
        test: &Test,
        scan: &ShiftScan,
    ) -> Result<Direction, NewtonError> {
        direction(linear, pattern, damped, &self.r, test, scan, &mut self.ritz)
            .map_err(|e| self.linear_error(e))
    }

    /// Raises the damping of the parts that carry the model's failure along `du`; false
    /// where none does.
    fn flag_parts<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        du: &[f64],
        errors: &mut [f64],
    ) -> Result<bool, NewtonError> {
        let slope = super::dot(&self.r, du);
        system
            .part_model_errors(u, du, errors)
            .map_err(|e| self.evaluation_error(e))?;
        Ok(self.damping.flag(errors, slope))
    }

    /// Under `convexify`, the direction of the damped matrix `damped` from the factor of F
    /// (`f`, the last factorisation, at τ = 0; None: no such factor), where `damped` differs from F only by a
    /// raised diagonal (more damping, the base matrix the same): the Woodbury re-solve
    /// (linsolve/resolve.rs), exact to round-off, in place of a factorisation. None where
    /// it does not apply or declines: the caller factorises as before.
    fn resolved<L: LinearSolve + ?Sized>(
        &self,
        f: Option<&Factored>,
        linear: &mut L,
        pattern: u64,
        damped: SparseColMatRef<'_, usize, f64>,
        diagonal: &[usize],
    ) -> Result<Option<Direction>, NewtonError> {
        let Some(f) = f else {
            return Ok(None);
        };
        let mut update = Vec::new();
        for (i, &p) in diagonal.iter().enumerate() {
            let d = damped.val()[p] - f.values[p];
            if d < 0.0 {
                return Ok(None);
            }
            if d > 0.0 {
                update.push((i, d));
            }
        }
        let mut du: Vec<f64> = self.r.iter().map(|v| -v).collect();
        // A singular update declines, as a failed factorisation does: the caller factorises.
        let solved = match solve_diagonal_update(linear, pattern, damped, &update, &f.du, &mut du) {
            Err(LinearError::Singular(_)) => false,
            other => other.map_err(|e| self.linear_error(e))?,
        };
        Ok(solved.then_some(Direction {
            du,
            factorization: Factorization::Cholesky,
            shift: 0.0,
            factorizations: 0,
            convex: false,
        }))
    }

    /// The full step along `dir` where the energy test takes it (the damping decays after
    /// a first attempt that passes); None where the line search refuses it.
    fn first_try<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        dir: &Direction,
        options: &NewtonOptions,
        test: &Test,
        attempt: usize,
    ) -> Result<Option<Iteration>, NewtonError> {
        match self.full_step(system, u, dir, options, test) {
            Ok(it) => {
                if attempt == 0 {
                    self.damping.decay();
                }
                Ok(Some(it))
            }
            Err(NewtonError::LineSearch { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Marks `dir` as a modified tangent's where it is one (convexified or damped) and
    /// tells the scan what the next re-solve is likely to need.
    fn mark(&self, dir: &mut Direction, convexified: bool, scan: &mut ShiftScan) {
        if convexified {
            dir.convex = true;
            dir.factorization = Factorization::ShiftedCholesky;
        }
        // A re-solve with more damping is likely to need a shift where this one did.
        scan.expect_indefinite = dir.shift > 0.0;
        // A damped tangent is a modified one, like a shifted one: a solve that ends on
        // such a step has its minimum checked on K itself (`check_minimum`).
        if self.damping.is_active() {
            dir.factorization = Factorization::ShiftedCholesky;
        }
    }

    /// Under `convexify`, what the damped tangent gives at τ = 0, with the failed
    /// factorisations counted: its own direction where it is positive definite, else the
    /// convexified tangent's values to redo the attempt on, else (a system without one)
    /// a shift of K, now and in every later iteration. `matrices`: K and the damped K;
    /// `project`: the convexified tangent is the projected one.
    fn unshifted_or_convex<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        matrices: KAndDamped<'_>,
        linear: &mut L,
        pattern: u64,
        project: bool,
    ) -> Result<(Unshifted, usize), NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        let (k, damped) = matrices;
        let (dir, failed) = self.unshifted(linear, pattern, damped)?;
        if let Some(dir) = dir {
            return Ok((Unshifted::Direction(dir), failed));
        }
        match self.convex_values(system, u, k.val().len(), project)? {
            Some(v) => Ok((Unshifted::Convex(v), failed)),
            None => {
                self.no_convex_tangent = true;
                Ok((Unshifted::Shift, 0))
            }
        }
    }

    /// The Newton direction −K⁻¹R where `k` is positive definite at τ = 0 (None where it
    /// is not, or is singular), with the failed factorisations (0 or 1).
    fn unshifted<L: LinearSolve + ?Sized>(
        &self,
        linear: &mut L,
        pattern: u64,
        k: SparseColMatRef<'_, usize, f64>,
    ) -> Result<(Option<Direction>, usize), NewtonError> {
        let mut du: Vec<f64> = self.r.iter().map(|v| -v).collect();
        let positive = match linear.solve_shifted(pattern, k, 0.0, &mut du) {
            Err(LinearError::Singular(_)) => false,
            other => other.map_err(|e| self.linear_error(e))?,
        };
        Ok(if positive {
            let dir = Direction {
                du,
                factorization: Factorization::Cholesky,
                shift: 0.0,
                factorizations: 1,
                convex: false,
            };
            (Some(dir), 0)
        } else {
            (None, 1)
        })
    }

    /// The values of the system's convexified tangent at `u` (the pattern of the tangent,
    /// `len` values; with `project`, its projected tangent), or None where the system has
    /// none.
    fn convex_values<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        len: usize,
        project: bool,
    ) -> Result<Option<Vec<f64>>, NewtonError> {
        let mut r = vec![0.0; self.r.len()];
        let tangent = if project {
            system.projected_tangent(u, &mut r)
        } else {
            system.convex_tangent(u, &mut r)
        };
        let Some(result) = tangent else {
            return Ok(None);
        };
        let (_, kc) = result.map_err(|e| self.evaluation_error(e))?;
        if kc.val().len() != len {
            let found = kc.val().len();
            return Err(self.evaluation_error(
                format!("the convexified tangent has {found} values, the tangent {len}").into(),
            ));
        }
        Ok(Some(kc.val().to_vec()))
    }

    /// The full step along `dir` if it passes the Armijo test, without backtracking or the
    /// watchdog.
    fn full_step<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        dir: &Direction,
        options: &NewtonOptions,
        test: &Test,
    ) -> Result<Iteration, NewtonError> {
        let saved = std::mem::take(&mut self.nonmonotone_left);
        let once = NewtonOptions {
            line_search_steps: 0,
            ..options.clone()
        };
        let result = self.line_search_step(system, u, dir.clone(), &once, test);
        self.nonmonotone_left = saved;
        result
    }

    /// The ordinary line search along `dir`, with the counts of the attempts before it.
    #[allow(clippy::too_many_arguments)]
    fn finish<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        dir: Direction,
        options: &NewtonOptions,
        test: &Test,
        factorizations: usize,
        evaluations: usize,
    ) -> Result<Iteration, NewtonError> {
        let mut it = self.line_search_step(system, u, dir, options, test)?;
        it.factorizations = factorizations;
        it.evaluations += evaluations;
        Ok(it)
    }
}
