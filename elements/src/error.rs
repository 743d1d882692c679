use epimech_materials::MaterialError;
use thiserror::Error;

/// Why an element could not be built or evaluated.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ElementError {
    #[error(transparent)]
    Material(#[from] MaterialError),
    #[error("bar ends coincide (length {0}): the direction is undefined")]
    ZeroLength(f64),
    #[error("polygon with {0} corners: an area cell needs at least 3")]
    TooFewCorners(usize),
    #[error("reference area {0} must be positive and finite")]
    BadReferenceArea(f64),
    #[error("parameter `{name}` = {value} is invalid: expected {expect}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expect: &'static str,
    },
    #[error("point {index} has non-finite coordinates ({x}, {y})")]
    NonFinite { index: usize, x: f64, y: f64 },
    #[error("point reference {0} is outside the interpolation operator")]
    BadReference(usize),
    #[error("the stencil reaches node {node}, the positions have {n_nodes}")]
    NodeOutOfRange { node: usize, n_nodes: usize },
    #[error("{found} points given, the element has {expected}")]
    PointCount { expected: usize, found: usize },
    #[error("evaluation buffer sized for {found} points, the element has {expected} (call LocalEval::reset)")]
    BufferSize { expected: usize, found: usize },
}

/// An error unless there are exactly `expected` points, all finite.
pub(crate) fn check_points(
    points: &[nalgebra::Vector2<f64>],
    expected: usize,
) -> Result<(), ElementError> {
    if points.len() != expected {
        return Err(ElementError::PointCount {
            expected,
            found: points.len(),
        });
    }
    check_finite(points)
}

/// [`check_points`], and an error unless `out`'s gradient was reset to `expected` points
/// (by [`crate::LocalEval::reset_gradient`] or [`crate::LocalEval::reset`]).
pub(crate) fn check_gradient_buffer(
    points: &[nalgebra::Vector2<f64>],
    expected: usize,
    out: &crate::LocalEval,
) -> Result<(), ElementError> {
    check_points(points, expected)?;
    if out.gradient.len() != 2 * expected {
        return Err(ElementError::BufferSize {
            expected,
            found: out.gradient.len() / 2,
        });
    }
    Ok(())
}

/// [`check_points`], and an error unless `out` was reset to `expected` points.
pub(crate) fn check_evaluation(
    points: &[nalgebra::Vector2<f64>],
    expected: usize,
    out: &crate::LocalEval,
) -> Result<(), ElementError> {
    check_gradient_buffer(points, expected, out)?;
    let m = 2 * expected;
    if out.hessian.len() != m * m {
        return Err(ElementError::BufferSize {
            expected,
            found: out.gradient.len() / 2,
        });
    }
    Ok(())
}

pub(crate) fn check_finite(points: &[nalgebra::Vector2<f64>]) -> Result<(), ElementError> {
    for (index, p) in points.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(ElementError::NonFinite {
                index,
                x: p.x,
                y: p.y,
            });
        }
    }
    Ok(())
}

/// An error naming `name` unless `value` is finite and ≥ 0.
pub(crate) fn check_non_negative(name: &'static str, value: f64) -> Result<(), ElementError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ElementError::InvalidParameter {
            name,
            value,
            expect: ">= 0",
        })
    }
}
