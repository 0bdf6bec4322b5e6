use std::fmt;
use std::mem::{align_of, offset_of, size_of};

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::schema::{Schema, Side};

/// Capacity of [`Sample::values`] and [`Sample::variance`].
pub const MAX_CHANNELS: usize = 16;

/// The format version carried in [`Sample::version`].
pub const WIRE_VERSION: u16 = 1;

/// Size in bytes of a [`Sample`], in memory and in its little-endian encoding.
pub const SAMPLE_SIZE: usize = 288;

/// The iceoryx2 type name of [`Sample`] (must match across binaries).
pub const SAMPLE_TYPE_NAME: &str = "tactile.Sample.v1";

/// One sample of one side on the wire (iceoryx2 payload and MCAP message).
///
/// Layout (`repr(C)`, 288 bytes, alignment 8, little-endian on disk):
///
/// | offset | size | field            |
/// |-------:|-----:|------------------|
/// | 0      | 2    | `version`        |
/// | 2      | 1    | `side`           |
/// | 3      | 1    | `predictor`      |
/// | 4      | 4    | `flags`          |
/// | 8      | 4    | `channel_count`  |
/// | 12     | 4    | `reserved` (0)   |
/// | 16     | 8    | `sequence`       |
/// | 24     | 8    | `source_time_ns` |
/// | 32     | 128  | `values`         |
/// | 160    | 128  | `variance`       |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("tactile.Sample.v1"))]
pub struct Sample {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// [`Side`] as u8 (0 operator, 1 robot).
    pub side: u8,
    /// [`PredictorId`] as u8 (0 = none: a real sample).
    pub predictor: u8,
    /// [`SampleFlags`] bits.
    pub flags: u32,
    /// Number of meaningful entries in `values` and `variance`.
    pub channel_count: u32,
    /// Zero. An explicit field where `repr(C)` would leave padding, so that
    /// every byte of a sample is initialised (a payload shares memory with
    /// other processes, and reading padding is undefined behaviour).
    pub reserved: u32,
    /// Per-side sequence number, one per millisecond tick.
    pub sequence: u64,
    /// The producer's clock, in nanoseconds.
    pub source_time_ns: u64,
    /// Channel values in schema order; entries past `channel_count` are zero.
    pub values: [f64; MAX_CHANNELS],
    /// Predictive variance per channel (0 for real samples).
    pub variance: [f64; MAX_CHANNELS],
}

const _: () = {
    assert!(size_of::<Sample>() == SAMPLE_SIZE);
    assert!(align_of::<Sample>() == 8);
    assert!(offset_of!(Sample, version) == 0);
    assert!(offset_of!(Sample, side) == 2);
    assert!(offset_of!(Sample, predictor) == 3);
    assert!(offset_of!(Sample, flags) == 4);
    assert!(offset_of!(Sample, channel_count) == 8);
    assert!(offset_of!(Sample, reserved) == 12);
    assert!(offset_of!(Sample, sequence) == 16);
    assert!(offset_of!(Sample, source_time_ns) == 24);
    assert!(offset_of!(Sample, values) == 32);
    assert!(offset_of!(Sample, variance) == 32 + 8 * MAX_CHANNELS);
    // No padding: the fields fill the size exactly.
    assert!(2 + 1 + 1 + 4 + 4 + 4 + 8 + 8 + 16 * MAX_CHANNELS == SAMPLE_SIZE);
};

/// The highest sequence number a valid sample carries (2⁶² − 1: at one
/// sample per millisecond, over a hundred million years). Below it, every
/// sum the gateway forms of a sequence and a window fits a `u64`.
pub const MAX_SEQUENCE: u64 = (1 << 62) - 1;

