//! Reading a recording back, including one cut short by a crash.

use std::collections::BTreeMap;
use std::path::Path;

use super::{
    CHANNELS_METADATA, EVENTS_TOPIC, JSON_ENCODING, LEGACY_SAMPLE_ENCODING, RecordingError,
    SAMPLE_ENCODING, STATS_TOPIC, SampleTopic,
};
use crate::schema::Schema;
use crate::trace::Trace;
use crate::wire::Sample;

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded<T> {
    /// The gateway's clock when recorded, ns.
    pub log_time_ns: u64,
    /// The producer's time (the sample's `source_time_ns`), ns.
    pub publish_time_ns: u64,
    /// The message.
    pub value: T,
}

/// Everything [`read_recording`] found in a file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// Samples per topic, in file order, indexed as [`Recording::samples`].
    pub sample_topics: [Vec<Recorded<Sample>>; 4],
    /// `/events`, in file order.
    pub events: Vec<Recorded<serde_json::Value>>,
    /// `/stats`, in file order.
    pub stats: Vec<Recorded<serde_json::Value>>,
    /// The operator's then the robot's channel names, from the sample
    /// topics' metadata ([`CHANNELS_METADATA`]); empty where not recorded.
    pub channel_names: [Vec<String>; 2],
    /// Topics present that are not part of the layout, with message counts.
    pub other_topics: BTreeMap<String, usize>,
    /// False when the file ends without its footer (the recorder did not
    /// finish, e.g. a crash): everything up to the last complete chunk is here.
    pub complete: bool,
}

impl Recording {
    /// The samples of one topic.
    pub fn samples(&self, topic: SampleTopic) -> &[Recorded<Sample>] {
        &self.sample_topics[topic.index()]
    }

    /// The values of one topic as a uniform trace. Sequence numbers must be
    /// consecutive (true of the `/out` topics, one sample per tick); `t0_ns`
    /// is the first sample's `source_time_ns`.
    pub fn trace(
        &self,
        topic: SampleTopic,
        schema: &Schema,
        rate_hz: f64,
    ) -> Result<Trace, RecordingError> {
        let samples = self.samples(topic);
        let mut data = Vec::with_capacity(samples.len() * schema.len());
        for (index, recorded) in samples.iter().enumerate() {
            let s = &recorded.value;
            if let Err(reject) = s.validate(schema) {
                return Err(RecordingError::InvalidSample {
                    topic: topic.topic(),
                    index,
                    reject,
                });
            }
            if index > 0 && s.sequence != samples[index - 1].value.sequence.wrapping_add(1) {
                return Err(RecordingError::SequenceGap {
                    topic: topic.topic(),
                    index,
                    expected: samples[index - 1].value.sequence.wrapping_add(1),
                    found: s.sequence,
                });
            }
            data.extend_from_slice(s.values());
        }
        let t0_ns = samples.first().map_or(0, |s| s.value.source_time_ns as i64);
        Ok(Trace::new(schema.clone(), rate_hz, t0_ns, data)?)
    }
}

/// The longest record accepted in a file shorter than this; see [`read_recording`].
const MIN_RECORD_LENGTH_LIMIT: usize = 1 << 20;

