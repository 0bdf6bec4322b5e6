use tactile_signal::{Axis, ChannelKind, MAX_CHANNELS, Schema, SchemaError, Side, split_qualified};

#[test]
fn the_paper_default_has_nine_channels_in_pvf_xyz_order() {
    let s = Schema::paper_default(Side::Operator);
    let names: Vec<&str> = s.names().collect();
    assert_eq!(
        names,
        [
            "p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "f_x", "f_y", "f_z"
        ]
    );
    assert_eq!(s.channels[7].kind, ChannelKind::Force);
    assert_eq!(s.channels[7].axis, Axis::Y);
    assert_eq!(s.qualified_name(8).as_deref(), Some("operator.f_z"));
    assert_eq!(s.index_of_qualified("operator.v_y").unwrap(), 4);
    assert!(matches!(
        s.index_of_qualified("robot.v_y"),
        Err(SchemaError::WrongSide { .. })
    ));
    s.validate().unwrap();
}

#[test]
fn one_and_six_dof_devices_are_expressible() {
    let one = Schema::one_dof(Side::Robot);
    assert_eq!(one.names().collect::<Vec<_>>(), ["p_x", "v_x", "f_x"]);
    one.validate().unwrap();
    let six = Schema::six_dof(Side::Operator);
    assert_eq!(six.len(), 15);
    assert!(six.len() <= MAX_CHANNELS);
    assert_eq!(six.channels[5].name, "p_yaw");
    assert_eq!(six.channels[5].unit, "rad");
    six.validate().unwrap();
}

#[test]
fn a_schema_round_trips_through_toml() {
    for s in [
        Schema::paper_default(Side::Robot),
        Schema::one_dof(Side::Operator),
        Schema::six_dof(Side::Robot),
    ] {
        let text = s.to_toml_string();
        assert_eq!(Schema::from_toml_str(&text).unwrap(), s);
    }
}

const ONE: &str = r#"
side = "operator"
[[channels]]
name = "p_x"
kind = "position"
axis = "x"
unit = "m"
limit = 1.0
"#;

#[test]
fn a_hand_written_toml_schema_loads() {
    let s = Schema::from_toml_str(ONE).unwrap();
    assert_eq!(s.side, Side::Operator);
    assert_eq!(s.channels[0].limit, 1.0);
}

fn error_text(toml: &str) -> String {
    Schema::from_toml_str(toml).unwrap_err().to_string()
}

#[test]
fn toml_errors_name_the_offending_field() {
    assert!(error_text(&ONE.replace("kind = \"position\"", "kind = \"torque\"")).contains("kind"));
    assert!(error_text(&ONE.replace("unit = \"m\"\n", "")).contains("unit"));
    assert!(error_text(&ONE.replace("limit = 1.0", "limit = 1.0\ncolour = 3")).contains("colour"));
    assert!(error_text(&ONE.replace("limit = 1.0", "limit = -1.0")).contains("channels[0].limit"));
    assert!(error_text(&ONE.replace("unit = \"m\"", "unit = \" \"")).contains("channels[0].unit"));
    assert!(error_text(&ONE.replace("\"p_x\"", "\"p.x\"")).contains("channels[0].name"));
    let dup = format!("{ONE}{}", &ONE[ONE.find("[[channels]]").unwrap()..]);
    assert!(error_text(&dup).contains("channels[1].name"));
    assert!(error_text("side = \"robot\"\nchannels = []").contains("channels"));
    let mut many = Schema::paper_default(Side::Robot);
    many.channels
        .extend(Schema::paper_default(Side::Robot).channels);
    assert!(matches!(
        many.validate(),
        Err(SchemaError::TooManyChannels { count: 18, .. })
    ));
}

#[test]
fn a_missing_schema_file_names_the_path() {
    let err = Schema::from_toml_path("/nonexistent/schema.toml").unwrap_err();
    assert!(err.to_string().contains("/nonexistent/schema.toml"));
}

#[test]
fn qualified_names_split_into_side_and_channel() {
    assert_eq!(split_qualified("robot.f_z").unwrap(), (Side::Robot, "f_z"));
    assert!(split_qualified("f_z").is_err());
    assert!(split_qualified("human.f_z").is_err());
    assert!(split_qualified("robot.").is_err());
}

#[test]
fn the_shipped_schema_files_equal_the_constructors() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas");
    assert_eq!(
        Schema::from_toml_path(dir.join("paper-operator.toml")).unwrap(),
        Schema::paper_default(Side::Operator)
    );
    assert_eq!(
        Schema::from_toml_path(dir.join("one-dof-robot.toml")).unwrap(),
        Schema::one_dof(Side::Robot)
    );
}
