//! The equilibrium-preserving mapping over bar groups of any law, through `Material`
//! alone: a chain 0 – 1 – 2 with the ends held, an old bar 0–1 carrying a tension and a
//! new bar 1–2 to be given one.

use epimech_core::assembly::{Assembler, ElementSet, Group};
use epimech_core::dofs::DofMap;
use epimech_core::elements::{Bar, Stencil, Vector2};
use epimech_core::materials::{LinearSpring, Material, MaxwellBar, MaxwellLine, MaxwellState};
use epimech_model::{map_groups, MappedBars, NewBars};

const X: [Vector2<f64>; 3] = [
    Vector2::new(0.0, 0.0),
    Vector2::new(1.0, 0.0),
    Vector2::new(2.2, 0.0),
];

fn maxwell(stiffness: f64) -> MaxwellBar {
    MaxwellBar {
        stiffness,
        rate: 0.004,
        contractility: 1.0,
    }
}

/// The old bar 0–1 at rest length `rest` (its tension at l = 1) and the residual over
/// node 1's free components with the new bar in `new` (stress-free, so it adds nothing).
fn old_bar_and_residual<M: Material>(rest: f64, new: &Group<Bar<M>>) -> (f64, Vec<f64>) {
    let law = maxwell(1.0);
    let state = MaxwellState { rest_length: rest };
    let tension = law.response(&state, 1.0, 0.0).unwrap().force;
    let mut old = Group::new();
    old.push(Bar::new(law, state).unwrap(), Stencil::direct(&[0, 1]));
    let sets: [&dyn ElementSet; 2] = [&old, new];
    let dofs = DofMap::with_fixed_nodes(3, &[0, 2]).unwrap();
    let mut assembler = Assembler::new(dofs, &sets).unwrap();
    let mut r = vec![0.0; 2];
    assembler.residual(&sets, &X, 0.0, &mut r).unwrap();
    (tension, r)
}

fn mapped_tension<M: Material>(group: &Group<Bar<M>>) -> f64 {
    let bar = &group.elements[0];
    bar.material.response(&bar.state, 1.2, 0.0).unwrap().force
}

fn map_one<M: Material>(group: &mut Group<Bar<M>>, r0: &[f64]) -> (usize, usize) {
    let dofs = DofMap::with_fixed_nodes(3, &[0, 2]).unwrap();
    let mut new = NewBars { group, new: &[0] };
    let groups: &mut [&mut dyn MappedBars] = &mut [&mut new];
    map_groups(groups, &X, &dofs, r0).unwrap()
}

#[test]
fn a_new_bar_of_another_law_takes_up_the_unbalanced_tension() {
    // The new bar has the per-length law, the old one the per-bar law: the mapping asks
    // each law for its homeostatic tension and its state.
    let law = MaxwellLine {
        law: maxwell(2.0),
        reference_length: 0.6,
    };
    let mut new = Group::new();
    new.push(
        Bar::new(law, law.stress_free(1.2)).unwrap(),
        Stencil::direct(&[1, 2]),
    );
    let (tension, r0) = old_bar_and_residual(0.8, &new);
    assert!((r0[0] - tension).abs() < 1e-15 && r0[1] == 0.0, "{r0:?}");
    assert_eq!(map_one(&mut new, &r0), (1, 0));
    // min (T − t)² + μ (t − t̂)² with ‖∂l/∂u‖ = 1, so μ = 1e-4.
    let t_hat = law.homeostatic_force(1.2).unwrap();
    let mu = 1e-4;
    let expected = (tension + mu * t_hat) / (1.0 + mu);
    let got = mapped_tension(&new);
    assert!(
        (got - expected).abs() < 1e-12 * expected.abs(),
        "{got} vs {expected}"
    );
}

#[test]
fn a_compression_beyond_the_law_is_pinned_at_its_bound() {
    // The old bar pushes (rest length above its length); the soft new bar cannot carry
    // as much compression, so it gets the most its law can.
    let law = maxwell(0.2);
    let mut new = Group::new();
    new.push(
        Bar::new(law, law.stress_free(1.2)).unwrap(),
        Stencil::direct(&[1, 2]),
    );
    let (tension, r0) = old_bar_and_residual(1.3, &new);
    let bound = law.min_force(1.2);
    assert!(
        tension < bound,
        "the test needs a compression past the bound"
    );
    assert_eq!(map_one(&mut new, &r0), (1, 0));
    let got = mapped_tension(&new);
    assert!(
        (got - (1.0 - 1e-9) * bound).abs() < 1e-9 * bound.abs(),
        "{got} vs {bound}"
    );
}

#[test]
fn a_law_without_remapping_states_is_counted_and_left_as_it_was() {
    let spring = LinearSpring {
        stiffness: 1.0,
        rest_length: 1.2,
    };
    let mut new = Group::new();
    new.push(Bar::new(spring, ()).unwrap(), Stencil::direct(&[1, 2]));
    let (_, r0) = old_bar_and_residual(0.8, &new);
    assert_eq!(map_one(&mut new, &r0), (1, 1));
    assert_eq!(mapped_tension(&new), 0.0);
}
