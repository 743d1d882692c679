//! Run configuration: defaults, the commented template, parse and range errors,
//! key overrides and sweeps.

use epimech::config::{
    default_toml, BoundaryConfig, Config, ConfigError, EffectsConfig, FarFieldLoad,
    FarFieldModuliFrom, FarFieldRim, MaterialConfig, OuterBoundary, OutputConfig, ProtocolConfig,
    SolverConfig, SweepSpec, TissueConfig, TissueShape, WoundConfig,
};
use std::collections::BTreeSet;

/// Written out field by field, without `..Default::default()`, so that adding a field to
/// the configuration does not compile until this test states its value.
fn table1() -> Config {
    Config {
        tissue: TissueConfig {
            shape: TissueShape::Disc,
            rings: 10,
            nx: 20,
            ny: 18,
            cell_size: 1.0,
            jitter: 0.0,
            seed: 1,
            centres_file: None,
            boundary_arc_vertices: 1.0,
            max_cells: 60_000,
        },
        material: MaterialConfig {
            k_d: 0.2,
            k_v: 2.0,
            gamma_d: 0.001,
            gamma_v: 0.004,
            eps_d: 0.85,
            eps_v: 1.0,
            lambda_a: 200.0,
            bar_energy: epimech::model::BarEnergy::PerLength,
            step_force: epimech::model::StepForce::Tension,
            free_side: epimech::model::FreeSide::Curves,
        },
        wound: WoundConfig {
            centre: [0.0, 0.0],
            radius: 1.5,
            edge_cytoplasm: epimech::model::protocol::EdgeCytoplasm::Homeostatic,
        },
        boundary: BoundaryConfig {
            outer: OuterBoundary::FarField,
            far_field_load: FarFieldLoad::Reaction,
            far_field_rim: FarFieldRim::Ghost,
            far_field_moduli: FarFieldModuliFrom::Bulk,
        },
        protocol: ProtocolConfig {
            precondition_dt: 100.0,
            precondition_max: 20000.0,
            precondition_strain_tol: 0.01,
            recoil_duration: 240.0,
            recoil_dt: 5.0,
            closure_dt: 10.0,
            t_end: 7200.0,
            closure_fraction: 0.05,
            max_dt_cuts: 5,
            ablation_steps: 1,
            topology_rounds: 8,
            stall_window: 1800.0,
            stall_tolerance: 1e-3,
            normalisation: epimech::model::protocol::Normalisation::Opened,
        },
        solver: SolverConfig {
            rel_tol: 1e-8,
            abs_tol: 1e-10,
            increment_tol: 1e-10,
            max_iterations: 30,
            line_search_steps: 12,
            globalisation: epimech::newton::Globalisation::Energy,
            element_bound: true,
            shift_warm_start: true,
            shift_growth: 4.0,
            convexify: false,
            final_attempt_iterations: 100,
            remeshes_along: 8,
            ordering: epimech::model::protocol::TangentOrdering::MinimumDegree,
            mixed_precision: false,
        },
        output: OutputConfig {
            snapshot_every: 30,
            checkpoint_every_s: 300.0,
            vtk: true,
            pictures: true,
            data_file: Some(epimech::config::DEFAULT_DATA_FILE.to_owned()),
            movie: true,
            movie_frames: 40,
            movie_width: 480,
            movie_height: 480,
        },
        remodel: epimech::config::RemodelConfig {
            delta: 1.0,
            area_target: epimech::model::AreaTarget::Pressure,
            intercalation_vertex: epimech::model::IntercalationVertex::SideMidpoint,
            short_ring_edge: 0.3,
            joined_sides: epimech::model::JoinedSides::Redressed,
            three_cell_ring: epimech::model::ThreeCellRing::Kept,
        },
        purse_string: epimech::config::PurseStringConfig {
            eps_w: 2.1,
            ramp_time: 0.0,
            relax_rate: 0.0,
            delay: 0.0,
            shrink_exponent: 0.0,
            shrink_reference: epimech::model::ShrinkReference::Ablation,
            network: epimech::model::PurseNetwork::Junctions,
        },
        effects: EffectsConfig {
            drag: 0.0,
            fluidisation: 1.0,
            fluidisation_length: 2.0,
            area_rate: 0.0,
        },
    }
}

