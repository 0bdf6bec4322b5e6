#![doc = include_str!("model.md")]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Pareto, StandardNormal};
use serde::{Deserialize, Serialize};

/// A configuration value is out of its domain, or a configuration file cannot
/// be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImpairmentError {
    /// A parameter is outside its domain; `field` is its dotted TOML path.
    #[error("impairment parameter `{field}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `loss.p-good-to-bad`.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the domain is.
        reason: &'static str,
    },
    /// The TOML text does not describe an impairment configuration.
    #[error("invalid impairment configuration in {origin}")]
    Toml {
        /// Where the text came from (a path, or `<string>`).
        origin: String,
        /// The parser's diagnostic, with line and column.
        #[source]
        source: toml::de::Error,
    },
    /// A configuration file cannot be read.
    #[error("cannot read impairment configuration {path}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The sample period of a schedule is zero.
    #[error("sample period must be positive, got 0 ns")]
    ZeroPeriod,
}

/// The whole impairment of one direction of a link (raw, as written in TOML).
/// Validate it with [`ImpairmentConfig::validate`] before use.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ImpairmentConfig {
    /// Which samples are lost.
    #[serde(default)]
    pub loss: LossConfig,
    /// How long delivered samples take.
    #[serde(default)]
    pub delay: DelayConfig,
    /// Explicit reordering on top of the one jitter causes.
    #[serde(default)]
    pub reorder: ReorderConfig,
    /// Duplicated deliveries.
    #[serde(default)]
    pub duplicate: DuplicateConfig,
}

/// The loss process.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(
    tag = "model",
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields
)]
pub enum LossConfig {
    /// Nothing is lost.
    #[default]
    None,
    /// Independent losses.
    Bernoulli {
        /// Probability that a sample is lost, in `[0, 1]`.
        probability: f64,
    },
    /// Two-state Markov (burst) losses.
    GilbertElliott {
        /// `P(good → bad)` per sample, in `(0, 1]`.
        p_good_to_bad: f64,
        /// `P(bad → good)` per sample, in `(0, 1]`.
        p_bad_to_good: f64,
        /// Loss probability in the good state, in `[0, 1]` (default 0).
        #[serde(default)]
        loss_in_good: f64,
        /// Loss probability in the bad state, in `[0, 1]` (default 1).
        #[serde(default = "one")]
        loss_in_bad: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// Delay = a constant plus jitter.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DelayConfig {
    /// The constant part, ms, `≥ 0`.
    #[serde(default)]
    pub base_ms: f64,
    /// The random part.
    #[serde(default)]
    pub jitter: JitterConfig,
}

/// The random part of the delay.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(
    tag = "model",
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields
)]
pub enum JitterConfig {
    /// A constant delay.
    #[default]
    None,
    /// Normal jitter around the base, the delay truncated at zero.
    Normal {
        /// Standard deviation, ms, `> 0`.
        std_ms: f64,
    },
    /// Heavy-tailed (Lomax / Pareto II) jitter added to the base.
    Pareto {
        /// Scale `x_m`, ms, `> 0`.
        scale_ms: f64,
        /// Tail index `α > 0` (smaller is heavier).
        shape: f64,
    },
}

/// Explicit reordering: some samples are held back by an extra delay.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ReorderConfig {
    /// Probability that a sample is held back, in `[0, 1]`.
    #[serde(default)]
    pub probability: f64,
    /// The extra delay of a held-back sample, ms (`> 0` when `probability > 0`).
    #[serde(default)]
    pub extra_delay_ms: f64,
}

/// Duplicated deliveries.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DuplicateConfig {
    /// Probability that a delivered sample arrives twice, in `[0, 1]`.
    #[serde(default)]
    pub probability: f64,
}

fn probability(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "a probability must lie in [0, 1]",
        })
    }
}

fn transition(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if value > 0.0 && value <= 1.0 {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "a transition probability must lie in (0, 1] (0 would freeze the chain)",
        })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "must be finite and non-negative",
        })
    }
}

