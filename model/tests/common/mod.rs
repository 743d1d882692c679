//! Shared by the model's protocol tests.

use epimech_model::mesh::{hex_disc, Triangulation};
use epimech_model::{Params, Tissue};

/// A regular disc of `rings` rings of unit cells, its hull trimmed as the CLI's is.
pub fn disc(rings: usize, params: Params) -> Tissue {
    let centres = hex_disc(rings, 1.0, 0.0, 1).unwrap();
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    Tissue::new(params, centres, tri).unwrap()
}
