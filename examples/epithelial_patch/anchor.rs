//! A new element: a point tied to the substrate by an adhesion that slips.

use epimech_core::elements::{Element, ElementError, LocalEval, Vector2};

/// A focal adhesion: a spring of stiffness k from the point p to an anchor a on the
/// substrate, the anchor sliding after p at the rate β = k/η (ȧ = β(p − a)).
///
/// Backward Euler gives a_{n+1} = (a_n + Δt β p)/(1 + Δt β), and minimising the spring's
/// energy plus the slip's dissipation η|a − a_n|²/(2Δt) over a leaves the step's energy as a
/// function of p alone: W(p) = ½ k_Δt |p − a_n|² with k_Δt = k/(1 + Δt β). Its gradient is
/// the spring force k(p − a_{n+1}), as the core's Newton needs, and [`Element::commit`]
/// stores a_{n+1}. At Δt = 0 the anchor holds.
#[derive(Clone, Debug)]
pub struct Anchor {
    /// k: spring stiffness, force per length.
    pub stiffness: f64,
    /// β: slip rate, 1/s.
    pub slip_rate: f64,
    /// a_n: the anchor at the start of the step.
    pub anchor: Vector2<f64>,
}

impl Anchor {
    pub fn new(stiffness: f64, slip_rate: f64, anchor: Vector2<f64>) -> Result<Self, ElementError> {
        for (name, value) in [("stiffness", stiffness), ("slip_rate", slip_rate)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ElementError::InvalidParameter {
                    name,
                    value,
                    expect: ">= 0",
                });
            }
        }
        if !(anchor.x.is_finite() && anchor.y.is_finite()) {
            return Err(ElementError::NonFinite {
                index: 0,
                x: anchor.x,
                y: anchor.y,
            });
        }
        Ok(Self {
            stiffness,
            slip_rate,
            anchor,
        })
    }

    /// k_Δt, the stiffness of the step's energy.
    fn step_stiffness(&self, dt: f64) -> f64 {
        self.stiffness / (1.0 + dt * self.slip_rate)
    }

    /// The anchor at the end of a step of `dt` that ends with the point at `p`.
    pub fn anchor_after(&self, p: Vector2<f64>, dt: f64) -> Vector2<f64> {
        (self.anchor + p * (dt * self.slip_rate)) / (1.0 + dt * self.slip_rate)
    }

    /// The force the adhesion pulls the point with, at the start of a step.
    pub fn force(&self, p: Vector2<f64>) -> Vector2<f64> {
        (self.anchor - p) * self.stiffness
    }
}

/// The one point, or an error naming how many were given.
fn the_point(points: &[Vector2<f64>]) -> Result<Vector2<f64>, ElementError> {
    match points {
        [p] if p.x.is_finite() && p.y.is_finite() => Ok(*p),
        [p] => Err(ElementError::NonFinite {
            index: 0,
            x: p.x,
            y: p.y,
        }),
        _ => Err(ElementError::PointCount {
            expected: 1,
            found: points.len(),
        }),
    }
}

impl Element for Anchor {
    fn n_points(&self) -> usize {
        1
    }

    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
        let d = the_point(points)? - self.anchor;
        Ok(0.5 * self.step_stiffness(dt) * d.norm_squared())
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        let d = the_point(points)? - self.anchor;
        if out.gradient.len() != 2 || out.hessian.len() != 4 {
            return Err(ElementError::BufferSize {
                expected: 1,
                found: out.gradient.len() / 2,
            });
        }
        let k = self.step_stiffness(dt);
        out.energy = 0.5 * k * d.norm_squared();
        out.gradient.copy_from_slice(&[k * d.x, k * d.y]);
        out.hessian.copy_from_slice(&[k, 0.0, 0.0, k]);
        Ok(())
    }

    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        self.anchor = self.anchor_after(the_point(points)?, dt);
        Ok(())
    }
}