/// The dotted keys of a configuration, from its serialised form.
fn struct_keys(c: &Config) -> BTreeSet<String> {
    let v = toml::Value::try_from(c).unwrap();
    let mut keys = BTreeSet::new();
    for (section, table) in v.as_table().unwrap() {
        for field in table.as_table().unwrap().keys() {
            keys.insert(format!("{section}.{field}"));
        }
    }
    keys
}

fn invalid(e: &ConfigError) -> (&str, &str) {
    match e.root() {
        ConfigError::Invalid { key, value, .. } => (key.as_str(), value.as_str()),
        other => panic!("expected a range error, got {other:?}"),
    }
}

fn parse_error(toml: &str) -> String {
    match Config::from_toml_str(toml) {
        Err(e @ ConfigError::Parse { .. }) => e.to_string(),
        other => panic!("expected a parse error for {toml:?}, got {other:?}"),
    }
}

#[test]
fn default_is_table1_and_valid() {
    assert_eq!(Config::default(), table1());
    Config::default().validate().unwrap();
}

#[test]
fn default_toml_round_trips_and_covers_every_field() {
    let text = default_toml();
    assert_eq!(Config::from_toml_str(&text).unwrap(), Config::default());

    let mut seen = BTreeSet::new();
    let mut section = String::new();
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        if let Some(s) = line.strip_prefix('[') {
            section = s.trim_end_matches(']').to_owned();
        } else if let Some((field, _)) = line.split_once(" = ") {
            if !line.starts_with('#') {
                assert!(
                    i > 0 && lines[i - 1].starts_with("# "),
                    "key `{field}` has no comment above it"
                );
                assert!(seen.insert(format!("{section}.{field}")), "{field} twice");
            }
        }
    }
    assert_eq!(seen, struct_keys(&table1()));
}

#[test]
fn commented_toml_of_a_modified_config_round_trips() {
    let mut c = Config::default();
    c.tissue.shape = TissueShape::Rectangle;
    c.tissue.centres_file = Some("cells.csv".to_owned());
    c.output.data_file = None;
    c.boundary.outer = OuterBoundary::Free;
    c.wound.centre = [0.25, -0.5];
    c.effects.area_rate = -1e-5;
    assert_eq!(Config::from_toml_str(&c.to_commented_toml()).unwrap(), c);
    assert_eq!(
        Config::from_toml_str(&c.to_toml_string().unwrap()).unwrap(),
        c
    );
}

#[test]
fn partial_file_keeps_the_other_defaults() {
    let c = Config::from_toml_str("[material]\nk_v = 4\n[boundary]\nouter = \"free\"\n").unwrap();
    let mut expected = Config::default();
    expected.material.k_v = 4.0;
    expected.boundary.outer = OuterBoundary::Free;
    assert_eq!(c, expected);
    assert_eq!(Config::from_toml_str("").unwrap(), Config::default());
}

#[test]
fn empty_string_switches_the_data_file_off() {
    let c = Config::from_toml_str("[output]\ndata_file = \"\"\n").unwrap();
    assert_eq!(c.output.data_file, None);
}

#[test]
fn malformed_toml_is_a_parse_error_with_its_line() {
    let msg = parse_error("[material]\nk_v = = 2\n");
    assert!(msg.contains("line 2"), "{msg}");
}

#[test]
fn unknown_key_is_named() {
    let msg = parse_error("[material]\nkv = 2.0\n");
    assert!(msg.contains("kv"), "{msg}");
    let msg = parse_error("[materials]\nk_v = 2.0\n");
    assert!(msg.contains("materials"), "{msg}");
}

#[test]
fn wrong_type_is_a_parse_error() {
    let msg = parse_error("[material]\nk_v = \"two\"\n");
    assert!(msg.contains("k_v") && msg.contains("line 2"), "{msg}");
    parse_error("[tissue]\nrings = 10.5\n");
    parse_error("[tissue]\nshape = \"square\"\n");
}

