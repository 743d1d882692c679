use crate::error::{check_evaluation, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};

/// One spring of a [`MaxwellSupport`]: stiffness k in series with a dashpot that moves the
/// spring's anchor a towards the point at rate γ (ȧ = γ (p − a)); γ = 0 is a plain spring.
#[derive(Clone, Debug, PartialEq)]
pub struct SupportBranch {
    /// k: force per length.
    pub stiffness: f64,
    /// γ: 1/s.
    pub rate: f64,
    /// Where the spring is unstretched, at the start of the step.
    pub anchor: Vector2<f64>,
}

impl SupportBranch {
    /// k / (1 + γΔt): backward Euler of the anchor, a_{n+1} = (a_n + γΔt p)/(1 + γΔt),
    /// leaves the spring the stretch (p − a_n)/(1 + γΔt), so the step's energy is this
    /// factor times ½|p − a_n|².
    fn effective_stiffness(&self, dt: f64) -> f64 {
        self.stiffness / (1.0 + self.rate * dt)
    }
}

/// A point held by the material beyond the simulated region: a constant load f (the
/// traction that region carried when the support was attached) plus linear viscoelastic
/// springs for the response to any displacement since. The step's incremental potential is
/// W = Σ_b k_b/(2(1 + γ_b Δt)) |p − a_b|² − f·(p − p_n), and the anchors are advanced on
/// commit.
#[derive(Clone, Debug, PartialEq)]
pub struct MaxwellSupport {
    pub branches: Vec<SupportBranch>,
    /// f: constant force on the point.
    pub load: Vector2<f64>,
    /// The point at the start of the step: the load's work is measured from it, so that
    /// the energy stays small near equilibrium (a constant per step changes nothing else).
    pub origin: Vector2<f64>,
}

impl MaxwellSupport {
    pub fn new(branches: Vec<SupportBranch>, load: Vector2<f64>) -> Result<Self, ElementError> {
        for b in &branches {
            for (name, value) in [("support stiffness", b.stiffness), ("support rate", b.rate)] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(ElementError::InvalidParameter {
                        name,
                        value,
                        expect: "finite and >= 0",
                    });
                }
            }
            for value in [b.anchor.x, b.anchor.y] {
                if !value.is_finite() {
                    return Err(ElementError::InvalidParameter {
                        name: "support anchor",
                        value,
                        expect: "finite",
                    });
                }
            }
        }
        for value in [load.x, load.y] {
            if !value.is_finite() {
                return Err(ElementError::InvalidParameter {
                    name: "support load",
                    value,
                    expect: "finite",
                });
            }
        }
        let origin = branches.first().map_or(Vector2::zeros(), |b| b.anchor);
        Ok(Self {
            branches,
            load,
            origin,
        })
    }

    /// The instantaneous stiffness Σ k_b.
    pub fn stiffness(&self) -> f64 {
        self.branches.iter().map(|b| b.stiffness).sum()
    }
}

impl Element for MaxwellSupport {
    fn n_points(&self) -> usize {
        1
    }

    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
        check_points(points, 1)?;
        let p = points[0];
        let springs: f64 = self
            .branches
            .iter()
            .map(|b| 0.5 * b.effective_stiffness(dt) * (p - b.anchor).norm_squared())
            .sum();
        Ok(springs - self.load.dot(&(p - self.origin)))
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, 1, out)?;
        let p = points[0];
        let mut energy = -self.load.dot(&(p - self.origin));
        let mut force = -self.load;
        let mut k = 0.0;
        for b in &self.branches {
            let kb = b.effective_stiffness(dt);
            let d = p - b.anchor;
            energy += 0.5 * kb * d.norm_squared();
            force += kb * d;
            k += kb;
        }
        out.energy = energy;
        out.gradient[0] = force.x;
        out.gradient[1] = force.y;
        out.hessian.copy_from_slice(&[k, 0.0, 0.0, k]);
        Ok(())
    }

    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        check_points(points, 1)?;
        let p = points[0];
        for b in &mut self.branches {
            let g = b.rate * dt;
            b.anchor = (b.anchor + g * p) / (1.0 + g);
        }
        self.origin = p;
        Ok(())
    }
}
