use proptest::prelude::*;
use tactile_signal::{ChannelStats, Evaluator, MetricsError, Schema, Side, Trace, Z_95, evaluate};

const LN_2PI_HALF: f64 = 0.918_938_533_204_672_8; // ½ ln(2π)

fn close(a: f64, b: f64) {
    assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
}

fn stats() -> Vec<ChannelStats> {
    vec![
        ChannelStats {
            mean: 0.0,
            std: 2.0,
            p1: 0.0,
            p99: 10.0,
        },
        ChannelStats {
            mean: 0.0,
            std: 1.0,
            p1: -1.0,
            p99: 1.0,
        },
    ]
}

#[test]
fn metrics_match_hand_computed_values() {
    // Three one-step forecasts of two channels, rows interleaved (ch0, ch1).
    let truth = [10.0, 1.0, 0.0, -1.0, 5.0, 0.5];
    let mean = [10.5, 1.05, 0.5, -0.5, 6.5, 0.5];
    let variance = [1.0, 0.04, 1.0, 0.04, 1.0, 0.04];
    let report = evaluate(&truth, &mean, Some(&variance), 1, &stats()).unwrap();
    let [c0, c1] = [report.per_channel[0], report.per_channel[1]];

    // ch0 errors 0.5, 0.5, 1.5; relative 0.05 ✓, 0.5/1e-8 ✗, 0.3 ✗;
    // tolerance 0.1·(10 − 0) = 1: ✓ ✓ ✗; all within 1.96·1.
    close(c0.acc_rel, 1.0 / 3.0);
    close(c0.acc_range, 2.0 / 3.0);
    close(c0.rmse, (2.75f64 / 3.0).sqrt());
    close(c0.nrmse, (2.75f64 / 3.0).sqrt() / 2.0);
    close(c0.nlpd.unwrap(), LN_2PI_HALF + 2.75 / 6.0);
    close(c0.coverage_95.unwrap(), 1.0);

    // ch1 errors 0.05, 0.5, 0; relative 0.05 ✓, 0.5 ✗, 0 ✓;
    // tolerance 0.1·2 = 0.2: ✓ ✗ ✓; σ = 0.2 so 1.96σ = 0.392: ✓ ✗ ✓.
    close(c1.acc_rel, 2.0 / 3.0);
    close(c1.acc_range, 2.0 / 3.0);
    close(c1.rmse, (0.2525f64 / 3.0).sqrt());
    close(c1.nrmse, (0.2525f64 / 3.0).sqrt());
    close(
        c1.nlpd.unwrap(),
        0.5 * (2.0 * std::f64::consts::PI * 0.04).ln() + 0.2525 / (3.0 * 0.08),
    );
    close(c1.coverage_95.unwrap(), 2.0 / 3.0);

    close(report.overall.acc_rel, 0.5);
    close(report.overall.acc_range, 2.0 / 3.0);
    assert_eq!(report.overall.count, 6);
    assert_eq!(report.per_step.len(), 1);
    close(report.per_step[0].acc_rel, 0.5);
}

#[test]
fn per_step_metrics_separate_the_horizon() {
    let st = vec![ChannelStats {
        mean: 0.0,
        std: 1.0,
        p1: 0.0,
        p99: 10.0,
    }];
    let mut e = Evaluator::new(2, st).unwrap();
    // Step 0 exact, step 1 off by 2 (beyond the 1.0 tolerance).
    e.add_forecast(&[1.0, 2.0], &[1.0, 4.0], None).unwrap();
    e.add_forecast(&[3.0, 4.0], &[3.0, 6.0], None).unwrap();
    let r = e.report().unwrap();
    close(r.per_step[0].acc_range, 1.0);
    close(r.per_step[0].rmse, 0.0);
    close(r.per_step[1].acc_range, 0.0);
    close(r.per_step[1].rmse, 2.0);
    close(r.per_channel[0].acc_range, 0.5);
    close(r.per_channel[0].rmse, 2.0f64.sqrt());
    assert_eq!(r.per_step[0].nlpd, None);
    assert_eq!(r.per_step_channel.len(), 2);
}

