//! Finite-difference checks of residuals and tangents, for your own tests.
//!
//! Each check compares an analytic derivative with central differences of the level
//! below it (gradient against energy, tangent against gradient) and returns the worst
//! relative error with its location. An entry is compared relative to the largest of its
//! own magnitude, 10⁻³ of the largest entry (so that entries that should be zero are
//! judged against the scale of the matrix rather than against themselves) and an absolute
//! floor: what the difference quotient itself cannot resolve. That is its round-off,
//! 10³ ε (max|f|/h + max(|x|, 1) max|f″|) for differences of f at x (the values of f, and
//! its inputs, rounded), and for the gradient also h·max|f″|, the force of the displacement
//! the check perturbs by, which bounds the h²|f‴| truncation error while h is small
//! against the geometry. Without the floor a gradient that is zero (a stress-free length, a
//! converged state) would be compared with its differences' truncation error and report
//! an error of 1.
//!
//! ```
//! use epimech_core::fdcheck::check_element;
//! use epimech_core::elements::{Bar, Vector2};
//! use epimech_core::materials::{MaxwellBar, MaxwellState};
//!
//! let law = MaxwellBar { stiffness: 2.0, rate: 0.004, contractility: 1.0 };
//! let bar = Bar::new(law, MaxwellState { rest_length: 0.6 }).unwrap();
//! let points = [Vector2::new(0.1, -0.2), Vector2::new(1.3, 0.4)];
//! let report = check_element(&bar, &points, 10.0, 1e-6).unwrap();
//! assert!(report.worst() < 1e-6, "{report}");
//! ```

use crate::elements::{Element, ElementError, LocalEval, Vector2};
use crate::materials::{Material, MaterialError};
use crate::newton::{System, SystemError};

/// Worst relative errors of a finite-difference check.
#[derive(Clone, Debug, PartialEq)]
pub struct FdReport {
    /// Analytic gradient (residual) against differences of the energy; NaN if no energy.
    pub gradient_error: f64,
    pub gradient_at: usize,
    /// Analytic tangent against differences of the gradient.
    pub tangent_error: f64,
    /// (row, column) of the worst tangent entry.
    pub tangent_at: (usize, usize),
}

impl FdReport {
    /// The larger of the two errors (NaN-safe: an absent energy check is ignored).
    pub fn worst(&self) -> f64 {
        if self.gradient_error.is_nan() {
            self.tangent_error
        } else {
            self.gradient_error.max(self.tangent_error)
        }
    }
}

impl std::fmt::Display for FdReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "gradient error {:.2e} at {}, tangent error {:.2e} at {:?}",
            self.gradient_error, self.gradient_at, self.tangent_error, self.tangent_at
        )
    }
}

fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The absolute floor of a difference quotient of f with step h: what its round-off can
/// reach, from the values `f` at the shifted points and from the inputs `x` rounded, each
/// moving f by |x|·f′ and so the quotient by |x|·f″ (`second`, the derivative checked
/// against the next level, or the level below).
fn round_off_floor(f: &[f64], x: &[f64], second: &[f64], h: f64) -> f64 {
    1e3 * f64::EPSILON * (max_abs(f) / h + max_abs(x).max(1.0) * max_abs(second))
}

/// The floor of a gradient check: round-off, and the force h·max|f″| of a displacement h.
fn gradient_floor(f: &[f64], x: &[f64], second: &[f64], h: f64) -> f64 {
    round_off_floor(f, x, second, h) + h * max_abs(second)
}

/// Worst relative error between `analytic` and `fd`, and where; entries are judged
/// against at least `floor`.
fn compare(analytic: &[f64], fd: &[f64], floor: f64) -> (f64, usize) {
    let scale = (analytic
        .iter()
        .chain(fd)
        .fold(0.0f64, |m, v| m.max(v.abs()))
        * 1e-3)
        .max(floor);
    let mut worst = (0.0, 0);
    for (k, (a, d)) in analytic.iter().zip(fd).enumerate() {
        let denom = a.abs().max(d.abs()).max(scale).max(f64::MIN_POSITIVE);
        let e = (a - d).abs() / denom;
        if !e.is_finite() || e > worst.0 {
            worst = (if e.is_finite() { e } else { f64::INFINITY }, k);
        }
    }
    worst
}

/// The check's own arguments: the difference step `h` finite and positive, the time step
/// `dt` finite and not negative. `None` when they are; else the name, value and bound.
fn bad_argument(h: f64, dt: f64) -> Option<(&'static str, f64, &'static str)> {
    if !(h.is_finite() && h > 0.0) {
        Some(("h", h, "finite and > 0"))
    } else if !(dt.is_finite() && dt >= 0.0) {
        Some(("dt", dt, "finite and >= 0"))
    } else {
        None
    }
}

