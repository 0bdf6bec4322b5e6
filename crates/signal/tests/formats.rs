use std::path::{Path, PathBuf};

use tactile_signal::{
    ClientServerOptions, ClockAlignment, DelimitedOptions, Delimiter, FormatError,
    FormatErrorKind as K, Location, Schema, Side, TimeUnit, Trace, TracePair, read_client_server,
    read_delimited, read_iotactilesim, read_npy, write_client_server, write_delimited, write_npy,
    write_paper_csv,
};

/// Where `e` is and what it says, after checking that it names the file `name`.
fn located(e: FormatError, name: &str) -> (Location, K) {
    assert!(e.path.ends_with(name), "{e}: does not name {name}");
    (e.at, e.kind)
}

fn sdb_path() -> Option<PathBuf> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/iotactilesim/sDB.txt");
    if path.exists() {
        return Some(path);
    }
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("{} is missing (CI=true requires it)", path.display());
    }
    eprintln!("skipping: {} not found", path.display());
    None
}

fn assert_row(trace: &Trace, i: usize, expected: [f64; 9]) {
    for (c, (got, want)) in trace.row(i).iter().zip(expected).enumerate() {
        assert!(
            (got - want).abs() < 1e-12,
            "row {i} channel {c}: {got} vs {want}"
        );
    }
}

