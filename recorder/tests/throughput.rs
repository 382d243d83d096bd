//! Write throughput and file size (alone in its binary, so no other test competes for the CPU).
//! Run with `--nocapture` to see the numbers.

mod common;

use common::temp_path;
use recorder::throughput::{Throughput, all_topics, sim_truth};
use rover_config::Compression;

fn show(what: &str, t: &Throughput) {
    println!(
        "{what:<28} {:>9.0} messages/s  {:>6.0} JSON bytes/tick  {:>6.0} file bytes/tick  \
         ({} messages in {:.3} s, finish {:.3} s)",
        t.messages_per_s,
        t.json_bytes_per_tick,
        t.bytes_per_tick,
        t.messages,
        t.seconds,
        t.finish_seconds
    );
}

#[test]
fn recorder_keeps_up_with_a_1_khz_stack() {
    let chunk_kib = 256;
    let truth = sim_truth(
        &temp_path("throughput", "truth.mcap"),
        Compression::Zstd,
        chunk_kib,
        20_000,
    )
    .unwrap();
    show("sim/truth, zstd", &truth);
    for (name, compression) in [
        ("7 topics, zstd", Compression::Zstd),
        ("7 topics, lz4", Compression::Lz4),
        ("7 topics, none", Compression::None),
    ] {
        let t = all_topics(
            &temp_path("throughput", &format!("{name}.mcap")),
            compression,
            chunk_kib,
            5_000,
        )
        .unwrap();
        show(name, &t);
        // A 1 kHz control loop publishes 7000 messages per second; leave a wide margin for a
        // loaded machine rather than measure the machine.
        assert!(t.messages_per_s > 7_000.0, "{name}: {t:?}");
    }
    assert!(truth.messages_per_s > 5_000.0, "{truth:?}");
    // zstd packs a tick of JSON severalfold.
    assert!(
        truth.bytes_per_tick < truth.json_bytes_per_tick / 2.0,
        "{truth:?}"
    );
}
