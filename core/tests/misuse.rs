//! Misuse of the core's API returns errors that name what is wrong, never a panic: each of
//! the probes of issue 22, the assembler bound to its topology by a fingerprint, and the FD
//! checker's absolute floor at a stress-free state.

use epimech_core::assembly::{Assembler, AssemblyError, ElementSet, Group};
use epimech_core::dofs::{DofError, DofMap};
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::{
    AreaCell, Bar, Drag, Element, ElementError, LineTension, LocalEval, Stencil, Vector2,
};
use epimech_core::fdcheck::{check_element, check_material, check_system};
use epimech_core::materials::LinearSpring;

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

fn spring(rest_length: f64) -> Bar<LinearSpring> {
    Bar::new(
        LinearSpring {
            stiffness: 1.0,
            rest_length,
        },
        (),
    )
    .unwrap()
}

fn chain(n: usize) -> Group<Bar<LinearSpring>> {
    let mut g = Group::new();
    for i in 0..n - 1 {
        g.push(spring(1.0), Stencil::direct(&[i, i + 1]));
    }
    g
}

#[test]
fn dof_map_flags_and_nodes_are_checked() {
    assert_eq!(
        DofMap::new(3, &[false; 5]),
        Err(DofError::FlagCount {
            n_nodes: 3,
            found: 5
        })
    );
    assert_eq!(
        DofMap::with_fixed_nodes(3, &[1, 3]),
        Err(DofError::NodeOutOfRange {
            node: 3,
            n_nodes: 3
        })
    );
    assert_eq!(
        DofMap::with_fixed_nodes(usize::MAX, &[]),
        Err(DofError::TooManyNodes {
            n_nodes: usize::MAX
        })
    );
    assert_eq!(
        DofMap::new(2, &[true, false, false, true])
            .unwrap()
            .n_free(),
        2
    );
}

#[test]
fn constructors_refuse_values_that_are_not_numbers_by_name() {
    let err = Stencil::new(&[vec![(0, 0.5), (1, f64::NAN)]]).unwrap_err();
    assert!(err.to_string().contains("`stencil weight` = NaN"), "{err}");
    assert!(Stencil::new(&[vec![(0, 0.5), (1, 0.5)]]).is_ok());
    let err = Drag::new(1.0, v(0.0, f64::INFINITY)).unwrap_err();
    assert!(matches!(err, ElementError::NonFinite { .. }), "{err}");
}

#[test]
fn the_fd_checks_refuse_a_step_that_is_not_one() {
    let bar = spring(1.0);
    let pts = [v(0.0, 0.0), v(1.2, 0.1)];
    let err = check_element(&bar, &pts, 0.0, 0.0).unwrap_err();
    assert!(err.to_string().contains("`h` = 0"), "{err}");
    let err = check_element(&bar, &pts, f64::NAN, 1e-6).unwrap_err();
    assert!(err.to_string().contains("`dt` = NaN"), "{err}");
    let err = check_material(&bar.material, &(), 1.2, -1.0, 1e-6).unwrap_err();
    assert!(err.to_string().contains("`dt` = -1"), "{err}");
    let g = chain(3);
    let sets: [&dyn ElementSet; 1] = [&g];
    let mut asm = Assembler::new(DofMap::all_free(3), &sets).unwrap();
    let x = vec![v(0.0, 0.0), v(1.1, 0.0), v(2.0, 0.3)];
    let mut sys = ElementSystem::new(&mut asm, &sets, x, 0.0);
    let u = sys.unknowns();
    let err = check_system(&mut sys, &u[..5], 1e-6).unwrap_err();
    assert!(
        err.to_string()
            .contains("5 unknowns given, the system has 6"),
        "{err}"
    );
    let err = check_system(&mut sys, &u, f64::INFINITY).unwrap_err();
    assert!(err.to_string().contains("`h` = inf"), "{err}");
}