/// The layout as a ROS 1 message definition (schema encoding `ros1msg`):
/// the schema record of sample topics whose channels have no names;
/// [`sample_schema`](crate::sample_schema) names them.
///
/// ROS 1 serialises these fields little-endian, packed in order, with no
/// length before a fixed-size array: exactly [`Sample::to_le_bytes`]. So the
/// recorded bytes are at once the gateway's own form, read back without a
/// conversion, and a message that Foxglove (and any ROS 1 tool) decodes with
/// this definition. The constants name the flag bits and predictor codes.
pub const SAMPLE_LAYOUT: &str = "\
# tactile.Sample.v1: repr(C), little-endian, 288 bytes, alignment 8.
uint8 SIDE_OPERATOR=0
uint8 SIDE_ROBOT=1
uint8 PREDICTOR_NONE=0
uint8 PREDICTOR_ZOH=1
uint8 PREDICTOR_LINEAR=2
uint8 PREDICTOR_GP=3
uint8 PREDICTOR_FC=4
uint8 PREDICTOR_RESNET=5
uint8 PREDICTOR_LSTM=6
uint8 PREDICTOR_HOLD=7
uint32 FLAG_REAL=1
uint32 FLAG_PREDICTED=2
uint32 FLAG_HELD=4
uint32 FLAG_DECAYED=8
uint32 FLAG_LATE=16
uint16 version          # offset 0 (= 1)
uint8 side              # offset 2
uint8 predictor         # offset 3
uint32 flags            # offset 4
uint32 channel_count    # offset 8 (<= 16)
uint32 reserved         # offset 12 (zero)
uint64 sequence         # offset 16
uint64 source_time_ns   # offset 24
float64[16] values      # offset 32 (first channel_count meaningful)
float64[16] variance    # offset 160 (first channel_count meaningful)
";

impl Default for Sample {
    fn default() -> Self {
        Sample {
            version: WIRE_VERSION,
            side: Side::Operator.as_u8(),
            predictor: PredictorId::None as u8,
            flags: 0,
            channel_count: 0,
            reserved: 0,
            sequence: 0,
            source_time_ns: 0,
            values: [0.0; MAX_CHANNELS],
            variance: [0.0; MAX_CHANNELS],
        }
    }
}

impl Sample {
    /// A real (measured) sample: flags `REAL`, predictor `None`, zero variance.
    pub fn real(
        side: Side,
        sequence: u64,
        source_time_ns: u64,
        values: &[f64],
    ) -> Result<Sample, WireError> {
        if values.len() > MAX_CHANNELS {
            return Err(WireError::TooManyChannels {
                count: values.len(),
            });
        }
        let mut sample = Sample {
            side: side.as_u8(),
            flags: SampleFlags::REAL.bits(),
            channel_count: values.len() as u32,
            sequence,
            source_time_ns,
            ..Sample::default()
        };
        sample.values[..values.len()].copy_from_slice(values);
        Ok(sample)
    }

    /// A substituted sample produced by `predictor`, with flags `PREDICTED`
    /// (add `HELD`/`DECAYED` via [`Sample::flags`] bits as needed).
    pub fn predicted(
        side: Side,
        sequence: u64,
        source_time_ns: u64,
        predictor: PredictorId,
        mean: &[f64],
        variance: &[f64],
    ) -> Result<Sample, WireError> {
        if mean.len() != variance.len() {
            return Err(WireError::LengthMismatch {
                values: mean.len(),
                variance: variance.len(),
            });
        }
        let mut sample = Sample::real(side, sequence, source_time_ns, mean)?;
        sample.flags = SampleFlags::PREDICTED.bits();
        sample.predictor = predictor as u8;
        sample.variance[..variance.len()].copy_from_slice(variance);
        Ok(sample)
    }

    fn count(&self) -> usize {
        (self.channel_count as usize).min(MAX_CHANNELS)
    }

    /// The first `channel_count` values (clamped to [`MAX_CHANNELS`]).
    pub fn values(&self) -> &[f64] {
        &self.values[..self.count()]
    }

    /// The first `channel_count` variances (clamped to [`MAX_CHANNELS`]).
    pub fn variances(&self) -> &[f64] {
        &self.variance[..self.count()]
    }

    /// The decoded side, `None` if the byte is not a known side.
    pub fn side(&self) -> Option<Side> {
        Side::from_u8(self.side)
    }

    /// The decoded predictor, `None` if the byte is not a known id.
    pub fn predictor_id(&self) -> Option<PredictorId> {
        PredictorId::from_u8(self.predictor)
    }

    /// The flags as a typed set.
    pub fn sample_flags(&self) -> SampleFlags {
        SampleFlags::from_bits_retain(self.flags)
    }