#[test]
fn negative_stiffness_names_key_and_value() {
    let e = Config::from_toml_str("[material]\nk_d = -0.2\n").unwrap_err();
    assert_eq!(invalid(&e), ("material.k_d", "-0.2"));
    let msg = e.to_string();
    assert!(
        msg.contains("material.k_d") && msg.contains("-0.2"),
        "{msg}"
    );
}

#[test]
fn nan_is_rejected() {
    let e = Config::from_toml_str("[material]\ngamma_v = nan\n").unwrap_err();
    assert_eq!(invalid(&e), ("material.gamma_v", "nan"));
    assert!(e.to_string().contains("finite"), "{e}");
    let e = Config::from_toml_str("[wound]\ncentre = [0.0, inf]\n").unwrap_err();
    assert_eq!(invalid(&e).0, "wound.centre");
}

#[test]
fn negative_delta_is_rejected() {
    // Under the old spelling too: the error names the key where δ lives now.
    for section in ["remodel", "material"] {
        let e = Config::from_toml_str(&format!("[{section}]\ndelta = -0.1\n")).unwrap_err();
        assert_eq!(invalid(&e), ("remodel.delta", "-0.1"));
        Config::from_toml_str(&format!("[{section}]\ndelta = 0.0\n")).unwrap();
    }
}

#[test]
fn non_positive_time_steps_are_rejected() {
    for key in ["precondition_dt", "recoil_dt", "closure_dt"] {
        for v in ["-5.0", "0.0"] {
            let e = Config::from_toml_str(&format!("[protocol]\n{key} = {v}\n")).unwrap_err();
            assert_eq!(invalid(&e), (format!("protocol.{key}").as_str(), v));
        }
    }
}

#[test]
fn wound_reaching_the_tissue_edge_is_rejected() {
    let e = Config::from_toml_str("[wound]\nradius = 20.0\n").unwrap_err();
    assert_eq!(invalid(&e), ("wound.radius", "20.0"));
    let msg = e.to_string();
    assert!(
        msg.starts_with("wound.radius = 20.0 reaches the tissue edge (tissue radius 8.66"),
        "{msg}"
    );
    // Off-centre: 1.5 + 7.5 > 10·√3/2.
    let e = Config::from_toml_str("[wound]\ncentre = [7.5, 0.0]\n").unwrap_err();
    assert_eq!(invalid(&e).0, "wound.radius");
    let e = Config::from_toml_str("[wound]\ncentre = [0.0, 9.0]\n").unwrap_err();
    assert_eq!(invalid(&e).0, "wound.centre");
    // Rectangle 20 × 18: half-extents 9.5 × 7.36.
    let rect = "[tissue]\nshape = \"rectangle\"\n[wound]\nradius = 8.0\n";
    assert_eq!(
        invalid(&Config::from_toml_str(rect).unwrap_err()).0,
        "wound.radius"
    );
    let rect = "[tissue]\nshape = \"rectangle\"\n[wound]\nradius = 7.0\n";
    Config::from_toml_str(rect).unwrap();
    let e = Config::from_toml_str("[wound]\nradius = 0.0\n").unwrap_err();
    assert_eq!(invalid(&e).0, "wound.radius");
}

