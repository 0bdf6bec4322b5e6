//! Irregular time stamps onto the nominal grid: the methods, the gap rule,
//! and delimited files with a time column.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use tactile_signal::{
    Axis, Channel, ChannelKind, DelimitedOptions, FormatError, FormatErrorKind as K, Location,
    Resample, ResampleOptions, Schema, Side, TimeUnit, read_delimited, read_delimited_with_gaps,
    resample,
};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Where `e` is and what it says, after checking that it names the file `name`.
fn located(e: FormatError, name: &str) -> (Location, K) {
    assert!(e.path.ends_with(name), "{e}: does not name {name}");
    (e.at, e.kind)
}

/// SplitMix64: a seeded source of steps without a dependency.
struct SplitMix(u64);

impl SplitMix {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    }
}

/// Stamps (ns) from `t0` with `n − 1` steps drawn uniformly from `lo..hi` ns.
fn irregular_times(seed: u64, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    let mut rng = SplitMix(seed);
    let mut t = 5e6;
    (0..n)
        .map(|i| {
            if i > 0 {
                t += lo + (hi - lo) * rng.uniform();
            }
            t
        })
        .collect()
}

fn one_dof_with(method: Resample) -> ResampleOptions {
    ResampleOptions {
        method: Some(method),
        ..ResampleOptions::default()
    }
}

#[test]
fn linear_resampling_is_exact_on_a_signal_linear_in_time() {
    let schema = Schema::one_dof(Side::Robot);
    let times = irregular_times(7, 400, 0.7e6, 2.0e6);
    let line = |t: f64, c: usize| [0.25, -3.0, 1.5][c] + [2.0, 0.5, -4.0][c] * t * 1e-9;
    let values: Vec<f64> = times
        .iter()
        .flat_map(|&t| (0..3).map(move |c| line(t, c)))
        .collect();
    let options = ResampleOptions {
        rate_hz: Some(1000.0),
        ..one_dof_with(Resample::Linear)
    };
    let r = resample(&schema, &times, &values, &options).unwrap();
    assert!(r.gaps.is_empty());
    let span = times[times.len() - 1] - times[0];
    assert_eq!(r.trace.len(), (span / 1e6).floor() as usize + 1);
    let scale = 8.0 * f64::EPSILON * (5.0 + 4.0 * times[times.len() - 1] * 1e-9);
    for (k, row) in r.trace.rows().enumerate() {
        let g = times[0] + k as f64 * 1e6;
        for (c, &got) in row.iter().enumerate() {
            let residual = (got - line(g, c)).abs();
            assert!(
                residual <= scale,
                "row {k} channel {c}: residual {residual}"
            );
        }
    }
}

