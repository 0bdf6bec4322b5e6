//! The iceoryx2 services are pinned: one publisher (the gateway) on each
//! output, the configured number on each input; this test process is the
//! second process that tries to get in.

mod harness;

use std::time::{Duration, Instant};

use harness::{Scene, pubsub_exists};
use tactile_gatewayd::{OUTPUT_PUBLISHERS, SampleSender, create_node};

fn wait_for_service(scene: &Scene, name: &str) {
    let start = Instant::now();
    while !pubsub_exists(name) {
        assert!(
            start.elapsed() < scene.remaining(),
            "watchdog: {name} never appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_publisher_on_an_output_or_a_full_input_is_refused() {
    let scene = Scene::new("second-publisher");
    let config = scene.config("event", &[]);
    let mut gw = scene.gateway(&config);
    let out = format!("{}/operator/out", scene.name);
    let input = format!("{}/robot/in", scene.name);
    wait_for_service(&scene, &out);
    wait_for_service(&scene, &input);
    let (node, _, _) = create_node(&format!("{}-intruder", scene.name)).expect("node");
    let refused = SampleSender::open(&node, &out, 1024, OUTPUT_PUBLISHERS);
    let message = format!(
        "{:?}",
        refused.as_ref().expect_err("a second output publisher")
    );
    assert!(
        message.contains("ExceedsMaxSupportedPublishers"),
        "{message}"
    );
    // Asking for a roomier service is refused as well: it exists pinned.
    assert!(SampleSender::open(&node, &out, 1024, 4).is_err());
    // The input admits one publisher (the harness config's default): the
    // first is this process, the second is refused.
    let first = SampleSender::open(&node, &input, 1024, 1).expect("first input publisher");
    assert!(SampleSender::open(&node, &input, 1024, 1).is_err());
    drop(first);
    gw.signal(libc::SIGTERM);
    gw.wait_success(&scene);
}

#[test]
fn the_gateway_refuses_an_output_service_created_with_room_for_more_publishers() {
    let scene = Scene::new("roomy-output");
    let config = scene.config("event", &[]);
    let (node, _, _) = create_node(&format!("{}-squatter", scene.name)).expect("node");
    let out = format!("{}/robot/out", scene.name);
    let squatter = SampleSender::open(&node, &out, 1024, 4).expect("a roomy service");
    let mut gw = scene.gateway(&config);
    let status = gw.wait(&scene);
    drop(squatter);
    let log = std::fs::read_to_string(scene.dir.join("gatewayd.log")).unwrap_or_default();
    assert!(
        !status.success(),
        "gatewayd started on a roomy output\n{log}"
    );
    assert!(log.contains("room for 4 publishers"), "{log}");
}