    /// Checks the sample against `schema`, in this order: version, sequence
    /// (at most [`MAX_SEQUENCE`]), side,
    /// flags, predictor, channel count, then each value (finite, within
    /// `limit`) and each variance (finite, `>= 0`).
    pub fn validate(&self, schema: &Schema) -> Result<(), Reject> {
        let reject = |reason| {
            Err(Reject {
                reason,
                sequence: self.sequence,
            })
        };
        if self.version != WIRE_VERSION {
            return reject(RejectReason::BadVersion {
                found: self.version,
            });
        }
        if self.sequence > MAX_SEQUENCE {
            return reject(RejectReason::SequenceOutOfRange);
        }
        if self.side != schema.side.as_u8() {
            return reject(RejectReason::WrongSide { found: self.side });
        }
        if SampleFlags::from_bits(self.flags).is_none() {
            return reject(RejectReason::UnknownFlags { bits: self.flags });
        }
        if PredictorId::from_u8(self.predictor).is_none() {
            return reject(RejectReason::UnknownPredictor { id: self.predictor });
        }
        if self.channel_count as usize != schema.len() {
            return reject(RejectReason::WrongChannelCount {
                found: self.channel_count,
                expected: schema.len() as u32,
            });
        }
        for (index, (value, channel)) in self.values().iter().zip(&schema.channels).enumerate() {
            let channel_index = index as u8;
            if !value.is_finite() {
                return reject(RejectReason::NonFinite {
                    channel: channel_index,
                });
            }
            if value.abs() > channel.limit {
                return reject(RejectReason::OutOfRange {
                    channel: channel_index,
                });
            }
        }
        for (index, variance) in self.variances().iter().enumerate() {
            if !(variance.is_finite() && *variance >= 0.0) {
                return reject(RejectReason::BadVariance {
                    channel: index as u8,
                });
            }
        }
        Ok(())
    }

    /// Zeroes [`Sample::reserved`]: a publisher's last step, so that nothing
    /// a peer put there travels on.
    pub fn clear_reserved(&mut self) {
        self.reserved = 0;
    }

    /// The little-endian encoding (the MCAP message body).
    pub fn to_le_bytes(&self) -> [u8; SAMPLE_SIZE] {
        let mut out = [0u8; SAMPLE_SIZE];
        out[0..2].copy_from_slice(&self.version.to_le_bytes());
        out[2] = self.side;
        out[3] = self.predictor;
        out[4..8].copy_from_slice(&self.flags.to_le_bytes());
        out[8..12].copy_from_slice(&self.channel_count.to_le_bytes());
        out[12..16].copy_from_slice(&self.reserved.to_le_bytes());
        out[16..24].copy_from_slice(&self.sequence.to_le_bytes());
        out[24..32].copy_from_slice(&self.source_time_ns.to_le_bytes());
        for (i, v) in self.values.iter().chain(&self.variance).enumerate() {
            let at = 32 + 8 * i;
            out[at..at + 8].copy_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Decodes [`Sample::to_le_bytes`]; only the length is checked, use
    /// [`Sample::validate`] for the contents.
    pub fn from_le_bytes(bytes: &[u8]) -> Result<Sample, WireError> {
        let bytes: &[u8; SAMPLE_SIZE] = bytes
            .try_into()
            .map_err(|_| WireError::BadLength { len: bytes.len() })?;
        let u64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            u64::from_le_bytes(b)
        };
        let u32_at = |at: usize| {
            let mut b = [0u8; 4];
            b.copy_from_slice(&bytes[at..at + 4]);
            u32::from_le_bytes(b)
        };
        let mut sample = Sample {
            version: u16::from_le_bytes([bytes[0], bytes[1]]),
            side: bytes[2],
            predictor: bytes[3],
            flags: u32_at(4),
            channel_count: u32_at(8),
            reserved: u32_at(12),
            sequence: u64_at(16),
            source_time_ns: u64_at(24),
            values: [0.0; MAX_CHANNELS],
            variance: [0.0; MAX_CHANNELS],
        };
        for i in 0..MAX_CHANNELS {
            sample.values[i] = f64::from_bits(u64_at(32 + 8 * i));
            sample.variance[i] = f64::from_bits(u64_at(32 + 8 * (MAX_CHANNELS + i)));
        }
        Ok(sample)
    }
}

/// The predictor that produced a sample (`Sample::predictor`).
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PredictorId {
    /// No predictor: a real sample.
    None = 0,
    /// Zero-order hold (repeat the last sample).
    Zoh = 1,
    /// Linear extrapolation from the last two samples.
    Linear = 2,
    /// Online Gaussian process.
    Gp = 3,
    /// Fully connected network.
    Fc = 4,
    /// Residual MLP.
    ResNet = 5,
    /// LSTM.
    Lstm = 6,
    /// The safety hold/decay that takes over when no predictor is trusted.
    Hold = 7,
}

impl PredictorId {
    /// All ids in code order.
    pub const ALL: [PredictorId; 8] = [
        PredictorId::None,
        PredictorId::Zoh,
        PredictorId::Linear,
        PredictorId::Gp,
        PredictorId::Fc,
        PredictorId::ResNet,
        PredictorId::Lstm,
        PredictorId::Hold,
    ];