#[test]
fn the_iotactilesim_trace_imports_as_25000_samples_of_9_channels_at_1_khz() {
    let Some(path) = sdb_path() else { return };
    let trace = read_iotactilesim(&path).unwrap();
    assert_eq!(trace.len(), 25_000);
    assert_eq!(trace.channels(), 9);
    assert_eq!(trace.rate_hz, 1000.0);
    assert_eq!(trace.t0_ns, 1_001_000_000);
    assert_eq!(trace.side(), Side::Operator);
    assert_eq!(trace.time_ns(24_999), 26_000_000_000);
    // Rows are p, v, f; the file's columns are time SF MV MP.
    assert_row(
        &trace,
        0,
        [-0.401040, -0.453291, 1.986268, 0., 0., 0., 0., 0., 0.],
    );
    // time 3501
    assert_row(
        &trace,
        2500,
        [
            -0.387210, -0.659863, -0.888167, 0.153372, 0.241718, -0.880926, 0., 0., 0.,
        ],
    );
    // time 13000
    assert_row(
        &trace,
        11_999,
        [
            0.337983, -0.344429, -1.027595, 4.189781, 0.491584, -0.242778, -2.487412, -0.314694,
            5.014479,
        ],
    );
    // time 26000
    assert_row(
        &trace,
        24_999,
        [
            -0.085508, -0.347111, -1.029565, 3.452605, -0.827393, -0.454075, -2.493156, 0.627445,
            5.141796,
        ],
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const SDB_HEADER: &str = "time\tSF_x\tSF_y\tSF_z\tMV_x\tMV_y\tMV_z\tMP_x\tMP_y\tMP_z\n";
const SDB_ROW: &str = "1001\t0\t0\t0\t0\t0\t0\t-0.4\t-0.45\t1.98\n";

#[test]
fn iotactilesim_columns_are_matched_by_name_in_any_order_and_case() {
    let dir = tempfile::tempdir().unwrap();
    let text = "mp_z\tTIME\tsf_x\tsf_y\tsf_z\tmv_x\tmv_y\tmv_z\tmp_x\tmp_y\n\
                3\t10\t4\t5\t6\t7\t8\t9\t1\t2\n\
                3\t12\t4\t5\t6\t7\t8\t9\t1\t2\n";
    let trace = read_iotactilesim(write(dir.path(), "x.txt", text)).unwrap();
    assert_eq!(trace.row(1), &[1., 2., 3., 7., 8., 9., 4., 5., 6.]);
    assert_eq!(trace.rate_hz, 500.0);
    assert_eq!(trace.t0_ns, 10_000_000);
}

#[test]
fn malformed_iotactilesim_files_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = |name: &str, text: &str| read_iotactilesim(write(d, name, text)).unwrap_err();
    let err = |name: &str, text: &str| located(raw(name, text), name);

    assert!(matches!(err("empty.txt", ""), (Location::File, K::Empty)));
    assert!(matches!(
        err("blank.txt", "\n  \n"),
        (Location::File, K::Empty)
    ));
    assert!(matches!(
        err("header.txt", SDB_HEADER),
        (Location::File, K::HeaderOnly)
    ));

    let truncated = format!("{SDB_HEADER}{SDB_ROW}1002\t0\t0\t0\t0");
    assert!(matches!(
        err("trunc.txt", &truncated),
        (
            Location::Line(3),
            K::TruncatedRow {
                found: 5,
                expected: 10,
            }
        )
    ));

    let short_mid = format!("{SDB_HEADER}1001\t0\t0\n{SDB_ROW}");
    assert!(matches!(
        err("short.txt", &short_mid),
        (
            Location::Line(2),
            K::WrongColumnCount {
                found: 3,
                expected: 10,
            }
        )
    ));

    let bad = format!("{SDB_HEADER}{SDB_ROW}1002\t0\t0\tx1\t0\t0\t0\t0\t0\t0\n");
    let e = raw("bad.txt", &bad);
    assert!(e.to_string().contains("bad.txt:3:4"), "{e}");
    assert!(
        matches!(located(e, "bad.txt"), (Location::Cell { line: 3, column: 4 }, K::NonNumeric { name, found }) if name == "SF_z" && found == "x1"),
    );

    let nan = format!("{SDB_HEADER}{SDB_ROW}1002\t0\t0\t0\tNaN\t0\t0\t0\t0\t0\n");
    assert!(matches!(
        err("nan.txt", &nan),
        (Location::Cell { line: 3, column: 5 }, K::NonFinite { name, found }) if name == "MV_x" && found.is_nan()
    ));

    let missing = "time\tSF_x\n1\t2\n";
    assert!(matches!(
        err("missing.txt", missing),
        (Location::File, K::MissingColumn { name }) if name == "MP_x"
    ));

    let gap = format!(
        "{SDB_HEADER}{SDB_ROW}{}{}",
        SDB_ROW.replace("1001", "1002"),
        SDB_ROW.replace("1001", "1004")
    );
    assert!(matches!(
        err("gap.txt", &gap),
        (Location::Line(4), K::IrregularTime { found, expected }) if found == 2.0 && expected == 1.0
    ));

    assert!(matches!(
        located(
            read_iotactilesim(d.join("absent.txt")).unwrap_err(),
            "absent.txt"
        ),
        (Location::File, K::Io(_))
    ));
}

/// Smooth, distinct signals of true time `t` (s) for each side and channel.
fn signal(side: Side, channel: usize, t: f64) -> f64 {
    let phase = channel as f64 * 0.7 + if side == Side::Robot { 0.3 } else { 0.0 };
    (2.0 * std::f64::consts::PI * (1.0 + 0.1 * channel as f64) * t + phase).sin()
}

/// Stamp jitter of RMS `sd_us` µs that needs no RNG: `√2 sd sin(k φ)` with
/// `φ` the golden angle, which never repeats and averages to zero.
fn stamp_jitter(sd_us: f64) -> impl FnMut() -> f64 {
    let mut k = 0.0_f64;
    move || {
        k += 1.0;
        std::f64::consts::SQRT_2 * sd_us * (k * 2.399_963_229_728_653).sin()
    }
}

fn synthetic(side: Side, t0_ns: i64, n: usize) -> Trace {
    let mut data = Vec::with_capacity(n * 9);
    for i in 0..n {
        let t = (t0_ns as f64 + i as f64 * 1e6) / 1e9;
        data.extend((0..9).map(|c| signal(side, c, t)));
    }
    Trace::new(Schema::paper_default(side), 1000.0, t0_ns, data).unwrap()
}

#[test]
fn client_server_files_with_clock_offset_and_jitter_import_aligned_on_a_1_khz_grid() {
    let dir = tempfile::tempdir().unwrap();
    // Client records true time 1.0..11.0 s, server 3.0..13.5 s; the server
    // clock reads 2.75 s ahead, and both stamps jitter by 40 µs (sd).
    let operator = synthetic(Side::Operator, 1_000_000_000, 10_001);
    let robot = synthetic(Side::Robot, 3_000_000_000, 10_501);
    let offset_us = 2_750_000;
    let client = dir.path().join("TaskClient.csv");
    let server = dir.path().join("TaskServer.csv");
    write_paper_csv(&operator, &client, 0, stamp_jitter(40.0)).unwrap();
    write_paper_csv(&robot, &server, offset_us, stamp_jitter(40.0)).unwrap();

    let options = ClientServerOptions {
        alignment: ClockAlignment::ServerOffsetUs(offset_us as f64),
        ..ClientServerOptions::default()
    };
    let pair = read_client_server(&client, &server, &options).unwrap();
    assert_eq!(pair.operator.rate_hz, 1000.0);
    assert_eq!(pair.robot.t0_ns, pair.operator.t0_ns);
    // The overlap is true time 3.0..11.0 s, give or take the first and last
    // stamps' jitter (clipped to 0.45 ms).
    assert!(
        (pair.operator.t0_ns - 3_000_000_000).abs() <= 450_000,
        "{}",
        pair.operator.t0_ns
    );
    assert!((pair.len() as i64 - 8_001).abs() <= 1, "{}", pair.len());

    // Linear interpolation through jittered stamps errs by about |f'| * jitter:
    // |f'| <= 2π·1.8 s⁻¹, sd 40 µs, so the RMS error is ~3e-4; misaligning the
    // sides by a single 1 ms sample would make it ~6e-3.
    for side in Side::ALL {
        let trace = pair.side(side);
        let mut sq = 0.0;
        let mut count = 0.0;
        for i in 0..trace.len() {
            let t = trace.time_ns(i) as f64 / 1e9;
            for (c, v) in trace.row(i).iter().enumerate() {
                sq += (v - signal(side, c, t)).powi(2);
                count += 1.0;
            }
        }
        let rms = (sq / count).sqrt();
        assert!(rms < 1e-3, "{side}: rms {rms}");
    }
}

#[test]
fn a_shared_clock_pair_is_cut_to_its_overlap_and_first_sample_alignment_ignores_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let pair = TracePair::new(
        synthetic(Side::Operator, 0, 2_000),
        synthetic(Side::Robot, 0, 2_000),
    )
    .unwrap();
    let (client, server) = (dir.path().join("c.csv"), dir.path().join("s.csv"));
    write_client_server(&pair, &client, &server, 4_000_000).unwrap();

    let first = ClientServerOptions {
        alignment: ClockAlignment::FirstSample,
        ..ClientServerOptions::default()
    };
    let back = read_client_server(&client, &server, &first).unwrap();
    assert_eq!(back.len(), 2_000);
    for (a, b) in back.robot.data.iter().zip(&pair.robot.data) {
        assert!((a - b).abs() < 1e-12);
    }

    // Taken literally as one clock, the server span starts 4 s after the client ends.
    let shared = ClientServerOptions::default();
    assert!(matches!(
        located(read_client_server(&client, &server, &shared).unwrap_err(), "c.csv"),
        (Location::File, K::NoOverlap { server: s }) if s == server
    ));
}