/// The grid a brute-force reading of the gap rule gives: for each kept grid
/// time, whether it follows a gap and the index of the last stamp at or
/// before it.
fn reference_grid(times: &[f64], period: f64, max_gap: f64) -> Vec<(f64, bool, usize)> {
    let last = ((times[times.len() - 1] - times[0]) / period).floor() as usize;
    let mut out = Vec::new();
    let mut skipped = false;
    for k in 0..=last {
        let g = times[0] + k as f64 * period;
        let inside = times
            .windows(2)
            .any(|w| w[0] < g && g < w[1] && w[1] - w[0] > max_gap * period);
        if inside {
            skipped = true;
            continue;
        }
        let j = times.iter().rposition(|&t| t <= g).unwrap();
        out.push((g, std::mem::take(&mut skipped), j));
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// Integer stamps in ns keep every grid time exact, so "at or before" is
    /// decided without rounding.
    #[test]
    fn hold_takes_the_last_sample_at_or_before_each_grid_time_never_a_later_one(
        steps in prop::collection::vec(1u32..6_000, 1..60),
        max_gap in 1.5f64..8.0,
    ) {
        let schema = Schema::one_dof(Side::Operator);
        let mut times = vec![1_000.0];
        for s in &steps {
            times.push(times[times.len() - 1] + f64::from(*s));
        }
        // Each row carries its own stamp, so a held value says which sample it came from.
        let values: Vec<f64> = times.iter().flat_map(|&t| [t, t, t]).collect();
        let options = ResampleOptions { max_gap_periods: max_gap, ..one_dof_with(Resample::Hold) };
        let r = resample(&schema, &times, &values, &options).unwrap();
        let period = r.report.period_ns;
        let grid = reference_grid(&times, period, max_gap);
        prop_assert_eq!(r.trace.len(), grid.len());
        let gaps: Vec<usize> = (0..grid.len()).filter(|&i| grid[i].1).collect();
        prop_assert_eq!(&r.gaps, &gaps);
        for (i, &(g, _, j)) in grid.iter().enumerate() {
            let held = r.trace.row(i)[0];
            prop_assert!(held <= g, "row {} at {} holds the later sample at {}", i, g, held);
            prop_assert_eq!(held, times[j]);
        }
    }

    #[test]
    fn no_grid_point_lies_inside_a_gap(
        steps in prop::collection::vec(1u32..20_000, 1..40),
        max_gap in 1.5f64..4.0,
    ) {
        let schema = Schema::one_dof(Side::Robot);
        let mut times = vec![0.0];
        for s in &steps {
            times.push(times[times.len() - 1] + f64::from(*s));
        }
        let values: Vec<f64> = times.iter().flat_map(|&t| [t, 0.0, 0.0]).collect();
        let options = ResampleOptions { max_gap_periods: max_gap, ..one_dof_with(Resample::Linear) };
        let r = resample(&schema, &times, &values, &options).unwrap();
        // Linear on p = t reads each kept grid time back.
        let limit = max_gap * r.report.period_ns;
        for row in r.trace.rows() {
            let inside = times.windows(2).any(|w| w[0] < row[0] && row[0] < w[1] && w[1] - w[0] > limit);
            prop_assert!(!inside, "grid time {} inside a gap", row[0]);
        }
        let gap_steps = times.windows(2).filter(|w| w[1] - w[0] > limit).count();
        prop_assert_eq!(r.report.gap_steps, gap_steps);
        prop_assert!(r.gaps.len() <= gap_steps);
    }
}

#[test]
fn a_step_longer_than_the_gap_limit_is_a_gap_with_no_grid_point_inside() {
    let schema = Schema::one_dof(Side::Operator);
    // 1 ms steps to 10 ms, one 1.5 ms step (interpolated), a 20 ms hole, 1 ms steps again.
    let mut times: Vec<f64> = (0..=10).map(|i| f64::from(i) * 1e6).collect();
    times.push(11.5e6);
    times.extend((0..=10).map(|i| 31.5e6 + f64::from(i) * 1e6));
    let values: Vec<f64> = times.iter().flat_map(|&t| [t, 1.0, 2.0]).collect();
    let r = resample(&schema, &times, &values, &ResampleOptions::default()).unwrap();
    assert_eq!(r.report.period_ns, 1e6);
    assert_eq!(r.report.gap_steps, 1);
    assert_eq!(r.report.max_step_ns, 20e6);
    // Grid 0..=11 ms, then 32..=41 ms: the first grid point after the hole is row 12.
    assert_eq!(r.gaps, vec![12]);
    assert_eq!(r.trace.len(), 12 + 10);
    let p: Vec<f64> = r.trace.column(0);
    assert_eq!(p[11], 11e6);
    assert_eq!(p[12], 32e6);
    assert!(p.iter().all(|&t| !(11.5e6 < t && t < 31.5e6)));
    assert_eq!(
        r.report.methods,
        Some(vec![Resample::Linear, Resample::Linear, Resample::Hold])
    );
}

/// Seven joints' positions and velocities and two joint torques: a ROS 2
/// joint-state log of an arm within the 16 channels of a sample.
fn arm_schema() -> Schema {
    let axes = [
        Axis::X,
        Axis::Y,
        Axis::Z,
        Axis::Roll,
        Axis::Pitch,
        Axis::Yaw,
    ];
    let joint = |kind, name: String, j: usize, unit: &str| Channel {
        name,
        kind,
        axis: axes[j % axes.len()],
        unit: unit.into(),
        limit: 100.0,
    };
    let mut channels: Vec<Channel> = (0..7)
        .map(|j| joint(ChannelKind::Position, format!("q{j}"), j, "rad"))
        .collect();
    channels.extend((0..7).map(|j| joint(ChannelKind::Velocity, format!("dq{j}"), j, "rad/s")));
    channels.extend((0..2).map(|j| joint(ChannelKind::Force, format!("tau{j}"), j, "N m")));
    Schema {
        side: Side::Robot,
        channels,
    }
}

#[test]
fn a_seven_dof_log_with_steps_from_0_7_to_2_ms_resamples_onto_the_1_khz_grid() {
    let dir = tempfile::tempdir().unwrap();
    let schema = arm_schema();
    let times: Vec<f64> = irregular_times(11, 3_000, 0.7e6, 2.0e6)
        .iter()
        .map(|t| t.round())
        .collect();
    let omega = |j: usize| 1.0 + j as f64;
    let mut text = String::from("time_s");
    for name in schema.names() {
        text.push(',');
        text.push_str(name);
    }
    text.push('\n');
    for &t in &times {
        let s = t * 1e-9;
        text.push_str(&format!("{s:.9}"));
        let q = (0..7).map(|j| (omega(j) * s).sin());
        let dq = (0..7).map(|j| omega(j) * (omega(j) * s).cos());
        let tau = [if s > 2.0 { 5.0 } else { 0.0 }, 1.0];
        for v in q.chain(dq).chain(tau) {
            text.push_str(&format!(",{v}"));
        }
        text.push('\n');
    }
    let path = write(dir.path(), "arm.csv", &text);
    let options = DelimitedOptions {
        time_column: Some(("time_s".into(), TimeUnit::Seconds)),
        resample: Some(ResampleOptions {
            rate_hz: Some(1000.0),
            ..ResampleOptions::default()
        }),
        ..DelimitedOptions::default()
    };
    let read = read_delimited_with_gaps(&path, &schema, &options).unwrap();
    let steps = read.steps.unwrap();
    let t0 = times[0];
    let span = times[times.len() - 1] - t0;
    assert_eq!(read.trace.len(), (span / 1e6).floor() as usize + 1);
    assert_eq!(read.trace.rate_hz, 1000.0);
    assert_eq!(read.trace.t0_ns, t0.round() as i64);
    assert!(read.gaps.is_empty());
    assert_eq!(steps.source_rows, 3_000);
    assert!(steps.min_step_ns >= 0.7e6 - 1.0 && steps.max_step_ns <= 2.0e6 + 1.0);
    assert!(steps.irregular_steps > 2_500);
    let methods = steps.methods.unwrap();
    assert!(methods[..14].iter().all(|&m| m == Resample::Linear));
    assert_eq!(methods[14..], [Resample::Hold, Resample::Hold]);
    // Linear interpolation of sin(ωt) over a step h errs by at most ω²h²/8.
    for k in 0..read.trace.len() {
        let s = (t0 + k as f64 * 1e6) * 1e-9;
        let row = read.trace.row(k);
        for (j, q) in row[..7].iter().enumerate() {
            let bound = omega(j).powi(2) * 2e-3f64.powi(2) / 8.0 + 1e-9;
            assert!((q - (omega(j) * s).sin()).abs() <= bound, "q{j} at {s}");
        }
        // The contact at 2 s is held: no grid point before it sees the step.
        if s <= 2.0 {
            assert_eq!(row[14], 0.0, "tau0 at {s}");
        } else if s > 2.002 {
            assert_eq!(row[14], 5.0, "tau0 at {s}");
        }
    }
    assert_eq!(
        read_delimited(&path, &schema, &options).unwrap(),
        read.trace
    );
}

fn time_ms_options() -> DelimitedOptions {
    DelimitedOptions {
        time_column: Some(("time_ms".into(), TimeUnit::Milliseconds)),
        resample: Some(ResampleOptions::default()),
        ..DelimitedOptions::default()
    }
}

#[test]
fn decreasing_or_repeated_time_stamps_are_an_error_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let schema = Schema::one_dof(Side::Operator);
    let back = write(
        dir.path(),
        "back.csv",
        "time_ms,p_x,v_x,f_x\n0,0,0,0\n1,0,0,0\n2.5,0,0,0\n1.5,0,0,0\n",
    );
    let e = read_delimited_with_gaps(&back, &schema, &time_ms_options()).unwrap_err();
    assert!(e.to_string().contains("back.csv:5:"), "{e}");
    assert!(matches!(
        located(e, "back.csv"),
        (Location::Line(5), K::NonMonotonicTime { found, previous }) if found == 1.5 && previous == 2.5
    ));
    let same = write(
        dir.path(),
        "same.csv",
        "time_ms,p_x,v_x,f_x\n0,0,0,0\n1,0,0,0\n\n1,0,0,0\n",
    );
    assert!(matches!(
        located(read_delimited_with_gaps(&same, &schema, &time_ms_options()).unwrap_err(), "same.csv"),
        (Location::Line(5), K::RepeatedTime { found }) if found == 1.0
    ));
}

