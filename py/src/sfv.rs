//! Bindings of `tactile-sfv`: score tables, exact Shapley and Banzhaf values,
//! interaction indices, oracle mode, permutation sampling and selection.

use pyo3::prelude::*;
use tactile_sfv::{
    BanzhafValues, Coalition, OracleError, Parallelism, PlayerValues, SampledShapley,
    SamplingOptions, Selection, ShapleyValues, SubsetScores,
};

use crate::arrays::{self, ArrayIn, Out1, Out2};
use crate::errors;

/// Scores of every coalition of M named players: ``scores[mask]`` is v(S) for the
/// coalition whose bit i is set when player i is present (``scores[0]`` = v(empty),
/// ``scores[2**M - 1]`` = v(N)).
///
/// Parameters
/// ----------
/// players : list[str]
///     M distinct names, in bit order.
/// scores : array_like, shape (2**M,)
///     Finite scores. Raises ``SfvError`` for a wrong length, a non-finite score
///     (naming the coalition) or duplicate names.
#[pyclass(module = "tactile._core", name = "SubsetScores", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PySubsetScores {
    inner: SubsetScores,
}

#[pymethods]
impl PySubsetScores {
    #[new]
    fn new(players: Vec<String>, scores: ArrayIn<'_>) -> PyResult<Self> {
        let scores = arrays::vector("scores", &scores)?;
        let inner = SubsetScores::new(players, scores).map_err(errors::sfv)?;
        Ok(Self { inner })
    }

    /// The player names, in bit order.
    #[getter]
    fn players(&self) -> Vec<String> {
        self.inner.players().to_vec()
    }

    /// The number of players M.
    #[getter]
    fn player_count(&self) -> usize {
        self.inner.player_count()
    }

    /// All scores indexed by bitmask, shape (2**M,).
    #[getter]
    fn scores<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.scores().to_vec())
    }

    /// v(S) of the coalition with bitmask ``mask``; ``None`` when the mask names a
    /// player beyond the M.
    fn score(&self, mask: u64) -> Option<f64> {
        self.inner.score(Coalition::from_bits(mask))
    }

    /// Exact Shapley values (one pass over the table, O(2**M)).
    fn shapley(&self, py: Python<'_>) -> PyShapleyValues {
        let t = &self.inner;
        PyShapleyValues {
            inner: py.detach(|| t.shapley()),
        }
    }

    /// Banzhaf values.
    fn banzhaf(&self, py: Python<'_>) -> PyBanzhafValues {
        let t = &self.inner;
        PyBanzhafValues {
            inner: py.detach(|| t.banzhaf()),
        }
    }

    /// The Shapley interaction index of players ``i`` and ``j`` (Grabisch-Roubens):
    /// positive for complements, negative for substitutes. Raises ``SfvError`` for an
    /// index out of range or ``i == j``.
    fn interaction(&self, i: usize, j: usize) -> PyResult<f64> {
        self.inner.interaction(i, j).map_err(errors::sfv)
    }

    /// The interaction index of every pair, shape (M, M), Shapley values on the diagonal.
    fn interaction_matrix<'py>(&self, py: Python<'py>) -> PyResult<Out2<'py>> {
        let t = &self.inner;
        let m = t.player_count();
        let data = py.detach(|| t.interaction_matrix().as_slice().to_vec());
        arrays::from_rows(py, data, m, m)
    }

    fn __len__(&self) -> usize {
        self.inner.scores().len()
    }

    fn __repr__(&self) -> String {
        format!("SubsetScores(players={:?})", self.inner.players())
    }
}

/// Exact Shapley values, one per player.
#[pyclass(module = "tactile._core", name = "ShapleyValues", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyShapleyValues {
    inner: ShapleyValues,
}

#[pymethods]
impl PyShapleyValues {
    /// The player names, in bit order.
    #[getter]
    fn players(&self) -> Vec<String> {
        self.inner.players().to_vec()
    }

