//! INTERIM stand-ins for `tactile-signal` and `tactile-predictor`, which were
//! not committed when this crate was started. The layout and names follow
//! `/work/interfaces.md` exactly so that switching to the real crates is a
//! change of `use` lines. Remove this module once both crates land.

use iceoryx2::prelude::*;

/// Largest channel count a wire sample carries.
pub const MAX_CHANNELS: usize = 16;
/// Version stamped into every wire sample.
pub const WIRE_VERSION: u16 = 1;

/// Which end of the teleoperation loop a stream belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// The human operator's haptic device.
    Operator,
    /// The remote robot.
    Robot,
}

impl Side {
    /// Both sides, operator first.
    pub const ALL: [Side; 2] = [Side::Operator, Side::Robot];
    /// Wire code.
    pub const fn as_u8(self) -> u8 {
        match self {
            Side::Operator => 0,
            Side::Robot => 1,
        }
    }
    /// Lower-case name used in topics and qualified channel names.
    pub const fn name(self) -> &'static str {
        match self {
            Side::Operator => "operator",
            Side::Robot => "robot",
        }
    }
    /// The other side.
    pub const fn opposite(self) -> Side {
        match self {
            Side::Operator => Side::Robot,
            Side::Robot => Side::Operator,
        }
    }
}

/// Physical meaning of a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelKind {
    /// Position.
    Position,
    /// Velocity.
    Velocity,
    /// Force.
    Force,
}

/// One channel of a side's sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Channel name without side, e.g. `p_x`.
    pub name: String,
    /// Physical kind.
    pub kind: ChannelKind,
    /// Physical bound on |value|.
    pub limit: f64,
}

/// The channels one side emits, in wire order.
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    /// Which side.
    pub side: Side,
    /// Channels in wire order.
    pub channels: Vec<Channel>,
}

impl Schema {
    /// The paper's nine channels: position, velocity, force in x, y, z.
    pub fn paper_default(side: Side) -> Schema {
        let mut channels = Vec::new();
        for (kind, prefix, limit) in [
            (ChannelKind::Position, "p", 1.0),
            (ChannelKind::Velocity, "v", 10.0),
            (ChannelKind::Force, "f", 50.0),
        ] {
            for axis in ["x", "y", "z"] {
                channels.push(Channel {
                    name: format!("{prefix}_{axis}"),
                    kind,
                    limit,
                });
            }
        }
        Schema { side, channels }
    }
    /// Number of channels.
    pub fn len(&self) -> usize {
        self.channels.len()
    }
    /// Whether there are no channels.
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }
    /// Index of an unqualified channel name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }
}

/// Bits of [`Sample::flags`].
#[derive(Debug, Clone, Copy)]
pub struct SampleFlags;
impl SampleFlags {
    /// A measured sample.
    pub const REAL: u32 = 1;
    /// Substituted by a prediction.
    pub const PREDICTED: u32 = 2;
    /// Position held by the safety fallback.
    pub const HELD: u32 = 4;
    /// Force ramping to zero by the safety fallback.
    pub const DECAYED: u32 = 8;
    /// A true sample that arrived after its deadline.
    pub const LATE: u32 = 16;
}

/// Which predictor produced a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum PredictorId {
    /// A real sample.
    None = 0,
    /// Zero-order hold.
    Zoh = 1,
    /// Linear extrapolation.
    Linear = 2,
    /// Online Gaussian process.
    Gp = 3,
    /// Fully connected network.
    Fc = 4,
    /// Residual MLP.
    ResNet = 5,
    /// Streaming LSTM.
    Lstm = 6,
    /// Safety hold and force decay.
    Hold = 7,
}

impl PredictorId {
    /// Lower-case label.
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

/// The wire sample, exactly the layout agreed in interfaces.md.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tactile.Sample.v1")]
pub struct Sample {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// [`Side::as_u8`].
    pub side: u8,
    /// [`PredictorId`] as u8.
    pub predictor: u8,
    /// [`SampleFlags`] bits.
    pub flags: u32,
    /// Channels in use.
    pub channel_count: u32,
    /// Sequence number.
    pub sequence: u64,
    /// Producer clock.
    pub source_time_ns: u64,
    /// Values, first `channel_count` used.
    pub values: [f64; MAX_CHANNELS],
    /// Predictive variance per channel.
    pub variance: [f64; MAX_CHANNELS],
}

/// Why a wire sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RejectReason {
    /// Unknown wire version.
    BadVersion = 0,
    /// Sample of the other side.
    WrongSide = 1,
    /// Channel count disagrees with the schema.
    WrongChannelCount = 2,
    /// NaN or infinite value.
    NonFinite = 3,
    /// Value beyond the channel's physical limit.
    OutOfRange = 4,
}

impl RejectReason {
    /// All reasons, by code.
    pub const ALL: [RejectReason; 5] = [
        RejectReason::BadVersion,
        RejectReason::WrongSide,
        RejectReason::WrongChannelCount,
        RejectReason::NonFinite,
        RejectReason::OutOfRange,
    ];
    /// Numeric code.
    pub const fn code(self) -> u8 {
        self as u8
    }
    /// Label for metrics.
    pub const fn label(self) -> &'static str {
        match self {
            RejectReason::BadVersion => "bad-version",
            RejectReason::WrongSide => "wrong-side",
            RejectReason::WrongChannelCount => "wrong-channel-count",
            RejectReason::NonFinite => "non-finite",
            RejectReason::OutOfRange => "out-of-range",
        }
    }
}

