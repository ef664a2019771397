//! A minimal hand controller: loads a sample object, asks the running daemon for a grasp over
//! iceoryx2 (request written in place in shared memory), prints it and the round-trip latency.
//!
//!   cargo run --release -- serve &                      # the daemon
//!   cargo run --release --example controller -- weights/objects/mug.ply use

use std::time::{Duration, Instant};

use partdex::ipc::types::read_str;
use partdex::ipc::Client;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "weights/objects/mug.ply".into());
    let task = args.next().unwrap_or_else(|| "use".into());
    let prefix = args.next().unwrap_or_else(|| partdex::ipc::DEFAULT_PREFIX.into());
    let cloud = partdex::ply::read_ply(path.as_ref())?;
    let obj = cloud.object(None)?;

    let client = Client::connect(&prefix, Duration::from_secs(10))?;
    for seed in 0..3u64 {
        let t0 = Instant::now();
        let reply = client.call(Duration::from_secs(30), |r| {
            Client::fill_cloud(r, obj.category, &task, &obj.part_labels, obj.points, obj.part_mask);
            r.seed = seed;
            r.samples_per_part = 2;
        })?;
        let rtt = t0.elapsed();
        let part = obj.part_labels.get(reply.best_part as usize).copied().unwrap_or("?");
        println!(
            "seed {seed}: grasp on `{part}` (sample {}, E = {:.3}) wrist at {:?} m; model {}; engine {} µs, round trip {} µs",
            reply.best_sample,
            reply.best_e,
            reply.best_joints[0],
            read_str(&reply.model_id).unwrap_or("?"),
            reply.timings_us[6],
            rtt.as_micros()
        );
    }
    Ok(())
}
