//! Quantities over every node, the fixed ones included: the reactions a constraint
//! carries, and the second variation of the energy along a prescribed nodal field (an
//! affine shear, say, to measure a network's modulus). Both are what a user needs to
//! replace a constraint by an equivalent load or spring.

use crate::assembly::ElementSet;
use crate::elements::{ElementError, LocalEval, Vector2};

/// Calls `visit` with the stencil and the local evaluation of every element of `sets`
/// at `x` and step `dt`.
fn for_each_evaluation(
    sets: &[&dyn ElementSet],
    x: &[Vector2<f64>],
    dt: f64,
    mut visit: impl FnMut(&crate::elements::Stencil, &LocalEval),
) -> Result<(), ElementError> {
    let (mut pts, mut local) = (Vec::new(), LocalEval::default());
    for set in sets {
        for i in 0..set.len() {
            let (stencil, element) = (set.stencil(i), set.element(i));
            stencil.gather(x, &mut pts);
            local.reset(element.n_points());
            element.evaluate(&pts, dt, &mut local)?;
            visit(stencil, &local);
        }
    }
    Ok(())
}

/// ∂W/∂x at every node of `x` over all `sets` at step `dt`; at a fixed node it is minus
/// the force the constraint exerts.
pub fn nodal_gradient(
    sets: &[&dyn ElementSet],
    x: &[Vector2<f64>],
    dt: f64,
) -> Result<Vec<Vector2<f64>>, ElementError> {
    let mut out = vec![Vector2::zeros(); x.len()];
    let mut grad = Vec::new();
    for_each_evaluation(sets, x, dt, |stencil, local| {
        stencil.scatter_gradient(local, &mut grad);
        for (a, &node) in stencil.nodes().iter().enumerate() {
            out[node] += Vector2::new(grad[2 * a], grad[2 * a + 1]);
        }
    })?;
    Ok(out)
}

/// uᵀ H u: the second variation of the energy of `sets` at `x` and step `dt` along the
/// nodal field `u` (one vector per node of `x`).
pub fn second_variation(
    sets: &[&dyn ElementSet],
    x: &[Vector2<f64>],
    dt: f64,
    u: &[Vector2<f64>],
) -> Result<f64, ElementError> {
    let mut total = 0.0;
    let (mut grad, mut hess, mut du) = (Vec::new(), Vec::new(), Vec::new());
    for_each_evaluation(sets, x, dt, |stencil, local| {
        stencil.scatter(local, &mut grad, &mut hess);
        du.clear();
        du.extend(stencil.nodes().iter().flat_map(|&n| [u[n].x, u[n].y]));
        let m = du.len();
        for r in 0..m {
            total += du[r] * (0..m).map(|c| hess[r * m + c] * du[c]).sum::<f64>();
        }
    })?;
    Ok(total)
}