fn positive(field: &'static str, value: f64) -> Result<f64, ImpairmentError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ImpairmentError::InvalidParameter {
            field,
            value,
            reason: "must be finite and positive",
        })
    }
}

impl ImpairmentConfig {
    /// Parses a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ImpairmentError> {
        toml::from_str(text).map_err(|source| ImpairmentError::Toml {
            origin: "<string>".to_owned(),
            source,
        })
    }

    /// Reads and parses a TOML file.
    pub fn from_toml_path(path: impl AsRef<std::path::Path>) -> Result<Self, ImpairmentError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ImpairmentError::Io {
            path: path.to_owned(),
            source,
        })?;
        toml::from_str(&text).map_err(|source| ImpairmentError::Toml {
            origin: path.display().to_string(),
            source,
        })
    }

    /// Checks every parameter and returns the usable model.
    pub fn validate(&self) -> Result<Impairment, ImpairmentError> {
        let loss = match self.loss {
            LossConfig::None => LossModel::None,
            LossConfig::Bernoulli { probability: p } => LossModel::Bernoulli {
                probability: probability("loss.probability", p)?,
            },
            LossConfig::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_in_good,
                loss_in_bad,
            } => LossModel::GilbertElliott {
                p_good_to_bad: transition("loss.p-good-to-bad", p_good_to_bad)?,
                p_bad_to_good: transition("loss.p-bad-to-good", p_bad_to_good)?,
                loss_in_good: probability("loss.loss-in-good", loss_in_good)?,
                loss_in_bad: probability("loss.loss-in-bad", loss_in_bad)?,
            },
        };
        let base_ms = non_negative("delay.base-ms", self.delay.base_ms)?;
        let jitter = match self.delay.jitter {
            JitterConfig::None => Jitter::None,
            JitterConfig::Normal { std_ms } => Jitter::Normal {
                std_ms: positive("delay.jitter.std-ms", std_ms)?,
            },
            JitterConfig::Pareto { scale_ms, shape } => {
                let scale_ms = positive("delay.jitter.scale-ms", scale_ms)?;
                let shape = positive("delay.jitter.shape", shape)?;
                let pareto = Pareto::new(scale_ms, shape).map_err(|_| {
                    ImpairmentError::InvalidParameter {
                        field: "delay.jitter",
                        value: shape,
                        reason: "not a valid Pareto distribution",
                    }
                })?;
                Jitter::Pareto { scale_ms, pareto }
            }
        };
        let reorder_probability = probability("reorder.probability", self.reorder.probability)?;
        let reorder_extra_ms = if reorder_probability > 0.0 {
            positive("reorder.extra-delay-ms", self.reorder.extra_delay_ms)?
        } else {
            non_negative("reorder.extra-delay-ms", self.reorder.extra_delay_ms)?
        };
        let duplicate_probability =
            probability("duplicate.probability", self.duplicate.probability)?;
        Ok(Impairment {
            config: *self,
            loss,
            base_ms,
            jitter,
            reorder_probability,
            reorder_extra_ms,
            duplicate_probability,
        })
    }
}

/// The validated loss process.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LossModel {
    None,
    Bernoulli {
        probability: f64,
    },
    GilbertElliott {
        p_good_to_bad: f64,
        p_bad_to_good: f64,
        loss_in_good: f64,
        loss_in_bad: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Jitter {
    None,
    Normal { std_ms: f64 },
    Pareto { scale_ms: f64, pareto: Pareto<f64> },
}

/// A validated impairment: produces [`Link`]s and [`Schedule`]s.
///
#[doc = include_str!("model.md")]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impairment {
    config: ImpairmentConfig,
    loss: LossModel,
    base_ms: f64,
    jitter: Jitter,
    reorder_probability: f64,
    reorder_extra_ms: f64,
    duplicate_probability: f64,
}

