//! epimech: a finite-element-style framework for epithelial tissue mechanics, and the
//! hybrid cell-centre/vertex model of wound healing of Mosaffa et al. built on it.
//!
//! The layers, from the bottom, each a crate of its own:
//! - [`materials`] (`epimech-materials`): one-dimensional bar laws with state;
//! - [`elements`] (`epimech-elements`): elements over local points, the interpolation
//!   operator N and the stencils that carry the chain rule;
//! - `epimech-core`: [`dofs`], [`assembly`], [`element_system`], [`linsolve`], [`newton`] and
//!   [`fdcheck`], the unknowns, sparse assembly, factorisation, the Newton–Raphson driver
//!   and the tangent checker;
//! - [`model`] (`epimech-model`): the hybrid tissue as a system of elements, with its
//!   [`mesh`] (cell-centre triangulation and its topology changes).
//!
//! This crate is the application: [`protocol`] (the wound protocol in time), [`config`],
//! [`output`], [`data`], [`fit`] and the `epimech` program ([`app`]). The lower layers are
//! re-exported under the paths above.

pub use epimech_core::{
    assembly, dofs, element_system, fdcheck, linsolve, newton, nodal, stepping,
};
pub use epimech_elements as elements;
pub use epimech_materials as materials;
pub use epimech_model as model;
pub use epimech_model::mesh;

pub mod app;
pub mod config;
pub mod data;
pub mod digest;
pub mod fit;
pub mod output;
pub mod protocol;
