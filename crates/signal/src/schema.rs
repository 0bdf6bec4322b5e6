use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::wire::MAX_CHANNELS;

/// Which end of the teleoperation loop a stream belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// The human operator's haptic device (master, "H").
    Operator,
    /// The remote robot (slave, "R").
    Robot,
}

impl Side {
    /// Both sides, operator first.
    pub const ALL: [Side; 2] = [Side::Operator, Side::Robot];

    /// The wire encoding (`Sample::side`): 0 operator, 1 robot.
    pub const fn as_u8(self) -> u8 {
        match self {
            Side::Operator => 0,
            Side::Robot => 1,
        }
    }

    /// Decodes the wire encoding; `None` for anything but 0 or 1.
    pub const fn from_u8(value: u8) -> Option<Side> {
        match value {
            0 => Some(Side::Operator),
            1 => Some(Side::Robot),
            _ => None,
        }
    }

    /// The lower-case name used in qualified channel names and MCAP topics.
    pub const fn name(self) -> &'static str {
        match self {
            Side::Operator => "operator",
            Side::Robot => "robot",
        }
    }

    /// The other side of the loop.
    pub const fn opposite(self) -> Side {
        match self {
            Side::Operator => Side::Robot,
            Side::Robot => Side::Operator,
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Side {
    type Err = SchemaError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "operator" | "h" | "human" | "master" | "client" => Ok(Side::Operator),
            "robot" | "r" | "slave" | "server" => Ok(Side::Robot),
            _ => Err(SchemaError::UnknownSide { name: s.to_owned() }),
        }
    }
}

/// The physical quantity a channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChannelKind {
    /// Position (or orientation angle for rotational axes).
    Position,
    /// Velocity (or angular velocity).
    Velocity,
    /// Force (or torque).
    Force,
}

impl ChannelKind {
    /// The one-letter prefix of conventional channel names (`p`, `v`, `f`).
    pub const fn prefix(self) -> &'static str {
        match self {
            ChannelKind::Position => "p",
            ChannelKind::Velocity => "v",
            ChannelKind::Force => "f",
        }
    }
}

/// The axis a channel refers to: three translations and three rotations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Axis {
    /// Translation along x.
    X,
    /// Translation along y.
    Y,
    /// Translation along z.
    Z,
    /// Rotation about x.
    Roll,
    /// Rotation about y.
    Pitch,
    /// Rotation about z.
    Yaw,
}

impl Axis {
    /// The lower-case suffix of conventional channel names (`x`, `roll`, ...).
    pub const fn suffix(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
            Axis::Roll => "roll",
            Axis::Pitch => "pitch",
            Axis::Yaw => "yaw",
        }
    }

    /// Whether the axis is rotational (units rad, rad/s, N m).
    pub const fn is_rotational(self) -> bool {
        matches!(self, Axis::Roll | Axis::Pitch | Axis::Yaw)
    }
}

/// One named channel of a side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Channel {
    /// Unique name within the schema, `[A-Za-z0-9_]+` (e.g. `p_x`).
    pub name: String,
    /// Quantity measured.
    pub kind: ChannelKind,
    /// Axis measured.
    pub axis: Axis,
    /// Unit, free text (e.g. `m`, `m/s`, `N`).
    pub unit: String,
    /// Physical bound: a value with `|value| > limit` is rejected on the wire.
    pub limit: f64,
}

impl Channel {
    /// A channel named `<kind prefix>_<axis suffix>` (e.g. `f_z`).
    pub fn conventional(kind: ChannelKind, axis: Axis, unit: &str, limit: f64) -> Channel {
        Channel {
            name: format!("{}_{}", kind.prefix(), axis.suffix()),
            kind,
            axis,
            unit: unit.to_owned(),
            limit,
        }
    }
}

/// The channels one side emits, in wire and trace column order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Schema {
    /// The side these channels belong to.
    pub side: Side,
    /// Channels in column order.
    pub channels: Vec<Channel>,
}

/// Default physical bounds: wide enough for the IoTactileSim trace (whose
/// units are undocumented: |p| < 2.1, |v| < 13, f < 31) and the simulator, tight
/// enough to reject garbage such as uninitialised memory.
const POSITION_LIMIT: f64 = 10.0;
const VELOCITY_LIMIT: f64 = 100.0;
const FORCE_LIMIT: f64 = 100.0;
const ANGLE_LIMIT: f64 = 2.0 * std::f64::consts::PI;
const ANGULAR_VELOCITY_LIMIT: f64 = 100.0;

fn translational(kind: ChannelKind, axis: Axis) -> Channel {
    match kind {
        ChannelKind::Position => Channel::conventional(kind, axis, "m", POSITION_LIMIT),
        ChannelKind::Velocity => Channel::conventional(kind, axis, "m/s", VELOCITY_LIMIT),
        ChannelKind::Force => Channel::conventional(kind, axis, "N", FORCE_LIMIT),
    }
}

