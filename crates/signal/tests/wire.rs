use proptest::prelude::*;
use tactile_signal::{
    MAX_CHANNELS, MAX_SEQUENCE, PredictorId, RejectReason, SAMPLE_LAYOUT, SAMPLE_SIZE, Sample,
    SampleFlags, Schema, Side, WIRE_VERSION, WireError,
};

/// The ROS 1 definition's fields are the struct's, in order, and its
/// constants are the wire's flag bits and predictor codes: a ROS 1 decoder
/// (Foxglove's) given the definition reads the bytes as the gateway does.
#[test]
fn the_ros1_layout_describes_the_wire_bytes() {
    let mut fields = Vec::new();
    let mut constants = std::collections::BTreeMap::new();
    for line in SAMPLE_LAYOUT.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(' ').unwrap();
        match rest.split_once('=') {
            Some((name, value)) => {
                constants.insert(name.to_owned(), value.parse::<u32>().unwrap());
            }
            None => fields.push((ty.to_owned(), rest.trim().to_owned())),
        }
    }
    let size = |ty: &str| match ty {
        "uint8" => 1,
        "uint16" => 2,
        "uint32" => 4,
        "uint64" => 8,
        "float64[16]" => 8 * MAX_CHANNELS,
        other => panic!("unexpected type {other}"),
    };
    let mut offset = 0;
    let mut offsets = Vec::new();
    for (ty, name) in &fields {
        offsets.push((name.as_str(), offset));
        offset += size(ty);
    }
    assert_eq!(offset, SAMPLE_SIZE);
    assert_eq!(
        offsets,
        [
            ("version", 0),
            ("side", 2),
            ("predictor", 3),
            ("flags", 4),
            ("channel_count", 8),
            ("reserved", 12),
            ("sequence", 16),
            ("source_time_ns", 24),
            ("values", 32),
            ("variance", 160),
        ]
    );
    for p in PredictorId::ALL {
        let name = format!("PREDICTOR_{}", p.label().to_uppercase());
        assert_eq!(constants.get(&name), Some(&(p as u32)), "{name}");
    }
    let flags = [
        ("FLAG_REAL", SampleFlags::REAL),
        ("FLAG_PREDICTED", SampleFlags::PREDICTED),
        ("FLAG_HELD", SampleFlags::HELD),
        ("FLAG_DECAYED", SampleFlags::DECAYED),
        ("FLAG_LATE", SampleFlags::LATE),
    ];
    for (name, flag) in flags {
        assert_eq!(constants.get(name), Some(&flag.bits()), "{name}");
    }
    let all = flags.iter().fold(0, |acc, (_, f)| acc | f.bits());
    assert_eq!(all, SampleFlags::ALL.bits(), "every flag bit is named");
    for side in [Side::Operator, Side::Robot] {
        let name = format!("SIDE_{}", side.name().to_uppercase());
        assert_eq!(
            constants.get(&name),
            Some(&u32::from(side.as_u8())),
            "{name}"
        );
    }
}

#[test]
fn a_real_sample_encodes_to_the_documented_byte_layout() {
    let values: Vec<f64> = (0..9).map(|i| i as f64 * 0.5 - 1.0).collect();
    let mut s = Sample::real(
        Side::Robot,
        0x0102_0304_0506_0708,
        0x1122_3344_5566_7788,
        &values,
    )
    .unwrap();
    s.predictor = PredictorId::Lstm as u8;
    s.flags = (SampleFlags::PREDICTED | SampleFlags::DECAYED).bits();
    s.variance[8] = 2.5;
    let b = s.to_le_bytes();
    assert_eq!(b.len(), SAMPLE_SIZE);
    assert_eq!(&b[0..2], &[1, 0]);
    assert_eq!(b[2], 1);
    assert_eq!(b[3], 6);
    assert_eq!(&b[4..8], &[10, 0, 0, 0]);
    assert_eq!(&b[8..12], &[9, 0, 0, 0]);
    assert_eq!(&b[12..16], &[0, 0, 0, 0]);
    assert_eq!(&b[16..24], &[8, 7, 6, 5, 4, 3, 2, 1]);
    assert_eq!(
        &b[24..32],
        &[0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]
    );
    assert_eq!(&b[32..40], &(-1.0f64).to_le_bytes());
    assert_eq!(&b[32 + 8 * 8..32 + 8 * 9], &3.0f64.to_le_bytes());
    assert!(b[32 + 8 * 9..160].iter().all(|&x| x == 0));
    assert_eq!(&b[160 + 8 * 8..160 + 8 * 9], &2.5f64.to_le_bytes());
    assert_eq!(Sample::from_le_bytes(&b).unwrap(), s);
}

#[test]
fn in_memory_bytes_match_the_little_endian_encoding_on_this_host() {
    let mut s = Sample::real(Side::Operator, 7, 9, &[1.0, -2.0, 3.0]).unwrap();
    s.reserved = 0xdead_beef;
    // SAFETY: `Sample` is `repr(C)` and `Copy`, and has no padding (its
    // fields fill SAMPLE_SIZE exactly, asserted at compile time in the wire
    // module), so every one of its bytes is initialised and any byte array
    // is a valid `[u8; SAMPLE_SIZE]`.
    let raw: [u8; SAMPLE_SIZE] = unsafe { std::mem::transmute(s) };
    let le = s.to_le_bytes();
    if cfg!(target_endian = "little") {
        assert_eq!(raw, le);
    }
    assert_eq!(Sample::from_le_bytes(&le).unwrap(), s);
    s.clear_reserved();
    assert_eq!(&s.to_le_bytes()[12..16], &[0; 4]);
}

