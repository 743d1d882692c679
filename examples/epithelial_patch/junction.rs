//! A new bar law: a junction that stiffens under stretch, as actin-rich junctions do.

use epimech_core::materials::{Material, MaterialError, Response};

/// W = (k/α²)(e^{αε} − 1 − αε), ε = (l − L)/L: for small strains ½kε², like the linear
/// spring, stiffening exponentially at rate α beyond. It has no internal state, so a step's
/// energy is the same function of l whatever Δt is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffeningJunction {
    /// k: stiffness at zero strain, units of work.
    pub stiffness: f64,
    /// L: the length at which the junction carries no tension.
    pub rest_length: f64,
    /// α: how fast the stiffness grows with strain (dimensionless).
    pub stiffening: f64,
}

/// A parameter error in the form the materials crate uses: it names the field and value.
fn require(
    name: &'static str,
    value: f64,
    ok: bool,
    expect: &'static str,
) -> Result<(), MaterialError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(MaterialError::InvalidParameter {
            name,
            value,
            expect,
        })
    }
}

impl Material for StiffeningJunction {
    type State = ();

    fn validate(&self) -> Result<(), MaterialError> {
        require("stiffness", self.stiffness, self.stiffness > 0.0, "> 0")?;
        require(
            "rest_length",
            self.rest_length,
            self.rest_length > 0.0,
            "> 0",
        )?;
        require("stiffening", self.stiffening, self.stiffening > 0.0, "> 0")
    }

    fn response(&self, _: &(), l: f64, _dt: f64) -> Result<Response<f64>, MaterialError> {
        if !(l.is_finite() && l > 0.0) {
            return Err(MaterialError::BadLength(l));
        }
        let (k, big_l, a) = (self.stiffness, self.rest_length, self.stiffening);
        let strain = (l - big_l) / big_l;
        let grow = (a * strain).exp();
        // exp_m1 keeps the small-strain energy and force accurate: e^{αε} − 1 − αε
        // cancels to ½(αε)² there.
        let excess = (a * strain).exp_m1();
        Ok(Response {
            energy: k / (a * a) * (excess - a * strain),
            force: k / a * excess / big_l,
            stiffness: k * grow / (big_l * big_l),
            strain,
        })
    }

    fn advance(&self, _: &(), _l: f64, _dt: f64) -> Result<(), MaterialError> {
        Ok(())
    }

    fn state_for_force(&self, _l: f64, _force: f64) -> Option<()> {
        // The rest length is a parameter, not a state: no state changes the tension.
        None
    }

    fn stress_free(&self, _l: f64) {}
}