#[test]
fn a_stencil_past_the_positions_is_an_error() {
    let x = [v(0.0, 0.0), v(1.0, 0.0)];
    let err = Stencil::direct(&[1, 2]).energy(&spring(1.0), &x, 0.0);
    assert_eq!(
        err,
        Err(ElementError::NodeOutOfRange {
            node: 2,
            n_nodes: 2
        })
    );
}

#[test]
fn a_stencil_past_the_dof_map_is_an_error() {
    let g = chain(4);
    let sets: [&dyn ElementSet; 1] = [&g];
    let err = Assembler::new(DofMap::all_free(3), &sets).err().unwrap();
    assert_eq!(
        err,
        AssemblyError::NodeOutOfRange {
            group: 0,
            index: 2,
            node: 3,
            n_nodes: 3
        }
    );
}

#[test]
fn an_element_and_its_stencil_must_agree_on_the_point_count() {
    let mut g = Group::new();
    g.push(spring(1.0), Stencil::direct(&[0, 1]));
    // A bar fed three points through its stencil.
    g.push(spring(1.0), Stencil::direct(&[0, 1, 2]));
    let sets: [&dyn ElementSet; 1] = [&g];
    let err = Assembler::new(DofMap::all_free(3), &sets).err().unwrap();
    assert_eq!(
        err,
        AssemblyError::PointCount {
            group: 0,
            index: 1,
            element: 2,
            stencil: 3
        }
    );
}

#[test]
fn short_position_and_residual_vectors_are_errors() {
    let g = chain(3);
    let sets: [&dyn ElementSet; 1] = [&g];
    let mut asm = Assembler::new(DofMap::all_free(3), &sets).unwrap();
    let x = vec![v(0.0, 0.0), v(1.1, 0.0), v(2.0, 0.3)];
    let mut r = vec![0.0; 6];
    let short = &x[..2];
    assert!(matches!(
        asm.residual(&sets, short, 0.0, &mut r),
        Err(AssemblyError::Length {
            what: "the position vector",
            expected: 3,
            found: 2
        })
    ));
    assert!(matches!(
        asm.energy(&sets, short, 0.0),
        Err(AssemblyError::Length {
            expected: 3,
            found: 2,
            ..
        })
    ));
    let mut r5 = vec![0.0; 5];
    assert!(matches!(
        asm.tangent(&sets, &x, 0.0, &mut r5),
        Err(AssemblyError::Length {
            what: "the residual vector",
            expected: 6,
            found: 5
        })
    ));
    assert!(asm.residual(&sets, &x, 0.0, &mut r).is_ok());
}

/// Four vertices and two bars, (0, 1) and (2, 3), with an assembler for that topology.
fn two_bars() -> (Group<Bar<LinearSpring>>, Vec<Vector2<f64>>, Assembler) {
    let mut g = Group::new();
    g.push(spring(1.0), Stencil::direct(&[0, 1]));
    g.push(spring(1.0), Stencil::direct(&[2, 3]));
    let x = vec![v(0.0, 0.0), v(1.0, 0.0), v(0.0, 1.0), v(1.0, 1.2)];
    let sets: [&dyn ElementSet; 1] = [&g];
    let asm = Assembler::new(DofMap::all_free(4), &sets).unwrap();
    (g, x, asm)
}

#[test]
fn a_stale_assembler_is_an_error_even_with_unchanged_group_sizes() {
    // Four vertices, two bars; a "T1" moves the second bar to other nodes, keeping the
    // number of bars: the sizes match, the topology does not.
    let (mut g, x, mut asm) = two_bars();
    g.stencils[1] = Stencil::direct(&[1, 2]);
    let sets: [&dyn ElementSet; 1] = [&g];
    let mut r = vec![0.0; 8];
    assert!(matches!(
        asm.residual(&sets, &x, 0.0, &mut r),
        Err(AssemblyError::StaleTopology { .. })
    ));
    // A body added or dropped is stale as well.
    let none: [&dyn ElementSet; 0] = [];
    assert!(matches!(
        asm.energy(&none, &x, 0.0),
        Err(AssemblyError::StaleTopology { .. })
    ));
    // A new assembler for the new topology works.
    let mut fresh = Assembler::new(DofMap::all_free(4), &sets).unwrap();
    assert!(fresh.residual(&sets, &x, 0.0, &mut r).is_ok());
}

