use tactile_signal::{Schema, Side, Trace, TraceError, TracePair};

fn ramp(side: Side, n: usize) -> Trace {
    let schema = Schema::one_dof(side);
    let data = (0..n * 3).map(|v| v as f64).collect();
    Trace::new(schema, 1000.0, 5_000_000, data).unwrap()
}

#[test]
fn rows_columns_and_times_index_the_row_major_data() {
    let t = ramp(Side::Operator, 4);
    assert_eq!(t.len(), 4);
    assert_eq!(t.channels(), 3);
    assert_eq!(t.row(2), &[6.0, 7.0, 8.0]);
    assert_eq!(t.column(1), vec![1.0, 4.0, 7.0, 10.0]);
    assert_eq!(t.column_by_name("f_x").unwrap(), vec![2.0, 5.0, 8.0, 11.0]);
    assert_eq!(t.time_ns(3), 8_000_000);
    assert_eq!(t.get_row(4), None);
    let s = t.slice(1..3).unwrap();
    assert_eq!(s.len(), 2);
    assert_eq!(s.t0_ns, 6_000_000);
    assert_eq!(s.row(0), t.row(1));
    assert!(matches!(
        t.slice(2..5),
        Err(TraceError::RowsOutOfRange { .. })
    ));
}

#[test]
fn ragged_data_and_bad_rates_are_refused() {
    let schema = Schema::one_dof(Side::Operator);
    assert!(matches!(
        Trace::new(schema.clone(), 1000.0, 0, vec![0.0; 4]),
        Err(TraceError::RaggedData {
            len: 4,
            channels: 3
        })
    ));
    assert!(matches!(
        Trace::new(schema, 0.0, 0, vec![]),
        Err(TraceError::BadRate { .. })
    ));
}

#[test]
fn a_pair_requires_matching_sides_rates_and_lengths() {
    TracePair::new(ramp(Side::Operator, 3), ramp(Side::Robot, 3)).unwrap();
    assert!(matches!(
        TracePair::new(ramp(Side::Robot, 3), ramp(Side::Robot, 3)),
        Err(TraceError::WrongSide { .. })
    ));
    assert!(matches!(
        TracePair::new(ramp(Side::Operator, 3), ramp(Side::Robot, 4)),
        Err(TraceError::PairLengthMismatch { .. })
    ));
}

#[test]
fn a_view_takes_the_named_columns_in_the_schema_order() {
    let nine = Schema::paper_default(Side::Robot);
    let t = Trace::new(nine, 2000.0, 7, (0..36).map(f64::from).collect()).unwrap();
    let one = Schema::one_dof(Side::Robot);
    let v = t.view(&one).expect("p_x v_x f_x are among the nine");
    assert_eq!(v.schema, one);
    assert_eq!((v.len(), v.rate_hz, v.t0_ns), (4, t.rate_hz, t.t0_ns));
    for (i, name) in ["p_x", "v_x", "f_x"].into_iter().enumerate() {
        assert_eq!(v.column(i), t.column_by_name(name).expect("column"));
    }
    // The other side, or a channel the trace lacks, is refused by name.
    assert!(matches!(
        t.view(&Schema::one_dof(Side::Operator)),
        Err(TraceError::WrongSide { .. })
    ));
    let err = t.view(&Schema::six_dof(Side::Robot)).unwrap_err();
    assert!(err.to_string().contains("p_roll"), "{err}");
}
