//! A side's samples with their channels named, as a viewer reads them: the
//! ROS 1 definition of the wire bytes ([`SAMPLE_LAYOUT`]) in which `values`
//! and `variance` are a nested message with one `float64` field per channel.
//!
//! The fields are the side's channels in schema order, followed by a
//! `float64[16 − n] unused` tail. ROS 1 serialises a nested message inline,
//! and consecutive `float64` fields exactly as an array, so a recorded
//! sample is still the same 288 bytes. Foxglove decodes it with this
//! definition and plots `/operator/in.values.f_z` by name. Each side gets a
//! schema name of its own (`tactile.OperatorSample.v1`), because viewers key
//! message definitions by name.

use std::collections::HashSet;

use crate::schema::Side;
use crate::wire::{MAX_CHANNELS, SAMPLE_LAYOUT, SAMPLE_TYPE_NAME};

/// A sample topic's schema record: its name and ROS 1 definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SampleSchema {
    /// The schema name (`tactile.OperatorSample.v1`, or
    /// [`SAMPLE_TYPE_NAME`] without names).
    pub name: String,
    /// The ROS 1 message definition (schema encoding `ros1msg`).
    pub definition: String,
}

/// The schema of `side`'s sample topics, with its channels named where
/// `names` can all be fields ([`channel_fields`]); otherwise the unnamed
/// [`SAMPLE_LAYOUT`].
pub fn sample_schema(side: Side, names: &[String]) -> SampleSchema {
    let Some(fields) = channel_fields(names) else {
        return SampleSchema {
            name: SAMPLE_TYPE_NAME.to_owned(),
            definition: SAMPLE_LAYOUT.to_owned(),
        };
    };
    let title = match side {
        Side::Operator => "Operator",
        Side::Robot => "Robot",
    };
    let nested = format!("tactile/{title}Channels");
    let (header, _) = SAMPLE_LAYOUT
        .split_once("float64[16] values")
        .expect("the layout's values field");
    // The header without its title line: constants, then the fields before `values`.
    let (_, header) = header.split_once('\n').expect("the layout's title line");
    let mut definition = format!(
        "# tactile.{title}Sample.v1: the bytes of {SAMPLE_TYPE_NAME}, {title} channels by name.\n\
         {header}{nested} values     # offset 32\n\
         {nested} variance   # offset 160\n\
         {}\nMSG: {nested}\n",
        "=".repeat(80)
    );
    for field in &fields {
        definition.push_str(&format!("float64 {field}\n"));
    }
    let unused = MAX_CHANNELS - fields.len();
    if unused > 0 {
        definition.push_str(&format!("float64[{unused}] unused\n"));
    }
    SampleSchema {
        name: format!("tactile.{title}Sample.v1"),
        definition,
    }
}

/// The field each channel name becomes: characters other than ASCII
/// letters, digits and `_` replaced by `_`, and `c_` put before a name that
/// does not start with a letter (ROS 1 field names). `None` when there are
/// no names, more than [`MAX_CHANNELS`], or two become the same field (or
/// `unused`): those keep the unnamed layout.
pub fn channel_fields(names: &[String]) -> Option<Vec<String>> {
    if names.is_empty() || names.len() > MAX_CHANNELS {
        return None;
    }
    let fields: Vec<String> = names.iter().map(|n| field_name(n)).collect();
    let mut seen = HashSet::new();
    fields
        .iter()
        .all(|f| f != "unused" && seen.insert(f.as_str()))
        .then_some(fields)
}

fn field_name(name: &str) -> String {
    let mut field: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !field.starts_with(|c: char| c.is_ascii_alphabetic()) {
        field.insert_str(0, "c_");
    }
    field
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| (*s).to_owned()).collect()
    }

    /// The named definition's fields, nested message expanded, in order:
    /// (type, name) with arrays as one entry.
    fn fields(definition: &str) -> Vec<(String, String)> {
        let (main, nested) = definition.split_once("\n====").unwrap();
        let nested: Vec<(String, String)> = field_lines(nested.split_once("MSG: ").unwrap().1);
        let mut out = Vec::new();
        for (ty, name) in field_lines(main) {
            if ty.starts_with("tactile/") {
                out.extend(
                    nested
                        .iter()
                        .map(|(t, n)| (t.clone(), format!("{name}.{n}"))),
                );
            } else {
                out.push((ty, name));
            }
        }
        out
    }

    fn field_lines(text: &str) -> Vec<(String, String)> {
        // Comments, constants and the `MSG:` line are not fields.
        text.lines()
            .filter_map(|l| {
                let l = l.split('#').next().unwrap().trim();
                let (ty, name) = l.split_once(' ')?;
                (!name.contains('=')).then(|| (ty.to_owned(), name.trim().to_owned()))
            })
            .collect()
    }

    #[test]
    fn named_channels_cover_the_same_bytes_as_the_arrays() {
        let nine = names(&[
            "p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "f_x", "f_y", "f_z",
        ]);
        let s = sample_schema(Side::Operator, &nine);
        assert_eq!(s.name, "tactile.OperatorSample.v1");
        let got = fields(&s.definition);
        let plain = field_lines(SAMPLE_LAYOUT);
        // The header fields are the layout's own.
        assert_eq!(got[..8], plain[..8]);
        for (k, array) in ["values", "variance"].iter().enumerate() {
            let part = &got[8 + k * 10..8 + (k + 1) * 10];
            for (i, name) in nine.iter().enumerate() {
                assert_eq!(part[i], ("float64".to_owned(), format!("{array}.{name}")));
            }
            assert_eq!(
                part[9],
                ("float64[7]".to_owned(), format!("{array}.unused"))
            );
        }
        assert_eq!(got.len(), 8 + 2 * 10);
        assert_eq!(
            sample_schema(Side::Robot, &nine).name,
            "tactile.RobotSample.v1"
        );
        // Sixteen channels leave no tail.
        let sixteen: Vec<String> = (0..16).map(|i| format!("ch{i}")).collect();
        let full = fields(&sample_schema(Side::Robot, &sixteen).definition);
        assert_eq!(full.len(), 8 + 2 * 16);
    }

    #[test]
    fn names_that_cannot_be_fields_are_cleaned_or_keep_the_unnamed_layout() {
        assert_eq!(
            channel_fields(&names(&["x.pos", "2nd", "f z"])).unwrap(),
            ["x_pos", "c_2nd", "f_z"]
        );
        for refused in [
            names(&[]),
            names(&["a.b", "a_b"]),
            names(&["unused"]),
            (0..17).map(|i| format!("c{i}")).collect(),
        ] {
            assert_eq!(channel_fields(&refused), None, "{refused:?}");
            let s = sample_schema(Side::Operator, &refused);
            assert_eq!(
                (s.name.as_str(), s.definition.as_str()),
                (SAMPLE_TYPE_NAME, SAMPLE_LAYOUT)
            );
        }
    }
}