#[test]
fn a_stencil_weight_changed_in_place_is_seen_by_the_assembler() {
    // A bar from vertex 0 to the midpoint of vertices 1 and 2, and a plain bar (2, 3).
    let interpolated = |w: f64| Stencil::new(&[vec![(0, 1.0)], vec![(1, w), (2, 1.0 - w)]]);
    let mut g = Group::new();
    g.push(spring(0.5), interpolated(0.5).unwrap());
    g.push(spring(1.0), Stencil::direct(&[2, 3]));
    let x = vec![v(0.0, 0.0), v(1.0, 0.0), v(0.0, 1.0), v(1.0, 1.2)];
    let mut asm = Assembler::new(DofMap::all_free(4), &[&g as &dyn ElementSet]).unwrap();
    let mut r = vec![0.0; 8];
    assert!(asm.residual(&[&g], &x, 0.0, &mut r).is_ok());
    // The same nodes and point count, one weight moved: the topology alone is unchanged.
    g.stencils[0] = interpolated(0.25).unwrap();
    let sets: [&dyn ElementSet; 1] = [&g];
    let changed = |e: Result<f64, AssemblyError>| {
        matches!(e, Err(AssemblyError::ChangedWeights { group: 0, index: 0 }))
    };
    assert!(changed(asm.residual(&sets, &x, 0.0, &mut r)));
    assert!(changed(asm.energy(&sets, &x, 0.0)));
    assert!(changed(asm.tangent(&sets, &x, 0.0, &mut r).map(|(e, _)| e)));
    let message = asm.energy(&sets, &x, 0.0).unwrap_err().to_string();
    assert!(message.contains("element 0 of group 0"), "{message}");
    // A new assembler sees the new weight: the energy of the moved point.
    let fresh = Assembler::new(DofMap::all_free(4), &sets).unwrap();
    let want: f64 = (0..2)
        .map(|i| g.stencils[i].energy(&g.elements[i], &x, 0.0).unwrap())
        .sum();
    let old = interpolated(0.5)
        .unwrap()
        .energy(&g.elements[0], &x, 0.0)
        .unwrap()
        + g.stencils[1].energy(&g.elements[1], &x, 0.0).unwrap();
    assert_ne!(want, old);
    assert_eq!(fresh.energy(&sets, &x, 0.0).unwrap(), want);
}

#[test]
fn an_element_system_checks_its_sets_once_and_again_when_they_are_replaced() {
    use epimech_core::newton::System;
    let (g, x, mut asm) = two_bars();
    let mut moved = g.clone();
    moved.stencils[1] = Stencil::direct(&[1, 2]);
    let stale = |e: String| e.contains("topology changed");
    let mut sys = ElementSystem::new(&mut asm, vec![&moved as &dyn ElementSet], x.clone(), 0.0);
    let u = sys.unknowns();
    let mut r = vec![0.0; 8];
    // Every evaluation of stale sets is refused, not only the first.
    for _ in 0..2 {
        assert!(stale(sys.residual(&u, &mut r).unwrap_err().to_string()));
        assert!(stale(sys.tangent(&u, &mut r).unwrap_err().to_string()));
    }
    // The assembler's own sets pass, once checked, evaluation after evaluation.
    sys.sets = vec![&g as &dyn ElementSet].into();
    for _ in 0..2 {
        assert!(sys.residual(&u, &mut r).is_ok());
        assert!(sys.tangent(&u, &mut r).is_ok());
    }
    let mut errors = vec![0.0; 2];
    assert!(sys.part_model_errors(&u, &[0.0; 8], &mut errors).is_ok());
    // Replaced by the stale sets again: checked again, and refused.
    sys.sets = vec![&moved as &dyn ElementSet].into();
    assert!(stale(sys.residual(&u, &mut r).unwrap_err().to_string()));
    let err = sys
        .part_model_errors(&u, &[0.0; 8], &mut errors)
        .unwrap_err();
    assert!(stale(err.to_string()), "{err}");
}

