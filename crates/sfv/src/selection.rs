use std::cmp::Ordering;

use crate::coalition::Coalition;
use crate::error::SfvError;
use crate::values::PlayerValues;

/// The paper's selection rule: keep the channels with `phi >= 0.1` on a
/// `[0, 1]` score scale (six of nine on the Drag Max Stiffness Y trace).
pub const PAPER_THRESHOLD: f64 = 0.1;

/// A subset of the players chosen by their values, in rank order: value
/// descending, ties by player index ascending, so the same values always
/// give the same selection in the same order.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    indices: Vec<usize>,
    names: Vec<String>,
    values: Vec<f64>,
}

impl Selection {
    /// The players whose value is at least `threshold`
    /// (the paper uses [`PAPER_THRESHOLD`]).
    ///
    /// Errors: a NaN or infinite threshold, or not one value per player.
    pub fn threshold(values: &impl PlayerValues, threshold: f64) -> Result<Self, SfvError> {
        check_lengths(values)?;
        if !threshold.is_finite() {
            return Err(SfvError::InvalidThreshold { threshold });
        }
        let ranked = rank(values.values());
        let keep = ranked
            .iter()
            .take_while(|&&i| values.values()[i] >= threshold)
            .count();
        Ok(Self::from_ranked(values, &ranked[..keep]))
    }

    /// The `k` players of highest value.
    ///
    /// Errors: `k` larger than the number of players, or not one value per player.
    pub fn top_k(values: &impl PlayerValues, k: usize) -> Result<Self, SfvError> {
        check_lengths(values)?;
        let players = values.values().len();
        if k > players {
            return Err(SfvError::TopKTooLarge { k, players });
        }
        let ranked = rank(values.values());
        Ok(Self::from_ranked(values, &ranked[..k]))
    }

    /// The fewest top-ranked players whose positive values add up to at least
    /// `share` of the total positive value. Players with a value of zero or
    /// below carry no share and are never selected; a share of 0, or a game
    /// with no positive value, selects nobody.
    ///
    /// Errors: a share outside `[0, 1]`, or not one value per player.
    pub fn cumulative_share(values: &impl PlayerValues, share: f64) -> Result<Self, SfvError> {
        check_lengths(values)?;
        if !(0.0..=1.0).contains(&share) {
            return Err(SfvError::InvalidShare { share });
        }
        let v = values.values();
        let ranked = rank(v);
        let positive = ranked.iter().take_while(|&&i| v[i] > 0.0).count();
        // Summed in the same order as the running sum below, so the running
        // sum reaches `total` exactly and a share of 1 is always attained.
        let total: f64 = ranked[..positive].iter().map(|&i| v[i]).sum();
        let target = share * total;
        let mut keep = 0;
        let mut running = 0.0;
        while keep < positive && running < target {
            running += v[ranked[keep]];
            keep += 1;
        }
        Ok(Self::from_ranked(values, &ranked[..keep]))
    }

    fn from_ranked(values: &impl PlayerValues, ranked: &[usize]) -> Self {
        Self {
            indices: ranked.to_vec(),
            names: ranked
                .iter()
                .map(|&i| values.players()[i].clone())
                .collect(),
            values: ranked.iter().map(|&i| values.values()[i]).collect(),
        }
    }

    /// The selected player indices, in rank order.
    pub fn indices(&self) -> &[usize] {
        &self.indices
    }

    /// The selected player names, in rank order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The selected players' values, in rank order (non-increasing).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The number of players selected.
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Whether nobody was selected.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// The selection as a coalition, e.g. to look up its score.
    pub fn coalition(&self) -> Coalition {
        Coalition::from_bits(self.indices.iter().fold(0u64, |acc, &i| acc | 1u64 << i))
    }
}

fn check_lengths(values: &impl PlayerValues) -> Result<(), SfvError> {
    let (players, values) = (values.players().len(), values.values().len());
    if players == values {
        Ok(())
    } else {
        Err(SfvError::ValueCountMismatch { players, values })
    }
}

/// Player indices by value descending, then index ascending. NaN ranks last.
fn rank(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (values[a], values[b]);
        match (x.is_nan(), y.is_nan()) {
            // partial_cmp, unlike total_cmp, ties -0.0 with 0.0.
            (false, false) => y.partial_cmp(&x).unwrap_or(Ordering::Equal),
            (true, true) => Ordering::Equal,
            (true, false) => Ordering::Greater,
            (false, true) => Ordering::Less,
        }
        .then(a.cmp(&b))
    });
    order
}
