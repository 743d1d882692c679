//! The library of candidate effects that the paper's model lacks, each one or two extra
//! parameters on top of the base fit (configuration sections `[effects]` and
//! `[purse_string]`; the shipped library's are one each).
//!
//! Every effect's parameter is a [`Scale::Magnitude`](super::params::Scale): it has an
//! exact "off" value at which the simulation is the base model's (no element, no change:
//! drag 0 adds no drag element, fluidisation factor 1 leaves γ alone, rates 0 leave ε_w
//! and A0 alone, ramp time 0 is the paper's step), and is fitted on a log scale down to
//! it. A candidate's refit starts from the base optimum with the effect off, so its χ²
//! can only be lower than the base's.

use super::params::ParamSpec;

/// One candidate effect.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub name: String,
    /// What the effect is, physically, for the report.
    pub description: String,
    pub params: Vec<ParamSpec>,
}

impl Candidate {
    /// The extra parameters' values with the effect off: the base model exactly.
    pub fn off_values(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.off_value()).collect()
    }

    /// Starting values of the extra parameters for the refit: off, and `per_side` points
    /// evenly inside the log range on each side of off that the range allows (at ⅓ and ⅔
    /// for 2; the refit is continuous from each; the extra starts find a basin that the
    /// gradient at off does not point to, e.g. a ramp time shorter than a step is
    /// invisible).
    pub fn starts(&self, per_side: usize) -> Vec<Vec<f64>> {
        let off = self.off_values();
        let mut out = vec![off.clone()];
        for (j, p) in self.params.iter().enumerate() {
            let (a, b) = p.u_bounds();
            let u_off = p.to_u(off[j]);
            for end in [a, b] {
                if (end - u_off).abs() < 1e-12 {
                    continue;
                }
                for k in 1..=per_side {
                    let frac = k as f64 / (per_side + 1) as f64;
                    let mut v = off.clone();
                    v[j] = p.from_u(u_off + frac * (end - u_off));
                    out.push(v);
                }
            }
        }
        out
    }
}

/// The five effects: three of `[effects]`, two of the purse string's `[purse_string]`.
pub fn library() -> Vec<Candidate> {
    vec![
        Candidate {
            name: "purse_ramp".into(),
            description: "the purse string builds up over a ramp time instead of switching \
                          on at t_c (gradual actomyosin recruitment to the wound edge)"
                .into(),
            params: vec![ParamSpec::magnitude(
                "purse_string.ramp_time",
                0.0,
                30.0,
                0.0,
                3600.0,
                "time for the wound-edge contractility to rise from ε_V to ε_w [s] (0 = step)",
            )],
        },
        Candidate {
            name: "drag".into(),
            description: "viscous friction of the cells with their surroundings (matrix, \
                          fluid): a delay of every elastic response, including the recoil"
                .into(),
            params: vec![ParamSpec::magnitude(
                "effects.drag",
                0.0,
                10.0,
                0.0,
                1e5,
                "friction coefficient η of each cell centre [force·s/length] (0 = none)",
            )],
        },
        Candidate {
            name: "fluidisation".into(),
            description: "faster remodelling (higher γ_D, γ_V) near the wound, decaying \
                          with distance from it over the configuration's \
                          fluidisation_length (wound-induced fluidisation)"
                .into(),
            params: vec![ParamSpec::magnitude(
                "effects.fluidisation",
                1.0,
                0.05,
                1.0,
                100.0,
                "factor on γ at the wound edge [-] (1 = none)",
            )],
        },
        Candidate {
            name: "area_growth".into(),
            description: "the cells' preferred area changes in time after wounding, \
                          A0(t) = A0·exp(r·t) (swelling r > 0, shrinkage r < 0)"
                .into(),
            params: vec![ParamSpec::magnitude(
                "effects.area_rate",
                0.0,
                1e-6,
                -3e-4,
                3e-4,
                "rate r of the preferred cell area [1/s] (0 = none)",
            )],
        },
        Candidate {
            name: "purse_relax".into(),
            description: "the purse string's contractility decays back towards ε_V after \
                          t_c (cable disassembly or fatigue)"
                .into(),
            params: vec![ParamSpec::magnitude(
                "purse_string.relax_rate",
                0.0,
                1e-5,
                0.0,
                1e-2,
                "decay rate of the wound-edge contractility excess [1/s] (0 = none)",
            )],
        },
    ]
}