    /// Decodes the wire byte.
    pub const fn from_u8(value: u8) -> Option<PredictorId> {
        match value {
            0 => Some(PredictorId::None),
            1 => Some(PredictorId::Zoh),
            2 => Some(PredictorId::Linear),
            3 => Some(PredictorId::Gp),
            4 => Some(PredictorId::Fc),
            5 => Some(PredictorId::ResNet),
            6 => Some(PredictorId::Lstm),
            7 => Some(PredictorId::Hold),
            _ => None,
        }
    }

    /// A short lower-case label for logs and metric labels.
    pub const fn label(self) -> &'static str {
        match self {
            PredictorId::None => "none",
            PredictorId::Zoh => "zoh",
            PredictorId::Linear => "linear",
            PredictorId::Gp => "gp",
            PredictorId::Fc => "fc",
            PredictorId::ResNet => "resnet",
            PredictorId::Lstm => "lstm",
            PredictorId::Hold => "hold",
        }
    }
}

impl fmt::Display for PredictorId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// The gateway's flags on a sample (`Sample::flags`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SampleFlags(u32);

impl SampleFlags {
    /// A measured sample.
    pub const REAL: SampleFlags = SampleFlags(1);
    /// A sample substituted by a predictor.
    pub const PREDICTED: SampleFlags = SampleFlags(2);
    /// A sample held by the safety hold.
    pub const HELD: SampleFlags = SampleFlags(4);
    /// A sample whose values were pulled towards the safe state: force
    /// decayed by the safety hold, the blend out of the hold, or a value
    /// limited by the output envelope (a `REAL | DECAYED` sample is not the
    /// measured value).
    pub const DECAYED: SampleFlags = SampleFlags(8);
    /// A real sample that arrived after its deadline.
    pub const LATE: SampleFlags = SampleFlags(16);
    /// Every defined bit.
    pub const ALL: SampleFlags = SampleFlags(31);

    /// The empty set.
    pub const fn empty() -> SampleFlags {
        SampleFlags(0)
    }

    /// The raw bits.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// The set with these bits, `None` if any bit is undefined.
    pub const fn from_bits(bits: u32) -> Option<SampleFlags> {
        if bits & !Self::ALL.0 == 0 {
            Some(SampleFlags(bits))
        } else {
            None
        }
    }

    /// The set with these bits, undefined bits kept.
    pub const fn from_bits_retain(bits: u32) -> SampleFlags {
        SampleFlags(bits)
    }

    /// Whether every bit of `other` is set.
    pub const fn contains(self, other: SampleFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Whether no bit is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: SampleFlags) {
        self.0 |= other.0;
    }

    /// Clears the bits of `other`.
    pub fn remove(&mut self, other: SampleFlags) {
        self.0 &= !other.0;
    }
}

impl std::ops::BitOr for SampleFlags {
    type Output = SampleFlags;

