use crate::error::{check_evaluation, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};

/// Viscous friction of one point with a fixed surrounding: the force η v with
/// v = (p − p_n)/Δt, written as the incremental potential W = η |p − p_n|² / (2Δt) so that
/// it joins the minimisation like any other term. The paper has no such term; it is a
/// candidate extension.
#[derive(Clone, Debug)]
pub struct Drag {
    /// η: friction coefficient, force·time/length.
    pub coefficient: f64,
    /// Position at the start of the step.
    pub previous: Vector2<f64>,
}

impl Drag {
    pub fn new(coefficient: f64, previous: Vector2<f64>) -> Result<Self, ElementError> {
        if !(coefficient.is_finite() && coefficient >= 0.0) {
            return Err(ElementError::InvalidParameter {
                name: "drag coefficient",
                value: coefficient,
                expect: ">= 0",
            });
        }
        crate::error::check_finite(&[previous])?;
        Ok(Self {
            coefficient,
            previous,
        })
    }

    fn factor(&self, dt: f64) -> f64 {
        if dt > 0.0 {
            self.coefficient / dt
        } else {
            0.0
        }
    }
}

impl Element for Drag {
    fn n_points(&self) -> usize {
        1
    }

    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
        check_points(points, 1)?;
        Ok(0.5 * self.factor(dt) * (points[0] - self.previous).norm_squared())
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, 1, out)?;
        let c = self.factor(dt);
        let d = points[0] - self.previous;
        out.energy = 0.5 * c * d.norm_squared();
        out.gradient[0] = c * d.x;
        out.gradient[1] = c * d.y;
        out.hessian.copy_from_slice(&[c, 0.0, 0.0, c]);
        Ok(())
    }

    fn commit(&mut self, points: &[Vector2<f64>], _dt: f64) -> Result<(), ElementError> {
        check_points(points, 1)?;
        self.previous = points[0];
        Ok(())
    }
}