const PAPER_HEADER: &str = " timestamp , P x,P y,P z,V x,V y,V z,F x,F y,F z, PacketRate\n";

#[test]
fn paper_csv_headers_are_ignored_and_trailing_columns_tolerated() {
    let dir = tempfile::tempdir().unwrap();
    let rows = "0,1,2,3,4,5,6,7,8,9,1000\r\n1000,2,3,4,5,6,7,8,9,10,999\r\n2000,3,4,5,6,7,8,9,10,11,998\r\n";
    let c = write(dir.path(), "c.csv", &format!("{PAPER_HEADER}{rows}"));
    let s = write(
        dir.path(),
        "s.csv",
        &format!("TIME,a,b,c,d,e,f,g,h,i,ForcePacketRate\n{rows}"),
    );
    let pair = read_client_server(&c, &s, &ClientServerOptions::default()).unwrap();
    assert_eq!(pair.len(), 3);
    assert_eq!(
        pair.operator.row(2),
        &[3., 4., 5., 6., 7., 8., 9., 10., 11.]
    );
    assert_eq!(pair.robot.row(1), &[2., 3., 4., 5., 6., 7., 8., 9., 10.]);
}

#[test]
fn malformed_paper_csv_files_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = write(
        d,
        "good.csv",
        &format!("{PAPER_HEADER}0,1,2,3,4,5,6,7,8,9,1\n1000,1,2,3,4,5,6,7,8,9,1\n"),
    );
    let opts = ClientServerOptions::default();
    let err = |name: &str, text: &str| {
        located(
            read_client_server(write(d, name, text), &good, &opts).unwrap_err(),
            name,
        )
    };

    assert!(matches!(err("e.csv", ""), (Location::File, K::Empty)));
    assert!(matches!(
        err("h.csv", PAPER_HEADER),
        (Location::File, K::HeaderOnly)
    ));
    assert!(matches!(
        err(
            "t.csv",
            &format!("{PAPER_HEADER}0,1,2,3,4,5,6,7,8,9,1\n1000,1,2,3")
        ),
        (
            Location::Line(3),
            K::TruncatedRow {
                found: 4,
                expected: 11
            }
        )
    ));
    assert!(matches!(
        err("w.csv", &format!("{PAPER_HEADER}0,1,2,3,4,5,6,7,8,9\n")),
        (
            Location::Line(2),
            K::WrongColumnCount {
                found: 10,
                expected: 11,
            }
        )
    ));
    assert!(matches!(
        err(
            "n.csv",
            &format!("{PAPER_HEADER}0,1,2,3,4,5,6,7,8,9,1\n1000,1,2,3,4,?,6,7,8,9,1\n")
        ),
        (Location::Cell { line: 3, column: 6 }, K::NonNumeric { name, found }) if name == "V y" && found == "?"
    ));
    assert!(matches!(
        err("few.csv", "t,a,b\n1,2,3\n"),
        (
            Location::File,
            K::ColumnCount {
                found: 3,
                expected: 10,
            }
        )
    ));
    assert!(matches!(
        err(
            "back.csv",
            &format!("{PAPER_HEADER}1000,1,2,3,4,5,6,7,8,9,1\n0,1,2,3,4,5,6,7,8,9,1\n")
        ),
        (Location::Line(3), K::NonMonotonicTime { found, previous }) if found == 0.0 && previous == 1000.0
    ));
    assert!(matches!(
        err(
            "gap.csv",
            &format!("{PAPER_HEADER}0,1,2,3,4,5,6,7,8,9,1\n900000,1,2,3,4,5,6,7,8,9,1\n")
        ),
        (Location::Line(3), K::Gap { found_us, max_us }) if found_us == 900_000.0 && max_us == 100_000.0
    ));
}