#[test]
fn a_sequence_above_the_maximum_is_refused() {
    let schema = Schema::paper_default(Side::Operator);
    let mut s = Sample::real(Side::Operator, MAX_SEQUENCE, 0, &[0.1; 9]).unwrap();
    assert_eq!(s.validate(&schema), Ok(()));
    for seq in [MAX_SEQUENCE + 1, u64::MAX] {
        s.sequence = seq;
        assert_eq!(
            s.validate(&schema).unwrap_err().reason,
            RejectReason::SequenceOutOfRange
        );
    }
}

#[test]
fn too_many_channels_is_refused() {
    let values = [0.0; MAX_CHANNELS + 1];
    assert_eq!(
        Sample::real(Side::Operator, 0, 0, &values),
        Err(WireError::TooManyChannels { count: 17 })
    );
    assert_eq!(
        Sample::from_le_bytes(&[0u8; 10]),
        Err(WireError::BadLength { len: 10 })
    );
    assert!(matches!(
        Sample::predicted(Side::Robot, 0, 0, PredictorId::Gp, &[1.0], &[]),
        Err(WireError::LengthMismatch { .. })
    ));
}

fn reason(s: &Sample, schema: &Schema) -> RejectReason {
    s.validate(schema).unwrap_err().reason
}

#[test]
fn validation_names_each_reason_with_a_stable_code() {
    let schema = Schema::paper_default(Side::Operator);
    let good = Sample::real(Side::Operator, 3, 0, &[0.1; 9]).unwrap();
    assert_eq!(good.validate(&schema), Ok(()));

    let mut s = good;
    s.version = 2;
    assert_eq!(reason(&s, &schema), RejectReason::BadVersion { found: 2 });
    let robot = Schema::paper_default(Side::Robot);
    assert_eq!(reason(&good, &robot), RejectReason::WrongSide { found: 0 });
    let short = Sample::real(Side::Operator, 3, 0, &[0.1; 8]).unwrap();
    assert_eq!(
        reason(&short, &schema),
        RejectReason::WrongChannelCount {
            found: 8,
            expected: 9
        }
    );
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut s = good;
        s.values[4] = bad;
        assert_eq!(reason(&s, &schema), RejectReason::NonFinite { channel: 4 });
    }
    let mut s = good;
    s.values[8] = -(schema.channels[8].limit * 1.01);
    assert_eq!(reason(&s, &schema), RejectReason::OutOfRange { channel: 8 });
    let mut s = good;
    s.variance[2] = -1e-9;
    assert_eq!(
        reason(&s, &schema),
        RejectReason::BadVariance { channel: 2 }
    );
    let mut s = good;
    s.flags = 64;
    assert_eq!(reason(&s, &schema), RejectReason::UnknownFlags { bits: 64 });
    let mut s = good;
    s.predictor = 99;
    assert_eq!(
        reason(&s, &schema),
        RejectReason::UnknownPredictor { id: 99 }
    );

    let codes: Vec<u8> = [
        RejectReason::BadVersion { found: 0 },
        RejectReason::WrongSide { found: 0 },
        RejectReason::WrongChannelCount {
            found: 0,
            expected: 0,
        },
        RejectReason::NonFinite { channel: 0 },
        RejectReason::OutOfRange { channel: 0 },
        RejectReason::BadVariance { channel: 0 },
        RejectReason::UnknownFlags { bits: 0 },
        RejectReason::UnknownPredictor { id: 0 },
        RejectReason::OutsideEnvelope { channel: 0 },
        RejectReason::SequenceOutOfRange,
    ]
    .iter()
    .map(|r| r.code())
    .collect();
    assert_eq!(codes, (1..=10).collect::<Vec<u8>>());
    assert_eq!(
        RejectReason::OutOfRange { channel: 1 }.label(),
        "out_of_range"
    );
}

#[test]
fn a_predicted_sample_carries_its_predictor_and_variance() {
    let s =
        Sample::predicted(Side::Robot, 5, 6, PredictorId::Gp, &[1.0, 2.0], &[0.1, 0.2]).unwrap();
    assert_eq!(s.version, WIRE_VERSION);
    assert_eq!(s.predictor_id(), Some(PredictorId::Gp));
    assert!(s.sample_flags().contains(SampleFlags::PREDICTED));
    assert!(!s.sample_flags().contains(SampleFlags::REAL));
    assert_eq!(s.variances(), &[0.1, 0.2]);
    assert_eq!(s.values(), &[1.0, 2.0]);
    assert_eq!(s.side(), Some(Side::Robot));
    for id in PredictorId::ALL {
        assert_eq!(PredictorId::from_u8(id as u8), Some(id));
    }
}

#[cfg(feature = "ipc")]
#[test]
fn the_ipc_type_name_is_stable_across_binaries() {
    use iceoryx2::prelude::ZeroCopySend;
    // SAFETY: type_name only returns a static string.
    assert_eq!(
        unsafe { Sample::type_name() },
        tactile_signal::SAMPLE_TYPE_NAME
    );
}

proptest! {
    #[test]
    fn any_sample_survives_the_byte_round_trip(
        side in 0u8..2, predictor in 0u8..8, flags in 0u32..32, seq in any::<u64>(), t in any::<u64>(),
        values in proptest::collection::vec(-1e6f64..1e6, 0..=MAX_CHANNELS),
    ) {
        let mut s = Sample::real(Side::from_u8(side).unwrap(), seq, t, &values).unwrap();
        s.predictor = predictor;
        s.flags = flags;
        for (i, v) in values.iter().enumerate() { s.variance[i] = v.abs(); }
        let back = Sample::from_le_bytes(&s.to_le_bytes()).unwrap();
        prop_assert_eq!(back, s);
    }
}
