use proptest::prelude::*;
use tactile_signal::{
    Normalisation, Schema, Side, Split, SplitFractions, SupervisedData, Trace, WindowError,
    WindowSpec, windows,
};

/// Row i holds [i, 100 + i, 200 + i].
fn ramp(n: usize) -> Trace {
    let data = (0..n)
        .flat_map(|i| [i as f64, 100.0 + i as f64, 200.0 + i as f64])
        .collect();
    Trace::new(Schema::one_dof(Side::Operator), 1000.0, 0, data).unwrap()
}

#[test]
fn windows_take_w_past_rows_of_the_inputs_and_h_next_rows_of_all_channels() {
    let trace = ramp(20);
    let spec = WindowSpec {
        history: 3,
        horizon: 2,
        inputs: vec![2, 0],
        stride: 1,
    };
    let w = windows(&trace, 4..14, &spec, None).unwrap();
    assert_eq!(w.len(), 10 - 5 + 1);
    assert_eq!(w.input(0), &[204.0, 4.0, 205.0, 5.0, 206.0, 6.0]);
    assert_eq!(w.target(0), &[7.0, 107.0, 207.0, 8.0, 108.0, 208.0]);
    assert_eq!(w.target_rows[0], 7);
    // The last window's targets end at row 13, inside the range.
    assert_eq!(w.target(5), &[12.0, 112.0, 212.0, 13.0, 113.0, 213.0]);
    assert!(windows(&trace, 0..4, &spec, None).unwrap().is_empty());
}

#[test]
fn the_split_is_chronological_70_15_15() {
    let s = Split::chronological(1000, SplitFractions::default()).unwrap();
    assert_eq!(
        (s.train, s.validation, s.test),
        (0..700, 700..850, 850..1000)
    );
    let s = Split::chronological(25_000, SplitFractions::default()).unwrap();
    assert_eq!(s.train.len(), 17_500);
    assert_eq!(s.validation.len(), 3_750);
    assert_eq!(s.test.len(), 3_750);
    assert!(matches!(
        Split::chronological(
            10,
            SplitFractions {
                train: 0.9,
                validation: 0.2
            }
        ),
        Err(WindowError::BadFractions { .. })
    ));
}

#[test]
fn normalisation_uses_the_training_rows_only() {
    let trace = ramp(100);
    let data = SupervisedData::new(
        &trace,
        &WindowSpec::all_channels(3, 3, 2),
        SplitFractions::default(),
    )
    .unwrap();
    // Rows 0..70: mean 34.5, population std sqrt((70² − 1) / 12).
    let sd = ((70.0f64 * 70.0 - 1.0) / 12.0).sqrt();
    assert!((data.normalisation.mean[0] - 34.5).abs() < 1e-12);
    assert!((data.normalisation.std[1] - sd).abs() < 1e-12);
    // First test window: inputs rows 85..88, normalised with training stats.
    let first = data.test.input(0)[0];
    assert!((first - (85.0 - 34.5) / sd).abs() < 1e-12);
    assert_eq!(data.train.len(), 70 - 5 + 1);
    assert_eq!(data.validation.len(), 15 - 5 + 1);
    assert_eq!(data.test.len(), 15 - 5 + 1);

    let mut row = trace.row(42).to_vec();
    data.normalisation.apply(&mut row);
    data.normalisation.invert(&mut row);
    for (a, b) in row.iter().zip(trace.row(42)) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn a_constant_channel_normalises_with_unit_scale() {
    let data = (0..10).flat_map(|i| [i as f64, 5.0, 0.0]).collect();
    let trace = Trace::new(Schema::one_dof(Side::Robot), 1000.0, 0, data).unwrap();
    let n = Normalisation::fit(&trace, 0..10).unwrap();
    assert_eq!(n.std[1], 1.0);
    assert_eq!(n.mean[1], 5.0);
}

#[test]
fn bad_specs_are_refused() {
    let trace = ramp(20);
    let mut spec = WindowSpec::all_channels(3, 2, 2);
    spec.inputs = vec![0, 0];
    assert!(matches!(
        windows(&trace, 0..20, &spec, None),
        Err(WindowError::BadInput { channel: 0, .. })
    ));
    spec.inputs = vec![3];
    assert!(matches!(
        windows(&trace, 0..20, &spec, None),
        Err(WindowError::BadInput { channel: 3, .. })
    ));
    spec.inputs = vec![];
    assert_eq!(
        windows(&trace, 0..20, &spec, None),
        Err(WindowError::NoInputs)
    );
    let spec = WindowSpec::all_channels(3, 0, 2);
    assert_eq!(
        windows(&trace, 0..20, &spec, None),
        Err(WindowError::ZeroSize)
    );
    let spec = WindowSpec::all_channels(3, 2, 2);
    assert!(matches!(
        windows(&trace, 0..21, &spec, None),
        Err(WindowError::RangeOutOfBounds { .. })
    ));
}

proptest! {
    #[test]
    fn every_window_lies_inside_its_range(
        n in 1usize..80, start in 0usize..40, len in 0usize..60,
        history in 1usize..6, horizon in 1usize..6, stride in 1usize..4,
    ) {
        let trace = ramp(n);
        let start = start.min(n);
        let end = (start + len).min(n);
        let spec = WindowSpec { history, horizon, inputs: vec![1], stride };
        let w = windows(&trace, start..end, &spec, None).unwrap();
        let span = history + horizon;
        let expected = if end - start >= span { (end - start - span) / stride + 1 } else { 0 };
        prop_assert_eq!(w.len(), expected);
        for k in 0..w.len() {
            let first_input = w.input(k)[0] - 100.0;
            prop_assert!(first_input as usize >= start);
            let last_target = w.target(k)[w.target_width() - 3];
            prop_assert!((last_target as usize) < end);
            prop_assert_eq!(w.target_rows[k] as f64, w.target(k)[0]);
        }
    }
}
