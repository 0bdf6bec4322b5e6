//! The static plan behind tract's [`Runtime`] interface.
//!
//! tract's `State::run` takes the inputs and returns the outputs as
//! `TVec<TValue>`: every run wraps each input and output in a fresh
//! `Arc<Tensor>`. That is the per-run allocation the plan exists to avoid,
//! so the gateway's hot path writes inputs into and reads outputs from the
//! arena directly ([`StaticState::input_mut`], [`StaticState::run`],
//! [`StaticState::output`]). The trait is implemented over that path (a
//! copy in, a run, a copy out) so that anything written against tract's
//! runtimes — its test suites, a client choosing a runtime by name — runs
//! the static plan unchanged.

use std::borrow::Cow;
use std::sync::Arc;

use tract_core::internal::TractErrorContext;
use tract_core::prelude::*;
use tract_core::runtime::{RunOptions, Runnable, Runtime, State};

use crate::error::{RunError, Unsupported, UnsupportedReason};
use crate::{SimdLevel, StaticPlan, StaticState};

/// tract's [`Runtime`] that compiles a model to a [`StaticPlan`].
///
/// `prepare` declutters the model (tract's own runtime optimises it) and
/// compiles it at [`StaticRuntime::level`]; a graph the plan does not cover
/// is refused with the [`Unsupported`](crate::Unsupported) error inside
/// tract's error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StaticRuntime {
    /// The instruction set the kernels are compiled for.
    pub level: SimdLevel,
}

impl Default for StaticRuntime {
    fn default() -> Self {
        StaticRuntime {
            level: SimdLevel::detected(),
        }
    }
}

impl Runtime for StaticRuntime {
    fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed("tactile-static-plan")
    }

    fn check(&self) -> TractResult<()> {
        if self.level.is_available() {
            Ok(())
        } else {
            Err(Unsupported::graph(UnsupportedReason::SimdLevel { level: self.level }).into())
        }
    }

    /// Runs on the calling thread with buffers fixed at compile time, so
    /// `options` (an executor, memory sizing hints) has nothing to tune.
    fn prepare_with_options(
        &self,
        model: TypedModel,
        _options: &RunOptions,
    ) -> TractResult<Box<dyn Runnable>> {
        let model = model.into_decluttered()?;
        let plan = StaticPlan::compile_at(&model, self.level)?;
        Ok(Box::new(StaticRunnable(Arc::new(plan))))
    }
}

/// A shared plan as tract's [`Runnable`].
#[derive(Debug, Clone)]
struct StaticRunnable(Arc<StaticPlan>);

impl Runnable for StaticRunnable {
    fn spawn(&self) -> TractResult<Box<dyn State>> {
        Ok(Box::new(RuntimeState {
            runnable: self.clone(),
            state: self.0.spawn(),
        }))
    }

    fn input_count(&self) -> usize {
        self.0.input_count()
    }

    fn output_count(&self) -> usize {
        self.0.output_count()
    }

    fn input_fact(&self, ix: usize) -> TractResult<&TypedFact> {
        self.0
            .input_facts
            .get(ix)
            .with_context(|| format!("the plan has no input {ix}"))
    }

    fn output_fact(&self, ix: usize) -> TractResult<&TypedFact> {
        self.0
            .output_facts
            .get(ix)
            .with_context(|| format!("the plan has no output {ix}"))
    }

    fn typed_plan(&self) -> Option<&Arc<TypedSimplePlan>> {
        None
    }

    fn typed_model(&self) -> Option<&Arc<TypedModel>> {
        None
    }
}

/// A [`StaticState`] as tract's [`State`].
#[derive(Debug, Clone)]
struct RuntimeState {
    runnable: StaticRunnable,
    state: StaticState,
}

impl State for RuntimeState {
    fn run(&mut self, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let plan = Arc::clone(&self.runnable.0);
        if inputs.len() != plan.input_count() {
            return Err(RunError::InputCount {
                expected: plan.input_count(),
                found: inputs.len(),
            }
            .into());
        }
        for (i, input) in inputs.iter().enumerate() {
            if input.datum_type() != f32::datum_type() || input.shape() != plan.input_shape(i) {
                return Err(RunError::Input {
                    input: i,
                    expected: plan.input_shape(i).to_vec(),
                    found: format!("{:?} {:?}", input.datum_type(), input.shape()),
                }
                .into());
            }
            let data = input
                .as_plain_ram()
                .context("an input not in plain memory")?
                .as_slice::<f32>()?;
            self.state.input_mut(i).copy_from_slice(data);
        }
        self.state.run()?;
        (0..plan.output_count())
            .map(|i| {
                Ok(Tensor::from_shape(plan.output_shape(i), self.state.output(i))?.into_tvalue())
            })
            .collect()
    }

    fn runnable(&self) -> &dyn Runnable {
        &self.runnable
    }
}
