//! SIGHUP reloads: the predictors rebuilt from the config (bundles re-read
//! from disk) and fed the recent outputs on a thread of their own, so the
//! forwarding loop only swaps them in at a sample boundary.

use std::sync::mpsc::{Receiver, TryRecvError};

use tactile_predictor::{
    BuildError, DEFAULT_RESIDUAL_WINDOW, Predictor, ThreadedPredictor, ZeroOrderHold,
};

use crate::config::{Config, DirectionConfig};
use crate::direction::{Direction, Replay, SWAP_CATCH_UP};
use crate::predictors::{ChainError, build};
use crate::realtime;

/// Both directions' predictors, operator then robot. A direction relayed
/// to the other site never predicts here (that site does): it gets the
/// hold, so that no bundle is loaded and no GP refits for it.
pub(crate) fn build_pair(config: &Config) -> Result<[Box<dyn Predictor>; 2], ChainError> {
    let side = |direction: &DirectionConfig| -> Result<Box<dyn Predictor>, ChainError> {
        let schema = &direction.params.schema;
        if !config.relayed_over_link(schema.side) {
            return build(direction);
        }
        ZeroOrderHold::new(schema.len(), DEFAULT_RESIDUAL_WINDOW)
            .map(|p| Box::new(p) as Box<dyn Predictor>)
            .map_err(|source| refused(direction, source))
    };
    Ok([side(&config.operator)?, side(&config.robot)?])
}

/// With `predictor-thread`, moves each predicting direction's predictor to
/// a thread of its own. Called on a thread in the worker set, which the new
/// threads inherit, and after a replay was fed: the thread's queue holds a
/// few seconds of calls, less than a long replay.
pub(crate) fn on_threads(
    config: &Config,
    pair: [Box<dyn Predictor>; 2],
) -> Result<[Box<dyn Predictor>; 2], ChainError> {
    if !config.realtime.predictor_thread {
        return Ok(pair);
    }
    let [op, rb] = pair;
    let spawn = |direction: &DirectionConfig, p: Box<dyn Predictor>| {
        if config.relayed_over_link(direction.params.schema.side) {
            return Ok(p);
        }
        // Thread names are cut at 15 bytes: "pred-operator" fits.
        let name = format!("pred-{}", direction.params.schema.side.name());
        ThreadedPredictor::spawn(p, &name)
            .map(|p| Box::new(p) as Box<dyn Predictor>)
            .map_err(|source| refused(direction, source))
    };
    Ok([spawn(&config.operator, op)?, spawn(&config.robot, rb)?])
}

fn refused(direction: &DirectionConfig, source: BuildError) -> ChainError {
    ChainError::Predictor {
        side: direction.params.schema.side.name().to_owned(),
        source: Box::new(source),
    }
}

/// Predictors rebuilt and fed the recent outputs off the forwarding thread
/// on SIGHUP, with the outputs they were fed.
pub(crate) type Rebuilt = Result<Ready, ChainError>;

/// Both directions' new predictors and the outputs they were fed.
pub(crate) type Ready = ([Box<dyn Predictor>; 2], [Replay; 2]);

/// A reload in progress: its answer, its thread (joined for the panic
/// message when it ends without one), and the catch-up rounds it has had.
pub(crate) struct Reload {
    pub(crate) rx: Receiver<Rebuilt>,
    pub(crate) thread: std::thread::JoinHandle<()>,
    pub(crate) rounds: u32,
}

/// Catch-up rounds on the reload thread before the swap takes whatever is
/// left: each round feeds what was published during the previous one, so
/// the backlog shrinks by the ratio of feeding to publishing (about 50x for
/// a network chain) and two rounds are the norm.
const MAX_CATCH_UP_ROUNDS: u32 = 4;

pub(crate) fn spawn_reload(config: &Config, replays: [Replay; 2]) -> Reload {
    let (tx, rx) = std::sync::mpsc::channel();
    let config = config.clone();
    let thread = std::thread::spawn(move || {
        realtime::pin_current_thread(&config.realtime.worker_cpus, "reload thread");
        let built = build_pair(&config).and_then(|mut pair| {
            for (p, r) in pair.iter_mut().zip(&replays) {
                r.feed(p.as_mut());
            }
            Ok((on_threads(&config, pair)?, replays))
        });
        let _ = tx.send(built);
    });
    Reload {
        rx,
        thread,
        rounds: 0,
    }
}

