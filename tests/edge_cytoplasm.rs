//! The `wound.edge_cytoplasm` key (docs/MODEL.md §7): a value that is no reading is
//! refused naming the key and the value, and the default is the homeostatic edge.

use epimech::config::Config;
use epimech::model::protocol::EdgeCytoplasm;

#[test]
fn an_edge_cytoplasm_that_is_not_a_reading_is_refused() {
    for bad in ["relaxed", "free", ""] {
        let msg = Config::default()
            .with_values(&[("wound.edge_cytoplasm".into(), bad.into())])
            .expect_err("must be refused")
            .to_string();
        assert!(
            msg.contains("wound.edge_cytoplasm") && msg.contains(&format!("`{bad}`")),
            "`{msg}` should name the key and {bad:?}"
        );
        assert!(msg.contains("stress_free"), "the choices are listed: {msg}");
    }
    assert_eq!(
        Config::default().wound.edge_cytoplasm,
        EdgeCytoplasm::Homeostatic
    );
    let c = Config::default()
        .with_values(&[("wound.edge_cytoplasm".into(), "stress_free".into())])
        .unwrap();
    assert_eq!(c.wound.edge_cytoplasm, EdgeCytoplasm::StressFree);
}