#[test]
fn uniform_stamps_are_read_as_they_are_and_irregular_ones_refused_without_resampling() {
    let dir = tempfile::tempdir().unwrap();
    let schema = Schema::one_dof(Side::Operator);
    let even = write(
        dir.path(),
        "even.csv",
        "time_ms,p_x,v_x,f_x\n0,1,2,3\n0.5,4,5,6\n1.0,7,8,9\n1.5,1,1,1\n",
    );
    let strict = DelimitedOptions {
        resample: None,
        ..time_ms_options()
    };
    let read = read_delimited_with_gaps(&even, &schema, &time_ms_options()).unwrap();
    assert_eq!(read.trace, read_delimited(&even, &schema, &strict).unwrap());
    assert_eq!(read.trace.rate_hz, 2000.0);
    assert_eq!(read.steps.unwrap().methods, None);

    let uneven = write(
        dir.path(),
        "uneven.csv",
        "time_ms,p_x,v_x,f_x\n0,0,0,0\n1,0,0,0\n2.5,0,0,0\n3,0,0,0\n",
    );
    assert!(matches!(
        located(
            read_delimited(&uneven, &schema, &strict).unwrap_err(),
            "uneven.csv"
        ),
        (Location::Line(4), K::IrregularTime { .. })
    ));
    let read = read_delimited_with_gaps(&uneven, &schema, &time_ms_options()).unwrap();
    assert_eq!(read.trace.rate_hz, 1000.0);
    assert_eq!(read.trace.len(), 4);
}

#[test]
fn a_trace_without_gaps_is_refused_where_the_file_has_one() {
    let dir = tempfile::tempdir().unwrap();
    let schema = Schema::one_dof(Side::Operator);
    let hole = write(
        dir.path(),
        "hole.csv",
        "time_ms,p_x,v_x,f_x\n0,0,0,0\n1,0,0,0\n2,0,0,0\n2.5,0,0,0\n20,0,0,0\n21,0,0,0\n",
    );
    let read = read_delimited_with_gaps(&hole, &schema, &time_ms_options()).unwrap();
    assert_eq!(read.gaps, vec![3]);
    assert!(matches!(
        located(read_delimited(&hole, &schema, &time_ms_options()).unwrap_err(), "hole.csv"),
        (Location::Line(6), K::Gap { found_us, max_us }) if found_us == 17_500.0 && max_us == 5_000.0
    ));
    let bad = DelimitedOptions {
        resample: Some(ResampleOptions {
            max_gap_periods: 1.0,
            ..ResampleOptions::default()
        }),
        ..time_ms_options()
    };
    assert!(matches!(
        located(
            read_delimited_with_gaps(&hole, &schema, &bad).unwrap_err(),
            "hole.csv"
        ),
        (Location::File, K::Resample(_))
    ));
}