    /// phi_i per player, shape (M,), in the units of the scores.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.values().to_vec())
    }

    /// ``sum(phi) - (v(N) - v(empty))``: zero in exact arithmetic, so its size is the
    /// rounding error.
    #[getter]
    fn efficiency_residual(&self) -> f64 {
        self.inner.efficiency_residual()
    }

    fn __repr__(&self) -> String {
        format!(
            "ShapleyValues({})",
            pairs(self.inner.players(), self.inner.values())
        )
    }
}

/// Banzhaf values, one per player.
#[pyclass(module = "tactile._core", name = "BanzhafValues", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyBanzhafValues {
    inner: BanzhafValues,
}

#[pymethods]
impl PyBanzhafValues {
    /// The player names, in bit order.
    #[getter]
    fn players(&self) -> Vec<String> {
        self.inner.players().to_vec()
    }

    /// beta_i per player, shape (M,).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.values().to_vec())
    }

    fn __repr__(&self) -> String {
        format!(
            "BanzhafValues({})",
            pairs(self.inner.players(), self.inner.values())
        )
    }
}

/// Shapley values estimated from random permutations, with standard errors.
#[pyclass(module = "tactile._core", name = "SampledShapley", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PySampledShapley {
    inner: SampledShapley,
}

#[pymethods]
impl PySampledShapley {
    /// The player names, in bit order.
    #[getter]
    fn players(&self) -> Vec<String> {
        self.inner.players().to_vec()
    }

    /// The estimates, shape (M,).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.values().to_vec())
    }

    /// Standard error of each estimate, shape (M,).
    #[getter]
    fn standard_errors<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.standard_errors().to_vec())
    }

    /// Permutations walked.
    #[getter]
    fn permutations(&self) -> usize {
        self.inner.permutations()
    }

    /// Oracle calls made.
    #[getter]
    fn evaluations(&self) -> u64 {
        self.inner.evaluations()
    }

    fn __repr__(&self) -> String {
        format!(
            "SampledShapley({}, permutations={})",
            pairs(self.inner.players(), self.inner.values()),
            self.inner.permutations()
        )
    }
}

fn pairs(players: &[String], values: &[f64]) -> String {
    players
        .iter()
        .zip(values)
        .map(|(p, v)| format!("{p}={v:.6}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Values handed in from Python: anything with ``players`` and ``values``.
struct ForeignValues {
    players: Vec<String>,
    values: Vec<f64>,
}

impl PlayerValues for ForeignValues {
    fn players(&self) -> &[String] {
        &self.players
    }
    fn values(&self) -> &[f64] {
        &self.values
    }
}

fn foreign(values: &Bound<'_, PyAny>) -> PyResult<ForeignValues> {
    let players: Vec<String> = values.getattr("players")?.extract()?;
    let v: ArrayIn<'_> = values.getattr("values")?.extract()?;
    Ok(ForeignValues {
        players,
        values: arrays::vector("values", &v)?,
    })
}

/// A subset of the players chosen by their values, in rank order (value descending,
/// ties by player index ascending).
///
/// Build with ``Selection.threshold``, ``Selection.top_k`` or
/// ``Selection.cumulative_share`` from any object with ``players`` (list of M names)
/// and ``values`` (shape (M,)): ``ShapleyValues``, ``BanzhafValues``, ``SampledShapley``.
#[pyclass(module = "tactile._core", name = "Selection", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PySelection {
    inner: Selection,
}

#[pymethods]
impl PySelection {
    /// The players whose value is at least ``threshold`` (the paper: 0.1 on a [0, 1]
    /// score scale, ``PAPER_THRESHOLD``).
    #[staticmethod]
    #[pyo3(signature = (values, threshold = tactile_sfv::PAPER_THRESHOLD))]
    fn threshold(values: &Bound<'_, PyAny>, threshold: f64) -> PyResult<Self> {
        let v = foreign(values)?;
        let inner = Selection::threshold(&v, threshold).map_err(errors::sfv)?;
        Ok(Self { inner })
    }

    /// The ``k`` players of highest value.
    #[staticmethod]
    fn top_k(values: &Bound<'_, PyAny>, k: usize) -> PyResult<Self> {
        let v = foreign(values)?;
        let inner = Selection::top_k(&v, k).map_err(errors::sfv)?;
        Ok(Self { inner })
    }

    /// The fewest top-ranked players whose positive values reach ``share`` (in [0, 1])
    /// of the total positive value.
    #[staticmethod]
    fn cumulative_share(values: &Bound<'_, PyAny>, share: f64) -> PyResult<Self> {
        let v = foreign(values)?;
        let inner = Selection::cumulative_share(&v, share).map_err(errors::sfv)?;
        Ok(Self { inner })
    }

    /// Selected player indices, rank order.
    #[getter]
    fn indices(&self) -> Vec<usize> {
        self.inner.indices().to_vec()
    }

    /// Selected player names, rank order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names().to_vec()
    }

    /// Selected players' values, rank order (non-increasing), shape (k,).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Out1<'py> {
        arrays::from_vec(py, self.inner.values().to_vec())
    }

    /// The selection as a coalition bitmask (bit i = player i selected).
    #[getter]
    fn mask(&self) -> u64 {
        self.inner.coalition().bits()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!("Selection({:?})", self.inner.names())
    }
}