/// A slower start of closure (session 14, docs/DATA_LOOP.md): the purse string starts a
/// fitted delay after t_c (the wound edge stays a plain junction until then, the paper's
/// step follows at t_c + delay). Not in [`library`], whose five effects every table and
/// CI test of `tests/data_loop*.rs` was measured with; the shipped loop tries it too
/// ([`shipped_library`]).
pub fn purse_delay() -> Candidate {
    Candidate {
        name: "purse_delay".into(),
        description: "the purse string starts a delay after t_c (the actomyosin cable \
                      assembles before it pulls): until then the wound edge contracts \
                      like any junction"
            .into(),
        params: vec![ParamSpec::magnitude(
            "purse_string.delay",
            0.0,
            30.0,
            0.0,
            1800.0,
            "time from t_c to the purse string's onset [s] (0 = at t_c)",
        )],
    }
}

/// What the late closure asks after a delay (session 15, docs/DATA_LOOP.md): a delayed
/// purse string that builds up over a ramp time (two parameters, both `[purse_string]`
/// keys of the library: off is delay 0 and ramp 0, the paper's step at t_c).
pub fn purse_delay_ramp() -> Candidate {
    let mut c = purse_delay();
    c.name = "purse_delay_ramp".into();
    c.description = "the purse string starts a delay after t_c and then builds up over a \
                     ramp time (a cable that assembles, then recruits myosin gradually)"
        .into();
    c.params.push(library_param("purse_ramp"));
    c
}

/// A delayed purse string whose contractility then decays back towards ε_V (two
/// parameters, both `[purse_string]` keys: off is delay 0 and rate 0): a lower ε_w late
/// in the closure.
pub fn purse_delay_relax() -> Candidate {
    let mut c = purse_delay();
    c.name = "purse_delay_relax".into();
    c.description = "the purse string starts a delay after t_c, and its contractility \
                     then decays back towards ε_V (a cable that assembles late and fatigues)"
        .into();
    c.params.push(library_param("purse_relax"));
    c
}

/// A closure that keeps its rate as the wound shrinks (session 16, docs/DATA_LOOP.md:
/// over 36–57 min the measured wound loses 1.8 → 4.5 % per 3 min where the model
/// decelerates): the purse string's drive scales as (R_ab/R)^β with the wound's
/// equivalent radius (`purse_string.shrink_exponent`, docs/MODEL.md §2g; off at 0, both
/// signs). Not in [`library`] nor [`shipped_library`].
pub fn purse_shrink() -> Candidate {
    Candidate {
        name: "purse_shrink".into(),
        description: "the purse string pulls harder as the wound shrinks, its drive \
                      scaling as (R_ab/R)^β (a cable that keeps its myosin as it \
                      shortens; β < 0: one that loses it)"
            .into(),
        params: vec![ParamSpec::magnitude(
            "purse_string.shrink_exponent",
            0.0,
            0.05,
            -4.0,
            4.0,
            "exponent β of the purse string's drive in the wound's radius (0 = none)",
        )],
    }
}

/// The parameter of the one-parameter library effect `name`.
fn library_param(name: &str) -> ParamSpec {
    library()
        .into_iter()
        .find(|c| c.name == name)
        .and_then(|c| c.params.into_iter().next())
        .expect("a library effect")
}

/// The effects `epimech diagnose` tries: [`library`] and [`purse_delay`].
pub fn shipped_library() -> Vec<Candidate> {
    let mut l = library();
    l.push(purse_delay());
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_effect_starts_off_and_off_is_the_default_configuration() {
        let c = crate::config::Config::default();
        let two = [purse_delay_ramp(), purse_delay_relax(), purse_shrink()];
        for cand in shipped_library().into_iter().chain(two) {
            let starts = cand.starts(2);
            for (p, &v) in cand.params.iter().zip(&starts[0]) {
                assert_eq!(v, p.off_value(), "{}", p.key);
                assert_eq!(p.read(&c), Some(v), "{}: default is not off", p.key);
                assert_eq!(p.from_u(0.0), v, "{}: u = 0 is not off", p.key);
            }
            assert!(starts.len() >= 3, "{}", cand.name);
            for s in &starts[1..] {
                assert!(cand
                    .params
                    .iter()
                    .zip(s)
                    .all(|(p, &v)| v >= p.lo && v <= p.hi));
            }
        }
    }
}
