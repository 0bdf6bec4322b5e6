//! The human summary `gatewayd --check-config` prints: every setting that
//! shapes the run, with its unit, and each predictor chain as it will run.

use std::fmt::{self, Write as _};

use tactile_predictor::{GpSpec, GpTarget, PredictorSpec, RefitMode, Selection, VarianceBound};

use super::{Config, DirectionConfig, WaitStrategy};

fn us(ns: u64) -> String {
    format!("{} us", ns as f64 / 1e3)
}

fn ms(ns: u64) -> String {
    format!("{} ms", ns as f64 / 1e6)
}

impl Config {
    /// A multi-line description of the configuration, for people.
    pub fn summary(&self) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = self.write_summary(&mut out);
        out
    }

    fn write_summary(&self, out: &mut String) -> fmt::Result {
        writeln!(out, "config {} is valid", self.source.display())?;
        writeln!(out)?;
        let wait = match self.wait {
            WaitStrategy::Spin => "spin (busy-polls one core)".to_owned(),
            WaitStrategy::Event if self.deadline_lead_ns == 0 => {
                "event (sleeps until a sample or the deadline)".to_owned()
            }
            WaitStrategy::Event => format!(
                "event (sleeps until a sample, or {} before a deadline, then spins to it)",
                us(self.deadline_lead_ns)
            ),
        };
        writeln!(out, "gateway    node `{}`, wait {wait}", self.node_name)?;
        let s = &self.operator.params.stream;
        writeln!(
            out,
            "streams    period {}, deadline slack {}, stream lost after {} of silence",
            us(s.period_ns),
            us(s.slack_ns),
            ms(s.stream_timeout_ns)
        )?;
        writeln!(
            out,
            "           reorder up to {} samples, score window {} outputs, new session after a jump of more than {}",
            s.reorder_capacity, s.score_window, s.resync_gap
        )?;
        writeln!(
            out,
            "           arrival anchor re-estimated every {} arrivals; late samples {}; predict ahead {}; predictor thread {}",
            s.anchor_window,
            if s.forward_late {
                "forwarded (flagged late) after their substitute"
            } else {
                "scored, not forwarded"
            },
            if s.predict_ahead { "on" } else { "off" },
            if self.realtime.predictor_thread {
                "per direction"
            } else {
                "off (the forwarding thread predicts)"
            }
        )?;
        let v = &self.services;
        writeln!(
            out,
            "services   operator `{}` -> `{}`",
            v.operator_in, v.operator_out
        )?;
        writeln!(
            out,
            "           robot    `{}` -> `{}`",
            v.robot_in, v.robot_out
        )?;
        writeln!(
            out,
            "           stats    `{}`; subscriber queues {} samples",
            v.stats, v.subscriber_buffer
        )?;
        for (title, d) in [
            ("operator -> robot", &self.operator),
            ("robot -> operator", &self.robot),
        ] {
            writeln!(out)?;
            writeln!(out, "{title}")?;
            write_direction(out, d)?;
        }
        writeln!(out)?;
        match &self.recording {
            Some(r) => writeln!(
                out,
                "recording  to {} (new file after {} MB or {} s, flushed every {}, {} records queued at most)",
                r.directory.display(),
                r.rotate_size_bytes as f64 / 1e6,
                r.rotate_interval.as_secs_f64(),
                ms(r.flush_interval.as_nanos() as u64),
                r.queue_capacity
            )?,
            None => writeln!(out, "recording  off")?,
        }
        let m = &self.metrics;
        writeln!(
            out,
            "metrics    stats every {}, log line every {} s, prometheus {}",
            ms(m.stats_interval.as_nanos() as u64),
            m.log_interval.as_secs_f64(),
            m.prometheus
                .map_or("off".to_owned(), |a| format!("on http://{a}/metrics"))
        )?;
        match &self.live {
            None => writeln!(out, "live       off")?,
            Some(l) => writeln!(
                out,
                "live       Foxglove WebSocket on ws://{}, sample topics at {} Hz, queue {}",
                l.listen, l.rate_hz, l.queue_capacity
            )?,
        }
        match &self.link {
            None => writeln!(out, "link       off: both peers on this host (iceoryx2)")?,
            Some(l) => {
                let here = l.remote.opposite();
                writeln!(
                    out,
                    "link       Zenoh {:?}, listen [{}], connect [{}], TLS {}, {} transport",
                    l.mode,
                    l.listen.join(", "),
                    l.connect.join(", "),
                    l.tls.as_ref().map_or("off".to_owned(), |t| format!(
                        "mutual, CA {}",
                        t.root_ca.display()
                    )),
                    if l.low_latency {
                        "low-latency"
                    } else {
                        "default"
                    }
                )?;
                writeln!(
                    out,
                    "           {} at the other site: its samples arrive on `{}` and are predicted here; \
                     {} samples are relayed unpredicted onto `{}`",
                    l.remote.name(),
                    l.key(l.remote),
                    here.name(),
                    l.key(here)
                )?;
            }
        }
        let d = &self.demo;
        writeln!(
            out,
            "demo       {} s of `{}` (seed {}), loss {}, bursts start {} / mean {} samples, delay {} us, jitter {} us",
            d.duration.as_secs_f64(),
            d.trace,
            d.seed,
            d.loss,
            d.burst_start,
            d.burst_length,
            d.delay_us,
            d.jitter_us
        )
    }
}

