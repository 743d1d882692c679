use thiserror::Error;

/// Why a material could not be built or evaluated.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MaterialError {
    #[error("material parameter `{name}` = {value} is invalid: expected {expect}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expect: &'static str,
    },
    #[error("rest length became {rest_length} (current length {length}): must stay positive")]
    NonPositiveRestLength { rest_length: f64, length: f64 },
    #[error("current length {0} is not a positive finite number")]
    BadLength(f64),
}