fn parallelism(parallel: bool) -> Parallelism {
    if parallel {
        Parallelism::Rayon
    } else {
        Parallelism::Sequential
    }
}

/// Calls the Python oracle with a coalition's bitmask; `f64` or the Python error.
fn call_oracle(oracle: &Py<PyAny>, coalition: Coalition) -> PyResult<f64> {
    Python::attach(|py| oracle.call1(py, (coalition.bits(),))?.extract::<f64>(py))
}

fn oracle_error(py: Python<'_>, e: OracleError<PyErr>) -> PyErr {
    let message = e.to_string();
    match e {
        OracleError::Invalid(e) => errors::sfv(e),
        OracleError::Failed { source, .. } => {
            let err = errors::SfvError::new_err(message);
            err.set_cause(py, Some(source));
            err
        }
        _ => errors::SfvError::new_err(message),
    }
}

/// Scores each of the 2**M coalitions of ``players`` exactly once with
/// ``oracle(mask) -> float`` and returns the table.
///
/// With ``parallel=True`` the calls run on the rayon pool (the oracle re-acquires the
/// GIL per call, so this helps only an oracle that releases it, e.g. torch training);
/// the table is identical either way. An exception raised by the oracle is re-raised as
/// ``SfvError`` naming the coalition, with the original as ``__cause__``.
#[pyfunction]
#[pyo3(signature = (players, oracle, *, parallel = false))]
pub(crate) fn evaluate_all(
    py: Python<'_>,
    players: Vec<String>,
    oracle: Py<PyAny>,
    parallel: bool,
) -> PyResult<PySubsetScores> {
    let result = py.detach(|| {
        tactile_sfv::try_evaluate_all(players, |c| call_oracle(&oracle, c), parallelism(parallel))
    });
    match result {
        Ok(evaluation) => Ok(PySubsetScores {
            inner: evaluation.into_scores(),
        }),
        Err(e) => Err(oracle_error(py, e)),
    }
}

/// Monte Carlo Shapley values from ``permutations`` seeded random orders (optionally in
/// antithetic pairs), calling ``oracle(mask) -> float`` for each prefix; for games too
/// large to tabulate. Estimates depend only on ``seed`` and ``permutations``.
#[pyfunction]
#[pyo3(signature = (players, oracle, permutations, seed, *, antithetic = false, parallel = false))]
pub(crate) fn sample_permutations(
    py: Python<'_>,
    players: Vec<String>,
    oracle: Py<PyAny>,
    permutations: usize,
    seed: u64,
    antithetic: bool,
    parallel: bool,
) -> PyResult<PySampledShapley> {
    let options = SamplingOptions::new(permutations, seed)
        .antithetic(antithetic)
        .parallelism(parallelism(parallel));
    let result = py.detach(|| {
        tactile_sfv::try_sample_permutations(players, |c| call_oracle(&oracle, c), options)
    });
    match result {
        Ok(inner) => Ok(PySampledShapley { inner }),
        Err(e) => Err(oracle_error(py, e)),
    }
}