impl Impairment {
    /// The perfect link: nothing lost, no delay.
    pub fn ideal() -> Self {
        ImpairmentConfig::default()
            .validate()
            .expect("the default configuration is valid")
    }

    /// The configuration this was validated from.
    pub fn config(&self) -> &ImpairmentConfig {
        &self.config
    }

    /// The stationary probability that a sample is lost.
    pub fn loss_rate(&self) -> f64 {
        match self.loss {
            LossModel::None => 0.0,
            LossModel::Bernoulli { probability } => probability,
            LossModel::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_in_good: hg,
                loss_in_bad: hb,
            } => {
                let pi_b = p / (p + r);
                (1.0 - pi_b) * hg + pi_b * hb
            }
        }
    }

    /// The mean length of a loss burst (a maximal run of consecutive lost
    /// samples), in samples; `None` when nothing can be lost or every sample
    /// is lost (no burst ever ends).
    pub fn mean_loss_burst_length(&self) -> Option<f64> {
        let (pl, start) = match self.loss {
            LossModel::None => return None,
            LossModel::Bernoulli { probability: h } => (h, (1.0 - h) * h),
            LossModel::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_in_good: hg,
                loss_in_bad: hb,
            } => {
                let pi_b = p / (p + r);
                let pi_g = 1.0 - pi_b;
                let pl = pi_g * hg + pi_b * hb;
                let start = pi_g * (1.0 - hg) * ((1.0 - p) * hg + p * hb)
                    + pi_b * (1.0 - hb) * (r * hg + (1.0 - r) * hb);
                (pl, start)
            }
        };
        (pl > 0.0 && start > 0.0).then(|| pl / start)
    }

    /// The mean number of consecutive samples spent in the Gilbert–Elliott bad
    /// state, `1 / P(bad → good)`; `None` for other loss models.
    pub fn mean_bad_state_length(&self) -> Option<f64> {
        match self.loss {
            LossModel::GilbertElliott { p_bad_to_good, .. } => Some(1.0 / p_bad_to_good),
            _ => None,
        }
    }

    /// A streaming link for one direction, reproducible from `seed`.
    pub fn link(&self, seed: u64) -> Link {
        let stream = |k: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(k);
            rng
        };
        let mut loss_rng = stream(0);
        let bad = match self.loss {
            LossModel::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                ..
            } => loss_rng.random::<f64>() < p / (p + r),
            _ => false,
        };
        Link {
            model: *self,
            loss_rng,
            delay_rng: stream(1),
            reorder_rng: stream(2),
            duplicate_rng: stream(3),
            bad,
            sequence: 0,
        }
    }

    /// The fates of samples `0..n`, sent every `period_ns`, from a fresh
    /// [`Link`] seeded with `seed`.
    pub fn schedule(
        &self,
        n: usize,
        period_ns: u64,
        seed: u64,
    ) -> Result<Schedule, ImpairmentError> {
        if period_ns == 0 {
            return Err(ImpairmentError::ZeroPeriod);
        }
        let mut link = self.link(seed);
        let fates = (0..n).map(|_| link.transmit()).collect();
        Ok(Schedule { period_ns, fates })
    }

    fn draw_delay_ms(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self.jitter {
            Jitter::None => self.base_ms,
            Jitter::Normal { std_ms } => loop {
                // Rejection from N(base, σ²) restricted to [0, ∞); base ≥ 0 keeps
                // the acceptance probability at least 1/2.
                let z: f64 = StandardNormal.sample(rng);
                let d = self.base_ms + std_ms * z;
                if d >= 0.0 {
                    break d;
                }
            },
            Jitter::Pareto { scale_ms, pareto } => self.base_ms + pareto.sample(rng) - scale_ms,
        }
    }
}

fn ms_to_ns(ms: f64) -> u64 {
    // Saturates for absurd heavy-tail draws instead of wrapping.
    (ms * 1e6).round().clamp(0.0, u64::MAX as f64) as u64
}

