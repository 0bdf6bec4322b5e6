use tactile_signal::{
    MAX_SEQUENCE, PredictorId, SAMPLE_SIZE, Sample, SampleFlags, Schema, Side, WireError,
};

/// Decodes `data` as a wire sample and validates it against every built-in
/// schema of both sides.
///
/// Asserts: bytes of any other length than [`SAMPLE_SIZE`] are refused with
/// `BadLength`; a decoded sample re-encodes to the same bytes; a sample that
/// validates has the schema's side and channel count, a sequence at most
/// [`MAX_SEQUENCE`], known flags and predictor, finite values within each
/// channel's limit and finite, non-negative variances.
pub fn wire(data: &[u8]) {
    let sample = match Sample::from_le_bytes(data) {
        Ok(sample) => sample,
        Err(WireError::BadLength { len }) => {
            assert_ne!(
                data.len(),
                SAMPLE_SIZE,
                "a {SAMPLE_SIZE}-byte sample refused"
            );
            assert_eq!(len, data.len());
            return;
        }
        Err(e) => panic!("decoding refused a {}-byte input: {e}", data.len()),
    };
    assert_eq!(data.len(), SAMPLE_SIZE);
    assert_eq!(
        &sample.to_le_bytes()[..],
        data,
        "re-encoding changed the bytes"
    );
    for side in [Side::Operator, Side::Robot] {
        for schema in [
            Schema::paper_default(side),
            Schema::one_dof(side),
            Schema::six_dof(side),
        ] {
            if sample.validate(&schema).is_ok() {
                assert_valid(&sample, &schema);
            }
        }
    }
}

fn assert_valid(sample: &Sample, schema: &Schema) {
    assert_eq!(sample.side(), Some(schema.side));
    assert_eq!(sample.values().len(), schema.len());
    assert!(sample.sequence <= MAX_SEQUENCE);
    assert!(SampleFlags::from_bits(sample.flags).is_some());
    assert!(PredictorId::from_u8(sample.predictor).is_some());
    for (value, channel) in sample.values().iter().zip(&schema.channels) {
        assert!(value.is_finite() && value.abs() <= channel.limit);
    }
    assert!(
        sample
            .variances()
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
    );
}
