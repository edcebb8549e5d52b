//! Quick throughput check.

use l2e_actor::bench::{maze_steps_per_s, push_steps_per_s, pusher_steps_per_s};
use l2e_core::Scenario;

fn main() {
    for sc in [Scenario::PushBasic, Scenario::PushObstacle] {
        println!(
            "{sc} random: {:.0} steps/s",
            push_steps_per_s(sc, 25_000, 1)
        );
        println!(
            "{sc} pusher: {:.0} steps/s",
            pusher_steps_per_s(sc, 5_000, 1)
        );
    }
    println!("maze: {:.0} steps/s", maze_steps_per_s(5_000_000, 1));
}
