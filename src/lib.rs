//! epimech: a finite-element-style framework for epithelial tissue mechanics, and the
//! hybrid cell-centre/vertex model of wound healing of Mosaffa et al. built on it.
//!
//! The framework layers, from the bottom:
//! - [`materials`] (crate `epimech-materials`): one-dimensional bar laws with state;
//! - [`elements`] (crate `epimech-elements`): elements over local points, the interpolation
//!   operator N and the stencils that carry the chain rule;
//! - [`dofs`], [`assembly`], [`problem`], [`linsolve`], [`newton`], [`fdcheck`]: unknowns, sparse
//!   assembly, factorisation, the Newton–Raphson driver and the tangent checker.
//!
//! The wound-healing application: [`mesh`] (cell-centre triangulation and its topology
//! changes), [`model`] (the hybrid tissue as a system of elements), [`protocol`] (the
//! wound protocol in time), [`config`], [`output`], [`data`] and [`fit`].

pub use epimech_elements as elements;
pub use epimech_materials as materials;

pub mod app;
pub mod assembly;
pub mod config;
pub mod data;
pub mod dofs;
pub mod fdcheck;
pub mod fit;
pub mod linsolve;
pub mod mesh;
pub mod model;
pub mod newton;
pub mod output;
pub mod problem;
pub mod protocol;
