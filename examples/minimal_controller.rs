//! The smallest complete controller: ask the daemon for one grasp of a sample object and print
//! it. The full controller (refinement, sampler and deadline flags, JSON output) is
//! `examples/controller.rs`; the protocol is docs/IPC.md.
//!
//!   partdex-infer serve &                       # the daemon, prefix `partdex`
//!   cargo run --release --example minimal_controller -- weights/objects/mug.ply use [PREFIX]

use std::time::Duration;

use partdex::ipc::types::{read_str, timing};
use partdex::ipc::Client;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "weights/objects/mug.ply".into());
    let task = args.next().unwrap_or_else(|| "use".into());
    let prefix = args.next().unwrap_or_else(|| partdex::ipc::DEFAULT_PREFIX.into());

    // the object: points (m), one part bit per point, part labels and category
    let cloud = partdex::ply::read_ply(path.as_ref())?;
    let object = cloud.object(None)?;

    // connect to the daemon (waits up to 5 s for one to appear)
    let client = Client::connect(&prefix, Duration::from_secs(5))?;

    // the request is written in place into shared memory; unset fields are the defaults
    let reply = client.call(Duration::from_secs(10), |r| {
        Client::fill_cloud(
            r,
            object.category,
            &task,
            &object.part_labels,
            object.points,
            object.part_mask,
        );
        r.seed = 0;
        r.samples_per_part = 2;
        // the answer is no use to us after 2 s: the daemon says Busy or Expired instead
        r.set_deadline_after(Duration::from_secs(2));
    })?;

    let part = object.part_labels.get(reply.best_part as usize).copied().unwrap_or("?");
    println!(
        "grasp on `{part}` (E = {:.3}), wrist at {:?} m, model {}, engine {} ms",
        reply.best_e,
        reply.best_joints[0],
        read_str(&reply.model_id)?,
        reply.timings_us[timing::ENGINE_TOTAL] / 1000
    );
    // θ (48: global rotation then 15 joints, axis-angle) | β (10) | τ (3, m)
    println!("MANO parameters: {:?}", &reply.best_grasp[..]);
    Ok(())
}
