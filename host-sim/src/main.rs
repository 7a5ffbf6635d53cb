//! hetform's host simulator.

fn main() {
    println!("host-sim: the simulator lands with its issue");
}
