//! The commented TOML form of a configuration. Values are rendered from the struct, so
//! they cannot drift from [`Config::default`]; a test checks that every key has a
//! comment here.

use super::Config;
use std::fmt::Write;

/// Comment of each section, in file order.
pub(crate) const SECTION_DOCS: &[(&str, &str)] = &[
    ("tissue", "Initial geometry. Lengths are in the unit of cell_size (1.0 = one cell)."),
    (
        "material",
        "Constitutive parameters, paper Table 1.\nD: cell-centre (nodal) network; V: vertex network.",
    ),
    ("wound", "Laser ablation at t_ab: cells whose centres lie inside the circle are removed."),
    ("boundary", "Condition on the outer edge of the tissue (the paper states none)."),
    (
        "remodel",
        "Topology changes (GDT flips, Eq 3 intercalation): δ and the readings the paper\n\
         leaves open.",
    ),
    (
        "purse_string",
        "The actomyosin cable on the wound edge, from t_c: its contractility and how it is\n\
         reached and lost.",
    ),
    ("protocol", "Time stepping: preconditioning, ablation at t_ab, recoil until t_c, closure."),
    ("solver", "Newton–Raphson controls of every time step."),
    ("output", "What the run writes besides its log."),
    ("effects", "Candidate extensions beyond the paper's model; the defaults switch all off."),
];

