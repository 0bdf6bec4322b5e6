use std::sync::Arc;

/// Per-player values with the players' names: what a [`Selection`](crate::Selection)
/// ranks. Implemented by [`ShapleyValues`], [`BanzhafValues`] and
/// [`SampledShapley`](crate::SampledShapley).
pub trait PlayerValues {
    /// The player names, in player (bit) order.
    fn players(&self) -> &[String];
    /// One value per player, in player order.
    fn values(&self) -> &[f64];
}

/// Exact Shapley values of a game, one per player.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapleyValues {
    pub(crate) players: Arc<[String]>,
    pub(crate) values: Vec<f64>,
    pub(crate) efficiency_residual: f64,
}

impl ShapleyValues {
    /// The player names, in player (bit) order.
    pub fn players(&self) -> &[String] {
        &self.players
    }

    /// `values()[i]` is the Shapley value of player `i`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The Shapley value of the player called `name`.
    pub fn value_of(&self, name: &str) -> Option<f64> {
        position(&self.players, name).map(|i| self.values[i])
    }

    /// `sum_i phi_i - (v(N) - v(empty))`: zero in exact arithmetic (the
    /// efficiency axiom), so its size measures the rounding error of the
    /// computation. Expect a few `M * eps * (max v - min v)`.
    pub fn efficiency_residual(&self) -> f64 {
        self.efficiency_residual
    }

    /// The values, dropping the names.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }
}

impl PlayerValues for ShapleyValues {
    fn players(&self) -> &[String] {
        &self.players
    }
    fn values(&self) -> &[f64] {
        &self.values
    }
}

/// Banzhaf values of a game, one per player:
/// `beta_i = 2^-(M-1) * sum over S not containing i of [v(S + i) - v(S)]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BanzhafValues {
    pub(crate) players: Arc<[String]>,
    pub(crate) values: Vec<f64>,
}

impl BanzhafValues {
    /// The player names, in player (bit) order.
    pub fn players(&self) -> &[String] {
        &self.players
    }

    /// `values()[i]` is the Banzhaf value of player `i`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The Banzhaf value of the player called `name`.
    pub fn value_of(&self, name: &str) -> Option<f64> {
        position(&self.players, name).map(|i| self.values[i])
    }

    /// The values, dropping the names.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }
}

impl PlayerValues for BanzhafValues {
    fn players(&self) -> &[String] {
        &self.players
    }
    fn values(&self) -> &[f64] {
        &self.values
    }
}

/// The Shapley interaction index of every pair of players, as a symmetric
/// `M x M` matrix (row-major). The diagonal holds the Shapley values, which
/// is the index of a single player (Grabisch and Roubens, 1999).
#[derive(Debug, Clone, PartialEq)]
pub struct InteractionMatrix {
    pub(crate) players: Arc<[String]>,
    pub(crate) values: Vec<f64>,
}

impl InteractionMatrix {
    /// The player names, in player (bit) order: the rows and the columns.
    pub fn players(&self) -> &[String] {
        &self.players
    }

    /// The number of players, M (rows and columns).
    pub fn player_count(&self) -> usize {
        self.players.len()
    }

    /// `I_ij`, or `None` when either index is out of range.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        let m = self.players.len();
        (i < m && j < m).then(|| self.values[i * m + j])
    }

    /// Row `i`: the interaction of player `i` with every player.
    pub fn row(&self, i: usize) -> Option<&[f64]> {
        let m = self.players.len();
        (i < m).then(|| &self.values[i * m..(i + 1) * m])
    }

    /// All `M * M` entries, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }
}

fn position(players: &[String], name: &str) -> Option<usize> {
    players.iter().position(|p| p == name)
}