#[test]
fn other_ranges_are_enforced() {
    let cases = [
        ("[tissue]\nrings = 1\n", "tissue.rings"),
        ("[tissue]\njitter = 0.5\n", "tissue.jitter"),
        ("[tissue]\ncell_size = 0.0\n", "tissue.cell_size"),
        (
            "[tissue]\nboundary_arc_vertices = -1.0\n",
            "tissue.boundary_arc_vertices",
        ),
        ("[material]\neps_w = -1.0\n", "purse_string.eps_w"),
        ("[purse_string]\neps_w = -1.0\n", "purse_string.eps_w"),
        (
            "[purse_string]\nramp_time = -1.0\n",
            "purse_string.ramp_time",
        ),
        (
            "[effects]\npurse_relax_rate = -1.0\n",
            "purse_string.relax_rate",
        ),
        ("[purse_string]\ndelay = -30.0\n", "purse_string.delay"),
        ("[remodel]\ndelta = 1e60\n", "remodel.delta"),
        ("[material]\ngamma_d = -0.001\n", "material.gamma_d"),
        ("[material]\nlambda_a = 0.0\n", "material.lambda_a"),
        (
            "[protocol]\nclosure_fraction = 1.0\n",
            "protocol.closure_fraction",
        ),
        ("[protocol]\nt_end = 100.0\n", "protocol.t_end"),
        (
            "[protocol]\nprecondition_max = -1.0\n",
            "protocol.precondition_max",
        ),
        ("[solver]\nmax_iterations = 0\n", "solver.max_iterations"),
        ("[solver]\nrel_tol = 0.0\nabs_tol = 0.0\n", "solver.abs_tol"),
        ("[solver]\nshift_growth = 1.0\n", "solver.shift_growth"),
        (
            "[solver]\nfinal_attempt_iterations = 0\n",
            "solver.final_attempt_iterations",
        ),
        (
            "[remodel]\nshort_ring_edge = 1.0\n",
            "remodel.short_ring_edge",
        ),
        (
            "[remodel]\nshort_ring_edge = -0.1\n",
            "remodel.short_ring_edge",
        ),
        ("[effects]\nfluidisation = 0.0\n", "effects.fluidisation"),
        ("[effects]\ndrag = -1.0\n", "effects.drag"),
        ("[effects]\narea_rate = inf\n", "effects.area_rate"),
        ("[output]\ndata_file = \"  \"\n", "output.data_file"),
    ];
    for (toml, key) in cases {
        let e = Config::from_toml_str(toml).unwrap_err();
        assert_eq!(invalid(&e).0, key, "{toml}");
    }
    Config::from_toml_str("[effects]\narea_rate = -1e-4\n").unwrap();
}

#[test]
fn from_file_reads_and_names_the_file() {
    let dir = std::env::temp_dir().join(format!("epimech-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.toml");
    std::fs::write(&good, "[material]\neps_w = 3.0\n").unwrap();
    assert_eq!(Config::from_file(&good).unwrap().purse_string.eps_w, 3.0);
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[material]\nk_v = -1.0\n").unwrap();
    let e = Config::from_file(&bad).unwrap_err();
    assert!(e.to_string().contains("bad.toml"), "{e}");
    assert_eq!(invalid(&e).0, "material.k_v");
    let e = Config::from_file(dir.join("missing.toml")).unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }), "{e:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn with_value_sets_one_key() {
    let base = Config::default();
    let c = base
        .with_value("material.k_v", toml::Value::Float(4.0))
        .unwrap();
    assert_eq!(c.material.k_v, 4.0);
    assert_eq!(base.material.k_v, 2.0);
    let mut expected = base.clone();
    expected.material.k_v = 4.0;
    assert_eq!(c, expected);
    let c = base.with_value("boundary.outer", "free".into()).unwrap();
    assert_eq!(c.boundary.outer, OuterBoundary::Free);
    let c = base.with_value("tissue.rings", 6.into()).unwrap();
    assert_eq!(c.tissue.rings, 6);
    let c = base.with_assignment("wound.centre=[0.5, 0.0]").unwrap();
    assert_eq!(c.wound.centre, [0.5, 0.0]);
}

#[test]
fn with_value_rejects_unknown_keys_wrong_types_and_bad_values() {
    let base = Config::default();
    for key in ["material.kv", "materials.k_v", "k_v", "material.k_v.x", ""] {
        match base.with_value(key, 1.0.into()) {
            Err(ConfigError::UnknownKey { key: k, .. }) => assert_eq!(k, key),
            other => panic!("{key}: {other:?}"),
        }
    }
    let e = base.with_value("material.kv", 1.0.into()).unwrap_err();
    assert!(
        e.to_string().contains("k_v"),
        "the hint lists the real keys: {e}"
    );
    let e = base.with_value("material.k_v", "stiff".into()).unwrap_err();
    assert!(
        matches!(e, ConfigError::Override { ref key, .. } if key == "material.k_v"),
        "{e:?}"
    );
    let e = base.with_value("tissue.rings", 6.5.into()).unwrap_err();
    assert!(matches!(e, ConfigError::Override { .. }), "{e:?}");
    let e = base.with_value("material.k_d", (-1.0).into()).unwrap_err();
    assert_eq!(invalid(&e), ("material.k_d", "-1.0"));
}