/// What the link did to one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fate {
    /// The sample's index in the stream.
    pub sequence: u64,
    /// Delay of the (first) copy from the send time, ns; `None` if lost.
    pub delay_ns: Option<u64>,
    /// Delay of the duplicate copy, ns, if one was made.
    pub duplicate_delay_ns: Option<u64>,
    /// Whether the explicit reorderer held the sample back.
    pub held_back: bool,
}

impl Fate {
    /// Whether no copy arrives.
    pub fn is_lost(&self) -> bool {
        self.delay_ns.is_none()
    }

    /// The delay of the earliest copy, ns.
    pub fn earliest_delay_ns(&self) -> Option<u64> {
        match (self.delay_ns, self.duplicate_delay_ns) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, None) => a,
            (None, b) => b,
        }
    }

    /// Classifies the sample against a latency budget counted from its send
    /// time: on time if its earliest copy arrives within `budget_ns`.
    pub fn timeliness(&self, budget_ns: u64) -> Timeliness {
        Timeliness::classify(self.earliest_delay_ns(), budget_ns)
    }
}

/// Whether a sample met its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Timeliness {
    /// Arrived at or before the deadline.
    OnTime,
    /// Arrived after the deadline.
    Late,
    /// Never arrived.
    Lost,
}

impl Timeliness {
    /// Classifies an arrival (`None` = never) against a deadline on the same
    /// clock: `arrival ≤ deadline` is on time.
    pub fn classify(arrival: Option<u64>, deadline: u64) -> Timeliness {
        match arrival {
            None => Timeliness::Lost,
            Some(t) if t <= deadline => Timeliness::OnTime,
            Some(_) => Timeliness::Late,
        }
    }
}

/// One direction of an impaired link, deciding the fate of each sample as it
/// is sent. Deterministic: the `n`-th call to [`Link::transmit`] returns the
/// same fate for the same impairment and seed.
#[derive(Debug, Clone)]
pub struct Link {
    model: Impairment,
    loss_rng: ChaCha8Rng,
    delay_rng: ChaCha8Rng,
    reorder_rng: ChaCha8Rng,
    duplicate_rng: ChaCha8Rng,
    bad: bool,
    sequence: u64,
}

impl Link {
    /// Decides the fate of the next sample in the stream.
    pub fn transmit(&mut self) -> Fate {
        let m = &self.model;
        let lost = match m.loss {
            LossModel::None => false,
            LossModel::Bernoulli { probability } => self.loss_rng.random::<f64>() < probability,
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_in_good,
                loss_in_bad,
            } => {
                let h = if self.bad { loss_in_bad } else { loss_in_good };
                let lost = self.loss_rng.random::<f64>() < h;
                let u = self.loss_rng.random::<f64>();
                self.bad = if self.bad {
                    u >= p_bad_to_good
                } else {
                    u < p_good_to_bad
                };
                lost
            }
        };
        let mut delay_ms = m.draw_delay_ms(&mut self.delay_rng);
        let held_back =
            m.reorder_probability > 0.0 && self.reorder_rng.random::<f64>() < m.reorder_probability;
        if held_back {
            delay_ms += m.reorder_extra_ms;
        }
        let duplicated = m.duplicate_probability > 0.0
            && self.duplicate_rng.random::<f64>() < m.duplicate_probability;
        let duplicate_ms = duplicated.then(|| m.draw_delay_ms(&mut self.duplicate_rng));
        let sequence = self.sequence;
        self.sequence += 1;
        if lost {
            Fate {
                sequence,
                delay_ns: None,
                duplicate_delay_ns: None,
                held_back: false,
            }
        } else {
            Fate {
                sequence,
                delay_ns: Some(ms_to_ns(delay_ms)),
                duplicate_delay_ns: duplicate_ms.map(ms_to_ns),
                held_back,
            }
        }
    }

    /// The sequence number the next [`Link::transmit`] will decide.
    pub fn next_sequence(&self) -> u64 {
        self.sequence
    }
}