#[test]
fn elements_refuse_the_wrong_number_of_points_and_an_unsized_buffer() {
    let bar = spring(1.0);
    let one = [v(0.0, 0.0)];
    assert_eq!(
        bar.energy(&one, 0.0),
        Err(ElementError::PointCount {
            expected: 2,
            found: 1
        })
    );
    let mut out = LocalEval::default();
    out.reset(1);
    let two = [v(0.0, 0.0), v(1.0, 0.5)];
    assert_eq!(
        bar.evaluate(&two, 0.0, &mut out),
        Err(ElementError::BufferSize {
            expected: 2,
            found: 1
        })
    );
    let cell = AreaCell::new(1.0, 1.0, 4).unwrap();
    assert_eq!(
        cell.energy(&two, 0.0),
        Err(ElementError::PointCount {
            expected: 4,
            found: 2
        })
    );
    let edge = LineTension::new(0.1).unwrap();
    assert_eq!(
        check_element(&edge, &one, 0.0, 1e-6).err(),
        Some(ElementError::PointCount {
            expected: 2,
            found: 1
        })
    );
}

#[test]
fn fd_checks_pass_at_a_stress_free_state() {
    // A spring at its rest length: the gradient is zero and its differences are round-off.
    let bar = spring(1.3);
    let points = [v(0.2, -0.1), v(0.2 + 1.3 * 0.6, -0.1 + 1.3 * 0.8)];
    let report = check_element(&bar, &points, 0.0, 1e-6).unwrap();
    assert!(report.worst() < 1e-6, "{report}");
    // A whole chain at rest, as after a converged solve.
    let g = {
        let mut g = Group::new();
        for i in 0..3 {
            g.push(spring(1.0), Stencil::direct(&[i, i + 1]));
        }
        g
    };
    let sets: [&dyn ElementSet; 1] = [&g];
    let x: Vec<_> = (0..4).map(|i| v(i as f64, 0.1 * i as f64 * 0.0)).collect();
    let mut asm = Assembler::new(DofMap::with_fixed_nodes(4, &[0]).unwrap(), &sets).unwrap();
    let mut sys = ElementSystem::new(&mut asm, &sets, x, 0.0);
    let u = sys.unknowns();
    let report = check_system(&mut sys, &u, 1e-6).unwrap();
    assert!(report.worst() < 1e-6, "{report}");
}

#[test]
fn fd_checks_still_catch_a_wrong_gradient_near_zero() {
    // An element whose gradient is off by a constant much larger than round-off: the floor
    // must not hide it, even where the true gradient is zero.
    struct Wrong(Bar<LinearSpring>);
    impl Element for Wrong {
        fn n_points(&self) -> usize {
            2
        }
        fn energy(&self, p: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
            self.0.energy(p, dt)
        }
        fn evaluate(
            &self,
            p: &[Vector2<f64>],
            dt: f64,
            out: &mut LocalEval,
        ) -> Result<(), ElementError> {
            self.0.evaluate(p, dt, out)?;
            out.gradient[0] += 1e-5;
            Ok(())
        }
        fn commit(&mut self, _: &[Vector2<f64>], _: f64) -> Result<(), ElementError> {
            Ok(())
        }
    }
    let points = [v(0.0, 0.0), v(1.3, 0.0)];
    let report = check_element(&Wrong(spring(1.3)), &points, 0.0, 1e-6).unwrap();
    assert!(report.gradient_error > 0.1, "{report}");
}