#[test]
fn a_headerless_paper_csv_is_read_from_its_first_line() {
    let dir = tempfile::tempdir().unwrap();
    let rows = "0,1,2,3,4,5,6,7,8,9,1\n1000,1,2,3,4,5,6,7,8,9,1\n";
    let c = write(dir.path(), "c.csv", rows);
    let pair = read_client_server(&c, &c, &ClientServerOptions::default()).unwrap();
    assert_eq!(pair.len(), 2);
}

#[test]
fn delimited_text_round_trips_and_matches_columns_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let trace = synthetic(Side::Robot, 5_000_000, 50);
    for (name, delimiter) in [("t.csv", Delimiter::Comma), ("t.tsv", Delimiter::Tab)] {
        let path = dir.path().join(name);
        write_delimited(&trace, &path, delimiter).unwrap();
        let options = DelimitedOptions {
            time_column: Some(("time_ns".into(), TimeUnit::Nanoseconds)),
            ..DelimitedOptions::default()
        };
        let back = read_delimited(&path, &trace.schema, &options).unwrap();
        assert_eq!(back, trace);
    }

    let text = "extra, robot.F_X ,p_x\n9,1.5,2.5\n9,3.5,4.5\n";
    let path = write(dir.path(), "g.csv", text);
    let mut schema = Schema::one_dof(Side::Robot);
    schema.channels.remove(1);
    let back = read_delimited(&path, &schema, &DelimitedOptions::default()).unwrap();
    assert_eq!(back.data, vec![2.5, 1.5, 4.5, 3.5]);
    assert_eq!(back.rate_hz, 1000.0);
}

