use crate::{Material, MaterialError, MaxwellBar, MaxwellLine, MaxwellState, Response};
use num_traits::Float;

/// A rest-length Maxwell law whose step force is the bar's tension at the end-of-step rest
/// length, the paper's reading of Eq (5): the forces are the derivatives of W (Eq 7) at
/// fixed L, and the backward-Euler L_{n+1}(l) of Eq (10) is inserted into them afterwards.
///
/// The wrapped law's own `response` instead differentiates W(l, L_{n+1}(l)), which adds
/// ∂W/∂L · dL/dl to the force: a term of order γΔt that moves even the steady state away
/// from ε = ε_c (docs/MODEL.md §2c). Here the force is T(l) = ∂W/∂l at L = L_{n+1}(l), a
/// function of l alone, so it still has a potential, Φ(l) = ∫ T dl, in closed form below:
/// the step stays a minimisation with a symmetric tangent. At Δt = 0 both readings and
/// their energies coincide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTension<M>(pub M);

/// The end-of-step rest length is L(s) = c (L_n + g s), g = γΔt, c = 1/(1 + g(1+ε_c)): the
/// bar is stress-free at s₀ = c L_n/(1 − cg), where s₀ = L(s₀), and with s = s₀ + t,
/// s − L(s) = (1 − cg) t and L(s) = s₀ + cg t. Measuring Φ from s₀ keeps it free of
/// cancellation: it is a multiple of τ² = (l − s₀)², like W.
struct Update<T> {
    g: T,
    c: T,
    rest_n: T,
    /// 1 − cg = 1 − dL/dl: in (0, 1] for ε_c ≥ 0.
    slack: T,
    /// s₀.
    free: T,
    /// τ = l − s₀.
    tau: T,
    /// v = cg τ / s₀ > −1.
    v: T,
}

impl<T: Float> Update<T> {
    fn new(law: &MaxwellBar<T>, state: &MaxwellState<T>, l: T, dt: T) -> Self {
        let g = dt * law.rate;
        let c = T::one() / (T::one() + g * (T::one() + law.contractility));
        let slack = T::one() - c * g;
        let free = c * state.rest_length / slack;
        let tau = l - free;
        Self {
            g,
            c,
            rest_n: state.rest_length,
            slack,
            free,
            tau,
            v: c * g * tau / free,
        }
    }
}

/// Σ_{n ≥ 0} (−v)^n · term(n), to round-off for |v| < 0.1.
fn series<T: Float>(v: T, term: impl Fn(f64) -> f64) -> T {
    let mut sum = T::zero();
    let mut power = T::one();
    for n in 0..20 {
        sum = sum + power * T::from(term(f64::from(n))).unwrap_or_else(T::nan);
        power = power * (-v);
    }
    sum
}

/// Below this |v| the closed forms lose digits to cancellation; the series are used.
fn small<T: Float>(v: T) -> bool {
    v.abs() < T::from(0.1).unwrap_or_else(T::zero)
}

/// ψ(v) = (v − ln(1+v))/v², ψ(0) = 1/2: ∫₀^τ t/(s₀ + cg t) dt = (τ²/s₀) ψ(v).
fn psi<T: Float>(v: T) -> T {
    if small(v) {
        series(v, |n| 1.0 / (n + 2.0))
    } else {
        (v - v.ln_1p()) / (v * v)
    }
}

/// χ(v) = (ln(1+v) − v/(1+v))/v², χ(0) = 1/2: ∫₀^τ t/(s₀ + cg t)² dt = (τ²/s₀²) χ(v).
fn chi<T: Float>(v: T) -> T {
    if small(v) {
        series(v, |n| (n + 1.0) / (n + 2.0))
    } else {
        (v.ln_1p() - v / (T::one() + v)) / (v * v)
    }
}

/// ln(1+u)/u, 1 at u = 0.
fn log_ratio<T: Float>(u: T) -> T {
    if small(u) {
        series(u, |n| 1.0 / (n + 1.0))
    } else {
        u.ln_1p() / u
    }
}