/// Checks a material's force and stiffness at length `l` and step `dt`.
pub fn check_material<M: Material>(
    material: &M,
    state: &M::State,
    l: f64,
    dt: f64,
    h: f64,
) -> Result<FdReport, MaterialError> {
    if let Some((name, value, expect)) = bad_argument(h, dt) {
        return Err(MaterialError::InvalidParameter {
            name,
            value,
            expect,
        });
    }
    let at = |l| material.response(state, l, dt);
    let r = at(l)?;
    let (p, m) = (at(l + h)?, at(l - h)?);
    let (ge, _) = compare(
        &[r.force],
        &[(p.energy - m.energy) / (2.0 * h)],
        gradient_floor(&[p.energy, m.energy], &[l], &[r.stiffness], h),
    );
    let (te, _) = compare(
        &[r.stiffness],
        &[(p.force - m.force) / (2.0 * h)],
        round_off_floor(&[p.force, m.force], &[l], &[], h),
    );
    Ok(FdReport {
        gradient_error: ge,
        gradient_at: 0,
        tangent_error: te,
        tangent_at: (0, 0),
    })
}

/// Checks an element's gradient and Hessian at its local `points`.
pub fn check_element<E: Element + ?Sized>(
    element: &E,
    points: &[Vector2<f64>],
    dt: f64,
    h: f64,
) -> Result<FdReport, ElementError> {
    if let Some((name, value, expect)) = bad_argument(h, dt) {
        return Err(ElementError::InvalidParameter {
            name,
            value,
            expect,
        });
    }
    let n = 2 * element.n_points();
    if points.len() != element.n_points() {
        return Err(ElementError::PointCount {
            expected: element.n_points(),
            found: points.len(),
        });
    }
    let eval = |pts: &[Vector2<f64>]| -> Result<LocalEval, ElementError> {
        let mut out = LocalEval::default();
        out.reset(element.n_points());
        element.evaluate(pts, dt, &mut out)?;
        Ok(out)
    };
    let base = eval(points)?;
    let mut fd_grad = vec![0.0; n];
    let mut fd_hess = vec![0.0; n * n];
    let mut pts = points.to_vec();
    let (mut energies, mut gradients) = (Vec::new(), Vec::new());
    for j in 0..n {
        let orig = pts[j / 2][j % 2];
        pts[j / 2][j % 2] = orig + h;
        let (ep, gp) = (element.energy(&pts, dt)?, eval(&pts)?.gradient);
        pts[j / 2][j % 2] = orig - h;
        let (em, gm) = (element.energy(&pts, dt)?, eval(&pts)?.gradient);
        pts[j / 2][j % 2] = orig;
        energies.extend([ep, em]);
        gradients.extend(gp.iter().chain(&gm));
        fd_grad[j] = (ep - em) / (2.0 * h);
        for i in 0..n {
            fd_hess[i * n + j] = (gp[i] - gm[i]) / (2.0 * h);
        }
    }
    let coords: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y]).collect();
    let (ge, gi) = compare(
        &base.gradient,
        &fd_grad,
        gradient_floor(&energies, &coords, &base.hessian, h),
    );
    let (te, ti) = compare(
        &base.hessian,
        &fd_hess,
        round_off_floor(&gradients, &coords, &[], h),
    );
    Ok(FdReport {
        gradient_error: ge,
        gradient_at: gi,
        tangent_error: te,
        tangent_at: (ti / n, ti % n),
    })
}

/// Checks an assembled system at `u`: the residual against differences of the energy
/// (skipped when the system reports no energy) and the tangent against differences of the
/// residual. Costs 2·dim residual evaluations and a dense dim × dim matrix, so use it on
/// test-sized systems.
pub fn check_system<S: System + ?Sized>(
    system: &mut S,
    u: &[f64],
    h: f64,
) -> Result<FdReport, SystemError> {
    if let Some((name, value, expect)) = bad_argument(h, 0.0) {
        return Err(format!("`{name}` = {value} is invalid: expected {expect}").into());
    }
    let n = system.dim();
    if u.len() != n {
        return Err(format!("{} unknowns given, the system has {n}", u.len()).into());
    }
    let mut r = vec![0.0; n];
    let mut dense = vec![0.0; n * n];
    let energy = {
        let (e, k) = system.tangent(u, &mut r)?;
        for (j, col) in (0..n).map(|j| (j, k.row_idx_of_col_raw(j))) {
            for (&i, &v) in col.iter().zip(k.val_of_col(j)) {
                dense[i * n + j] += v;
            }
        }
        e
    };
    let mut fd_grad = vec![0.0; n];
    let mut fd_hess = vec![0.0; n * n];
    let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
    let mut x = u.to_vec();
    let (mut energies, mut residual_scale) = (Vec::new(), 0.0f64);
    for j in 0..n {
        x[j] = u[j] + h;
        let ep = system.residual(&x, &mut rp)?;
        x[j] = u[j] - h;
        let em = system.residual(&x, &mut rm)?;
        x[j] = u[j];
        energies.extend([ep, em]);
        residual_scale = rp
            .iter()
            .chain(&rm)
            .fold(residual_scale, |m, v| m.max(v.abs()));
        fd_grad[j] = (ep - em) / (2.0 * h);
        for i in 0..n {
            fd_hess[i * n + j] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
    let (ge, gi) = if energy.is_nan() {
        (f64::NAN, 0)
    } else {
        compare(&r, &fd_grad, gradient_floor(&energies, u, &dense, h))
    };
    let (te, ti) = compare(
        &dense,
        &fd_hess,
        round_off_floor(&[residual_scale], u, &[], h),
    );
    Ok(FdReport {
        gradient_error: ge,
        gradient_at: gi,
        tangent_error: te,
        tangent_at: (ti / n, ti % n),
    })
}
