use std::cell::Cell;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::clock::{DeadlineTimer, monotonic_ns, wall_ns};
use crate::config::{Config, RecorderPolicy, WaitStrategy};
use crate::control::{Control, ExitReason};
use crate::direction::Direction;
use crate::events::{EventKind, EventRecord};
use crate::realtime;
use crate::reload::{Reload, build_pair, drop_off_thread, on_threads, poll_reload, spawn_reload};
use crate::service::ServiceManager;
use crate::sink::Sink;
use tactile_signal::Side;

use crate::ipc::{IpcError, create_node, stats_service};
use crate::link::LinkError;
use crate::live::{LiveError, LiveView};
use crate::metrics::{GatewayCounters, PrometheusEndpoint, StatsMessage, StatsSnapshot};
use crate::observers::Observers;
use crate::ports::{Ports, PublisherId};
use crate::predictors::ChainError;
use crate::record::{RecordError, SampleTopic, SessionRecorder};

/// Failures of the gateway, each naming the resource involved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GatewayError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The link to the other site could not be opened.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The live view could not start.
    #[error(transparent)]
    Live(#[from] LiveError),
    /// A predictor could not be built.
    #[error(transparent)]
    Build(#[from] ChainError),
    /// The Prometheus endpoint could not bind.
    #[error("cannot serve Prometheus metrics on {addr}: {source}")]
    Metrics {
        /// The configured address.
        addr: std::net::SocketAddr,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The deadline timer or the WaitSet failed.
    #[error("event loop: {0}")]
    EventLoop(String),
    /// The recorder failed and `recording.on-failure` is `exit`.
    #[error("recording failed (recording.on-failure = \"exit\"): {0}")]
    RecorderFailed(String),
    /// A signal handler could not be installed.
    #[error("cannot install the {signal} handler: {source}")]
    Signal {
        /// Which signal.
        signal: &'static str,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// What a finished gateway reports.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Why it stopped.
    pub reason: ExitReason,
    /// Final statistics.
    pub stats: StatsSnapshot,
    /// Recording files written.
    pub recordings: Vec<PathBuf>,
    /// Records dropped because the recorder could not keep up.
    pub records_dropped: u64,
}

/// The running gateway: iceoryx2 ports and the link, both directions,
/// recording, metrics.
pub struct Gateway {
    ports: Ports,
    state: State,
}

struct State {
    config: Config,
    node: Node<ipc::Service>,
    directions: [Direction; 2],
    stats_publisher: Publisher<ipc::Service, StatsMessage, ()>,
    observers: Observers,
    prometheus: Option<PrometheusEndpoint>,
    start_ns: u64,
    wall_offset_ns: i128,
    publish_errors: [u64; 2],
    reload_failures: u64,
    recorder_failure_seen: bool,
    publishers: [Option<PublisherId>; 2],
    publisher_changes: [u64; 2],
    stale_nodes_cleaned: u64,
    service: ServiceManager,
}

impl std::fmt::Debug for Gateway {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gateway")
            .field("node", &self.state.config.node_name)
            .field("directions", &self.state.directions)
            .finish_non_exhaustive()
    }
}

impl Gateway {
    /// Opens every resource; nothing is forwarded until [`Gateway::run`].
    pub fn start(config: &Config) -> Result<Gateway, GatewayError> {
        // Threads created from here on (the GP's refit thread, the recorder,
        // the metrics server) inherit the worker CPUs; `run` moves the
        // forwarding loop to its own.
        realtime::pin_current_thread(&config.realtime.worker_cpus, "gateway's workers");
        let [op, rb] = on_threads(config, build_pair(config)?)?;
        let (node, stale_nodes_cleaned, failed) = create_node(&config.node_name)?;
        // Installs iceoryx2's SIGINT/SIGTERM handler now rather than at the
        // first loop check, so an early SIGTERM still shuts down cleanly.
        let _ = node.wait(Duration::ZERO);
        if stale_nodes_cleaned + failed > 0 {
            tracing::warn!(
                "removed the stale iceoryx2 resources of {stale_nodes_cleaned} dead nodes ({failed} could not be cleaned)"
            );
        } else {
            tracing::info!("no stale iceoryx2 resources of 0 dead nodes to remove");
        }
        let ports = Ports::open(&node, config)?;
        let stats_publisher = stats_service(&node, &config.services.stats)?
            .publisher_builder()
            .create()
            .map_err(|e| IpcError::Service {
                service: config.services.stats.clone(),
                message: format!("{e:?}"),
            })?;
        let recording = match &config.recording {
            Some(r) => Some(SessionRecorder::start(
                r,
                "gatewayd",
                channel_names(config),
            )?),
            None => None,
        };
        let live = match &config.live {
            Some(l) => Some(LiveView::start(l, &channel_names(config))?),
            None => None,
        };
        let prometheus = match config.metrics.prometheus {
            Some(addr) => Some(
                PrometheusEndpoint::start(addr)
                    .map_err(|source| GatewayError::Metrics { addr, source })?,
            ),
            None => None,
        };
        let start_ns = monotonic_ns();
        let wall_offset_ns = i128::from(wall_ns()) - i128::from(monotonic_ns());
        Ok(Gateway {
            ports,
            state: State {
                directions: [
                    Direction::new(config.operator.params.clone(), op),
                    Direction::new(config.robot.params.clone(), rb),
                ],
                config: config.clone(),
                node,
                stats_publisher,
                observers: Observers { recording, live },
                prometheus,
                start_ns,
                wall_offset_ns,
                publish_errors: [0; 2],
                reload_failures: 0,
                recorder_failure_seen: false,
                publishers: [None; 2],
                publisher_changes: [0; 2],
                stale_nodes_cleaned,
                service: ServiceManager::from_env(),
            },
        })
    }

    /// Dead nodes whose resources were removed at start.
    pub fn stale_nodes_cleaned(&self) -> u64 {
        self.state.stale_nodes_cleaned
    }

    /// The address the Prometheus endpoint is bound to.
    pub fn prometheus_addr(&self) -> Option<std::net::SocketAddr> {
        self.state.prometheus.as_ref().map(PrometheusEndpoint::addr)
    }

    /// Current statistics.
    pub fn snapshot(&self) -> StatsSnapshot {
        StatsSnapshot::of(
            monotonic_ns().saturating_sub(self.state.start_ns),
            self.state.counters(&self.ports),
            &self.state.directions,
        )
    }

    /// Forwards until SIGINT/SIGTERM or [`Control::request_stop`]. `on_stats`
    /// sees every periodic snapshot.
    pub fn run(
        &mut self,
        control: &Control,
        on_stats: &mut dyn FnMut(&StatsSnapshot),
    ) -> Result<ExitReason, GatewayError> {
        let mut house = Housekeeping::new(&self.state.config);
        realtime::enter_forwarding_thread(&self.state.config.realtime);
        // Services are up and the predictors built (bundles loaded, their
        // golden cases replayed) by `start`: from here the gateway serves.
        self.state.service.ready();
        let reason = match self.state.config.wait {
            WaitStrategy::Spin => self
                .state
                .run_spin(&self.ports, control, &mut house, on_stats),
            WaitStrategy::Event => self
                .state
                .run_event(&self.ports, control, &mut house, on_stats),
        };
        self.state.service.stopping();
        reason
    }

    /// Publishes and records the final statistics, finishes the recording and
    /// releases the iceoryx2 resources.
    pub fn finish(self, reason: ExitReason) -> Result<Summary, GatewayError> {
        let Gateway { ports, mut state } = self;
        let now = monotonic_ns();
        let stats = state.publish_stats(&ports, now)?;
        drop(ports);
        let records_dropped = state
            .observers
            .recording
            .as_ref()
            .map_or(0, SessionRecorder::dropped);
        let keep_forwarding = state.config.recording.as_ref().map(|r| r.on_failure)
            == Some(RecorderPolicy::KeepForwarding);
        let recordings = match state
            .observers
            .recording
            .take()
            .map(SessionRecorder::finish)
        {
            Some(Ok(files)) => files,
            // Reported when it happened; the policy says the gateway runs on.
            Some(Err(e)) if keep_forwarding => {
                tracing::error!("the recording is incomplete: {e}");
                Vec::new()
            }
            Some(Err(e)) => return Err(e.into()),
            None => Vec::new(),
        };
        Ok(Summary {
            reason,
            stats,
            recordings,
            records_dropped,
        })
    }
}

impl State {
    fn counters(&self, ports: &Ports) -> GatewayCounters {
        let recorder = self.observers.recording.as_ref();
        GatewayCounters {
            publish_errors: self.publish_errors,
            records_dropped: recorder.map_or(0, SessionRecorder::dropped),
            recorder_failed: u64::from(recorder.is_some_and(|r| r.failure().is_some())),
            reload_failures: self.reload_failures,
            publisher_changes: self.publisher_changes,
            link: ports.link_counters(),
            live_dropped: self.observers.live.as_ref().map_or(0, LiveView::dropped),
            live_clients: self.observers.live.as_ref().map_or(0, LiveView::clients),
        }
    }

    /// Direction `index` and its outlets; `None` for a direction relayed
    /// onto the link (the other site predicts it).
    fn sink<'a>(
        &'a mut self,
        ports: &'a Ports,
        index: usize,
    ) -> Option<(&'a mut Direction, Sink<'a>)> {
        let side = self.directions[index].side();
        Some((
            &mut self.directions[index],
            Sink {
                tx: ports.output(index)?,
                observers: &self.observers,
                side,
                wall_offset_ns: self.wall_offset_ns,
                publish_errors: &mut self.publish_errors[index],
            },
        ))
    }

    /// Takes at most [`DRAIN_BUDGET`] samples from input `index`; returns
    /// whether the budget ran out (more may be queued).
    fn drain(&mut self, ports: &Ports, index: usize) -> Result<bool, GatewayError> {
        for _ in 0..DRAIN_BUDGET {
            let Some((sample, publisher)) = ports.receive(index)? else {
                return Ok(false);
            };
            let now = monotonic_ns();
            self.note_publisher(index, publisher, now);
            let wall = self.wall(now);
            match self.sink(ports, index) {
                Some((dir, mut sink)) => {
                    let before = dir.metrics().counters.forwarded;
                    dir.on_sample(now, &sample, &mut sink);
                    if dir.metrics().counters.forwarded > before {
                        dir.record_forward_ns(monotonic_ns().saturating_sub(now));
                    }
                }
                None => {
                    let topic = SampleTopic::new(SIDES[index], true);
                    self.observers.sample(topic, wall, &sample);
                    ports.relay(&sample);
                }
            }
        }
        Ok(true)
    }

    /// Tracks the publisher of input `index` (on iceoryx2 or across the
    /// link): the first, then every change (a restarted peer or site, or a
    /// second publisher interleaving),
    /// counted each time, logged and recorded on /events at the first and
    /// at powers of two, so that two publishers alternating cannot flood
    /// the log.
    fn note_publisher(&mut self, index: usize, publisher: PublisherId, now: u64) {
        let known = &mut self.publishers[index];
        if *known == Some(publisher) {
            return;
        }
        let previous = known.replace(publisher);
        let changes = &mut self.publisher_changes[index];
        if previous.is_some() {
            *changes += 1;
        }
        if previous.is_none() || changes.is_power_of_two() {
            let side = SIDES[index].name();
            let id = publisher.to_string();
            if previous.is_some() {
                tracing::warn!(
                    side,
                    publisher = %id,
                    changes = *changes,
                    "input sample from a new publisher"
                );
            }
            let event = EventRecord {
                publisher: Some(id),
                previous: previous.map(|p| p.to_string()),
                changes: Some(*changes),
                ..EventRecord::new(EventKind::InputPublisher, SIDES[index], self.wall(now))
            };
            self.observers.event(&event);
        }
    }

    /// Both inputs, each within its budget; whether either has more queued.
    fn drain_both(&mut self, ports: &Ports) -> Result<bool, GatewayError> {
        let operator = self.drain(ports, 0)?;
        let robot = self.drain(ports, 1)?;
        Ok(operator || robot)
    }

    /// Resolves both directions' deadlines, then hands their predictors'
    /// work over: every output of this round is out before any wake-up.
    fn poll(&mut self, ports: &Ports, now: u64) {
        for i in 0..2 {
            if let Some((dir, mut sink)) = self.sink(ports, i) {
                dir.poll(now, &mut sink);
            }
        }
        for dir in &mut self.directions {
            dir.flush_predictor();
        }
    }

    fn run_spin(
        &mut self,
        ports: &Ports,
        control: &Control,
        house: &mut Housekeeping,
        on_stats: &mut dyn FnMut(&StatsSnapshot),
    ) -> Result<ExitReason, GatewayError> {
        loop {
            self.drain_both(ports)?;
            let now = monotonic_ns();
            self.poll(ports, now);
            if now >= house.next_check_ns {
                if let Some(reason) = self.housekeeping(ports, now, control, house, on_stats)? {
                    return Ok(reason);
                }
                house.next_check_ns = now + 1_000_000;
            }
            std::hint::spin_loop();
        }
    }

    /// The earliest time a direction must act (a deadline, a reorder wait,
    /// the stream timeout).
    fn next_deadline_ns(&self) -> Option<u64> {
        [
            self.directions[0].next_wakeup_ns(),
            self.directions[1].next_wakeup_ns(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// Event mode, woken `lead` ahead: busy-waits (still taking samples)
    /// until the next deadline passes, unless an arrival moves it further
    /// than `lead` away. An event wake-up costs tens of µs
    /// (docs/performance.md); spinning the last `lead` µs instead makes a
    /// miss cost what it costs in spin mode, for at most `lead` of CPU per
    /// deadline that comes that close.
    fn spin_to_deadline(&mut self, ports: &Ports, lead: u64) -> Result<(), GatewayError> {
        if lead == 0 {
            return Ok(());
        }
        loop {
            let now = monotonic_ns();
            match self.next_deadline_ns() {
                Some(next) if next > now && next <= now + lead => {}
                _ => return Ok(()),
            }
            std::hint::spin_loop();
            self.drain_both(ports)?;
        }
    }

    fn run_event(
        &mut self,
        ports: &Ports,
        control: &Control,
        house: &mut Housekeeping,
        on_stats: &mut dyn FnMut(&StatsSnapshot),
    ) -> Result<ExitReason, GatewayError> {
        let loop_error =
            |what: &str, e: &dyn std::fmt::Debug| GatewayError::EventLoop(format!("{what}: {e:?}"));
        let timer = DeadlineTimer::new().map_err(|e| loop_error("timerfd", &e))?;
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| loop_error("WaitSet", &e))?;
        // Held for their attachment; a wake-up from any of them means
        // "look at the queues", which every iteration does.
        let mut inputs = Vec::with_capacity(3);
        for listener in ports.listeners() {
            inputs.push(
                waitset
                    .attach_notification(listener)
                    .map_err(|e| loop_error("attach", &e))?,
            );
        }
        if let Some(wakeup) = ports.link_wakeup() {
            inputs.push(
                waitset
                    .attach_notification(wakeup)
                    .map_err(|e| loop_error("attach", &e))?,
            );
        }
        let gt = waitset
            .attach_notification(&timer)
            .map_err(|e| loop_error("attach", &e))?;
        let lead = self.config.deadline_lead_ns;
        let mut backlog = false;
        loop {
            let now = monotonic_ns();
            let wake = self.next_deadline_ns().map_or(house.next_check_ns, |d| {
                d.saturating_sub(lead).min(house.next_check_ns)
            });
            // Samples left queued by the budget: no sleep, straight back to them.
            let wake = if backlog { now } else { wake };
            timer
                .arm(wake.max(now + 1))
                .map_err(|e| loop_error("timerfd_settime", &e))?;
            let fired = Cell::new(false);
            let result = waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(&gt) {
                            fired.set(true);
                        }
                        CallbackProgression::Continue
                    },
                    Duration::from_millis(100),
                )
                .map_err(|e| loop_error("WaitSet wait", &e))?;
            match result {
                WaitSetRunResult::TerminationRequest => return Ok(ExitReason::Signal),
                // A SIGHUP interrupts the wait as SIGINT does; its handler has
                // set the reload flag already, and the housekeeping below
                // reloads. Any other interruption is a stop.
                WaitSetRunResult::Interrupt if !control.reload.load(Ordering::Relaxed) => {
                    return Ok(ExitReason::Signal);
                }
                _ => {}
            }
            if fired.get() {
                timer.acknowledge();
            }
            ports.drain_events();
            backlog = self.drain_both(ports)?;
            self.spin_to_deadline(ports, lead)?;
            let now = monotonic_ns();
            self.poll(ports, now);
            if now >= house.next_check_ns {
                if let Some(reason) = self.housekeeping(ports, now, control, house, on_stats)? {
                    return Ok(reason);
                }
                house.next_check_ns = now + 10_000_000;
            }
        }
    }

    fn housekeeping(
        &mut self,
        ports: &Ports,
        now: u64,
        control: &Control,
        house: &mut Housekeeping,
        on_stats: &mut dyn FnMut(&StatsSnapshot),
    ) -> Result<Option<ExitReason>, GatewayError> {
        if self.node.wait(Duration::ZERO).is_err() {
            return Ok(Some(ExitReason::Signal));
        }
        if control.stop.load(Ordering::Relaxed) {
            return Ok(Some(ExitReason::Requested));
        }
        if let Some(failure) = self
            .observers
            .recording
            .as_ref()
            .and_then(SessionRecorder::failure)
            && !self.recorder_failure_seen
        {
            // The writer thread logged the error when it happened.
            self.recorder_failure_seen = true;
            if self.config.recording.as_ref().map(|r| r.on_failure) == Some(RecorderPolicy::Exit) {
                return Err(GatewayError::RecorderFailed(failure));
            }
            tracing::warn!(
                "forwarding goes on without a recording (recording.on-failure = \"keep-forwarding\")"
            );
        }
        self.service.tick(now);
        if control.reload.swap(false, Ordering::Relaxed) {
            tracing::info!("SIGHUP: rebuilding predictors");
            self.service.reloading();
            let replays = [self.directions[0].replay(), self.directions[1].replay()];
            house.reload = Some(spawn_reload(&self.config, replays));
        }
        let workers = &self.config.realtime.worker_cpus;
        match poll_reload(&mut house.reload, &self.directions, workers) {
            Some(Ok(([op, rb], replays))) => {
                let mut old = Vec::with_capacity(2);
                for (i, p) in [op, rb].into_iter().enumerate() {
                    match self.sink(ports, i) {
                        Some((dir, mut sink)) => {
                            old.push(dir.swap_predictor(p, &replays[i], now, &mut sink));
                        }
                        None => old.push(p),
                    }
                }
                drop_off_thread(old, self.config.realtime.worker_cpus.clone());
                self.service.ready();
            }
            Some(Err(why)) => {
                tracing::error!("{why}");
                self.reload_failures += 1;
                self.service.ready();
            }
            None => {}
        }
        if now >= house.next_presence_ns {
            house.next_presence_ns = now + PRESENCE_INTERVAL_NS;
            ports.update_presence(&self.node);
        }
        if now >= house.next_stats_ns {
            house.next_stats_ns = now + house.stats_ns;
            let snapshot = self.publish_stats(ports, now)?;
            if now >= house.next_log_ns {
                house.next_log_ns = now + house.log_ns;
                // A relayed direction is the other site's to report.
                for (i, d) in snapshot.directions.iter().enumerate() {
                    if ports.output(i).is_some() {
                        tracing::info!("{}", d.summary_line());
                    }
                }
                if ports.has_link() {
                    tracing::info!("{}", snapshot.gateway.link.summary_line());
                }
            }
            on_stats(&snapshot);
        }
        Ok(None)
    }

    fn publish_stats(&mut self, ports: &Ports, now: u64) -> Result<StatsSnapshot, GatewayError> {
        let snapshot = StatsSnapshot::of(
            now.saturating_sub(self.start_ns),
            self.counters(ports),
            &self.directions,
        );
        let message = snapshot.wire(&self.directions);
        self.directions
            .iter_mut()
            .for_each(Direction::start_stats_interval);
        if let Ok(slot) = self.stats_publisher.loan_uninit() {
            let _ = slot.write_payload(message).send();
        }
        self.observers.stats(self.wall(now), &snapshot);
        if let Some(p) = &self.prometheus {
            p.update(snapshot.prometheus());
        }
        Ok(snapshot)
    }

    fn wall(&self, now: u64) -> u64 {
        (i128::from(now) + self.wall_offset_ns).max(0) as u64
    }
}

/// Samples taken from one input per loop iteration at most: a flooding
/// publisher on one side cannot hold the loop away from the other side's
/// deadlines, the stream timeouts or the signal checks. A real stream
/// delivers one sample per period, so the budget only binds a flood (or a
/// backlog after a stall, which then drains over a few iterations).
const DRAIN_BUDGET: usize = 64;

/// How often presence crosses the link: a peer that joins at one site is
/// seen at the other within a tenth of a second (plus the link's latency).
const PRESENCE_INTERVAL_NS: u64 = 100_000_000;

const SIDES: [Side; 2] = [Side::Operator, Side::Robot];

/// The operator's then the robot's channel names, for the observers' labels.
fn channel_names(config: &Config) -> [Vec<String>; 2] {
    SIDES.map(|side| {
        let schema = &config.direction(side).params.schema;
        schema.channels.iter().map(|c| c.name.clone()).collect()
    })
}

struct Housekeeping {
    next_check_ns: u64,
    next_stats_ns: u64,
    next_log_ns: u64,
    next_presence_ns: u64,
    stats_ns: u64,
    log_ns: u64,
    reload: Option<Reload>,
}

impl Housekeeping {
    fn new(config: &Config) -> Housekeeping {
        let now = monotonic_ns();
        let stats_ns = config.metrics.stats_interval.as_nanos() as u64;
        let log_ns = config.metrics.log_interval.as_nanos() as u64;
        Housekeeping {
            next_check_ns: now,
            next_stats_ns: now + stats_ns,
            next_log_ns: now + log_ns,
            next_presence_ns: now,
            stats_ns,
            log_ns,
            reload: None,
        }
    }
}