/// A rejected sample's diagnosis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reject {
    /// Why.
    pub reason: RejectReason,
}

impl Sample {
    /// A zeroed sample.
    pub const fn zeroed() -> Sample {
        Sample {
            version: WIRE_VERSION,
            side: 0,
            predictor: 0,
            flags: 0,
            channel_count: 0,
            sequence: 0,
            source_time_ns: 0,
            values: [0.0; MAX_CHANNELS],
            variance: [0.0; MAX_CHANNELS],
        }
    }
    /// A real sample.
    pub fn real(side: Side, sequence: u64, t_ns: u64, values: &[f64]) -> Option<Sample> {
        if values.len() > MAX_CHANNELS {
            return None;
        }
        let mut s = Sample::zeroed();
        s.side = side.as_u8();
        s.flags = SampleFlags::REAL;
        s.channel_count = values.len() as u32;
        s.sequence = sequence;
        s.source_time_ns = t_ns;
        s.values[..values.len()].copy_from_slice(values);
        Some(s)
    }
    /// The used values.
    pub fn values(&self) -> &[f64] {
        &self.values[..(self.channel_count as usize).min(MAX_CHANNELS)]
    }
    /// Checks the sample against a schema.
    pub fn validate(&self, schema: &Schema) -> Result<(), Reject> {
        let fail = |reason| Err(Reject { reason });
        if self.version != WIRE_VERSION {
            return fail(RejectReason::BadVersion);
        }
        if self.side != schema.side.as_u8() {
            return fail(RejectReason::WrongSide);
        }
        if self.channel_count as usize != schema.len() {
            return fail(RejectReason::WrongChannelCount);
        }
        for (v, c) in self.values().iter().zip(&schema.channels) {
            if !v.is_finite() {
                return fail(RejectReason::NonFinite);
            }
            if v.abs() > c.limit {
                return fail(RejectReason::OutOfRange);
            }
        }
        Ok(())
    }
}

/// Errors of the interim predictors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PredictError {
    /// Not enough history to predict.
    #[error("the predictor has no history yet")]
    NoHistory,
}

/// The agreed predictor interface (interfaces.md).
pub trait Predictor: Send {
    /// Which predictor.
    fn id(&self) -> PredictorId;
    /// Channels predicted.
    fn channels(&self) -> usize;
    /// A real sample arrived in time.
    fn observe(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError>;
    /// Predict `seq` and append it provisionally.
    fn predict_next(
        &mut self,
        seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError>;
    /// A late truth for a predicted `seq`.
    fn correct(&mut self, seq: u64, values: &[f64]) -> Result<(), PredictError>;
    /// Forget the history.
    fn reset(&mut self);
}

/// Zero-order hold over a two-sample history, linear extrapolation optional.
#[derive(Debug, Clone)]
pub struct Extrapolator {
    linear: bool,
    channels: usize,
    last: Vec<f64>,
    prev: Vec<f64>,
    len: usize,
    steps_predicted: usize,
}

impl Extrapolator {
    /// Zero-order hold (`linear = false`) or linear extrapolation.
    pub fn new(channels: usize, linear: bool) -> Extrapolator {
        Extrapolator {
            linear,
            channels,
            last: vec![0.0; channels],
            prev: vec![0.0; channels],
            len: 0,
            steps_predicted: 0,
        }
    }
    fn push(&mut self, values: &[f64]) {
        std::mem::swap(&mut self.last, &mut self.prev);
        self.last.copy_from_slice(&values[..self.channels]);
        self.len = (self.len + 1).min(2);
    }
}

impl Predictor for Extrapolator {
    fn id(&self) -> PredictorId {
        if self.linear {
            PredictorId::Linear
        } else {
            PredictorId::Zoh
        }
    }
    fn channels(&self) -> usize {
        self.channels
    }
    fn observe(&mut self, _seq: u64, values: &[f64]) -> Result<(), PredictError> {
        self.push(values);
        self.steps_predicted = 0;
        Ok(())
    }
    fn predict_next(
        &mut self,
        _seq: u64,
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), PredictError> {
        if self.len == 0 {
            return Err(PredictError::NoHistory);
        }
        self.steps_predicted += 1;
        let k = self.steps_predicted as f64;
        for c in 0..self.channels {
            let slope = if self.linear && self.len == 2 {
                self.last[c] - self.prev[c]
            } else {
                0.0
            };
            mean[c] = self.last[c] + slope;
            variance[c] = 1e-6 * k;
        }
        let predicted = mean[..self.channels].to_vec();
        self.push(&predicted);
        Ok(())
    }
    fn correct(&mut self, _seq: u64, _values: &[f64]) -> Result<(), PredictError> {
        Ok(())
    }
    fn reset(&mut self) {
        self.len = 0;
        self.steps_predicted = 0;
    }
}

/// Network impairment applied before sending (a Gilbert–Elliott
/// burst model plus Bernoulli loss and uniform jitter, until the signal
/// crate's impairment models land).
#[derive(Debug, Clone, PartialEq)]
pub struct Impairment {
    /// Independent loss probability per sample.
    pub loss: f64,
    /// Probability per sample of entering a loss burst.
    pub burst_start: f64,
    /// Mean burst length, samples.
    pub burst_length: f64,
    /// Constant delay, µs.
    pub delay_us: f64,
    /// Uniform extra delay in [0, jitter), µs.
    pub jitter_us: f64,
    /// The first samples pass unimpaired (the stream's handshake).
    pub clean_start: u64,
    /// RNG seed.
    pub seed: u64,
}
