//! Cell-centre triangulation of the hybrid model and its topology changes.
//!
//! The triangulation ([`Triangulation`]) stores topology only: node indices per
//! triangle; [`Adjacency`] is a snapshot of the adjacency derived from them. Positions (`nalgebra::Vector2<f64>`, one per
//! node) are passed to every method that needs geometry, because they change at every
//! time step.
//!
//! - Generation: [`hex_disc`], [`round_disc`], [`hex_rectangle`], [`read_centres_csv`].
//! - Initial connectivity: [`Triangulation::delaunay`] (spade) then
//!   [`Triangulation::trim_hull`] (drops hull slivers).
//! - Remeshing each step: [`Triangulation::gdt`], the graded Delaunay flips of Eq (1);
//!   the exact reading is in `docs/MODEL.md` (section 4).
//! - Wound: [`Triangulation::remove_nodes`] (ablation),
//!   [`Triangulation::close_boundary_node`] (Eq (3) intercalation at a boundary) and
//!   [`Triangulation::close_hole`].
//! - Queries: [`Triangulation::fan`], [`Triangulation::boundary_loops`],
//!   [`Triangulation::validate`], [`aspect_ratio`].
//!
//! Holes (the wound, the outside) are never triangulated across: flips only touch
//! interior edges, and only the closure operations add triangles.

mod delaunay;
mod error;
mod gdt;
mod generate;
mod quality;
mod surgery;
mod topology;
mod triangulation;

pub use error::MeshError;
pub use gdt::{max_aspect_improves, AdjacencyCache, Flip};
pub use generate::{
    hex_disc, hex_rectangle, parse_centres_csv, read_centres_csv, round_disc, round_disc_radius,
};
pub use quality::{
    aspect_ratio, check_orientation, in_circle, orient, polygon_signed_area, signed_area,
};
pub use topology::Fan;
pub use triangulation::{Adjacency, Triangulation};
