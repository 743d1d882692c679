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