fn rotational(kind: ChannelKind, axis: Axis) -> Channel {
    match kind {
        ChannelKind::Position => Channel::conventional(kind, axis, "rad", ANGLE_LIMIT),
        ChannelKind::Velocity => Channel::conventional(kind, axis, "rad/s", ANGULAR_VELOCITY_LIMIT),
        ChannelKind::Force => Channel::conventional(kind, axis, "N m", FORCE_LIMIT),
    }
}

impl Schema {
    /// The paper's 9 channels: `p_x p_y p_z v_x v_y v_z f_x f_y f_z`.
    pub fn paper_default(side: Side) -> Schema {
        let mut channels = Vec::with_capacity(9);
        for kind in [
            ChannelKind::Position,
            ChannelKind::Velocity,
            ChannelKind::Force,
        ] {
            for axis in [Axis::X, Axis::Y, Axis::Z] {
                channels.push(translational(kind, axis));
            }
        }
        Schema { side, channels }
    }

    /// A 1-DOF device: `p_x v_x f_x`.
    pub fn one_dof(side: Side) -> Schema {
        let channels = [
            ChannelKind::Position,
            ChannelKind::Velocity,
            ChannelKind::Force,
        ]
        .into_iter()
        .map(|kind| translational(kind, Axis::X))
        .collect();
        Schema { side, channels }
    }

    /// A 6-DOF device with 3-DOF force feedback (Phantom/Touch class): pose
    /// `p_x p_y p_z p_roll p_pitch p_yaw`, its velocities `v_*`, and force
    /// `f_x f_y f_z` — 15 channels. Full 6-DOF wrench feedback would need 18,
    /// more than the wire's [`MAX_CHANNELS`].
    pub fn six_dof(side: Side) -> Schema {
        let all = [
            Axis::X,
            Axis::Y,
            Axis::Z,
            Axis::Roll,
            Axis::Pitch,
            Axis::Yaw,
        ];
        let mut channels = Vec::with_capacity(15);
        for kind in [ChannelKind::Position, ChannelKind::Velocity] {
            for axis in all {
                channels.push(if axis.is_rotational() {
                    rotational(kind, axis)
                } else {
                    translational(kind, axis)
                });
            }
        }
        for axis in [Axis::X, Axis::Y, Axis::Z] {
            channels.push(translational(ChannelKind::Force, axis));
        }
        Schema { side, channels }
    }

    /// Parses and validates a TOML document (`side = "operator"` plus
    /// `[[channels]]` tables with `name`, `kind`, `axis`, `unit`, `limit`).
    pub fn from_toml_str(text: &str) -> Result<Schema, SchemaError> {
        let schema: Schema = toml::from_str(text).map_err(|e| SchemaError::Toml {
            path: None,
            message: e.to_string(),
        })?;
        schema.validate()?;
        Ok(schema)
    }

    /// Reads, parses and validates a TOML file.
    pub fn from_toml_path(path: impl AsRef<Path>) -> Result<Schema, SchemaError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SchemaError::Io {
            path: path.to_owned(),
            source,
        })?;
        let schema: Schema = toml::from_str(&text).map_err(|e| SchemaError::Toml {
            path: Some(path.to_owned()),
            message: e.to_string(),
        })?;
        schema.validate()?;
        Ok(schema)
    }

    /// Serialises to TOML (the inverse of [`Schema::from_toml_str`]).
    pub fn to_toml_string(&self) -> String {
        // A Schema holds only strings, enums, floats and a Vec of tables, all of
        // which TOML represents, so serialisation cannot fail.
        toml::to_string(self).expect("a Schema is always representable in TOML")
    }

    /// Checks the invariants every consumer relies on: 1..=[`MAX_CHANNELS`]
    /// channels, unique names of `[A-Za-z0-9_]`, non-empty units, finite
    /// positive limits.
    pub fn validate(&self) -> Result<(), SchemaError> {
        if self.channels.is_empty() {
            return Err(SchemaError::NoChannels);
        }
        if self.channels.len() > MAX_CHANNELS {
            return Err(SchemaError::TooManyChannels {
                count: self.channels.len(),
                max: MAX_CHANNELS,
            });
        }
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (index, channel) in self.channels.iter().enumerate() {
            let valid_name = !channel.name.is_empty()
                && channel
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !valid_name {
                return Err(SchemaError::InvalidName {
                    index,
                    name: channel.name.clone(),
                });
            }
            if let Some(&first) = seen.get(channel.name.as_str()) {
                return Err(SchemaError::DuplicateName {
                    name: channel.name.clone(),
                    first,
                    second: index,
                });
            }
            seen.insert(&channel.name, index);
            if channel.unit.trim().is_empty() {
                return Err(SchemaError::EmptyUnit { index });
            }
            if !(channel.limit.is_finite() && channel.limit > 0.0) {
                return Err(SchemaError::InvalidLimit {
                    index,
                    limit: channel.limit,
                });
            }
        }
        Ok(())
    }

    /// Number of channels.
    pub fn len(&self) -> usize {
        self.channels.len()
    }

    /// Whether the schema has no channels (never true once validated).
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// Channel names in column order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.channels.iter().map(|c| c.name.as_str())
    }

    /// Column index of the channel called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }

    /// The qualified name of column `index`, e.g. `operator.p_x`.
    pub fn qualified_name(&self, index: usize) -> Option<String> {
        self.channels
            .get(index)
            .map(|c| format!("{}.{}", self.side.name(), c.name))
    }

    /// Column index of a qualified name such as `robot.f_z`; errors when the
    /// side differs from this schema's or the channel does not exist.
    pub fn index_of_qualified(&self, qualified: &str) -> Result<usize, SchemaError> {
        let (side, name) = split_qualified(qualified)?;
        if side != self.side {
            return Err(SchemaError::WrongSide {
                name: qualified.to_owned(),
                expected: self.side,
            });
        }
        self.index_of(name)
            .ok_or_else(|| SchemaError::UnknownChannel {
                name: qualified.to_owned(),
            })
    }
}