/// Reads a recording written by [`Recorder`](super::Recorder) (or any MCAP file using the
/// layout). A file cut short by a crash reads up to its last complete chunk,
/// with `complete = false`; a file with its footer must read without error.
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, RecordingError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mcap_err = |source| RecordingError::Mcap {
        path: Some(path.to_owned()),
        source,
    };
    let ends_with_magic = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
    let mut bytes = &bytes[..];
    if let Some(offset) = super::framing::first_overrun(bytes) {
        if ends_with_magic {
            return Err(RecordingError::Overrun {
                path: path.to_owned(),
                offset,
            });
        }
        // A file cut short reads up to its damage, like one cut mid-chunk.
        bytes = &bytes[..offset];
    }
    // The file is read record by record through mcap's sans-io reader, and
    // only the records this layout uses (channels, messages) are parsed:
    // `MessageStream` sets no record length limit, so a record inside a
    // compressed chunk could claim any length and be reserved (an allocation
    // failure aborts the process), and it parses every record, where a short
    // attachment panics in mcap 0.26's `parse_record` (both found by the
    // `recording` fuzz target). No record of a file is longer than the file,
    // save one that compresses better than that: the limit is the file's
    // length, with room for small files.
    let options = mcap::sans_io::LinearReaderOptions::default()
        .with_record_length_limit(bytes.len().max(MIN_RECORD_LENGTH_LIMIT))
        .with_skip_end_magic(!ends_with_magic);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(options);
    let mut channels: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut recording = Recording {
        complete: ends_with_magic,
        ..Recording::default()
    };
    let mut unread = bytes;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(unread.len());
                reader.insert(n).copy_from_slice(&unread[..n]);
                reader.notify_read(n);
                unread = &unread[n..];
                continue;
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(_) if !ends_with_magic => break,
            Err(e) => return Err(mcap_err(e)),
        };
        let record = match opcode {
            mcap::records::op::CHANNEL | mcap::records::op::MESSAGE => {
                mcap::parse_record(opcode, data)
            }
            _ => continue,
        };
        let record = match record {
            Ok(record) => record,
            Err(_) if !ends_with_magic => break,
            Err(e) => return Err(mcap_err(e)),
        };
        let (header, data) = match record {
            mcap::records::Record::Channel(channel) => {
                if let (Some(topic), Some(names)) = (
                    SampleTopic::from_topic(&channel.topic),
                    channel.metadata.get(CHANNELS_METADATA),
                ) {
                    recording.channel_names[usize::from(topic.side().as_u8())] =
                        names.split(',').map(str::to_owned).collect();
                }
                let named = (channel.topic, channel.message_encoding);
                match channels.get(&channel.id) {
                    // The summary repeats each channel; a different one under a known id is not.
                    Some(known) if *known != named => {
                        return Err(mcap_err(mcap::McapError::ConflictingChannels(named.0)));
                    }
                    Some(_) => {}
                    None => {
                        channels.insert(channel.id, named);
                    }
                }
                continue;
            }
            mcap::records::Record::Message { header, data } => (header, data),
            _ => continue,
        };
        let Some((topic, encoding)) = channels.get(&header.channel_id) else {
            return Err(mcap_err(mcap::McapError::UnknownChannel(
                header.sequence,
                header.channel_id,
            )));
        };
        let (topic, encoding) = (topic.as_str(), encoding.as_str());
        if let Some(sample_topic) = SampleTopic::from_topic(topic) {
            if encoding != SAMPLE_ENCODING && encoding != LEGACY_SAMPLE_ENCODING {
                return Err(RecordingError::WrongEncoding {
                    path: path.to_owned(),
                    topic: sample_topic.topic(),
                    found: encoding.to_owned(),
                });
            }
            let list = &mut recording.sample_topics[sample_topic.index()];
            let value =
                Sample::from_le_bytes(&data).map_err(|source| RecordingError::BadSample {
                    path: path.to_owned(),
                    topic: sample_topic.topic(),
                    index: list.len(),
                    source,
                })?;
            list.push(Recorded {
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                value,
            });
        } else if topic == EVENTS_TOPIC || topic == STATS_TOPIC {
            let static_topic = if topic == EVENTS_TOPIC {
                EVENTS_TOPIC
            } else {
                STATS_TOPIC
            };
            if encoding != JSON_ENCODING {
                return Err(RecordingError::WrongEncoding {
                    path: path.to_owned(),
                    topic: static_topic,
                    found: encoding.to_owned(),
                });
            }
            let list = if topic == EVENTS_TOPIC {
                &mut recording.events
            } else {
                &mut recording.stats
            };
            let value = serde_json::from_slice(&data).map_err(|source| RecordingError::Json {
                topic: static_topic,
                index: list.len(),
                source,
            })?;
            list.push(Recorded {
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                value,
            });
        } else {
            *recording.other_topics.entry(topic.to_owned()).or_default() += 1;
        }
    }
    Ok(recording)
}