    fn bitor(self, rhs: SampleFlags) -> SampleFlags {
        SampleFlags(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for SampleFlags {
    fn bitor_assign(&mut self, rhs: SampleFlags) {
        self.0 |= rhs.0;
    }
}

/// A sample [`Sample::validate`] refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("sample {sequence} rejected: {reason}")]
pub struct Reject {
    /// Why.
    pub reason: RejectReason,
    /// The sample's sequence number.
    pub sequence: u64,
}

/// Why a sample was rejected; [`RejectReason::code`] is stable for counters.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum RejectReason {
    /// `version` is not [`WIRE_VERSION`].
    BadVersion {
        /// The version found.
        found: u16,
    } = 1,
    /// `side` is not the schema's side (or not a side at all).
    WrongSide {
        /// The byte found.
        found: u8,
    } = 2,
    /// `channel_count` differs from the schema's channel count.
    WrongChannelCount {
        /// The count found.
        found: u32,
        /// The schema's count.
        expected: u32,
    } = 3,
    /// A value is NaN or infinite.
    NonFinite {
        /// Channel index.
        channel: u8,
    } = 4,
    /// A value exceeds the channel's physical limit.
    OutOfRange {
        /// Channel index.
        channel: u8,
    } = 5,
    /// A variance is negative, NaN or infinite.
    BadVariance {
        /// Channel index.
        channel: u8,
    } = 6,
    /// `flags` has bits outside [`SampleFlags::ALL`].
    UnknownFlags {
        /// The bits found.
        bits: u32,
    } = 7,
    /// `predictor` is not a [`PredictorId`].
    UnknownPredictor {
        /// The byte found.
        id: u8,
    } = 8,
    /// A value lies outside the receiver's output envelope (its bounds, or
    /// its largest change from the previous sample); the wire itself cannot
    /// tell, the gateway does.
    OutsideEnvelope {
        /// Channel index.
        channel: u8,
    } = 9,
    /// `sequence` exceeds [`MAX_SEQUENCE`].
    SequenceOutOfRange = 10,
}

impl RejectReason {
    /// Every label, indexed by `code() - 1`, for pre-registering counters.
    pub const LABELS: [&'static str; 10] = [
        "bad_version",
        "wrong_side",
        "wrong_channel_count",
        "non_finite",
        "out_of_range",
        "bad_variance",
        "unknown_flags",
        "unknown_predictor",
        "outside_envelope",
        "sequence_out_of_range",
    ];

    /// A stable numeric code, 1..=10.
    pub const fn code(&self) -> u8 {
        match self {
            RejectReason::BadVersion { .. } => 1,
            RejectReason::WrongSide { .. } => 2,
            RejectReason::WrongChannelCount { .. } => 3,
            RejectReason::NonFinite { .. } => 4,
            RejectReason::OutOfRange { .. } => 5,
            RejectReason::BadVariance { .. } => 6,
            RejectReason::UnknownFlags { .. } => 7,
            RejectReason::UnknownPredictor { .. } => 8,
            RejectReason::OutsideEnvelope { .. } => 9,
            RejectReason::SequenceOutOfRange => 10,
        }
    }

    /// A stable snake_case label for metric counters.
    pub const fn label(&self) -> &'static str {
        Self::LABELS[self.code() as usize - 1]
    }

    /// The channel concerned, for per-channel reasons.
    pub const fn channel(&self) -> Option<u8> {
        match self {
            RejectReason::NonFinite { channel }
            | RejectReason::OutOfRange { channel }
            | RejectReason::BadVariance { channel }
            | RejectReason::OutsideEnvelope { channel } => Some(*channel),
            _ => None,
        }
    }
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RejectReason::BadVersion { found } => {
                write!(f, "wire version {found}, expected {WIRE_VERSION}")
            }
            RejectReason::WrongSide { found } => write!(f, "wrong side byte {found}"),
            RejectReason::WrongChannelCount { found, expected } => {
                write!(f, "{found} channels, schema has {expected}")
            }
            RejectReason::NonFinite { channel } => write!(f, "channel {channel} is not finite"),
            RejectReason::OutOfRange { channel } => {
                write!(f, "channel {channel} exceeds its physical limit")
            }
            RejectReason::BadVariance { channel } => {
                write!(f, "channel {channel} has a negative or non-finite variance")
            }
            RejectReason::UnknownFlags { bits } => write!(f, "undefined flag bits {bits:#x}"),
            RejectReason::UnknownPredictor { id } => write!(f, "unknown predictor id {id}"),
            RejectReason::OutsideEnvelope { channel } => {
                write!(f, "channel {channel} is outside the output envelope")
            }
            RejectReason::SequenceOutOfRange => {
                write!(f, "sequence number above {MAX_SEQUENCE}")
            }
        }
    }
}

/// Why a [`Sample`] could not be built or decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum WireError {
    /// More values than [`MAX_CHANNELS`].
    #[error("{count} channels given, a sample holds at most {MAX_CHANNELS}")]
    TooManyChannels {
        /// Values given.
        count: usize,
    },
    /// Mean and variance slices differ in length.
    #[error("{values} values but {variance} variances")]
    LengthMismatch {
        /// Values given.
        values: usize,
        /// Variances given.
        variance: usize,
    },
    /// An encoded sample is not [`SAMPLE_SIZE`] bytes.
    #[error("encoded sample is {len} bytes, expected {SAMPLE_SIZE}")]
    BadLength {
        /// Bytes given.
        len: usize,
    },
}
