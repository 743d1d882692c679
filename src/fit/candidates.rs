//! The library of candidate effects that the paper's model lacks, each one or two extra
//! parameters on top of the base fit (configuration section `[effects]`).

use super::params::ParamSpec;

/// One candidate effect.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub name: String,
    /// What the effect is, physically, for the report.
    pub description: String,
    pub params: Vec<ParamSpec>,
    /// Starting values of the extra parameters to screen before refining: one
    /// simulation each, the best goes to Levenberg–Marquardt. The "off" value sits at
    /// the edge of the logistic's range, where its gradient vanishes, so a refit started
    /// there could never move.
    pub screen: Vec<Vec<f64>>,
}

/// The five effects of `[effects]`.
pub fn library() -> Vec<Candidate> {
    vec![
        Candidate {
            name: "purse_ramp".into(),
            description: "the purse string builds up over a ramp time instead of switching \
                          on at t_c (gradual actomyosin recruitment to the wound edge)"
                .into(),
            params: vec![ParamSpec::log(
                "effects.purse_ramp_time",
                30.0,
                3600.0,
                "time for the wound-edge contractility to rise from ε_V to ε_w [s]",
            )],
            screen: vec![vec![150.0], vec![600.0], vec![1800.0]],
        },
        Candidate {
            name: "drag".into(),
            description: "viscous friction of the cells with their surroundings (matrix, \
                          fluid): a delay of every elastic response, including the recoil"
                .into(),
            params: vec![ParamSpec::log(
                "effects.drag",
                1.0,
                1e5,
                "friction coefficient η of each cell centre [force·s/length]",
            )],
            screen: vec![vec![30.0], vec![300.0], vec![3000.0]],
        },
        Candidate {
            name: "fluidisation".into(),
            description: "faster remodelling (higher γ_D, γ_V) near the wound, decaying \
                          with distance from it (wound-induced fluidisation)"
                .into(),
            params: vec![
                ParamSpec::log(
                    "effects.fluidisation",
                    1.0,
                    100.0,
                    "factor on γ at the wound edge [-]",
                ),
                ParamSpec::log(
                    "effects.fluidisation_length",
                    0.5,
                    6.0,
                    "decay length of the fluidisation [cell sizes]",
                ),
            ],
            // Strong fluidisation makes the small test tissues fail within minutes.
            screen: vec![vec![1.3, 2.0], vec![1.8, 2.0], vec![2.5, 2.0]],
        },
        Candidate {
            name: "area_growth".into(),
            description: "the cells' preferred area changes in time after wounding, \
                          A0(t) = A0·exp(r·t) (swelling r > 0, shrinkage r < 0)"
                .into(),
            params: vec![ParamSpec::linear(
                "effects.area_rate",
                -3e-4,
                3e-4,
                "rate r of the preferred cell area [1/s]",
            )],
            screen: vec![vec![-1e-4], vec![1e-4]],
        },
        Candidate {
            name: "purse_relax".into(),
            description: "the purse string's contractility decays back towards ε_V after \
                          t_c (cable disassembly or fatigue)"
                .into(),
            params: vec![ParamSpec::log(
                "effects.purse_relax_rate",
                1e-5,
                1e-2,
                "decay rate of the wound-edge contractility excess [1/s]",
            )],
            screen: vec![vec![1e-4], vec![5e-4], vec![2e-3]],
        },
    ]
}