/// Meaning and unit of every key, in file order.
pub(crate) const KEY_DOCS: &[(&str, &str)] = &[
    (
        "tissue.shape",
        "\"disc\" (hexagonal rings around a centre cell at the origin), \"round\" (the cells\n\
         of the same lattice within the circle of that disc's area: the far field's rim is\n\
         a circle, docs/MODEL.md §2b) or \"rectangle\" (nx × ny cells, centred on the origin).",
    ),
    (
        "tissue.rings",
        "Disc: rings of cells around the centre cell, 1 + 3r(r+1) cells (10 → 331), ≥ 2;\n\
         round: as many cells' area, in a circle (10 → 337 cells within radius 9.55).",
    ),
    (
        "tissue.nx",
        "Rectangle: cells per row (spacing cell_size), ≥ 2.",
    ),
    (
        "tissue.ny",
        "Rectangle: rows of cells (spacing cell_size·√3/2, alternate rows offset), ≥ 2.",
    ),
    (
        "tissue.cell_size",
        "Centre-to-centre spacing of the initial lattice [length], 0.01 ≤ cell_size ≤ 1000\n\
         (results are independent of the unit there; below, Newton stalls on round-off).\n\
         Give lengths in cell sizes: 1.",
    ),
    (
        "tissue.jitter",
        "Random displacement of each centre [fraction of cell_size], in [0, 0.5): a\n\
         disordered tissue (docs/MODEL.md §8).",
    ),
    ("tissue.seed", "Seed of the jitter random-number generator."),
    (
        "tissue.centres_file",
        "CSV of cell centres, columns x,y [length]; overrides shape. \"\" = none.\n\
         A relative path is relative to the file that names it.",
    ),
    (
        "tissue.boundary_arc_vertices",
        "α of Appendix A: secondary vertices per unit arc length of a curved boundary cell\n\
         [1/length], ≥ 0.",
    ),
    (
        "tissue.max_cells",
        "Refuse a tissue with more cells or boundary vertices than this, ≥ 1 (a guard against\n\
         a typo costing hours and gigabytes; ~32 kB of memory per cell). Raise it, or pass\n\
         --allow-large, to run a larger tissue; 2·10⁶ nodes or the machine's memory is the\n\
         hard limit.",
    ),
    (
        "material.k_d",
        "Stiffness k_D of the cell-centre bars [force·length], > 0.",
    ),
    (
        "material.k_v",
        "Stiffness k_V of the vertex bars [force·length], > 0.",
    ),
    (
        "material.gamma_d",
        "Remodelling rate γ_D of the cell-centre rest lengths [1/s], ≥ 0.",
    ),
    (
        "material.gamma_v",
        "Remodelling rate γ_V of the vertex rest lengths [1/s], ≥ 0.",
    ),
    (
        "material.eps_d",
        "Contractility ε_D: target strain of the cell-centre bars [-], > −1.",
    ),
    (
        "material.eps_v",
        "Contractility ε_V: target strain of the vertex bars [-], > −1.",
    ),
    (
        "material.lambda_a",
        "Area penalty λ_A (not in Table 1; large enough that cell areas stay within ~10 %\n\
         of their target) [energy / area²], > 0.",
    ),
    (
        "material.bar_energy",
        "Reading of Eq (7) (docs/MODEL.md §2): \"per_length\" (default), W = ½ k (L/ℓ₀) ε²,\n\
         a bar's tension depends on its strain alone, so a cell side cut into n bars is one\n\
         side (ℓ₀: the lattice's homeostatic rest lengths, s/(1+ε_D) and s/(√3(1+ε_V)));\n\
         \"per_bar\": W = ½ k ε² per bar as written, a shorter bar pulls harder.",
    ),
    (
        "material.step_force",
        "What a step's equilibrium equation is made of (docs/MODEL.md §2c): \"tension\"\n\
         (default), the bar tension ∂W/∂l at the backward-Euler rest length L_{n+1}(l), as\n\
         the paper inserts L_{n+1} into Eq (5); \"updated_energy\": the derivative of\n\
         W(l, L_{n+1}(l)), which adds a term of order γΔt (sessions 1–3).",
    ),
    (
        "material.free_side",
        "What a free cell side is in Eqs (7) and (8) (docs/MODEL.md §2d, session 11).\n\
         \"curves\" (default): the parabolas through consecutive vertices of the side carry\n\
         both its bars' lengths and its cell's area (fourth order in the bar, so answers\n\
         converge in tissue.boundary_arc_vertices). \"chords\": its bars are chords and its\n\
         cell a polygon (the paper as written; second order, answers move with α).",
    ),
    (
        "wound.centre",
        "Centre [x, y] of the ablated circle [length].",
    ),
    (
        "wound.radius",
        "Radius of the ablated circle [length], > 0, strictly inside the tissue;\n\
         1.5 removes the centre cell and its first ring (7 cells).",
    ),
    (
        "wound.edge_cytoplasm",
        "The state of the wound-edge cells' nodal bars (their cytoplasm) at the cut:\n\
         \"homeostatic\" (default), they keep ε = ε_D; \"stress_free\", every nodal bar with\n\
         an end in a wound-edge cell is set to L = l (ε = 0 in Eq (7)) before the\n\
         instantaneous response, and Eq (10) brings it back towards ε_D at γ_D: the\n\
         cytoplasm's homeostatic pull is taken off the wound edge at the cut;\n\
         \"relaxed_contractility\", from the cut on, the nodal bars from a wound-edge cell to\n\
         a cell off the edge have ε_c = 0 in Eq (10) (the chords between edge cells keep\n\
         ε_D), so Eq (10) relaxes their pull away and it stays off for the whole run\n\
         (docs/MODEL.md §7).",
    ),
    (
        "boundary.outer",
        "\"far_field\" (default): clamped until ablation, then one viscoelastic support per\n\
         outer node for the tissue beyond the patch, loaded with the clamp's reaction, so\n\
         that the answers do not depend on the patch size (docs/MODEL.md §2b);\n\
         \"clamped\": outer boundary vertices and outermost cell centres held fixed (the\n\
         recoil then grows with the patch); \"free\": only the rigid-body modes are removed.",
    ),
    (
        "boundary.far_field_load",
        "The far field's load on the rim at ablation (docs/MODEL.md §2b). \"reaction\"\n\
         (default): each node keeps the clamp's reaction, so attaching the far field moves\n\
         nothing. \"traction\": the exterior's uniform traction σ₀ n Δs, σ₀ from the rim's\n\
         virial; the node-to-node rest of the clamp's reaction is released with the cut.",
    ),
    (
        "boundary.far_field_rim",
        "What the far field's rim boundary vertices are after ablation (docs/MODEL.md §2b).\n\
         \"ghost\" (default since session 18): each moves with the band of triangles\n\
         between the rim cell centres and ghost exterior centres that the far field's\n\
         u ∝ 1/r carries with the rim, so a small patch opens as a large one does.\n\
         \"follow\": each follows three rim cell centres with the barycentric weights it\n\
         had at ablation, as the vertices it shares with cells beyond the patch would\n\
         (Eq 2; the default up to session 17).\n\
         \"free\": independent unknowns held by their own supports (up to session 6; their\n\
         spokes and free sides can collapse on large wounds).",
    ),
    (
        "boundary.far_field_moduli",
        "Where the far field's shear moduli are measured on the intact patch (docs/MODEL.md\n\
         §2b). \"bulk\" (default): the elements that reach no boundary vertex and no cell of\n\
         the outer loop, each over the area it stands for, as the tissue beyond the patch\n\
         is bulk. \"patch\": every element over the whole patch (up to session 10; the\n\
         rim's arcs and spokes make the exterior about 6 % too stiff at 10 rings).",
    ),
    (
        "remodel.delta",
        "Intercalation tolerance δ of Eq (3) [-], ≥ 0. (Was material.delta, still read.)",
    ),
    (
        "remodel.area_target",
        "\"pressure\" (default): a cell whose polygon a flip or intercalation redraws gets the\n\
         reference area that keeps its area pressure λ_A (A − A₀)/A₀² (fewer numerical stops,\n\
         docs/ROBUSTNESS.md); \"keep\": A₀ unchanged (docs/MODEL.md §6).",
    ),
    (
        "remodel.intercalation_vertex",
        "Where Eq (3) puts the new primary vertex when a wound-edge cell leaves the ring:\n\
         \"side_midpoint\" (default), halfway along the leaving cell's free side, so that\n\
         the edge does not jump outwards; \"reflection\": the new triangle's barycentre\n\
         reflected across the new boundary edge, as Appendix A places every primary\n\
         (docs/MODEL.md §5).",
    ),
    (
        "remodel.short_ring_edge",
        "A cell-centre edge of the wound (or a free outer edge) shorter than this fraction of\n\
         its two cells' smaller size √A makes the one with the smaller l/P leave the edge by\n\
         Eq (3), whatever its l/P, as a vanishing boundary edge cannot be flipped; in [0, 1),\n\
         default 0.3; 0 = off, the paper as written (docs/MODEL.md §5a).",
    ),
    (
        "remodel.joined_sides",
        "The free sides of the two cells that an Eq (3) intercalation joins at its new\n\
         primary: \"redressed\" (default), placed anew on the arc that keeps each cell's\n\
         area, their bars at the line's mean strain, so that the event converges in α;\n\
         \"kept\", their secondary vertices stay and the bars to the new primary are mapped\n\
         by the EPM (sessions 1–8; docs/MODEL.md §2d).",
    ),
    (
        "remodel.three_cell_ring",
        "A wound ring of three cells, which Eq (3) cannot shorten: \"kept\" (default), it\n\
         stays open with Eq (3) off on it, and the wound closes by its area alone\n\
         (protocol.closure_fraction); \"filled\", its hole is filled with the three cells'\n\
         triangle and counted closed, however large (sessions 1–14; docs/MODEL.md §5).",
    ),
    (
        "purse_string.eps_w",
        "Purse-string contractility ε_w^c of the wound-edge vertex bars after t_c [-], > −1.\n\
         (Was material.eps_w, still read.)",
    ),
    (
        "purse_string.ramp_time",
        "The contractility ramps linearly from eps_v to eps_w over this time after t_c\n\
         [s], ≥ 0; 0 = step. (Was effects.purse_ramp_time, still read.)",
    ),
    (
        "purse_string.relax_rate",
        "Rate at which ε_w relaxes back towards eps_v after t_c [1/s], ≥ 0; 0 = off.\n\
         (Was effects.purse_relax_rate, still read.)",
    ),
    (
        "purse_string.delay",
        "The purse string starts this long after t_c [s], ≥ 0; until then the wound edge is a\n\
         junction like any other (eps_v), and ramp_time and relax_rate count from t_c + delay;\n\
         0 = the paper's onset at t_c (our extension, docs/MODEL.md §2f).",
    ),
    (
        "purse_string.shrink_exponent",
        "The purse string's drive (its contractility above eps_v) scales as (R_ab/R)^β as the\n\
         wound's equivalent radius R shrinks from its value at ablation [-], in [−4, 4];\n\
         0 = off, the paper's law (our extension, docs/MODEL.md §2g).",
    ),
    (
        "purse_string.shrink_reference",
        "The area the shrink exponent's R_ab is read from: \"ablation\" (default), A(t_ab);\n\
         \"onset\", the wound's area at the purse string's onset t_c + delay, so that the drive\n\
         starts at eps_w and grows only as the wound shrinks from there. No effect at\n\
         shrink_exponent = 0 (our extension, docs/MODEL.md §2g).",
    ),
    (
        "purse_string.network",
        "Which bars of the wound front take eps_w after t_c: \"junctions\" (default), the\n\
         vertex bars along the wound-edge cells' free sides; \"junctions_and_cytoplasm\",\n\
         those and the nodal bars joining consecutive wound-edge cell centres (the paper's\n\
         \"edges at the wound front\" read for both networks; docs/MODEL.md §2e).",
    ),
    (
        "protocol.precondition_dt",
        "Time step of the pre-ablation relaxation [s], > 0.",
    ),
    (
        "protocol.precondition_max",
        "Longest pre-ablation relaxation [s], ≥ 0.",
    ),
    (
        "protocol.precondition_strain_tol",
        "Preconditioning ends when every bar strain is within this fraction of its\n\
         contractility [-], in (0, 1).",
    ),
    (
        "protocol.recoil_duration",
        "Recoil phase after ablation [s], ≥ 0; the purse string acts from its end, t_c.",
    ),
    ("protocol.recoil_dt", "Time step during recoil [s], > 0."),
    ("protocol.closure_dt", "Time step during closure [s], > 0."),
    (
        "protocol.t_end",
        "Simulated time after ablation [s], ≥ recoil_duration.",
    ),
    (
        "protocol.stall_window",
        "The run ends \"stalled open\" when A/A(t_ab) has moved by less than\n\
         stall_tolerance over the last stall_window seconds of closure with no topology\n\
         change: the purse string and the tissue are in equilibrium [s], ≥ 0 (0: run to t_end).",
    ),
    (
        "protocol.stall_tolerance",
        "See protocol.stall_window [-], in (0, 1).",
    ),
    (
        "protocol.normalisation",
        "The area the reported A(t) (wound_area_rel, the peak recoil) is divided by:\n\
         \"opened\" (default), A(t_ab), the hole after the instantaneous response to the cut;\n\
         \"ablated_cells\", the ablated cells' own area just before the cut (the hole as cut,\n\
         before that response). Closure, the stall and the rim watch always use A(t_ab), so\n\
         the run is the same under each (docs/MODEL.md §8).",
    ),
    (
        "protocol.closure_fraction",
        "The wound counts as closed when A < closure_fraction · A(t_ab) [-], in (0, 1).",
    ),
    (
        "protocol.max_dt_cuts",
        "Halvings of Δt allowed for one failed step before the run stops.",
    ),
    (
        "protocol.ablation_steps",
        "The instantaneous response to ablation: 1 solves it at once (Δt = 0); N > 1 \
         releases the ablated cells' forces in N equal parts, each solved at Δt = 0, so \
         that the tissue follows the equilibrium branch of the intact state \
         (docs/MODEL.md §7), in [1, 1000].",
    ),
    (
        "protocol.topology_rounds",
        "Topology changes within a closure step (docs/MODEL.md §9): N ≥ 1 (default 8) runs \
         up to N rounds of GDT flips and Eq (3), each followed by the tissue's \
         instantaneous (Δt = 0) response, so a change is felt at the time it happens; 0 \
         makes one round after the step, which the next step equilibrates (sessions 1–5), \
         in [0, 100].",
    ),
    (
        "solver.rel_tol",
        "Residual tolerance relative to the first residual of the step [-], in [0, 1).",
    ),
    (
        "solver.abs_tol",
        "Absolute residual tolerance [force], ≥ 0.",
    ),
    (
        "solver.increment_tol",
        "Increment tolerance [fraction of cell_size], ≥ 0.",
    ),
    (
        "solver.max_iterations",
        "Newton iterations per step before Δt is cut, ≥ 1.",
    ),
    (
        "solver.remeshes_along",
        "How many times an instantaneous (Δt = 0) response whose equilibrium turns a\n\
         cell-centre triangle inside out may stop short of that, let the graded-Delaunay\n\
         flips follow the motion there, and solve on (MODEL.md §4); 0: such a response\n\
         stops the run, ≤ 64.",
    ),
    (
        "solver.final_attempt_iterations",
        "Newton iterations of an attempt with nothing to fall back on: a Δt = 0 solve (the\n\
         response to ablation, the re-equilibration after a topology change), which cannot\n\
         be cut, or a step already cut protocol.max_dt_cuts times (with max_dt_cuts = 0,\n\
         every step); ≥ 1, and never fewer than solver.max_iterations (MODEL.md §9).",
    ),
    (
        "solver.line_search_steps",
        "Backtracking steps of the line search (0 = full Newton steps).",
    ),
    (
        "solver.globalisation",
        "What an accepted Newton step must decrease: \"energy\" (Armijo on the incremental\n\
         potential W, tangent shifted until positive definite; default) or \"residual\"\n\
         (Armijo on ‖R‖, Cholesky or LU of the tangent as it is). docs/ROBUSTNESS.md.",
    ),
    (
        "solver.element_bound",
        "Energy globalisation: where the full step fails because a few elements leave their\n\
         quadratic models, damp those elements' unknowns and solve again instead of\n\
         shortening every step (docs/MODEL.md §10).",
    ),
    (
        "solver.shift_warm_start",
        "Energy globalisation: start the scan for a positive definite shifted tangent at a\n\
         quarter of the last iteration's shift instead of the smallest shift.",
    ),
    (
        "solver.shift_growth",
        "Factor between successive shifts of that scan, > 1.",
    ),
    (
        "solver.convexify",
        "Energy globalisation with the element bound: where the tangent is not positive\n\
         definite, solve with each element's Hessian made positive semidefinite (a closed\n\
         form for the area elements; the exact Hessian elsewhere, shifted where needed)\n\
         instead of shifting the whole tangent (docs/MODEL.md §10). Off by default; true\n\
         or false; true needs globalisation = \"energy\" and element_bound = true.",
    ),
    (
        "solver.ordering",
        "Order of the unknowns in the tangent's Cholesky factorisation: \"minimum-degree\"\n\
         (default) or \"nested-dissection\" (by the cells' positions, at each topology\n\
         change): less work from about 10⁴ cells (docs/PERFORMANCE.md); the answers agree\n\
         with the default's to round-off, not bit for bit.",
    ),
    (
        "solver.mixed_precision",
        "Factorise the tangent in single precision and refine each solution in double\n\
         precision to a double-precision solve's backward error (a double-precision\n\
         factorisation where that fails); faster on large tissues, off by default: the\n\
         answers agree with the default's to that tolerance, not bit for bit.",
    ),
    (
        "output.snapshot_every",
        "Write a snapshot every this many steps (0 = none).",
    ),
    (
        "output.checkpoint_every_s",
        "Write checkpoint.cbor after the first step that ends this many seconds of wall\n\
         time [s] after the last one, and on Ctrl-C, so that `epimech run --resume DIR`\n\
         goes on from there (0 = on Ctrl-C only; a killed run loses at most this much).\n\
         A run that ends removes it.",
    ),
    ("output.vtk", "Write the snapshots as VTK files."),
    ("output.pictures", "Draw the snapshots and the A(t) plot."),
    (
        "output.data_file",
        "Measured A(t) overlaid on the A(t) plot (CSV time_min, area_percent); \"\" = none.\n\
         Default \"embedded\": data/wing_disc_wound_area.csv, built into the program (write\n\
         ./embedded for a file of that name). A relative path is relative to the file that\n\
         names it. A missing file gives a warning, not a failure.",
    ),
    (
        "output.movie",
        "Write closure.gif: the run after ablation, cells coloured by junction tension.",
    ),
    ("output.movie_frames", "Frames of closure.gif, 2 to 1000."),
    (
        "output.movie_width",
        "Width of closure.gif [pixels], 64 to 4096.",
    ),
    (
        "output.movie_height",
        "Height of closure.gif [pixels], 64 to 4096.",
    ),
    (
        "effects.drag",
        "Viscous friction coefficient η of every cell centre with the surroundings\n\
         [force·time/length], ≥ 0; 0 = off.",
    ),
    (
        "effects.fluidisation",
        "Factor on γ near the wound [-], > 0; 1 = off.",
    ),
    (
        "effects.fluidisation_length",
        "Decay length of the fluidisation [cell sizes], > 0.",
    ),
    (
        "effects.area_rate",
        "Target-area change rate after ablation, A0(t) = A0·exp(area_rate·(t − t_ab))\n\
         [1/s]; 0 = off.",
    ),
];