const FIG11: &str = r#"
name = "fig11"
[base]
material.eps_w = 3.0
[[parameter]]
key = "material.k_d"
values = [0.1, 0.2, 0.4]
[[parameter]]
key = "material.k_v"
values = [1.0, 2, 4.0]
"#;

#[test]
fn sweep_is_the_cartesian_product_in_order() {
    let spec = SweepSpec::from_toml_str(FIG11).unwrap();
    assert_eq!(spec.name, "fig11");
    let runs = spec.runs().unwrap();
    assert_eq!(runs.len(), 9);
    let pairs: Vec<(f64, f64)> = runs
        .iter()
        .map(|(_, c)| (c.material.k_d, c.material.k_v))
        .collect();
    let mut expected = Vec::new();
    for kd in [0.1, 0.2, 0.4] {
        for kv in [1.0, 2.0, 4.0] {
            expected.push((kd, kv));
        }
    }
    assert_eq!(pairs, expected);
    for (assignments, c) in &runs {
        assert_eq!(c.purse_string.eps_w, 3.0, "the inline base applies");
        assert_eq!(c.material.gamma_d, 0.001, "the rest stays default");
        let keys: Vec<&str> = assignments.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["material.k_d", "material.k_v"]);
    }
    assert_eq!(runs[5].0[1].1, toml::Value::Float(4.0));
}

#[test]
fn sweep_of_one_parameter() {
    let spec = SweepSpec::from_toml_str(
        "name = \"bc\"\n[[parameter]]\nkey = \"boundary.outer\"\nvalues = [\"clamped\", \"free\"]\n",
    )
    .unwrap();
    let runs = spec.runs().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[1].1.boundary.outer, OuterBoundary::Free);
}

#[test]
fn joint_sweep_is_validated_on_the_final_combination() {
    // Setting the radius first, on the default 10 rings, would be fine; on 3 rings not.
    let spec = SweepSpec::from_toml_str(
        "name = \"j\"\n[base]\ntissue.rings = 3\n\
         [[parameter]]\nkey = \"wound.radius\"\nvalues = [2.0]\n\
         [[parameter]]\nkey = \"tissue.rings\"\nvalues = [4, 2]\n",
    )
    .unwrap();
    let e = spec.runs().unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("wound.radius = 2.0, tissue.rings = 2"),
        "{msg}"
    );
    assert_eq!(invalid(&e).0, "wound.radius");
}

#[test]
fn sweep_structure_errors() {
    let sweep = |params: &str| SweepSpec::from_toml_str(&format!("name = \"s\"\n{params}"));
    let p =
        |key: &str, values: &str| format!("[[parameter]]\nkey = \"{key}\"\nvalues = {values}\n");
    let e = sweep(&p("material.kv", "[1.0]")).unwrap_err();
    assert!(matches!(e, ConfigError::UnknownKey { .. }) && e.to_string().contains("material.kv"));
    let e = sweep(&p("material.k_v", "[]")).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let three = [
        p("material.k_v", "[1.0]"),
        p("material.k_d", "[1.0]"),
        p("material.delta", "[1.0]"),
    ];
    let e = sweep(&three.concat()).unwrap_err();
    assert!(e.to_string().contains("at most 2"), "{e}");
    assert!(sweep("").is_err(), "no parameter");
    let twice = [p("material.k_v", "[1.0]"), p("material.k_v", "[2.0]")];
    assert!(sweep(&twice.concat()).is_err());
    assert!(sweep(&p("material.k_v", "[1.0, 1.0]")).is_err());
    let both = format!(
        "base_file = \"b.toml\"\n{}[base]\nmaterial.k_v = 1.0\n",
        p("material.k_d", "[1.0]")
    );
    assert!(sweep(&both).is_err());
    let bad_base = format!("{}[base]\nmaterial.kv = 1.0\n", p("material.k_d", "[1.0]"));
    assert!(sweep(&bad_base).unwrap_err().to_string().contains("kv"));
    let e = sweep(&p("material.k_v", "[1.0, -1.0]"))
        .unwrap()
        .runs()
        .unwrap_err();
    assert!(
        e.to_string().contains("sweep run material.k_v = -1.0"),
        "{e}"
    );
}

