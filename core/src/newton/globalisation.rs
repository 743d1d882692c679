//! The choice of what a Newton step must decrease ([`Globalisation`]).

/// What a Newton step must decrease to be accepted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Globalisation {
    /// The energy the system returns (Armijo on W), with the direction from Cholesky of the
    /// tangent shifted until positive definite: every step is a descent step, so the
    /// iteration cannot stall at a point where ‖R‖ has a local minimum but W does not, and
    /// it does not converge to saddles. Falls back to `Residual` when the energy is NaN.
    #[default]
    Energy,
    /// ‖R‖₂ (Armijo on the residual norm), Cholesky or LU of the tangent as it is: a root
    /// finder for systems that are not the gradient of an energy.
    Residual,
    /// A trust region on the energy: the step solves (K + λD)Δu = −R, and the shift λ is
    /// set by how well the quadratic model predicted the last change of W, not by the
    /// smallest shift that makes K + λD positive definite. Falls back to `Residual` when the
    /// energy is NaN.
    TrustRegion,
}

impl std::str::FromStr for Globalisation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "energy" => Ok(Self::Energy),
            "residual" => Ok(Self::Residual),
            "trust-region" => Ok(Self::TrustRegion),
            _ => Err(format!(
                "globalisation `{s}`: expected energy, residual or trust-region"
            )),
        }
    }
}