/// Where a reload in progress stands: `None` while it runs (a catch-up
/// round started here counts as running); the predictors and their replays
/// once they are ready to swap in; the reason when it failed. Either answer
/// ends the reload (`reload` becomes `None`).
pub(crate) fn poll_reload(
    reload: &mut Option<Reload>,
    directions: &[Direction; 2],
    workers: &[usize],
) -> Option<Result<Ready, String>> {
    let r = reload.as_ref()?;
    let answer = match r.rx.try_recv() {
        Err(TryRecvError::Empty) => return None,
        Ok(Ok((pair, replays)))
            if r.rounds < MAX_CATCH_UP_ROUNDS
                && (0..2).any(|i| directions[i].catch_up(&replays[i]) > SWAP_CATCH_UP) =>
        {
            // Too much was published while it was built to feed on the forwarding thread.
            let since = [
                directions[0].replay_since(&replays[0]),
                directions[1].replay_since(&replays[1]),
            ];
            *reload = Some(spawn_catch_up(pair, since, workers.to_vec(), r.rounds + 1));
            return None;
        }
        Ok(Ok(ready)) => Ok(ready),
        Ok(Err(e)) => Err(format!(
            "reload failed, keeping the running predictors: {e}"
        )),
        // The thread ended without an answer: it panicked.
        Err(TryRecvError::Disconnected) => {
            let why = reload
                .take()
                .and_then(|r| r.thread.join().err())
                .map(panic_message)
                .unwrap_or_default();
            Err(format!(
                "reload thread panicked, keeping the running predictors: {why}"
            ))
        }
    };
    *reload = None;
    Some(answer)
}

/// Drops the predictors a swap replaced on a thread of their own: dropping
/// a GP waits for its refit thread, which the forwarding loop must not.
pub(crate) fn drop_off_thread(old: Vec<Box<dyn Predictor>>, workers: Vec<usize>) {
    std::thread::spawn(move || {
        realtime::pin_current_thread(&workers, "predictor drop thread");
        drop(old);
    });
}

/// Another round: feeds `pair` the outputs published since they were last
/// fed (`replays`, from [`crate::Direction::replay_since`]) off the
/// forwarding thread, and answers as [`spawn_reload`] does.
fn spawn_catch_up(
    mut pair: [Box<dyn Predictor>; 2],
    replays: [Replay; 2],
    workers: Vec<usize>,
    rounds: u32,
) -> Reload {
    let (tx, rx) = std::sync::mpsc::channel();
    let thread = std::thread::spawn(move || {
        realtime::pin_current_thread(&workers, "reload thread");
        for (p, r) in pair.iter_mut().zip(&replays) {
            r.feed(p.as_mut());
        }
        let _ = tx.send(Ok((pair, replays)));
    });
    Reload { rx, thread, rounds }
}

/// The text a panic carried, if it was a string.
pub(crate) fn panic_message(payload: Box<dyn std::any::Any + Send>) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a non-string panic".to_owned())
}

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::time::{Duration, Instant};

    use tactile_predictor::{BuildError, ZeroOrderHold};

    use super::*;

    fn directions() -> [Direction; 2] {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../edge.toml");
        let c = Config::load(&shipped).expect("the shipped edge.toml");
        [&c.operator, &c.robot].map(|d| {
            let n = d.params.schema.len();
            Direction::new(
                d.params.clone(),
                Box::new(ZeroOrderHold::new(n, 8).unwrap()),
            )
        })
    }

    fn answering(answer: impl FnOnce() -> Rebuilt + Send + 'static) -> Option<Reload> {
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let _ = tx.send(answer());
        });
        Some(Reload {
            rx,
            thread,
            rounds: 0,
        })
    }

    /// Polls until the reload answers (or 10 s pass).
    fn answer(reload: &mut Option<Reload>, d: &[Direction; 2]) -> Option<Result<Ready, String>> {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if let Some(a) = poll_reload(reload, d, &[]) {
                return Some(a);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    #[test]
    fn a_reload_thread_that_panics_is_a_failure_naming_the_panic_and_ends_the_reload() {
        let d = directions();
        let mut reload = answering(|| panic!("bundle exploded"));
        let why = answer(&mut reload, &d)
            .expect("an answer")
            .map(drop)
            .unwrap_err();
        assert!(
            why.contains("panicked") && why.contains("bundle exploded"),
            "{why}"
        );
        assert!(reload.is_none());
        assert!(poll_reload(&mut reload, &d, &[]).is_none());
    }

    #[test]
    fn a_build_that_fails_is_a_failure_naming_the_field_and_ends_the_reload() {
        let d = directions();
        let mut reload = answering(|| {
            Err(ChainError::Predictor {
                side: "robot".into(),
                source: Box::new(BuildError::Config {
                    field: "members[0].bundle".into(),
                    message: "gone".into(),
                }),
            })
        });
        let why = answer(&mut reload, &d)
            .expect("an answer")
            .map(drop)
            .unwrap_err();
        assert!(
            why.contains("reload failed") && why.contains("robot.predictor"),
            "{why}"
        );
        assert!(reload.is_none());
    }

    #[test]
    fn predictors_with_nothing_to_catch_up_are_ready_at_once() {
        let d = directions();
        let replays = [d[0].replay(), d[1].replay()];
        let mut reload = answering(move || {
            let pair: [Box<dyn Predictor>; 2] = [
                Box::new(ZeroOrderHold::new(9, 8).unwrap()),
                Box::new(ZeroOrderHold::new(9, 8).unwrap()),
            ];
            Ok((pair, replays))
        });
        assert!(matches!(answer(&mut reload, &d), Some(Ok(_))));
        assert!(reload.is_none());
    }
}