/// One copy of a sample arriving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Delivery {
    /// Arrival time from the stream's start (sample 0's send time), ns.
    pub arrival_ns: u64,
    /// Which sample.
    pub sequence: u64,
    /// Whether this is the duplicate copy.
    pub duplicate: bool,
}

/// Samples in a stream that were delivered on time, late, or lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TimelinessCounts {
    /// Earliest copy within the budget.
    pub on_time: usize,
    /// Delivered, but after the budget.
    pub late: usize,
    /// Never delivered.
    pub lost: usize,
}

/// The fates of a whole stream of samples sent at a fixed period.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    period_ns: u64,
    fates: Vec<Fate>,
}

impl Schedule {
    /// The send period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.fates.len()
    }

    /// Whether the stream is empty.
    pub fn is_empty(&self) -> bool {
        self.fates.is_empty()
    }

    /// The per-sample fates, by sequence.
    pub fn fates(&self) -> &[Fate] {
        &self.fates
    }

    /// The send time of sample `sequence` from the stream's start, ns.
    pub fn send_ns(&self, sequence: usize) -> u64 {
        sequence as u64 * self.period_ns
    }

    /// The arrival of the earliest copy of sample `sequence` from the stream's
    /// start, ns; `None` if lost or out of range.
    pub fn arrival_ns(&self, sequence: usize) -> Option<u64> {
        let fate = self.fates.get(sequence)?;
        fate.earliest_delay_ns()
            .map(|d| self.send_ns(sequence).saturating_add(d))
    }

    /// Every copy that arrives, in arrival order (ties by sequence).
    pub fn deliveries(&self) -> Vec<Delivery> {
        let mut out = Vec::with_capacity(self.fates.len());
        for (i, fate) in self.fates.iter().enumerate() {
            let send = self.send_ns(i);
            if let Some(d) = fate.delay_ns {
                out.push(Delivery {
                    arrival_ns: send.saturating_add(d),
                    sequence: fate.sequence,
                    duplicate: false,
                });
            }
            if let Some(d) = fate.duplicate_delay_ns {
                out.push(Delivery {
                    arrival_ns: send.saturating_add(d),
                    sequence: fate.sequence,
                    duplicate: true,
                });
            }
        }
        out.sort_unstable();
        out
    }

    /// Classifies each sample against a latency budget counted from its send
    /// time (the deadline of sample `n` is `n * period + budget_ns`).
    pub fn classify(&self, budget_ns: u64) -> Vec<Timeliness> {
        self.fates.iter().map(|f| f.timeliness(budget_ns)).collect()
    }

    /// Counts of [`Schedule::classify`].
    pub fn counts(&self, budget_ns: u64) -> TimelinessCounts {
        let mut c = TimelinessCounts::default();
        for f in &self.fates {
            match f.timeliness(budget_ns) {
                Timeliness::OnTime => c.on_time += 1,
                Timeliness::Late => c.late += 1,
                Timeliness::Lost => c.lost += 1,
            }
        }
        c
    }

    /// Share of first copies that arrive before some sample sent earlier
    /// (i.e. they overtook it); duplicates are ignored.
    pub fn reordered_fraction(&self) -> f64 {
        let mut latest = None::<u64>;
        let mut delivered = 0usize;
        let mut overtaking = 0usize;
        for (i, f) in self.fates.iter().enumerate() {
            if let Some(d) = f.delay_ns {
                let arrival = self.send_ns(i).saturating_add(d);
                delivered += 1;
                if latest.is_some_and(|l| arrival < l) {
                    overtaking += 1;
                }
                latest = Some(latest.map_or(arrival, |l| l.max(arrival)));
            }
        }
        if delivered == 0 {
            0.0
        } else {
            overtaking as f64 / delivered as f64
        }
    }
}