/// Splits `operator.p_x` into its side and channel name.
pub fn split_qualified(qualified: &str) -> Result<(Side, &str), SchemaError> {
    let malformed = || SchemaError::MalformedQualifiedName {
        name: qualified.to_owned(),
    };
    let (side, name) = qualified.split_once('.').ok_or_else(malformed)?;
    let side = match side {
        "operator" => Side::Operator,
        "robot" => Side::Robot,
        _ => return Err(malformed()),
    };
    if name.is_empty() {
        return Err(malformed());
    }
    Ok((side, name))
}

/// Why a schema could not be loaded or is invalid.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SchemaError {
    /// The schema file could not be read.
    #[error("cannot read schema file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TOML is malformed or a field is missing, unknown or mistyped; the
    /// message names the field and its line and column.
    #[error("invalid schema TOML{}: {message}", path.as_ref().map(|p| format!(" in {}", p.display())).unwrap_or_default())]
    Toml {
        /// The file, when loaded from one.
        path: Option<PathBuf>,
        /// The parser's message (field, line, column).
        message: String,
    },
    /// `channels` is empty.
    #[error("schema field `channels` is empty: at least one channel is required")]
    NoChannels,
    /// More channels than the wire sample holds.
    #[error("schema field `channels` has {count} entries, the wire sample holds at most {max}")]
    TooManyChannels {
        /// Channels given.
        count: usize,
        /// [`MAX_CHANNELS`].
        max: usize,
    },
    /// A channel name is empty or has characters outside `[A-Za-z0-9_]`.
    #[error(
        "schema field `channels[{index}].name` = {name:?} must be non-empty and use only A-Z, a-z, 0-9 and _"
    )]
    InvalidName {
        /// Channel index.
        index: usize,
        /// The offending name.
        name: String,
    },
    /// Two channels share a name.
    #[error(
        "schema field `channels[{second}].name` = {name:?} duplicates `channels[{first}].name`"
    )]
    DuplicateName {
        /// The repeated name.
        name: String,
        /// Index of its first use.
        first: usize,
        /// Index of the repeat.
        second: usize,
    },
    /// A channel's unit is empty.
    #[error("schema field `channels[{index}].unit` is empty")]
    EmptyUnit {
        /// Channel index.
        index: usize,
    },
    /// A channel's limit is not a finite positive number.
    #[error("schema field `channels[{index}].limit` = {limit} must be finite and > 0")]
    InvalidLimit {
        /// Channel index.
        index: usize,
        /// The offending limit.
        limit: f64,
    },
    /// A side name is not `operator` or `robot`.
    #[error("unknown side {name:?}: expected `operator` or `robot`")]
    UnknownSide {
        /// The text given.
        name: String,
    },
    /// A qualified channel name is not `<side>.<channel>`.
    #[error(
        "malformed qualified channel name {name:?}: expected `operator.<channel>` or `robot.<channel>`"
    )]
    MalformedQualifiedName {
        /// The text given.
        name: String,
    },
    /// A qualified channel name refers to the other side.
    #[error("channel {name:?} is not on the {expected} side")]
    WrongSide {
        /// The qualified name.
        name: String,
        /// This schema's side.
        expected: Side,
    },
    /// A qualified channel name refers to a channel the schema lacks.
    #[error("no channel {name:?} in the schema")]
    UnknownChannel {
        /// The qualified name.
        name: String,
    },
}
