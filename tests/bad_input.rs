//! Bad specs are refused before any work, with an error naming the field.
use dlsm::{Limits, Simulation, Spec};

fn errors(text: &str) -> Vec<(String, String)> {
    let spec = match Spec::from_json(text) {
        Ok(s) => s,
        Err(e) => return e.errors.into_iter().map(|f| (f.field, f.message)).collect(),
    };
    match Simulation::new(&spec, &Limits::default(), 1) {
        Ok(_) => vec![],
        Err(e) => e.errors.into_iter().map(|f| (f.field, f.message)).collect(),
    }
}

fn assert_field(text: &str, field: &str) {
    let e = errors(text);
    assert!(
        e.iter().any(|(f, _)| f == field),
        "expected an error on {field} for {text}, got {e:?}"
    );
    for (_, m) in &e {
        assert!(!m.is_empty());
    }
}

const BEAM: &str = r#""scenario": {"kind": "three_point_bending"}"#;

#[test]
fn unknown_fields_are_refused_by_name() {
    assert_field(
        &format!(r#"{{{BEAM}, "particle_size": 5}}"#),
        "particle_size",
    );
    assert_field(
        r#"{"scenario": {"kind": "three_point_bending", "lenght_mm": 5}}"#,
        "scenario.lenght_mm",
    );
    assert_field(
        &format!(r#"{{{BEAM}, "law": {{"kind": "quasi_brittle", "zeta": 1}}}}"#),
        "law.zeta",
    );
}

#[test]
fn negative_or_zero_sizes_are_refused() {
    assert_field(
        &format!(r#"{{{BEAM}, "particle_size_mm": -5}}"#),
        "particle_size_mm",
    );
    assert_field(
        &format!(r#"{{{BEAM}, "particle_size_mm": 0}}"#),
        "particle_size_mm",
    );
    assert_field(
        r#"{"scenario": {"kind": "three_point_bending", "depth_mm": -100}}"#,
        "scenario.depth_mm",
    );
}

#[test]
fn a_poisson_ratio_that_makes_the_shear_spring_negative_is_refused() {
    let e = errors(&format!(
        r#"{{{BEAM}, "material": {{"grade": "C20", "nu": 0.4}}}}"#
    ));
    let m = &e
        .iter()
        .find(|(f, _)| f == "material.nu")
        .expect("material.nu error")
        .1;
    assert!(m.contains("0.3333"), "message names the limit: {m}");
    // 0.3 is fine in plane stress but not in plane strain (limit 1/4).
    assert!(errors(&format!(r#"{{{BEAM}, "material": {{"nu": 0.3}}, "particle_size_mm": 10, "stop": {{"max_steps": 1}}}}"#)).is_empty());
    assert_field(
        &format!(r#"{{{BEAM}, "material": {{"nu": 0.3}}, "plane": "strain"}}"#),
        "material.nu",
    );
}

#[test]
fn xi_at_or_below_the_bilinear_limit_is_refused() {
    assert_field(
        &format!(r#"{{{BEAM}, "law": {{"kind": "quasi_brittle", "xi": 0.375}}}}"#),
        "law.xi",
    );
    assert_field(
        &format!(r#"{{{BEAM}, "law": {{"kind": "quasi_brittle", "xi": 0.2}}}}"#),
        "law.xi",
    );
}

#[test]
fn a_lattice_over_the_memory_limit_is_refused_with_the_smallest_allowed_size() {
    let e = errors(&format!(r#"{{{BEAM}, "particle_size_mm": 0.01}}"#));
    let m = &e
        .iter()
        .find(|(f, _)| f == "particle_size_mm")
        .expect("size error")
        .1;
    assert!(m.contains("limit"), "{m}");
}

#[test]
fn a_notch_deeper_than_the_beam_is_refused() {
    assert_field(
        r#"{"scenario": {"kind": "three_point_bending", "notch_depth_mm": 120}}"#,
        "scenario.notch_depth_mm",
    );
}

#[test]
fn wrong_types_and_malformed_json_get_errors_not_panics() {
    for text in [
        "",
        "{",
        "[]",
        "null",
        r#"{"scenario": 5}"#,
        r#"{"scenario": {"kind": "bogus"}}"#,
        &format!(r#"{{{BEAM}, "particle_size_mm": "five"}}"#),
        &format!(r#"{{{BEAM}, "seed": -1}}"#),
        &format!(r#"{{{BEAM}, "seed": 1e400}}"#),
        &format!(r#"{{{BEAM}, "particle_size_mm": 1e400}}"#),
        &format!(r#"{{{BEAM}, "heterogeneity": {{"weibull_m": 0}}}}"#),
        &format!(r#"{{{BEAM}, "solver": {{"time_step_s": -1}}}}"#),
        &format!(r#"{{{BEAM}, "stop": {{"max_steps": 0}}}}"#),
        r#"{"scenario": {"kind": "lining_in_rock", "block_size_mm": 100}}"#,
        r#"{"scenario": {"kind": "uniaxial", "width_mm": 1e308, "height_mm": 1e308}}"#,
    ] {
        assert!(!errors(text).is_empty(), "accepted: {text}");
    }
}

#[test]
fn every_error_is_reported_at_once() {
    let e = errors(&format!(
        r#"{{{BEAM}, "particle_size_mm": -1, "law": {{"kind": "quasi_brittle", "xi": 0.1, "theta": -1}}}}"#
    ));
    let fields: Vec<&str> = e.iter().map(|(f, _)| f.as_str()).collect();
    for f in ["particle_size_mm", "law.xi", "law.theta"] {
        assert!(fields.contains(&f), "{f} missing in {fields:?}");
    }
}

#[test]
fn a_wrong_type_names_the_field_by_its_path() {
    assert_field(
        &format!(r#"{{{BEAM}, "loading": {{"max_speedup": "fast"}}}}"#),
        "loading.max_speedup",
    );
    assert_field(
        &format!(r#"{{{BEAM}, "heterogeneity": {{"weibull_m": [6]}}}}"#),
        "heterogeneity.weibull_m",
    );
    // Inside the tagged objects (scenario, law) serde buffers the fields, so the path stops at the
    // object; the message still says what was expected.
    assert_field(
        r#"{"scenario": {"kind": "three_point_bending", "depth_mm": "deep"}}"#,
        "scenario",
    );
}

#[test]
fn text_after_the_spec_is_refused() {
    assert_field(&format!(r#"{{{BEAM}}} {{"seed": 3}}"#), "spec");
    assert_field(&format!(r#"{{{BEAM}}}}}"#), "spec");
    // Whitespace after it is fine.
    assert!(errors(&format!("{{{BEAM}}}\n\n")).is_empty());
}

#[test]
fn vanishing_material_constants_are_refused_before_the_run() {
    for (field, value) in [
        ("E_GPa", "1e-320"),
        ("density_kg_m3", "1e-300"),
        ("tensile_strength_MPa", "1e-200"),
        ("fracture_energy_N_m", "5e-324"),
    ] {
        assert_field(
            &format!(r#"{{{BEAM}, "material": {{"grade": "C40", "{field}": {value}}}}}"#),
            &format!("material.{field}"),
        );
    }
}

#[test]
fn tiny_refused_numbers_are_shown_in_exponent_form() {
    let e = errors(&format!(
        r#"{{{BEAM}, "material": {{"grade": "C40", "E_GPa": 1e-320}}}}"#
    ));
    let (_, msg) = e
        .iter()
        .find(|(f, _)| f == "material.E_GPa")
        .expect("an error on material.E_GPa");
    assert!(msg.contains("got 1e-320"), "{msg}");
    assert!(msg.len() < 200, "{msg}");
}

#[test]
fn unknown_solver_models_and_support_angles_are_refused_by_name() {
    assert_field(
        &format!(r#"{{{BEAM}, "solver": {{"shear_force": "pair"}}}}"#),
        "solver.shear_force",
    );
    assert_field(
        &format!(r#"{{{BEAM}, "solver": {{"bond_kinematics": "exact"}}}}"#),
        "solver.bond_kinematics",
    );
    assert_field(
        r#"{"scenario": {"kind": "lining_test", "support_half_angle_deg": 120}, "particle_size_mm": 50}"#,
        "scenario.support_half_angle_deg",
    );
    assert_field(
        r#"{"scenario": {"kind": "uniaxial", "notch_depth_mm": 60}}"#,
        "scenario.notch_depth_mm",
    );
}

/// A fade band wider than the damage range, or a speed floor of zero (the run would stall), is
/// refused; a band reaching past 0 or 1 is cut to it.
#[test]
fn a_fade_band_wider_than_the_damage_range_or_a_zero_speed_floor_is_refused() {
    for (exit, width) in [(0.5, 1.2), (0.5, -0.1)] {
        assert_field(
            &format!(
                r#"{{{BEAM}, "solver": {{"cluster_exit_damage": {exit}, "cluster_fade_width": {width}}}}}"#
            ),
            "solver.cluster_fade_width",
        );
    }
    for speed in ["0", "1.5", "-1"] {
        assert_field(
            &format!(r#"{{{BEAM}, "loading": {{"min_speedup": {speed}}}}}"#),
            "loading.min_speedup",
        );
    }
    for exit in [0.01, 0.9, 1.0] {
        assert!(errors(&format!(
            r#"{{{BEAM}, "solver": {{"cluster_exit_damage": {exit}}}}}"#
        ))
        .is_empty());
    }
}

#[test]
fn an_unknown_kind_or_mode_names_the_field_that_holds_it() {
    assert_field(r#"{"scenario": {"kind": "bogus"}}"#, "scenario.kind");
    assert_field(
        &format!(r#"{{{BEAM}, "law": {{"kind": "plastic"}}}}"#),
        "law.kind",
    );
    assert_field(
        &format!(r#"{{{BEAM}, "loading": {{"control": "fast"}}}}"#),
        "loading.control",
    );
}

#[test]
fn a_friction_outside_zero_to_two_is_refused_naming_the_field() {
    for mu in ["-0.1", "2.5"] {
        assert_field(
            &format!(r#"{{{BEAM}, "law": {{"kind": "quasi_brittle", "friction": {mu}}}}}"#),
            "law.friction",
        );
    }
    assert_field(
        &format!(r#"{{{BEAM}, "law": {{"kind": "brittle", "friction": 3}}}}"#),
        "law.friction",
    );
}

#[test]
fn a_lining_in_rock_with_a_bad_lambda_or_a_block_without_a_lining_radius_of_rock_is_refused() {
    for lambda in ["0", "-1", "11"] {
        assert_field(
            &format!(r#"{{"scenario": {{"kind": "lining_in_rock", "lambda": {lambda}}}}}"#),
            "scenario.lambda",
        );
    }
    // The default lining's outer radius is 3 m: 12 m is the smallest block with 3 m of rock round it.
    assert_field(
        r#"{"scenario": {"kind": "lining_in_rock", "block_size_mm": 11000}}"#,
        "scenario.block_size_mm",
    );
    assert!(
        errors(r#"{"scenario": {"kind": "lining_in_rock", "block_size_mm": 12000}}"#).is_empty()
    );
}

#[test]
fn static_loading_of_the_uniform_in_situ_boundary_is_refused_naming_the_field() {
    assert_field(
        r#"{"scenario": {"kind": "lining_in_rock", "boundary": "uniform"}, "loading": {"control": "static"}}"#,
        "loading.control",
    );
}

#[test]
fn a_lattice_turned_outside_zero_to_sixty_degrees_or_under_a_beam_is_refused_naming_the_field() {
    for phi in ["-1", "60", "90"] {
        assert_field(
            &format!(
                r#"{{"scenario": {{"kind": "lining_in_rock"}}, "lattice": {{"orientation_deg": {phi}}}}}"#
            ),
            "lattice.orientation_deg",
        );
    }
    assert_field(
        &format!(r#"{{{BEAM}, "lattice": {{"orientation_deg": 15}}}}"#),
        "lattice.orientation_deg",
    );
    assert!(errors(r#"{"scenario": {"kind": "lining_in_rock"}, "particle_size_mm": 100, "lattice": {"orientation_deg": 30}}"#).is_empty());
}

#[test]
fn a_stop_past_failure_outside_a_lining_in_rock_or_a_bad_kinetic_share_is_refused_naming_the_field()
{
    assert_field(
        &format!(r#"{{{BEAM}, "stop": {{"past_failure_share": 0.1}}}}"#),
        "stop.past_failure_share",
    );
    for share in ["-0.1", "11"] {
        assert_field(
            &format!(
                r#"{{"scenario": {{"kind": "lining_in_rock"}}, "stop": {{"past_failure_share": {share}}}}}"#
            ),
            "stop.past_failure_share",
        );
    }
    for share in ["0", "0.6"] {
        assert_field(
            &format!(r#"{{{BEAM}, "loading": {{"max_kinetic_share": {share}}}}}"#),
            "loading.max_kinetic_share",
        );
    }
    assert!(errors(r#"{"scenario": {"kind": "lining_in_rock"}, "particle_size_mm": 100, "stop": {"past_failure_share": 0}, "loading": {"max_kinetic_share": 2e-4}}"#).is_empty());
}
