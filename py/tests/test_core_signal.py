"""Bindings of tactile-signal: schema, traces, importers, simulator, impairments, recordings."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

import tactile
from tactile import (
    Channel,
    FormatError,
    Impairment,
    ImpairmentError,
    RecordingError,
    Schema,
    SchemaError,
    SimConfig,
    SimError,
    TactileError,
    Trace,
    TraceError,
    TracePair,
)

PAPER = ["p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "f_x", "f_y", "f_z"]


def test_schemas_come_in_the_documented_shapes() -> None:
    s = Schema.paper_default("operator")
    assert s.names == PAPER and len(s) == 9 and s.side == "operator"
    assert s.qualified_names[0] == "operator.p_x"
    assert s.index_of("f_z") == 8 and s.index_of("nope") is None
    assert s.index_of_qualified("operator.v_y") == 4
    assert len(Schema.one_dof("robot")) == 3
    assert len(Schema.six_dof("robot")) > 9
    c = s.channels[6]
    assert (c.name, c.kind, c.axis, c.unit) == ("f_x", "force", "x", "N")
    assert c.limit > 0
    assert Schema.from_toml(s.to_toml()) == s
    custom = Schema("robot", [Channel("p_x", "position", "x", "m", 0.1), Channel("f_x", "force", "x", "N", 20.0)])
    assert custom.names == ["p_x", "f_x"]


def test_bad_schemas_raise_schema_error_naming_the_field(tmp_path: Path) -> None:
    with pytest.raises(SchemaError, match=r"channels\[1\]\.name.*duplicates"):
        Schema("robot", [Channel("p_x", "position", "x", "m", 1.0), Channel("p_x", "position", "y", "m", 1.0)])
    with pytest.raises(SchemaError, match=r"limit"):
        Schema("robot", [Channel("p_x", "position", "x", "m", -1.0)])
    with pytest.raises(SchemaError, match=r"unknown side"):
        Schema.paper_default("pilot")
    with pytest.raises(SchemaError, match=r"not on the operator side"):
        Schema.paper_default("operator").index_of_qualified("robot.p_x")
    missing = tmp_path / "missing.toml"
    with pytest.raises(SchemaError, match=str(missing)):
        Schema.from_toml_path(missing)
    bad = tmp_path / "bad.toml"
    bad.write_text('side = "robot"\nchannels = 3\n')
    with pytest.raises(SchemaError, match=r"bad\.toml"):
        Schema.from_toml_path(bad)
    with pytest.raises(ValueError, match=r"unknown channel kind"):
        Channel("p_x", "torque", "x", "m", 1.0)
    assert issubclass(SchemaError, TactileError)


def test_a_trace_round_trips_its_data_and_times(rng: np.random.Generator) -> None:
    data = rng.normal(size=(50, 9))
    t = Trace(Schema.paper_default("robot"), data, rate_hz=500.0, t0_ns=1_000)
    assert len(t) == 50 and t.channels == 9 and t.side == "robot"
    assert t.data.shape == (50, 9) and t.data.dtype == np.float64
    np.testing.assert_array_equal(t.data, data)
    np.testing.assert_array_equal(t.column("v_y"), data[:, 4])
    times = t.times_ns()
    assert times.dtype == np.int64 and times[0] == 1_000 and times[1] == 1_000 + 2_000_000
    part = t.slice(10, 20)
    np.testing.assert_array_equal(part.data, data[10:20])
    assert t.duration_s == pytest.approx(0.1)
    with pytest.raises(KeyError, match=r'no channel "q"'):
        t.column("q")
    with pytest.raises(TraceError, match=r"rows 10\.\.60 out of range"):
        t.slice(10, 60)
    with pytest.raises(TraceError, match=r"rate"):
        Trace(Schema.paper_default("robot"), data, rate_hz=0.0)
    with pytest.raises(ValueError, match=r"8 columns but the schema has 9"):
        Trace(Schema.paper_default("robot"), data[:, :8])


def test_a_pair_needs_one_trace_per_side_of_equal_length(rng: np.random.Generator) -> None:
    op = Trace(Schema.paper_default("operator"), rng.normal(size=(20, 9)))
    rb = Trace(Schema.paper_default("robot"), rng.normal(size=(20, 9)))
    pair = TracePair(op, rb)
    assert len(pair) == 20 and pair.operator.side == "operator" and pair.robot.side == "robot"
    with pytest.raises(TraceError, match=r"expected a operator trace|expected an? operator"):
        TracePair(rb, rb)
    with pytest.raises(TraceError, match=r"20 rows, robot has 10"):
        TracePair(op, rb.slice(0, 10))


def test_the_simulator_produces_both_sides_deterministically() -> None:
    assert len(tactile.tasks()) == 7
    sim = tactile.simulate("tapping-max-stiffness-z", 0.5, seed=3)
    assert len(sim) == 500
    assert sim.operator.data.shape == sim.robot.data.shape == (500, 9)
    assert sim.operator.schema.names == PAPER
    assert sim.intent.shape == sim.contact_force.shape == (500, 3)
    assert sim.touch_floor.dtype == np.bool_ and sim.touch_floor.shape == (500,)
    # No contact force while nothing is touched.
    free = ~(sim.touch_floor | sim.touch_wall)
    assert np.all(sim.contact_force[free] == 0.0)
    again = tactile.simulate("Tapping Max Stiffness Z", 0.5, seed=3)
    np.testing.assert_array_equal(again.robot.data, sim.robot.data)
    other = tactile.simulate("TappingMaxStiffnessZ", 0.5, seed=4)
    assert not np.array_equal(other.operator.data, sim.operator.data)
    assert sim.title == "Tapping Max Stiffness Z" and sim.task == "tapping-max-stiffness-z"
    assert sim.delay_samples == round(SimConfig().delay_ms)


def test_simulator_errors_name_the_parameter(tmp_path: Path) -> None:
    with pytest.raises(SimError, match=r"duration"):
        tactile.simulate("tapping-max-stiffness-z", -1.0)
    with pytest.raises(ValueError, match=r"unknown task"):
        tactile.simulate("juggling", 1.0)
    with pytest.raises(SimError, match=r"rate-hz"):
        SimConfig.from_toml("rate-hz = -5.0\n")
    with pytest.raises(SimError, match=r"unknown field"):
        SimConfig.from_toml("no-such-field = 1\n")
    cfg = SimConfig.from_toml("delay-ms = 2.0\n")
    assert cfg.delay_ms == 2.0
    path = tmp_path / "sim.toml"
    path.write_text(cfg.to_toml())
    assert SimConfig.from_toml_path(path).delay_ms == 2.0


def test_impairment_schedules_are_seeded_and_match_their_configuration() -> None:
    imp = Impairment.from_json(json.dumps({"loss": {"model": "bernoulli", "probability": 0.1}, "delay": {"base-ms": 2.0, "jitter": {"model": "normal", "std-ms": 0.5}}}))
    assert imp.loss_rate == pytest.approx(0.1)
    sched = imp.schedule(20_000, period_ns=1_000_000, seed=5)
    assert len(sched) == 20_000 and sched.period_ns == 1_000_000
    lost = sched.lost()
    assert lost.dtype == np.bool_ and abs(lost.mean() - 0.1) < 0.01
    delays = sched.delays_ns()
    assert np.all(delays[lost] == -1)
    assert abs(np.median(delays[~lost]) - 2_000_000) < 50_000
    codes = sched.classify(2_000_000)
    counts = sched.counts(2_000_000)
    assert counts == {"on_time": int((codes == 0).sum()), "late": int((codes == 1).sum()), "lost": int(lost.sum())}
    arrival, sequence, duplicate = sched.deliveries()
    assert len(arrival) == len(sequence) == len(duplicate) == int((~lost).sum())
    assert np.all(np.diff(arrival.astype(np.int64)) >= 0)
    np.testing.assert_array_equal(sched.arrivals_ns()[~lost], (np.arange(20_000) * 1_000_000 + delays)[~lost])
    np.testing.assert_array_equal(imp.schedule(20_000, seed=5).delays_ns(), delays)
    assert 0.0 <= sched.reordered_fraction() <= 1.0
    assert Impairment.ideal().schedule(10).counts(0) == {"on_time": 10, "late": 0, "lost": 0}
    assert json.loads(imp.to_json())["loss"]["model"] == "bernoulli"


def test_impairment_errors_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(ImpairmentError, match=r"probability"):
        Impairment.from_toml('[loss]\nmodel = "bernoulli"\nprobability = 1.5\n')
    with pytest.raises(ImpairmentError, match=r"missing\.toml"):
        Impairment.from_toml_path(tmp_path / "missing.toml")
    with pytest.raises(ImpairmentError, match=r"period"):
        Impairment.ideal().schedule(3, period_ns=0)


def test_delimited_and_npy_files_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    t = Trace(Schema.paper_default("operator"), rng.normal(size=(30, 9)), rate_hz=1000.0, t0_ns=5_000_000)
    csv = tmp_path / "t.csv"
    tactile.write_delimited(t, csv)
    back = tactile.read_delimited(csv, t.schema, time_column="time_ns", time_unit="ns")
    np.testing.assert_array_equal(back.data, t.data)
    assert back.t0_ns == t.t0_ns and back.rate_hz == pytest.approx(1000.0)
    npy = tmp_path / "t.npy"
    tactile.write_npy(t, npy)
    np.testing.assert_array_equal(np.load(npy), t.data)
    np.save(tmp_path / "mine.npy", t.data[:, :3].astype(np.float32))
    one = tactile.read_npy(tmp_path / "mine.npy", Schema.one_dof("operator"), rate_hz=500.0)
    np.testing.assert_allclose(one.data, t.data[:, :3].astype(np.float32))
    assert one.rate_hz == 500.0


def test_importers_name_the_file_line_and_column_of_bad_input(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("p_x,v_x,f_x\n1,2,3\n4,oops,6\n")
    with pytest.raises(FormatError, match=rf"{bad}:3:2: column `v_x`: \"oops\" is not a number"):
        tactile.read_delimited(bad, Schema.one_dof("operator"))
    with pytest.raises(FormatError, match=r"no column `f_x`"):
        missing_col = tmp_path / "m.csv"
        missing_col.write_text("p_x,v_x\n1,2\n")
        tactile.read_delimited(missing_col, Schema.one_dof("operator"))
    nothing = tmp_path / "nothing.txt"
    with pytest.raises(FormatError, match=str(nothing)):
        tactile.read_iotactilesim(nothing)
    with pytest.raises(FormatError, match=str(nothing)):
        tactile.read_npy(nothing, Schema.one_dof("operator"))
    assert issubclass(FormatError, TraceError) and issubclass(TraceError, TactileError)
    with pytest.raises(ValueError, match=r"unknown delimiter"):
        tactile.read_delimited(bad, Schema.one_dof("operator"), delimiter="pipe")


def test_a_client_server_pair_with_a_clock_offset_imports_aligned(tmp_path: Path) -> None:
    sim = tactile.simulate("horizontal-movement-slow", 0.3, seed=1)
    client, server = tmp_path / "c.csv", tmp_path / "s.csv"
    tactile.write_client_server(sim.pair, client, server, server_clock_offset_us=2_500_000)
    pair = tactile.read_client_server(client, server, alignment=2_500_000.0)
    assert len(pair) == len(sim)
    np.testing.assert_allclose(pair.robot.data, sim.robot.data, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pair.operator.data, sim.operator.data, rtol=1e-12, atol=1e-12)
    first = tactile.read_client_server(client, server, alignment="first-sample")
    assert len(first) == len(sim)
    with pytest.raises(FormatError, match=r"do not overlap"):
        tactile.read_client_server(client, server, alignment=-10_000_000.0)


def test_the_real_iotactilesim_trace_imports(sdb_path: Path) -> None:
    t = tactile.read_iotactilesim(sdb_path)
    assert len(t) == 25_000 and t.channels == 9 and t.rate_hz == pytest.approx(1000.0)
    assert t.side == "operator" and t.t0_ns == 1_001_000_000
    with sdb_path.open() as f:
        header = f.readline().split()
        first = [float(v) for v in f.readline().split()]
    row = dict(zip(header, first))
    np.testing.assert_array_equal(
        t.data[0],
        [row["MP_x"], row["MP_y"], row["MP_z"], row["MV_x"], row["MV_y"], row["MV_z"], row["SF_x"], row["SF_y"], row["SF_z"]],
    )


_SAMPLE = struct.Struct("<HBBII4xQQ16d16d")


def _write_recording(path: Path, rows: np.ndarray, side: int, topic: str, legacy: bool = False) -> None:
    """An MCAP file in tactile's layout written with the independent `mcap` package:
    the ROS 1 encoding with the channel names in the metadata, or (``legacy``) the
    encoding of recordings from before the sample topics carried a ROS 1 schema."""
    from mcap.writer import Writer

    schema_encoding, encoding = ("tactile.layout.v1", "tactile.sample.v1") if legacy else ("ros1msg", "ros1")
    metadata = {} if legacy else {"channels": ",".join(Schema.paper_default("robot").names)}
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        schema_id = w.register_schema(name="tactile.Sample.v1", encoding=schema_encoding, data=b"{}")
        channel = w.register_channel(topic=topic, message_encoding=encoding, schema_id=schema_id, metadata=metadata)
        events = w.register_channel(topic="/events", message_encoding="json", schema_id=0)
        for i, row in enumerate(rows):
            values = list(row) + [0.0] * (16 - len(row))
            payload = _SAMPLE.pack(1, side, 0, 1, len(row), i, 1_000_000 * i, *values, *([0.0] * 16))
            w.add_message(channel_id=channel, log_time=1_000_000 * i + 5, publish_time=1_000_000 * i, data=payload)
        w.add_message(channel_id=events, log_time=7, publish_time=7, data=json.dumps({"kind": "start"}).encode())
        w.finish()


@pytest.mark.parametrize("legacy", [False, True])
def test_a_recording_written_by_an_independent_mcap_writer_reads_back(
    tmp_path: Path, rng: np.random.Generator, legacy: bool
) -> None:
    rows = rng.uniform(-0.01, 0.01, size=(25, 9))
    path = tmp_path / "run.mcap"
    _write_recording(path, rows, side=1, topic="/robot/out", legacy=legacy)
    rec = tactile.read_recording(path)
    assert rec.complete
    names = [] if legacy else list(Schema.paper_default("robot").names)
    assert rec.channel_names == {"operator": [], "robot": names}
    assert rec.count("/robot/out") == 25 and rec.count("/operator/in") == 0
    s = rec.samples("/robot/out")
    np.testing.assert_array_equal(s["values"], rows)
    np.testing.assert_array_equal(s["sequence"], np.arange(25))
    assert s["flags"].dtype == np.uint32 and s["log_time_ns"][1] == 1_000_005
    trace = rec.trace("/robot/out", Schema.paper_default("robot"))
    np.testing.assert_array_equal(trace.data, rows)
    assert rec.events[0]["value"] == {"kind": "start"}
    assert "/robot/out" in tactile.Recording.sample_topics()
    with pytest.raises(KeyError, match=r"not a sample topic"):
        rec.count("/robot/sideways")


def test_a_recording_names_its_schema_and_refuses_another(tmp_path: Path, rng: np.random.Generator) -> None:
    from tactile.data import TraceFileError, load_recording

    rows = rng.uniform(-0.01, 0.01, size=(40, 9))
    path = tmp_path / "named.mcap"
    _write_recording(path, rows, side=1, topic="/robot/in")
    # No --schema: the recorded names pick the built-in schema.
    loaded = load_recording(path, side="robot")
    assert loaded.side("robot").schema.names == Schema.paper_default("robot").names
    np.testing.assert_array_equal(loaded.side("robot").data, rows)
    # A schema of the right width but other names is refused, naming both.
    renamed = Schema("robot", [Channel(f"c{i}", c.kind, c.axis, c.unit, c.limit)
                               for i, c in enumerate(Schema.paper_default("robot").channels)])
    with pytest.raises(TraceFileError, match=r"channels are \[p_x, .*\], the schema's \[c0, c1"):
        load_recording(path, side="robot", schema=renamed)


def test_bad_recordings_raise_recording_error_naming_the_file(tmp_path: Path) -> None:
    good = tmp_path / "good.mcap"
    _write_recording(good, np.zeros((40, 9)), side=0, topic="/operator/in")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    assert not tactile.read_recording(cut).complete
    with pytest.raises(RecordingError, match=r"absent\.mcap"):
        tactile.read_recording(tmp_path / "absent.mcap")
    rows = np.full((3, 9), 1e6)  # far beyond the schema's physical limits
    path = tmp_path / "wild.mcap"
    _write_recording(path, rows, side=1, topic="/robot/out")
    with pytest.raises(RecordingError, match=r"/robot/out message 0"):
        tactile.read_recording(path).trace("/robot/out", Schema.paper_default("robot"))


def test_windows_follow_the_documented_layout(rng: np.random.Generator) -> None:
    data = np.arange(40 * 3, dtype=float).reshape(40, 3)
    t = Trace(Schema.one_dof("operator"), data)
    x, y, rows = tactile.windows(t, 0, 40, history=4, horizon=2, inputs=[2, 0], stride=3)
    k = (40 - 6) // 3 + 1
    assert x.shape == (k, 4, 2) and y.shape == (k, 2, 3) and rows.shape == (k,)
    np.testing.assert_array_equal(x[1], data[3:7][:, [2, 0]])
    np.testing.assert_array_equal(y[1], data[7:9])
    assert rows[1] == 7
    norm = tactile.Normalisation.fit(t, 0, 28)
    np.testing.assert_allclose(norm.mean, data[:28].mean(0))
    np.testing.assert_allclose(norm.std, data[:28].std(0))
    xn, _, _ = tactile.windows(t, 0, 40, 4, 2, normalisation=norm)
    np.testing.assert_allclose(xn[0], (data[0:4] - norm.mean) / norm.std)
    assert tactile.chronological_split(100) == ((0, 70), (70, 85), (85, 100))
    d = tactile.supervised(t, 4, 2)
    assert d["split"] == ((0, 28), (28, 34), (34, 40))
    np.testing.assert_allclose(d["normalisation"].mean, norm.mean)
    assert d["train"][0].shape == (28 - 6 + 1, 4, 3)
    with pytest.raises(tactile.WindowError, match=r"input channel 3 is out of range"):
        tactile.windows(t, 0, 40, 4, 2, inputs=[3])
    with pytest.raises(tactile.WindowError, match=r"rows 0\.\.41 out of range"):
        tactile.windows(t, 0, 41, 4, 2)


def test_metrics_match_hand_computed_values() -> None:
    stats = tactile.ChannelStats(mean=[0.0, 0.0], std=[2.0, 1.0], p1=[-1.0, -10.0], p99=[1.0, 10.0])
    np.testing.assert_allclose(stats.range_tolerance, [0.2, 2.0])
    truth = np.array([[[1.0, 5.0]], [[2.0, -5.0]]])  # n = 2 forecasts, 1 step, 2 channels
    mean = np.array([[[1.05, 5.0]], [[2.5, -8.0]]])
    report = tactile.score_forecasts(truth, mean, stats)
    ch0, ch1 = report["per_channel"]
    assert ch0["count"] == 2
    assert ch0["acc_rel"] == pytest.approx(0.5)  # 0.05/1 < 0.1 hit; 0.5/2 miss
    assert ch0["acc_range"] == pytest.approx(0.5)  # 0.05 <= 0.2 hit; 0.5 miss
    assert ch0["rmse"] == pytest.approx(np.sqrt((0.05**2 + 0.5**2) / 2))
    assert ch0["nrmse"] == pytest.approx(ch0["rmse"] / 2.0)
    assert ch1["acc_range"] == pytest.approx(0.5) and ch0["nlpd"] is None
    assert report["overall"]["acc_range"] == pytest.approx(0.5)
    assert len(report["per_step"]) == 1 and len(report["per_step_channel"][0]) == 2
    var = np.full_like(truth, 0.25)
    with_var = tactile.score_forecasts(truth, mean, stats, variance=var)
    err = np.abs(mean - truth)[:, 0, 0]
    expected_nlpd = np.mean(0.5 * np.log(2 * np.pi * 0.25) + err**2 / (2 * 0.25))
    assert with_var["per_channel"][0]["nlpd"] == pytest.approx(expected_nlpd)
    assert with_var["per_channel"][0]["coverage_95"] == pytest.approx(1.0)
    with pytest.raises(tactile.MetricsError, match=r"variance"):
        tactile.score_forecasts(truth, mean, stats, variance=np.zeros_like(truth))
    with pytest.raises(ValueError, match=r"shape"):
        tactile.score_forecasts(truth[:, :, :1], mean[:, :, :1], stats)
    from_trace = tactile.ChannelStats.from_values(np.array([[0.0, 1.0], [2.0, 3.0]]))
    np.testing.assert_allclose(from_trace.mean, [1.0, 2.0])
    np.testing.assert_allclose(from_trace.p99, [1.98, 2.98])
