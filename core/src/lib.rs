//! epimech-core: the finite-element core of epimech, with no tissue, protocol or file
//! format in it.
//!
//! From the bottom: [`materials`] (bar laws with state) and [`elements`] (elements over
//! local points, the interpolation operator N, stencils) are re-exported; [`dofs`] numbers
//! the unknowns, [`assembly`] builds the global residual and sparse tangent from groups of
//! elements, [`element_system`] turns element groups into a [`newton::System`], [`linsolve`]
//! factorises, [`newton`] solves, [`stepping`] advances an evolving system in time with
//! cut-backs, [`nodal`] gives reactions and second variations over all nodes, and
//! [`fdcheck`] checks tangents by finite differences.

pub use epimech_elements as elements;
pub use epimech_materials as materials;

pub mod assembly;
pub mod dofs;
pub mod element_system;
pub mod fdcheck;
pub mod linsolve;
pub mod newton;
pub mod nodal;
pub mod stepping;

/// docs/FRAMEWORK.md, the guide to building a model on the core: its code blocks run as
/// this crate's doctests, so the guide cannot fall behind the API.
#[cfg(doctest)]
#[doc = include_str!("../../docs/FRAMEWORK.md")]
pub struct FrameworkGuide;