/// The full default configuration as commented TOML.
pub fn default_toml() -> String {
    Config::default().to_commented_toml()
}

impl Config {
    /// This configuration as TOML with a comment (meaning, unit, range) on every key;
    /// parses back to `self`. Fit to save next to a run's output.
    pub fn to_commented_toml(&self) -> String {
        let root = toml::Value::try_from(self).expect("a configuration serialises");
        let mut out = String::from(
            "# epimech run configuration. Every key is optional: an absent key takes the\n\
             # value shown here (paper Table 1 and our numerical choices).\n",
        );
        for (section, doc) in SECTION_DOCS {
            out.push('\n');
            push_comment(&mut out, doc);
            let _ = writeln!(out, "[{section}]");
            let table = root.get(section).and_then(toml::Value::as_table);
            for (key, doc) in KEY_DOCS {
                let Some((s, field)) = key.split_once('.') else {
                    continue;
                };
                if s != *section {
                    continue;
                }
                push_comment(&mut out, doc);
                let value = table
                    .and_then(|t| t.get(field))
                    .expect("every documented key is a field");
                let _ = writeln!(out, "{field} = {}", render_value(value));
            }
        }
        out
    }
}

fn push_comment(out: &mut String, doc: &str) {
    for line in doc.lines() {
        let _ = writeln!(out, "# {}", line.trim());
    }
}