fn write_direction(out: &mut String, d: &DirectionConfig) -> fmt::Result {
    let p = &d.params;
    let channels: Vec<String> = p
        .schema
        .channels
        .iter()
        .map(|c| format!("{} [{}]", c.name, c.unit))
        .collect();
    writeln!(
        out,
        "  schema     {} channels: {}",
        channels.len(),
        channels.join(", ")
    )?;
    write!(out, "  predictor  ")?;
    write_spec(out, &d.predictor, "             ")?;
    let safety = &p.safety;
    writeln!(
        out,
        "  safety     hold after {} substitutes in a row (budget restored by {} real samples in a row), a variance above {} or a failed or non-finite prediction; held force reaches 0 after {}, release ramps back over {}",
        safety.max_predictions,
        safety.recover_samples,
        safety.variance_limit,
        ms(safety.force_ramp_ns),
        ms(safety.release_ramp_ns)
    )?;
    let pairs = |values: &[f64]| -> String {
        p.schema
            .channels
            .iter()
            .zip(values)
            .map(|(c, v)| format!("{} {v}", c.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let envelope = p
        .schema
        .channels
        .iter()
        .zip(&safety.envelope)
        .map(|(c, e)| format!("{} [{}, {}] step {}", c.name, e.min, e.max, e.max_step))
        .collect::<Vec<_>>()
        .join(", ");
    writeln!(out, "  envelope   {envelope}")?;
    writeln!(out, "  acc_range  scale {}", pairs(&p.accuracy_range))
}

fn write_spec(out: &mut String, spec: &PredictorSpec, indent: &str) -> fmt::Result {
    match spec {
        PredictorSpec::Chain {
            members,
            variance_bound,
            select,
            half_life,
            ..
        } => {
            let gate = match variance_bound {
                VarianceBound::Scalar(b) if *b == f64::MAX => "no variance gate".to_owned(),
                VarianceBound::Scalar(b) => {
                    format!("a member whose variance exceeds {b} falls through")
                }
                VarianceBound::PerChannel(b) => {
                    format!("a member whose variance exceeds {b:?} (per channel) falls through")
                }
            };
            match select {
                Selection::LowestError => writeln!(
                    out,
                    "chain, per channel the member with the lowest recent error \
                     (half-life {half_life} substitutes); {gate}"
                )?,
                Selection::InverseError => writeln!(
                    out,
                    "chain, per channel the inverse-error weighted mean of the members \
                     near the lowest recent error (half-life {half_life} substitutes); {gate}"
                )?,
                Selection::Stacked => writeln!(
                    out,
                    "chain, per channel the members' combination about the last one fitted \
                     to the late truths, toward the lowest recent error (half-life \
                     {half_life} substitutes); {gate}"
                )?,
                _ => writeln!(out, "chain, first able member predicts; {gate}")?,
            }
            let absent = spec.absent_bundles();
            let deeper = format!("{indent}   ");
            for (i, member) in members.iter().enumerate() {
                write!(out, "{indent}{}. ", i + 1)?;
                if let PredictorSpec::Onnx { bundle, .. } = member
                    && absent.contains(&bundle.as_path())
                {
                    writeln!(
                        out,
                        "onnx {} -- absent (no bundle.json), left out",
                        bundle.display()
                    )?;
                    continue;
                }
                write_spec(out, member, &deeper)?;
            }
            Ok(())
        }
        PredictorSpec::Onnx { bundle, optional } => writeln!(
            out,
            "onnx network from {}{}",
            bundle.display(),
            if *optional { " (optional)" } else { "" }
        ),
        PredictorSpec::Gp(gp) => writeln!(out, "{}", gp_line(gp)),
        PredictorSpec::Linear { residual_window } => writeln!(
            out,
            "linear extrapolation (variance from the last {residual_window} residuals)"
        ),
        PredictorSpec::Zoh { residual_window } => writeln!(
            out,
            "zero-order hold (variance from the last {residual_window} residuals)"
        ),
        other => writeln!(out, "{other:?}"),
    }
}

fn gp_line(gp: &GpSpec) -> String {
    let kernel = gp.kernel.name();
    let mut line = format!(
        "online GP, {kernel} kernel, window {} pairs of {} lags over ",
        gp.window, gp.lags
    );
    if gp.input_channels.is_empty() {
        line.push_str("all channels");
    } else {
        line.push_str(&gp.input_channels.join(", "));
    }
    line.push_str(match gp.target {
        GpTarget::Increment => ", regressing increments (the hold as prior mean)",
        GpTarget::Level => ", regressing the next sample (the paper's form)",
    });
    let _ = match gp.refit {
        RefitMode::Off => write!(
            line,
            ", first prediction after {} pairs; hyperparameters never refitted",
            gp.min_pairs
        ),
        mode => write!(
            line,
            ", first prediction after {} pairs; hyperparameters refit every {} samples ({}, at most {} iterations)",
            gp.min_pairs,
            gp.refit_every,
            match mode {
                RefitMode::Inline => "inline",
                _ => "in the background",
            },
            gp.max_iterations
        ),
    };
    line
}