#[test]
fn malformed_delimited_files_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let schema = Schema::one_dof(Side::Operator);
    let opts = DelimitedOptions::default();
    let err = |name: &str, text: &str| {
        located(
            read_delimited(write(d, name, text), &schema, &opts).unwrap_err(),
            name,
        )
    };
    assert!(matches!(err("e.csv", ""), (Location::File, K::Empty)));
    assert!(matches!(
        err("h.csv", "p_x,v_x,f_x\n"),
        (Location::File, K::HeaderOnly)
    ));
    assert!(matches!(
        err("t.csv", "p_x,v_x,f_x\n1,2,3\n4,5"),
        (
            Location::Line(3),
            K::TruncatedRow {
                found: 2,
                expected: 3
            }
        )
    ));
    assert!(matches!(
        err("w.csv", "p_x,v_x,f_x\n1,2,3,4\n"),
        (
            Location::Line(2),
            K::WrongColumnCount {
                found: 4,
                expected: 3
            }
        )
    ));
    assert!(matches!(
        err("n.csv", "p_x,v_x,f_x\n1,2,3\n4,five,6\n"),
        (Location::Cell { line: 3, column: 2 }, K::NonNumeric { name, found }) if name == "v_x" && found == "five"
    ));
    assert!(matches!(
        err("m.csv", "p_x,v_x\n1,2\n"),
        (Location::File, K::MissingColumn { name }) if name == "f_x"
    ));
    assert!(matches!(
        err("dup.csv", "p_x,v_x,f_x,operator.f_x\n1,2,3,4\n"),
        (Location::File, K::DuplicateColumn { name }) if name == "f_x"
    ));
}

#[test]
fn npy_round_trips_and_reads_float32_and_fortran_order() {
    use npyz::WriterBuilder;
    let dir = tempfile::tempdir().unwrap();
    let trace = synthetic(Side::Operator, 0, 20);
    let path = dir.path().join("t.npy");
    write_npy(&trace, &path).unwrap();
    assert_eq!(read_npy(&path, &trace.schema, 1000.0, 0).unwrap(), trace);

    // float32, Fortran order: element [r, c] stored at c * rows + r.
    let (rows, cols) = (4usize, 3usize);
    let mut stored = Vec::new();
    for c in 0..cols {
        for r in 0..rows {
            stored.push((10 * r + c) as f32);
        }
    }
    let path = dir.path().join("f.npy");
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[rows as u64, cols as u64])
        .order(npyz::Order::Fortran)
        .writer(std::fs::File::create(&path).unwrap())
        .begin_nd()
        .unwrap();
    w.extend(stored).unwrap();
    w.finish().unwrap();
    let back = read_npy(&path, &Schema::one_dof(Side::Robot), 1000.0, 0).unwrap();
    assert_eq!(back.row(3), &[30.0, 31.0, 32.0]);
}

/// Found by the `npy` fuzz target: npyz's header parser takes exponential
/// time on unclosed brackets (a 380-byte file ran past 10 s), and allocates
/// whatever header length the file claims.
#[test]
fn an_npy_header_nested_or_oversized_is_refused_before_it_is_parsed() {
    let dir = tempfile::tempdir().unwrap();
    let schema = Schema::one_dof(Side::Operator);
    let refused = |name: &str, bytes: Vec<u8>| {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        match located(read_npy(&path, &schema, 1000.0, 0).unwrap_err(), name) {
            (Location::File, K::Npy { message }) => message,
            other => panic!("{name}: {other:?}"),
        }
    };
    let text = format!("{{'descr': {}\n", "[".repeat(100));
    let mut nested = b"\x93NUMPY\x01\x00".to_vec();
    nested.extend((text.len() as u16).to_le_bytes());
    nested.extend(text.as_bytes());
    nested.extend([0u8; 24]);
    assert!(refused("nested.npy", nested).contains("nests"));

    let mut huge = b"\x93NUMPY\x02\x00".to_vec();
    huge.extend((1u32 << 31).to_le_bytes());
    huge.extend(b"{'descr': '<f8'");
    assert!(refused("huge.npy", huge).contains("more than numpy's"));
}