/// A float as TOML writes it (the model's, which its range checks print).
pub(crate) use crate::model::param_check::render_float;

pub(crate) fn render_value(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => render_float(*f),
        toml::Value::Array(items) => {
            let parts: Vec<String> = items.iter().map(render_value).collect();
            format!("[{}]", parts.join(", "))
        }
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_documented_once_and_exists() {
        let documented: Vec<String> = KEY_DOCS.iter().map(|(k, _)| (*k).to_owned()).collect();
        let mut sorted_doc = documented.clone();
        sorted_doc.sort();
        sorted_doc.dedup();
        assert_eq!(
            sorted_doc.len(),
            documented.len(),
            "a key is documented twice"
        );
        let mut keys = Config::keys();
        keys.sort();
        assert_eq!(sorted_doc, keys);
    }

    #[test]
    fn every_section_is_documented() {
        let mut sections: Vec<&str> = SECTION_DOCS.iter().map(|(s, _)| *s).collect();
        sections.sort();
        let keys = Config::keys();
        let mut from_keys: Vec<&str> = keys.iter().map(|k| k.split('.').next().unwrap()).collect();
        from_keys.dedup();
        assert_eq!(sections, from_keys);
        // Key docs grouped by section, so that the template keeps each section contiguous.
        let order: Vec<&str> = KEY_DOCS
            .iter()
            .map(|(k, _)| k.split('.').next().unwrap())
            .collect();
        let mut grouped = order.clone();
        grouped.dedup();
        let mut unique = grouped.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(grouped.len(), unique.len());
    }

    #[test]
    fn floats_render_as_toml() {
        assert_eq!(render_float(1e-8), "1e-8");
        assert_eq!(render_float(200.0), "200.0");
        assert_eq!(render_float(f64::NAN), "nan");
        for v in [1e-8, 0.1, 7200.0, -2.5e300] {
            let t: toml::Table = toml::from_str(&format!("v = {}", render_float(v))).unwrap();
            assert_eq!(t["v"].as_float(), Some(v));
        }
    }
}