#[test]
fn percentiles_interpolate_between_ranks_like_numpy() {
    let values: Vec<f64> = (0..=100).map(f64::from).collect();
    let s = ChannelStats::from_values(&values).unwrap();
    close(s.p1, 1.0);
    close(s.p99, 99.0);
    close(s.mean, 50.0);
    close(s.std, 850f64.sqrt());
    // numpy.percentile(range(10), [1, 99]) == [0.09, 8.91]
    let s = ChannelStats::from_values(&(0..10).map(f64::from).collect::<Vec<_>>()).unwrap();
    close(s.p1, 0.09);
    close(s.p99, 8.91);
    close(s.range_tolerance(), 0.882);
}

#[test]
fn channel_stats_come_from_the_requested_rows_only() {
    let data: Vec<f64> = (0..10)
        .flat_map(|i| [i as f64, if i < 5 { 1.0 } else { 1e6 }, 0.0])
        .collect();
    let trace = Trace::new(Schema::one_dof(Side::Robot), 1000.0, 0, data).unwrap();
    let st = ChannelStats::from_trace(&trace, 0..5).unwrap();
    close(st[0].mean, 2.0);
    close(st[1].p99, 1.0);
    close(st[2].std, 0.0);
    assert!(ChannelStats::from_trace(&trace, 5..11).is_err());
}

#[test]
fn bad_inputs_are_reported() {
    let mut e = Evaluator::new(1, stats()).unwrap();
    assert_eq!(
        e.add(0, &[1.0], &[1.0, 2.0], None),
        Err(MetricsError::Shape {
            found: 1,
            expected: 2
        })
    );
    assert_eq!(
        e.add(1, &[1.0, 1.0], &[1.0, 2.0], None),
        Err(MetricsError::StepOutOfRange { step: 1, steps: 1 })
    );
    assert!(matches!(
        e.add(0, &[1.0, 1.0], &[1.0, 2.0], Some(&[1.0, 0.0])),
        Err(MetricsError::NonPositiveVariance { channel: 1, .. })
    ));
    assert_eq!(
        e.add(0, &[f64::NAN, 1.0], &[1.0, 2.0], None),
        Err(MetricsError::NonFinite { index: 0 })
    );
    assert_eq!(e.report(), Err(MetricsError::NoData));
    assert!(ChannelStats::from_values(&[]).is_err());
}

proptest! {
    #[test]
    fn accuracies_are_shares_and_perfect_predictions_score_fully(
        truth in proptest::collection::vec(-100.0f64..100.0, 2..60),
        noise in proptest::collection::vec(-1.0f64..1.0, 60),
        sd in 0.01f64..3.0,
    ) {
        let n = truth.len();
        let st = vec![ChannelStats::from_values(&truth).unwrap()];
        let perfect = evaluate(&truth, &truth, None, 1, &st).unwrap();
        prop_assert_eq!(perfect.overall.acc_rel, 1.0);
        prop_assert_eq!(perfect.overall.acc_range, 1.0);
        prop_assert_eq!(perfect.overall.rmse, 0.0);

        let mean: Vec<f64> = truth.iter().zip(&noise).map(|(y, e)| y + e).collect();
        let var = vec![sd * sd; n];
        let r = evaluate(&truth, &mean, Some(&var), 1, &st).unwrap().overall;
        prop_assert!((0.0..=1.0).contains(&r.acc_rel));
        prop_assert!((0.0..=1.0).contains(&r.acc_range));
        // Coverage is the share of |e| ≤ 1.96·sd, counted independently.
        let covered = noise[..n].iter().filter(|e| e.abs() <= Z_95 * sd).count() as f64 / n as f64;
        prop_assert!((r.coverage_95.unwrap() - covered).abs() < 1e-12);
        let rmse = (noise[..n].iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
        prop_assert!((r.rmse - rmse).abs() <= 1e-12 * (1.0 + rmse));
    }
}