/// With ε_c < 0 and a long step, dL/dl = cg reaches 1 and the bar has no stress-free
/// length (slack ≤ 0): Φ is then measured from s = 0 instead, with u = g l/L_n ≥ 0. The
/// branch depends on the state and Δt only, so within a step Φ is one function of l.
fn has_free_length<T: Float>(p: &Update<T>) -> bool {
    p.slack > T::zero() && p.free.is_finite()
}

/// The parts of a [`Material`] that the step force does not change: the rest-length
/// update and the Δt = 0 relations, taken from the wrapped law.
macro_rules! delegate_to_wrapped_law {
    () => {
        fn advance(&self, state: &Self::State, l: T, dt: T) -> Result<Self::State, MaterialError> {
            self.0.advance(state, l, dt)
        }

        fn state_for_force(&self, l: T, force: T) -> Option<Self::State> {
            self.0.state_for_force(l, force)
        }

        fn stress_free(&self, l: T) -> Self::State {
            self.0.stress_free(l)
        }

        fn homeostatic_force(&self, l: T) -> Option<T> {
            self.0.homeostatic_force(l)
        }

        fn min_force(&self, l: T) -> T {
            self.0.min_force(l)
        }
    };
}

impl<T: Float + Send + Sync + std::fmt::Debug> Material<T> for StepTension<MaxwellBar<T>> {
    type State = MaxwellState<T>;

    fn validate(&self) -> Result<(), MaterialError> {
        self.0.validate()
    }

    /// T = k ε / L = k (l − L)/L², and Φ = ∫_{s₀}^l T ds = k (1 − cg) (τ/s₀)² χ(v), which
    /// is ½ k ε² at Δt = 0.
    fn response(&self, state: &Self::State, l: T, dt: T) -> Result<Response<T>, MaterialError> {
        let law = &self.0;
        let s = law.strain_at(state, l, dt)?;
        let p = Update::new(law, state, l, dt);
        let k = law.stiffness;
        let (rest, a) = (s.rest, s.slope);
        let two = T::one() + T::one();
        let energy = if has_free_length(&p) {
            let x = p.tau / p.free;
            k * p.slack * x * x * chi(p.v)
        } else {
            // ∫₀ˡ s/L² ds − ∫₀ˡ ds/L, both in closed form, plus ½.
            let u = p.g * l / p.rest_n;
            let x = l / (p.c * p.rest_n);
            k * (x * x * chi(u) - x * log_ratio(u) + T::one() / two)
        };
        Ok(Response {
            energy,
            force: k * (l - rest) / (rest * rest),
            stiffness: k
                * ((T::one() - a) / (rest * rest) - two * a * (l - rest) / (rest * rest * rest)),
            strain: s.strain,
        })
    }

    delegate_to_wrapped_law!();
}

impl<T: Float + Send + Sync + std::fmt::Debug> Material<T> for StepTension<MaxwellLine<T>> {
    type State = MaxwellState<T>;

    fn validate(&self) -> Result<(), MaterialError> {
        self.0.validate()
    }

    /// T = (k/ℓ₀) ε, and Φ = ∫_{s₀}^l T ds = (k/ℓ₀) (1 − cg) (τ²/s₀) ψ(v), which is
    /// ½ (k/ℓ₀) L ε² at Δt = 0.
    fn response(&self, state: &Self::State, l: T, dt: T) -> Result<Response<T>, MaterialError> {
        let law = &self.0.law;
        let s = law.strain_at(state, l, dt)?;
        let p = Update::new(law, state, l, dt);
        let line = law.stiffness / self.0.reference_length;
        let energy = if has_free_length(&p) {
            line * p.slack * p.tau * p.tau / p.free * psi(p.v)
        } else {
            let u = p.g * l / p.rest_n;
            line * (l * l / (p.c * p.rest_n) * psi(u) - l + p.rest_n / (T::one() + T::one()))
        };
        Ok(Response {
            energy,
            force: line * s.strain,
            stiffness: line * s.d_strain,
            strain: s.strain,
        })
    }

    delegate_to_wrapped_law!();
}