#[test]
fn malformed_npy_files_name_the_problem() {
    use npyz::WriterBuilder;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let schema = Schema::one_dof(Side::Operator);
    let save = |name: &str, shape: &[u64], values: Vec<f64>| {
        let path = d.join(name);
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(std::fs::File::create(&path).unwrap())
            .begin_nd()
            .unwrap();
        w.extend(values).unwrap();
        w.finish().unwrap();
        path
    };
    let read = |p: &Path| {
        let name = p.file_name().unwrap().to_str().unwrap();
        located(read_npy(p, &schema, 1000.0, 0).unwrap_err(), name)
    };

    assert!(matches!(
        read(&save("cols.npy", &[2, 4], vec![0.0; 8])),
        (
            Location::File,
            K::ColumnCount {
                found: 4,
                expected: 3,
            }
        )
    ));
    assert!(matches!(
        read(&save("zero.npy", &[0, 3], vec![])),
        (Location::File, K::HeaderOnly)
    ));
    assert!(matches!(
        read(&save("3d.npy", &[1, 1, 3], vec![0.0; 3])),
        (Location::File, K::NotAMatrix { shape }) if shape == [1, 1, 3]
    ));
    let mut v = vec![0.0; 6];
    v[4] = f64::INFINITY;
    assert!(matches!(
        read(&save("inf.npy", &[2, 3], v)),
        (Location::Element { row: 1, column: 1 }, K::NonFiniteElement { found }) if found == f64::INFINITY
    ));

    // Cut the data section short: the array must not come back shorter.
    let full = save("full.npy", &[100, 3], vec![1.0; 300]);
    let bytes = std::fs::read(&full).unwrap();
    let cut = d.join("cut.npy");
    std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
    assert!(matches!(read(&cut), (Location::File, K::Npy { .. })));

    let empty = write(d, "empty.npy", "");
    assert!(matches!(read(&empty), (Location::File, K::Npy { .. })));

    let ints = d.join("int.npy");
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[1, 3])
        .writer(std::fs::File::create(&ints).unwrap())
        .begin_nd()
        .unwrap();
    w.extend([1i32, 2, 3]).unwrap();
    w.finish().unwrap();
    let e = read_npy(&ints, &schema, 1000.0, 0).unwrap_err();
    assert!(e.to_string().contains("int.npy"), "{e}");
    let (at, kind) = located(e, "int.npy");
    assert!(
        matches!((at, &kind), (Location::File, K::UnsupportedDtype { found }) if found == "'<i4'"),
        "{kind:?}"
    );
}

mod round_trips {
    use proptest::prelude::*;
    use tactile_signal::{
        DelimitedOptions, Delimiter, Schema, Side, TimeUnit, Trace, read_delimited, read_npy,
        write_delimited, write_npy,
    };

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn any_trace_survives_csv_and_npy_exactly(
            values in proptest::collection::vec(-1e300f64..1e300, 3..300),
            t0 in -1_000_000_000i64..1_000_000_000,
        ) {
            let rows = values.len() / 3;
            let data = values[..rows * 3].to_vec();
            let trace = Trace::new(Schema::one_dof(Side::Robot), 1000.0, t0, data).unwrap();
            let dir = tempfile::tempdir().unwrap();
            let csv = dir.path().join("t.csv");
            write_delimited(&trace, &csv, Delimiter::Semicolon).unwrap();
            let options = DelimitedOptions {
                time_column: Some(("time_ns".into(), TimeUnit::Nanoseconds)),
                ..DelimitedOptions::default()
            };
            let back = read_delimited(&csv, &trace.schema, &options).unwrap();
            prop_assert_eq!(&back.data, &trace.data);
            prop_assert_eq!(back.t0_ns, trace.t0_ns);
            let npy = dir.path().join("t.npy");
            write_npy(&trace, &npy).unwrap();
            prop_assert_eq!(read_npy(&npy, &trace.schema, 1000.0, t0).unwrap(), trace);
        }
    }
}