#[test]
fn sweep_base_file_is_relative_to_the_sweep_file() {
    let dir = std::env::temp_dir().join(format!("epimech-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("base.toml"), "[material]\ndelta = 0.2\n").unwrap();
    let sweep = "name = \"d\"\nbase_file = \"base.toml\"\n\
                 [[parameter]]\nkey = \"material.eps_w\"\nvalues = [2.1, 3.0]\n";
    std::fs::write(dir.join("sweep.toml"), sweep).unwrap();
    let runs = SweepSpec::from_file(dir.join("sweep.toml"))
        .unwrap()
        .runs()
        .unwrap();
    assert!(runs.iter().all(|(_, c)| c.remodel.delta == 0.2));
    assert_eq!(runs[1].1.purse_string.eps_w, 3.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 22: δ moved to `[remodel]`, ε_w and the purse string's ramp and relaxation to
/// `[purse_string]`; the old spellings read as the same configuration everywhere.
#[test]
fn moved_keys_read_the_same_under_either_spelling() {
    let values = ["0.25", "3.5", "90.0", "0.002"];
    for ((old, new), v) in epimech::config::MOVED_KEYS.iter().zip(values) {
        let file = |key: &str| {
            let (section, field) = key.split_once('.').unwrap();
            Config::from_toml_str(&format!("[{section}]\n{field} = {v}\n")).unwrap()
        };
        let (by_old, by_new) = (file(old), file(new));
        assert_eq!(by_old, by_new, "{old} = {v}");
        assert_ne!(by_new, Config::default(), "{new} = {v} is not the default");
        let value: toml::Value = v.parse::<f64>().unwrap().into();
        let set_old = Config::default().with_value(old, value.clone()).unwrap();
        assert_eq!(set_old, by_new, "--set {old}");
        assert_eq!(Config::default().with_value(new, value).unwrap(), by_new);
        // Written back under the new spelling only.
        let text = by_old.to_toml_string().unwrap();
        let written: toml::Table = toml::from_str(&text).unwrap();
        let (section, field) = old.split_once('.').unwrap();
        let (new_section, new_field) = new.split_once('.').unwrap();
        assert!(written[section].get(field).is_none(), "{old} written");
        assert!(
            written[new_section].get(new_field).is_some(),
            "{new} not written"
        );
        assert_eq!(Config::from_toml_str(&text).unwrap(), by_new);
        // A sweep's inline base and its swept key, under the old spellings.
        let sweep = format!(
            "name = \"m\"\n[base.{section}]\n{field} = {v}\n\
             [[parameter]]\nkey = \"{old}\"\nvalues = [{v}]\n"
        );
        let runs = SweepSpec::from_toml_str(&sweep).unwrap().runs().unwrap();
        assert_eq!(runs[0].1, by_new, "sweep over {old}");
    }
}

#[test]
fn a_moved_key_given_under_both_spellings_is_refused() {
    let e = Config::from_toml_str("[material]\ndelta = 0.2\n[remodel]\ndelta = 0.3\n").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("material.delta") && msg.contains("remodel.delta"),
        "{msg}"
    );
    let twice = "name = \"t\"\n[[parameter]]\nkey = \"material.eps_w\"\nvalues = [2.0]\n\
                 [[parameter]]\nkey = \"purse_string.eps_w\"\nvalues = [3.0]\n";
    let e = SweepSpec::from_toml_str(twice).unwrap_err();
    assert!(e.to_string().contains("given twice"), "{e}");
    let both = [
        ("effects.purse_ramp_time".to_owned(), 60.0.into()),
        ("purse_string.ramp_time".to_owned(), 90.0.into()),
    ];
    let e = Config::default().with_values(&both).unwrap_err();
    assert!(matches!(e, ConfigError::MovedTwice { .. }), "{e:?}");
    // A misspelt key's hint lists the old spellings its section still reads.
    let e = Config::default()
        .with_value("material.epsw", 2.0.into())
        .unwrap_err();
    assert!(
        e.to_string().contains("eps_w (now purse_string.eps_w)"),
        "{e}"
    );
}
